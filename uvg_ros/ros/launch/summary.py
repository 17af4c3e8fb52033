"""The summary of a run: its status and problems from the typed ``SimStatus`` and the
nodes' exit codes, messages recorded against published, the realtime figures, and the
text ``uvg-ros run`` prints."""

from __future__ import annotations

import math
from pathlib import Path

from uvg_ros.ros import topics
from uvg_ros.ros.bag import BagError, BagReader
from uvg_ros.ros.bag.phases import phase_lines, run_phases
from uvg_ros.ros.launch.supervision import DEFAULT_GRACE_S, GRACE_S, exit_text
from uvg_ros.ros.node_params import MODES_CONTROLLER
from uvg_ros.ros.run_description import NODE_EXIT_RUN_FAILED


def summarize(launch, outcome, codes, wall, domain) -> dict:
    """The summary of the run ``launch`` (a ``launcher.Launch``) watched: status, problems,
    figures, counts recorded against published."""
    st = launch.status
    status = st.status if st is not None else None
    if launch.stop_signal:
        status = "interrupted"
    elif outcome:
        status = "error" if status in (None, "running", "interrupted") else status
    elif status in (None, "running"):  # it died before it could say how the run ended
        status = "error"
        outcome = f"biped_sim ended ({exit_text(codes.get('biped_sim'))}) without a " \
            "final status" + launch.reason_of("biped_sim")
        launch.early_exit = "biped_sim"
    counts = _recorded_counts(launch.bag)
    # Only a final status counts what was sent in all (a periodic one is a snapshot).
    final = st if st is not None and st.status != "running" else None
    published = int(final.views_published) if final is not None else None
    recorded = counts.get(topics.JOINT_STATES.name) if counts else None
    states = {"published": (int(final.states_published + final.resends)
                            if final is not None else None),
              "recorded": counts.get(topics.BIPED_STATE.name) if counts else None,
              "batches": int(final.batches_published) if final is not None else None,
              "batches_recorded": (counts.get(topics.BIPED_STATE_BATCH.name)
                                   if counts else None)}
    r = launch.report
    lost = published - recorded if published is not None and recorded is not None else None
    problems = problems_of(launch, outcome, status, codes, st, recorded, published, states)
    if status == "done" and problems:
        status = "failed"
    return {
        "status": status,
        "problems": problems,
        "detail": outcome or (st.detail if st is not None else ""),
        "steps": int(st.steps_completed) if st is not None else launch.heelstrikes,
        "sim_time_s": float(st.sim_time) if st is not None else math.nan,
        "speed_mps": _speed(r, launch.step_periods),
        "cot": float(r.cumulative_cot) if r is not None else math.nan,
        "rejected_commands": int(st.rejected_commands) if st is not None else 0,
        "missed_deadlines": int(st.missed_deadlines) if st is not None else 0,
        **realtime_figures(launch.run_file.values["biped_sim"]["mode"], st),
        "layout": "composed" if launch.description.composed else "separate",
        # the other processes' SCHED_FIFO priorities, read at the run's end (0: none)
        "node_priorities": launch.priorities,
        # and their scheduler slices (us; the loop's: sched_slice_us without FIFO)
        "node_slices_us": launch.slices,
        "startup_s": _startup(st),
        "bag": str(launch.bag) if launch.bag.exists() else None,
        "logs": str(launch.logs),
        "recorded": counts,
        "joint_states_published": published,
        "joint_states_lost": lost,
        "biped_states_published": states["published"],
        "state_batches_published": states["batches"],
        "exit_codes": codes,
        "controller": launch.run_file.controller,
        "params": str(launch.run_file.path),
        "domain_id": domain,
        "wall_time_s": wall,
        **wall_split(launch.begun, launch.loop_started, launch.loop_ended, launch.finished,
                     float(st.sim_time) if st is not None else math.nan),
        **commanded_figures(launch, counts),
    }


def commanded_figures(launch, counts) -> dict:
    """A run with the mode manager: its ``phases`` and ``final_speed`` from the bag
    (``bag.phases.run_phases``; None without a complete bag) and the refused commands."""
    if launch.run_file.controller != MODES_CONTROLLER:
        return {}
    try:
        figures = run_phases(launch.bag) if counts else None
    except BagError:
        figures = None
    return figures or {"phases": None, "final_speed": None, "refused": None}

