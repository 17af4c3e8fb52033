"""Checks of a TOPT solution against the model and the simulator, independent of IPOPT:
collocation defects, periodicity through the simulator's impact, the step's own COT
(eq. 25), and an open-loop replay of its torques in the library simulator.

``PlaybackController`` (a ``uvg_ros.sim.controller.Controller``) plays the torques back;
``initial_full_state`` gives the simulator's start state for a solution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uvg_ros.metrics.clearance import step_clearance
from uvg_ros.metrics.cot import energy, motor_power
from uvg_ros.model import relabel
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import JOINTS, KNEES
from uvg_ros.optim.collocation import cap_matrix
from uvg_ros.optim.solution import ToptSolution
from uvg_ros.sim.controller import State
from uvg_ros.sim.simulator import SimConfig, Simulator


def node_rates(model: BipedModel, z: np.ndarray, u: np.ndarray, slope: float,
               cap: np.ndarray | None = None) -> np.ndarray:
    """dz/dt (10, K) from the model's rhs (leg 1 in stance) at states z (10, K) under
    motor torques u (4, K) N m (and rigid-cap torques cap (2, K) N m), on a slope (rad)."""
    B, E = model.actuation, cap_matrix(model)
    cap = np.zeros((2, z.shape[1])) if cap is None else cap
    return np.column_stack([np.asarray(model.rhs[1](z[:, k], B @ u[:, k] + E @ cap[:, k],
                                                    slope)).ravel()
                            for k in range(z.shape[1])])


def compliant_cap_torques(model: BipedModel, z: np.ndarray) -> np.ndarray:
    """(2, K) torques (N m, KNEES order) of the model's compliant caps at states z
    (10, K), leg 1 in stance: a simulated step's cap load, to seed rigid caps."""
    out = np.zeros((len(KNEES), z.shape[1]))
    for k in range(z.shape[1]):
        q, dq = (np.asarray(v).ravel() for v in model.reconstruct[1](z[:, k]))
        for col, knee in enumerate(KNEES):
            out[col, k] = max(0.0, float(model._kneecap_torque(q[knee], dq[knee])))
    return out


def collocation_defect(model: BipedModel, sol: ToptSolution) -> float:
    """max |z_{k+1} - z_k - h/2 (f_k + f_{k+1})| over the step, recomputed from the
    stored grid with the model's rhs (rad or rad/s)."""
    f = node_rates(model, sol.z, sol.u, sol.settings.slope, sol.cap)
    h = sol.period / sol.N
    defect = sol.z[:, 1:] - sol.z[:, :-1] - h / 2 * (f[:, 1:] + f[:, :-1])
    return float(np.max(np.abs(defect)))


def periodicity_residual(model: BipedModel, sol: ToptSolution) -> float:
    """max |z(0) - W z(T)+| through the impact the simulator applies at z(T)
    (``model.heelstrike``, knees locked on their caps as it decides)."""
    q, dq = (np.asarray(x).ravel() for x in model.reconstruct[1](sol.z[:, -1]))
    dq_plus = model.heelstrike(q, dq, 2, lock_kneecaps=sol.settings.lock_knees_at_impact)[0]
    z_plus = relabel.minimal(model.n_angles) @ np.concatenate([q[JOINTS], dq_plus[JOINTS]])
    return float(np.max(np.abs(sol.z[:, 0] - z_plus)))


#: Samples per collocation interval of the interpolant for the step's integrals (COT,
#: energy audit): the quadratic interpolant's power is a quartic, 20 samples make the
#: trapezoid of it exact to ~1e-4 of a step's work.
PER_INTERVAL = 20


def _dense(model: BipedModel, sol: ToptSolution, per_interval: int):
    """(times, q, dq, tau) on ``per_interval`` samples per interval of the interpolant."""
    times = np.linspace(0.0, sol.period, sol.N * per_interval + 1)
    samples = [sol.interp(t) for t in times]
    tau = np.array([u for _, u in samples])
    # one call over every sample (the same function per column as one call per sample,
    # at a fraction of the calls' overhead)
    q, dq = (np.asarray(v).T for v in model.reconstruct[1].map(len(times))(
        np.column_stack([z for z, _ in samples])))
    return times, q, dq, tau


def open_loop_cot(model: BipedModel, sol: ToptSolution,
                  per_interval: int = PER_INTERVAL) -> float:
    """Eq. 25 on the TOPT step itself, from its interpolant (``per_interval`` samples
    per collocation interval)."""
    times, q, dq, tau = _dense(model, sol, per_interval)
    omega = np.array([model.joint_rates(v) for v in dq])
    work = float(energy(times, motor_power(tau, omega)).sum())
    p = model.params
    distance = q[-1, 0] - q[0, 0]
    return work / (p.total_mass * p.gravity * distance) if distance > 0 else math.nan


def dense_clearance(model: BipedModel, sol: ToptSolution,
                    per_interval: int = PER_INTERVAL) -> float:
    """The plan's swing-foot clearance (m, ``metrics.clearance``: the highest sine floor
    it clears) on its interpolant, ``per_interval`` samples per collocation interval."""
    times, q, _, _ = _dense(model, sol, per_interval)
    return step_clearance(model, times, q, 1, (0.0, sol.period))


