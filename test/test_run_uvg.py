"""The main job end to end: `uvg-ros run` with config/uvg.yaml (real nodes, Fast DDS,
the product uvg_controller) against the library walk of the same scenario.

Tolerances: both paths integrate the same model from the same initial state with the
same 1 kHz zero-order hold, so the step count must be equal and the speed equal to
1e-9 relative (the graph carries float64 through CDR; the only difference is where
the run's end is measured). COT: the graph integrates motor power at control instants,
the library also at impact instants; that differs by at most one control period of
power per step (1 ms / 0.82 s = 0.12 %), so 0.5 % is allowed.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from uvg_ros.gait.walk import reference_gait, walk
from uvg_ros.model import params as params_mod
from uvg_ros.ros import rosenv
from uvg_ros.ros.bag import BagReader

REPO = Path(__file__).resolve().parents[1]
STEPS = 3


def test_run_matches_library_walk(tmp_path, domain_id):
    bag = tmp_path / "uvg.mcap"
    env = rosenv.ros_environment()
    env["ROS_DOMAIN_ID"] = str(domain_id)
    cmd = [str(Path(sys.executable).with_name("uvg-ros")), "run", "--params",
           str(REPO / "config" / "uvg.yaml"), "--steps", str(STEPS), "--bag", str(bag),
           "--json"]
    if not os.path.exists(cmd[0]):
        cmd[:1] = [sys.executable, "-m", "uvg_ros.cli"]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr[-2000:]
    graph = json.loads(done.stdout.strip().splitlines()[-1])
    assert graph["status"] == "done" and graph["steps"] == STEPS

    design = params_mod.load(REPO / "config" / "biped.yaml")
    a_star = math.radians(-0.6)
    library = walk(design, a_star, STEPS, gait=reference_gait(design, a_star),
                   settle_steps=0)
    assert library.status == "ok" and library.steps_completed == STEPS
    assert graph["speed_mps"] == pytest.approx(library.speed_mps, rel=1e-9)
    assert graph["cot"] == pytest.approx(library.cot, rel=5e-3)

    # the bag holds the run: every published state, one gait event per step + the end
    reader = BagReader(bag)
    for _ in reader.messages(decode=False):
        pass
    counts = reader.info.counts
    assert counts["/joint_states"] == graph["joint_states_published"]
    assert counts["/gait_events"] == STEPS + 1