def problems_of(launch, outcome, status, codes, st, recorded, published,
                states) -> list[str]:
    """Why the run is not to be trusted (or not done), one line each."""
    problems = [outcome] if outcome and not launch.stop_signal else []
    for node, code in codes.items():
        if code in (0, None) or node == launch.early_exit:
            continue
        if node == "biped_sim" and code == NODE_EXIT_RUN_FAILED and status not in (
                "done", "interrupted", "error"):
            continue  # the failure or timeout the status reports
        if problems and launch.interrupted_starting(node, code):
            continue  # still starting when the failed run was stopped: no reason
        if node in launch.killed:
            # Still starting when a run that already failed was stopped: a
            # consequence of the reason above, not a reason of its own.
            if not problems:
                problems.append(f"{node} did not stop within "
                                f"{GRACE_S.get(node, DEFAULT_GRACE_S):g} s of SIGINT "
                                "(killed)")
            continue
        problems.append(f"{node} exited ({exit_text(code)})" + launch.reason_of(node))
    problems += launch.foreign
    biped_sim = launch.run_file.values["biped_sim"]
    if (missed := missed_deadlines_problem(biped_sim["mode"], st,
                                           biped_sim["max_missed_fraction"])):
        problems.append(missed)
    foreign = int(st.foreign_rejected) if st is not None else 0
    if foreign:
        problems.append(f"biped_sim rejected {foreign} effort command(s) from publishers "
                        "that are not the run's controller")
    for what, got, sent in (("joint states", recorded, published),
                            ("biped states", states["recorded"], states["published"]),
                            ("state batches", states["batches_recorded"],
                             states["batches"])):
        if got is None or sent is None or got == sent:
            continue
        problems.append(f"{what} lost: {got} recorded of {sent} published"
                        if got < sent else
                        f"more {what} recorded ({got}) than biped_sim published "
                        f"({sent}): another publisher")
    if recorded is None and not problems and status != "interrupted":
        problems.append(f"no complete recording in {launch.bag}")
    return problems


def wall_split(begun: float, loop_started: float | None, loop_ended: float | None,
               finished: float | None, sim_time: float) -> dict:
    """Where a run's wall time went (monotonic seconds of its phases): ``startup_wall_s``
    from the command's start (its checks, the domain, the nodes' start, their discovery,
    biped_sim's start-up) until biped_sim's run started, as the launcher heard it (within
    its 0.05 s spin); ``loop_wall_s`` from there until biped_sim ended or the run was
    stopped; ``teardown_wall_s`` from there until the summary (the nodes stopped, the
    bag closed). ``loop_sim_per_wall``: simulated seconds per wall second of the loop.
    None where a phase never came (a run that never started)."""
    def span(a, b):
        return None if a is None or b is None else round(b - a, 3)

    loop = span(loop_started, loop_ended)
    rate = sim_time / loop if loop and math.isfinite(sim_time) else None
    return {"startup_wall_s": span(begun, loop_started if loop_started is not None
                                   else loop_ended),
            "loop_wall_s": loop, "teardown_wall_s": span(loop_ended, finished),
            "loop_sim_per_wall": None if rate is None else round(rate, 4)}


def missed_deadlines_problem(mode: str, status, bound: float) -> str | None:
    """The problem of a realtime run whose final ``status`` (a ``SimStatus``) counts more
    missed deadlines than the fraction ``bound`` of its deadlines (None: within it, not
    realtime, or no final count)."""
    if mode != "realtime" or status is None or status.status == "running":
        return None
    deadlines, missed = int(status.deadlines), int(status.missed_deadlines)
    if deadlines <= 0 or missed <= bound * deadlines:
        return None
    return (f"realtime: {missed} of {deadlines} deadlines missed ({100 * missed / deadlines:.2f}"
            f" %), above biped_sim.max_missed_fraction {bound:g} ({100 * bound:.2f} %)")


def _startup(status) -> float | None:
    """Seconds from biped_sim's process start to its first state (None if unknown)."""
    if status is None or not math.isfinite(status.startup_s):
        return None
    return round(float(status.startup_s), 3)  # /proc's clock ticks: ms say all there is


