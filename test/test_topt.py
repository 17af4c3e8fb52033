"""TOPT (paper §III.A): a small-N solve converges, its collocation residuals and the
periodicity through the simulator's impact map hold, the trajectory file round-trips
and is refused for other model parameters, and a failed solve writes nothing.

The small solves start from the committed N=40 trajectory (config/topt_v0.30.json) so
they converge in a few IPOPT iterations (about a second); the two-pass solve from a
UVG walk, as `uvg-ros topt` does by default, is marked slow.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys

import design_support
import numpy as np
import pytest
from design_support import DESIGN, TRAJECTORY

from uvg_ros.cli.topt import DEFAULT_GUESS_A_STAR_DEG, uvg_seed
from uvg_ros.model.fingerprint import fingerprint_sha256, model_fingerprint
from uvg_ros.model.names import JOINTS, KNEES
from uvg_ros.optim import trajectory_file
from uvg_ros.optim.multistart import _refine_schedule, shifted_schedules, solve_best
from uvg_ros.optim.problem import knee_lower_bound
from uvg_ros.optim.solution import ToptError, ToptSettings, status_words
from uvg_ros.optim.solve import solve_topt
from uvg_ros.optim.verify import collocation_defect, open_loop_check, periodicity_residual

design, model, reference = (design_support.design, design_support.model,
                            design_support.reference)


@pytest.fixture(scope="module")
def small(model, reference):
    """A one-pass N=20 solve at 0.3 m/s seeded by the committed trajectory, with the
    cap schedule's local search, as `uvg-ros topt` runs it (on config/biped.yaml's
    0.61 s step N=10 and 15 do not close the energy audit: 1.5 % at 15; 20 gives
    0.56 %)."""
    settings = ToptSettings(speed=0.3, passes=(20,))
    return solve_best(model, settings, [reference.as_guess()])


def test_small_solve_converges_with_collocation_residuals_below_tolerance(model, small):
    assert small.success, status_words(small.status)
    assert small.N == 20 and small.passes[0].iterations > 0
    # Recomputed from the stored grid with the model's rhs, independently of IPOPT.
    # IPOPT's tol (1e-8) bounds the scaled KKT error; the defects are equalities with
    # O(1) scaling, so they must be below it.
    defect = collocation_defect(model, small)
    assert defect < small.settings.tol
    assert small.max_violation < 1e-6
    assert small.speed == pytest.approx(0.3, abs=1e-8)


def test_periodicity_holds_through_the_simulators_impact_map(model, small, reference):
    # model.heelstrike is the simulator's own impact (knees locked on their caps when
    # it decides so), not the transcription's symbolic one: both must agree.
    assert periodicity_residual(model, small) < 1e-8
    assert periodicity_residual(model, reference) < 1e-8


def test_committed_trajectory_is_a_converged_two_pass_solution(model, reference):
    assert reference.success and reference.N == 40
    # N = 15, then 40, each pass followed by the cap schedule's moves (solves on its grid)
    grids = [p.N for p in reference.passes]
    assert list(dict.fromkeys(grids)) == [15, 40] and grids == sorted(grids)
    assert all(p.status == "Solve_Succeeded" for p in reference.passes)
    assert collocation_defect(model, reference) < 1e-8
    assert reference.speed == pytest.approx(0.3, abs=1e-8)
    # eqs. 22-23 (the rigid cap, 0.01 deg above the compliant cap's contact) and the
    # clearance floor at the nodes
    assert reference.z[1].min() >= -1e-8 and reference.z[3].min() >= -1e-8
    heights = [float(np.asarray(model.events_z[1](reference.z[:, k])).ravel()[0])
               for k in range(1, reference.N)]
    assert min(heights) > 0


def test_interpolant_matches_the_nodes_and_is_continuous(reference):
    for k in (0, 7, reference.N):
        z, u = reference.interp(reference.t[k])
        # at T, the last interval's trapezoid integral: z[N] up to its collocation
        # defect (the file's: 3e-12)
        assert np.allclose(z, reference.z[:, k], rtol=0, atol=max(1e-12, reference.max_defect))
        assert np.allclose(u, reference.u[:, k], atol=1e-12)
    t = 0.5 * (reference.t[3] + reference.t[4])
    left, right = reference.interp(t - 1e-9)[0], reference.interp(t + 1e-9)[0]
    assert np.max(np.abs(left - right)) < 1e-6


def test_file_round_trip(tmp_path, design, reference):
    path = trajectory_file.save(reference, tmp_path / "t.json")
    again = trajectory_file.load(path, design)
    assert np.array_equal(again.z, reference.z) and np.array_equal(again.u, reference.u)
    assert again.cost == reference.cost and again.settings == reference.settings
    data = json.loads(path.read_text())
    assert data["format"] == trajectory_file.FORMAT and data["version"] == trajectory_file.VERSION
    assert data["params_sha256"] == fingerprint_sha256(model_fingerprint(design))


def test_file_for_other_model_parameters_is_refused(design):
    heavier = dataclasses.replace(design, femur=dataclasses.replace(design.femur, mass=2.5))
    with pytest.raises(ToptError) as err:
        trajectory_file.load(TRAJECTORY, heavier)
    message = str(err.value)
    assert "other model parameters" in message and "femur.mass" in message
    assert "\n" not in message


@pytest.mark.parametrize("edit, words", [
    (lambda d: d.update(format="something"), "not a TOPT trajectory"),
    (lambda d: d.update(version=99), "version 99"),
    (lambda d: d.update(version=1), r"version 1 is older .* uvg-ros topt --params"),
    (lambda d: d.update(status="Infeasible_Problem_Detected"), "did not succeed"),
    (lambda d: d.update(N=12), "do not match"),
    (lambda d: d.pop("u"), "malformed"),
])
def test_bad_files_are_refused_with_the_reason(tmp_path, design, edit, words):
    data = json.loads(TRAJECTORY.read_text())
    edit(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ToptError, match=words):
        trajectory_file.load(path, design)


def test_a_failed_solution_is_never_saved(tmp_path, reference):
    failed = dataclasses.replace(reference, status="Maximum_Iterations_Exceeded")
    with pytest.raises(ToptError, match="maximum number of iterations"):
        trajectory_file.save(failed, tmp_path / "t.json")
    assert not (tmp_path / "t.json").exists()


def _cli(*args, timeout=600):
    cmd = [sys.executable, "-m", "uvg_ros.cli", "topt", "--params", str(DESIGN), *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


def test_cli_failed_solve_exits_nonzero_and_writes_nothing(tmp_path):
    out = tmp_path / "t.json"
    # the smallest grid, stopped after 2 iterations (the command's 3 attempts: ~2 s at
    # N = 2, ~6 s at N = 8); UVG's step at 0.3 m/s is searched as usual
    done = _cli("--speed", "0.3", "--guess", str(TRAJECTORY), "--passes", "2",
                "--max-iter", "2", "-o", str(out))
    assert done.returncode == 1
    assert "Maximum_Iterations_Exceeded (maximum number of iterations exceeded)" in done.stderr
    assert "Traceback" not in done.stderr
    assert not out.exists()


def test_cli_small_solve_writes_and_reports(tmp_path, model, design, small):
    out = tmp_path / "t.json"
    done = _cli("--speed", "0.3", "--guess", str(TRAJECTORY), "--passes", "20", "--json",
                "--no-uvg-check", "-o", str(out))
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    # The command solves what the `small` fixture solves (same settings, guess and IPOPT
    # options; no UVG self-check, which at 0.3 m/s on this design finds UVG's step and
    # may retry from it) in another process; IPOPT is deterministic, so its figures are the
    # fixture's to rounding (rel 1e-9 leaves room for a different summation order).
    expected = small.summary()
    assert report["status"] == "Solve_Succeeded" and report["N"] == 20
    for key in ("speed_mps", "step_period_s", "cost", "cot_open_loop"):
        assert report[key] == pytest.approx(expected[key], rel=1e-9), key
    for key in ("max_constraint_violation", "max_collocation_defect"):
        # residuals near 0: absolute, at the solver's own scale
        assert report[key] == pytest.approx(expected[key], abs=1e-12), key
    assert [(p["N"], p["status"], p["iterations"]) for p in report["passes"]] == [
        (p.N, p.status, p.iterations) for p in small.passes]
    assert report["periodicity_residual"] == pytest.approx(
        periodicity_residual(model, small), abs=1e-12)
    check = dataclasses.asdict(open_loop_check(model, small))
    assert report["open_loop"]["status"] == check["status"]
    assert report["open_loop"]["max_angle_error_deg"] == pytest.approx(
        check["max_angle_error_deg"], rel=1e-9)
    assert report["guess"] == f"trajectory file {TRAJECTORY}"
    assert report["design"] == design.name and report["params"] == str(DESIGN)
    assert report["output"] == str(out)
    written = trajectory_file.load(out, design)
    np.testing.assert_allclose(written.z, small.z, rtol=0, atol=1e-9)
    np.testing.assert_allclose(written.u, small.u, rtol=0, atol=1e-9)


@pytest.mark.parametrize("args, words", [
    (["--speed", "-1"], "--speed"),
    (["--speed", "0.3", "--passes", "15,x"], "--passes"),
    (["--speed", "0.3", "--guess", "/nonexistent.json"], "no such trajectory file"),
])
def test_cli_bad_input_is_one_line(tmp_path, args, words):
    done = _cli(*args, "-o", str(tmp_path / "t.json"))
    assert done.returncode == 2 and words in done.stderr and "Traceback" not in done.stderr


def test_open_loop_replay_drifts_but_completes_the_step(model, reference):
    check = open_loop_check(model, reference)
    # The formulation: the stance knee rests on its cap (rigid in TOPT, the
    # compliant cap ~0.1 deg deep in the simulator), so the same torques open loop
    # complete the step (the old knees >= 0 step buckled its bent stance knee at 0.18 s).
    # They still drift off the plan, which is why NMPC exists.
    assert (check.status, check.detail) == ("ok", "")
    # heelstrike 0.85 ms before the plan (0.5265 s); 1 ms margin allows a change of
    # solver tolerances, not another outcome
    assert check.heelstrike_s == pytest.approx(0.5257, abs=1e-3)
    # the worst angle error (0.28 deg) to 0.05 deg, for the same reason
    assert check.max_angle_error_deg == pytest.approx(0.28, abs=0.05)


def test_committed_trajectory_rests_the_stance_knee_on_its_cap(model, reference):
    # the cap carries the stance knee all step: its torque is > 1 N m
    # at every node and the knee motor is not holding it
    assert (reference.cap[0] > 1.0).all()
    assert reference.locks[0].all() and reference.locks[1, -1]
    assert reference.energy_audit["residual_rel"] <= 0.01


def test_a_simulated_knee_that_bounces_on_its_cap_is_scheduled_as_one_contact(model):
    """A simulated step's knee that lands on its cap, bounces off and lands again (the
    compliant cap) is scheduled as one clean contact: by default free until its last
    landing, with ``knee_landing`` "first" held from its first; "copied" keeps the
    bounce. A stance knee that leaves its cap before any landing keeps that stretch off
    the cap (it flexes)."""
    from uvg_ros.model.names import JOINTS, KNEES
    from uvg_ros.optim.solution import Guess
    from uvg_ros.optim.solve import cap_schedule

    N, period = 20, 0.6
    t = np.linspace(0.0, period, 601)
    states = np.zeros((2 * model.n_angles, t.size))
    stance, swing = (k - JOINTS.start for k in KNEES)
    on = math.radians(model.params.kneecap.engage_deg)
    off = on + math.radians(2.0)   # 20x the lock tolerance (0.1 deg) above the cap

    def node(k):
        return k * period / N

    # stance knee: on, flexes off from node 3 to node 6, back on, bounces off at node 9
    states[stance] = np.where((t > node(2.5)) & (t < node(6.5)), off, on)
    states[stance, (t > node(8.5)) & (t < node(9.5))] = off
    # swing knee: off until its strike at node 11, bounces off at node 12, on from 13
    states[swing] = np.where(t < node(10.5), off, on)
    states[swing, (t > node(11.5)) & (t < node(12.5))] = off
    states[model.n_angles + swing] = 1.0   # extending at t = 0: not locked by the impact
    step = Guess(t, states, np.zeros((4, t.size)), period, "sim")
    nodes = np.arange(N + 1)
    freed = cap_schedule(model, step, N)
    assert freed[0].tolist() == ((nodes < 3) | (nodes > 9)).tolist()
    assert freed[1].tolist() == (nodes >= 13).tolist()
    held = cap_schedule(model, dataclasses.replace(step, knee_landing="first"), N)
    assert held[0].tolist() == ((nodes < 3) | (nodes > 6)).tolist()
    assert held[1].tolist() == (nodes >= 11).tolist()
    copied = cap_schedule(model, dataclasses.replace(step, knee_landing="copied"), N)
    assert copied[0].tolist() == ((nodes < 3) | ((nodes > 6) & (nodes != 9))).tolist()
    assert copied[1].tolist() == ((nodes >= 11) & (nodes != 12)).tolist()


def test_a_bouncing_knee_is_solved_every_way_and_the_cheapest_kept(model, monkeypatch):
    """solve_best starts from each reading of a simulated step whose knee bounces on its
    cap on the first pass's grid (freed until its last landing, held from its first,
    copied) and keeps the cheapest; a step without a bounce is one start. Solves are
    scripted: which reading is cheapest is the real solver's to find."""
    from uvg_ros.model.names import JOINTS, KNEES
    from uvg_ros.optim import multistart
    from uvg_ros.optim.solution import Guess, PassResult, ToptSolution

    settings = ToptSettings(speed=0.3, passes=(20,))
    t = np.linspace(0.0, 0.6, 601)
    states = np.zeros((2 * model.n_angles, t.size))
    swing = KNEES[1] - JOINTS.start
    on = math.radians(model.params.kneecap.engage_deg)
    states[swing] = np.where(t < 0.33, on + 0.05, on)         # strike at node 11
    states[model.n_angles + swing] = 1.0
    calm = Guess(t, states.copy(), np.zeros((4, t.size)), 0.6, "UVG calm")
    states[swing, (t > 0.345) & (t < 0.375)] = on + 0.05      # a bounce at node 12
    bouncing = Guess(t, states, np.zeros((4, t.size)), 0.6, "UVG bouncing")
    costs = {"last": 2.0, "first": 3.0, "copied": 1.0}
    started = []

    def scripted(model_, settings_, guess, verbose=False, on_pass=None, budget=None):
        started.append((guess.source, guess.knee_landing))
        sol = ToptSolution({}, settings_, t[:2], np.zeros((10, 2)), np.zeros((10, 2)),
                           np.zeros((4, 2)), costs[guess.knee_landing], "Solve_Succeeded",
                           0.0, 0.0)
        sol.passes = [PassResult(20, sol.status, 10, 0.1, sol.cost)]
        sol.energy_audit = {"residual_rel": 0.0}
        return sol

    monkeypatch.setattr(multistart, "solve_topt", scripted)
    best = multistart.solve_best(model, settings, [bouncing])
    assert started == [("UVG bouncing", "last"),
                       ("UVG bouncing, knees held from their first landing", "first"),
                       ("UVG bouncing, knee bounces as simulated", "copied")]
    assert best.cost == 1.0 and len(best.starts) == 3
    started.clear()
    assert multistart.solve_best(model, settings, [calm]).cost == 2.0
    assert started == [("UVG calm", "last")]


