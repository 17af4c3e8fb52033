"""Hybrid simulator: single-stance flow, located heelstrike, impact, leg switch.

The simulator integrates the minimal single-stance coordinates of a ``BipedModel``
(joint angles and rates; the hip follows from the rolling constraint) with SciPy's
adaptive Dormand-Prince, locating every event as a root of a named guard function:

* ``heelstrike``: swing-foot height crosses 0 downwards while the swing foot is ahead
  of the stance foot -> plastic impact (eq. 18), leg switch, next step;
* ``scuff``: the same crossing with the swing foot behind (or at) the stance foot;
* ``no_liftoff``: the trailing foot does not leave the ground after an impact;
* ``knee_buckle``: the stance knee flexes past ``buckle_deg``, or a knee leaves the
  knee's range;
* ``fall``: hip height below ``fall_height`` x leg length, the stance foot's normal
  force turns negative (it would lift), the stance foot rolls off its contour, or no
  heelstrike within ``max_step_time``;
* ``nonfinite``: the state or a controller output is not finite.

A failure ends the run: it is reported with step, time and detail, never skipped.
A controller is any object with ``period`` (s; 0 = evaluated inside the integrator)
and ``torques(state) -> 4 motor torques`` [hip1, knee1, hip2, knee2] (N m); its output
is held (zero-order hold) over each control period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from .errors import ControllerError
from .model import BipedModel, leg_indices, other

FAILURES = ("fall", "scuff", "knee_buckle", "no_liftoff", "nonfinite")


@dataclass(frozen=True)
class State:
    """What a controller sees: time (s), q, dq (full coordinates), stance leg (1/2)."""

    t: float
    q: np.ndarray
    dq: np.ndarray
    stance: int


@dataclass(frozen=True)
class SimConfig:
    """Integration and failure-detection settings (SI units)."""

    rtol: float = 1e-9
    atol: float = 1e-10
    max_step_time: float = 3.0       # s without a heelstrike -> fall
    fall_height: float = 0.5         # fraction of leg length
    buckle_deg: float = 15.0         # stance-knee flexion that counts as buckling
    record_dt: float = 0.005         # s between recorded samples (passive runs)
    max_solver_step: float = 0.01    # s; keeps the kneecap contact resolved


@dataclass
class StepEvent:
    """One completed step, recorded at its heelstrike."""

    step: int
    time: float            # s, heelstrike time
    hip_x: float           # m
    step_length: float     # m, new stance contact - old stance contact
    step_period: float     # s
    energy_loss: float     # J, kinetic energy lost in the impact
    new_stance: int


@dataclass
class Failure:
    kind: str
    step: int
    time: float
    detail: str


@dataclass
class Trajectory:
    """Simulation record. Arrays are sampled in time: t (N,), q and dq (N, n), tau (N, 4)
    motor torques, lam (N, 2) stance GRF, stance (N,) stance leg."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    lam: np.ndarray
    stance: np.ndarray
    steps: list = field(default_factory=list)
    failure: Failure | None = None
    final: tuple | None = None  # (t, q, dq, stance, x0) after the last event

    @property
    def status(self) -> str:
        return self.failure.kind if self.failure else "ok"

    @property
    def steps_completed(self) -> int:
        return len(self.steps)


class _Stop(Exception):
    def __init__(self, kind, detail):
        super().__init__(detail)
        self.kind, self.detail = kind, detail


