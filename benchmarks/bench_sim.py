"""Speed of the library simulator (not a test).

Prints, for each design: simulated seconds per wall-clock second over 10 passive steps
of its passive gait (the default ``SimConfig``: DOP853, rtol 1e-9, events located), and
the cost of one dynamics evaluation (``model.rhs[1]``, the reduced single-stance
right-hand side the integrator calls), median and 99th percentile in microseconds.

Designs: the compass gait at -3 deg, and ``config/biped.yaml`` at -0.6 deg when that
file exists (its passive reference, gait found with ``uvg_ros.gait.passive``).

    python benchmarks/bench_sim.py [--repeats 5] [--calls 20000]
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from uvg_ros.gait.passive import find_passive_gait, passive_model
from uvg_ros.gait.poincare import GaitNotFound
from uvg_ros.model import params as params_mod
from uvg_ros.sim.simulator import Simulator

CONFIG = Path(__file__).resolve().parent.parent / "config"
DESIGNS = [("compass_gait", CONFIG / "compass_gait.yaml", -3.0),
           ("biped (passive ref.)", CONFIG / "biped.yaml", -0.6)]
STEPS = 10


def sim_speed(model, gait, repeats):
    """(best, median) simulated s per wall s over STEPS steps from the gait's state,
    and the simulated duration (s)."""
    q, dq = model.state_from_reduced(gait.z, 1)
    rates, simulated = [], math.nan
    for _ in range(repeats):
        sim = Simulator(model, gait.slope)
        start = time.perf_counter()
        traj = sim.run(q, dq, 1, steps=STEPS)
        wall = time.perf_counter() - start
        if traj.failure is not None:
            raise GaitNotFound(f"the gait fails in simulation ({traj.failure.kind})")
        simulated = traj.steps[-1].time
        rates.append(simulated / wall)
    return max(rates), float(np.median(rates)), simulated


def rhs_cost(model, z, slope, calls, compiled=True):
    """(median, p99) microseconds per right-hand-side call: the compiled C the
    simulator uses (``model.fast``), or the interpreted CasADi ``model.rhs[1]``."""
    rhs = model.fast[("rhs", 1)] if compiled else model.rhs[1]
    u = np.zeros(model.n)
    for _ in range(200):  # warm up
        rhs(z, u, slope)
    samples = np.empty(calls)
    for i in range(calls):
        start = time.perf_counter()
        rhs(z, u, slope)
        samples[i] = time.perf_counter() - start
    return float(np.median(samples)) * 1e6, float(np.percentile(samples, 99)) * 1e6


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs of the 10 steps")
    parser.add_argument("--calls", type=int, default=20000, help="rhs calls timed")
    args = parser.parse_args(argv)

    header = (f"{'design':<22} {'slope':>6} {'sim s':>6} {'sim s / wall s':>20} "
              f"{'rhs us C (median / p99)':>24} {'rhs us CasADi VM':>18}")
    print(header)
    print("-" * len(header))
    for name, path, slope_deg in DESIGNS:
        if not path.exists():
            print(f"{name:<22} {slope_deg:6.2f}  skipped: {path.name} does not exist")
            continue
        model = passive_model(params_mod.load(path))
        slope = math.radians(slope_deg)
        try:
            gait = find_passive_gait(model, slope)
            best, median, simulated = sim_speed(model, gait, args.repeats)
        except GaitNotFound as err:
            med, p99 = rhs_cost(model, np.zeros(2 * model.n_angles), slope, args.calls)
            print(f"{name:<22} {slope_deg:6.2f}  no gait ({err}); rhs {med:.1f} / {p99:.1f} us")
            continue
        med, p99 = rhs_cost(model, gait.z, slope, args.calls)
        vm_med, vm_p99 = rhs_cost(model, gait.z, slope, args.calls, compiled=False)
        speed = f"{median:.2f} (best {best:.2f})"
        print(f"{name:<22} {slope_deg:6.2f} {simulated:6.2f} {speed:>20} "
              f"{med:12.1f} / {p99:.1f} {vm_med:10.1f} / {vm_p99:.1f}")


if __name__ == "__main__":
    main()
