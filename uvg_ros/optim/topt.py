"""Trajectory optimisation (TOPT, paper §III.A, problem 16) of one periodic step.

One step of the active biped, leg 1 in stance, by trapezoidal direct collocation
(``collocation.StepTranscription``: dynamics eq. 15 at the nodes, periodicity through
the heelstrike map and the leg swap, eqs. 17-19), with::

    minimise   J = integral_0^T |tau(t)|^2 dt        (trapezoid; tau = 4 motor torques,
                                                      N m; the torso's -(u1f+u2f) is
                                                      their reaction, not an input)
    subject to (x_h(T) - x_h(0)) / T = v             eq. 20, speed
               y_swing(t_k) >= c sin(pi k / N)       eq. 21, clearance, 0 < k < N
               th_1k, th_2k >= 0                     eqs. 22-23, knees off their caps
               y_swing(T) = 0, swing foot ahead      heelstrike at T
               trailing foot lifts off, stance normal force > 0, stance foot on its
               contour, both knees locked in the impact (as the simulator decides)
               bounds on angles, rates, torques and T

``solve_topt`` runs the passes (N = 15 then 40 by default), each seeded by the last;
the first from a ``Guess`` (a UVG step, ``guess_from_trajectory``, or an earlier
``ToptSolution``, Algorithm 1 lines 9-13). The result carries the resolved settings,
the model's fingerprint and an interpolant consistent with the method (states
quadratic, torques linear between nodes). ``save``/``load`` write and read the
trajectory file (format below); ``open_loop_check`` re-simulates the torques open loop.

Trajectory file (JSON, ``FORMAT``/``VERSION``)::

    format "uvg_ros.topt_trajectory", version 1
    params          the biped parameters (params.to_dict) the step was solved for
    params_sha256   hash of that mapping (canonical JSON), for display
    status          IPOPT return status of the last pass (only Solve_Succeeded written)
    speed_mps, step_period_s, cost (N^2 m^2 s), max_constraint_violation,
    max_collocation_defect, cot_open_loop, slope_rad, N, stance_leg (1), guess
    settings        every ToptSettings field
    passes          [{N, status, iterations, solve_time_s, cost}]
    state_names, input_names
    t  (N+1,) s from the step's start (just after a heelstrike)
    z  (N+1, 10) minimal state [th1f, th1k, th2f, th2k, th_c, rates] (rad, rad/s)
    dz (N+1, 10) its time derivative (model.rhs at the nodes)
    u  (N+1, 4)  motor torques [hip1, knee1, hip2, knee2] (N m)
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from uvg_ros.errors import UvgError
from uvg_ros.io.jsonsafe import plain
from uvg_ros.metrics.cot import energy, motor_power
from uvg_ros.model import relabel
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.params import BipedParams, to_dict
from uvg_ros.optim.collocation import StepTranscription

FORMAT = "uvg_ros.topt_trajectory"
VERSION = 1


STATE_NAMES = ("th1f", "th1k", "th2f", "th2k", "th_c",
               "dth1f", "dth1k", "dth2f", "dth2k", "dth_c")
INPUT_NAMES = ("hip1", "knee1", "hip2", "knee2")

#: IPOPT return statuses in words (casadi's return_status strings).
IPOPT_WORDS = {
    "Solve_Succeeded": "optimal solution found",
    "Solved_To_Acceptable_Level": "stopped at an acceptable but not optimal point",
    "Infeasible_Problem_Detected": "the constraints cannot all be met (locally "
                                   "infeasible)",
    "Search_Direction_Becomes_Too_Small": "search direction became too small",
    "Diverging_Iterates": "the iterates diverged",
    "User_Requested_Stop": "stopped on request",
    "Feasible_Point_Found": "found a feasible point only",
    "Maximum_Iterations_Exceeded": "maximum number of iterations exceeded",
    "Restoration_Failed": "the feasibility restoration failed",
    "Error_In_Step_Computation": "error in the step computation",
    "Maximum_CpuTime_Exceeded": "maximum CPU time exceeded",
    "Maximum_WallTime_Exceeded": "maximum wall time exceeded",
    "Not_Enough_Degrees_Of_Freedom": "not enough degrees of freedom",
    "Invalid_Problem_Definition": "invalid problem definition",
    "Invalid_Number_Detected": "a NaN or inf appeared in a function evaluation",
}


class ToptError(UvgError):
    """A TOPT solve failed, or a trajectory file is invalid or for another model."""


def status_words(status: str) -> str:
    return f"{status} ({IPOPT_WORDS.get(status, 'unknown status')})"


@dataclass(frozen=True)
class ToptSettings:
    """Problem and solver settings (SI units; angles rad)."""

    speed: float                       # m/s, eq. 20
    passes: tuple = (15, 40)           # collocation intervals per pass
    slope: float = 0.0                 # rad, level ground
    torque_limit: float = 50.0         # N m, |tau_i|
    rate_limit: float = 12.0           # rad/s, |joint and torso rates|
    femur_limit: float = 1.2           # rad, |th_jf|
    knee_max: float = 1.5              # rad, th_jk <= (>= 0 is eqs. 22-23)
    torso_limit: float = 1.6           # rad, |th_c|
    period_bounds: tuple = (0.3, 2.0)  # s, T
    clearance: float = 0.01            # m, peak of the swing clearance floor
    min_step: float = 0.05             # m, swing foot ahead of the stance foot at T
    min_normal_force: float = 10.0     # N, stance normal force at every node
    min_liftoff_speed: float = 0.01    # m/s, trailing foot's normal speed after impact
    contour_margin: float = 0.02       # rad, stance contact inside the foot's contour
    lock_knees_at_impact: bool = True  # knees locked in the impact (see lock_margin)
    lock_margin: float = 0.005         # rad, knees this far inside the lock window at T
    lock_rate: float | None = None     # rad/s: |knee rates| at T bound (None: free)
    tol: float = 1e-8                  # IPOPT tol
    max_iter: int = 3000

    def to_dict(self) -> dict:
        out = asdict(self)
        out["passes"], out["period_bounds"] = list(self.passes), list(self.period_bounds)
        return out


@dataclass
class Guess:
    """A sampled step to seed a pass: times (K,) s from the step's start, states
    (10, K), controls (4, K) N m, period s; leg 1 in stance."""

    times: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    period: float
    source: str = ""


@dataclass
class PassResult:
    N: int
    status: str
    iterations: int
    solve_time_s: float
    cost: float


@dataclass
class ToptSolution:
    """A solved step. t (N+1,) s, z (10, N+1), dz (10, N+1), u (4, N+1) N m."""

    params: dict
    settings: ToptSettings
    t: np.ndarray
    z: np.ndarray
    dz: np.ndarray
    u: np.ndarray
    cost: float
    status: str
    max_violation: float
    max_defect: float
    passes: list = field(default_factory=list)
    cot_open_loop: float = math.nan
    speed: float = math.nan
    guess: str = ""        # where the first pass's initial guess came from

    @property
    def success(self) -> bool:
        return self.status == "Solve_Succeeded"

    @property
    def N(self) -> int:
        return len(self.t) - 1

    @property
    def period(self) -> float:
        return float(self.t[-1])

    def interp(self, tau):
        """(z (10,), u (4,)) at time ``tau`` s from the step's start (clamped to
        [0, T]): the trapezoid method's own interpolant, z quadratic, u linear."""
        tau = min(max(float(tau), 0.0), self.period)
        h = self.period / self.N
        k = min(int(tau / h), self.N - 1)
        s = tau - self.t[k]
        f0, f1 = self.dz[:, k], self.dz[:, k + 1]
        z = self.z[:, k] + f0 * s + (f1 - f0) * s * s / (2 * h)
        u = self.u[:, k] + (self.u[:, k + 1] - self.u[:, k]) * s / h
        return z, u

    def as_guess(self) -> Guess:
        return Guess(self.t, self.z, self.u, self.period, f"TOPT N={self.N}")

    def summary(self) -> dict:
        return {"status": self.status, "speed_mps": self.speed,
                "step_period_s": self.period, "cost": self.cost,
                "max_constraint_violation": self.max_violation,
                "max_collocation_defect": self.max_defect,
                "cot_open_loop": self.cot_open_loop, "N": self.N,
                "solve_time_s": [p.solve_time_s for p in self.passes],
                "passes": [asdict(p) for p in self.passes]}