def realtime_figures(mode: str, status) -> dict:
    """The mode and biped_sim's realtime counts (``SimStatus``, see nodes.biped_sim):
    states with a deadline, overruns, replies later than a period, tick jitter and reply
    latency p50/p99 (s); None where the run has none (lockstep, no ticks, no status, a
    periodic status)."""
    realtime = mode == "realtime"
    final = status is not None and status.status != "running"
    figures = realtime and final  # the percentiles come with the final status only

    def seconds(us):
        return us * 1e-6 if figures else None

    def count(value):
        return int(value) if status is not None and value >= 0 else None

    return {"mode": mode,
            "deadlines": count(status.deadlines) if realtime and status else 0,
            "overruns": int(status.overruns) if realtime and status else 0,
            "late_replies": (count(status.late_replies) if realtime and final else
                             (None if realtime else 0)),
            "tick_jitter_p50_s": seconds(status.jitter_p50_us) if status else None,
            "tick_jitter_p99_s": seconds(status.jitter_p99_us) if status else None,
            "reply_latency_p50_s": seconds(status.reply_p50_us) if status else None,
            "reply_latency_p99_s": seconds(status.reply_p99_us) if status else None,
            # SCHED_FIFO priority biped_sim's process got (0: the normal scheduler)
            "realtime_priority": int(status.realtime_priority) if status else 0}


def _speed(report, periods: dict) -> float:
    """Hip advance over the reported steps / their duration (m/s)."""
    if report is None:
        return math.nan
    duration = sum(p for i, p in periods.items() if i <= report.step_index)
    return report.cumulative_distance / duration if duration > 0 else math.nan


def _recorded_counts(bag: Path) -> dict | None:
    """Messages per topic in the bag (None if there is no complete, readable file)."""
    if not bag.exists():
        return None
    try:
        info = BagReader(bag).info
    except BagError:
        return None
    return None if info.truncated else dict(info.counts)


def print_summary(s: dict):
    def num(x, spec):
        return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) \
            else format(x, spec)

    print(f"run: {s['status']}" + (f" ({s['detail']})" if s["detail"] else ""))
    print(f"  steps {s['steps']}, {num(s['sim_time_s'], '.3f')} s simulated in "
          f"{s['wall_time_s']:.1f} s, controller {s['controller']}, domain {s['domain_id']}")
    if s.get("loop_wall_s") is not None:
        print(f"  wall: start-up {num(s['startup_wall_s'], '.2f')} s, loop "
              f"{s['loop_wall_s']:.2f} s ({num(s['loop_sim_per_wall'], '.3f')} s simulated "
              f"per s), teardown {num(s['teardown_wall_s'], '.2f')} s")
    print(f"  speed {num(s['speed_mps'], '.4f')} m/s, COT {num(s['cot'], '.5f')}")
    print(f"  commands rejected {s['rejected_commands']}, missed deadlines "
          f"{s['missed_deadlines']}")
    if s["mode"] == "realtime":
        def us(x):
            return "n/a" if x is None else f"{1e6 * x:.0f} us"
        print(f"  realtime ({s['layout']}): {s['missed_deadlines']} of {s['deadlines']} "
              f"deadlines missed, {s['overruns']} overruns, tick jitter p50 "
              f"{us(s['tick_jitter_p50_s'])} p99 {us(s['tick_jitter_p99_s'])}, reply p50 "
              f"{us(s['reply_latency_p50_s'])} p99 {us(s['reply_latency_p99_s'])}")
        priority = s["realtime_priority"]
        print("  scheduling: " + (f"SCHED_FIFO {priority}" if priority else
                                  "normal (no realtime_priority, or refused: the logs say)"))
    if s["bag"]:
        lost = s["joint_states_lost"]
        print(f"  bag {s['bag']} (joint states: {num(s['joint_states_published'], 'd')} "
              f"published, {num(lost, 'd')} lost)")
    if s.get("phases"):
        for line in phase_lines(s["phases"]):
            print(line)
        print(f"  final speed {num(s['final_speed'], '.4f')} m/s; refused: "
              + ("; ".join(r["reason"] for r in s["refused"]) or "none"))
    print(f"  logs {s['logs']}")  # the problems go to stderr, one line each (run)
