"""Realtime mode, the composed control loop and the run's choice of them, without timed
assertions: how a run is described (--mode, --compose), scheduling, the start cache, the
summary of a realtime run (the loop's rules themselves: test_loop_protocol.py), and
whole runs of config/uvg.yaml at 250 Hz in both layouts and modes (test_realtime_runs).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from graph_support import held_torques

from uvg_ros.ros import rosenv
from uvg_ros.ros.graph import sim_start
from uvg_ros.ros.node_params import NODES
from uvg_ros.ros.nodes.scheduling import apply_realtime_priority, apply_sched_slice
from uvg_ros.ros.run_description import CONTROL_LOOP, describe_run

REPO = Path(__file__).resolve().parents[1]
UVG = REPO / "config" / "uvg.yaml"


def write_file(tmp: Path, name: str, **shared) -> Path:
    """config/uvg.yaml at 250 Hz with ``shared`` set in /**, biped_file absolute."""
    data = yaml.safe_load(UVG.read_text())
    data["/**"]["ros__parameters"].update(biped_file=str(REPO / "config" / "biped.yaml"),
                                          **shared)
    data["biped_sim"]["ros__parameters"]["control_period"] = 0.004
    path = tmp / name
    path.write_text(yaml.safe_dump(data))
    return path


# --------------------------------------------------------------------------- description
def test_mode_option_overrides_the_file(tmp_path):
    realtime_file = write_file(tmp_path, "rt.yaml")
    data = yaml.safe_load(realtime_file.read_text())
    data["biped_sim"]["ros__parameters"]["mode"] = "realtime"
    realtime_file.write_text(yaml.safe_dump(data))

    def mode(run):
        sim = run.node("biped_sim")
        assert f"biped_sim:mode:={json.dumps(sim.overrides['mode'])}" in sim.argv()
        return sim.overrides["mode"]

    assert mode(describe_run(UVG)) == "lockstep"
    assert mode(describe_run(UVG, mode="realtime")) == "realtime"
    assert mode(describe_run(realtime_file)) == "realtime"
    assert mode(describe_run(realtime_file, mode="lockstep")) == "lockstep"


def test_two_runs_started_in_the_same_second_get_a_bag_each(monkeypatch):
    """The default bag (and so the log directory beside it) names the launcher's process
    as well as the second: two runs at once shared both before, and one lost its logs
    and its recording."""
    from datetime import datetime

    from uvg_ros.ros import run_description

    now = datetime(2026, 12, 23, 23, 21, 14)
    bags = []
    for pid in (4242, 4243):
        monkeypatch.setattr(run_description.os, "getpid", lambda pid=pid: pid)
        bags.append(describe_run(UVG, now=now).bag)
    assert [b.name for b in bags] == ["uvg-20261223-232114-4242", "uvg-20261223-232114-4243"]
    assert bags[0].parent.name == "bags"


def test_compose_puts_the_controller_in_biped_sims_process(tmp_path):
    separate = describe_run(UVG)
    composed = describe_run(UVG, compose=True)
    assert separate.names == ["recorder", "cot_monitor", "uvg_controller", "biped_sim"]
    assert not separate.composed
    assert composed.names == ["recorder", "cot_monitor", "biped_sim"] and composed.composed
    loop = composed.nodes[-1]
    assert loop.executable == CONTROL_LOOP and [n.name for n in loop.hosted] == \
        ["uvg_controller"]
    argv = loop.argv()
    assert argv[argv.index("--controller") + 1] == "uvg"
    assert argv.index("--controller") < argv.index("--ros-args")
    # each node keeps the parameters it has in its own process
    controller = separate.node("uvg_controller")
    assert composed.node("uvg_controller").overrides == controller.overrides
    for name, value in controller.overrides.items():
        assert f"uvg_controller:{name}:={json.dumps(value)}" in argv
    assert composed.node("biped_sim").overrides == separate.node("biped_sim").overrides
    # the file's compose, and the option over it
    in_file = write_file(tmp_path, "composed.yaml", compose=True)
    assert describe_run(in_file).composed
    assert not describe_run(in_file, compose=False).composed


def test_the_controller_gets_its_realtime_priority_in_realtime_mode_only():
    """config/uvg.yaml asks SCHED_FIFO 50 of biped_sim and the controller; in lockstep the
    run sets the controller's to 0 (biped_sim ignores its own there)."""
    def priority(run):
        controller = run.node("uvg_controller")
        argv = controller.argv()
        value = controller.overrides.get("realtime_priority")
        if value is not None:
            assert f"uvg_controller:realtime_priority:={value}" in argv
        return value

    assert priority(describe_run(UVG)) == 0                    # the file's mode: lockstep
    assert priority(describe_run(UVG, mode="realtime")) is None  # the file's 50 stays
    assert priority(describe_run(UVG, mode="lockstep", compose=True)) == 0
    values = describe_run(UVG, mode="realtime").run_file.values
    assert values["uvg_controller"]["realtime_priority"] == 50
    assert values["biped_sim"]["realtime_priority"] == 50


# --------------------------------------------------------------------------- pieces
def test_sched_slice_goes_to_every_thread_or_warns_once():
    calls, warnings = [], []

    def setter(tid, slice_ns):
        if tid == 13:
            raise ProcessLookupError(3, "No such process")  # ended since the listing
        calls.append((tid, slice_ns))

    assert not apply_sched_slice(0, warnings.append, [11], setter)
    assert calls == [] and warnings == []
    assert apply_sched_slice(100, warnings.append, [11, 13, 12], setter)
    assert calls == [(11, 100_000), (12, 100_000)] and warnings == []

    def refuse(tid, slice_ns):
        raise OSError(22, "Invalid argument")

    assert not apply_sched_slice(100, warnings.append, [11, 12], refuse)
    assert warnings == ["sched_slice_us 100 not applied (Invalid argument): running with "
                        "the kernel's default slice (custom slices need Linux 6.12 or "
                        "newer)"]


SLICE_PROBE = """
import json, os, threading
from uvg_ros.ros.nodes.scheduling import apply_sched_slice
# A nice value for the main thread other than the inherited one, whatever the test
# runner's own (a suite under `nice -n 19` included): +3, or -3 where +3 would pass 19.
inherited = os.getpriority(os.PRIO_PROCESS, 0)
target = inherited + 3 if inherited <= 16 else inherited - 3
try:
    os.setpriority(os.PRIO_PROCESS, 0, target)
except PermissionError:  # lowering it needs privilege
    target = None
release = threading.Event()
worker = threading.Thread(target=release.wait)
worker.start()
def nice():
    return {t: os.getpriority(os.PRIO_PROCESS, int(t)) for t in os.listdir("/proc/self/task")}
before = nice()
warnings = []
took = apply_sched_slice(250, warnings.append)
slices = []
for tid in os.listdir("/proc/self/task"):
    for line in open(f"/proc/self/task/{tid}/sched"):
        if line.startswith("se.slice"):
            slices.append(int(line.split()[-1]))
after = nice()
release.set()
print(json.dumps({"took": took, "warnings": warnings, "slices": slices, "before": before,
                  "after": after, "target": target}))
"""


def test_sched_slice_reaches_every_thread_in_nanoseconds_and_keeps_the_nice_value():
    """In a process of its own (the test runner's threads keep theirs): 250 us, not the
    kernel's clamp of a wrong unit (100 us) or its default, on every thread, and each
    thread's nice value as it was (sched_setattr sets it too; Linux keeps one per
    thread: the main thread's own, set apart from the import-time threads' inherited
    one; relative to the runner's nice value, so that a suite under `nice` sees the
    same)."""
    if not Path("/proc/self/sched").exists() or "se.slice" not in Path(
            "/proc/self/sched").read_text():
        pytest.skip("this kernel does not show its slices (/proc/self/sched)")
    done = subprocess.run([sys.executable, "-c", SLICE_PROBE], capture_output=True,
                          text=True, timeout=60, check=True)
    probe = json.loads(done.stdout)
    if not probe["took"]:
        pytest.skip(f"sched_setattr refused here: {probe['warnings']}")
    assert probe["warnings"] == []
    assert len(probe["slices"]) >= 2 and set(probe["slices"]) == {250_000}
    assert probe["after"] == probe["before"]
    if probe["target"] is not None:  # the main thread's own value, kept
        assert probe["target"] in probe["before"].values()


def test_only_the_control_loop_asks_for_short_slices():
    """The simulator and the controllers declare sched_slice_us (default 100 us); the
    bookkeeping (COT monitor, recorder, live view) runs at the kernel's slice, below
    them."""
    declares = {name for name, params in NODES.items()
                if any(p.name == "sched_slice_us" for p in params)}
    assert declares == {"biped_sim", "uvg_controller", "nmpc_controller", "mode_manager"}
    values = describe_run(UVG).run_file.values
    assert values["biped_sim"]["sched_slice_us"] == 100
    assert values["uvg_controller"]["sched_slice_us"] == 100


def test_realtime_priority_goes_to_every_thread_or_warns_once():
    calls, warnings = [], []

    def setter(tid, policy, param):
        if tid == 13:
            raise ProcessLookupError(3, "No such process")  # ended since the listing
        calls.append((tid, policy, param.sched_priority))

    assert not apply_realtime_priority(0, warnings.append, [11], setter)
    assert calls == [] and warnings == []
    assert apply_realtime_priority(50, warnings.append, [11, 13, 12], setter)
    assert calls == [(11, os.SCHED_FIFO, 50), (12, os.SCHED_FIFO, 50)] and warnings == []

    def refuse(tid, policy, param):
        raise PermissionError(1, "Operation not permitted")

    assert not apply_realtime_priority(50, warnings.append, [11, 12], refuse)
    assert warnings == ["realtime_priority 50 not applied (Operation not permitted): "
                        "running at the normal scheduler; SCHED_FIFO needs CAP_SYS_NICE "
                        "or an rtprio limit (limits.conf)"]


def test_start_state_comes_from_the_cache(tmp_path, monkeypatch):
    """A cached start (per design, a* and library code) is used without a gait search;
    another a* misses; a malformed entry is ignored."""
    from uvg_ros.model import params
    from uvg_ros.model.equations import BipedModel

    monkeypatch.setenv("UVG_ROS_CACHE", str(tmp_path))
    design = params.load(REPO / "config" / "biped.yaml")
    model = BipedModel(design)
    key = sim_start.start_key(design, -0.6)
    assert key != sim_start.start_key(design, -0.7)
    start = (np.arange(model.n) * 0.01, np.arange(model.n) * -0.02, 2)
    sim_start.start_cache_put(key, start)
    values = {"initial_q": [], "initial_dq": [], "a_star_deg": -0.6}
    q0, dq0, stance = sim_start.initial_state(values, design, model,
                                              log=pytest.fail)  # no search, no message
    assert np.array_equal(q0, start[0]) and np.array_equal(dq0, start[1]) and stance == 2
    assert sim_start.start_cache_get(sim_start.start_key(design, -0.7), model.n) is None
    assert sim_start.start_cache_get(key, model.n + 1) is None


# --------------------------------------------------------------------------- runs
def fifo_allowed() -> bool:
    """Whether a process here may put itself under SCHED_FIFO (root, CAP_SYS_NICE or an
    rtprio limit)."""
    return subprocess.run([sys.executable, "-c", "import os; os.sched_setscheduler("
                           "0, os.SCHED_FIFO, os.sched_param(1))"],
                          capture_output=True).returncode == 0


def uvg_ros_run(params: Path, bag: Path, domain_id: int, *options) -> dict:
    env = rosenv.ros_environment()
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    done = subprocess.run([sys.executable, "-m", "uvg_ros.cli", "run", "--params",
                           str(params), "--steps", "3", "--bag", str(bag), "--json",
                           *options], env=env, capture_output=True, text=True,
                          timeout=900, stdin=subprocess.DEVNULL)
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert done.returncode == 0 and summary["problems"] == [], (summary, done.stderr)
    return summary


@pytest.mark.solo  # a loaded neighbour decides the outcome: ./test.sh runs it alone
def test_realtime_runs(tmp_path, domain_id):
    """config/uvg.yaml at 250 Hz, 3 steps: lockstep in a process each, lockstep composed,
    realtime composed. Composition changes no number of a lockstep run; the realtime run
    walks the same steps, and holding a late command for one more period changes COT
    by far less than 1 % (the bound asked of realtime at 250 Hz)."""
    params = write_file(tmp_path, "uvg250.yaml")
    # What this run shows is the walk and its figures, not the misses a loaded neighbour
    # causes (at most 1 of its ~500 deadlines would be within the default bound; the
    # bound's verdict is tested on the summary's counts below): no bound here.
    data = yaml.safe_load(params.read_text())
    data["biped_sim"]["ros__parameters"]["max_missed_fraction"] = 1.0
    params.write_text(yaml.safe_dump(data))
    lockstep = uvg_ros_run(params, tmp_path / "lockstep.mcap", domain_id)
    composed = uvg_ros_run(params, tmp_path / "composed.mcap", domain_id, "--compose")
    realtime = uvg_ros_run(params, tmp_path / "realtime.mcap", domain_id, "--compose",
                           "--mode", "realtime")

    assert (lockstep["mode"], lockstep["layout"]) == ("lockstep", "separate")
    assert (composed["mode"], composed["layout"]) == ("lockstep", "composed")
    assert (realtime["mode"], realtime["layout"]) == ("realtime", "composed")
    assert set(composed["exit_codes"]) == {"biped_sim", "cot_monitor", "recorder"}
    # The same walk. Not bit for bit: two runs in a row have differed by ~1e-12 s in
    # sim_time (cause not found yet; the integrator's rtol is 1e-9), so equal to 1e-9.
    assert composed["steps"] == lockstep["steps"]
    for key in ("sim_time_s", "speed_mps", "cot"):
        assert composed[key] == pytest.approx(lockstep[key], rel=1e-9), key
    held = {name: len(held_torques(tmp_path / f"{name}.mcap"))
            for name in ("lockstep", "composed", "realtime")}
    assert held["composed"] == held["lockstep"] > 0
    assert lockstep["missed_deadlines"] == lockstep["deadlines"] == lockstep["overruns"] == 0
    assert lockstep["tick_jitter_p50_s"] is None and lockstep["reply_latency_p50_s"] is None
    assert 0.0 < lockstep["startup_s"] < lockstep["wall_time_s"]

    # SCHED_FIFO 50 (config/uvg.yaml) for the loop in realtime only, where it is allowed
    assert lockstep["realtime_priority"] == composed["realtime_priority"] == 0
    assert lockstep["node_priorities"] == {"recorder": 0, "cot_monitor": 0,
                                           "uvg_controller": 0}
    assert realtime["realtime_priority"] == (50 if fifo_allowed() else 0)
    assert realtime["node_priorities"] == {"recorder": 0, "cot_monitor": 0}
    # and short scheduler slices (sched_slice_us 100) for the controller in lockstep,
    # where the kernel shows them; the bookkeeping keeps the kernel's
    slices = lockstep["node_slices_us"]
    assert set(slices) == {"recorder", "cot_monitor", "uvg_controller"}
    if slices["uvg_controller"] is not None:
        assert slices["uvg_controller"] == 100
        assert slices["recorder"] != 100 and slices["cot_monitor"] != 100

    assert realtime["status"] == "done" and realtime["steps"] == 3
    assert realtime["cot"] == pytest.approx(lockstep["cot"], rel=0.01)
    # every state but the last had a deadline: one per applied command
    applied = held["realtime"]
    assert realtime["deadlines"] == applied
    assert 0 <= realtime["missed_deadlines"] <= realtime["deadlines"]
    assert 0 <= realtime["late_replies"] <= realtime["deadlines"]
    assert realtime["overruns"] >= 0
    for name in ("tick_jitter", "reply_latency"):
        p50, p99 = realtime[f"{name}_p50_s"], realtime[f"{name}_p99_s"]
        assert 0.0 <= p50 <= p99 < realtime["wall_time_s"], name
    # one control period per applied command (the last one ends at the heelstrike)
    assert (applied - 1) * 0.004 < realtime["sim_time_s"] <= applied * 0.004 + 1e-9


@pytest.mark.parametrize(("priority", "line"), [
    (50, "  scheduling: SCHED_FIFO 50"),
    (0, "  scheduling: normal (no realtime_priority, or refused: the logs say)")])
def test_the_summary_of_a_realtime_run_says_how_it_was_scheduled(capsys, priority, line):
    from uvg_ros_msgs.msg import SimStatus

    from uvg_ros.ros.launch import summary as run_summary

    final = SimStatus(status="done", realtime=True, deadlines=9, missed_deadlines=1,
                      late_replies=0, jitter_p50_us=-3, reply_p50_us=250,
                      realtime_priority=priority)
    summary = {"status": "done", "detail": "3 steps", "steps": 3, "sim_time_s": 1.0,
               "wall_time_s": 2.0, "controller": "uvg", "domain_id": 5, "speed_mps": 0.3,
               "cot": 0.011, "rejected_commands": 0, "missed_deadlines": 1, "bag": None,
               "logs": "/tmp/x.logs", "layout": "separate",
               **run_summary.realtime_figures("realtime", final)}
    run_summary.print_summary(summary)
    printed = capsys.readouterr().out.splitlines()
    assert summary["realtime_priority"] == priority
    assert summary["tick_jitter_p50_s"] == pytest.approx(-3e-6)  # an early tick is early
    assert summary["reply_latency_p50_s"] == pytest.approx(250e-6)
    assert printed[printed.index(line) - 1].startswith("  realtime (separate): 1 of 9 ")
    run_summary.print_summary({**summary, **run_summary.realtime_figures("lockstep", final)})
    assert "scheduling" not in capsys.readouterr().out


def test_a_periodic_status_gives_the_deadlines_so_far_and_no_percentiles():
    """The percentiles and late replies of a realtime run come with its final status
    only; a periodic one's -1 is "not yet", never a figure."""
    from uvg_ros_msgs.msg import SimStatus

    from uvg_ros.ros.launch import summary as run_summary

    periodic = SimStatus(status="running", realtime=True, deadlines=7, overruns=2,
                         late_replies=-1, jitter_p50_us=-1, reply_p99_us=-1)
    figures = run_summary.realtime_figures("realtime", periodic)
    assert (figures["deadlines"], figures["overruns"]) == (7, 2)
    assert figures["late_replies"] is None and figures["tick_jitter_p50_s"] is None
    assert figures["reply_latency_p99_s"] is None
    assert run_summary.realtime_figures("realtime", None)["deadlines"] == 0


def test_a_realtime_run_above_its_missed_deadline_bound_has_that_problem():
    """biped_sim.max_missed_fraction (default 0.002, the documented 0.20 % at 1 kHz):
    13 misses of 6555 deadlines (0.198 %) pass, 14 (0.214 %) are the run's problem, so
    it ends failed, exit 1; lockstep and periodic counts are never judged."""
    from types import SimpleNamespace

    from uvg_ros_msgs.msg import SimStatus

    from uvg_ros.ros.launch import summary as run_summary

    assert describe_run(UVG).run_file.values["biped_sim"]["max_missed_fraction"] == 0.002

    def problems(mode, missed, status="done", bound=0.002):
        launch = SimpleNamespace(
            stop_signal="", early_exit="", foreign=[], killed=set(), bag=Path("none"),
            run_file=SimpleNamespace(values={"biped_sim": {
                "mode": mode, "max_missed_fraction": bound}}))
        st = SimStatus(status=status, realtime=mode == "realtime", deadlines=6555,
                       missed_deadlines=missed)
        return run_summary.problems_of(launch, "", "done", {}, st, 10, 10, {
            "recorded": None, "published": None, "batches": None,
            "batches_recorded": None})

    assert problems("realtime", 13) == []
    assert problems("realtime", 14) == [
        "realtime: 14 of 6555 deadlines missed (0.21 %), above "
        "biped_sim.max_missed_fraction 0.002 (0.20 %)"]
    assert problems("realtime", 14, bound=0.01) == []
    assert problems("realtime", 0, bound=0.0) == []
    assert problems("realtime", 1, bound=0.0) != []
    assert problems("lockstep", 500) == []
    assert problems("realtime", 500, status="running") == []
