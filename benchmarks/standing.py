"""The design's standing state and how it holds in the double-support simulation.

    .venv/bin/python benchmarks/standing.py [--params config/biped.yaml] [--a-star -0.6]
        [--torso-damping 1.0] [--hold 1.0]

Prints the posture (UVG's heelstrike configuration at a*, the torso at its UVG
equilibrium), the holding torques, both feet's normal and tangential forces with their
friction ratios, the largest acceleration they leave, and the largest motion over
``--hold`` simulated seconds of double support under those torques.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from uvg_ros.control.uvg import UvgSettings
from uvg_ros.gait.standing import FRICTION_COEFFICIENT, TORQUE_LIMIT, standing_state
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import MOTOR_NAMES, coordinate_names
from uvg_ros.sim.double_support import DoubleSupport


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default=str(Path(__file__).resolve().parents[1]
                                                / "config" / "biped.yaml"))
    parser.add_argument("--a-star", type=float, default=-0.6, help="deg")
    parser.add_argument("--torso-damping", type=float, default=1.0)
    parser.add_argument("--hold", type=float, default=1.0, help="s of double support")
    args = parser.parse_args()
    active = BipedModel(params_mod.load(args.params))
    state = standing_state(active, math.radians(args.a_star),
                           UvgSettings(torso_damping=args.torso_damping))
    names = coordinate_names(active.n)
    print("posture: " + ", ".join(f"{n} {v:+.4f}" for n, v in zip(names, state.q, strict=True))
          + f"; feet at x0 {state.x0[0]:.4f}, {state.x0[1]:.4f} m")
    print(f"holding torques (N m, limit {TORQUE_LIMIT:g}): " + ", ".join(
        f"{n} {v:+.3f}" for n, v in zip(MOTOR_NAMES, state.torques, strict=True)))
    t1, n1, t2, n2 = state.forces
    r1, r2 = state.friction_ratios()
    print(f"foot 1: normal {n1:.2f} N, tangential {t1:+.2f} N, |t|/n {r1:.3f}; "
          f"foot 2: normal {n2:.2f} N, tangential {t2:+.2f} N, |t|/n {r2:.3f} "
          f"(friction cone {FRICTION_COEFFICIENT})")
    print(f"max |qdd| under them: {np.max(np.abs(state.qdd)):.2e}")
    run = DoubleSupport(active, state.x0, state.torques).run(state.q, state.dq, args.hold)
    print(f"double support {run.t[-1]:.3f} s: event {run.event}, max |q - q0| "
          f"{np.max(np.abs(run.q - state.q)):.2e}, max |dq| {np.max(np.abs(run.dq)):.2e}, "
          f"constraint drift {run.drift:.2e} m")


if __name__ == "__main__":
    main()
