"""Offline analysis of a run's MCAP recording (no ROS graph, no rclpy).

``analyze(path)`` reads the bag with ``uvg_ros.ros.bag.BagReader`` and recomputes, from
the recorded messages alone:

* steps and speed, from ``/gait_events`` and the first state;
* eq. 25 COT per step and in total, by running ``CotStream`` (the COT monitor's own
  code) on the states (and the torques held, their ``effort``; in recordings older than
  that field, ``/applied_effort``) and the heelstrikes, and the largest
  difference to the monitor's recorded ``/cot_report`` figures;
* the torso's angle range and each motor's torque range;
* the final ``/sim_status`` and the recorder's counts.

The states come from ``/biped_state_batch`` (what the recorder records by default) and
from ``/biped_state`` (recordings made before the batches, or that asked for it): a
state in both counts once (its stamp is its key).

The biped design comes from the bag's ``uvg_ros_biped`` metadata (written by the
recorder) or from ``biped=``. A bag cut short by a crash is analysed up to its last
complete message, and the result says so (``truncated``).

A topic is *missing* when the bag holds no message on it and the recorder's counts
(metadata ``uvg_ros_recorder``) do not show it as recorded; a topic the recorder
subscribed to and got nothing on is recorded and empty (a run that fell before its
first step has no ``/cot_report``). The figures a missing topic feeds (``NEEDS``) are
``None`` and listed in ``unavailable``, never a 0; the command warns on stderr, one
line per missing topic, and exits ``PARTIAL`` (3) unless ``--allow-partial``.

``--window SETTLE,STEPS`` adds ``window``: the COT over steps SETTLE+1 .. SETTLE+STEPS
(total motor energy over M g times total distance of those steps, the window
``gait.nmpc_walk.cot_window`` takes of a library walk).

``--plot DIR`` writes Figs. 5-7-style figures: ``phase.png`` (joint angle vs rate),
``torques.png`` (motor torques vs time), ``power.png`` (motor power |tau omega|), and
for a run with the mode manager ``speed_mode.png`` (speed and phase against time).

A run with the mode manager (``/mode_change``) also gets ``phases``
(``bag.phases.analyze_phases``).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from uvg_ros import progress
from uvg_ros.errors import UvgError
from uvg_ros.io.jsonsafe import plain
from uvg_ros.metrics.cot_stream import CotStream
from uvg_ros.model import params as biped_params
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import MOTOR_NAMES, coordinate_names
from uvg_ros.ros import topics
from uvg_ros.ros.bag import BIPED_METADATA, BagError, BagReader, state_batch
from uvg_ros.ros.bag import phases as bag_phases
from uvg_ros.ros.output_paths import check_directory

#: Exit code of ``uvg-ros analyze`` when a topic is missing and --allow-partial is not given.
PARTIAL = 3
#: Metadata record of the recorder's counts; key ``received <topic>`` per recorded topic.
RECORDER_METADATA = "uvg_ros_recorder"

_BS, _AE, _GE = topics.BIPED_STATE.name, topics.LEGACY_APPLIED_EFFORT, topics.GAIT_EVENTS.name
_CR, _SS, _BB = topics.COT_REPORT.name, topics.SIM_STATUS.name, topics.BIPED_STATE_BATCH.name
#: The topics the analysis reads, and what each figure is computed from (_BB: the states,
#: from /biped_state_batch or, in older recordings, /biped_state).
TOPICS = (_BS, _BB, _AE, _GE, _CR, _SS)
NEEDS = {
    "status": (_SS,), "status_detail": (_SS,),
    "steps": (_GE,), "end_event": (_GE,),
    "sim_time_s": (_BB,),
    "speed_mps": (_BB, _GE),
    # COT needs the state (power, hip x), the torques and the heelstrikes that close steps.
    "cot": (_BB, _AE, _GE), "energy_j": (_BB, _AE, _GE), "distance_m": (_BB, _AE, _GE),
    "per_step": (_BB, _AE, _GE),
    "monitor_cot": (_CR,),
    "monitor_max_abs_diff": (_CR, _BB, _AE, _GE),
    # Torques are taken at the recorded states (the power plot pairs them with rates).
    "torque_range_nm": (_AE, _BB),
    "torso_range_deg": (_BB,),
}


def missing_topics(info, torques_in_states: bool = True) -> list[str]:
    """The topics of ``TOPICS`` the recording lacks (see the module docstring). The torques'
    topic /applied_effort counts only for a recording whose states do not carry them
    (``torques_in_states`` False: made before BipedState had ``effort``)."""
    recorded = info.metadata.get(RECORDER_METADATA, {})

    def present(topic):
        return bool(info.counts.get(topic)) or f"received {topic}" in recorded

    # The states: in either topic; named, when neither has them, by the one the stack records.
    missing = [] if present(_BS) or present(_BB) else [_BB]
    others = [t for t in TOPICS if t not in (_BS, _BB) and (t != _AE or not torques_in_states)]
    return missing + [t for t in others if not present(t)]


def _ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _motor_columns(names) -> list:
    """For each of MOTOR_NAMES, its column among ``names`` (None if absent: NaN)."""
    names = list(names)
    return [names.index(n) if n in names else None for n in MOTOR_NAMES]


def _by_motor(effort: np.ndarray, names) -> np.ndarray:
    """Torques (N, 4) in MOTOR_NAMES order from rows (N, len(names)) of ``names`` (NaN
    where a motor is absent)."""
    out = np.full((len(effort), len(MOTOR_NAMES)), math.nan)
    for i, col in enumerate(_motor_columns(names)):
        if col is not None and col < effort.shape[1]:
            out[:, i] = effort[:, col]
    return out


def _design(reader: BagReader, biped):
    if biped is not None:
        return biped_params.load(biped)
    meta = reader.info.metadata.get(BIPED_METADATA)
    if not meta or "params_json" not in meta:
        raise BagError(f"{reader.path}: the bag holds no biped design (metadata "
                       f"{BIPED_METADATA}); give it with --biped FILE")
    return biped_params.from_dict(json.loads(meta["params_json"]), f"{reader.path} metadata")


def step_window(per_step: list[dict], weight: float, settle: int, steps: int) -> dict | None:
    """COT, energy (J), distance (m) and the step range of steps ``settle`` + 1 ..
    ``settle + steps`` of ``per_step`` (``analyze``'s, in heelstrike order), M g =
    ``weight`` N; None if the run closed fewer steps."""
    chosen = per_step[settle:settle + steps]
    if settle < 0 or steps < 1 or len(chosen) < steps:
        return None
    energy = sum(st["energy_j"] for st in chosen)
    distance = sum(st["distance_m"] for st in chosen)
    return {"cot": energy / (weight * distance), "energy_j": energy, "distance_m": distance,
            "first_step": settle + 1, "last_step": settle + steps}


def parse_window(text: str) -> tuple[int, int]:
    """``SETTLE,STEPS`` (integers, SETTLE >= 0, STEPS >= 1), else UvgError."""
    try:
        settle, steps = (int(x) for x in text.split(","))
    except ValueError:
        raise UvgError(f"--window {text}: expected SETTLE,STEPS (two integers, e.g. "
                       "5,10)") from None
    if settle < 0 or steps < 1:
        raise UvgError(f"--window {text}: SETTLE must be >= 0 and STEPS >= 1")
    return settle, steps


class _Recorded:
    """What ``_read`` takes from a recording: the states (``states``, gathered into
    arrays by a state_batch.Collector: ``batches()``), the torques on /applied_effort
    as (places, stamps, (N, 4) by motor), gait events, COT reports, the last status, and
    whether the states carry their torques (bags recorded before that field carry them
    on /applied_effort)."""

    def __init__(self):
        self.states = state_batch.Collector()
        self.applied: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.events: list = []
        self.reports: list = []
        self.status = None
        self.torques_in_states = True


def _read(reader: BagReader) -> _Recorded:
    """Every message analyze reads (``TOPICS``) in one pass, the state batches from
    their bytes (``bag.state_batch``) when they are this package's layout, the rest
    decoded."""
    got = _Recorded()
    # a long recording reads for seconds: progress
    total = sum(n for topic, n in reader.info.counts.items() if topic in TOPICS)
    direct = _batches_read_directly(reader)
    # The torques a state carries and those of /applied_effort for the same stamp: the
    # later read counts, the batches read from their bytes counting as read first.
    applied_after = 1 << 62 if direct else 0
    with progress.bar(f"analyze: reading {reader.path.name}", total or None,
                      "messages") as shown:
        for m in reader.messages(TOPICS, undecoded=[_BB] if direct else []):
            shown.advance()
            msg = m.message
            if msg is None:
                try:
                    got.states.add(m.data)
                except ValueError as err:
                    raise BagError(f"{reader.path}: {_BB}: {err}") from None
            elif m.topic in (_BS, _BB):
                states = msg.states if m.topic == _BB else (msg,)
                got.states.add_states([_state_tuple(state) for state in states])
                if states:
                    got.torques_in_states = hasattr(states[-1], "effort")  # its schema
            elif m.topic == _AE:
                got.applied.append((np.array([applied_after + got.states.states]),
                                    np.array([_ns(msg.header.stamp)], np.int64),
                                    _by_motor(np.array([msg.effort]), msg.name)))
            elif m.topic == _GE:
                got.events.append(msg)
            elif m.topic == _CR:
                got.reports.append(msg)
            else:
                got.status = msg
    return got


def _state_tuple(state) -> state_batch.State:
    """A decoded BipedState as ``state_batch.read`` gives one (no torques in a schema
    without them)."""
    held = hasattr(state, "effort")
    return (_ns(state.header.stamp), list(state.name), np.array(state.position, float),
            np.array(state.velocity, float), int(state.stance_leg),
            list(state.effort_name) if held else [],
            np.array(state.effort if held else [], float),
            _ns(state.effort_stamp) if held else 0)


def _batches_read_directly(reader: BagReader) -> bool:
    """Whether the recording's state batches are this package's layout: the first two
    read from their bytes (the first state of a run holds no torques, so the first batch
    is read state by state, the next with one view) equal what the generic decoder makes
    of them."""
    checked = 0
    for m in reader.messages([_BB]):
        try:
            if not state_batch.batch_matches(state_batch.read_arrays(m.data), m.message):
                return False
        except ValueError:
            return False
        checked += 1
        if checked == 2:
            break
    return checked > 0


def _distinct_states(batches, names: list[str], where: str, design: str):
    """(stamps, q, dq, stance): one row per distinct state in stamp order (re-sent
    states share a stamp; the first read counts), coordinates in ``names`` order."""
    stamps, places, q, dq, stance = [], [], [], [], []
    for batch in batches:
        try:
            index = [batch.names.index(n) for n in names]
        except ValueError:
            raise BagError(f"{where} names {list(batch.names)}, not the coordinates "
                           f"{names} of {design}") from None
        stamps.append(batch.stamps)
        places.append(batch.order)
        q.append(batch.position[:, index])
        dq.append(batch.velocity[:, index])
        stance.append(batch.stance)
    if not stamps:
        return (np.zeros(0, np.int64), np.zeros((0, len(names))),
                np.zeros((0, len(names))), np.zeros(0, np.int64))
    stamps_all = np.concatenate(stamps)
    order = np.lexsort((np.concatenate(places), stamps_all))  # by stamp, then as read
    _, first = np.unique(stamps_all[order], return_index=True)
    rows = order[first]
    return (stamps_all[rows], np.concatenate(q)[rows], np.concatenate(dq)[rows],
            np.concatenate(stance).astype(np.int64)[rows])


def _torques(batches, applied) -> tuple[np.ndarray, np.ndarray]:
    """(stamps, (N, 4)): the torques held from each stamp, in stamp order, from the
    states that carry them (each from its ``effort_stamps``, the state before) and
    /applied_effort (``applied``), the last read of a stamp counting."""
    parts = [(b.order[b.has_effort], b.effort_stamps[b.has_effort],
              _by_motor(b.effort[b.has_effort], b.effort_names))
             for b in batches if b.has_effort.any()] + list(applied)
    if not parts:
        return np.zeros(0, np.int64), np.zeros((0, len(MOTOR_NAMES)))
    places, stamps, tau = (np.concatenate(column) for column in zip(*parts, strict=True))
    order = np.lexsort((places, stamps))[::-1]  # by stamp, the last read first
    unique, last = np.unique(stamps[order], return_index=True)
    return unique, tau[order[last]]


def _cot_stream(model, stamps, q, dq, stance, effort_stamps, tau, strikes) -> CotStream:
    """The COT monitor's own code (``CotStream``) fed the recording's states, the
    torques held from each and the heelstrikes, as the graph's monitor is fed (its
    ``add_states``: the same figures to the bit as one state at a time). The heelstrikes
    go first: the stream's figures do not depend on the order its inputs come in, and
    with every heelstrike in, each state is taken as it comes instead of waiting in the
    stream's heap for the heelstrike after it."""
    stream = CotStream(model)
    for e in strikes:
        stream.add_heelstrike(_ns(e.header.stamp), e.step_index, e.hip_x, e.step_period)
    at = np.searchsorted(effort_stamps, stamps)
    has_tau = np.zeros(len(stamps), bool)
    inside = at < len(effort_stamps)
    has_tau[inside] = effort_stamps[at[inside]] == stamps[inside]
    rows_tau = np.zeros((len(stamps), len(MOTOR_NAMES)))
    rows_tau[has_tau] = tau[at[has_tau]]
    stream.add_states(stamps, dq, q[:, 0] if len(q) else np.zeros(0), stance, rows_tau,
                      has_tau)
    stream.flush()
    return stream


