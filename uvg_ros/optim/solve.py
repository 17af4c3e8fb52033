"""The TOPT driver: one IPOPT pass of problem 16 (``solve_pass``), and the list of passes
(``solve_topt``, N = 15 then 40 by default), each seeded by the last; the first from a
``Guess`` (a simulated step, ``guess.guess_from_trajectory``, or an earlier solution,
Algorithm 1 lines 9-13).

The solution carries the resolved settings, the model's fingerprint, the collocation
defect recomputed from the grid and the step's open-loop COT.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import asdict

import numpy as np

from uvg_ros import progress
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.fingerprint import fingerprint_sha256, model_fingerprint
from uvg_ros.model.names import JOINTS, KNEES
from uvg_ros.optim.problem import build, seed_power_slacks, set_schedule, set_values
from uvg_ros.optim.solution import Guess, PassResult, ToptError, ToptSettings, ToptSolution
from uvg_ros.optim.stop import StopCallback, raise_if_stopped
from uvg_ros.optim.verify import (
    collocation_defect,
    compliant_cap_torques,
    dense_clearance,
    energy_audit,
    node_rates,
    open_loop_cot,
)

#: IPOPT's barrier parameter update. "adaptive" (Nocedal, Waechter, Wright 2009) instead
#: of IPOPT's default "monotone": the same optimum to the printed digits (J = 1.907843 at
#: N = 15 and 1.973240 at N = 40 from UVG's step at 0.5056 m/s, both ways) in 99 and 70
#: iterations instead of 523 and 409. The convergence test (``tol``) is unchanged.
#: Adaptive is not better everywhere: it stops at an acceptable level (test_topt.py's
#: N = 10 solve at 0.3 m/s) or runs out of iterations (0.3 m/s from UVG's step at
#: -0.40 deg: 3000 iterations, 113 s) where monotone solves. So a pass that does not
#: succeed adaptive within ``ADAPTIVE_MAX_ITER`` is solved again from the same guess
#: with IPOPT's "monotone" and the full ``max_iter`` (``solve_pass``): never a worse
#: outcome than monotone alone, at the cost of the abandoned attempt.
MU_STRATEGY = "adaptive"
FALLBACK_MU_STRATEGY = "monotone"
#: When both fail: IPOPT once more, monotone, from the failed attempt's last iterate
#: nearest feasibility, with a fresh barrier parameter and filter. Its two attempts
#: often stop close to a point it then solves (acceptable level, failed restoration):
#: the tiny sweep's solves from UVG's steps on config/biped.yaml at N = 20 failed in 2
#: of 4 runs without it, which the last bits of the UVG step decide (which seeds the
#: scan's Newton started from); with the restart they solved in 10 of
#: 10 (J 1.1329 and 1.4258). It does not make every solve robust: from the 0.3123 m/s
#: step with 1e-12 relative noise, 5 of 12 solves still ended at the acceptable level.
#: Most of that fragility was the cap schedule copying the knee's bounce on its cap
#: (``cap_schedule`` now reads it three ways); the restart stays for what is left.
RESTART_MU_STRATEGY = "monotone"
#: Iterations allowed to the adaptive attempt (the most a successful one took in the
#: default sweep: 606, at N = 15).
ADAPTIVE_MAX_ITER = 1000

#: Problems built in this process, by what fixes their structure (``_problem_key``):
#: (opti with its IPOPT instance, transcription, cost). Building one is cheap; IPOPT's
#: first solve of it is not (deriving the NLP's Hessian, and expanding it for small N:
#: 2-3 s at N = 15, against ~13 ms per iteration after), so a later solve on the same
#: grid (another cap schedule of the local search, the next speed of a continuation,
#: a fixed-T scan) reuses it with new parameter values and initial guess.
_PROBLEMS: dict[tuple, tuple] = {}
#: Most problems kept (each holds its expanded NLP, a few MB): a sweep's worker meets
#: up to 2 objectives x 2 grids x 2 impacts (node 0's trailing knee) x 2 barrier updates.
MAX_PROBLEMS = 16


def _problem_key(model: BipedModel, settings: ToptSettings, N: int, locks,
                 mu: str) -> tuple:
    rest = dataclasses.replace(settings, speed=0.0, period_bounds=(0.0, 0.0), passes=(),
                               schedule_search=True)
    # the cap schedule is a parameter (problem.cst_kneecaps) but for node 0's trailing
    # knee, which decides the impact's structure (released or locked)
    return (fingerprint_sha256(model_fingerprint(model.params)), repr(rest), N,
            None if locks is None else bool(np.asarray(locks, bool)[1, 0]), mu)


#: Grids up to this many intervals are expanded to one SX graph (``expand``): evaluated
#: 2-3.5x faster than the MX graph of calls to the model's functions (53 against 120 ms
#: per iteration at N = 15; ~60 against ~210 ms at N = 40 under load 5), at a cost in
#: construction that grows with N (~20 s at N = 40). Since one built problem serves
#: every cap schedule of the search and every speed of a continuation in the process
#: (``_problem_key``), N = 40 is built once and expanded pays: one 0.3 m/s effort solve
#: took 147 s against 176 s unexpanded, the same J (0.420539). The same functions either
#: way.
EXPAND_MAX_N = 40


def _with_ipopt(model, settings, N, locks, print_level, mu=MU_STRATEGY):
    opti, st, cost = build(model, settings, N, locks)
    max_iter = settings.max_iter
    if mu == MU_STRATEGY:
        max_iter = min(max_iter, ADAPTIVE_MAX_ITER)
    # kept with the problem: IPOPT calls it at every iteration (a stop request)
    st.stop_callback = StopCallback(opti.nx, opti.ng, opti.np)
    opti.solver("ipopt", {"print_time": False, "expand": N <= EXPAND_MAX_N,
                          "iteration_callback": st.stop_callback},
                {"tol": settings.tol, "max_iter": max_iter,
                 "mu_strategy": mu, "print_level": print_level, "sb": "yes"})
    return opti, st, cost


def problem_for(model: BipedModel, settings: ToptSettings, N: int, locks=None,
                verbose: bool = False, mu: str = MU_STRATEGY):
    """(opti, transcription, cost) of problem 16 for these settings, N and cap schedule,
    IPOPT attached (barrier update ``mu``), its speed and period bounds those of
    ``settings``: built once per process and structure (``verbose``: a one-off that
    prints IPOPT's iterations)."""
    if verbose:
        return _with_ipopt(model, settings, N, locks, 5, mu)
    key = _problem_key(model, settings, N, locks, mu)
    if key not in _PROBLEMS:
        while len(_PROBLEMS) >= MAX_PROBLEMS:
            _PROBLEMS.pop(next(iter(_PROBLEMS)))
        _PROBLEMS[key] = _with_ipopt(model, settings, N, locks, 0, mu)
    opti, st, cost = _PROBLEMS[key]
    set_values(opti, st, settings)
    if locks is not None:
        set_schedule(opti, st, settings, locks)
    return opti, st, cost


def solve_pass(model: BipedModel, settings: ToptSettings, N: int, guess: Guess,
               verbose: bool = False, budget: int | None = None) -> ToptSolution:
    """One collocation pass with N intervals from ``guess``: IPOPT's adaptive barrier
    update; if that does not succeed the monotone one from the same guess
    (``MU_STRATEGY``); if neither does, a monotone warm restart from the failed attempt
    nearest feasibility (``RESTART_MU_STRATEGY``). The pass's record counts the
    iterations and time of every attempt. Never raises on a failed solve (see
    ``status``/``success``). With an iteration ``budget``: a trial (a move of the cap
    schedule's search), the adaptive attempt alone, stopped after ``budget``
    iterations (status ``Maximum_Iterations_Exceeded``)."""
    attempts = [_solve_once(model, settings, N, guess, verbose, MU_STRATEGY, budget)]
    if budget is not None:
        return attempts[0]
    if not attempts[-1].success:
        attempts.append(_solve_once(model, settings, N, guess, verbose,
                                    FALLBACK_MU_STRATEGY))
    if not attempts[-1].success:
        # the warm restart (RESTART_MU_STRATEGY); an iterate with a NaN is no start
        near = min(attempts, key=lambda a: a.max_violation
                   if np.isfinite(a.max_violation) else math.inf)
        if np.isfinite(near.max_violation) and np.all(np.isfinite(near.z)):
            restart = near.as_guess()
            restart.source = guess.source
            attempts.append(_solve_once(model, settings, N, restart, verbose,
                                        RESTART_MU_STRATEGY))
    result = attempts[-1]
    last = result.passes[0]
    result.passes = [PassResult(N, last.status, sum(a.passes[0].iterations for a in attempts),
                                sum(a.passes[0].solve_time_s for a in attempts), last.cost)]
    return result


def _solve_once(model, settings, N, guess, verbose, mu, budget=None) -> ToptSolution:
    """One IPOPT attempt (at most ``budget`` iterations, None: IPOPT's own limit);
    ``stop.ToptInterrupted`` if a stop was requested before or during it."""
    raise_if_stopped()
    locks = cap_schedule(model, guess, N) if settings.kneecap == "rigid" else None
    opti, st, cost = problem_for(model, settings, N, locks, verbose, mu)
    st.initial_guess(guess.times, guess.states, guess.controls, guess.period,
                     _guess_caps(model, settings, guess))
    seed_power_slacks(opti, st)
    st.stop_callback.start(budget)
    start = time.perf_counter()
    try:
        sol = opti.solve()
    except RuntimeError:
        # A failed solve: its last iterate, reported with IPOPT's status.
        sol = opti.debug
    wall = time.perf_counter() - start
    raise_if_stopped()
    stats = opti.stats()
    status = str(stats.get("return_status", "unknown"))
    if st.stop_callback.over_budget:
        status = "Maximum_Iterations_Exceeded"
    values = sol.value
    T = float(values(st.T))
    z, u = np.atleast_2d(values(st.Z)), np.atleast_2d(values(st.U))
    cap = np.atleast_2d(values(st.L)) if st.L is not None else None
    g, lbg, ubg = (np.atleast_1d(values(x)) for x in (opti.g, opti.lbg, opti.ubg))
    violation = float(np.max(np.concatenate([[0.0], lbg - g, g - ubg])))
    result = _solution(model, settings, T, z, u, float(values(cost)), status, violation,
                       cap)
    if settings.objective == "cot":
        p = model.params
        result.cot_objective = float(values(st.work)) / (
            p.total_mass * p.gravity * float(values(st.hip_advance)))
    result.locks = locks
    result.passes = [PassResult(N, status, int(stats.get("iter_count", -1)), wall,
                                result.cost)]
    return result


def cap_schedule(model: BipedModel, guess: Guess, N: int) -> np.ndarray:
    """(2, N+1) bool: where each knee is on its rigid cap on an N-interval grid, from
    the guess: its own schedule (nearest node in time) or, for a simulated step, where
    its knee is within the impact's lock tolerance of the cap (the simulator's own
    rule for "on the cap"), read by ``guess.knee_landing``: its bounces on the cap as
    one clean contact ("last": ``free_until_last_landing``; "first":
    ``held_from_first_landing``) or as simulated ("copied"). Both knees are on their
    caps at T."""
    frac = np.linspace(0.0, 1.0, N + 1)
    times = np.asarray(guess.times, float)
    pick = np.clip(np.searchsorted(times, frac * guess.period), 0, len(times) - 1)
    if guess.locks is not None:
        # nearest node: on the guess's own grid (a continuation at the same N) each node
        # keeps its state (the next sample up moved the schedule by a node wherever
        # k T / N rounded above the guess's own node time)
        below = np.clip(pick - 1, 0, len(times) - 1)
        nearer = np.abs(times[below] - frac * guess.period) <= \
            np.abs(times[pick] - frac * guess.period)
        locks = np.asarray(guess.locks, bool)[:, np.where(nearer, below, pick)]
    else:
        lock = math.radians(model.params.kneecap.engage_deg + model.LOCK_TOLERANCE_DEG)
        rows = [k - JOINTS.start for k in KNEES]
        locks = np.asarray(guess.states, float)[rows][:, pick] <= lock
        # the trailing knee at t = 0 is on its cap only if the impact locked it (rate 0)
        rate = abs(float(np.asarray(guess.states, float)[model.n_angles + rows[1], 0]))
        locks[1, 0] = locks[1, 0] and rate < 1e-6
        if guess.knee_landing == "last":
            locks = free_until_last_landing(locks)
        elif guess.knee_landing == "first":
            locks = held_from_first_landing(locks)
        elif guess.knee_landing != "copied":
            raise ValueError(f"knee_landing {guess.knee_landing!r}: not last, first "
                             "or copied")
    locks[:, N] = True
    return locks


# Why a simulated step's schedule is read three ways: its compliant cap lets the swing
# knee bounce after its strike, and a schedule that copies the bounce (on, off, on at
# nodes 11-13 of 20 in the tiny sweep) asks the knee to leave the rigid cap and come
# back within an interval. From the tiny sweep's two UVG steps with 1e-12 relative
# noise, 4 of 16 such solves failed after all three attempts (and so can the
# unperturbed ones) and the rest scattered over local optima (J 1.13-1.80 and
# 1.43-1.99). Each clean reading solved every time to one J per speed. The copy is
# still sometimes the cheapest (0.3 m/s without the clearance floor: J 0.404 against
# 0.513 freed), so multistart.solve_best starts from every reading that differs
# (docs/topt_nmpc.md, "Knee bounces").
def free_until_last_landing(locks: np.ndarray) -> np.ndarray:
    """Each knee off its cap from the first node where it leaves it to its last landing
    (earlier touches dropped). The tiny sweep's steps at N = 20: J 0.825302 and 1.049104
    (12 of 12), against 1.131573 and 1.424065 held from the first landing."""
    freed = np.array(locks, bool)
    for row in freed:
        off = np.flatnonzero(~row)
        if off.size:
            row[off[0]:off[-1] + 1] = False
    return freed


def held_from_first_landing(locks: np.ndarray) -> np.ndarray:
    """Each knee held on its cap from the first node where it lands there (off, then
    on) to T, as a plastic strike on a rigid cap would; a knee that leaves its cap
    before that (a stance knee that flexes) keeps that stretch."""
    held = np.array(locks, bool)
    for row in held:
        off = np.flatnonzero(~row)
        if off.size:
            landed = np.flatnonzero(row[off[0]:])
            if landed.size:
                row[off[0] + landed[0]:] = True
    return held


def _guess_caps(model, settings, guess):
    """Cap torques to seed a rigid-cap pass: the guess's own, else (a simulated step
    with the compliant cap) that cap's torque, evaluated on the guess's states."""
    if settings.kneecap != "rigid":
        return None
    if guess.caps is not None:
        return guess.caps
    return compliant_cap_torques(model, guess.states)


def _solution(model, settings, T, z, u, cost, status, violation, cap=None) -> ToptSolution:
    """The solution on the grid z (10, N+1), u (4, N+1) (and rigid-cap torques cap
    (2, N+1)) over [0, T], with dz from the model's rhs and the figures that need the
    model: defect, speed, COT (eq. 25 and net work), the energy audit."""
    dz = node_rates(model, z, u, settings.slope, cap)
    t = np.linspace(0.0, T, z.shape[1])
    sol = ToptSolution(model_fingerprint(model.params), settings, t, z, dz, u, cost,
                       status, violation, 0.0, cap=cap)
    sol.max_defect = collocation_defect(model, sol)
    q0 = model.reconstruct[1](z[:, 0])[0]
    qT = model.reconstruct[1](z[:, -1])[0]
    sol.speed = float(qT[0] - q0[0]) / T
    sol.cot_open_loop = open_loop_cot(model, sol)
    sol.min_clearance_m = dense_clearance(model, sol)
    audit = energy_audit(model, sol)
    sol.energy_audit = asdict(audit)
    p = model.params
    sol.cot_net_open_loop = audit.motor_work_net / (p.total_mass * p.gravity
                                                     * float(qT[0] - q0[0]))
    return sol


def solve_topt(model: BipedModel, settings: ToptSettings, guess: Guess,
               verbose: bool = False, on_pass=None, budget: int | None = None
               ) -> ToptSolution:
    """All passes of ``settings.passes``, each seeded by the previous one; from a TOPT
    solution (``guess.grid`` set) only the passes at least as fine as its grid (the
    last one if none is): a coarser pass would only blur a converged step (Algorithm 1
    line 12's continuation: the neighbouring speed's N = 40 step seeds N = 40). Stops
    at the first pass that does not succeed and returns it (``success`` False);
    ``passes`` lists every pass run. ``on_pass(solution)`` is called after each pass;
    ``budget``: each pass a trial of at most that many iterations (``solve_pass``)."""
    if not settings.passes:
        raise ToptError("TOPT needs at least one pass (settings.passes is empty)")
    passes = list(settings.passes)
    if guess.grid is not None:
        passes = [N for N in passes if N >= guess.grid] or passes[-1:]
    history: list[PassResult] = []
    first = guess.source
    with progress.bar("TOPT", total=len(passes), unit="passes") as shown:
        for N in passes:
            shown.update(detail=f"IPOPT on N={N}")
            result = solve_pass(model, settings, N, guess, verbose, budget)
            history += result.passes
            result.passes = list(history)
            result.guess = first
            shown.advance(detail=f"N={N}: {result.passes[-1].status}, "
                                 f"{result.passes[-1].iterations} iterations")
            if on_pass is not None:
                on_pass(result)
            if not result.success:
                break
            guess = result.as_guess()
    return result