# ----------------------------------------------------------------------- guesses


def guess_from_trajectory(model: BipedModel, traj, step: int | None = None) -> Guess:
    """One whole step of a simulated ``Trajectory`` (the last by default, or index
    ``step`` into its heelstrikes, >= 1), relabelled to leg 1 in stance."""
    if len(traj.steps) < 2:
        raise ToptError("a guess needs a trajectory with at least two heelstrikes")
    step = len(traj.steps) - 1 if step is None else step
    if not 1 <= step < len(traj.steps):
        raise ToptError(f"step {step} is not a whole step of the trajectory")
    t0, t1 = traj.steps[step - 1].time, traj.steps[step].time
    stance = traj.steps[step - 1].new_stance
    # The first sample at t0 of the new stance is the post-impact state (recorded at
    # the event); later duplicates of t0 are dropped (np.interp needs rising times).
    first = np.flatnonzero(np.isclose(traj.t, t0, rtol=0, atol=1e-9)
                           & (traj.stance == stance))[:1]
    inside = np.flatnonzero((traj.t > t0 + 1e-9) & (traj.t < t1 - 1e-9))
    idx = np.concatenate([first, inside])
    z = np.hstack([traj.q[idx, 2:], traj.dq[idx, 2:]]).T
    u = traj.tau[idx].T
    if stance == 2:
        z = relabel.minimal(model.n_angles) @ z
        u = u[relabel.MOTOR_SWAP]
    return Guess(traj.t[idx] - t0, z, u, t1 - t0, f"simulated step {step + 1}")