def _monitor_diff(reports, stream: CotStream) -> float | None:
    """The largest difference of the recorded /cot_report to the recomputed COT."""
    if not reports:
        return None
    recorded = {r.step_index: r.cumulative_cot for r in reports}
    diffs = [abs(recorded[r["step_index"]] - r["cumulative_cot"])
             for r in stream.reports if r["step_index"] in recorded]
    return max(diffs) if diffs else None


def analyze(path, biped=None, window: tuple[int, int] | None = None) -> dict:
    """Figures of one recorded run (see module docstring); raises BagError/UvgError.
    ``missing_topics`` lists what the bag lacks, ``unavailable`` the figures (None)
    that needed it. ``window`` (settle, steps): also ``window``, that window's COT
    (``step_window``; None if the run closed fewer steps)."""
    reader = BagReader(path)  # a file or a bag directory
    recorded = _read(reader)
    events, reports, status = recorded.events, recorded.reports, recorded.status
    info = reader.info
    design = _design(reader, biped)
    model = BipedModel(design)
    names = list(coordinate_names(model.n))
    missing = missing_topics(info, recorded.torques_in_states)

    batches = recorded.states.batches()
    stamps_q, q, dq, stance = _distinct_states(batches, names, f"{reader.path}: {_BS}",
                                               design.name)
    t = stamps_q * 1e-9
    effort_stamps, effort_tau = _torques(batches, recorded.applied)

    strikes = [e for e in events if e.event == "heelstrike"]
    stream = _cot_stream(model, stamps_q, q, dq, stance, effort_stamps, effort_tau, strikes)
    steps = [{"step_index": r["step_index"], "cot": r["step_cot"],
              "energy_j": r["step_energy"], "distance_m": r["step_distance"],
              "speed_mps": r["speed"]} for r in stream.reports]
    duration = sum(e.step_period for e in strikes)
    speed = math.nan
    if strikes and duration > 0 and len(q):
        speed = (strikes[-1].hip_x - q[0, 0]) / duration
    at_state = np.searchsorted(stamps_q, effort_stamps)  # the torques taken at a state
    at_state[at_state == len(stamps_q)] = 0
    taken = (stamps_q[at_state] == effort_stamps) if len(stamps_q) else \
        np.zeros(len(effort_stamps), bool)
    stamps, tau, tau_rows = effort_stamps[taken], effort_tau[taken], at_state[taken]
    result = {
        "bag": str(reader.path),
        "design": design.name,
        "truncated": info.truncated,
        "problem": info.problem,
        "status": status.status if status is not None else None,
        "status_detail": status.detail if status is not None else None,
        "steps": len(strikes),
        "end_event": next((e.event for e in reversed(events) if e.event != "heelstrike"), None),
        "sim_time_s": float(t[-1] - t[0]) if len(t) else math.nan,
        "speed_mps": float(speed),
        "cot": float(stream.cumulative_cot) if stream.reports else math.nan,
        # Energy and distance are summed over closed steps: none closed, nothing measured.
        "energy_j": float(stream.acc.total_energy) if stream.reports else math.nan,
        "distance_m": float(stream.acc.total_distance) if stream.reports else math.nan,
        "monitor_cot": float(reports[-1].cumulative_cot) if reports else None,
        "monitor_max_abs_diff": _monitor_diff(reports, stream),
        "per_step": steps,
        "torque_range_nm": {n: [float(tau[:, i].min()), float(tau[:, i].max())]
                            for i, n in enumerate(MOTOR_NAMES)} if len(tau) else {},
        "torso_range_deg": ([float(np.degrees(q[:, 6].min())), float(np.degrees(q[:, 6].max()))]
                            if model.has_torso and len(q) else None),
        "messages": dict(info.counts),
    }
    unavailable = [f for f, needs in NEEDS.items() if set(needs) & set(missing)
                   and (f != "torso_range_deg" or model.has_torso)]
    for figure in unavailable:
        result[figure] = None
    result["missing_topics"] = missing
    result["unavailable"] = unavailable
    if window is not None:
        weight = model.params.total_mass * model.params.gravity
        result["window"] = (None if "per_step" in unavailable
                            else step_window(steps, weight, *window))
    omega = model.joint_rates(dq[tau_rows].T).T.reshape(-1, len(MOTOR_NAMES))
    result["_series"] = {"t": t, "q": q, "dq": dq, "names": names,
                         "tau_t": stamps * 1e-9, "tau": tau, "omega": omega}
    # the mode manager's phases, when it ran (bag.phases)
    result["phases"] = bag_phases.analyze_phases(reader, result["_series"], model)
    return result


