"""Speed of ``uvg-ros analyze`` and of the COT stream behind it on long recordings (not
a test).

A synthetic recording of STEPS steps of PERIOD s at RATE Hz (config/biped.yaml's model;
states, torques and heelstrikes made up, the torques 0.5 N m, each step's stance the
other leg) is fed to ``metrics.cot_stream.CotStream`` one state at a time in its worst
order (every state with its torques, then every heelstrike, so every state after the
first stance change waits in the stream until the heelstrikes come), and in one
``add_states`` call after the heelstrikes (as ``uvg-ros analyze`` feeds it); both give
the same reports. Prints the wall time per length and per state: linear in the length
means the same time per state at every length.

``--bag`` times ``uvg-ros analyze``'s whole work on a real recording (made with
``uvg-ros run``), its reading alone, the bare MCAP read of the bytes of the topics it
reads (the floor of any reading in Python here) and the generic (mcap_ros2) decoding
of them, per state and scaled to 1000 steps.

    python benchmarks/bench_analyze.py [--steps 100 300 1000] [--rate 1000] [--bag FILE]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from uvg_ros.metrics.cot_stream import CotStream
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel

ROOT = Path(__file__).resolve().parent.parent
PERIOD = 0.65  # s per step, about the biped's at -0.6 deg


def recording(model: BipedModel, steps: int, rate: float) -> tuple:
    """(stamps, dq, hip x, stance, torques, heelstrikes) of a synthetic recording."""
    per_step = int(round(PERIOD * rate))
    states = steps * per_step
    stamps = np.round(np.arange(states) * 1e9 / rate).astype(np.int64)
    dq, tau = np.full((states, model.n), 0.1), np.full((states, 4), 0.5)
    hip_x = 0.3 * np.arange(states) / rate
    stance = 1 + (np.arange(states) // per_step) % 2
    strikes = [(int(stamps[(step + 1) * per_step - 1]) + int(5e8 / rate), step,
                0.3 * PERIOD * (step + 1), PERIOD) for step in range(steps)]
    return stamps, dq, hip_x, stance, tau, strikes


def analyse(model: BipedModel, steps: int, rate: float, batched: bool) -> tuple[float, int]:
    """(wall s, states) of one synthetic recording through the stream."""
    stamps, dq, hip_x, stance, tau, strikes = recording(model, steps, rate)
    t0 = time.perf_counter()
    stream = CotStream(model)
    if batched:
        for strike in strikes:
            stream.add_heelstrike(*strike)
        stream.add_states(stamps, dq, hip_x, stance, tau, np.ones(len(stamps), bool))
    else:
        for k, stamp in enumerate(stamps.tolist()):
            stream.add_state(stamp, dq[k], hip_x[k], int(stance[k]))
            stream.add_effort(stamp, tau[k])
        for strike in strikes:
            stream.add_heelstrike(*strike)
    stream.flush()
    wall = time.perf_counter() - t0
    if len(stream.reports) != steps or stream.samples != len(stamps):
        raise SystemExit(f"bench_analyze: {len(stream.reports)} reports, {stream.samples} "
                         f"samples (expected {steps}, {len(stamps)})")
    return wall, len(stamps)


def time_bag(path: str) -> None:
    """``analyze`` on a recording: the whole, its reading alone, the bare read of the
    bytes and their generic decoding, per state and scaled to a 1000-step run."""
    from uvg_ros.ros import analyze as analyze_mod
    from uvg_ros.ros.bag import BagReader

    t0 = time.perf_counter()
    result = analyze_mod.analyze(path)
    whole = time.perf_counter() - t0
    states, steps = len(result["_series"]["t"]), result["steps"]
    t0 = time.perf_counter()
    analyze_mod._read(BagReader(path)).states.batches()
    read = time.perf_counter() - t0
    t0 = time.perf_counter()
    sum(len(m.data) for m in BagReader(path).messages(analyze_mod.TOPICS, decode=False))
    bare = time.perf_counter() - t0
    t0 = time.perf_counter()
    sum(1 for _ in BagReader(path).messages(analyze_mod.TOPICS))
    generic = time.perf_counter() - t0
    print(f"{path}: {steps} steps, {states} states")
    print(f"{'':28}{'wall s':>8} {'us/state':>9} {'1000 steps s':>13}")
    for name, wall in (("analyze", whole), ("its reading", read),
                       ("bare read of the bytes", bare),
                       ("generic decoding alone", generic)):
        print(f"{name:28}{wall:8.2f} {1e6 * wall / states:9.2f} "
              f"{wall / max(steps, 1) * 1000:13.1f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, nargs="+", default=[100, 300, 1000])
    parser.add_argument("--rate", type=float, default=1000.0, help="states per second")
    parser.add_argument("--bag", help="also time analyze on this recording")
    args = parser.parse_args()
    model = BipedModel(params_mod.load(ROOT / "config" / "biped.yaml"))
    print(f"COT stream, {args.rate:g} Hz, {PERIOD} s steps: one state at a time (every "
          "state before the heelstrikes) and add_states")
    print(f"{'steps':>6} {'states':>8} {'one by one s':>13} {'us/state':>9} "
          f"{'add_states s':>13} {'us/state':>9}")
    for steps in args.steps:
        each, states = analyse(model, steps, args.rate, batched=False)
        batched, _ = analyse(model, steps, args.rate, batched=True)
        print(f"{steps:6d} {states:8d} {each:13.2f} {1e6 * each / states:9.2f} "
              f"{batched:13.2f} {1e6 * batched / states:9.2f}")
    if args.bag:
        time_bag(args.bag)


if __name__ == "__main__":
    main()
