"""The basin of attraction (``gait.basin``): a small push on the section's rates dies
out, a large one ends the walk, and UVG, which replicates the passive gait's dynamics,
has the passive gait's basin along the legs' rates."""

from __future__ import annotations

import math

import design_support
import numpy as np
import pytest

from uvg_ros.gait import basin

design = design_support.design
A_STAR = math.radians(-0.6)
STANCE_HIP_RATE = "d leg1_hip"




def index_of(design, system, name):
    model = basin._system(design, A_STAR, system)[0]
    return dict((n, i) for i, n in basin.directions(model))[name]


def test_small_perturbations_die_out_and_large_ones_end_the_walk(design):
    model, slope, z_star, controller = basin._system(design, A_STAR, "passive")
    i = index_of(design, "passive", STANCE_HIP_RATE)
    settings = basin.BasinSettings()
    z0 = z_star.copy()
    z0[i] += 0.01
    assert basin.recovers(model, slope, z_star, controller, z0, settings) == (True, "")
    z0[i] = z_star[i] + 0.2
    ok, why = basin.recovers(model, slope, z_star, controller, z0, settings)
    assert not ok and ("no_liftoff" in why or "scuff" in why), why
    # the fixed point itself recovers: no distance to shrink
    assert basin.recovers(model, slope, z_star, controller, z_star, settings)[0]


def test_uvg_has_the_passive_basin_along_the_stance_hip_rate(design):
    settings = basin.BasinSettings(bisections=4)
    edges = {}
    for system in basin.SYSTEMS:
        i = index_of(design, system, STANCE_HIP_RATE)
        edges[system] = basin.basin_edge((system, i, STANCE_HIP_RATE, +1), design, A_STAR,
                                         settings)
    uvg, passive = edges["uvg"], edges["passive"]
    # an edge between 1 and 10 cm/s of femur rate for this design (measured 0.04 rad/s)
    assert 0.01 < passive.radius < passive.failed_at < 0.1
    # UVG replicates the passive dynamics: the same edge to within 5 % (the torso, which
    # the passive reference does not have, and the 1 kHz hold make the difference)
    assert uvg.radius == pytest.approx(passive.radius, rel=0.05)
    assert np.isfinite(uvg.failed_at)
    # the basin is lopsided: slowing the stance femur is survived three times further
    # than speeding it up (measured 0.126 against 0.040 rad/s)
    backwards = basin.basin_edge(("passive", index_of(design, "passive", STANCE_HIP_RATE),
                                  STANCE_HIP_RATE, -1), design, A_STAR, settings)
    assert backwards.radius > 2 * passive.radius


def test_basin_command_reports_every_direction():
    import json
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-m", "uvg_ros.cli", "basin", "--params", str(design_support.DESIGN),
         "--systems", "passive", "--steps", "5", "--bisections", "1", "--workers", "1",
         "--json", "--quiet"], capture_output=True, text=True, timeout=600,
        stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr
    edges = json.loads(done.stdout)["edges"]
    # the passive biped's four rates, each way
    assert len(edges) == 8 and {e["sign"] for e in edges} == {1, -1}
    assert all(e["system"] == "passive" and e["radius"] >= 0 for e in edges)
    bad = subprocess.run([sys.executable, "-m", "uvg_ros.cli", "basin", "--params",
                          str(design_support.DESIGN), "--systems", "robot"],
                         capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert bad.returncode == 2 and "basin systems are" in bad.stderr
