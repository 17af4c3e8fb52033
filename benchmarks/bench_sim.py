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

Then where the kneed biped's right-hand-side evaluations go in one step of its passive
gait (compiled, default accuracy), split at the swing knee's strike on its cap: the free
swing, and the rest of the step with the swing knee at its cap (the knee chatters off
and back onto it, each contact and release a kink in the cap torque, then rings on it).
With ``--stability`` (slower), the reference path's accepted DOP853 steps in each part
beside the largest step DOP853's stability region allows for the right-hand side's
Jacobian there: where the steps are far below that bound, accuracy sets them, not
stiffness, and an implicit method would not take fewer.

    python benchmarks/bench_sim.py [--repeats 5] [--scipy-repeats 1] [--no-walk]
        [--no-phases] [--stability]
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
from uvg_ros.model.names import KNEES
from uvg_ros.sim.simulator import SimConfig, Simulator

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "config"
DESIGNS = [("compass_gait", CONFIG / "compass_gait.yaml", -3.0),
           ("biped (passive ref.)", CONFIG / "biped.yaml", -0.6)]
STEPS = 10
WALK = ["walk", "--params", "config/biped.yaml", "--controller", "uvg", "--a-star", "-0.6",
        "--steps", "100"]


def sim_speed(model, gait, integrator, repeats, **tolerances):
    """Median (x real time by wall clock, x real time by CPU time, steps per wall s)
    over ``repeats`` runs of STEPS steps from the gait's state (``tolerances``: rtol,
    atol other than the default accuracy)."""
    q, dq = model.state_from_reduced(gait.z, 1)
    config = SimConfig(integrator=integrator, **tolerances)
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


def knee_strike_time(model, gait) -> float:
    """When the swing knee of the gait's first step, having flexed, first reaches its cap
    (flexion at the cap's engagement angle), from a record every 0.1 ms."""
    q, dq = model.state_from_reduced(gait.z, 1)
    sim = Simulator(model, gait.slope, config=SimConfig(record_dt=1e-4))
    traj = sim.run(q, dq, 1, steps=1)
    flexion = traj.q[:, KNEES[1]]  # stance leg 1: leg 2 swings
    engage = math.radians(model.params.kneecap.engage_deg)
    peak = int(np.argmax(flexion))
    after = np.nonzero(flexion[peak:] <= engage)[0]
    if not len(after):
        raise GaitNotFound("the swing knee never reaches its cap")
    return float(traj.t[peak + after[0]])


def phase_counts(model, gait) -> list[tuple[str, float, int, int, int]]:
    """(part, simulated s, accepted steps, rejected steps, evaluations) of one step of the
    gait (compiled): up to the swing knee's strike, then the rest of the step."""
    t_strike = knee_strike_time(model, gait)
    q, dq = model.state_from_reduced(gait.z, 1)
    counts = []
    for until_strike in (True, False):
        sim = Simulator(model, gait.slope, config=SimConfig(integrator="compiled"))
        sim.reset(q, dq, 1)
        integ = sim.compiled_integrator()
        if until_strike:
            sim.advance(t_strike, None, max_steps=1)
        else:
            sim.advance(SimConfig().max_step_time, None, max_steps=1)
        counts.append((sim.steps[-1].time if sim.steps else sim.t, integ.steps,
                       integ.rejected, integ.evaluations))
    (t1, s1, r1, e1), (t2, s2, r2, e2) = counts
    return [("heelstrike -> knee strike", t1, s1, r1, e1),
            ("knee strike -> heelstrike", t2 - t1, s2 - s1, r2 - r1, e2 - e1)]


def dop853_stability_limit(eigenvalues: np.ndarray) -> float:
    """The largest h with |R(h lambda)| <= 1 for every decaying or oscillating eigenvalue
    (R: DOP853's stability polynomial, from SciPy's tableau): the first edge of the
    stability region along each eigenvalue's ray, found on a grid and refined by
    bisection; inf when none binds."""
    from scipy.integrate._ivp import dop853_coefficients as dop

    stages = 12
    A, b = dop.A[:stages, :stages], dop.B
    # R(z) = 1 + sum_k z^k b^T A^(k-1) 1 (A strictly lower triangular: degree <= 12)
    coeffs, v = [1.0], np.ones(stages)
    for _ in range(stages):
        coeffs.append(float(b @ v))
        v = A @ v
    poly = np.polynomial.Polynomial(coeffs)
    # (modes that grow, such as the walker falling forwards, are followed for accuracy:
    # no step size makes them decay)
    lam = eigenvalues[(np.abs(eigenvalues) > 1e-9)
                      & (eigenvalues.real <= 1e-6 * np.abs(eigenvalues))]
    if not len(lam):
        return math.inf
    grid = np.linspace(0, 10, 401)[None, :] / np.abs(lam)[:, None]  # |h lambda| to 10
    unstable = np.abs(poly(grid * lam[:, None])) > 1 + 1e-12
    limits = []
    for i in np.nonzero(unstable.any(axis=1))[0]:
        k = int(np.argmax(unstable[i]))
        lo, hi = grid[i, k - 1], grid[i, k]
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if abs(poly(mid * lam[i])) <= 1 + 1e-12 else (lo, mid)
        limits.append(lo)
    return float(min(limits)) if limits else math.inf


