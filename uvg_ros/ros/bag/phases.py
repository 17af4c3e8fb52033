"""A run's phases (standing, initiation, change, steady, stopping) from its recording.

The mode manager's decisions are in the bag (``/mode_change``, ``ModeChange``): the
first message names the mode the run starts in, each later one that is not a refusal a
switch or a speed change, at the heelstrike it took effect on. Phases refine them as
``control.modes`` says: walking is ``change`` from a speed change (or from initiation)
until the first step whose mean speed is within ``settle_tolerance`` of the target,
then ``steady``; a run that starts on UVG's cycle starts ``steady``. A step's mean
speed is the hip's advance over it divided by its period, from the heelstrikes on
``/gait_events`` (the first step from the first state's hip), as the library's
commanded walk measures it (``gait.commands.StepRecord``).

Two sets of figures per phase: ``step_figures`` from the COT monitor's ``/cot_report``
(steps, energy, distance, COT: what ``uvg-ros run --json`` reports, read from the small
topics alone), and ``metrics.phases.phase_metrics`` from the states and torques (peak
torques too: ``uvg-ros analyze``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from uvg_ros.control.modes import CHANGE, INITIATION, STANDING, STEADY, STOPPING, WALKING, Phase
from uvg_ros.ros import topics
from uvg_ros.ros.bag.reader import BagReader

#: The topics the phases need, and those the step figures add.
PHASE_TOPICS = (topics.MODE_CHANGE.name, topics.GAIT_EVENTS.name)
STEP_TOPICS = (topics.COT_REPORT.name,)
#: A step's speed within this fraction of the target ends a change phase (the mode
#: manager's default, ``control.modes.ModeMachine.settle_tolerance``).
SETTLE_TOLERANCE = 0.01
#: A switch stamped within this long after the heelstrike of its step took effect on
#: it (its stamp is the first state's after the impact, a control period later at most;
#: a switch from standing comes at its own time).
SNAP_S = 0.05


@dataclass(frozen=True)
class Strike:
    """A heelstrike: sim time (s), steps completed with it, the step's mean speed."""

    time_s: float
    steps: int
    speed: float


def _s(stamp) -> float:
    return (int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)) * 1e-9


def strikes_of(events, start_hip_x: float) -> list[Strike]:
    """The heelstrikes of ``events`` (GaitEvent messages, in order) with their steps'
    mean speeds; ``start_hip_x``: the hip at the run's first state."""
    out, hip = [], start_hip_x
    for e in events:
        if e.event != "heelstrike":
            continue
        speed = (e.hip_x - hip) / e.step_period if e.step_period > 0 else math.nan
        out.append(Strike(_s(e.header.stamp), int(e.step_index) + 1, float(speed)))
        hip = e.hip_x
    return out


def phases_of(mode_changes, strikes: list[Strike], end_s: float, end_step: int,
              settle_tolerance: float = SETTLE_TOLERANCE) -> list[Phase]:
    """The run's phases from its ModeChange messages (in order) and heelstrikes, the
    last closed at (``end_s``, ``end_step``). A switch at ``step_index`` k begins at the
    heelstrike that completed step k when it is stamped within ``SNAP_S`` after it.
    Empty without a first ModeChange."""
    decisions = [m for m in mode_changes if not m.refused]
    if not decisions:
        return []
    first = decisions[0]
    phases = [Phase(STEADY if first.mode == WALKING else first.mode, _s(first.header.stamp),
                    int(first.step_index), float(first.target_speed))]
    strike_at = {s.steps: s for s in strikes}

    def begin(name, time_s, step, target):
        last = phases[-1]
        last.end_s, last.end_step = time_s, step
        phases.append(Phase(name, time_s, step, target))

    pending = list(decisions[1:])
    for strike in [*strikes, None]:
        # the switches that took effect up to this heelstrike (before its own settling)
        while pending and (strike is None or pending[0].step_index < strike.steps):
            switch = pending.pop(0)
            at = _s(switch.header.stamp)
            strike_then = strike_at.get(int(switch.step_index))
            if strike_then is not None and 0 <= at - strike_then.time_s < SNAP_S:
                at = strike_then.time_s
            step = int(switch.step_index)
            begin(CHANGE if switch.mode == WALKING else switch.mode, at, step,
                  float(switch.target_speed))
        if strike is None:
            break
        last = phases[-1]
        if last.name == CHANGE and last.target_speed > 0 and \
                abs(strike.speed - last.target_speed) <= settle_tolerance * last.target_speed:
            begin(STEADY, strike.time_s, strike.steps, last.target_speed)
    last = phases[-1]
    last.end_s, last.end_step = end_s, end_step
    return phases