@pytest.mark.slow
def test_two_passes_from_a_uvg_walk_converge(model, design, empty_seed_cache):
    # the UVG walk's passive gait is searched from scratch (empty_seed_cache)
    guess, walked = uvg_seed(model, math.radians(DEFAULT_GUESS_A_STAR_DEG))
    assert walked["status"] == "ok"
    sol = solve_topt(model, ToptSettings(speed=0.3), guess)
    assert sol.success and [p.N for p in sol.passes] == [15, 40]
    assert all(p.status == "Solve_Succeeded" for p in sol.passes)
    assert collocation_defect(model, sol) < 1e-8
    assert periodicity_residual(model, sol) < 1e-8


def test_a_pass_whose_two_attempts_fail_restarts_from_the_one_nearest_feasibility(
        model, monkeypatch):
    """solve_pass's ladder: adaptive, monotone from the same guess, then a monotone
    warm restart from the failed attempt with the smaller constraint violation; the
    record counts every attempt. IPOPT is replaced by scripted outcomes here: which
    start a real solve fails from depends on the guess's last bits."""
    from uvg_ros.optim import solve as solve_mod
    from uvg_ros.optim.solution import Guess, PassResult, ToptSolution

    settings = ToptSettings(speed=0.3, passes=(4,))
    t = np.linspace(0.0, 0.6, 5)

    def outcome(status, violation, mark):
        z = np.full((10, 5), mark)
        sol = ToptSolution({}, settings, t, z, z, np.zeros((4, 5)), 1.0, status,
                           violation, 0.0)
        sol.passes = [PassResult(4, status, 10, 0.5, 1.0)]
        return sol

    script = [outcome("Restoration_Failed", 1e-3, 1.0),
              outcome("Solved_To_Acceptable_Level", 1e-7, 2.0),
              outcome("Solve_Succeeded", 1e-12, 3.0)]
    calls = []

    def scripted(model_, settings_, N, guess, verbose, mu, budget=None):
        calls.append((mu, float(np.asarray(guess.states)[0, 0])))
        return script[len(calls) - 1]

    monkeypatch.setattr(solve_mod, "_solve_once", scripted)
    guess = Guess(t, np.zeros((10, 5)), np.zeros((4, 5)), 0.6, "UVG step")
    result = solve_mod.solve_pass(model, settings, 4, guess)
    # the restart starts from the acceptable iterate (violation 1e-7), not the first
    assert calls == [("adaptive", 0.0), ("monotone", 0.0), ("monotone", 2.0)]
    assert result.success and result.passes[0].iterations == 30
    assert result.passes[0].solve_time_s == pytest.approx(1.5)
    # a success needs no further attempt
    calls.clear()
    script[:] = [outcome("Solve_Succeeded", 0.0, 5.0)]
    assert solve_mod.solve_pass(model, settings, 4, guess).passes[0].iterations == 10
    assert calls == [("adaptive", 0.0)]
    # a trial with an iteration budget (a move of the schedule's search): one attempt
    calls.clear()
    script[:] = [outcome("Maximum_Iterations_Exceeded", 1e-3, 6.0)]
    assert not solve_mod.solve_pass(model, settings, 4, guess, budget=5).success
    assert calls == [("adaptive", 0.0)]