def step_sizes_and_limits(model, gait, t_strike: float):
    """Per part of the step (free / at the cap): median accepted step of the reference
    path (SciPy's DOP853, the compiled path's method and tolerances) and the median
    stability limit at those steps."""
    import scipy.integrate

    sols = []
    solve = scipy.integrate.solve_ivp

    def recording(*args, **kwargs):
        sol = solve(*args, **kwargs)
        sols.append(sol)
        return sol

    q, dq = model.state_from_reduced(gait.z, 1)
    # (the reference path imports solve_ivp from scipy.integrate at each phase, so it
    # finds this recording one there)
    scipy.integrate.solve_ivp = recording
    try:
        Simulator(model, gait.slope, config=SimConfig(integrator="scipy")).run(q, dq, 1, 1)
    finally:
        scipy.integrate.solve_ivp = solve
    jacobian = model.rhs_jacobian[1]
    passive = np.zeros(model.n)
    out = []
    for sol in sols:
        t, h = sol.t[:-1], np.diff(sol.t)
        limits = np.array([dop853_stability_limit(np.linalg.eigvals(
            np.asarray(jacobian(sol.y[:, i], passive, gait.slope), float)))
            for i in range(len(h))])
        for free in (True, False):
            part = (t < t_strike) if free else (t >= t_strike)
            if part.any():
                out.append((float(np.median(h[part])), float(np.median(limits[part]))))
    return out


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


def print_phases(model, gait, compiled_rate: float, stability: bool):
    parts = phase_counts(model, gait)
    print("\nbiped, one step of its passive gait (compiled, default accuracy): where the "
          "right-hand-side evaluations go")
    print(f"{'part of the step':<26} {'sim s':>7} {'steps':>6} {'rejected':>9} "
          f"{'evaluations':>12} {'share':>6} {'per sim s':>10}")
    total = sum(p[4] for p in parts)
    for part, sim_s, steps, rejected, evaluations in parts:
        print(f"{part:<26} {sim_s:7.3f} {steps:6d} {rejected:9d} {evaluations:12d} "
              f"{evaluations / total:6.0%} {evaluations / sim_s:10.0f}")
    (_, t_free, *_, e_free), (_, t_cap, *_) = parts
    at_free_rate = e_free / t_free * (t_free + t_cap)
    print(f"  at the free swing's rate the whole step would take {at_free_rate:.0f} "
          f"evaluations, {total / at_free_rate:.2f}x fewer: about "
          f"{compiled_rate * total / at_free_rate:.0f}x real time at this run's cost per "
          "evaluation")
    loose = sim_speed(model, gait, "compiled", 3, rtol=1e-7, atol=1e-8)[0]
    print(f"  the 10 steps at rtol 1e-7, atol 1e-8 (100x looser than the default, for "
          f"scale): {loose:.0f}x real time")
    if stability:
        t_strike = t_free
        sizes = step_sizes_and_limits(model, gait, t_strike)
        for (part, *_), (h, limit) in zip(parts, sizes, strict=True):
            print(f"  {part}: reference steps median {h * 1e3:.3f} ms, DOP853 stability "
                  f"limit there median {limit * 1e3:.2f} ms ({h / limit:.2f} of it)")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="compiled runs of 10 steps")
    parser.add_argument("--scipy-repeats", type=int, default=1,
                        help="reference (SciPy) runs of 10 steps")
    parser.add_argument("--no-walk", action="store_true", help="skip the 100-step walk")
    parser.add_argument("--no-phases", action="store_true",
                        help="skip where the biped's evaluations go")
    parser.add_argument("--stability", action="store_true",
                        help="also the step sizes against DOP853's stability limit (slower)")
    args = parser.parse_args(argv)
    for name in ("repeats", "scipy_repeats"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1 (got {getattr(args, name)})")

    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    header = (f"{'design':<22} {'slope':>6} {'integrator':>10} {'x real time':>12} "
              f"{'(by CPU)':>9} {'steps/s':>9}")
    print(header)
    print("-" * len(header))
    biped = None
    for name, path, slope_deg in DESIGNS:
        model = passive_model(params_mod.load(path))
        try:
            gait = find_passive_gait(model, math.radians(slope_deg))
        except GaitNotFound as err:
            print(f"{name:<22} {slope_deg:6.2f}  no gait ({err})")
            continue
        for integrator, repeats in (("compiled", args.repeats), ("scipy", args.scipy_repeats)):
            wall, cpu, steps = sim_speed(model, gait, integrator, repeats)
            if integrator == "compiled":
                compiled_wall_rate = wall
            print(f"{name:<22} {slope_deg:6.2f} {integrator:>10} {wall:12.1f} {cpu:9.1f} "
                  f"{steps:9.1f}", flush=True)
        if name.startswith("biped") and not args.no_phases:
            biped = (model, gait, compiled_wall_rate)
    if biped is not None:
        print_phases(*biped, stability=args.stability)
    if not args.no_walk:
        wall, cpu, code = walk_time()
        print(f"\nuvg-ros {' '.join(WALK)}\n  wall {wall:.2f} s, CPU {cpu:.2f} s, exit {code}")


if __name__ == "__main__":
    main()
