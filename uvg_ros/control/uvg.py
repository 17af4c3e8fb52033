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

Torso damping (``UvgSettings.torso_damping``, c >= 0, N m s/rad). Eq. (12) balances
the torso statically but nothing in the law damps it: about its stable equilibrium it
swings as a free pendulum and only the impacts take energy out of that swing (per step
the UVG closed loop's torso pair has modulus ~0.99). The term adds ``c/2 * dth_c`` to
both femoral motors, so the torso receives ``-(u1f + u2f)`` = ``-c dth_c`` (eq. 13):
viscous damping on its absolute rate, the one coordinate the passive reference does not
have. It needs no model of the torso (no equilibrium angle, so it cannot bias the
equilibrium of eq. 12), vanishes with the torso at rest, and its mean over a step is
``c`` times the mean rate, zero on a periodic gait, so u_c's mean is unchanged. The
femurs feel ``+c/2 dth_c`` each, a small disturbance of the replicated gait (its COT
cost is ``c`` times the torso's mean squared rate). With c = 0 the law is the paper's,
the same generated expressions and the same numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from uvg_ros.errors import ControllerError, UvgError
from uvg_ros.model.codegen import compile_functions
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.finite import all_finite
from uvg_ros.model.names import JOINTS, MOTOR_NAMES, TORSO
from uvg_ros.settings import setting
from uvg_ros.sim.controller import Controller, State


@dataclass(frozen=True)
class UvgSettings:
    """The UVG controller's settings (the ``uvg_controller`` node's parameters besides
    its files; ``config/uvg.yaml`` sets them for ``uvg-ros run``)."""

    torso_damping: float = setting(
        0.0, "viscous damping of the torso's absolute rate through the femoral motors "
        "(N m s/rad): each hip motor adds torso_damping/2 * dth_c, the torso receives "
        "-torso_damping * dth_c as their reaction; 0 = the paper's law",
        range=(0.0, 100.0))

    def __post_init__(self):
        if not (math.isfinite(self.torso_damping) and self.torso_damping >= 0.0):
            raise UvgError(f"UVG: torso_damping must be finite and >= 0 (got "
                           f"{self.torso_damping!r} N m s/rad)")


def uvg_settings_from(values: dict) -> UvgSettings:
    """UvgSettings from a mapping of its field names (e.g. node parameters, the
    ``uvg_controller`` section of a parameter file); other keys are ignored."""
    known = UvgSettings.__dataclass_fields__
    return UvgSettings(**{k: float(v) for k, v in values.items() if k in known})


#: Columns of the femoral motors (leg1_hip, leg2_hip) in the MOTOR_NAMES order.
_HIP_MOTORS = [MOTOR_NAMES.index("leg1_hip"), MOTOR_NAMES.index("leg2_hip")]
#: CasADi labels of the law's symbols and functions and of its generated libraries'
#: files: names, on which no value depends (each on one line kept out of mutation
#: testing: a changed name is an equivalent mutant by construction).
_Q, _DQ, _GAMMA, _LIBRARY = "q", "dq", "gamma", "uvg"  # pragma: no mutate
_UVG_NAMES, _UVG_IO = {1: "uvg1", 2: "uvg2"}, (["q"], ["tau"])  # pragma: no mutate
_LAW_NAMES, _LAW_IO = {1: "uvgd1", 2: "uvgd2"}, (["q", "dq"], ["tau"])  # pragma: no mutate


class UvgLaw:
    """Closed-form UVG torques at virtual slope ``a_star`` (rad), computed on
    ``reference``, the passive reference biped (``gait.passive.passive_model``: torso
    mass at the hip) whose slope gait the active biped replicates.

    ``torques(q, stance, dq)`` returns the four motor torques (N m, ``MOTOR_NAMES``
    order) for full coordinates ``q`` (and rates ``dq``) of the active biped (or of the
    passive one); ``settings.torso_damping`` > 0 adds the torso damping term (module
    docstring), which needs the active biped's torso rate dq[TORSO].
    """

    def __init__(self, reference: BipedModel, a_star: float,
                 settings: UvgSettings | None = None):
        if reference.has_torso:
            raise UvgError("UVG: the law is computed on the passive reference biped "
                           "(torso mass at the hip), not on the active one: pass "
                           "gait.passive.passive_model(params)")
        self.a_star = float(a_star)
        self.settings = settings = settings or UvgSettings()
        self.reference = ref = reference
        damping = settings.torso_damping
        # Inputs (q, dq) of the active biped's leading coordinates: with the damping term
        # they include the torso (TORSO == ref.n), without it only the reference's.
        n_in = ref.n + 1 if damping > 0 else ref.n
        if damping > 0 and TORSO != ref.n:
            raise UvgError("UVG: torso damping needs the torso right after the "
                           f"reference's {ref.n} coordinates")
        self.n_in = n_in
        q = ca.SX.sym(_Q, n_in)
        dq = ca.SX.sym(_DQ, n_in)
        q_ref = q[:ref.n]
        gamma = ref.G(q_ref, 0.0) - ref.G(q_ref, self.a_star)
        self.gamma = ca.Function(_GAMMA, [q_ref], [gamma])
        self._law, self._uvg = {}, {}
        for leg in (1, 2):
            J = ref.J[leg](q_ref)
            # Columns 0-1 of J are the rolling constraint; any rigid-knee columns are
            # in the null space of A as well, but the foot columns already suffice.
            u0 = gamma - ca.mtimes(J[:, :2], gamma[:2])
            tau = u0[JOINTS]
            self._uvg[leg] = ca.Function(_UVG_NAMES[leg], [q_ref], [tau],
                                         *_UVG_IO)
            if damping > 0:
                extra = ca.SX.zeros(len(MOTOR_NAMES))
                for col in _HIP_MOTORS:
                    extra[col] = 0.5 * damping * dq[TORSO]
                tau = tau + extra
            self._law[leg] = ca.Function(_LAW_NAMES[leg], [q, dq], [tau],
                                         *_LAW_IO)
        # The per-update path: the same expressions as generated C (codegen.py).
        self._fast = compile_functions(self._law, _LIBRARY)
        self._fast_uvg = compile_functions(self._uvg, _LIBRARY)

    def u0(self, q, stance: int) -> np.ndarray:
        """Full generalised-force vector u0 (6,) of eq. (8) on the passive reference."""
        out = np.zeros(6)
        out[JOINTS] = self.torques(q, stance)
        return out

    def uvg_torques(self, q, stance: int) -> np.ndarray:
        """The paper's law alone (eq. 9, no torso damping): a function of q only, as
        along the passive reference's gait (``gait.torso`` balances the torso on it)."""
        q = np.asarray(q, dtype=float)
        if not all_finite(q):
            raise ControllerError(f"UVG: non-finite state reached the controller: {q!r}")
        return np.asarray(self._fast_uvg[stance](q[:self.reference.n]), dtype=float).ravel()

    def torques(self, q, stance: int, dq=None) -> np.ndarray:
        """The controller's torques: ``uvg_torques`` plus the torso damping term (which
        reads ``dq[TORSO]``; ``dq`` may be omitted when torso_damping is 0)."""
        if self.settings.torso_damping == 0:
            return self.uvg_torques(q, stance)
        q = np.asarray(q, dtype=float)
        if dq is None or len(q) < self.n_in or len(dq) < self.n_in:
            raise ControllerError(f"UVG: torso damping needs the active biped's q and dq "
                                  f"(>= {self.n_in} coordinates, the torso included)")
        dq = np.asarray(dq, dtype=float)
        if not (all_finite(q) and all_finite(dq)):
            raise ControllerError(f"UVG: non-finite state reached the controller: q {q!r}, "
                                  f"dq {dq!r}")
        return np.asarray(self._fast[stance](q[:self.n_in], dq[:self.n_in]),
                          dtype=float).ravel()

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
        return self.law.torques(state.q, state.stance, state.dq)


class CompiledUvgController(UvgController):
    """``UvgController`` that also offers its law as generated C (``compiled_law``:
    stance -> compiled function of (q, dq)'s leading coordinates -> the four torques), so
    the compiled simulator evaluates it inside its C call, held over ``period`` (s; 0:
    continuously), with the same numbers as ``torques``. Without a C compiler the
    functions are interpreted and the simulator calls ``torques`` as for any other
    controller."""

    @property
    def compiled_law(self) -> dict:
        return self.law._fast