def uvg_guess(params: BipedParams, a_star: float, steps: int = 3) -> tuple[Guess, dict]:
    """A UVG walk at ``a_star`` (rad) for ``steps`` steps; its last step as a Guess and
    the walk's summary."""
    from uvg_ros.gait.walk import walk

    report = walk(params, a_star, steps, settle_steps=1)
    if report.status != "ok":
        raise ToptError(f"the UVG walk at a* = {math.degrees(a_star):g} deg for the "
                        f"initial guess failed: {report.status} ({report.detail})")
    model = BipedModel(params)
    guess = guess_from_trajectory(model, report.trajectory)
    guess.source = f"UVG a*={math.degrees(a_star):g} deg, {report.speed_mps:.3f} m/s"
    return guess, report.summary()


# ----------------------------------------------------------------------- problem


def _cost(st: StepTranscription):
    """Trapezoid of |tau|^2 over the step (N^2 m^2 s)."""
    return sum(st.h / 2 * (ca.sumsqr(st.U[:, k]) + ca.sumsqr(st.U[:, k + 1]))
               for k in range(st.N))


def cst_speed(opti, st, s: ToptSettings):
    opti.subject_to(st.speed == s.speed)


def cst_clearance(opti, st, s: ToptSettings):
    # The swing foot leaves the ground at k=0 and lands at k=N; a sine-shaped floor
    # keeps it clear in between without demanding an instant lift.
    for k in range(1, st.N):
        opti.subject_to(st.events[k][0] >= s.clearance * math.sin(math.pi * k / st.N))


def cst_knees(opti, st, s: ToptSettings):
    opti.subject_to(opti.bounded(0.0, st.Z[1, :], s.knee_max))
    opti.subject_to(opti.bounded(0.0, st.Z[3, :], s.knee_max))


