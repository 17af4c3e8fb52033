"""The main job end to end: `uvg-ros run` with config/uvg.yaml (real nodes, Fast DDS,
the product uvg_controller) against the library walk of the same scenario.

Tolerances: both paths integrate the same model from the same initial state with the
same 1 kHz zero-order hold, so the step count must be equal and the speed equal to
1e-9 relative (the graph carries float64 through CDR; the only difference is where
the run's end is measured). COT: the graph integrates motor power at control instants,
the library also at impact instants; that differs by at most one control period of
power per step (1 ms / 0.65 s = 0.15 %), so 0.5 % is allowed. The library walk takes
the UVG settings (the torso damping) from the same file as the run.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from run_support import run_stack

from uvg_ros.control.uvg import uvg_settings_from
from uvg_ros.gait.passive import find_passive_gait, passive_model
from uvg_ros.gait.walk import report, uvg_setup, walk
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.ros.bag import BagReader
from uvg_ros.ros.node_params import check_run_file

REPO = Path(__file__).resolve().parents[1]
STEPS = 3


def test_run_matches_library_walk(tmp_path, domain_id):
    bag = tmp_path / "uvg.mcap"
    graph = run_stack(REPO / "config" / "uvg.yaml", STEPS, bag, domain_id, timeout=600)
    assert graph["status"] == "done" and graph["steps"] == STEPS

    design = params_mod.load(REPO / "config" / "biped.yaml")
    active = BipedModel(design)
    gait = find_passive_gait(passive_model(design), math.radians(-0.6))
    settings = uvg_settings_from(check_run_file(REPO / "config" / "uvg.yaml")
                                 .values["uvg_controller"])
    assert settings.torso_damping > 0  # the run exercises the torso term
    setup = uvg_setup(active, gait, settings)
    library = report(active, walk(active, setup.controller(), setup.initial, STEPS),
                     gait.slope, gait, settle_steps=0)
    assert library.status == "ok" and library.steps_completed == STEPS
    assert graph["speed_mps"] == pytest.approx(library.speed_mps, rel=1e-9)
    assert graph["cot"] == pytest.approx(library.cot, rel=5e-3)

    # the bag holds the run: every published state, one gait event per step + the end
    reader = BagReader(bag)
    for _ in reader.messages(decode=False):
        pass
    counts = reader.info.counts
    assert counts["/joint_states"] == graph["joint_states_published"] > 0
    # each state once in /biped_state_batch (first sends: the published count adds
    # re-sends), in batches of config/uvg.yaml's state_batch (20), the last
    # one shorter
    states = sum(len(m.message.states) for m in reader.messages(["/biped_state_batch"]))
    final = list(reader.messages(["/sim_status"]))[-1].message
    assert final.states_published == states and states > counts["/joint_states"]
    assert states <= graph["biped_states_published"]
    batch = check_run_file(REPO / "config" / "uvg.yaml").values["biped_sim"]["state_batch"]
    assert counts["/biped_state_batch"] == graph["state_batches_published"] == -(-states // batch)
    assert "/biped_state" not in counts  # the controller's alone: its batches are recorded
    assert counts["/gait_events"] == STEPS + 1
