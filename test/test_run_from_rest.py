"""From rest through the ROS graph: biped_sim standing in static double support
(``graph.support_session``), the mode manager's rules from rest (``graph.mode_driver``),
``uvg-ros run --from-rest``, with the library's plans for config/biped.yaml
(config/initiation_a-0.600.json, stopping_a-0.600.json).

* Standing is static: held by the stand controller in double support, every rate stays
  below the library's at-rest bound (1e-3) and the hip does not move (1 um).
* The graph's rules are the library's: the driver on the support session, one control
  period at a time, switches as ``gait.from_rest.rest_walk`` does: the same modes and
  steps, the hand-overs within 5 ms (the library evaluates the trackers and the stand
  controller continuously in double support, the graph holds them over each 1 ms
  period; a switch acts on the first state after its heelstrike), at rest at the end.
* rest -> 0.30 -> 0.40 -> stop through ``uvg-ros run``: done, its modes and phases in
  the bag in order, at rest at the end (speed 0, every recorded rate below 1e-3).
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

from uvg_ros.control.modes import (
    CHANGE,
    INITIATION,
    STANDING,
    STEADY,
    STOPPING,
    WALKING,
    parse_schedule,
)
from uvg_ros.control.uvg import UvgSettings
from uvg_ros.gait.from_rest import rest_walk
from uvg_ros.gait.rest import CONFIG_DIR, rest_plans
from uvg_ros.gait.speed_table import speed_table
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.ros import rosenv
from uvg_ros.ros.bag import BagReader
from uvg_ros.ros.graph.mode_driver import REST_RATE, ModeDriver
from uvg_ros.ros.graph.support_session import SupportSession

REPO = Path(__file__).resolve().parents[1]
BIPED = REPO / "config" / "biped.yaml"
A_STAR = math.radians(-0.6)
SETTINGS = UvgSettings(torso_damping=1.0)  # config/uvg_commands.yaml's
PLANS_DIR = CONFIG_DIR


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
                             limits=np.full(4, 50.0), stopping_period=plans.stopping.period)
    pending, decisions, rates = parse_schedule(schedule), [], []
    while not session.finished:
        state = session.state
        while pending and pending[0].time_s <= state.t + 1e-9:
            driver.command(pending.pop(0))
        tau = driver.torques(state)
        for decision in driver.take():  # as biped_sim hears them on /mode_change
            decisions.append(decision)
            if not decision.refused:
                session.mode(decision.mode, decision.time_s)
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


def test_the_graphs_rules_are_the_librarys(setup):
    model, plans, table = setup
    schedule = "0.30@0.2 stop@2"
    session, driver, decisions, rates = graph_loop(model, plans, table, schedule, 30.0)
    library = rest_walk(model, table, plans, parse_schedule(schedule), None, SETTINGS)
    assert library.status == "done" and library.final_mode == STANDING
    switches = [d for d in decisions if not d.refused][1:]  # after the start's
    assert [(d.previous, d.mode) for d in switches] == \
        [(s.from_mode, s.to_mode) for s in library.switches]
    assert driver.steps_done == len(library.steps)
    for mine, theirs in zip(switches[:-1], library.switches[:-1], strict=True):
        assert mine.time_s == pytest.approx(theirs.time_s, abs=5e-3), (mine, theirs)
    assert session.double_support and rates[-1, 1] < REST_RATE  # at rest, both feet down


def _run(*argv: str, timeout: float = 900) -> tuple[int, dict, str]:
    cmd = [str(Path(sys.executable).with_name("uvg-ros")), "run", *argv, "--json"]
    if not os.path.exists(cmd[0]):
        cmd[:1] = [sys.executable, "-m", "uvg_ros.cli"]
    done = subprocess.run(cmd, env=rosenv.ros_environment(), capture_output=True,
                          text=True, timeout=timeout, stdin=subprocess.DEVNULL)
    lines = done.stdout.strip().splitlines()
    return done.returncode, json.loads(lines[-1]) if lines else {}, done.stderr


@pytest.mark.slow
def test_rest_to_rest_through_the_graph(tmp_path):
    bag = tmp_path / "rest_to_rest"
    code, summary, err = _run("--from-rest", "--command", "0.30@0 0.40@8 stop@16",
                              "--bag", str(bag))
    assert code == 0 and summary["status"] == "done", err[-2000:]
    assert summary["detail"].startswith("at rest after ")
    modes = [p["mode"] for p in summary["phases"]]
    assert modes == [STANDING, INITIATION, CHANGE, STEADY, CHANGE, STEADY, STOPPING, STANDING]
    assert [p["target_speed"] for p in summary["phases"]][1:6] == [0.30, 0.30, 0.30, 0.40,
                                                                   0.40]
    for before, after in zip(summary["phases"], summary["phases"][1:], strict=False):
        assert before["end"] == after["start"]
    assert sum(p["steps"] for p in summary["phases"]) == summary["steps"]
    assert summary["final_speed"] == 0.0
    reader = BagReader(bag)
    changes = [m.message for m in reader.messages(["/mode_change"]) if not m.message.refused]
    assert [c.mode for c in changes] == [STANDING, INITIATION, WALKING, WALKING, STOPPING,
                                         STANDING]
    last = [s for m in reader.messages(["/biped_state_batch"]) for s in m.message.states][-1]
    assert np.abs(np.array(last.velocity)).max() < REST_RATE
