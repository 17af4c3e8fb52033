"""Shared helpers for the physics tests: designs, and kinematics written independently
of ``uvg_ros.model`` (plain NumPy, from the parameters alone) so that the model's
energies and the impact's momentum balance are checked against a second derivation.

Conventions are those of ``uvg_ros/model/params.py``: ground frame, links hang along local
-y, ``q = [x_h, y_h, th1f, th1k, th2f, th2k(, th_c)]``, tibia angle ``th_f - th_k``.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
import yaml
from scipy.integrate import solve_ivp

from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.fourbar import FourBar
from uvg_ros.model.names import HIP, HIP_X, KNEES, TORSO, angle_index, leg_joints

ROOT = Path(__file__).resolve().parent.parent
COMPASS_YAML = ROOT / "config" / "compass_gait.yaml"
BIPED_YAML = ROOT / "config" / "biped.yaml"
KNEED_YAML = ROOT / "test" / "data" / "kneed_test.yaml"

COMPASS_SLOPE = -0.0525  # rad, the classic 3 deg of the compass-gait literature
#: Section state near the compass gait's fixed point at -3 deg (Goswami et al. 1996).
COMPASS_GUESS = np.array([0.27, 0.0, -0.27, 0.0, -1.09, 0.0, -0.38, 0.0])


def kneed_dict() -> dict:
    """The kneed fixture as plain data, for tests that derive variants of it."""
    return yaml.safe_load(KNEED_YAML.read_text())


@cache
def compass_model() -> BipedModel:
    return BipedModel(params_mod.load(COMPASS_YAML))


@cache
def kneed_model() -> BipedModel:
    return BipedModel(params_mod.load(KNEED_YAML))


@cache
def pin_arc_model() -> BipedModel:
    """The kneed fixture with a pin knee, an arc foot and no torso."""
    data = kneed_dict()
    data["knee"] = {"type": "pin", "range_deg": [-10.0, 100.0]}
    data["foot"] = {"type": "arc", "center": [0.02, -0.38], "radius": 0.12,
                    "range_deg": [-160.0, -20.0]}
    del data["torso"]
    return BipedModel(params_mod.from_dict(data))


def variant(mutate) -> dict:
    """A deep copy of the kneed fixture's data after ``mutate(data)``."""
    data = copy.deepcopy(kneed_dict())
    mutate(data)
    return data


# ---------------------------------------------------------------------------------
# Independent kinematics (complex-step friendly: every operation accepts complex q)


def _rot(theta, p):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])


def bodies(params, q):
    """[(mass, inertia, com position (2,), link angle or None)] at configuration q."""
    bar = FourBar.from_params(params)
    hip = np.array(q[HIP])
    out = [(params.hip_mass, 0.0, hip, None)]
    for f, k in (leg_joints(1), leg_joints(2)):
        th_f, th_k = q[f], q[k]
        th_t = th_f - th_k
        knee = hip + _rot(th_f, np.array(bar.tibia_origin(th_k)))
        out.append((params.femur.mass, params.femur.inertia,
                    hip + _rot(th_f, (0.0, -params.femur.com)), th_f))
        out.append((params.tibia.mass, params.tibia.inertia,
                    knee + _rot(th_t, (0.0, -params.tibia.com)), th_t))
    if params.torso is not None:
        th_c = q[TORSO]
        out.append((params.torso.mass, params.torso.inertia,
                    hip + params.torso.com * np.array([np.cos(th_c), np.sin(th_c)]), th_c))
    return out


def knee_position(params, q, leg):
    """World position of leg's tibia origin."""
    f, k = leg_joints(leg)
    bar = FourBar.from_params(params)
    return np.array(q[HIP]) + _rot(q[f], np.array(bar.tibia_origin(q[k])))


def contact_point(model, q, leg):
    """World point of leg's foot whose outward normal points straight down."""
    f, k = leg_joints(leg)
    th_t = q[f] - q[k]
    local = np.array(model.foot.contact_point(-math.pi / 2 - th_t))
    return knee_position(model.params, q, leg) + _rot(th_t, local)


def velocities(params, q, dq, h=1e-20):
    """[(mass, inertia, position, velocity, angular velocity)] by complex-step
    differentiation of ``bodies`` along dq (exact to rounding)."""
    q, dq = np.asarray(q, float), np.asarray(dq, float)
    real = bodies(params, q)
    moved = bodies(params, q + 1j * h * dq)
    out = []
    for (mass, inertia, pos, angle), (_, _, pos_c, angle_c) in zip(real, moved, strict=True):
        vel = np.imag(pos_c) / h
        omega = 0.0 if angle is None else float(np.imag(angle_c) / h)
        out.append((mass, inertia, np.real(pos), vel, omega))
    return out


def kinetic_energy(params, q, dq) -> float:
    return sum(0.5 * m * float(v @ v) + 0.5 * i * w * w
               for m, i, _, v, w in velocities(params, q, dq))


def potential_energy(params, q, slope) -> float:
    g = params.gravity
    return sum(m * g * (math.sin(slope) * p[0] + math.cos(slope) * p[1])
               for m, _, p, _ in bodies(params, np.asarray(q, float)))


def angular_momentum(params, q, dq, point) -> float:
    """Whole-body angular momentum (kg m^2/s) about a fixed world point."""
    total = 0.0
    for m, i, p, v, w in velocities(params, q, dq):
        r = p - point
        total += m * (r[0] * v[1] - r[1] * v[0]) + i * w
    return total


# ---------------------------------------------------------------------------------
# States