def test_shifted_schedules_move_one_edge_by_one_node_and_keep_the_ends():
    locks = np.array([[1, 1, 1, 1, 1, 1, 1],
                      [0, 1, 0, 0, 1, 1, 1]], bool)
    moves = {label: other.astype(int).tolist() for _, label, other in shifted_schedules(locks)}
    # knee 5's landing at node 1 cannot move earlier (node 0 is the impact's), its
    # release at node 2 and landing at node 4 move both ways; knee 3 has no edge
    assert moves == {
        "knee 5 landing at node 1 a node later": [[1] * 7, [0, 0, 0, 0, 1, 1, 1]],
        "knee 5 release at node 2 a node earlier": [[1] * 7, [0, 0, 0, 0, 1, 1, 1]],
        "knee 5 release at node 2 a node later": [[1] * 7, [0, 1, 1, 0, 1, 1, 1]],
        "knee 5 landing at node 4 a node earlier": [[1] * 7, [0, 1, 0, 1, 1, 1, 1]],
        "knee 5 landing at node 4 a node later": [[1] * 7, [0, 1, 0, 0, 0, 1, 1]],
    }
    # a landing at node N-1 cannot move later: node N stays on the cap
    assert [label for _, label, _ in shifted_schedules(np.array([[1, 1, 1], [0, 0, 1]], bool))
            ] == ["knee 5 landing at node 2 a node earlier"]