class Simulator:
    """Runs a ``BipedModel`` on a slope ``a`` (rad) with an optional controller."""

    def __init__(self, model: BipedModel, slope: float, controller=None,
                 config: SimConfig | None = None):
        self.model, self.slope = model, float(slope)
        self.controller = controller
        self.config = config or SimConfig()
        self._zero_u = np.zeros(model.n)
        lo, hi = model.params.knee.range_deg
        self._knee_range = (math.radians(lo), math.radians(hi))

    # -------------------------------------------------------------------- public API
    def run(self, q0, dq0, stance: int, steps: int, t0: float = 0.0,
            x0: float | None = None) -> Trajectory:
        """Simulate up to ``steps`` heelstrikes from full state (q0, dq0) on ``stance``.

        ``x0`` is the stance foot's ground reference; by default it is taken so that the
        rolling constraint holds at q0 (the hip position in q0 is kept).
        """
        m = self.model
        q0, dq0 = np.asarray(q0, float), np.asarray(dq0, float)
        x0 = m.contact_x0(q0, stance) if x0 is None else x0
        rec = _Recorder(m)
        t, z, steps_done = t0, m.reduced_from_state(q0, dq0), []
        failure = None
        if not np.all(np.isfinite(z)):
            failure = Failure("nonfinite", 0, t, "initial state is not finite")
        step_start = t
        while failure is None and len(steps_done) < steps:
            try:
                t, z = self._single_stance(t, z, stance, x0, rec, step_start,
                                           len(steps_done))
            except _Stop as stop:
                failure = Failure(stop.kind, len(steps_done), rec.last_t, stop.detail)
                break
            q, dq = m.state_from_reduced(z, stance, x0)
            old_contact = x0 + m.foot.arc_length(float(m.events[stance](q)[4]))
            new = other(stance)
            dq_plus = np.asarray(m.impact[new](q, dq)[0]).ravel()
            ke = (float(m.energy(q, dq, self.slope)[0]), float(m.energy(q, dq_plus, 0.0)[0]))
            x0 = m.contact_x0(q, new)
            new_contact = x0 + m.foot.arc_length(float(m.events[new](q)[4]))
            steps_done.append(StepEvent(len(steps_done) + 1, t, float(q[0]),
                                        new_contact - old_contact, t - step_start,
                                        ke[0] - ke[1], new))
            rec.add_event_sample(t, q, dq_plus, new)
            stance, z, step_start = new, m.reduced_from_state(q, dq_plus), t
            lift = self._liftoff_speed(q, dq_plus, stance)
            if lift <= 0:
                failure = Failure("no_liftoff", len(steps_done), t,
                                  f"trailing foot leaves the impact with normal speed "
                                  f"{lift:.3g} m/s (it would stay on the ground)")
        q_end, dq_end = m.state_from_reduced(z, stance, x0)
        traj = rec.finish()
        traj.steps, traj.failure = steps_done, failure
        traj.final = (t, q_end, dq_end, stance, x0)
        return traj

    # -------------------------------------------------------------------- internals
    def _liftoff_speed(self, q, dq, stance):
        """Normal velocity (m/s) of the trailing (new swing) foot's lowest point."""
        jac = np.asarray(self.model.swing_foot_jacobian[stance](q))
        return float((jac @ dq)[1])

    def _torques(self, t, z, stance, x0):
        q, dq = self.model.state_from_reduced(z, stance, x0)
        tau = np.asarray(self.controller.torques(State(t, q, dq, stance)), dtype=float)
        if tau.shape != (4,) or not np.all(np.isfinite(tau)):
            raise _Stop("nonfinite", f"controller returned {tau!r} (need 4 finite torques)")
        return tau

    def _single_stance(self, t, z, stance, x0, rec, step_start, step_index):
        """Integrate one stance phase; returns (t, z) at the heelstrike."""
        m, cfg, a = self.model, self.config, self.slope
        ctrl = self.controller
        held = ctrl is not None and ctrl.period > 0  # zero-order hold, else continuous
        rhs, events_fn, grf = m.rhs[stance], m.events[stance], m.grf[stance]
        k_idx = leg_indices(stance)[1] - 2        # index in the minimal coordinates
        sw_k = leg_indices(other(stance))[1] - 2
        fall_y = cfg.fall_height * m.params.leg_length
        buckle = math.radians(cfg.buckle_deg)
        beta_lo, beta_hi = m.foot.beta_range
        cache = {}

        def event_values(tt, zz):
            key = zz.tobytes()
            if key not in cache:
                if len(cache) > 64:
                    cache.clear()
                q, _ = m.state_from_reduced(zz, stance, x0)
                cache[key] = np.asarray(events_fn(q)).ravel()
            return cache[key]

        tau_hold = np.zeros(4)

        def torques(tt, zz):
            if ctrl is None:
                return tau_hold
            return tau_hold if held else self._torques(tt, zz, stance, x0)

        def f(tt, zz):
            out = np.asarray(rhs(zz, m.actuation @ torques(tt, zz), a)).ravel()
            if not np.all(np.isfinite(out)):
                raise _Stop("nonfinite", f"non-finite acceleration at t={tt:.4f} s")
            return out

        def normal_force(tt, zz):
            return float(np.asarray(grf(zz, m.actuation @ torques(tt, zz), a)).ravel()[1])

        # The compass-gait convention lets the swing foot pass through the ground
        # behind the stance foot; the height guard then waits for it to come back up.
        below = [False]

        def swing_height(tt, zz):
            height = event_values(tt, zz)[0]
            return -height if below[0] else height

        guards = [
            _guard(swing_height),                                           # 0 swing height
            _guard(lambda tt, zz: event_values(tt, zz)[2] - fall_y),        # 1 hip low
            _guard(lambda tt, zz: buckle - zz[k_idx]),                      # 2 stance knee
            _guard(lambda tt, zz: event_values(tt, zz)[4] - beta_lo),       # 3 off the heel
            _guard(lambda tt, zz: beta_hi - event_values(tt, zz)[4]),       # 4 off the toe
            _guard(normal_force),                                           # 5 foot lifts
            _guard(lambda tt, zz: self._knee_range[1] - zz[sw_k]),          # 6 swing knee
        ]
        t_limit = step_start + cfg.max_step_time
        while True:
            if held:
                tau_hold = self._torques(t, z, stance, x0)
                t_end = min(t + ctrl.period, t_limit)
            else:
                t_end = t_limit
            sol = solve_ivp(f, (t, t_end), z, method="DOP853", rtol=cfg.rtol, atol=cfg.atol,
                            events=guards, dense_output=True, max_step=cfg.max_solver_step)
            if sol.status == -1:
                raise _Stop("nonfinite", f"integrator failed: {sol.message}")
            hit = [i for i, te in enumerate(sol.t_events) if len(te)]
            t_stop = min(sol.t_events[i][0] for i in hit) if hit else t_end
            rec.add_segment(sol, t, float(t_stop), stance, x0, torques, self)
            if not hit:
                t, z = t_end, sol.y[:, -1]
                if not np.all(np.isfinite(z)):
                    raise _Stop("nonfinite", f"state became non-finite at t={t:.4f} s")
                if t >= t_limit:
                    raise _Stop("fall", f"no heelstrike within {cfg.max_step_time:g} s of "
                                f"the step's start (step {step_index + 1})")
                continue
            i = min(hit, key=lambda j: sol.t_events[j][0])
            te, ze = float(sol.t_events[i][0]), sol.y_events[i][0]
            if i == 0:
                ahead = event_values(te, ze)[1]
                if below[0] or (ahead <= 0 and not m.params.scuff_check):
                    below[0] = not below[0]
                    t, z = te, ze
                    continue
                if ahead > 0:
                    return te, ze
                if te - step_start < 0.05:
                    raise _Stop("no_liftoff", "trailing foot touched the ground again "
                                f"{te - step_start:.3f} s after the impact")
                raise _Stop("scuff", f"swing foot hit the ground {-ahead * 1000:.1f} mm "
                            "behind the stance foot")
            q, _ = m.state_from_reduced(ze, stance, x0)
            details = {
                1: ("fall", f"hip height {q[1]:.3f} m below {fall_y:.3f} m"),
                2: ("knee_buckle", f"stance knee flexed to {math.degrees(ze[k_idx]):.1f} deg "
                    f"(limit {cfg.buckle_deg:g} deg)"),
                3: ("fall", "stance foot rolled off its heel"),
                4: ("fall", "stance foot rolled off its toe"),
                5: ("fall", "stance foot's normal force turned negative (the foot lifts)"),
                6: ("knee_buckle", "swing knee flexed past the knee's range "
                    f"({math.degrees(self._knee_range[1]):.0f} deg)"),
            }
            raise _Stop(*details[i])


