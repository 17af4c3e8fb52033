"""From rest to walking to rest: the transient plans and how a walk from rest goes.

    .venv/bin/python benchmarks/rest_to_rest.py [--params config/biped.yaml]
        [--a-star -0.6] [--command "0.30@0 stop@6"] [--plan] [--plans DIR]
        [--tracker pd|nmpc]

``--plan`` solves the initiation and stopping plans (``gait.rest.solve_plans``) and
writes them to --plans (default config/), printing IPOPT's status, the effort, the
step's duration and the solve's wall time. Then it walks --command from rest
(``gait.from_rest.rest_walk``) and prints each phase (steps, duration, COT, mean
speed), how closely the --tracker followed each transient plan (the largest angle
and stance-frame hip x errors over its step), the hand-overs' largest torque jumps,
the time from the stop's heelstrike to rest, the final rates, and the alternative it
was compared with: UVG alone from the same standing posture (the rear foot lifted,
UVG's law at a* from rest).
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import numpy as np

from uvg_ros.control.modes import STOPPING, parse_schedule
from uvg_ros.control.uvg import UvgSettings
from uvg_ros.gait.commands import LawBank
from uvg_ros.gait.from_rest import TRACKERS, rest_walk
from uvg_ros.gait.rest import CONFIG_DIR, rest_plans, solve_plans
from uvg_ros.gait.speed_table import speed_table
from uvg_ros.model import params as params_mod
from uvg_ros.model import relabel
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import angles
from uvg_ros.sim.support import SupportSimulator


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default=str(CONFIG_DIR / "biped.yaml"))
    parser.add_argument("--a-star", type=float, default=-0.6, help="deg")
    parser.add_argument("--torso-damping", type=float, default=1.0)
    parser.add_argument("--command", default="0.30@0 stop@6")
    parser.add_argument("--plan", action="store_true", help="solve and write the plans")
    parser.add_argument("--plans", default=str(CONFIG_DIR))
    parser.add_argument("--tracker", choices=TRACKERS, default="pd",
                        help="what tracks the transient plans")
    args = parser.parse_args()
    active = BipedModel(params_mod.load(args.params))
    settings = UvgSettings(torso_damping=args.torso_damping)
    a_star = math.radians(args.a_star)
    print(f"load average {os.getloadavg()[0]:.2f} (2 shared cores)")
    if args.plan:
        for plan in solve_plans(active, a_star, settings, Path(args.plans)):
            print(f"{plan.kind:10s} plan: {plan.status}, effort {plan.effort:.2f} N^2 m^2 s, "
                  f"T {plan.period:.3f} s, {len(plan.t) - 1} intervals, solved in "
                  f"{plan.solve_s:.1f} s")
    plans = rest_plans(active, a_star, settings, args.plans)
    table = speed_table(active, settings)
    started = time.perf_counter()
    walked = rest_walk(active, table, plans, parse_schedule(args.command), settings=settings,
                       tracker=args.tracker)
    wall = time.perf_counter() - started
    print(f"walk from rest {args.command!r} ({args.tracker}): {walked.status}"
          + (f" ({walked.failure.kind}: {walked.failure.detail})" if walked.failure else "")
          + f", {walked.trajectory.t[-1]:.2f} s simulated in {wall:.1f} s wall")
    for p in walked.metrics:
        cot = f"{p.cot:.4f}" if math.isfinite(p.cot) else "n/a"
        speed = f"{p.mean_speed:.4f}" if math.isfinite(p.mean_speed) else "n/a"
        print(f"  {p.name:10s} {p.start_s:7.3f} .. {p.end_s:7.3f} s  {p.steps:2d} steps  "
              f"COT {cot:>7s}  mean speed {speed:>7s} m/s  peak |tau| "
              f"{max(p.peak_torque_nm):.1f} N m")
    for p in walked.metrics:
        plan = {"initiation": plans.initiation, "stopping": plans.stopping}.get(p.name)
        if plan is not None:
            angle, hip = tracking_errors(active, walked.trajectory, plan, p.start_s, p.end_s)
            print(f"  {p.name:10s} tracking: largest angle error {angle:.2f} deg, hip x "
                  f"error {1000 * hip:.1f} mm")
    for name, jump in walked.handover_jumps.items():
        print(f"  largest torque jump {name}: {jump:.3f} N m")
    stop = next((s for s in walked.switches if s.to_mode == STOPPING), None)
    rest = next((s for s in walked.switches if s.from_mode == STOPPING), None)
    if stop and rest:
        print(f"  stop: {rest.step - stop.step} step, at rest {rest.time_s - stop.time_s:.3f} s "
              "after the stop's heelstrike")
    print(f"  final max |dq| {np.max(np.abs(walked.trajectory.dq[-1])):.2e}, final hip speed "
          f"{walked.final_speed:.2e} m/s")
    uvg_alone(active, plans, settings)


def tracking_errors(active, traj, plan, start, end) -> tuple[float, float]:
    """Largest |angle - plan's| (deg) and |hip x - plan's| (m, stance-foot frame) over
    the single-stance samples of [start, end) on the phase's stance leg (plan time =
    t - start; the heelstrike's post-impact sample belongs to the next step)."""
    hip = active.fast[("reconstruct", 1)]
    W = relabel.minimal(active.n_angles)
    angle, hip_err = 0.0, 0.0
    inside = np.flatnonzero((traj.t >= start) & (traj.t < end - 1e-9) & (traj.stance > 0))
    for k in inside[traj.stance[inside] == traj.stance[inside[0]]] if len(inside) else []:
        z = active.reduced_from_state(traj.q[k], traj.dq[k])
        if traj.stance[k] == 2:
            z = W @ z
        z_ref, _ = plan.at(traj.t[k] - start)
        angle = max(angle, float(np.max(np.abs(angles(z) - angles(z_ref)))))
        hip_err = max(hip_err, abs(float(np.ravel(hip(z)[0])[0])
                                   - float(np.ravel(hip(z_ref)[0])[0])))
    return math.degrees(angle), hip_err


def uvg_alone(active, plans, settings):
    """The simpler alternative: from the same standing posture, the rear foot lifted at
    rest and UVG's law at the plan's a* in charge."""
    q, dq = plans.initiation.rest_state(active)
    sim = SupportSimulator(active)
    sim.reset(q, dq, 1)
    events = sim.step(LawBank(active, settings).controller(plans.initiation.a_star))
    what = sim.failure.kind + f" ({sim.failure.detail})" if sim.failure else \
        ", ".join(e.kind for e in events) or "nothing"
    print(f"alternative, UVG alone from the standing posture: {what} at {sim.t:.3f} s")


if __name__ == "__main__":
    main()