def test_the_cap_schedule_search_ends_where_no_one_node_move_pays(model, small, reference):
    """solve_best's schedule search: the solution is a local optimum of J over the cap
    schedule (each one-node move of a landing or release, solved on the same grid, is
    no cheaper), and it is no dearer than the solve on the seed's own schedule."""
    plain = solve_topt(model, small.settings, reference.as_guess())
    assert plain.success and small.cost <= plain.cost * (1 + 1e-9)
    final = dataclasses.replace(small.settings, passes=(small.N,))
    for _, label, locks in shifted_schedules(small.locks):
        moved = solve_topt(model, final, dataclasses.replace(small.as_guess(), locks=locks))
        assert not (moved.success and moved.cost < small.cost * (1 - 1e-6)), label


def test_without_the_schedule_search_a_start_keeps_its_schedule(model, small,
                                                                 monkeypatch):
    """ToptSettings.schedule_search False: the pass's solution is the result, no move
    of its schedule is solved (a solve here fails the test)."""
    def no_solve(*args, **kwargs):
        raise AssertionError("a move was solved")

    monkeypatch.setattr("uvg_ros.optim.multistart.solve_topt", no_solve)
    off = dataclasses.replace(small.settings, schedule_search=False)
    starts: list = []
    assert _refine_schedule(model, off, small, starts) is small and starts == []
    with pytest.raises(AssertionError, match="a move was solved"):
        _refine_schedule(model, small.settings, small, starts)


