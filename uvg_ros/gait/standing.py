"""Standing: both feet on the ground, at rest, held by the motors.

The posture is UVG's own double support: the configuration of the heelstrike of UVG's
level-ground limit cycle at a* (both feet touch the ground there, the legs are where
the gait puts them), with the torso at its UVG equilibrium angle (``gait.torso``). It is
the state the gait passes through, so a start from it and a stop into it meet the
cycle where the cycle itself has both feet down, and the torso needs no swing to reach
the angle the law balances it at.

Holding it: at rest, eq. (2) with both feet constrained is static when

    B tau + J_1 lam_1 + J_2 lam_2 = C(q, 0) + G(q)      (n equations)

(C at rest is the kneecaps' torque). Four motor torques and four contact forces make
one more unknown than equations: the feet can squeeze the ground between them without
moving anything. Of that family the holding torques are the smallest (least squares
of tau); they are then checked against the model's own double-support dynamics
(``BipedModel.double_support``: accelerations zero, the same forces), both normal forces
positive, friction within ``FRICTION_COEFFICIENT`` and every torque within the
motors' limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from uvg_ros.control.uvg import UvgSettings
from uvg_ros.errors import UvgError
from uvg_ros.gait.commands import uvg_cycle
from uvg_ros.gait.passive import passive_model
from uvg_ros.gait.torso import analyze_torso
from uvg_ros.gait.walk import uvg_setup, verified_passive_gait
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import TORSO
from uvg_ros.optim.solution import ToptSettings
from uvg_ros.sim.simulator import SimConfig, Simulator

#: Coulomb friction coefficient the feet may use: 0.6, the low end of rubber soles on
#: dry floors (0.6-1.0), so that a standing state that passes holds on most floors.
FRICTION_COEFFICIENT = 0.6
def _torque_limit() -> float:
    default = next(f.default for f in fields(ToptSettings) if f.name == "torque_limit")
    return float(default) if isinstance(default, int | float) else math.nan


#: N m, |tau| of each motor: the bound TOPT and NMPC plan with (and biped_sim clamps to).
TORQUE_LIMIT = _torque_limit()
#: m/s^2 (rad/s^2): accelerations this small count as zero (the KKT solve's rounding on
#: forces of ~300 N is ~1e-12 relative).
STATIC_TOLERANCE = 1e-8


@dataclass(frozen=True)
class Standing:
    """A static double-support state: q (n,), zero dq, the feet's ground references
    x0 (m, per leg), the holding torques (N m, MOTOR_NAMES order), the contact forces
    [t_1, n_1, t_2, n_2] (N) and the accelerations they leave (checked zero)."""

    q: np.ndarray
    x0: tuple[float, float]
    torques: np.ndarray
    forces: np.ndarray
    qdd: np.ndarray
    a_star: float

    @property
    def dq(self) -> np.ndarray:
        return np.zeros(len(self.q))

    def friction_ratios(self) -> tuple[float, float]:
        f = self.forces
        return abs(f[0]) / f[1], abs(f[2]) / f[3]

    def summary(self) -> dict:
        return {"a_star_deg": math.degrees(self.a_star),
                "q": [float(v) for v in self.q],
                "torques_nm": [float(v) for v in self.torques],
                "normal_forces_n": [float(self.forces[1]), float(self.forces[3])],
                "tangential_forces_n": [float(self.forces[0]), float(self.forces[2])],
                "friction_ratios": list(self.friction_ratios()),
                "max_abs_qdd": float(np.max(np.abs(self.qdd)))}


def holding(model: BipedModel, q, slope: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(torques (4,), forces [t_1, n_1, t_2, n_2]) holding ``model`` at rest at ``q``
    with both feet on the ground: the least-squares torques of the static family."""
    if model.rigid_knees:
        raise UvgError("standing: rigid knees add constraint torques the static family "
                       "does not model; give the design pin or four-bar knees")
    q = np.asarray(q, float)
    zero = np.zeros(model.n)
    rhs = np.asarray(model.C(q, zero)).ravel() + np.asarray(model.G(q, slope)).ravel()
    J = np.hstack([model.jacobian(q, 1), model.jacobian(q, 2)])
    A = np.hstack([model.actuation, J])  # n x 8: [tau, lam]
    particular, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    if np.max(np.abs(A @ particular - rhs)) > 1e-9 * max(1.0, np.max(np.abs(rhs))):
        raise UvgError("standing: the motors and both contacts cannot balance gravity "
                       "at this posture")
    null = np.linalg.svd(A)[2][-1]  # the squeeze: torques and forces that cancel
    tau_p, tau_n = particular[:4], null[:4]
    s = -(tau_p @ tau_n) / (tau_n @ tau_n) if tau_n @ tau_n > 1e-12 else 0.0
    x = particular + s * null
    return x[:4], x[4:]


