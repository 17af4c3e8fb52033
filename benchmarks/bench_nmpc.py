"""Cost of one NMPC update against Ts, next to the UVG update, and TOPT's wall time.

    .venv/bin/python benchmarks/bench_nmpc.py [--params config/biped.yaml]
        [--trajectory config/topt_v0.30.json] [--steps 10] [--no-topt]

1. NMPC (eq. 24, p=3, m=2, Ts=25 ms) tracks the trajectory for ``--steps`` steps in the
   library simulator; every solve's wall time is kept (``NmpcController.solve_times``).
2. On the same states the NMPC saw, one UVG update (``UvgController.torques``, a* =
   -0.6 deg) is timed, in the same process: the paper's O(n) against O(i p n^3) claim
   as a ratio of medians.
3. TOPT at the trajectory's speed from the default UVG guess (both passes), as
   ``uvg-ros topt`` runs it: wall time per pass (skip with ``--no-topt``).

With ``--cot-window A_STAR_DEG`` instead: the one COT window of every controller
(``gait.nmpc_walk.cot_window``: steps 6-15 of a 15-step run) for TOPT open loop (its
own step), TOPT+NMPC and UVG at that a*, eq. 25 and net-work COT side by side.

With ``--variants FILE...``: each NMPC variant (``VARIANTS``: the tracking NMPC as
configured, retuned weights, the economic stage cost at several weights) on each
trajectory file, the same COT window (eq. 25 and net work, steps 6-15 of a 15-step
run), fallbacks and the worst tracking error; a variant that falls or falls back is
marked as such, whatever its COT.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from uvg_ros.cli.topt import DEFAULT_GUESS_A_STAR_DEG, _uvg_walk, uvg_seed
from uvg_ros.control import nmpc
from uvg_ros.control.uvg import UvgController, UvgLaw
from uvg_ros.gait.nmpc_walk import COT_WINDOW_STEPS, cot_window, walk_nmpc
from uvg_ros.gait.passive import passive_model
from uvg_ros.metrics.walk_report import SETTLE_STEPS
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.optim import trajectory_file
from uvg_ros.optim.solution import ToptSettings
from uvg_ros.optim.solve import solve_topt
from uvg_ros.optim.verify import initial_full_state
from uvg_ros.sim.controller import State
from uvg_ros.sim.simulator import Simulator

REPO = Path(__file__).resolve().parents[1]


class _Recording(nmpc.NmpcController):
    """Keeps the states at which a solve happened."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.states = []

    def update(self, state):
        out = super().update(state)
        if out.solved:
            self.states.append(state)
        return out