def cst_heelstrike(opti, st, s: ToptSettings):
    opti.subject_to(st.events[st.N][0] == 0.0)
    opti.subject_to(st.events[st.N][1] >= s.min_step)


def cst_liftoff(opti, st, s: ToptSettings):
    opti.subject_to(st.liftoff_speed() >= s.min_liftoff_speed)


def cst_stance_foot(opti, st, s: ToptSettings, model: BipedModel):
    lo, hi = model.foot.beta_range
    for k in range(st.N + 1):
        opti.subject_to(st.grf(k, s.slope)[1] >= s.min_normal_force)
        opti.subject_to(opti.bounded(lo + s.contour_margin, st.events[k][4],
                                     hi - s.contour_margin))


def cst_impact_locks(opti, st, s: ToptSettings, model: BipedModel):
    """The simulator locks a knee in the impact when it is within the lock window and
    the lock pushes (model.heelstrike); make the planned impact the one it applies."""
    if not s.lock_knees_at_impact:
        return
    window = math.radians(model.params.kneecap.engage_deg + model.LOCK_TOLERANCE_DEG)
    opti.subject_to(st.q[st.N][3] <= window - s.lock_margin)
    opti.subject_to(st.q[st.N][5] <= window - s.lock_margin)
    opti.subject_to(st.impulse[2:] >= 0)
    if s.lock_rate is not None:
        # Optional: a knee reaching its cap fast exactly at T strikes the cap a little
        # before a heelstrike that comes a little late; slow knees at T avoid that.
        opti.subject_to(opti.bounded(-s.lock_rate, st.Z[6, st.N], s.lock_rate))
        opti.subject_to(opti.bounded(-s.lock_rate, st.Z[8, st.N], s.lock_rate))


def cst_bounds(opti, st, s: ToptSettings):
    opti.subject_to(opti.bounded(-s.torque_limit, st.U, s.torque_limit))
    opti.subject_to(opti.bounded(-s.rate_limit, st.Z[5:, :], s.rate_limit))
    opti.subject_to(opti.bounded(-s.femur_limit, st.Z[0, :], s.femur_limit))
    opti.subject_to(opti.bounded(-s.femur_limit, st.Z[2, :], s.femur_limit))
    opti.subject_to(opti.bounded(-s.torso_limit, st.Z[4, :], s.torso_limit))
    opti.subject_to(opti.bounded(s.period_bounds[0], st.T, s.period_bounds[1]))


def build(model: BipedModel, settings: ToptSettings, N: int):
    """(opti, transcription, cost) of problem (16) with N intervals."""
    if model.params.torso is None or model.rigid_knees:
        raise ToptError("TOPT needs the active kneed biped (a torso and kneed legs)")
    opti = ca.Opti()
    st = StepTranscription(model, settings.slope, N, opti, actuated=True,
                           lock_knees_at_impact=settings.lock_knees_at_impact)
    cost = _cost(st)
    opti.minimize(cost)
    cst_speed(opti, st, settings)
    cst_clearance(opti, st, settings)
    cst_knees(opti, st, settings)
    cst_heelstrike(opti, st, settings)
    cst_liftoff(opti, st, settings)
    cst_stance_foot(opti, st, settings, model)
    cst_impact_locks(opti, st, settings, model)
    cst_bounds(opti, st, settings)
    return opti, st, cost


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
    N = z.shape[1] - 1
    B = model.actuation
    dz = np.column_stack([np.asarray(model.rhs[1](z[:, k], B @ u[:, k], settings.slope))
                          .ravel() for k in range(N + 1)])
    t = np.linspace(0.0, T, N + 1)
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
    history, result, first = [], None, guess.source
    for N in settings.passes:
        result = solve_pass(model, settings, N, guess, verbose)
        history += result.passes
        result.passes = list(history)
        result.guess = first
        if on_pass is not None:
            on_pass(result)
        if not result.success:
            break
        guess = result.as_guess()
    return result