def step_figures(phases: list[Phase], reports, weight: float | None = None) -> list[dict]:
    """Per phase: mode, start, end (s), steps, target speed, and from the /cot_report
    messages of its steps the energy (J), distance (m) and COT (energy over M g distance,
    M g = ``weight`` or taken from a report; NaN without distance)."""
    by_step = {int(r.step_index): r for r in reports}
    out = []
    for p in phases:
        steps = range(p.start_step, p.end_step if p.end_step is not None else p.start_step)
        energy = sum(by_step[i].step_energy for i in steps if i in by_step)
        distance = sum(by_step[i].step_distance for i in steps if i in by_step)
        w = weight if weight is not None else _weight(reports)
        out.append({"mode": p.name, "start": p.start_s, "end": p.end_s,
                    "steps": p.steps or 0, "target_speed": p.target_speed,
                    "energy_j": float(energy), "distance_m": float(distance),
                    "cot": float(energy / (w * distance)) if distance > 0 and w else math.nan})
    return out


def _weight(reports) -> float | None:
    """M g from a report (cumulative energy over cumulative COT x distance)."""
    for r in reports:
        if r.cumulative_cot > 0 and r.cumulative_distance > 0:
            return r.cumulative_energy / (r.cumulative_cot * r.cumulative_distance)
    return None


def final_speed(phases: list[Phase], strikes: list[Strike]) -> float | None:
    """0 when the run ended standing; else the last step's mean speed (None: no step)."""
    if phases and phases[-1].name == STANDING:
        return 0.0
    return strikes[-1].speed if strikes else None


def run_phases(bag) -> dict | None:
    """``phases`` (``step_figures``) and ``final_speed`` of a run's bag, read from its
    small topics (``/mode_change``, ``/gait_events``, ``/cot_report``) and first state;
    None when the bag has no ModeChange (a run without the mode manager)."""
    reader = BagReader(bag)
    if not reader.info.counts.get(topics.MODE_CHANGE.name):
        return None
    changes, events, reports = [], [], []
    for m in reader.messages([*PHASE_TOPICS, *STEP_TOPICS]):
        {topics.MODE_CHANGE.name: changes, topics.GAIT_EVENTS.name: events,
         topics.COT_REPORT.name: reports}[m.topic].append(m.message)
    first = next(iter(reader.messages([topics.BIPED_STATE_BATCH.name])), None)
    start_hip = float(first.message.states[0].position[0]) if first is not None else math.nan
    strikes = strikes_of(events, start_hip)
    end = next((e for e in reversed(events) if e.event != "heelstrike"), None)
    end_s = _s(end.header.stamp) if end is not None else (strikes[-1].time_s if strikes
                                                          else 0.0)
    phases = phases_of(changes, strikes, end_s, len(strikes))
    return {"phases": step_figures(phases, reports),
            "final_speed": final_speed(phases, strikes),
            "refused": [{"time": _s(m.header.stamp), "reason": m.reason}
                        for m in changes if m.refused]}


