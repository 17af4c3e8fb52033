"""Transient steps: from rest onto UVG's cycle (initiation) and from it to rest (stopping).

One step of single stance on leg 1, transcribed as TOPT's (``collocation.
StepTranscription``: the model's own ``rhs[1]`` at trapezoidal nodes, the same torque,
rate, femur, torso, knee and stance-foot bounds as ``optim.problem``), but with the
boundary conditions of a transient instead of the periodic closure::

    minimise  integral |tau|^2 dt                        eq. 16's effort (the paper's
                                                          TOPT objective; eq. 25 divides
                                                          by a distance a start from
                                                          rest makes small)
    initiation:  node 0 at rest, both feet on the ground (the rear foot behind), a
                 static double-support posture: torques tau_s and contact forces with
                 B tau_s + J_1 lam_1 + J_2 lam_2 = C(q, 0) + G(q), both normal forces
                 >= ``min_standing_force`` (30 N: at 5 N a push of 0.01 rad/s lifts
                 the rear foot of the posture chosen, at 30 N one of 0.02 rad/s; at
                 80 N the tracked step reaches UVG 14.5 N m off its torques and UVG's
                 first step buckles), friction within ``FRICTION``, |tau_s| within
                 the limit; the configuration is free (the optimiser picks the stance);
                 node N is UVG's pre-impact state of its cycle at a* and the torques
                 there are UVG's just before that heelstrike: the simulator's impact
                 then puts the state on UVG's Poincare section, and UVG's first torque
                 is the one its own cycle applies after a heelstrike.
    stopping:    node 0 is UVG's post-impact state (its section), node N lands the swing
                 foot ahead and the impact of both feet leaves the biped at rest:
                 M dq(T) = -(J_1 P_1 + J_2 P_2) with both normal impulses >= 0 within
                 friction, at a configuration that is static double support (as above).

Caps: the model's compliant kneecap (``ToptSettings.kneecap = "compliant"``): UVG's
cycle states have the knees resting ~0.1 deg into their caps, which the rigid cap's
bound excludes. The plan is a feed-forward and reference for a tracker
(``control.plan_tracker``), not a verified periodic optimum.

Plans are stored as JSON (``save``/``load``, keyed by the model's fingerprint and a*);
``config/initiation_*.json`` and ``config/stopping_*.json`` hold the default design's.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from uvg_ros import progress
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.fingerprint import fingerprint_sha256, model_fingerprint
from uvg_ros.model.names import KNEES
from uvg_ros.optim.collocation import SWING_HEIGHT, StepTranscription
from uvg_ros.optim.problem import cost, cst_bounds, cst_stance_foot
from uvg_ros.optim.solution import ToptError, ToptSettings, status_words

KINDS = ("initiation", "stopping")
#: Coulomb friction the standing feet and the last impact may use (gait.standing's).
FRICTION = 0.6
FORMAT = "uvg_ros.transient/1"
#: rad: the stance knee's most flexion, per kind, below the simulator's buckling limit
#: (``SimConfig.buckle_deg``, 15 deg). Initiation: about half of it, room for the
#: tracker's error. Stopping crouches nearly to it: the trailing foot can stay down at
#: the landing only when the hip moves into both legs, which a straight stance leg (the
#: hip on its circle) cannot do.
STANCE_KNEE_MAX = {"initiation": math.radians(8.0), "stopping": math.radians(14.0)}
#: deg: the buckling limit a walk from rest watches (``SimConfig.buckle_deg``): the
#: stopping plan's 14 deg crouch and the tracker's error on it (the walk from rest of
#: test_from_rest reaches 15 deg); UVG's steps keep the stance knee on its cap.
REST_BUCKLE_DEG = 20.0


@dataclass
class TransientPlan:
    """A planned transient step, leg 1 in stance: node times t (N+1,) s from the step's
    start, minimal states z (N+1, 10), torques u (N+1, 4) N m; ``kind``; the a* (rad)
    of the cycle it meets; the standing posture's holding torques (N m) and contact
    forces [t_1, n_1, t_2, n_2] (N) at its rest end; IPOPT's status, the effort
    (N^2 m^2 s) and the solve's wall time (s)."""

    kind: str
    a_star: float
    t: np.ndarray
    z: np.ndarray
    u: np.ndarray
    standing_torques: np.ndarray
    standing_forces: np.ndarray
    status: str
    effort: float
    solve_s: float
    fingerprint: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def period(self) -> float:
        return float(self.t[-1])

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(z, u) at ``t`` s into the step, linear between nodes, held past the ends."""
        t = min(max(float(t), 0.0), self.period)
        z = np.array([np.interp(t, self.t, col) for col in self.z.T])
        u = np.array([np.interp(t, self.t, col) for col in self.u.T])
        return z, u

    def rest_state(self, model: BipedModel) -> tuple[np.ndarray, np.ndarray]:
        """(q, dq) of the rest end (node 0 of an initiation, node N of a stopping) in
        full coordinates, leg 1's foot at X0 = 0; dq zero for an initiation, the
        pre-impact rates for a stopping."""
        if self.kind == "initiation":  # at rest by a constraint (IPOPT leaves ~1e-30)
            q, _ = model.state_from_reduced(self.z[0], 1)
            return q, np.zeros(model.n)
        return model.state_from_reduced(self.z[-1], 1)


# ------------------------------------------------------------------- UVG's cycle step
@dataclass(frozen=True)
class CycleStep:
    """One step of UVG's level-ground cycle at a* (``gait.rest.cycle_step`` simulates
    it), leg 1 in stance: samples t (K,), z (K, 10), tau (K, 4), its post-impact start
    z0, pre-impact end z_minus, the torques just before that impact and just after the
    one it starts from, its speed (m/s)."""

    a_star: float
    t: np.ndarray
    z: np.ndarray
    tau: np.ndarray
    z0: np.ndarray
    z_minus: np.ndarray
    tau_minus: np.ndarray
    tau_plus: np.ndarray
    speed: float


# ------------------------------------------------------------------------ the problem
def _static_double_support(opti, model: BipedModel, q, s: ToptSettings,
                           min_force: float):
    """Variables (tau_s (4), lam (4)) that hold ``q`` at rest on both feet."""
    tau, lam = opti.variable(4), opti.variable(4)
    J = ca.horzcat(model.J[1](q), model.J[2](q))
    rhs = model.C(q, ca.DM.zeros(model.n)) + model.G(q, 0.0)
    opti.subject_to(ca.DM(model.actuation) @ tau + J @ lam == rhs)
    opti.subject_to(opti.bounded(-s.torque_limit, tau, s.torque_limit))
    for t_i, n_i in ((0, 1), (2, 3)):
        opti.subject_to(lam[n_i] >= min_force)
        opti.subject_to(opti.bounded(-FRICTION * lam[n_i], lam[t_i], FRICTION * lam[n_i]))
    return tau, lam


def _knees(opti, st, s: ToptSettings, nodes, stance_max: float):
    """Both knees within [knee_min, knee_max], the stance knee within ``stance_max``."""
    for knee in KNEES:
        row = st.angle(knee)
        high = stance_max if knee == KNEES[0] else s.knee_max
        for k in nodes:
            opti.subject_to(opti.bounded(s.knee_min, row[k], high))


def _floor(opti, st, clearance: float, from_rest: bool, per_interval: int = 4):
    """The swing foot above a floor at the nodes and ``per_interval`` points of each
    interval of the interpolant the tracker follows: ``clearance`` over the middle of
    the step (a transient step passes the stance foot late or early, where a sine floor
    would be low), ramping as 3 c sin(pi phase) to the ends, as 3 c sin^2 at a start
    from rest, where the foot leaves the ground at zero speed."""
    model = st.model
    for phase, z, _ in st.samples(per_interval)[1:-1]:
        k = phase * st.N
        height = st.swing_height(round(k)) if abs(k - round(k)) < 1e-9 else \
            model.events[1](model.reconstruct[1](z)[0])[SWING_HEIGHT]
        shape = math.sin(math.pi * phase)
        if from_rest and phase < 0.5:
            shape = shape ** 2
        opti.subject_to(height >= clearance * min(1.0, 3.0 * shape))


def plan_settings(kind: str = "initiation", **changes) -> ToptSettings:
    """TOPT's settings for a transient step: compliant caps (module docstring), a 2 cm
    swing clearance (a transient step passes the stance foot late or early, where
    tracking errors are largest), T within 0.3-2 s; a stopping's rates within 5 rad/s
    (at TOPT's 12 rad/s its swing leg whips down in the last tenth of the step, faster
    than the tracker follows)."""
    base = ToptSettings(speed=0.0, kneecap="compliant", clearance=0.02,
                        period_bounds=(0.3, 2.0),
                        rate_limit=5.0 if kind == "stopping" else 12.0)
    return dataclasses.replace(base, **changes)


def plan_transient(model: BipedModel, kind: str, cycle: CycleStep, *, N: int = 24,
                   settings: ToptSettings | None = None, min_standing_force: float = 30.0,
                   match_torques: bool = True, landing_impulse: float = 0.0,
                   stance_knee_max: float | None = None,
                   verbose: bool = False,
                   guess: TransientPlan | None = None) -> TransientPlan:
    """Solve the ``kind`` step (module docstring) meeting UVG's ``cycle`` on N
    intervals, seeded by UVG's step or by ``guess`` (a plan on a coarser grid, as
    TOPT's passes); a stopping lands with both feet's normal impulses at least
    ``landing_impulse`` (N s): a margin that keeps the trailing foot down when the
    landing comes a little fast; ToptError with IPOPT's status in words when it does not
    converge."""
    if kind not in KINDS:
        raise ToptError(f"kind must be one of {KINDS} (got {kind!r})")
    if model.params.torso is None or model.rigid_knees:
        raise ToptError("a transient plan needs the active kneed biped")
    s = settings or plan_settings(kind)
    opti = ca.Opti()
    st = StepTranscription(model, 0.0, N, opti, actuated=True, lock_knees_at_impact=True,
                           periodic=False)
    assert st.U is not None
    effort = cost(st)
    opti.minimize(effort)
    na = model.n_angles
    cst_bounds(opti, st, s)
    cst_stance_foot(opti, st, s)
    if kind == "initiation":
        opti.subject_to(st.Z[na:, 0] == 0)
        opti.subject_to(st.swing_height(0) == 0)
        opti.subject_to(st.swing_ahead(0) <= -s.min_step)
        tau_s, lam_s = _static_double_support(opti, model, st.q[0], s, min_standing_force)
        # the first torques unload the rear foot at once: under them both feet held
        # would need the ground to pull on it, so it lifts where the plan lifts it
        lam_0 = model.double_support(st.q[0], ca.DM.zeros(model.n), st.u[0], 0.0)[1]
        opti.subject_to(lam_0[3] <= 0)
        opti.subject_to(st.Z[:, N] == cycle.z_minus)
        if match_torques:
            opti.subject_to(st.U[:, N] == cycle.tau_minus)
        _knees(opti, st, s, range(N), stance_knee_max or STANCE_KNEE_MAX[kind])
        _floor(opti, st, s.clearance, from_rest=True)
    else:
        opti.subject_to(st.Z[:, 0] == cycle.z0)
        if match_torques:
            opti.subject_to(st.U[:, 0] == cycle.tau_plus)
        opti.subject_to(st.swing_height(N) == 0)
        opti.subject_to(st.swing_ahead(N) >= s.min_step)
        impulse = opti.variable(4)
        J = ca.horzcat(model.J[1](st.q[N]), model.J[2](st.q[N]))
        opti.subject_to(model.M(st.q[N]) @ st.dq[N] + J @ impulse == 0)
        for t_i, n_i in ((0, 1), (2, 3)):
            opti.subject_to(impulse[n_i] >= landing_impulse)
            opti.subject_to(opti.bounded(-FRICTION * impulse[n_i], impulse[t_i],
                                         FRICTION * impulse[n_i]))
        tau_s, lam_s = _static_double_support(opti, model, st.q[N], s, min_standing_force)
        _knees(opti, st, s, range(1, N + 1), stance_knee_max or STANCE_KNEE_MAX[kind])
        _floor(opti, st, s.clearance, from_rest=False)
    _guess(opti, st, model, kind, cycle, tau_s, lam_s)
    if guess is not None:
        grid = np.linspace(0.0, guess.period, N + 1)
        opti.set_initial(st.Z, np.vstack([np.interp(grid, guess.t, row) for row in guess.z.T]))
        opti.set_initial(st.U, np.vstack([np.interp(grid, guess.t, row) for row in guess.u.T]))
        opti.set_initial(st.T, guess.period)
        opti.set_initial(tau_s, guess.standing_torques)
        opti.set_initial(lam_s, guess.standing_forces)
    opts = {"ipopt.print_level": 5 if verbose else 0, "print_time": False,
            "ipopt.max_iter": s.max_iter, "ipopt.tol": 1e-6,
            "ipopt.mu_strategy": "adaptive"}
    opti.solver("ipopt", {"expand": True, **opts})
    started = time.perf_counter()
    with progress.activity(f"{kind} plan: IPOPT on {N} intervals"):
        try:
            sol = opti.solve()
            value = sol.value
        except RuntimeError:
            status = opti.stats().get("return_status", "unknown")
            raise ToptError(f"the {kind} plan did not converge: "
                            f"{status_words(status)}") from None
    elapsed = time.perf_counter() - started
    status = opti.stats().get("return_status", "unknown")
    T = float(value(st.T))
    return TransientPlan(
        kind, cycle.a_star, np.linspace(0.0, T, N + 1), np.asarray(value(st.Z)).T,
        np.asarray(value(st.U)).T, np.asarray(value(tau_s)).ravel(),
        np.asarray(value(lam_s)).ravel(), status, float(value(effort)), elapsed,
        fingerprint_sha256(model_fingerprint(model.params)))


def _guess(opti, st, model, kind, cycle: CycleStep, tau_s, lam_s):
    """Seed with UVG's cycle step, time-scaled to the grid; an initiation starts its
    guess from the cycle's post-impact configuration at rest, a stopping ends at it."""
    N = st.N
    T = float(cycle.t[-1] - cycle.t[0])
    grid = cycle.t[0] + np.linspace(0.0, T, N + 1)
    Z = np.vstack([np.interp(grid, cycle.t, row) for row in cycle.z.T])
    U = np.vstack([np.interp(grid, cycle.t, row) for row in cycle.tau.T])
    na = model.n_angles
    if kind == "initiation":
        fade = np.linspace(0.0, 1.0, N + 1)
        Z[na:] *= fade
    else:
        fade = np.linspace(1.0, 0.0, N + 1)
        Z[na:] *= fade
    opti.set_initial(st.Z, Z)
    opti.set_initial(st.U, U)
    opti.set_initial(st.T, T)
    weight = model.params.total_mass * model.params.gravity
    opti.set_initial(lam_s, [0.0, weight / 2, 0.0, weight / 2])
    opti.set_initial(tau_s, U[:, 0 if kind == "initiation" else N])


