"""Steps UVG needs to settle after a speed command, over a grid of changes across the
design's stable band.

    .venv/bin/python benchmarks/speed_changes.py [--params config/biped.yaml]
        [--speeds 5] [--rates 0.25 0.5] [--ramps 1 3 5] [--steps 40] [--torso-damping 1.0]

The design's speed table (``gait.speed_table``, made once and kept in the design
cache) gives the band; ``--speeds`` speeds evenly across it make every ordered pair a
change. Each change starts on UVG's limit cycle at the first speed, takes effect at the
first heelstrike, ramped in a* at each rate of ``--rates`` (deg per step; the library's
default is 0.25) and over N steps for each N of ``--ramps`` (1: a direct change), and
walks ``--steps`` steps; a step counts as settled when the hip's mean speed over it is
within 1 % of the new cycle's own speed, and settling means every later step is too.
Prints the table, the commanded-vs-cycle speed error of the interpolation, and per ramp
the grid of steps to settle (rows: from, columns: to; "fall" / "--" where it fell or did
not settle) with its mean and worst.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from uvg_ros.control.uvg import UvgSettings
from uvg_ros.gait.commands import LawBank, speed_change_grid
from uvg_ros.gait.speed_table import speed_table
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel


def _cell(row) -> str:
    if row.failure:
        return "fall"
    return "--" if row.settle_steps is None else str(row.settle_steps)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default=str(Path(__file__).resolve().parents[1]
                                                / "config" / "biped.yaml"))
    parser.add_argument("--speeds", type=int, default=5)
    parser.add_argument("--rates", type=float, nargs="*", default=[0.25, 0.5])
    parser.add_argument("--ramps", type=int, nargs="*", default=[1, 3, 5])
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--torso-damping", type=float, default=1.0,
                        help="UVG torso damping (N m s/rad; config/uvg.yaml's value)")
    args = parser.parse_args()
    active = BipedModel(params_mod.load(args.params))
    settings = UvgSettings(torso_damping=args.torso_damping)
    table = speed_table(active, settings)
    print(f"band: {table.describe_band()}")
    print("table: " + ", ".join(f"{math.degrees(a):.3f} deg {v:.4f} m/s"
                                for a, v in zip(table.a_star, table.speed, strict=True)))
    lo, hi = table.band
    speeds = [float(v) for v in np.linspace(lo, hi, args.speeds)]
    laws = LawBank(active, settings)
    strategies = [(f"at most {r:g} deg per step", 1, r) for r in args.rates]
    strategies += [(f"over {n} step(s)", n, None) for n in args.ramps]
    for index, (label, ramp_steps, rate) in enumerate(strategies):
        rows = speed_change_grid(active, table, speeds, ramp_steps, args.steps, laws=laws,
                                 max_step_deg=rate)
        if index == 0:
            errors = {r.v_to: (r.cycle_speed - r.v_to) / r.v_to * 100 for r in rows}
            print("commanded -> cycle speed: " + ", ".join(
                f"{v:.3f} -> {v * (1 + e / 100):.4f} ({e:+.2f} %)"
                for v, e in sorted(errors.items())))
        grid = {(r.v_from, r.v_to): r for r in rows}
        print(f"\nsteps to settle within 1 %, a* ramped {label} "
              "(rows: from m/s, columns: to m/s)")
        print("from\\to " + "".join(f"{v:>8.3f}" for v in speeds))
        for a in speeds:
            print(f"{a:7.3f} " + "".join(f"{'':>8}" if a == b else f"{_cell(grid[a, b]):>8}"
                                        for b in speeds))
        settled = [r.settle_steps for r in rows if r.settle_steps is not None]
        falls = sum(1 for r in rows if r.failure)
        worst = max(settled) if settled else None
        print(f"changes {len(rows)}, falls {falls}, not settled "
              f"{len(rows) - len(settled) - falls}, mean {np.mean(settled):.1f}, worst {worst}")


if __name__ == "__main__":
    main()
