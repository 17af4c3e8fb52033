"""The TOPT driver: one IPOPT pass of problem 16 (``solve_pass``), and the list of passes
(``solve_topt``, N = 15 then 40 by default), each seeded by the last; the first from a
``Guess`` (a simulated step, ``guess.guess_from_trajectory``, or an earlier solution,
Algorithm 1 lines 9-13).

The solution carries the resolved settings, the model's fingerprint, the collocation
defect recomputed from the grid and the step's open-loop COT.
"""

from __future__ import annotations

import time

import numpy as np

from uvg_ros import progress
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.fingerprint import model_fingerprint
from uvg_ros.optim.problem import build
from uvg_ros.optim.solution import Guess, PassResult, ToptError, ToptSettings, ToptSolution
from uvg_ros.optim.verify import collocation_defect, node_rates, open_loop_cot


def solve_pass(model: BipedModel, settings: ToptSettings, N: int, guess: Guess,
               verbose: bool = False) -> ToptSolution:
    """One collocation pass with N intervals from ``guess``; never raises on a failed
    solve (see ``status``/``success``)."""
    opti, st, cost = build(model, settings, N)
    st.initial_guess(guess.times, guess.states, guess.controls, guess.period)
    opti.solver("ipopt", {"print_time": False},
                {"tol": settings.tol, "max_iter": settings.max_iter,
                 "print_level": 5 if verbose else 0, "sb": "yes"})
    start = time.perf_counter()
    try:
        sol = opti.solve()
    except RuntimeError:
        # A failed solve: its last iterate, reported with IPOPT's status.
        sol = opti.debug
    wall = time.perf_counter() - start
    stats = opti.stats()
    status = str(stats.get("return_status", "unknown"))
    values = sol.value
    T = float(values(st.T))
    z, u = np.atleast_2d(values(st.Z)), np.atleast_2d(values(st.U))
    g, lbg, ubg = (np.atleast_1d(values(x)) for x in (opti.g, opti.lbg, opti.ubg))
    violation = float(np.max(np.concatenate([[0.0], lbg - g, g - ubg])))
    result = _solution(model, settings, T, z, u, float(values(cost)), status, violation)
    result.passes = [PassResult(N, status, int(stats.get("iter_count", -1)), wall,
                                result.cost)]
    return result


def _solution(model, settings, T, z, u, cost, status, violation) -> ToptSolution:
    """The solution on the grid z (10, N+1), u (4, N+1) over [0, T], with dz from the
    model's rhs and the figures that need the model."""
    dz = node_rates(model, z, u, settings.slope)
    t = np.linspace(0.0, T, z.shape[1])
    sol = ToptSolution(model_fingerprint(model.params), settings, t, z, dz, u, cost,
                       status, violation, 0.0)
    sol.max_defect = collocation_defect(model, sol)
    q0 = model.reconstruct[1](z[:, 0])[0]
    qT = model.reconstruct[1](z[:, -1])[0]
    sol.speed = float(qT[0] - q0[0]) / T
    sol.cot_open_loop = open_loop_cot(model, sol)
    return sol


def solve_topt(model: BipedModel, settings: ToptSettings, guess: Guess,
               verbose: bool = False, on_pass=None) -> ToptSolution:
    """All passes of ``settings.passes``, each seeded by the previous one. Stops at the
    first pass that does not succeed and returns it (``success`` False); ``passes``
    lists every pass run. ``on_pass(solution)`` is called after each pass."""
    if not settings.passes:
        raise ToptError("TOPT needs at least one pass (settings.passes is empty)")
    history: list[PassResult] = []
    first = guess.source
    with progress.bar("TOPT", total=len(settings.passes), unit="passes") as shown:
        for N in settings.passes:
            shown.update(detail=f"IPOPT on N={N}")
            result = solve_pass(model, settings, N, guess, verbose)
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