def static_check(model: BipedModel, q, torques, slope: float = 0.0):
    """(qdd, lam) of the double-support dynamics at rest at ``q`` under ``torques``."""
    q = np.asarray(q, float)
    u = model.actuation @ np.asarray(torques, float)
    qdd, lam = model.double_support(q, np.zeros(model.n), u, slope)
    return np.asarray(qdd, float).ravel(), np.asarray(lam, float).ravel()


def standing_posture(active: BipedModel, a_star: float,
                     settings: UvgSettings | None = None) -> tuple[np.ndarray, tuple]:
    """(q, (x0_1, x0_2)): the heelstrike configuration of UVG's level-ground cycle at
    ``a_star`` with the torso at its UVG equilibrium angle (module docstring)."""
    cycle = uvg_cycle(active, a_star, settings)
    q0, dq0, stance = cycle.initial
    gait = verified_passive_gait(passive_model(active.params), a_star)
    setup = uvg_setup(active, gait, settings)
    sim = Simulator(active, 0.0, setup.controller(), SimConfig(), record=False)
    traj = sim.run(q0, dq0, stance, 1)
    if traj.failure is not None or traj.final is None:
        raise UvgError(f"standing: UVG's cycle at a* {math.degrees(a_star):.3f} deg did "
                       f"not reach its heelstrike ({traj.failure})")
    q = np.array(traj.final.q, float)
    if active.has_torso:
        torso = analyze_torso(active.params, setup.law, gait)
        q[TORSO] = torso.theta_stable
    return q, (active.contact_x0(q, 1), active.contact_x0(q, 2))


def standing_state(active: BipedModel, a_star: float,
                   settings: UvgSettings | None = None) -> Standing:
    """The standing state of ``active`` for UVG at ``a_star`` (rad), checked static:
    UvgError naming what fails (accelerations, a normal force, friction, a torque)."""
    q, x0 = standing_posture(active, a_star, settings)
    tau, lam = holding(active, q)
    qdd, lam_check = static_check(active, q, tau)
    state = Standing(q, x0, tau, lam, qdd, float(a_star))
    problems = check_static(state, lam_check)
    if problems:
        raise UvgError("standing: " + "; ".join(problems))
    return state


def check_static(state: Standing, lam_dynamics) -> list[str]:
    """What keeps ``state`` from being a held static stance (empty: nothing):
    accelerations, the dynamics' forces against the static ones, normal forces,
    friction, torque limits."""
    problems = []
    worst = float(np.max(np.abs(state.qdd)))
    if worst > STATIC_TOLERANCE:
        problems.append(f"accelerations {worst:.2e} are not zero under the holding torques")
    scale = max(1.0, float(np.max(np.abs(state.forces))))
    if float(np.max(np.abs(np.asarray(lam_dynamics) - state.forces))) > 1e-8 * scale:
        problems.append("the dynamics' contact forces differ from the static ones")
    for leg, normal in ((1, state.forces[1]), (2, state.forces[3])):
        if not normal > 0:
            problems.append(f"foot {leg}'s normal force {normal:.2f} N is not positive")
    for leg, ratio in zip((1, 2), state.friction_ratios() if min(
            state.forces[1], state.forces[3]) > 0 else (0.0, 0.0), strict=True):
        if ratio > FRICTION_COEFFICIENT:
            problems.append(f"foot {leg} needs friction {ratio:.2f} > "
                            f"{FRICTION_COEFFICIENT}")
    peak = float(np.max(np.abs(state.torques)))
    if not peak <= TORQUE_LIMIT:
        problems.append(f"a holding torque of {peak:.1f} N m exceeds {TORQUE_LIMIT:g} N m")
    return problems