def test_a_problem_solved_again_holds_the_schedule_it_is_given(model, small):
    """The cap schedule is the built problem's parameters (problem.set_schedule): the
    search's moves solve one problem per grid, each with its own schedule. On the cap a
    knee's cap torque pushes and it does not accelerate; off it the torque is zero; at a
    landing the knee is at its cap at rest. A schedule left over from the solve before
    breaks this at the moved node. 1e-7: IPOPT's tol is 1e-8, and these rows are met to
    ~1e-10 here (N m; rad/s^2 recomputed from the model's rhs, rad, rad/s)."""
    final = dataclasses.replace(small.settings, passes=(small.N,))
    engage = knee_lower_bound(model, small.settings)
    na, tol = model.n_angles, 1e-7
    solved = 0
    for _, label, locks in shifted_schedules(small.locks):
        moved = solve_topt(model, final, dataclasses.replace(small.as_guess(), locks=locks))
        if not moved.success:
            continue
        solved += 1
        assert np.array_equal(moved.locks, locks), label
        for col, knee in enumerate(KNEES):
            on, cap = locks[col], moved.cap[col]
            angle, rate = moved.z[knee - JOINTS.start], moved.z[na + knee - JOINTS.start]
            assert np.abs(cap[~on]).max(initial=0) <= tol, label
            assert cap[on].min() >= -tol, label
            assert np.abs(moved.dz[na + knee - JOINTS.start, on]).max() <= tol, label
            landing = np.flatnonzero(on[1:] & ~on[:-1]) + 1
            assert np.abs(angle[landing] - engage).max(initial=0) <= tol, label
            assert np.abs(rate[landing]).max(initial=0) <= tol, label
    assert solved >= 1  # of its 2 moves: both in a process of their own, 1 in a suite run


