"""Speed of the library simulator (not a test).

For each design, over 10 passive steps of its passive gait with the default
``SimConfig`` (DOP853, rtol 1e-9, events located, recording on): simulated seconds per
wall-clock second ("x real time") and steps per second, for the compiled integrator
and the SciPy reference, each the median of ``--repeats`` runs; the CPU-time figure
(``time.process_time``) beside it says how much of the wall time the machine's other
load took. Then the wall time of the 100-step UVG walk command, run as a subprocess:

    uvg-ros walk --params config/biped.yaml --controller uvg --a-star -0.6 --steps 100

Designs: the compass gait at -3 deg, and ``config/biped.yaml``'s passive reference at
-0.6 deg (gaits found with ``uvg_ros.gait.passive``).

    python benchmarks/bench_sim.py [--repeats 5] [--scipy-repeats 1] [--no-walk]
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from uvg_ros.gait.passive import find_passive_gait, passive_model
from uvg_ros.gait.poincare import GaitNotFound
from uvg_ros.model import params as params_mod
from uvg_ros.sim.simulator import SimConfig, Simulator

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "config"
DESIGNS = [("compass_gait", CONFIG / "compass_gait.yaml", -3.0),
           ("biped (passive ref.)", CONFIG / "biped.yaml", -0.6)]
STEPS = 10
WALK = ["walk", "--params", "config/biped.yaml", "--controller", "uvg", "--a-star", "-0.6",
        "--steps", "100"]


def sim_speed(model, gait, integrator, repeats):
    """Median (x real time by wall clock, x real time by CPU time, steps per wall s)
    over ``repeats`` runs of STEPS steps from the gait's state."""
    q, dq = model.state_from_reduced(gait.z, 1)
    config = SimConfig(integrator=integrator)
    Simulator(model, gait.slope, config=config).run(q, dq, 1, steps=1)  # build, warm up
    wall_rates, cpu_rates, step_rates = [], [], []
    for _ in range(repeats):
        sim = Simulator(model, gait.slope, config=config)
        wall0, cpu0 = time.perf_counter(), time.process_time()
        traj = sim.run(q, dq, 1, steps=STEPS)
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        if traj.failure is not None:
            raise GaitNotFound(f"the gait fails in simulation ({traj.failure.kind})")
        simulated = traj.steps[-1].time
        wall_rates.append(simulated / wall)
        cpu_rates.append(simulated / cpu)
        step_rates.append(STEPS / wall)
    return tuple(float(np.median(r)) for r in (wall_rates, cpu_rates, step_rates))


def walk_time() -> tuple[float, float, int]:
    """(wall s, CPU s of the child, exit code) of the 100-step UVG walk command."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    start = time.perf_counter()
    before = os.times()
    done = subprocess.run([sys.executable, "-m", "uvg_ros.cli", *WALK], cwd=ROOT, env=env,
                          capture_output=True, text=True)
    after = os.times()
    cpu = (after.children_user - before.children_user
           + after.children_system - before.children_system)
    return time.perf_counter() - start, cpu, done.returncode


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="compiled runs of 10 steps")
    parser.add_argument("--scipy-repeats", type=int, default=1,
                        help="reference (SciPy) runs of 10 steps")
    parser.add_argument("--no-walk", action="store_true", help="skip the 100-step walk")
    args = parser.parse_args(argv)

    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    header = (f"{'design':<22} {'slope':>6} {'integrator':>10} {'x real time':>12} "
              f"{'(by CPU)':>9} {'steps/s':>9}")
    print(header)
    print("-" * len(header))
    for name, path, slope_deg in DESIGNS:
        model = passive_model(params_mod.load(path))
        try:
            gait = find_passive_gait(model, math.radians(slope_deg))
        except GaitNotFound as err:
            print(f"{name:<22} {slope_deg:6.2f}  no gait ({err})")
            continue
        for integrator, repeats in (("compiled", args.repeats), ("scipy", args.scipy_repeats)):
            wall, cpu, steps = sim_speed(model, gait, integrator, repeats)
            print(f"{name:<22} {slope_deg:6.2f} {integrator:>10} {wall:12.1f} {cpu:9.1f} "
                  f"{steps:9.1f}", flush=True)
    if not args.no_walk:
        wall, cpu, code = walk_time()
        print(f"\nuvg-ros {' '.join(WALK)}\n  wall {wall:.2f} s, CPU {cpu:.2f} s, exit {code}")


if __name__ == "__main__":
    main()
