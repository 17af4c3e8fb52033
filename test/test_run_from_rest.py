"""From rest through the ROS graph: biped_sim standing in static double support
(``graph.support_session``), the mode manager's rules from rest (``graph.mode_driver``),
``uvg-ros run --from-rest``.

The plans: the committed config/initiation_a-0.600.json and stopping_a-0.600.json when
the library has them (``gait.rest.rest_plans``), else test/data/rest_plans/ (a solved
N = 16 pair for config/biped.yaml, whose tracked initiation scuffs at 0.963 s in the
library's own ``rest_walk`` as in the graph). What must hold whatever the plans:

* standing is static: held by the stand controller in double support, every rate stays
  below the library's at-rest bound (1e-3) and the hip does not move;
* the graph's rules are the library's: the driver on the support session, one control
  period at a time, ends as ``gait.from_rest.rest_walk`` does, at the same time to 2 ms
  (the library evaluates the tracker continuously in double support, the graph holds it
  over each 1 ms period), and a graph run from rest ends the same way again.

With the committed plans, rest -> 0.30 -> 0.40 -> stop must end at rest, done.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uvg_ros.control.modes import INITIATION, STANDING, STOPPING, parse_schedule
from uvg_ros.control.uvg import UvgSettings
from uvg_ros.gait.from_rest import rest_walk
from uvg_ros.gait.rest import CONFIG_DIR, rest_plans
from uvg_ros.gait.speed_table import speed_table
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.optim import transient
from uvg_ros.ros import rosenv
from uvg_ros.ros.bag import BagReader
from uvg_ros.ros.graph.mode_driver import REST_RATE, ModeDriver
from uvg_ros.ros.graph.support_session import SupportSession

REPO = Path(__file__).resolve().parents[1]
BIPED = REPO / "config" / "biped.yaml"
A_STAR = math.radians(-0.6)
SETTINGS = UvgSettings(torso_damping=1.0)  # config/uvg_commands.yaml's
COMMITTED = transient.plan_path(CONFIG_DIR, "initiation", A_STAR).is_file()
PLANS_DIR = CONFIG_DIR if COMMITTED else REPO / "test" / "data" / "rest_plans"


@pytest.fixture(scope="module")
def setup():
    model = BipedModel(params_mod.load(BIPED))
    return model, rest_plans(model, A_STAR, SETTINGS, PLANS_DIR), speed_table(model, SETTINGS)


def graph_loop(model, plans, table, schedule: str, max_time: float):
    """The mode manager's driver on biped_sim's session, as the graph runs them in
    lockstep, without DDS: (session, driver, decisions)."""
    driver = ModeDriver(model, table, SETTINGS, start_a_star=plans.initiation.a_star,
                        start_speed=0.0, ramp_deg=0.25, settle_tolerance=0.01, plans=plans)
    q_stand, _ = plans.initiation.rest_state(model)
    session = SupportSession(model, 0.001, q_stand, max_time=max_time,
                             limits=np.full(4, 50.0))
    pending, decisions, rates = parse_schedule(schedule), [], []
    while not session.finished:
        state = session.state
        while pending and pending[0].time_s <= state.t + 1e-9:
            driver.command(pending.pop(0))
        tau = driver.torques(state)
        decisions += driver.take()
        rates.append((state.t, float(np.max(np.abs(state.dq))), float(state.q[0])))
        if driver.machine.mode == STANDING and driver.steps_done:
            break  # at rest again: biped_sim ends the run on this decision
        session.apply(session.clamp(tau))
    return session, driver, decisions, np.array(rates)


def test_standing_holds_still_in_double_support(setup):
    model, plans, table = setup
    session, driver, decisions, rates = graph_loop(model, plans, table, "0.30@5", 0.5)
    assert session.status == "done" and session.double_support
    assert [d.mode for d in decisions] == [STANDING]
    assert rates[:, 1].max() < REST_RATE  # every rate, over the half second held
    assert np.ptp(rates[:, 2]) < 1e-6     # the hip stays where it stood (m)


def test_the_graphs_rules_end_as_the_librarys(setup):
    model, plans, table = setup
    session, driver, decisions, _ = graph_loop(model, plans, table, "0.30@0.2", 3.0)
    library = rest_walk(model, table, plans, parse_schedule("0.30@0.2"), 3.0, SETTINGS)
    assert [d.mode for d in decisions][:2] == [STANDING, INITIATION]
    if library.failure is None:
        assert session.status == "done"
        assert driver.steps_done == len(library.steps)
    else:
        assert session.status == library.failure.kind
        assert session.support.failure.time == pytest.approx(library.failure.time, abs=2e-3)


def _run(*argv: str, timeout: float = 900) -> tuple[int, dict, str]:
    cmd = [str(Path(sys.executable).with_name("uvg-ros")), "run", *argv, "--json"]
    if not os.path.exists(cmd[0]):
        cmd[:1] = [sys.executable, "-m", "uvg_ros.cli"]
    done = subprocess.run(cmd, env=rosenv.ros_environment(), capture_output=True,
                          text=True, timeout=timeout, stdin=subprocess.DEVNULL)
    lines = done.stdout.strip().splitlines()
    return done.returncode, json.loads(lines[-1]) if lines else {}, done.stderr


def _params(tmp_path, max_time: float) -> Path:
    text = (REPO / "config" / "uvg_commands.yaml").read_text()
    text = text.replace("biped_file: biped.yaml", f"biped_file: {BIPED}")
    text = text.replace("    steps: 45", f"    steps: 45\n    max_time: {max_time}")
    path = tmp_path / "rest.yaml"
    path.write_text(text)
    return path


@pytest.mark.slow
def test_a_graph_run_stands_still_then_ends_as_the_library(setup, tmp_path):
    """Through the graph: standing until 0.5 s is static (the recorded states), then
    the initiation ends as the library's (status and time)."""
    model, plans, table = setup
    bag = tmp_path / "rest"
    code, summary, err = _run("--params", str(_params(tmp_path, 3.0)), "--from-rest",
                              "--command", "0.30@0.5", "--plans", str(PLANS_DIR),
                              "--bag", str(bag))
    library = rest_walk(model, table, plans, parse_schedule("0.30@0.5"), 3.0, SETTINGS)
    reader = BagReader(bag)
    modes = [m.message for m in reader.messages(["/mode_change"])]
    assert [(m.mode, m.refused) for m in modes[:2]] == [(STANDING, False),
                                                        (INITIATION, False)]
    states = [s for m in reader.messages(["/biped_state_batch"]) for s in m.message.states]
    t = np.array([s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec for s in states])
    dq = np.array([s.velocity for s in states])
    standing = t < 0.5
    assert standing.sum() > 400 and np.abs(dq[standing]).max() < REST_RATE
    assert summary["phases"][0]["mode"] == STANDING
    assert summary["phases"][0]["end"] == pytest.approx(0.5, abs=0.02)  # /clock: 20 ms
    if library.failure is None:
        assert code == 0 and summary["status"] == "done", err[-2000:]
    else:
        assert code == 1 and summary["status"] == library.failure.kind
        # the command's moment: the first /clock at or after 0.5 s (every 20 ms)
        assert summary["sim_time_s"] == pytest.approx(library.failure.time, abs=0.025)


@pytest.mark.slow
@pytest.mark.skipif(not COMMITTED, reason="the library's plans are not in config/ yet")
def test_rest_to_rest_through_the_graph(tmp_path):
    bag = tmp_path / "rest_to_rest"
    code, summary, err = _run("--from-rest", "--command", "0.30@0 0.40@8 stop@16",
                              "--bag", str(bag))
    assert code == 0 and summary["status"] == "done", err[-2000:]
    modes = [p["mode"] for p in summary["phases"]]
    assert modes[:2] == [STANDING, INITIATION] and modes[-2:] == [STOPPING, STANDING]
    assert summary["final_speed"] == 0.0
    changes = [m.message for m in BagReader(bag).messages(["/mode_change"])]
    assert [c.mode for c in changes if not c.refused][-1] == STANDING
