"""Multi-start TOPT with an optimality self-check against UVG's step.

``solve_best`` runs the passes of ``solve.solve_topt`` from every seed (UVG's step at
the speed where UVG walks there, Algorithm 1 line 10; a neighbouring TOPT solution;
a simulated step once per reading of its knee's bounce on the cap, ``_other_readings``),
each pass followed by a local search on the rigid caps' schedule, which a solve keeps
fixed (``solve_searched``, ``_refine_schedule``), scans a few fixed step periods T on
the first pass (J and COT against T; the best of them seeds one more free-T solve),
keeps the cheapest successful solution and then checks it (a pass already solved
from the same seed in this multi-start is not solved again, ``Repeats``):

* energy audit: |net motor work - (impact loss + cap dissipation + energy change)|
  <= ``AUDIT_TOLERANCE`` of the absolute motor work, else ``Energy_Audit_Failed``;
* optimality: UVG's step evaluated in this problem's objective and constraints
  (``evaluate_step``); if it is feasible, J_TOPT <= (1 + ``optimality_tol``) J_UVG
  (effort) or eq. 25 of the optimum <= (1 + ``optimality_tol``) eq. 25 of UVG's step
  (cot, ``beats_uvg``), else one more solve from UVG's step (for cot also from the
  effort optimum) and, failing that, ``Not_Optimal_Vs_UVG``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from uvg_ros.metrics.clearance import minimal_step_clearance
from uvg_ros.metrics.cot import energy, motor_power
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import JOINTS, KNEES
from uvg_ros.optim.problem import build, knee_lower_bound, seed_power_slacks
from uvg_ros.optim.solution import Guess, ToptSettings, ToptSolution
from uvg_ros.optim.solve import ADAPTIVE_MAX_ITER, _guess_caps, cap_schedule, solve_topt

#: Largest |energy audit residual| / absolute motor work accepted.
AUDIT_TOLERANCE = 0.01

#: Constraint groups (``problem.build``'s ``st.groups``) a simulated step is judged
#: on. "dynamics" (collocation defects, periodicity) and "kneecaps" (the rigid cap's
#: holding conditions) are the transcription of the model, which a simulated step of
#: the model (with its compliant cap) meets in continuous time, not on the grid.
JUDGED = ("speed", "clearance", "knees", "heelstrike", "liftoff", "stance_foot",
          "impact_locks", "bounds")

#: Feasibility tolerance (m, rad, m/s, N) of a simulated step in TOPT's constraints:
#: its samples are 1 ms apart, so its last one is up to 1 ms before the heelstrike
#: (swing foot ~1e-3 m above the ground at ~1 m/s).
FEASIBILITY_TOL = 2e-3


def evaluate_step(model: BipedModel, settings: ToptSettings, step: Guess, N: int) -> dict:
    """A sampled step (e.g. UVG's) on TOPT's N-interval grid: its cost J (TOPT's own
    objective), its eq. 25 and clearance from its own samples (``cot``,
    ``min_clearance_m``), the largest violation of each constraint group and the worst
    judged one; ``feasible`` if the judged groups (``JUDGED``) are within
    ``FEASIBILITY_TOL`` and the step clears the floor on its own samples (to
    ``CLEARANCE_TOL``: the grid's interpolant of a simulated step is not the step). Its knees,
    which rest a fraction of a degree into the compliant cap, are put on the rigid cap
    (clipped to ``knee_lower_bound``) for the grid's groups; the clearance is the step's
    own (the clipped knee is a flexed one, which before the heelstrike dips the swing
    foot by ~16 um through the ground)."""
    clearance = minimal_step_clearance(model, step.times, step.states, step.period)
    states = np.array(step.states, float)
    lo = knee_lower_bound(model, settings)
    for k in KNEES:
        states[k - JOINTS.start] = np.maximum(states[k - JOINTS.start], lo)
    step = dataclasses.replace(step, states=states)
    locks = cap_schedule(model, step, N) if settings.kneecap == "rigid" else None
    opti, st, J = build(model, settings, N, locks)
    st.initial_guess(step.times, step.states, step.controls, step.period,
                     _guess_caps(model, settings, step))
    seed_power_slacks(opti, st)
    at = opti.initial()
    g = np.atleast_1d(opti.value(opti.g, at)).ravel()
    lbg = np.atleast_1d(opti.value(opti.lbg, at)).ravel()
    ubg = np.atleast_1d(opti.value(opti.ubg, at)).ravel()
    excess = np.maximum(0.0, np.maximum(lbg - g, g - ubg))
    groups = {name: float(excess[a:b].max()) if b > a else 0.0
              for name, (a, b) in st.groups.items()}
    groups["clearance"] = max(0.0, settings.clearance - clearance)
    worst = max(JUDGED, key=lambda name: groups[name] / _tolerance(name))
    feasible = all(groups[name] <= _tolerance(name) for name in JUDGED)
    cot_objective = None   # JSON's null: the effort objective has none
    if settings.objective == "cot":
        p = model.params
        cot_objective = float(opti.value(st.work, at)) / (
            p.total_mass * p.gravity * float(opti.value(st.hip_advance, at)))
    return {"cost": float(opti.value(J, at)), "cot_objective": cot_objective,
            "N": N, "violations": groups,
            "max_judged_violation": max(groups[name] for name in JUDGED),
            "worst_violation": {"group": worst, "value": groups[worst]},
            "feasible": bool(feasible), "period_s": float(step.period),
            "cot": sampled_cot(model, step), "min_clearance_m": clearance}


#: Clearance tolerance (m) of a sampled step, judged on its own samples: IPOPT's
#: feasibility on a TOPT plan's nodes, far below any floor.
CLEARANCE_TOL = 1e-6


def _tolerance(group: str) -> float:
    """What a judged group's violation is measured against (``evaluate_step``)."""
    return CLEARANCE_TOL if group == "clearance" else FEASIBILITY_TOL


def sampled_cot(model: BipedModel, step: Guess) -> float:
    """Eq. 25 of a sampled step (leg 1 in stance) from its own samples: the trapezoid
    of the motors' absolute power over the step's distance (``metrics.cot``)."""
    rates = np.array([model.joint_rates(np.asarray(model.reconstruct[1](z)[1]).ravel())
                      for z in np.asarray(step.states, float).T])
    work = float(energy(step.times, motor_power(np.asarray(step.controls).T, rates)).sum())
    x = [float(model.reconstruct[1](step.states[:, i])[0][0]) for i in (0, -1)]
    p = model.params
    return work / (p.total_mass * p.gravity * (x[1] - x[0]))


def time_scaled(guess: Guess, period: float) -> Guess:
    """The guess stretched in time to ``period`` s (states' rates scaled to match)."""
    scale = period / guess.period
    states = np.array(guess.states, float)
    na = states.shape[0] // 2
    states[na:] /= scale
    return Guess(np.asarray(guess.times) * scale, states, np.asarray(guess.controls),
                 period, f"{guess.source} stretched to T={period:g} s", guess.caps,
                 guess.locks)


def shifted_schedules(locks: np.ndarray) -> list[tuple[tuple, str, np.ndarray]]:
    """The cap schedules one node from ``locks`` (2, N+1): each knee's every landing
    (free, then on its cap) and release (on, then free) a node earlier or later, as
    (move: knee, edge, direction; a label; the schedule). Nodes 0 and N keep their
    state (the impact decides both)."""
    locks = np.asarray(locks, bool)
    last = locks.shape[1] - 1
    out = []
    for row, knee in enumerate(KNEES):
        for j in np.flatnonzero(locks[row, :-1] != locks[row, 1:]):
            edge = "landing" if locks[row, j + 1] else "release"
            for moved, node, value in (("earlier", j, locks[row, j + 1]),
                                       ("later", j + 1, locks[row, j])):
                if 0 < node < last:
                    other = locks.copy()
                    other[row, node] = value
                    out.append(((knee, edge, moved),
                                f"knee {knee} {edge} at node {j + 1} a node {moved}", other))
    return out


#: Iterations a move of the cap schedule's search may take: one adaptive attempt, no
#: monotone fallback or restart (a move starts at a converged optimum with one node's
#: contact changed; one that does not converge is not taken). A budget of 250 (with
#: the fine passes run only from the cheapest coarse optima) took one 0.3 m/s effort
#: solve from 284 to 147 s at the same J, but cost the cot objective its optimum: its
#: moves took another path (7 of 20 ran out) and ended at J 0.0073724, against
#: 0.0070952 or lower without.
MOVE_MAX_ITER = ADAPTIVE_MAX_ITER


def _refine_schedule(model: BipedModel, settings: ToptSettings, best: ToptSolution,
                     starts: list, verbose=False, on_pass=None,
                     solve=None) -> ToptSolution:
    """Local search on the rigid caps' schedule, which a solve keeps fixed: the best
    solution solved again on its own grid with a schedule a node away
    (``shifted_schedules``), the last move that paid tried first; the first cheaper
    one is kept and the search goes on from it, until no move lowers J. A landing that
    falls between the coarse pass's nodes is put on a fine node by rounding, and each
    node it moves is worth several % of J (docs/topt_nmpc.md, "The cap schedule's
    local search")."""
    if (settings.kneecap != "rigid" or not settings.schedule_search or not best.success
            or best.locks is None):
        return best
    final = dataclasses.replace(settings, passes=(best.N,))
    solve = solve or solve_topt
    paid = None
    for _ in range(best.N):  # a landing crosses the grid at most once
        if best.locks is None:  # every rigid-cap solve has one
            break
        moves = sorted(shifted_schedules(best.locks), key=lambda m: m[0] != paid)
        for move, label, locks in moves:
            seed = dataclasses.replace(best.as_guess(), locks=locks,
                                       source=f"{best.guess}; cap schedule: {label}")
            sol = solve(model, final, seed, verbose, on_pass, MOVE_MAX_ITER)
            starts.append(_record(seed.source, sol))
            if sol.success and sol.cost < best.cost * (1 - 1e-6):
                sol.passes = best.passes + sol.passes
                sol.guess = best.guess  # where the first pass started; moves in starts
                best, paid = sol, move
                break
        else:
            break
    return best


def solve_searched(model: BipedModel, settings: ToptSettings, seed: Guess, starts: list,
                   verbose=False, on_pass=None, solve=None) -> ToptSolution:
    """``solve.solve_topt``'s passes from ``seed`` with the cap schedule's search
    (``_refine_schedule``) after each: on the coarse pass a move costs a ~1-2 s solve
    and takes a landing ~3 fine nodes, so the fine pass starts near its best schedule
    and needs a move or two (from UVG's step at a* = -1.1 deg the fine pass alone made
    14 moves of ~5-10 s). The moves' records go to ``starts``; ``solve`` runs each pass
    (``solve.solve_topt``, or ``Repeats.solve``)."""
    passes = list(settings.passes)
    if seed.grid is not None:  # as solve_topt: no coarser pass than the seed's grid
        passes = [N for N in passes if N >= seed.grid] or passes[-1:]
    guess, history = seed, []
    solve = solve or solve_topt
    for N in passes:
        one = dataclasses.replace(settings, passes=(N,))
        result = solve(model, one, guess, verbose, on_pass)
        if result.success:
            result = _refine_schedule(model, one, result, starts, verbose, on_pass, solve)
        history += result.passes
        if not result.success:
            break
        guess = result.as_guess()
    result.passes = history
    result.guess = seed.source
    result.settings = settings  # all passes asked for, not the last one's
    return result


#: Seeds closer than this (rad, rad/s, N m, s) are the same seed (``Repeats``): the
#: solutions of one problem that IPOPT reaches from different starts agree to ~1e-8.
SAME_SEED_ATOL = 1e-6


def same_seed(a: Guess, b: Guess) -> bool:
    """``a`` and ``b`` are one start: the same samples (to ``SAME_SEED_ATOL``), cap
    schedule, grid and reading of a simulated step's knee bounces."""
    def close(x, y):
        if x is None or y is None:
            return x is None and y is None
        x, y = np.asarray(x, float), np.asarray(y, float)
        return x.shape == y.shape and bool(np.allclose(x, y, rtol=0, atol=SAME_SEED_ATOL))

    return (a.grid == b.grid and a.knee_landing == b.knee_landing
            and abs(a.period - b.period) <= SAME_SEED_ATOL
            and (a.locks is None if b.locks is None
                 else a.locks is not None and np.array_equal(a.locks, b.locks))
            and all(close(x, y) for x, y in ((a.times, b.times), (a.states, b.states),
                                             (a.controls, b.controls), (a.caps, b.caps))))


class Repeats:
    """The passes one multi-start has solved, so that a start that reaches a point an
    earlier start passed through (at 0.3 m/s all three readings of UVG's step meet at
    the coarse pass's optimum and search on along the same moves) is not solved on
    again: the same settings from the same seed (``same_seed``) is the same IPOPT run.
    ``solve`` has ``solve.solve_topt``'s signature; a repeat is a copy marked
    ``reused``."""

    def __init__(self):
        self.done: list[tuple[ToptSettings, int | None, Guess, ToptSolution]] = []

    def solve(self, model, settings, seed, verbose=False, on_pass=None,
              budget=None) -> ToptSolution:
        for done_settings, done_budget, done_seed, sol in self.done:
            if (done_settings, done_budget) == (settings, budget) and \
                    same_seed(done_seed, seed):
                return dataclasses.replace(sol, passes=list(sol.passes), reused=True)
        sol = solve_topt(model, settings, seed, verbose, on_pass, budget)
        self.done.append((settings, budget, seed,
                          dataclasses.replace(sol, passes=list(sol.passes))))
        return sol


#: The other readings of a simulated step's knee bounces (``solve.cap_schedule``), as
#: the labels of their starts.
OTHER_READINGS = {"first": "knees held from their first landing",
                  "copied": "knee bounces as simulated"}


def _other_readings(model: BipedModel, settings: ToptSettings, seed: Guess) -> list[Guess]:
    """A simulated step whose knee bounces on its cap on the first pass's grid, once
    more per other reading of the bounce whose schedule differs (the seed itself frees
    the knee until its last landing); none for a TOPT solution (its own schedule). Which
    reading is cheapest differs (docs/topt_nmpc.md, "Knee bounces")."""
    if settings.kneecap != "rigid" or seed.locks is not None or seed.knee_landing != "last":
        return []
    N = settings.passes[0]
    schedules = [cap_schedule(model, seed, N)]
    others = []
    for reading, label in OTHER_READINGS.items():
        other = dataclasses.replace(seed, knee_landing=reading,
                                    source=f"{seed.source}, {label}")
        schedule = cap_schedule(model, other, N)
        if not any(np.array_equal(schedule, s) for s in schedules):
            schedules.append(schedule)
            others.append(other)
    return others


def _record(label: str, sol: ToptSolution) -> dict:
    return {"start": label, "status": sol.status, "N": sol.N, "cost": sol.cost,
            "reused": sol.reused,
            "step_period_s": sol.period, "cot_open_loop": sol.cot_open_loop,
            "min_clearance_m": sol.min_clearance_m,
            "cot_net_open_loop": sol.cot_net_open_loop,
            "energy_audit_residual": sol.energy_audit.get("residual_rel")}


def beats_uvg(settings: ToptSettings, sol: ToptSolution, check: dict) -> bool:
    """The self-check's test: the optimum no worse than UVG's step (``optimality_tol``)
    in what the objective minimises: J for "effort", eq. 25 (open loop, against the
    step's own samples) for "cot"."""
    if settings.objective == "cot":
        return sol.cot_open_loop <= (1 + settings.optimality_tol) * check["cot"]
    return sol.cost <= (1 + settings.optimality_tol) * check["cost"]


def _check_against_uvg(model, settings, best, uvg, searched, verbose) -> ToptSolution:
    """UVG's step judged in this problem (``evaluate_step``); where it is feasible and
    beats ``best``, one more solve from it with T held at its period on the first pass,
    then free, and for the cot objective one from the effort optimum; still beaten, the
    status says so (``Not_Optimal_Vs_UVG``)."""
    check = evaluate_step(model, settings, uvg, best.N)
    check["optimality_tol"] = settings.optimality_tol
    check["retried_from_uvg"] = check["retried_from_effort"] = False
    if best.success and check["feasible"] and not beats_uvg(settings, best, check):
        # the UVG seed already ran free; once more held at UVG's own period
        held = dataclasses.replace(settings, passes=settings.passes[:1],
                                   period_bounds=(uvg.period, uvg.period))
        seed = solve_topt(model, held, uvg, verbose).as_guess()
        retry = searched(seed, f"retry: {uvg.source}")
        check["retried_from_uvg"] = True
        if retry.success and retry.cost < best.cost:
            best = retry
        if settings.objective == "cot" and not beats_uvg(settings, best, check):
            best = _retry_from_effort(model, settings, best, uvg, searched, verbose)
            check["retried_from_effort"] = True
        if not beats_uvg(settings, best, check):
            best.status = "Not_Optimal_Vs_UVG"
    best.cost_uvg = check["cost"]
    best.uvg_check = check
    return best


def _retry_from_effort(model, settings, best, seed, searched, verbose) -> ToptSolution:
    """The cot problem once more from the effort optimum at the same speed and floor
    (solved from ``seed``): a start of another shape than UVG's and the neighbours'."""
    effort = dataclasses.replace(settings, objective="effort")
    start = solve_searched(model, effort, seed, [], verbose)
    if not start.success:
        return best
    guess = start.as_guess()
    guess.source = f"effort optimum from {seed.source}"
    retry = searched(guess, f"retry: {guess.source}")
    return retry if retry.success and retry.cost < best.cost else best


def solve_best(model: BipedModel, settings: ToptSettings, seeds: list[Guess],
               uvg: Guess | None = None, periods=(), verbose=False,
               on_pass=None, solve_from_uvg: bool = True) -> ToptSolution:
    """The cheapest successful solution from all starts, checked (module docstring).
    ``seeds``: guesses for full solves; ``uvg``: UVG's step at this speed (or None,
    where UVG does not walk at it), also a seed; ``periods``: step periods (s) scanned
    with T fixed on the first pass; ``solve_from_uvg`` False: UVG's step is the
    optimality check's reference only, not a start (a retry from neighbouring solutions
    after a solve from it failed). ``starts`` on the result records every start."""
    seeds = list(seeds) + ([uvg] if uvg is not None and solve_from_uvg else [])
    seeds += [other for seed in seeds for other in _other_readings(model, settings, seed)]
    if not seeds:
        raise ValueError("solve_best needs at least one seed")
    starts: list = []
    candidates = []
    repeats = Repeats()

    def searched(seed: Guess, label: str) -> ToptSolution:
        """``solve_searched`` from ``seed``, recorded as ``label`` and then its moves."""
        moves: list = []
        sol = solve_searched(model, settings, seed, moves, verbose, on_pass, repeats.solve)
        starts.extend([_record(label, sol), *moves])
        return sol

    for seed in seeds:
        candidates.append(searched(seed, seed.source))
    if periods:
        first = dataclasses.replace(settings, passes=settings.passes[:1])
        base = min((c for c in candidates if c.success), key=lambda c: c.cost,
                   default=None)
        base_guess = base.as_guess() if base is not None else seeds[0]
        scanned = []
        for T in periods:
            fixed = dataclasses.replace(first, period_bounds=(float(T), float(T)))
            sol = solve_topt(model, fixed, time_scaled(base_guess, float(T)), verbose)
            starts.append(_record(f"T fixed at {T:g} s", sol))
            if sol.success:
                scanned.append(sol)
        if scanned:
            seed = min(scanned, key=lambda c: c.cost).as_guess()
            seed.source = f"best fixed-T solution (T={seed.period:g} s)"
            candidates.append(searched(seed, seed.source))
    ok = [c for c in candidates if c.success]
    best = min(ok, key=lambda c: c.cost) if ok else candidates[-1]
    if uvg is not None:
        best = _check_against_uvg(model, settings, best, uvg, searched, verbose)
    if best.success and not best.energy_audit.get("residual_rel", math.inf) <= AUDIT_TOLERANCE:
        best.status = "Energy_Audit_Failed"
    best.starts = starts
    return best
