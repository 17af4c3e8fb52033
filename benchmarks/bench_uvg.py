"""Cost of one UVG update (the closed-form law, eqs. 7-13) on the compiled fast path.

    .venv/bin/python benchmarks/bench_uvg.py [--params config/biped.yaml] [--calls 20000]

Prints the median and 99th-percentile wall time of one ``UvgController.torques(state)``
call (what the controller node does per state), and of the SVD null-space solution it
replaces, over states sampled from a level-ground UVG walk.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from uvg_ros.gait.passive import find_passive_gait, passive_model
from uvg_ros.gait.walk import uvg_setup, walk
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.sim.controller import State


def percentiles(samples_s):
    us = np.asarray(samples_s) * 1e6
    return float(np.median(us)), float(np.percentile(us, 99))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default=str(Path(__file__).resolve().parents[1]
                                                / "config" / "biped.yaml"))
    parser.add_argument("--calls", type=int, default=20000)
    args = parser.parse_args()
    design = params_mod.load(args.params)
    a_star = math.radians(-0.6)
    active = BipedModel(design)
    setup = uvg_setup(active, find_passive_gait(passive_model(design), a_star))
    ctrl = setup.controller()
    traj = walk(active, ctrl, setup.initial, 3)
    states = [State(float(t), q, dq, int(s))
              for t, q, dq, s in zip(traj.t, traj.q, traj.dq, traj.stance, strict=True)]
    times = []
    for i in range(args.calls):
        state = states[i % len(states)]
        start = time.perf_counter()
        ctrl.torques(state)
        times.append(time.perf_counter() - start)
    general = []
    for i in range(min(args.calls, 2000)):
        state = states[i % len(states)]
        start = time.perf_counter()
        ctrl.law.general_solution(state.q, state.stance)
        general.append(time.perf_counter() - start)
    med, p99 = percentiles(times)
    gmed, gp99 = percentiles(general)
    print(f"UVG update (compiled closed form): median {med:.1f} us, p99 {p99:.1f} us "
          f"over {args.calls} calls")
    print(f"SVD null-space solution (reference): median {gmed:.1f} us, p99 {gp99:.1f} us")


if __name__ == "__main__":
    main()