def _guard(fn):
    """A terminal guard that fires when ``fn`` crosses zero downwards."""
    fn.terminal, fn.direction = True, -1
    return fn


class _Recorder:
    """Collects samples on a regular grid of each integrated segment."""

    def __init__(self, model: BipedModel):
        self.model = model
        self.t, self.q, self.dq, self.tau, self.lam, self.stance = [], [], [], [], [], []
        self.last_t = 0.0

    def add_segment(self, sol, t0, t1, stance, x0, torques, sim):
        """Samples [t0, t1) of one integrated segment every ``record_dt``."""
        m = self.model
        dt = sim.config.record_dt
        ctrl = sim.controller
        if ctrl is not None and ctrl.period > 0:
            dt = min(dt, ctrl.period)
        count = max(1, int(math.ceil((t1 - t0) / dt - 1e-9)))
        for tt in np.linspace(t0, t1, count, endpoint=False):
            z = sol.sol(tt)
            q, dq = m.state_from_reduced(z, stance, x0)
            tau = np.array(torques(tt, z), dtype=float)
            self.t.append(tt)
            self.q.append(q)
            self.dq.append(dq)
            self.tau.append(tau)
            self.lam.append(np.asarray(m.grf[stance](z, m.actuation @ tau, sim.slope)).ravel()[:2])
            self.stance.append(stance)
        self.last_t = t1

    def add_event_sample(self, t, q, dq, stance):
        self.t.append(t)
        self.q.append(q)
        self.dq.append(dq)
        self.tau.append(self.tau[-1] if self.tau else np.zeros(4))
        self.lam.append(np.full(2, np.nan))
        self.stance.append(stance)

    def finish(self) -> Trajectory:
        n = self.model.n
        if not self.t:
            return Trajectory(np.zeros(0), np.zeros((0, n)), np.zeros((0, n)), np.zeros((0, 4)),
                              np.zeros((0, 2)), np.zeros(0, int))
        return Trajectory(np.array(self.t), np.array(self.q), np.array(self.dq),
                          np.array(self.tau), np.array(self.lam), np.array(self.stance))
