"""Speed of the COT stream behind ``uvg-ros analyze`` on long synthetic recordings (not
a test).

A recording of STEPS steps of PERIOD s at RATE Hz (config/biped.yaml's model; states,
torques and heelstrikes made up, the torques 0.5 N m, each step's stance the other leg)
is fed to ``metrics.cot_stream.CotStream`` in its worst order: every state with its
torques, then every heelstrike, so every state after the first stance change waits in
the stream until the heelstrikes come (``uvg-ros analyze`` feeds the heelstrikes
first). Prints the wall time per length and per state: linear in the length means the
same time per state at every length. The bag reading itself (``ros.analyze``) is not in
these figures; ``--bag`` times ``uvg-ros analyze``'s whole work on a real recording
(made with ``uvg-ros run``), its reading alone and the generic decoder's, per state and
scaled to 1000 steps.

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


def analyse(model: BipedModel, steps: int, rate: float) -> tuple[float, int]:
    """(wall s, states) of one synthetic recording through the stream."""
    per_step = int(round(PERIOD * rate))
    states = steps * per_step
    dq, tau = np.full(model.n, 0.1), np.full(4, 0.5)
    stamps = np.round(np.arange(states) * 1e9 / rate).astype(np.int64).tolist()
    t0 = time.perf_counter()
    stream = CotStream(model)
    for k, stamp in enumerate(stamps):
        stream.add_state(stamp, dq, 0.3 * k / rate, 1 + (k // per_step) % 2)
        stream.add_effort(stamp, tau)
    for step in range(steps):
        strike = stamps[(step + 1) * per_step - 1] + int(5e8 / rate)
        stream.add_heelstrike(strike, step, 0.3 * PERIOD * (step + 1), PERIOD)
    stream.flush()
    wall = time.perf_counter() - t0
    if len(stream.reports) != steps or stream.samples != states:
        raise SystemExit(f"bench_analyze: {len(stream.reports)} reports, {stream.samples} "
                         f"samples (expected {steps}, {states})")
    return wall, states


def time_bag(path: str) -> None:
    """``analyze`` on a recording: the whole, the reading alone (direct and generic
    decoding of the state batches), per state and scaled to a 1000-step run."""
    from uvg_ros.ros import analyze as analyze_mod
    from uvg_ros.ros.bag import BagReader

    t0 = time.perf_counter()
    result = analyze_mod.analyze(path)
    whole = time.perf_counter() - t0
    states, steps = len(result["_series"]["t"]), result["steps"]
    t0 = time.perf_counter()
    analyze_mod._read(BagReader(path))
    read = time.perf_counter() - t0
    t0 = time.perf_counter()
    sum(1 for _ in BagReader(path).messages(analyze_mod.TOPICS))
    generic = time.perf_counter() - t0
    print(f"{path}: {steps} steps, {states} states")
    print(f"{'':24}{'wall s':>8} {'us/state':>9} {'1000 steps s':>13}")
    for name, wall in (("analyze", whole), ("its reading", read),
                       ("generic decoding alone", generic)):
        print(f"{name:24}{wall:8.2f} {1e6 * wall / states:9.2f} "
              f"{wall / max(steps, 1) * 1000:13.1f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, nargs="+", default=[100, 300, 1000])
    parser.add_argument("--rate", type=float, default=1000.0, help="states per second")
    parser.add_argument("--bag", help="also time analyze on this recording")
    args = parser.parse_args()
    model = BipedModel(params_mod.load(ROOT / "config" / "biped.yaml"))
    print(f"COT stream, every state before the heelstrikes, {args.rate:g} Hz, "
          f"{PERIOD} s steps")
    print(f"{'steps':>6} {'states':>8} {'wall s':>8} {'us/state':>9}")
    for steps in args.steps:
        wall, states = analyse(model, steps, args.rate)
        print(f"{steps:6d} {states:8d} {wall:8.2f} {1e6 * wall / states:9.2f}")
    if args.bag:
        time_bag(args.bag)


if __name__ == "__main__":
    main()
