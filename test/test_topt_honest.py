"""An honest TOPT baseline: at the speed of UVG's step at a* = -0.6 deg the
optimum is no worse than that step in TOPT's own objective (J_TOPT <= 1.02 J_UVG), the
energy audit of every solution closes to 1 % of the absolute motor work, and the
command reports both J values, the audit and both COTs.

Small N (20: on config/biped.yaml's 0.65 s step N = 10 misses the energy audit) to fit
two shared cores; the N = 40 figures are in docs/topt_nmpc.md. The solves keep each
start's cap schedule (``--no-schedule-search``, ``schedule_search=False``): the search
keeps a move only where J falls, so a bound J_TOPT <= 1.02 J_UVG met without it holds with
it (test_topt.py tests the search; with it these solves took 46 and 49 s of the suite).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import design_support
import numpy as np
import pytest
from design_support import DESIGN

from uvg_ros.cli.topt import step_speed, uvg_seed
from uvg_ros.metrics.clearance import UVG_SWEEP_FLOOR_M
from uvg_ros.optim import trajectory_file
from uvg_ros.optim.multistart import AUDIT_TOLERANCE, evaluate_step
from uvg_ros.optim.solution import ToptSettings
from uvg_ros.optim.verify import energy_audit, periodicity_residual

design, model = design_support.design, design_support.model

A_STAR_DEG = -0.6


@pytest.fixture(scope="module")
def uvg_step(model):
    return uvg_seed(model, math.radians(A_STAR_DEG))[0]


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """`uvg-ros topt --uvg-a-star -0.6 --passes 20 --no-schedule-search --json`:
    (report, written file)."""
    out = tmp_path_factory.mktemp("topt") / "t.json"
    cmd = [sys.executable, "-m", "uvg_ros.cli", "topt", "--params", str(DESIGN),
           "--uvg-a-star", str(A_STAR_DEG), "--passes", "20", "--no-schedule-search",
           "--json", "-o", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=900,
                          stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1]), out


def test_optimum_at_uvg_speed_is_no_worse_than_uvg_step(solved, model, uvg_step):
    report, _ = solved
    assert report["status"] == "Solve_Succeeded"
    assert report["speed_mps"] == pytest.approx(step_speed(model, uvg_step), abs=1e-8)
    assert report["cost_uvg"] is not None
    # 2 %: the rate the self-check allows (optimality_tol)
    assert report["cost"] <= 1.02 * report["cost_uvg"]


def test_json_reports_both_sides_of_the_self_check(solved):
    report, _ = solved
    for key in ("status", "objective", "speed_mps", "step_period_s", "cost", "cost_uvg",
                "energy_audit_residual", "cot_open_loop", "cot_net_open_loop",
                "cot_uvg_step", "uvg_step_feasible", "worst_violation",
                "min_clearance_m"):
        assert key in report, key
    assert report["objective"] == "effort"
    assert 0 < report["cot_net_open_loop"] <= report["cot_open_loop"]
    assert report["starts"] and report["starts"][0]["status"] == "Solve_Succeeded"
    # --no-schedule-search reached the solve: no move of a schedule among the starts
    assert not any("; cap schedule: " in start["start"] for start in report["starts"])
    assert "expected" in report["open_loop"]["note"]


def test_energy_audit_closes_and_the_file_carries_it(solved, model, design):
    report, path = solved
    sol = trajectory_file.load(path, design)
    audit = energy_audit(model, sol)
    # the audit recomputed from the written file is the one reported
    assert audit.residual_rel == pytest.approx(report["energy_audit_residual"], rel=1e-9)
    assert audit.residual_rel <= AUDIT_TOLERANCE
    # the cap carries load: rigid-cap torque on the stance knee for most of the step
    assert sol.cap is not None and (sol.cap[0] > 1.0).mean() > 0.5
    # level periodic step: no energy change from start to after the heelstrike
    assert abs(audit.energy_change) < 1e-6 * audit.motor_work_abs
    # the planned impact is the simulator's (impact rule, one for both)
    assert periodicity_residual(model, sol) < 1e-8
    assert sol.cost_uvg == report["cost_uvg"]


def test_audit_sees_energy_from_nowhere(solved, model, design):
    """Motor torques that no longer drive the planned motion (here: halved) break the
    balance: the audit must say so."""
    _, path = solved
    sol = trajectory_file.load(path, design)
    sol.u = 0.5 * sol.u
    assert energy_audit(model, sol).residual_rel > 10 * AUDIT_TOLERANCE


def test_uvg_step_in_topts_problem(model, uvg_step):
    """UVG's own step, evaluated in TOPT's objective, costs what its torques cost (the
    trapezoid on 10 intervals vs the simulator's 1 ms samples, 5 %), and it meets
    TOPT's constraints under the floor it clears at every a* of the sweep
    (``UVG_SWEEP_FLOOR_M``), not under one above its own clearance."""
    speed = step_speed(model, uvg_step)
    dense = float(np.trapezoid((uvg_step.controls ** 2).sum(0), uvg_step.times))
    low = evaluate_step(model, ToptSettings(speed=speed, clearance=UVG_SWEEP_FLOOR_M),
                        uvg_step, 10)
    assert low["cost"] == pytest.approx(dense, rel=0.05)
    assert low["feasible"], low["violations"]
    # its clearance from its own samples, at mid-swing: 0.96 mm on the seed walk's
    # third step (0.75-0.94 mm over 20 steps at -0.6 deg)
    assert low["min_clearance_m"] == pytest.approx(9.6e-4, abs=1e-4)
    above = evaluate_step(model, ToptSettings(speed=speed,
                                              clearance=low["min_clearance_m"] + 1e-5),
                          uvg_step, 10)
    assert not above["feasible"]
    assert above["worst_violation"]["group"] == "clearance"
    assert above["worst_violation"]["value"] == pytest.approx(1e-5, rel=1e-6)


@pytest.mark.slow
def test_self_check_reports_not_optimal_when_uvg_is_feasible_and_cheaper(model, uvg_step):
    """Without the clearance floor UVG's step is feasible (above); demanding J_TOPT <=
    0.1 J_UVG, which no solve meets, must end in Not_Optimal_Vs_UVG after the retry
    from UVG's step, and such a solution is never written."""
    from uvg_ros.optim.multistart import solve_best
    from uvg_ros.optim.solution import ToptError

    settings = ToptSettings(speed=step_speed(model, uvg_step), passes=(8,),
                            clearance=0.0, optimality_tol=-0.9)
    sol = solve_best(model, settings, [], uvg_step)
    assert sol.uvg_check["feasible"] and sol.uvg_check["retried_from_uvg"]
    assert sol.status == "Not_Optimal_Vs_UVG" and not sol.success
    # the retry's record, then only its own schedule search's moves
    labels = [s["start"] for s in sol.starts]
    retry = next(i for i, label in enumerate(labels) if label.startswith("retry: UVG"))
    assert all("; cap schedule: " in label for label in labels[retry + 1:])
    with pytest.raises(ToptError, match="UVG's step at this speed is feasible"):
        trajectory_file.save(sol, "/nonexistent/never.json")


@pytest.mark.slow
def test_where_uvg_step_is_feasible_the_optimum_beats_it(model, uvg_step):
    """The self-check with teeth: without the clearance floor UVG's step is feasible in
    TOPT's problem, and the optimum found is at most 1.02 J_UVG (it is ~0.4)."""
    from uvg_ros.optim.multistart import solve_best

    settings = ToptSettings(speed=step_speed(model, uvg_step), passes=(20,),
                            clearance=0.0, schedule_search=False)
    sol = solve_best(model, settings, [], uvg_step)
    assert sol.uvg_check["feasible"]
    assert sol.success, sol.status
    assert sol.cost <= 1.02 * sol.cost_uvg
    assert sol.energy_audit["residual_rel"] <= AUDIT_TOLERANCE


@pytest.mark.slow
def test_uvg_step_is_found_by_speed(model, uvg_step):
    """`uvg-ros topt --speed V` finds UVG's step at V: the secant search on a* returns a
    step at that speed (to its 1e-7 m/s tolerance) with a* near -0.6 deg, and none at
    0.2 m/s, below UVG's slowest gait in the searched range (0.245 m/s at -0.40 deg).
    The 3-step walk's last-step speed is not monotone in a* at 1e-3 deg (on the first
    design: -0.599, -0.600, -0.601 deg gave 0.50846, 0.50801, 0.50851 m/s), so several
    a* share a speed; 0.02 deg allows that jitter, not another gait."""
    from uvg_ros.cli.topt import uvg_step_at_speed

    speed = step_speed(model, uvg_step)
    a_star, step = uvg_step_at_speed(model, speed)
    assert step_speed(model, step) == pytest.approx(speed, abs=1e-7)
    assert a_star == pytest.approx(A_STAR_DEG, abs=0.02)
    assert uvg_step_at_speed(model, 0.2) is None


def test_committed_step_is_no_worse_than_uvg_step_at_its_speed(design):
    """config/topt_v0.30.json (the 1 cm clearance floor, which UVG's step at 0.301 m/s
    misses by 9 mm, so the self-check does not apply to it) still costs no more than
    that step: a TOPT that lands in a worse local optimum (the first solve on this
    design: J 1.697 vs 1.599) fails here. Same 2 % as the self-check."""
    ref = trajectory_file.load(design_support.TRAJECTORY, design)
    assert ref.cost_uvg is not None
    assert ref.cost <= 1.02 * ref.cost_uvg
