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

import casadi as ca
import numpy as np

from uvg_ros.errors import ControllerError, UvgError
from uvg_ros.model.codegen import compile_functions
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import JOINTS
from uvg_ros.sim.controller import Controller, State


class UvgLaw:
    """Closed-form UVG torques at virtual slope ``a_star`` (rad), computed on
    ``reference``, the passive reference biped (``gait.passive.passive_model``: torso
    mass at the hip) whose slope gait the active biped replicates.

    ``torques(q, stance)`` returns the four motor torques (N m, ``MOTOR_NAMES`` order)
    for full coordinates ``q`` of the active biped (or of the passive one).
    """

    def __init__(self, reference: BipedModel, a_star: float):
        if reference.has_torso:
            raise UvgError("UVG: the law is computed on the passive reference biped "
                           "(torso mass at the hip), not on the active one: pass "
                           "gait.passive.passive_model(params)")
        self.a_star = float(a_star)
        self.reference = ref = reference
        q = ca.SX.sym("q", ref.n)
        gamma = ref.G(q, 0.0) - ref.G(q, self.a_star)
        self.gamma = ca.Function("gamma", [q], [gamma])
        self._law = {}
        for leg in (1, 2):
            J = ref.J[leg](q)
            # Columns 0-1 of J are the rolling constraint; any rigid-knee columns are
            # in the null space of A as well, but the foot columns already suffice.
            u0 = gamma - ca.mtimes(J[:, :2], gamma[:2])
            self._law[leg] = ca.Function(f"uvg{leg}", [q], [u0[JOINTS]], ["q"], ["tau"])
        # The per-update path: the same expressions as generated C (codegen.py).
        self._fast = compile_functions(self._law, "uvg")

    def u0(self, q, stance: int) -> np.ndarray:
        """Full generalised-force vector u0 (6,) of eq. (8) on the passive reference."""
        out = np.zeros(6)
        out[JOINTS] = self.torques(q, stance)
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


class UvgController(Controller):
    """``UvgLaw`` as a ``Controller``: ``period`` (s) is the zero-order hold (0
    evaluates inside the integrator)."""

    name = "uvg"

    def __init__(self, law: UvgLaw, period: float = 0.001):
        self.law = law
        self.period = float(period)

    def torques(self, state: State) -> np.ndarray:
        return self.law.torques(state.q, state.stance)


class CompiledUvgController(UvgController):
    """``UvgController`` that also offers its law as generated C (``compiled_law``:
    stance -> compiled function of q's first six coordinates -> the four torques), so
    the compiled simulator evaluates it inside its C call, held over ``period`` (s; 0:
    continuously), with the same numbers as ``torques``. Without a C compiler the
    functions are interpreted and the simulator calls ``torques`` as for any other
    controller."""

    @property
    def compiled_law(self) -> dict:
        return self.law._fast
