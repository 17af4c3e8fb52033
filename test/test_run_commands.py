"""Speed commands through the ROS graph: ``uvg-ros run --command`` with the mode manager
and the walk commander (real nodes, Fast DDS, the recorder's bag), the run file's
``command``, what is refused before anything starts, and the phases a bag's
``/mode_change`` and ``/gait_events`` give (``uvg_ros.ros.bag.phases``).

The graph run: config/biped.yaml on UVG's cycle at 0.30 m/s, 0.40 m/s commanded at 2 s
and 0.9 m/s (outside the band) at 3 s, 14 steps. What must hold:

* the modes in the bag: the start (walking, previous mode empty), one speed change
  0.30 -> 0.40 at a heelstrike (stamped with the first state after one: within a
  control period of the heelstrike's own stamp), one refusal naming the band, nothing
  else; the walk goes on to its 14 steps (the refused speed keeps it walking);
* the phases: steady, change, steady, contiguous, their steps adding up to the run's
  and their energies to the COT monitor's total (the same per-step reports, summed);
* the physics of the commanded a*: UVG replicates on level ground the passive gait of
  slope a*, whose only energy input is gravity's, M g sin|a*| per metre. Eq. 25 counts
  the motors' absolute work, at least their net work, so a steady phase's COT is at
  least sin|a*| of its speed's a* (1 % below: the torso damping moves the closed loop's
  cycle a little off the passive one) and, UVG's power being nearly one-signed, not
  far above (10 %). A mode manager that kept the old a* would walk at 0.30 m/s with
  COT ~0.0105, below sin|a*(0.40)| = 0.0184: it fails both.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from uvg_ros_msgs.msg import GaitEvent, ModeChange

from uvg_ros.cli import main as cli
from uvg_ros.control.modes import CHANGE, STANDING, STEADY, STOPPING, WALKING
from uvg_ros.control.uvg import UvgSettings
from uvg_ros.gait.speed_table import speed_table
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.ros import rosenv
from uvg_ros.ros.analyze import analyze
from uvg_ros.ros.bag import BagReader
from uvg_ros.ros.bag.phases import Strike, final_speed, phases_of, strikes_of
from uvg_ros.ros.launch import launcher
from uvg_ros.ros.launch.commands import planned_a_stars, schedule_text
from uvg_ros.ros.node_params import check_run_file
from uvg_ros.ros.nodes.common import set_time
from uvg_ros.ros.run_description import describe_run

REPO = Path(__file__).resolve().parents[1]
UVG, COMMANDS = REPO / "config" / "uvg.yaml", REPO / "config" / "uvg_commands.yaml"
SCHEDULE = "0.30@0 0.40@2 0.9@3"
STEPS = 14


def refused(capsys, monkeypatch, *argv: str) -> str:
    """The one error line of ``uvg-ros ARGV`` (exit 2, no traceback, no domain claimed)."""
    monkeypatch.setattr(launcher, "claim_domain",
                        lambda _asked: pytest.fail("got past its checks"))
    assert cli.main(list(argv)) == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("uvg-ros: error: "), lines
    return lines[0].removeprefix("uvg-ros: error: ")


# ---------------------------------------------------------------- before anything starts


def test_from_rest_without_its_plans_names_the_missing_one(capsys, monkeypatch, tmp_path):
    plans = tmp_path / "plans"
    plans.mkdir()
    line = refused(capsys, monkeypatch, "run", "--from-rest", "--command",
                   "0.30@0 0.40@8 stop@16", "--plans", str(plans), "--bag",
                   str(tmp_path / "b"))
    assert line.startswith(f"no initiation plan {plans / 'initiation_a-0.600.json'}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plans"]  # nothing started


def test_from_rest_needs_the_mode_manager(capsys, monkeypatch, tmp_path):
    line = refused(capsys, monkeypatch, "run", "--params", str(UVG), "--from-rest",
                   "--bag", str(tmp_path / "b"))
    assert line.startswith("--from-rest needs the mode manager: give --command")


@pytest.mark.parametrize("command, words", [
    ("fast", "neither a schedule"),
    ("0.3@x", "time 'x' is not a number"),
    ("0@1", "the speed must be > 0"),
    ("0.3@1 0.4@1", "are at the same time"),
])
def test_a_bad_command_is_one_line(capsys, monkeypatch, tmp_path, command, words):
    line = refused(capsys, monkeypatch, "run", "--command", command, "--steps", "3",
                   "--bag", str(tmp_path / "b"))
    assert line.startswith("--command") and words in line, line


def test_commands_are_refused_in_realtime_mode(capsys, monkeypatch, tmp_path):
    line = refused(capsys, monkeypatch, "run", "--command", "0.30@0", "--mode", "realtime",
                   "--steps", "3", "--bag", str(tmp_path / "b"))
    assert "lockstep mode only" in line


def test_a_command_file_is_its_schedule(tmp_path):
    given = tmp_path / "walk.txt"
    given.write_text("# a walk\n0.30@0   # start\n0.40@8\nstop@16\n")
    assert schedule_text(str(given)) == "0.30@0 0.40@8 stop@16"
    assert schedule_text("0.30@0,0.40@8") == "0.30@0,0.40@8"


# ---------------------------------------------------------------- the run's description


def test_command_makes_the_mode_manager_the_controller_with_uvgs_settings():
    """--command on a UVG run file: the mode manager takes uvg_controller's place and its
    section (the torso damping), the walk commander joins, both get what the run sets."""
    run = describe_run(UVG, command="0.30@0 0.40@8", start=(-0.57, 0.30))
    names = run.names
    assert "uvg_controller" not in names and {"mode_manager", "walk_commander"} <= set(names)
    manager = run.node("mode_manager").overrides
    damping = check_run_file(UVG).values["uvg_controller"]["torso_damping"]
    assert damping > 0 and manager["torso_damping"] == damping
    assert manager["a_star_deg"] == run.node("biped_sim").overrides["a_star_deg"] == -0.57
    assert manager["start_speed"] == 0.30
    assert run.node("walk_commander").overrides == {"command": "0.30@0 0.40@8"}
    # biped_sim waits for the commander's /clock, the controller's topics for the others
    wait = run.node("biped_sim").overrides["wait_for_subscribers"]
    assert "/clock=2" in wait  # the recorder and the walk commander
    # a plain UVG run is what it was: no commander, no a* set on biped_sim
    plain = describe_run(UVG)
    assert "walk_commander" not in plain.names and \
        "a_star_deg" not in plain.node("biped_sim").overrides


def test_the_command_run_file_is_the_mode_manager_with_its_schedule():
    run = check_run_file(COMMANDS)
    assert run.controller == "modes" and run.nodes[-2:] == ["walk_commander", "biped_sim"]
    assert run.values["walk_commander"]["command"] == "0.30@0 0.40@8"
    assert run.values["mode_manager"]["torso_damping"] == 1.0


# ---------------------------------------------------------------- phases from messages


def _change(t, step, previous, mode, speed, refused=False):
    msg = ModeChange(previous_mode=previous, mode=mode, target_speed=speed,
                     step_index=step, refused=refused)
    set_time(msg.header.stamp, round(t * 1e9))
    return msg


def _strike(t, index, hip_x, period):
    msg = GaitEvent(event="heelstrike", step_index=index, hip_x=hip_x, step_period=period)
    set_time(msg.header.stamp, round(t * 1e9))
    return msg


def test_phases_follow_the_switches_and_settle_within_the_tolerance():
    # steps of 0.5 s: 0.15 m (0.30 m/s), then 0.185 (0.37), 0.1995 (0.399, within 1 %)
    lengths = [0.15, 0.15, 0.185, 0.1995, 0.2]
    events, x = [], 0.0
    for i, length in enumerate(lengths):
        x += length
        events.append(_strike(0.5 * (i + 1), i, x, 0.5))
    strikes = strikes_of(events, 0.0)
    assert [s.steps for s in strikes] == [1, 2, 3, 4, 5]
    assert strikes[2].speed == pytest.approx(0.37)
    changes = [_change(0.0, 0, "", WALKING, 0.30),
               _change(1.0005, 2, WALKING, WALKING, 0.40),  # the first state after step 2
               _change(1.2, 2, WALKING, WALKING, 0.40, refused=True)]
    phases = phases_of(changes, strikes, 2.6, 5)
    assert [(p.name, p.start_s, p.end_s, p.start_step, p.end_step) for p in phases] == [
        (STEADY, 0.0, 1.0, 0, 2), (CHANGE, 1.0, 2.0, 2, 4), (STEADY, 2.0, 2.6, 4, 5)]
    assert final_speed(phases, strikes) == pytest.approx(0.4)


def test_a_switch_from_standing_keeps_its_own_time_and_a_run_ending_standing_is_at_rest():
    strikes = [Strike(1.0, 1, 0.3), Strike(1.5, 2, 0.25)]  # not settled at 0.30
    changes = [_change(0.0, 0, "", STANDING, 0.0),
               _change(0.2, 0, STANDING, "initiation", 0.30),
               _change(1.0004, 1, "initiation", WALKING, 0.30),
               _change(1.5004, 2, WALKING, STOPPING, 0.0),
               _change(2.3, 2, STOPPING, STANDING, 0.0)]
    phases = phases_of(changes, strikes, 3.0, 2)
    assert [p.name for p in phases] == [STANDING, "initiation", CHANGE, STOPPING, STANDING]
    assert [p.start_s for p in phases] == pytest.approx([0.0, 0.2, 1.0, 1.5, 2.3], abs=1e-9)
    assert final_speed(phases, strikes) == 0.0


def test_the_schedules_laws_are_its_ramps():
    model = BipedModel(params_mod.load(REPO / "config" / "biped.yaml"))
    table = speed_table(model, UvgSettings(torso_damping=1.0))
    a30, a40 = table.a_star_for(0.30), table.a_star_for(0.40)
    wanted = planned_a_stars(table, a30, 0.30, [], 0.25)
    assert wanted == [round(a30, 12)]
    from uvg_ros.control.modes import parse_schedule

    wanted = planned_a_stars(table, a30, 0.30, parse_schedule("0.30@0 0.40@2 0.9@3"), 0.25)
    # the start's own speed and the out-of-band one add nothing; the ramp ends on 0.40's
    # a*, 0.25 deg a step
    # (a ramp's values are rounded to 1e-4 deg: gait.commands.ramp)
    assert wanted[0] == round(a30, 12)
    assert wanted[-1] == pytest.approx(a40, abs=math.radians(0.5e-4))
    assert len(wanted) - 1 == math.ceil(math.degrees(a30 - a40) / 0.25 - 1e-9)


# ---------------------------------------------------------------- the graph


@pytest.fixture(scope="module")
def commanded_run(tmp_path_factory):
    """``uvg-ros run --command SCHEDULE --steps 14 --json``: (summary, bag)."""
    bag = tmp_path_factory.mktemp("commands") / "run"
    cmd = [str(Path(sys.executable).with_name("uvg-ros")), "run", "--command", SCHEDULE,
           "--steps", str(STEPS), "--bag", str(bag), "--json"]
    if not os.path.exists(cmd[0]):
        cmd[:1] = [sys.executable, "-m", "uvg_ros.cli"]
    done = subprocess.run(cmd, env=rosenv.ros_environment(), capture_output=True,
                          text=True, timeout=900, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1]), bag


@pytest.mark.slow
def test_a_speed_change_and_a_refusal_in_the_bag(commanded_run):
    summary, bag = commanded_run
    assert summary["status"] == "done" and summary["problems"] == []
    assert summary["steps"] == STEPS  # the refused speed kept it walking
    reader = BagReader(bag)
    modes = [m.message for m in reader.messages(["/mode_change"])]
    strikes = [m.message for m in reader.messages(["/gait_events"])
               if m.message.event == "heelstrike"]
    start, change, refusal = modes  # nothing else was decided
    assert (start.previous_mode, start.mode, start.target_speed) == ("", WALKING, 0.30)
    assert (change.previous_mode, change.mode, change.refused) == (WALKING, WALKING, False)
    assert change.target_speed == 0.40 and list(change.activate) == []
    table = speed_table(BipedModel(params_mod.load(REPO / "config" / "biped.yaml")),
                        UvgSettings(torso_damping=1.0))
    assert change.a_star == pytest.approx(table.a_star_for(0.40), abs=1e-12)
    # at the heelstrike that completed its step: the first state after it, the next
    # control period (1 ms) at most
    at = change.header.stamp.sec + change.header.stamp.nanosec * 1e-9
    strike = strikes[change.step_index - 1]
    struck = strike.header.stamp.sec + strike.header.stamp.nanosec * 1e-9
    assert at >= 2.0 and 0 <= at - struck <= 1e-3 + 1e-9
    assert refusal.refused and "0.9 m/s is outside this design's stable band" in \
        refusal.reason and refusal.mode == WALKING
    assert [m.message.speed for m in reader.messages(["/walk_command"])] == [0.30, 0.40, 0.9]


@pytest.mark.slow
def test_the_phases_add_up_and_their_cot_is_their_slopes(commanded_run):
    summary, bag = commanded_run
    phases = summary["phases"]
    assert [p["mode"] for p in phases] == [STEADY, CHANGE, STEADY]
    assert [p["target_speed"] for p in phases] == [0.30, 0.40, 0.40]
    for before, after in zip(phases, phases[1:], strict=False):
        assert before["end"] == after["start"]
    assert sum(p["steps"] for p in phases) == STEPS
    reports = [m.message for m in BagReader(bag).messages(["/cot_report"])]
    # the same per-step reports summed in another order: float rounding only
    assert sum(p["energy_j"] for p in phases) == pytest.approx(
        reports[-1].cumulative_energy, rel=1e-12)
    table = speed_table(BipedModel(params_mod.load(REPO / "config" / "biped.yaml")),
                        UvgSettings(torso_damping=1.0))
    for phase in (phases[0], phases[2]):
        slope = math.sin(abs(table.a_star_for(phase["target_speed"])))
        assert 0.99 * slope <= phase["cot"] <= 1.10 * slope, (phase, slope)
    # settled: within 1 % of the commanded speed
    assert summary["final_speed"] == pytest.approx(0.40, rel=0.01)
    assert len(summary["refused"]) == 1


@pytest.mark.slow
def test_analyze_reports_the_same_phases_from_the_states(commanded_run):
    summary, bag = commanded_run
    result = analyze(bag)
    phases = result["phases"]
    assert [(p["mode"], p["start"], p["end"], p["steps"]) for p in phases] == \
        [(p["mode"], p["start"], p["end"], p["steps"]) for p in summary["phases"]]
    # the states' trapezoid over the same spans: within a control period of power per
    # boundary of the monitor's per-step sums (0.5 %)
    for mine, theirs in zip(phases, summary["phases"], strict=True):
        assert mine["energy_j"] == pytest.approx(theirs["energy_j"], rel=5e-3)
        assert mine["cot"] == pytest.approx(theirs["cot"], rel=5e-3)
        assert 0 < max(mine["peak_torque_nm"]) <= 50.0  # biped_sim's torque limits
    assert sum(p["energy_j"] for p in phases) == pytest.approx(result["energy_j"], rel=5e-3)