def random_stance_state(model, rng, leg=1):
    """A random single-stance state (q, dq) that satisfies leg's rolling constraint."""
    n = model.n_angles
    angles = rng.uniform(-0.3, 0.3, n)
    rates = rng.uniform(-1.5, 1.5, n)
    knees = [angle_index(k) for k in KNEES]
    if model.rigid_knees:
        angles[knees] = rates[knees] = 0.0
    else:
        angles[knees] = rng.uniform(0.1, 0.6, len(knees))  # flexed knees, kneecaps free
    if model.has_torso:
        angles[angle_index(TORSO)] = math.pi / 2 + rng.uniform(-0.3, 0.3)
    return model.state_from_reduced(np.concatenate([angles, rates]), leg, rng.uniform(-1, 1))


def pre_impact_state(sim, q0, dq0, stance=1):
    """Run ``sim`` to its first heelstrike; return (q-, dq-, q_event, dq_plus) where
    (q-, dq-) is the state at the heelstrike before the impact (integrated here, to the
    located event time, from the simulator's last state before it) and the rest is what
    the simulator recorded for the event."""
    m = sim.model
    first = sim.run(q0, dq0, stance, steps=1)
    assert first.steps, f"no heelstrike ({first.failure})"
    t_hit = first.steps[0].time
    sim.reset(q0, dq0, stance)
    sim.advance(t_hit - first.t[0] - 1e-6)  # stops 1 us before the heelstrike
    state = sim.state
    assert not sim.steps and sim.failure is None
    z = m.reduced_from_state(state.q, state.dq)
    zero_u = np.zeros(m.n)
    sol = solve_ivp(lambda t, zz: np.asarray(m.rhs[stance](zz, zero_u, sim.slope)).ravel(),
                    (state.t, t_hit), z, method="DOP853", rtol=1e-13, atol=1e-13)
    q, dq = m.state_from_reduced(sol.y[:, -1], stance, sim.x0)
    event = np.flatnonzero(first.t == t_hit)[-1]
    return q, dq, first.q[event], first.dq[event]


# ---------------------------------------------------------------------------------
# Eq. 25 by hand


@dataclass(frozen=True)
class OppositePowerCase:
    """One step of motor samples, worked out by hand, in which two motors push against
    their joint's motion for half of the step: eq. 25's absolute power and the net
    (signed) power give different COTs. ``t`` (N,) s, ``dq`` (N, n) full rates of
    ``model`` (hip rates of a torso model include the torso's), ``tau`` (N, 4) N m in
    MOTOR_NAMES order, ``hip_x`` (N,) m, ``stance`` (N,) all on leg 1; the heelstrike that
    closes the step is at ``t[-1]``, ``hip_x[-1]``."""

    t: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    hip_x: np.ndarray
    stance: np.ndarray
    energy_j: float       # eq. 25's numerator: sum of integral |tau omega| dt
    net_energy_j: float   # the same with signed power (what eq. 25 is not)
    distance_m: float
    cot: float            # eq. 25
    net_cot: float


def opposite_power_case(model) -> OppositePowerCase:
    """The hand-computed case for ``model``'s mass and gravity.

    Nine samples 0.1 s apart, hip from 0 to 0.4 m. Motor by motor (omega = the joint's
    relative rate), power samples and their trapezoid integrals:

    * leg1 hip:  tau 2, omega 0, 1, 0, -1, 0, 1, 0, -1, 0 -> power 0, 2, 0, -2, ...;
      every 0.1 s segment runs between 0 and |2| W: 8 x 0.1 x 1 = 0.8 J absolute, 0 net;
    * leg1 knee: tau 0, -3, 0, 3, 0, -3, 0, 3, 0, omega 0.5 -> power 0, -1.5, 0, 1.5, ...:
      8 x 0.1 x 0.75 = 0.6 J absolute, 0 net;
    * leg2 hip:  tau 1, omega 1 -> 1 W throughout: 0.8 J both ways;
    * leg2 knee: tau 5, omega 0 -> nothing.

    Absolute 2.2 J, net 0.8 J. Powers vanish at the sign changes' samples, so the
    trapezoid rule integrates |power| exactly. With a torso, the torso turns at 0.3 rad/s
    and each femur at the hip motor's rate plus that (the hip motors act between torso
    and femur).
    """
    t = np.round(np.arange(9) * 0.1, 12)
    omega = np.zeros((9, 4))
    omega[:, 0] = [0, 1, 0, -1, 0, 1, 0, -1, 0]
    omega[:, 1] = 0.5
    omega[:, 2] = 1.0
    tau = np.zeros((9, 4))
    tau[:, 0] = 2.0
    tau[:, 1] = [0, -3, 0, 3, 0, -3, 0, 3, 0]
    tau[:, 2] = 1.0
    tau[:, 3] = 5.0
    torso_rate = 0.3 if model.has_torso else 0.0
    dq = np.zeros((9, model.n))
    dq[:, HIP_X] = 0.5  # m/s, as the hip moves 0.4 m in 0.8 s
    for col, (femur, knee) in enumerate((leg_joints(1), leg_joints(2))):
        dq[:, femur] = omega[:, 2 * col] + torso_rate
        dq[:, knee] = omega[:, 2 * col + 1]
    if model.has_torso:
        dq[:, TORSO] = torso_rate
    hip_x = 0.5 * t
    weight = model.params.total_mass * model.params.gravity
    distance = 0.4
    return OppositePowerCase(t=t, dq=dq, tau=tau, hip_x=hip_x, stance=np.ones(9, int),
                             energy_j=2.2, net_energy_j=0.8, distance_m=distance,
                             cot=2.2 / (weight * distance), net_cot=0.8 / (weight * distance))