def kneecap_dissipation_rate(model: BipedModel, q, dq) -> float:
    """Power (W, >= 0) the kneecaps' damping takes out of the biped at (q, dq): minus
    the power of the cap torque's non-conservative part (the cap torque of the model's
    C term less its elastic part, the gradient of ``energy``'s kneecap term)."""
    cap = model.params.kneecap
    engage = math.radians(cap.engage_deg)
    rate = 0.0
    for k in KNEES:
        total = float(model._kneecap_torque(q[k], dq[k]))
        elastic = cap.stiffness * max(0.0, engage - q[k]) - cap.spring * (q[k] - engage)
        rate -= (total - elastic) * dq[k]
    return rate


@dataclass(frozen=True)
class EnergyAudit:
    """Energy balance of one step (J): the motors' net work must equal the heelstrike's
    loss, plus the kneecaps' damping dissipation, plus the change of total energy
    (kinetic, gravity, cap spring) from the step's start to just after its heelstrike
    (the potential energy change; 0 on level ground, for a periodic step). ``residual``
    = net work minus those three; ``residual_rel`` = |residual| / ``motor_work_abs``."""

    motor_work_net: float
    motor_work_abs: float
    impact_loss: float
    kneecap_dissipation: float
    energy_change: float
    residual: float
    residual_rel: float


def energy_audit(model: BipedModel, sol: ToptSolution,
                 per_interval: int = PER_INTERVAL) -> EnergyAudit:
    """The energy audit of a solution, from its interpolant (motor work, cap damping)
    and the model's energy at its ends through the simulator's impact."""
    times, q, dq, tau = _dense(model, sol, per_interval)
    power = np.array([tau[i] @ model.joint_rates(dq[i]) for i in range(len(times))])
    # the compliant caps' damping (in C) and the rigid caps' work (minus their power)
    dissipation = np.array([kneecap_dissipation_rate(model, q[i], dq[i])
                            - sol.cap_at(t) @ dq[i][list(KNEES)]
                            for i, t in enumerate(times)])
    net, absolute = np.trapezoid(power, times), np.trapezoid(np.abs(power), times)
    damping = np.trapezoid(dissipation, times)
    slope = sol.settings.slope
    q0, dq0 = (np.asarray(v).ravel() for v in model.reconstruct[1](sol.z[:, 0]))
    qT, dqT = (np.asarray(v).ravel() for v in model.reconstruct[1](sol.z[:, -1]))
    dq_plus = model.heelstrike(qT, dqT, 2, lock_kneecaps=sol.settings.lock_knees_at_impact)[0]
    before = model.total_energy(qT, dqT, slope)
    after = model.total_energy(qT, dq_plus, slope)
    change = after - model.total_energy(q0, dq0, slope)
    residual = float(net - (before - after) - damping - change)
    return EnergyAudit(float(net), float(absolute), float(before - after), float(damping),
                       float(change), residual,
                       abs(residual) / float(absolute) if absolute > 0 else math.inf)


class PlaybackController:
    """Plays a solution's torques open loop (leg 1 in stance, from t = 0): a
    ``Controller`` with a ``period`` s zero-order hold."""

    name = "topt_open_loop"

    def __init__(self, sol: ToptSolution, period: float = 0.001):
        self.sol, self.period = sol, float(period)

    def torques(self, state: State) -> np.ndarray:
        return self.sol.interp(state.t)[1]


def initial_full_state(model: BipedModel, sol: ToptSolution):
    """(q0, dq0, stance=1) at the step's start, hip from the rolling constraint."""
    q, dq = model.state_from_reduced(sol.z[:, 0], 1)
    return q, dq, 1


@dataclass(frozen=True)
class OpenLoopCheck:
    """One step replayed open loop: the simulator's status and failure detail, when it
    ended (s, None if it did not fail), the simulated and planned heelstrike times (s),
    and the divergence from the planned states (deg, deg/s; None without samples)."""

    status: str
    detail: str
    end_s: float | None
    heelstrike_s: float | None
    planned_heelstrike_s: float
    max_angle_error_deg: float | None
    max_rate_error_deg_s: float | None
    final_angle_error_deg: float | None


def open_loop_check(model: BipedModel, sol: ToptSolution) -> OpenLoopCheck:
    """Re-simulate the step open loop (torques played back at 1 kHz) in the library
    simulator; the divergence from the planned states."""
    q0, dq0, stance = initial_full_state(model, sol)
    sim = Simulator(model, sol.settings.slope, PlaybackController(sol),
                    SimConfig(max_step_time=2 * sol.period))
    traj = sim.run(q0, dq0, stance, steps=1)
    mask = (traj.stance == 1) & (traj.t <= sol.period)
    if traj.steps:
        mask &= traj.t < traj.steps[0].time
    err = np.zeros((0, 2 * model.n_angles))
    if mask.any():
        z_sim = np.hstack([traj.q[mask][:, JOINTS], traj.dq[mask][:, JOINTS]])
        z_ref = np.array([sol.interp(t)[0] for t in traj.t[mask]])
        err = np.degrees(np.abs(z_sim - z_ref))
    na = model.n_angles
    return OpenLoopCheck(
        status=traj.status, detail=traj.failure.detail if traj.failure else "",
        end_s=traj.failure.time if traj.failure else None,
        heelstrike_s=traj.steps[0].time if traj.steps else None,
        planned_heelstrike_s=sol.period,
        max_angle_error_deg=float(err[:, :na].max()) if len(err) else None,
        max_rate_error_deg_s=float(err[:, na:].max()) if len(err) else None,
        final_angle_error_deg=float(err[-1, :na].max()) if len(err) else None)