def test_a_problem_built_for_one_cap_schedule_solves_another_as_a_fresh_build(model, small):
    """The cap schedule is a parameter of the built NLP (problem.cst_kneecaps): a solve
    on a moved schedule with the cached problem is the solve of a problem built for that
    schedule alone, to IPOPT's tolerance."""
    from uvg_ros.optim import solve as solve_mod

    final = dataclasses.replace(small.settings, passes=(small.N,))
    moved = [locks for _, _, locks in shifted_schedules(small.locks)]
    assert moved
    seed = dataclasses.replace(small.as_guess(), locks=moved[0])
    solve_topt(model, final, small.as_guess())          # the problem, cached on its schedule
    reused = solve_topt(model, final, seed)
    solve_mod._PROBLEMS.clear()
    fresh = solve_topt(model, final, seed)              # built with the moved schedule
    assert np.array_equal(reused.locks, moved[0]) and np.array_equal(fresh.locks, moved[0])
    assert reused.status == fresh.status
    if fresh.success:
        assert reused.cost == pytest.approx(fresh.cost, rel=1e-6)


def test_a_multistart_solves_a_seed_once(model, monkeypatch):
    """multistart.Repeats: a pass from the same seed under the same settings is solved
    once, a seed further than SAME_SEED_ATOL is another. Solves are scripted (their J
    is the seed's mark)."""
    from uvg_ros.optim import multistart
    from uvg_ros.optim.solution import Guess, PassResult, ToptSolution

    t = np.linspace(0.0, 0.6, 5)
    calls = []

    def scripted(model_, settings_, guess, verbose=False, on_pass=None, budget=None):
        N = settings_.passes[-1]
        calls.append((guess.source, N))
        cost = float(np.asarray(guess.states)[0, 0]) + (0.0 if N == 15 else -0.01)
        sol = ToptSolution({}, settings_, np.linspace(0.0, 0.6, N + 1),
                           np.full((10, N + 1), cost), np.zeros((10, N + 1)),
                           np.zeros((4, N + 1)), cost, "Solve_Succeeded", 0.0, 0.0)
        sol.passes = [PassResult(N, sol.status, 10, 0.1, cost)]
        sol.energy_audit = {"residual_rel": 0.0}
        return sol

    monkeypatch.setattr(multistart, "solve_topt", scripted)
    repeats = multistart.Repeats()
    seed = Guess(t, np.ones((10, 5)), np.zeros((4, 5)), 0.6, "a")
    settings = ToptSettings(speed=0.3, passes=(15,), schedule_search=False)
    first = repeats.solve(model, settings, seed)
    again = repeats.solve(model, settings, dataclasses.replace(seed, source="b"))
    other = repeats.solve(model, settings, dataclasses.replace(
        seed, states=np.full((10, 5), 1.0 + 10 * multistart.SAME_SEED_ATOL)))
    assert [c[0] for c in calls] == ["a", "a"] and not first.reused and again.reused
    assert again.cost == first.cost and not other.reused
