"""Gauss-Newton SQP for bound-constrained least squares with soft lower bounds.

    min_x  |r(x)|^2 + sum_j rho_j max(0, lo_j - g_j(x))   s.t.  lower <= x <= upper,
                                                            g_h(x) >= lo_h

(an exact L1 penalty on the m soft bounds ``g >= lo``, rho a scalar or one weight per
bound; optionally ``hard`` more rows g_h >= lo_h kept as linearised hard constraints;
``lo_j = -inf`` leaves a row free). Each iteration
solves, with a casadi conic plugin, the QP of the Gauss-Newton model in the step d
and slacks s (one per soft bound)::

    min_{d, s}  |r + J d|^2 + sum_j rho_j s_j
    s.t.  g + J_g d + s >= lo,  s >= 0,  g_h + J_h d >= lo_h,  lower - x <= d <= upper - x,

then backtracks (halving, down to 0.1) on the merit function. Knows nothing of the
problem behind r and g: the caller passes their evaluation and linearisation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

#: Quiet options per QP plugin (qpOASES prints a banner on construction regardless).
QP_OPTIONS: dict[str, dict] = {
    "qrqp": {"print_iter": False, "print_header": False, "print_info": False},
    "qpoases": {"printLevel": "none"},
    "osqp": {"osqp": {"verbose": False}},
    "daqp": {}, "hpipm": {}}

#: Regularisation added to the QP's Hessian (keeps it positive definite).
REGULARISATION = 1e-8


@dataclass
class SqpResult:
    """x (n,) at the end; status: converged, max_iterations, nonfinite or
    qp_<plugin status>; iterations done; the merit at x (NaN on failure)."""

    x: np.ndarray
    status: str
    iterations: int
    merit: float

    @property
    def failed(self) -> bool:
        return self.status not in ("converged", "max_iterations")


#: linearise(x) -> (r (k,), J (k, n), g (m,), J_g (m, n)); evaluate(x) -> (r, g).
Linearise = Callable[[np.ndarray], tuple]
Evaluate = Callable[[np.ndarray], tuple]


class GaussNewtonSqp:
    """The solver for n variables and m soft bounds, its QP built once."""

    def __init__(self, n: int, m: int, qp_solver: str = "daqp", hard: int = 0):
        self.n, self.m, self.hard = n, m, hard
        H = ca.Sparsity.dense(n + m, n + m)
        A = ca.Sparsity.dense(m + hard, n + m)
        self.qp = ca.conic("gauss_newton_qp", qp_solver, {"h": H, "a": A},
                           dict(QP_OPTIONS.get(qp_solver, {}), error_on_fail=False))

    def solve(self, x, linearise: Linearise, evaluate: Evaluate, lower, upper, lo,
              rho, max_iterations: int, step_tolerance: float) -> SqpResult:
        """From ``x``: up to ``max_iterations`` iterations, converged when the step's max
        |entry| is below ``step_tolerance`` or no descent is found. ``lo`` (m + hard,)
        and g: the soft rows, then the hard ones; rho weighs the soft rows."""
        n, m, hard = self.n, self.m, self.hard
        lo_all = np.asarray(lo, float)
        lo, lo_hard = lo_all[:m], lo_all[m:]
        active = np.isfinite(lo)
        weights = np.broadcast_to(np.asarray(rho, float), lo.shape)

        def merit(r, g):
            g = g[:m]
            viol = (weights[active] * np.maximum(0.0, lo[active] - g[active])).sum() \
                if active.any() else 0.0
            return float(r @ r) + float(viol)

        r, J, g, Jg = linearise(x)
        phi = merit(r, g)
        status, it = "max_iterations", 0
        for it in range(1, max_iterations + 1):
            if not (np.all(np.isfinite(r)) and np.all(np.isfinite(J))):
                return SqpResult(x, "nonfinite", it, math.nan)
            H = np.zeros((n + m, n + m))
            H[:n, :n] = 2 * J.T @ J + REGULARISATION * np.eye(n)
            H[n:, n:] = REGULARISATION * np.eye(m)
            grad = np.concatenate([2 * J.T @ r, np.where(active, weights, 0.0)])
            A = np.vstack([np.hstack([Jg[:m], np.eye(m)]),
                           np.hstack([Jg[m:], np.zeros((hard, m))])])
            lba = np.concatenate([np.where(active, lo - g[:m], -np.inf),
                                  np.where(np.isfinite(lo_hard), lo_hard - g[m:], -np.inf)])
            lbx = np.concatenate([lower - x, np.zeros(m)])
            ubx = np.concatenate([upper - x, np.where(active, np.inf, 0.0)])
            sol = self.qp(h=H, g=grad, a=A, lba=lba, uba=np.full(m + hard, np.inf), lbx=lbx,
                          ubx=ubx)
            stats = self.qp.stats()
            if not stats["success"]:
                return SqpResult(x, f"qp_{stats.get('return_status', 'failed')}", it,
                                 math.nan)
            d = np.asarray(sol["x"]).ravel()[:n]
            alpha = 1.0
            while True:
                phi_new = merit(*evaluate(x + alpha * d))
                if phi_new <= phi or alpha < 0.1:
                    break
                alpha *= 0.5
            if not phi_new <= phi:
                status = "converged"  # no descent along the Gauss-Newton direction
                break
            x = x + alpha * d
            phi = phi_new
            if alpha * np.max(np.abs(d)) < step_tolerance:
                status = "converged"
                break
            r, J, g, Jg = linearise(x)
        return SqpResult(x, status, it, phi)