def planned_plots(result: dict, directory) -> list[Path]:
    """The plots :func:`plot` writes for ``result``: phase.png with the states, torques.png
    and power.png with the torques (the bag's topics decide)."""
    s, out = result["_series"], Path(directory)
    if not len(s["t"]):
        return []  # no states: nothing to plot (the warning names the topic)
    return [out / "phase.png"] + ([out / "torques.png", out / "power.png"]
                                  if len(s["tau"]) else []) + \
        ([out / "speed_mode.png"] if result.get("phases") else [])


def plot(result: dict, directory) -> list[Path]:
    """Write phase.png, torques.png, power.png into ``directory`` (those whose topics the
    bag holds); returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    s = result["_series"]
    written: list[Path] = []
    if not len(s["t"]):
        return written  # no states: nothing to plot (the warning names the topic)

    fig, axes = plt.subplots(1, len(s["names"]) - 2, figsize=(3.2 * (len(s["names"]) - 2), 3))
    for ax, i in zip(np.atleast_1d(axes), range(2, len(s["names"])), strict=True):
        ax.plot(np.degrees(s["q"][:, i]), np.degrees(s["dq"][:, i]), lw=0.8)
        ax.set_xlabel(f"{s['names'][i]} (deg)")
        ax.set_ylabel("rate (deg/s)")
    fig.suptitle(f"phase portrait: {result['design']}")
    fig.tight_layout()
    written.append(out / "phase.png")
    fig.savefig(written[-1], dpi=120)
    plt.close(fig)

    for name, values, label in (("torques", s["tau"], "torque (N m)"),
                                ("power", np.abs(s["tau"] * s["omega"]), "|power| (W)")):
        if not len(values):
            continue  # no torques recorded
        fig, ax = plt.subplots(figsize=(8, 3.5))
        for i, motor in enumerate(MOTOR_NAMES):
            ax.plot(s["tau_t"], values[:, i], lw=0.8, label=motor)
        ax.set_xlabel("sim time (s)")
        ax.set_ylabel(label)
        ax.legend(loc="upper right", fontsize=8)
        fig.tight_layout()
        written.append(out / f"{name}.png")
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)
    if result.get("phases"):  # the mode manager ran: speed and mode against time
        written.append(bag_phases.plot_speed_and_mode(result, out / "speed_mode.png", plt))
    return written


# --------------------------------------------------------------------------- command line


def add_arguments(parser):
    parser.add_argument("bag", metavar="PATH", help="recording of a run: an .mcap file or "
                        "a bag directory")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", metavar="DIR", help="write phase, torque and power plots")
    parser.add_argument("--biped", metavar="FILE",
                        help="biped design, if the bag does not hold it")
    parser.add_argument("--allow-partial", action="store_true",
                        help=f"exit 0 even when a topic is missing (its figures are "
                             f"'unavailable'; without this flag the exit code is {PARTIAL})")
    parser.add_argument("--window", metavar="SETTLE,STEPS",
                        help="also the COT of steps SETTLE+1 .. SETTLE+STEPS (e.g. 5,10: "
                             "the benchmark's window)")


def warning(result: dict, topic: str) -> str:
    """The one-line warning for a missing ``topic`` (no trailing newline)."""
    figures = [f for f in result["unavailable"] if topic in NEEDS[f]]
    cut = " (the file is truncated)" if result["truncated"] else ""
    return (f"uvg-ros: warning: {result['bag']}: no {topic} messages{cut}; "
            f"unavailable: {', '.join(figures)}")


def run(args) -> int:
    """``uvg-ros analyze``: 0 when the bag was read (even if truncated); ``PARTIAL`` when
    a topic is missing, unless ``--allow-partial``."""
    window = parse_window(args.window) if args.window else None
    if args.plot:
        check_directory(args.plot, "--plot")  # before the bag is read, not after
    result = analyze(args.bag, args.biped, window)
    for topic in result["missing_topics"]:
        print(warning(result, topic), file=sys.stderr)
    code = PARTIAL if result["missing_topics"] and not args.allow_partial else 0
    if args.plot:
        result["plots"] = [str(p) for p in planned_plots(result, args.plot)]
    # The results first, the plots after: a plot that fails loses none of them.
    if args.json:
        print(json.dumps(plain(result, skip_private=True), allow_nan=False), flush=True)
    else:
        print_result(result, window)
    if args.plot:
        try:
            written = plot(result, args.plot)
        except OSError as err:
            what = Path(err.filename).name if err.filename else "a plot"
            raise UvgError(f"--plot {args.plot}: cannot write {what} "
                           f"({err.strerror or err})") from None
        if not args.json:
            for p in written:
                print(f"  wrote {p}")
    return code


def print_result(result: dict, window) -> None:
    """The text form of ``result`` (``--json`` prints it whole)."""
    r = plain(result, skip_private=True)

    def show(figure, spec="", unit=""):
        if figure in r["unavailable"]:
            return "unavailable"
        return "n/a" if r[figure] is None else format(r[figure], spec) + unit

    print(f"{r['bag']}: {r['design']}, status {show('status')}, steps {show('steps')}, "
          f"simulated {show('sim_time_s', '.3f', ' s')}")
    if r["truncated"]:
        print(f"  TRUNCATED: analysed up to the last complete message ({r['problem']})")
    print(f"  speed {show('speed_mps', '.4f', ' m/s')}, COT {show('cot', '.5f')} "
          f"(monitor {show('monitor_cot', '.5f')}), energy {show('energy_j', '.3f', ' J')} "
          f"over {show('distance_m', '.3f', ' m')}")
    fmt = lambda x, spec: "n/a" if x is None else format(x, spec)  # noqa: E731
    if window is not None:
        w = r["window"]
        print(f"  steps {window[0] + 1}..{sum(window)}: " + (
            "the run closed fewer steps" if w is None else
            f"COT {w['cot']:.5f}, {w['energy_j']:.3f} J over {w['distance_m']:.3f} m"))
    for line in bag_phases.phase_lines(r.get("phases") or []):
        print(line)
    for st in r["per_step"] or []:
        print(f"  step {st['step_index']:3d}: COT {fmt(st['cot'], '.5f')}, "
              f"{st['distance_m']:.4f} m, {fmt(st['speed_mps'], '.4f')} m/s")
    if r["torque_range_nm"] is None:
        print("  motor torques unavailable")
    for motor, (lo, hi) in (r["torque_range_nm"] or {}).items():
        print(f"  {motor:10s} torque {lo:+8.3f} .. {hi:+8.3f} N m")
    if "torso_range_deg" in r["unavailable"]:
        print("  torso angle unavailable")
    elif r["torso_range_deg"]:
        lo, hi = r["torso_range_deg"]
        print(f"  torso angle {lo:.2f} .. {hi:.2f} deg")
    sys.stdout.flush()