# ----------------------------------------------------------------------- checks


def collocation_defect(model: BipedModel, sol: ToptSolution) -> float:
    """max |z_{k+1} - z_k - h/2 (f_k + f_{k+1})| over the step, recomputed from the
    stored grid with the model's rhs (rad or rad/s)."""
    B = model.actuation
    f = np.column_stack([np.asarray(model.rhs[1](sol.z[:, k], B @ sol.u[:, k],
                                                 sol.settings.slope)).ravel()
                         for k in range(sol.N + 1)])
    h = sol.period / sol.N
    defect = sol.z[:, 1:] - sol.z[:, :-1] - h / 2 * (f[:, 1:] + f[:, :-1])
    return float(np.max(np.abs(defect)))


def periodicity_residual(model: BipedModel, sol: ToptSolution) -> float:
    """max |z(0) - W z(T)+| through the impact the simulator applies at z(T)
    (``model.heelstrike``, knees locked on their caps as it decides)."""
    q, dq = (np.asarray(x).ravel() for x in model.reconstruct[1](sol.z[:, -1]))
    dq_plus = model.heelstrike(q, dq, 2, lock_kneecaps=sol.settings.lock_knees_at_impact)[0]
    z_plus = relabel.minimal(model.n_angles) @ np.concatenate([q[2:], dq_plus[2:]])
    return float(np.max(np.abs(sol.z[:, 0] - z_plus)))


def open_loop_cot(model: BipedModel, sol: ToptSolution, per_interval: int = 20) -> float:
    """Eq. 25 on the TOPT step itself, from its interpolant (``per_interval`` samples
    per collocation interval)."""
    times = np.linspace(0.0, sol.period, sol.N * per_interval + 1)
    tau, omega = np.zeros((len(times), 4)), np.zeros((len(times), 4))
    x = []
    for i, t in enumerate(times):
        z, u = sol.interp(t)
        q, dq = (np.asarray(v).ravel() for v in model.reconstruct[1](z))
        tau[i], omega[i] = u, model.joint_rates(dq)
        x.append(q[0])
    work = float(energy(times, motor_power(tau, omega)).sum())
    p = model.params
    distance = x[-1] - x[0]
    return work / (p.total_mass * p.gravity * distance) if distance > 0 else math.nan


class PlaybackController:
    """Plays a solution's torques open loop (leg 1 in stance, from t = 0): the
    simulator's controller interface, ``period`` s zero-order hold."""

    name = "topt_open_loop"

    def __init__(self, sol: ToptSolution, period: float = 0.001):
        self.sol, self.period = sol, float(period)

    def torques(self, state) -> np.ndarray:
        return self.sol.interp(state.t)[1]


def initial_full_state(model: BipedModel, sol: ToptSolution):
    """(q0, dq0, stance=1) at the step's start, hip from the rolling constraint."""
    q, dq = model.state_from_reduced(sol.z[:, 0], 1)
    return q, dq, 1


def open_loop_check(model: BipedModel, sol: ToptSolution) -> dict:
    """Re-simulate the step open loop (torques played back at 1 kHz) in the library
    simulator; the divergence from the planned states. Angles deg, rates deg/s."""
    from uvg_ros.sim.simulator import SimConfig, Simulator

    q0, dq0, stance = initial_full_state(model, sol)
    sim = Simulator(model, sol.settings.slope, PlaybackController(sol),
                    SimConfig(max_step_time=2 * sol.period))
    traj = sim.run(q0, dq0, stance, steps=1)
    mask = (traj.stance == 1) & (traj.t <= sol.period)
    if traj.steps:
        mask &= traj.t < traj.steps[0].time
    err = np.zeros((0, 10))
    if mask.any():
        z_sim = np.hstack([traj.q[mask, 2:], traj.dq[mask, 2:]])
        z_ref = np.array([sol.interp(t)[0] for t in traj.t[mask]])
        err = np.degrees(np.abs(z_sim - z_ref))
    out = {"status": traj.status, "detail": traj.failure.detail if traj.failure else "",
           "end_s": traj.failure.time if traj.failure else None,
           "heelstrike_s": traj.steps[0].time if traj.steps else None,
           "planned_heelstrike_s": sol.period,
           "max_angle_error_deg": float(err[:, :5].max()) if len(err) else None,
           "max_rate_error_deg_s": float(err[:, 5:].max()) if len(err) else None,
           "final_angle_error_deg": float(err[-1, :5].max()) if len(err) else None}
    return out