# ----------------------------------------------------------------------- files
def to_json(plan: TransientPlan) -> dict:
    return {"format": FORMAT, "kind": plan.kind, "a_star_deg": math.degrees(plan.a_star),
            "fingerprint": plan.fingerprint, "status": plan.status, "effort": plan.effort,
            "solve_s": plan.solve_s, "t": plan.t.tolist(), "z": plan.z.tolist(),
            "u": plan.u.tolist(), "standing_torques": plan.standing_torques.tolist(),
            "standing_forces": plan.standing_forces.tolist(), "extra": plan.extra}


def save(plan: TransientPlan, path) -> Path:
    path = Path(path)
    path.write_text(json.dumps(to_json(plan), indent=1) + "\n")
    return path


def load(path, model: BipedModel | None = None) -> TransientPlan:
    """A plan from ``path``; ToptError when it is not one, or (with ``model``) is for
    another design."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
        if data.get("format") != FORMAT:
            raise ValueError(f"format {data.get('format')!r} is not {FORMAT}")
        plan = TransientPlan(
            data["kind"], math.radians(data["a_star_deg"]), np.array(data["t"], float),
            np.array(data["z"], float), np.array(data["u"], float),
            np.array(data["standing_torques"], float),
            np.array(data["standing_forces"], float), data["status"],
            float(data["effort"]), float(data["solve_s"]), data["fingerprint"],
            data.get("extra", {}))
    except FileNotFoundError:
        raise ToptError(f"{path}: no such plan file") from None
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ToptError(f"{path}: not a transient plan ({err})") from None
    if model is not None and plan.fingerprint != fingerprint_sha256(
            model_fingerprint(model.params)):
        raise ToptError(f"{path}: the plan is for another design (fingerprint differs)")
    return plan


def plan_path(directory, kind: str, a_star: float) -> Path:
    """``directory/<kind>_a<a* deg, 3 decimals>.json``, e.g. initiation_a-0.600.json."""
    return Path(directory) / f"{kind}_a{math.degrees(a_star):.3f}.json"