def ms(samples_s):
    a = np.asarray(samples_s) * 1e3
    return float(np.median(a)), float(np.percentile(a, 99)), float(np.max(a))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default=str(REPO / "config" / "biped.yaml"))
    parser.add_argument("--trajectory", default=str(REPO / "config" / "topt_v0.30.json"))
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--no-topt", action="store_true")
    parser.add_argument("--cot-window", type=float, metavar="A_STAR_DEG")
    parser.add_argument("--variants", nargs="+", metavar="FILE",
                        help="compare the NMPC variants on these trajectory files")
    parser.add_argument("--only", nargs="+", metavar="NAME",
                        help="with --variants: only these variants")
    args = parser.parse_args()
    design = params_mod.load(args.params)
    model = BipedModel(design)
    if args.variants:
        variants_table(model, design, args.variants, args.only)
        return
    ref = trajectory_file.load(args.trajectory, design)
    if args.cot_window is not None:
        cot_table(model, ref, args.cot_window)
        return

    ctrl = _Recording(model, ref)
    q0, dq0, stance = initial_full_state(model, ref)
    wall = time.perf_counter()
    traj = Simulator(model, ref.settings.slope, ctrl, record=False).run(q0, dq0, stance,
                                                                       args.steps)
    wall = time.perf_counter() - wall
    s = ctrl.settings
    med, p99, worst = ms(ctrl.solve_times)
    print(f"NMPC p={s.horizon} m={s.control_horizon} Ts={1e3 * s.sample_time:g} ms, "
          f"{s.substeps} RK4 substeps, Gauss-Newton SQP + {s.qp_solver}: "
          f"{ctrl.updates} solves over {len(traj.steps)} steps ({traj.status}), "
          f"{ctrl.fallbacks} fallbacks, statuses {dict(ctrl.statuses)}")
    print(f"  per update: median {med:.2f} ms, p99 {p99:.2f} ms, max {worst:.2f} ms "
          f"= {med / (1e3 * s.sample_time):.1%} / {p99 / (1e3 * s.sample_time):.1%} of Ts")
    print(f"  simulated {traj.final[0]:.2f} s in {wall:.2f} s "
          "wall (simulator included)")

    uvg = UvgController(UvgLaw(passive_model(design), math.radians(-0.6)))
    states = [State(st.t, np.asarray(st.q), np.asarray(st.dq), st.stance)
              for st in ctrl.states]
    times = []
    for _ in range(max(1, 20000 // max(len(states), 1))):
        for st in states:
            start = time.perf_counter()
            uvg.torques(st)
            times.append(time.perf_counter() - start)
    umed, up99, _ = ms(times)
    print(f"UVG update on the same {len(states)} states: median {1e3 * umed:.1f} us, "
          f"p99 {1e3 * up99:.1f} us ({len(times)} calls)")
    print(f"  ratio NMPC / UVG (medians): {med / umed:.0f}x")

    if args.no_topt:
        return
    start = time.perf_counter()
    guess, _ = uvg_seed(model, math.radians(DEFAULT_GUESS_A_STAR_DEG))
    guess_s = time.perf_counter() - start
    sol = solve_topt(model, ToptSettings(speed=ref.speed), guess)
    passes = ", ".join(f"N={p.N}: {p.solve_time_s:.1f} s ({p.iterations} it, {p.status})"
                       for p in sol.passes)
    print(f"TOPT at {ref.speed:.2f} m/s: guess (UVG walk, 3 steps) {guess_s:.1f} s; "
          f"{passes}; cost {sol.cost:.4f}")


def cot_table(model, ref, a_star_deg):
    """The COT window (eq. 25 and net work) of TOPT open loop, TOPT+NMPC and UVG."""
    steps = SETTLE_STEPS + COT_WINDOW_STEPS
    print("| controller | speed (m/s) | COT eq. 25 | COT net work |")
    print("| --- | --- | --- | --- |")
    print(f"| TOPT open loop (its step) | {ref.speed:.3f} | {ref.cot_open_loop:.4f} | "
          f"{ref.cot_net_open_loop:.4f} |")
    rep = walk_nmpc(model, nmpc.NmpcController(model, ref), steps)
    win = rep.extra["cot_window"]
    if win is None:
        print(f"| TOPT+NMPC | {rep.status} after {rep.steps_completed} steps | | |")
    else:
        print(f"| TOPT+NMPC, steps {win['first_step']}-{win['last_step']} | "
              f"{win['speed_mps']:.3f} | {win['cot']:.4f} | {win['cot_net']:.4f} |")
    walked = _uvg_walk(model, math.radians(a_star_deg), steps)
    win = cot_window(model, walked.trajectory)
    if win is None:
        print(f"| UVG a*={a_star_deg:g} deg | {walked.status} | | |")
    else:
        print(f"| UVG a*={a_star_deg:g} deg, steps {win['first_step']}-{win['last_step']} | "
              f"{win['speed_mps']:.3f} | {win['cot']:.4f} | {win['cot_net']:.4f} |")


#: NMPC variants compared by ``--variants``: name -> NmpcSettings changes.
VARIANTS = {
    "tracking": {},
    "tracking, light torque weight": {"r": 0.01},
    "tracking, heavy torque weight": {"r": 0.25},
    "tracking, R 0.5": {"r": 0.5},
    "tracking, R 1": {"r": 1.0},
    "economic w=0.3": {"economic_weight": 0.3},
    "economic w=1": {"economic_weight": 1.0},
    "economic w=3": {"economic_weight": 3.0},
    "economic w=10": {"economic_weight": 10.0},
}


def variants_table(model, design, files, only=None):
    """Each NMPC variant on each reference: the COT window, fallbacks, tracking."""
    steps = SETTLE_STEPS + COT_WINDOW_STEPS
    print("| reference | open-loop COT | variant | status | speed (m/s) | COT eq. 25 | "
          "COT net | fallbacks | max angle error (deg) | median update (ms) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for path in files:
        ref = trajectory_file.load(path, design)
        for name, changes in VARIANTS.items():
            if only and name not in only:
                continue
            settings = nmpc.NmpcSettings(**changes)
            ctrl = nmpc.NmpcController(model, ref, settings)
            rep = walk_nmpc(model, ctrl, steps)
            win = rep.extra["cot_window"] or {}
            summary = rep.extra["nmpc"]
            print(f"| {Path(path).name} ({ref.speed:.3f} m/s) | {ref.cot_open_loop:.4f} | "
                  f"{name} | {rep.status} ({rep.steps_completed} steps) | "
                  f"{win.get('speed_mps', math.nan):.3f} | {win.get('cot', math.nan):.4f} | "
                  f"{win.get('cot_net', math.nan):.4f} | "
                  f"{summary['fallbacks']} | "
                  f"{rep.extra['tracking']['max_angle_error_deg']:.2f} | "
                  f"{1e3 * summary['solve_time_median_s']:.2f} |", flush=True)


if __name__ == "__main__":
    main()