# ----------------------------------------------------------------------- files


def model_fingerprint(params: BipedParams) -> dict:
    """The parameters a trajectory depends on, as plain JSON data (notes dropped)."""
    data = json.loads(json.dumps(to_dict(params)))
    data.pop("notes", None)
    return data


def fingerprint_sha256(fingerprint: dict) -> str:
    text = json.dumps(fingerprint, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _differences(a, b, prefix="") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b)):
            out += _differences(a.get(key), b.get(key), f"{prefix}{key}.")
        return out
    return [] if a == b else [f"{prefix[:-1]} ({a!r} vs {b!r})"]


def check_model(fingerprint: dict, params: BipedParams, where: str = "trajectory"):
    """Raise ToptError unless ``fingerprint`` describes ``params``: the stored mapping is
    read back with ``params.from_dict`` and compared as parameters (so a new key with
    its default, or a different notes text, does not matter)."""
    from uvg_ros.model.params import from_dict

    try:
        stored = from_dict(dict(fingerprint), where)
    except UvgError as err:
        raise ToptError(f"{where}: its model parameters cannot be read ({err})") from None
    if stored == params:
        return
    diff = _differences(model_fingerprint(stored), model_fingerprint(params))
    shown = "; ".join(diff[:3]) + (f"; and {len(diff) - 3} more" if len(diff) > 3 else "")
    raise ToptError(f"{where} was solved for other model parameters (file vs this model: "
                    f"{shown or 'they differ'}); solve it again for this design with "
                    "uvg-ros topt")


def to_json(sol: ToptSolution) -> dict:
    return {
        "format": FORMAT, "version": VERSION,
        "params": sol.params, "params_sha256": fingerprint_sha256(sol.params),
        "status": sol.status, "speed_mps": sol.speed, "step_period_s": sol.period,
        "cost": sol.cost, "max_constraint_violation": sol.max_violation,
        "max_collocation_defect": sol.max_defect, "cot_open_loop": sol.cot_open_loop,
        "slope_rad": sol.settings.slope, "N": sol.N, "stance_leg": 1, "guess": sol.guess,
        "settings": sol.settings.to_dict(),
        "passes": [asdict(p) for p in sol.passes],
        "state_names": list(STATE_NAMES), "input_names": list(INPUT_NAMES),
        "t": sol.t.tolist(), "z": sol.z.T.tolist(), "dz": sol.dz.T.tolist(),
        "u": sol.u.T.tolist(),
    }


def save(sol: ToptSolution, path) -> Path:
    """Write the trajectory file (atomically). Refuses an unsuccessful solution."""
    if not sol.success:
        raise ToptError(f"not writing a trajectory file for a failed solve: IPOPT "
                        f"{status_words(sol.status)}")
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(to_json(sol), indent=1, allow_nan=False) + "\n")
    os.replace(tmp, path)
    return path