def analyze_phases(reader: BagReader, series: dict, model) -> list[dict] | None:
    """``uvg-ros analyze``'s phases: ``metrics.phases.phase_metrics`` over the recorded
    states and the torques held (``series``: analyze's samples), as dicts whose first
    keys are mode, start, end, steps, cot; None without /mode_change. The heelstrikes'
    (time, step mean speed) go into ``series["strikes"]`` (``plot_speed_and_mode``)."""
    import numpy as np

    from uvg_ros.metrics.phases import phase_metrics

    if not reader.info.counts.get(topics.MODE_CHANGE.name):
        return None
    changes, events = [], []
    for m in reader.messages(list(PHASE_TOPICS)):
        (changes if m.topic == topics.MODE_CHANGE.name else events).append(m.message)
    t, q = series["t"], series["q"]
    strikes = strikes_of(events, float(q[0, 0]) if len(q) else math.nan)
    end = next((e for e in reversed(events) if e.event != "heelstrike"), None)
    end_s = _s(end.header.stamp) if end is not None else (float(t[-1]) if len(t) else 0.0)
    phases = phases_of(changes, strikes, end_s, len(strikes))
    series["strikes"] = [(s.time_s, s.speed) for s in strikes]  # for the speed figure
    tau_t = series["tau_t"]
    hip_x = np.interp(tau_t, t, q[:, 0]) if len(t) else np.zeros(0)
    metrics = phase_metrics(tau_t, series["tau"], series["omega"], hip_x, phases,
                            model.params.total_mass, model.params.gravity)
    return [{"mode": m.name, "start": m.start_s, "end": m.end_s, "steps": m.steps,
             "cot": m.cot, **{k: v for k, v in m.to_dict().items()
                              if k not in ("name", "start_s", "end_s", "steps", "cot")}}
            for m in metrics]


def phase_lines(phases: list[dict]) -> list[str]:
    """One line per phase, for people."""
    lines = []
    for p in phases:
        cot = "n/a" if p["cot"] is None or not math.isfinite(p["cot"]) else f"{p['cot']:.5f}"
        peak = p.get("peak_torque_nm")
        lines.append(f"  phase {p['mode']:10s} {p['start']:7.3f} .. {p['end']:7.3f} s, "
                     f"{p['steps']:3d} steps, target {p['target_speed']:.3f} m/s, COT {cot}, "
                     f"energy {p['energy_j']:.3f} J"
                     + (f", peak |tau| {max(peak):.2f} N m" if peak else ""))
    return lines


#: Phase colours of the speed-and-mode figure, and the modes' order on its lower axis.
PHASE_COLOURS = {STANDING: "tab:grey", INITIATION: "tab:orange", CHANGE: "tab:red",
                 STEADY: "tab:green", STOPPING: "tab:purple"}
MODE_ORDER = (STANDING, INITIATION, CHANGE, STEADY, STOPPING)


def plot_speed_and_mode(result: dict, path, plt) -> Path:
    """``path`` (PNG): above, the hip's horizontal rate, each step's mean speed and the
    commanded speed against sim time over the phases' spans; below, the phase."""
    s, phases = result["_series"], result["phases"]
    fig, (top, low) = plt.subplots(2, 1, figsize=(9, 5), sharex=True,
                                   gridspec_kw={"height_ratios": [3, 1]})
    top.plot(s["t"], s["dq"][:, 0], lw=0.5, color="0.6", label="hip rate")
    if s.get("strikes"):
        t, v = zip(*s["strikes"], strict=True)
        top.plot(t, v, "o", ms=3, color="k", label="step mean speed")
    for p in phases:
        colour = PHASE_COLOURS.get(p["mode"], "tab:blue")
        top.axvspan(p["start"], p["end"], color=colour, alpha=0.12, lw=0)
        top.plot([p["start"], p["end"]], [p["target_speed"]] * 2, color=colour, lw=2)
        low.plot([p["start"], p["end"]], [MODE_ORDER.index(p["mode"])] * 2, color=colour,
                 lw=6, solid_capstyle="butt")
    top.set_ylabel("speed (m/s)")
    top.legend(loc="lower right", fontsize=8)
    top.set_title(f"speed and mode: {result['design']} (commanded: the phases' bars)")
    low.set_yticks(range(len(MODE_ORDER)), MODE_ORDER)
    low.set_xlabel("sim time (s)")
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
