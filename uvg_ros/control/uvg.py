"""Underactuated Virtual Gravity (UVG) control law (paper §II.B-C, eqs. 7-13).

For the passive reference biped (torso mass carried at the hip) in single stance on
leg j, the level-ground dynamics replicate the slope-``a*`` dynamics when
``A (Gamma - u0) = 0`` with ``A = I - J Delta J^T M^-1`` and ``Gamma = G0 - G*``
(eq. 7). Since ``A J = 0``, the null space of A is spanned by the columns of J, so
``u0 = Gamma - J k`` (eq. 9); the hip cannot be pushed, so rows x_h, y_h of u0 are zero,
which fixes ``k``. For rolling feet the hip rows of J are the identity
(``s = hip + ...``), hence the closed form used here:

    k = Gamma[x_h, y_h],    u0 = Gamma - J Gamma[x_h, y_h].

The femoral components act between torso and femur, so the torso receives
``-(u1f + u2f)`` (eq. 13); that reaction is built into ``BipedModel.actuation``.
The law depends on q and the stance leg only: one compiled CasADi evaluation, O(n).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from uvg_ros.errors import ControllerError
from uvg_ros.model.codegen import compile_functions
from uvg_ros.model.equations import BipedModel


class UvgLaw:
    """Closed-form UVG torques for a design at virtual slope ``a_star`` (rad).

    ``torques(q, stance)`` returns the four motor torques [hip1, knee1, hip2, knee2]
    (N m) for full coordinates ``q`` of the active biped (or of the passive one).
    """

    def __init__(self, active: BipedModel, a_star: float):
        self.active = active
        self.a_star = float(a_star)
        self.reference = BipedModel(active.params.passive_reference())
        ref = self.reference
        q = ca.SX.sym("q", ref.n)
        gamma = ref.G(q, 0.0) - ref.G(q, self.a_star)
        self.gamma = ca.Function("gamma", [q], [gamma])
        self._law = {}
        for leg in (1, 2):
            J = ref.J[leg](q)
            # Columns 0-1 of J are the rolling constraint; any rigid-knee columns are
            # in the null space of A as well, but the foot columns already suffice.
            u0 = gamma - ca.mtimes(J[:, :2], gamma[:2])
            self._law[leg] = ca.Function(f"uvg{leg}", [q], [u0[2:6]], ["q"], ["tau"])
        # The per-update path: the same expressions as generated C (codegen.py).
        self._fast = compile_functions(self._law, "uvg")

    def u0(self, q, stance: int) -> np.ndarray:
        """Full generalised-force vector u0 (6,) of eq. (8) on the passive reference."""
        out = np.zeros(6)
        out[2:] = self.torques(q, stance)
        return out

    def torques(self, q, stance: int) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if not np.all(np.isfinite(q)):
            raise ControllerError(f"UVG: non-finite state reached the controller: {q!r}")
        return np.asarray(self._fast[stance](q[:6]), dtype=float).ravel()

    def general_solution(self, q, stance: int) -> np.ndarray:
        """Eq. (9) solved the long way: null space of A by SVD, then the 6 x 6 system
        [x1 x2 | e3..e6] [k; u] = Gamma. For tests of the closed form."""
        ref = self.reference
        q6 = np.asarray(q, float)[:6]
        M = ref.mass_matrix(q6)
        J = ref.jacobian(q6, stance)
        delta = np.linalg.inv(J.T @ np.linalg.solve(M, J))
        A = np.eye(6) - J @ delta @ J.T @ np.linalg.inv(M)
        _, sv, vt = np.linalg.svd(A)
        null = vt[-2:].T  # the two right-singular vectors of the zero singular values
        gamma = np.asarray(self.gamma(q6)).ravel()
        system = np.hstack([null, np.eye(6)[:, 2:]])
        sol = np.linalg.solve(system, gamma)
        return sol[2:]


class UvgController:
    """The simulator's controller interface around ``UvgLaw``: ``period`` (s, zero-order
    hold; 0 evaluates inside the integrator) and ``torques(state)``."""

    name = "uvg"

    def __init__(self, active: BipedModel, a_star: float, period: float = 0.001):
        self.law = UvgLaw(active, a_star)
        self.period = float(period)

    def torques(self, state) -> np.ndarray:
        return self.law.torques(state.q, state.stance)


def a_star_check(a_star_deg: float, stable_range_deg) -> str | None:
    """A warning when a* lies outside the design's stable passive range."""
    lo, hi = stable_range_deg
    if not lo <= a_star_deg <= hi:
        return (f"a* = {a_star_deg:g} deg is outside the passive stable range "
                f"[{lo:g}, {hi:g}] deg of this design; UVG replicates passive gaits only")
    return None


def deg(x: float) -> float:
    return math.degrees(x)