def load(path, params: BipedParams | None = None) -> ToptSolution:
    """Read a trajectory file; with ``params``, refuse one solved for another model.
    Raises ToptError naming the file and the problem."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ToptError(f"{path}: no such trajectory file") from None
    except (OSError, ValueError) as err:
        raise ToptError(f"{path}: not a trajectory file ({err})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ToptError(f"{path}: not a TOPT trajectory file (format {FORMAT!r} expected)")
    if data.get("version") != VERSION:
        raise ToptError(f"{path}: trajectory file version {data.get('version')!r} is not "
                        f"supported (this is version {VERSION})")
    try:
        if data["status"] != "Solve_Succeeded":
            raise ToptError(f"{path}: the trajectory's solve did not succeed "
                            f"({status_words(data['status'])})")
        t = np.asarray(data["t"], float)
        z, dz = np.asarray(data["z"], float).T, np.asarray(data["dz"], float).T
        u = np.asarray(data["u"], float).T
        N = int(data["N"])
        known = set(ToptSettings.__dataclass_fields__)
        given = {k: v for k, v in data["settings"].items() if k in known}
        given["passes"] = tuple(given.get("passes", ()))
        given["period_bounds"] = tuple(given.get("period_bounds", (0.3, 2.0)))
        settings = ToptSettings(**given)
        sol = ToptSolution(data["params"], settings, t, z, dz, u, float(data["cost"]),
                           data["status"], float(data["max_constraint_violation"]),
                           float(data["max_collocation_defect"]),
                           [PassResult(**p) for p in data["passes"]],
                           float(data["cot_open_loop"]), float(data["speed_mps"]),
                           str(data.get("guess", "")))
    except ToptError:
        raise
    except (KeyError, TypeError, ValueError) as err:
        raise ToptError(f"{path}: malformed trajectory file ({type(err).__name__}: "
                        f"{err})") from None
    shapes_ok = (t.shape == (N + 1,) and z.shape == (10, N + 1) and dz.shape == (10, N + 1)
                 and u.shape == (4, N + 1) and N >= 1)
    if not shapes_ok:
        raise ToptError(f"{path}: trajectory arrays do not match N = {N}")
    if not all(np.all(np.isfinite(a)) for a in (t, z, dz, u)):
        raise ToptError(f"{path}: trajectory holds non-finite values")
    if params is not None:
        check_model(sol.params, params, str(path))
    return sol


# ----------------------------------------------------------------------- command line

#: Virtual slope (deg) of the UVG walk that seeds TOPT by default: the shallow end of
#: config/biped.yaml's passive range, its slowest UVG gait (0.41 m/s, docs/uvg_sweep.md),
#: the nearest UVG speed to the paper's v = 0.3 m/s (Algorithm 1, lines 9-13).
DEFAULT_GUESS_A_STAR_DEG = -0.40


def add_arguments(parser):
    """``uvg-ros topt``: options."""
    parser.add_argument("--params", required=True, metavar="FILE",
                        help="biped parameter file (YAML) of the active biped")
    parser.add_argument("--speed", type=float, required=True, metavar="V",
                        help="walking speed (m/s), eq. 20")
    parser.add_argument("-o", "--output", required=True, metavar="PATH",
                        help="trajectory file to write (JSON; written only on success)")
    guess = parser.add_mutually_exclusive_group()
    guess.add_argument("--guess", metavar="PATH",
                       help="seed the first pass with this trajectory file (e.g. TOPT at "
                            "a nearby speed)")
    guess.add_argument("--guess-a-star", type=float, metavar="DEG",
                       default=DEFAULT_GUESS_A_STAR_DEG,
                       help="else seed it with the UVG walk at this a* (deg, default "
                            f"{DEFAULT_GUESS_A_STAR_DEG:g})")
    parser.add_argument("--passes", default="15,40", metavar="N1,N2,..",
                        help="collocation intervals per pass (default 15,40)")
    parser.add_argument("--max-iter", type=int, default=ToptSettings.max_iter, metavar="K",
                        help=f"IPOPT iterations per pass (default {ToptSettings.max_iter})")
    parser.add_argument("--no-check", action="store_true",
                        help="skip the open-loop re-simulation of the result")
    parser.add_argument("--verbose", action="store_true", help="print IPOPT's iterations")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _passes(text: str) -> tuple:
    try:
        passes = tuple(int(p) for p in text.split(","))
    except ValueError:
        raise UvgError(f"--passes must be integers separated by commas (got {text!r})") \
            from None
    if not passes or min(passes) < 2:
        raise UvgError(f"--passes: every pass needs N >= 2 intervals (got {text!r})")
    return passes


def run(args) -> int:
    """``uvg-ros topt``: 0 solved and written, 1 the solve failed (nothing written),
    2 bad input."""
    import sys

    from uvg_ros.model import params as params_mod

    if not (math.isfinite(args.speed) and args.speed > 0):
        raise UvgError(f"--speed must be a positive number of m/s (got {args.speed})")
    if args.max_iter < 1:
        raise UvgError(f"--max-iter must be >= 1 (got {args.max_iter})")
    settings = ToptSettings(speed=args.speed, passes=_passes(args.passes),
                            max_iter=args.max_iter)
    params = params_mod.load(args.params)
    model = BipedModel(params)
    output = Path(args.output)
    if not output.parent.is_dir():
        raise UvgError(f"{output}: directory {output.parent} does not exist")
    if args.guess:
        guess = load(args.guess, params).as_guess()
        guess.source = f"trajectory file {args.guess}"
    else:
        guess = uvg_guess(params, math.radians(args.guess_a_star))[0]
    if not args.json:
        print(f"TOPT at {args.speed:g} m/s for {params.name}, passes "
              f"{', '.join(map(str, settings.passes))}; guess: {guess.source}", flush=True)

    def progress(sol):
        if not args.json:
            p = sol.passes[-1]
            print(f"  pass N={p.N}: {p.status}, {p.iterations} iterations, "
                  f"{p.solve_time_s:.1f} s, cost {p.cost:.5g}", flush=True)

    sol = solve_topt(model, settings, guess, verbose=args.verbose, on_pass=progress)
    out = {**sol.summary(), "guess": guess.source, "params": str(args.params),
           "design": params.name}
    if not sol.success:
        out["output"] = None
        message = (f"TOPT failed in pass N={sol.N}: IPOPT {status_words(sol.status)}; "
                   f"no trajectory written to {output}")
        if args.json:
            print(json.dumps(plain(out), allow_nan=False))
        print(f"uvg-ros topt: {message}", file=sys.stderr)
        return 1
    out["periodicity_residual"] = periodicity_residual(model, sol)
    if not args.no_check:
        out["open_loop"] = open_loop_check(model, sol)
    save(sol, output)
    out["output"] = str(output)
    if args.json:
        print(json.dumps(plain(out), allow_nan=False))
    else:
        _print_result(out)
    return 0


def _print_result(o: dict):
    times = ", ".join(f"{t:.1f}" for t in o["solve_time_s"])
    print(f"status                    {o['status']}")
    print(f"speed_mps                 {o['speed_mps']:.4f}")
    print(f"step_period_s             {o['step_period_s']:.4f}")
    print(f"cost                      {o['cost']:.6g}  (integral of |tau|^2, N^2 m^2 s)")
    print(f"max_constraint_violation  {o['max_constraint_violation']:.2e}")
    print(f"max_collocation_defect    {o['max_collocation_defect']:.2e}")
    print(f"periodicity_residual      {o['periodicity_residual']:.2e}  (through the "
          "simulator's impact)")
    print(f"cot_open_loop             {o['cot_open_loop']:.4f}")
    print(f"solve_time_s              {times}  (per pass)")
    ol = o.get("open_loop")
    if ol:
        end = (f"heelstrike at {ol['heelstrike_s']:.4f} s" if ol["heelstrike_s"] is not None
               else f"{ol['status']} at {ol['end_s']:.3f} s: {ol['detail']}")
        err = ol["max_angle_error_deg"]
        print(f"open loop, one step       {end} (planned {ol['planned_heelstrike_s']:.4f} s); "
              f"max angle error {err:.2f} deg" if err is not None else "")
    print(f"written                   {o['output']}")
