"""The NMPC controller (eq. 24) as a ``Controller``: when to solve, the stage
references, warm start, fallback and counters.

A new solve at each sample (``Ts``) and right after each heelstrike, else the held
torques. The reference is re-indexed at every heelstrike: stance on leg 2 is relabelled
by W to the reference's leg-1 stance, and the torques back. A stage past the
reference's step time T keeps only its torque term, with u_ref(T). The SQP
(``control.sqp``) starts from the previous solution's deviation from the feedforward,
shifted by one sample. Fallback: a failed update (QP failure, non-finite values)
applies the reference feedforward ``u_ref(tau)`` clipped to the torque limit, counted
in ``fallbacks``; the torques returned are always finite.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import asdict, dataclass

import numpy as np

from uvg_ros.control.nmpc.problem import NmpcProblem
from uvg_ros.control.nmpc.settings import NmpcSettings
from uvg_ros.control.sqp import GaussNewtonSqp
from uvg_ros.errors import ControllerError, UvgError
from uvg_ros.model import relabel
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.fingerprint import check_model
from uvg_ros.model.names import angles, rates
from uvg_ros.optim.solution import ToptSolution
from uvg_ros.sim.controller import Controller, State


@dataclass
class NmpcUpdate:
    """What one call of ``update`` did. ``solved``: a new solve at this sample (else the
    held torques); ``status``: converged, max_iterations, fallback:<why> or held;
    times s, cost (dimensionless, eq. 24), tracking error deg and deg/s."""

    tau: np.ndarray
    solved: bool
    status: str
    solve_time: float = 0.0
    iterations: int = 0
    cost: float = math.nan
    angle_error_deg: float = math.nan
    rate_error_deg_s: float = math.nan
    fallback: bool = False
    #: slack the soft constraints took at the solution: {clearance (m), knees (rad),
    #: bounds (rad, rad/s)}, the largest violation of each (0: all respected)
    slack: dict | None = None


@dataclass
class _Stages:
    """Per-update references and weights: xref (10 p,), uref (4 p,), square-root
    weights wx, wu; swing height reference href (p,) m, its weight wh, and the
    clearance floor hmin (-inf where inactive)."""

    xref: np.ndarray
    uref: np.ndarray
    wx: np.ndarray
    wu: np.ndarray
    href: np.ndarray
    wh: np.ndarray
    hmin: np.ndarray


class NmpcController(Controller):
    """NMPC tracking ``reference`` (a ToptSolution for ``model``'s parameters): a
    ``Controller`` (``period`` is ``settings.call_period``) plus ``update`` (the
    torques with diagnostics) and counters. ``problem``: a prebuilt ``NmpcProblem``
    for the same model and settings (building one compiles C)."""

    name = "nmpc"

    #: (rad, rad/s): a state bound this far from the warm start's prediction is left out
    #: of an update's QPs (a few SQP steps of <= 4 iterations move the predicted angles
    #: by a few 0.01 rad; the result is checked against every bound).
    BOUND_WINDOW = (0.1, 2.0)

    def __init__(self, model: BipedModel, reference: ToptSolution,
                 settings: NmpcSettings | None = None, problem: NmpcProblem | None = None):
        check_model(reference.params, model.params, "the NMPC reference trajectory")
        self.model, self.ref = model, reference
        self.settings = s = (settings or NmpcSettings()).check()
        self.period = s.call_period
        self.problem = problem or NmpcProblem(model, s, reference.settings.slope)
        self.sqp = GaussNewtonSqp(self.problem.nu, self.problem.n_soft, s.qp_solver,
                                  hard=self.problem.ng - self.problem.n_soft)
        self._lower, self._upper = self._state_bounds(model, s)
        na = model.n_angles
        self._window = np.concatenate([np.full(na, self.BOUND_WINDOW[0]),
                                       np.full(na, self.BOUND_WINDOW[1])])
        self.W = relabel.minimal(model.n_angles)
        nx, na = self.problem.nx, model.n_angles
        qdiag = np.concatenate([np.full(na, s.q_angle), np.full(na, s.q_rate)])
        qdiag = qdiag * np.asarray(s.q_state, float)
        self._wx = np.concatenate([math.sqrt(q) * np.sqrt(qdiag) for q in s.q_stage])
        self._wu = np.concatenate([np.full(4, math.sqrt(r * s.r)) for r in s.r_stage])
        self._nx = nx
        # Reference hip x (stance-foot frame, X0 = 0) on a fine grid, for phase "hip".
        self._phase_t = np.linspace(0.0, reference.period, 20 * reference.N + 1)
        hip = model.fast[("reconstruct", 1)]
        self._phase_x = np.array([float(np.ravel(hip(reference.interp(t)[0])[0])[0])
                                  for t in self._phase_t])
        if s.phase == "hip" and np.any(np.diff(self._phase_x) <= 0):
            raise UvgError("NMPC: phase 'hip' needs a reference whose hip advances "
                           "monotonically over the step")
        self.reset()

    @staticmethod
    def _state_bounds(model, s):
        """Bounds c on the predicted minimal state (10,): h2, h3 on the knees, the
        femur, torso and rate limits (rad, rad/s)."""
        na = model.n_angles
        upper = np.concatenate([np.full(na, math.inf), np.full(na, s.rate_limit)])
        for i, name in enumerate(("femur", "knee", "femur", "knee", "torso")):
            upper[i] = {"femur": s.femur_limit, "knee": s.knee_max,
                        "torso": s.torso_limit}[name]
        lower = -upper.copy()
        lower[[1, 3]] = -math.inf   # h2, h3: soft rows of their own
        return lower, upper

    def reset(self):
        """Forget the run: counters, warm start, step timing."""
        self.max_slack = {"clearance": 0.0, "knees": 0.0, "bounds": 0.0}
        self.updates_with_slack = 0
        self.updates = 0            # solves attempted
        self.fallbacks = 0
        self.statuses: Counter = Counter()
        self.solve_times: list[float] = []
        self.errors_deg: list[float] = []
        self._stance = None
        self._step_start = 0.0
        self._next_solve = -math.inf
        self._held = None           # torques in the actual leg labels
        self._dev = None            # previous solution minus its feedforward (leg-1 labels)
        self.last: NmpcUpdate | None = None

    # ------------------------------------------------------------------ interface
    def torques(self, state: State) -> np.ndarray:
        return self.update(state).tau

    def update(self, state: State) -> NmpcUpdate:
        """Torques for ``state``: a new solve at each sample and right after each
        heelstrike, else the held torques."""
        q, dq = np.asarray(state.q, float), np.asarray(state.dq, float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
            raise ControllerError(f"NMPC: non-finite state reached the controller: {q!r}")
        s = self.settings
        new_step = state.stance != self._stance
        if new_step:
            self._stance, self._step_start = state.stance, float(state.t)
            self._next_solve = -math.inf
            self._dev = None
        if not new_step and self._held is not None and state.t < self._next_solve - 1e-9:
            return NmpcUpdate(self._held, False, "held")
        self._next_solve = float(state.t) + s.sample_time
        out = self._solve(state, q, dq)
        self._held = out.tau
        self.last = out
        return out

    def summary(self) -> dict:
        """Counters, solve times (s), the worst tracking error (deg) and the settings."""
        times = np.array(self.solve_times) if self.solve_times else np.full(1, math.nan)
        return {"updates": self.updates, "fallbacks": self.fallbacks,
                "statuses": dict(self.statuses),
                "solve_time_median_s": float(np.median(times)),
                "solve_time_p99_s": float(np.percentile(times, 99)),
                "solve_time_max_s": float(np.max(times)),
                "sample_time_s": self.settings.sample_time,
                "max_tracking_error_deg": float(max(self.errors_deg, default=math.nan)),
                "max_constraint_slack": dict(self.max_slack),
                "updates_with_slack": self.updates_with_slack,
                "settings": {k: list(v) if isinstance(v, tuple) else v
                             for k, v in asdict(self.settings).items()}}

    # ------------------------------------------------------------------ internals
    def _reference(self, tau0) -> _Stages:
        """References and weights of the prediction stages from reference time
        ``tau0`` (s); a stage past the reference's T keeps its torque term only."""
        s, T = self.settings, self.ref.period
        xs, us, wx, wu = [], [], self._wx.copy(), self._wu.copy()
        nx = self._nx
        href, wh, hmin = np.zeros(s.horizon), np.zeros(s.horizon), np.full(s.horizon, -np.inf)
        height = self.model.fast[("events_z", 1)]
        for i in range(s.horizon):
            tx, tu = tau0 + (i + 1) * s.sample_time, tau0 + i * s.sample_time
            xs.append(self.ref.interp(tx)[0])
            us.append(self.ref.interp(tu)[1])
            if tx > T + 1e-9:  # past the planned heelstrike: torque term only
                wx[nx * i:nx * (i + 1)] = 0.0
                continue
            href[i] = float(height(xs[i])[0])
            wh[i] = math.sqrt(s.q_height * s.q_stage[i])
            if href[i] > s.clearance_active:
                # the plan's own floor (TOPT's eq. 21, metrics.clearance's rule)
                hmin[i] = s.clearance_scale * self.ref.settings.clearance * \
                    math.sin(math.pi * min(tx, T) / T)
        return _Stages(np.concatenate(xs), np.concatenate(us), wx, wu, href, wh, hmin)

    def _solve(self, state, q, dq) -> NmpcUpdate:
        s = self.settings
        start = time.perf_counter()
        z = self.model.reduced_from_state(q, dq)
        swap = state.stance == 2
        if swap:
            z = self.W @ z
        tau0 = self._phase_of(float(state.t), z)
        z_ref_now, u_ff = self.ref.interp(tau0)
        ang_err = float(np.degrees(np.max(np.abs(angles(z) - angles(z_ref_now)))))
        rate_err = float(np.degrees(np.max(np.abs(rates(z) - rates(z_ref_now)))))
        self.errors_deg.append(ang_err)
        stages = self._reference(tau0)
        uref = stages.uref
        m = s.control_horizon
        U = uref[:4 * m].copy()
        if self._dev is not None:  # shift the previous deviation by one sample
            dev = np.concatenate([self._dev[4:], self._dev[-4:]])[:4 * m]
            U = U + dev
        lim = s.torque_limit
        U = np.clip(U, -lim, lim)
        status, iterations, cost, slack = "", 0, math.nan, None
        try:
            U, status, iterations, cost, slack = self._gauss_newton(z, U, stages)
        except (RuntimeError, FloatingPointError) as err:
            status = f"fallback:{type(err).__name__}"
        self.updates += 1
        fallback = status.startswith("fallback") or not np.all(np.isfinite(U))
        if fallback:
            if not status.startswith("fallback"):
                status = "fallback:nonfinite"
            self.fallbacks += 1
            tau = np.clip(np.nan_to_num(u_ff), -lim, lim)
            self._dev = None
        else:
            tau = U[:4]
            self._dev = U - uref[:4 * m]
            taken = slack or {}
            for key, value in taken.items():
                self.max_slack[key] = max(self.max_slack[key], value)
            self.updates_with_slack += max(taken.values(), default=0.0) > 0
        self.statuses[status.split(":")[0]] += 1
        if swap:
            tau = relabel.motors(tau)
        tau = np.asarray(tau, float).copy()
        elapsed = time.perf_counter() - start
        self.solve_times.append(elapsed)
        return NmpcUpdate(tau, True, status, elapsed, iterations, cost, ang_err, rate_err,
                          fallback, slack)

    def _phase_of(self, t, z) -> float:
        """Reference time (s) the state stands at: time since the heelstrike, or where
        the reference's hip x equals the state's (phase "hip", clamped to [0, T])."""
        if self.settings.phase == "time":
            return t - self._step_start
        hip_x = float(self.model.fast[("reconstruct", 1)](z)[0][0])
        return float(np.interp(hip_x, self._phase_x, self._phase_t))

    def _gauss_newton(self, z, U, st: _Stages):
        """The SQP on this update's problem: (U, status, iterations, merit)."""
        s, prob = self.settings, self.problem
        args = (st.xref, st.uref, st.wx, st.wu)

        p = prob.p

        def residual(r, g):
            return np.concatenate([np.atleast_1d(r), st.wh * (np.atleast_1d(g)[:p] - st.href)])

        def linearise(U):
            r, Jr, g, Jg = prob.eval(z, U, *args)
            g, Jg = np.atleast_1d(g), np.atleast_2d(Jg)
            return residual(r, g), np.vstack([Jr, st.wh[:, None] * Jg[:p]]), g, Jg

        def evaluate(U):
            r, g = prob.merit(z, U, *args)
            g = np.atleast_1d(g)
            return residual(r, g), g

        lim = np.full(prob.nu, s.torque_limit)
        lo = np.concatenate([st.hmin, np.full(2 * p, s.knee_min), np.tile(self._lower, p),
                             np.tile(-self._upper, p)])
        rho = np.concatenate([np.full(p, s.clearance_penalty),
                              np.full(2 * p, s.bound_penalty)])
        # A hard bound far from the predicted state at the warm start (more than
        # BOUND_WINDOW) is left out of this update's QPs; every bound is checked on
        # the result (below).
        g0 = np.atleast_1d(evaluate(U)[1])
        window = np.concatenate([np.full(3 * p, np.inf), np.tile(self._window, 2 * p)])
        lo_qp = np.where(g0 - lo < window, lo, -np.inf)
        out = self.sqp.solve(U, linearise, evaluate, -lim, lim, lo_qp, rho,
                             s.max_iterations, s.step_tolerance)
        status = f"fallback:{out.status}" if out.failed else out.status
        slack = None
        if not out.failed:
            g = np.atleast_1d(evaluate(out.x)[1])
            excess = np.where(np.isfinite(lo), np.maximum(0.0, lo - g), 0.0)
            slack = {"clearance": float(excess[:p].max()),
                     "knees": float(excess[p:3 * p].max()),
                     "bounds": float(excess[3 * p:].max())}
        return out.x, status, out.iterations, out.merit, slack
