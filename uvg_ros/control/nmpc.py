"""Nonlinear MPC tracking a TOPT step (paper §III.B, eq. 24).

At every sample (``Ts``, default 25 ms) the controller solves::

    min_{u_k, u_k+1}  sum_{i=1..p} |x_i - x_ref(tau + i Ts)|^2_{Q_i}
                                 + |u_{i-1} - u_ref(tau + (i-1) Ts)|^2_{R_i}
                                 + rho * sum_i max(0, h_min,i - y_swing(x_i))
    s.t.  x_{i+1} = f_d(x_i, u_i)  (RK4, ``substeps`` per Ts, on the model's rhs[1]:
                                    eq. 15 with the rolling constraint s(x) = 0 built
                                    into the minimal coordinates),
          u_i = u_{m-1} for i >= m (control horizon m = 2 of prediction horizon p = 3),
          |u| <= torque_limit,  swing-foot clearance h (eq. 21) as an exact L1 penalty,

with ``tau`` the time since the last heelstrike (the reference is re-indexed at every
heelstrike: stance on leg 2 is relabelled by W to the reference's leg-1 stance, and the
torques back). Choices the paper leaves open: R weighs the deviation from the
reference feedforward torque, not the torque itself (so a perfect model tracks the
reference exactly); a stage past the reference's step time T keeps only its torque
term, with u_ref(T) (a late heelstrike is not fought: the actual one re-indexes);
Q_i, R_i are diagonal, per state (``q_state``) and per stage (``q_stage``,
``r_stage``).

Solver: Gauss-Newton SQP (the cost is a sum of squares), each QP by a casadi conic
plugin (DAQP by default: dense, small, no start-up banner), warm started from the
previous solution shifted by one sample, up to ``max_iterations`` iterations with a
backtracking line search on the merit function. The prediction and its residuals are
one CasADi function compiled to C like the simulator's (``codegen.compile_functions``);
the Gauss-Newton Jacobians are forward differences of a batched call of it.

Fallback (documented policy): if an update fails (QP failure, non-finite values), the
controller applies the reference feedforward torque ``u_ref(tau)`` clipped to the
torque limit, counts it in ``fallbacks`` and reports the status; it never returns
non-finite torques. Between samples the last torques are held (zero-order hold over
Ts), so a simulator or node may call ``torques`` at a faster period (``call_period``).
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import asdict, dataclass

import casadi as ca
import numpy as np

from uvg_ros.errors import ControllerError, UvgError
from uvg_ros.model import relabel
from uvg_ros.model.codegen import compile_functions
from uvg_ros.model.equations import BipedModel
from uvg_ros.optim.topt import ToptSolution, check_model
from uvg_ros.settings import setting

#: Quiet options per QP plugin (qpOASES prints a banner on construction regardless).
QP_OPTIONS = {"qrqp": {"print_iter": False, "print_header": False, "print_info": False},
              "qpoases": {"printLevel": "none"},
              "osqp": {"osqp": {"verbose": False}},
              "daqp": {}, "hpipm": {}}


#: How the reference is indexed within a step (see the module docstring).
PHASES = ("time", "hip")


@dataclass(frozen=True)
class NmpcSettings:
    """Eq. 24 settings. Weights: angles per rad^2, rates per (rad/s)^2, torques per
    (N m)^2; ``clearance_penalty`` per m of clearance violation."""

    horizon: int = setting(3, "prediction horizon p (samples)", range=(1, 50))
    control_horizon: int = setting(2, "control horizon m (samples, <= horizon)",
                                   range=(1, 50))
    sample_time: float = setting(0.025, "NMPC sampling time Ts (s); torques are held in "
                                 "between", range=(1e-3, 1.0))
    substeps: int = setting(5, "RK4 steps per Ts in the prediction model", range=(1, 100))
    q_angle: float = setting(1000.0, "state weight Q on angles (1/rad^2)", range=(0.0, 1e9))
    q_rate: float = setting(0.3, "state weight Q on rates (s^2/rad^2)", range=(0.0, 1e9))
    r: float = setting(0.005, "input weight R on the deviation from the reference torque "
                       "(1/(N m)^2)", range=(0.0, 1e9))
    # The stance femur (whose rotation about the foot no motor drives) is weighed
    # lightly, the stance knee heavily (docs/topt_nmpc.md has the tuning).
    q_state: tuple = setting((0.2, 4.0, 1.0, 0.5, 1.0, 0.2, 4.0, 1.0, 0.5, 1.0),
                             "per-state multipliers of Q [th1f, th1k, th2f, th2k, th_c, "
                             "then rates], stance leg = leg 1", range=(0.0, 1e9),
                             lengths=(10,))
    q_stage: tuple = setting((1.0, 1.0, 3.0), "Q_i multiplier per prediction stage "
                             "(horizon entries)", range=(0.0, 1e9))
    r_stage: tuple = setting((1.0, 1.0, 1.0), "R_i multiplier per prediction stage "
                             "(horizon entries)", range=(0.0, 1e9))
    torque_limit: float = setting(50.0, "bound on each motor torque in the NMPC (N m)",
                                  range=(0.0, 1e6))
    q_height: float = setting(1e5, "weight on the swing-foot height error (1/m^2)",
                              range=(0.0, 1e12))
    clearance_penalty: float = setting(1e4, "L1 penalty on swing-foot clearance violation "
                                       "(1/m)", range=(0.0, 1e12))
    clearance_active: float = setting(0.005, "clearance constraint applies where the "
                                      "reference foot is higher than this (m)",
                                      range=(0.0, 1.0))
    max_iterations: int = setting(4, "Gauss-Newton SQP iterations per update",
                                  range=(1, 100))
    step_tolerance: float = setting(1e-3, "SQP converged when the torque step is below "
                                    "this (N m)", range=(0.0, 1e3))
    qp_solver: str = setting("daqp", "casadi QP plugin of the SQP",
                             choices=("daqp", "qrqp", "qpoases", "osqp"))
    phase: str = setting("time", "reference index within a step: time since the "
                         "heelstrike, or the hip's advance", choices=PHASES)
    # How often the simulator asks (s; torques held between): the simulator's control
    # period, set by whoever wires the two together, not a tuning knob.
    call_period: float = 0.001

    def check(self):
        p, m = self.horizon, self.control_horizon
        if not (1 <= m <= p):
            raise UvgError(f"NMPC: need 1 <= control_horizon <= horizon (got m={m}, p={p})")
        if len(self.q_stage) != p or len(self.r_stage) != p:
            raise UvgError(f"NMPC: q_stage and r_stage need {p} entries (one per stage)")
        if self.sample_time <= 0 or self.substeps < 1 or self.call_period <= 0:
            raise UvgError("NMPC: sample_time, substeps and call_period must be positive")
        if self.phase not in PHASES:
            raise UvgError(f"NMPC: phase must be one of {', '.join(PHASES)} "
                           f"(got {self.phase!r})")
        if self.call_period > self.sample_time + 1e-12:
            raise UvgError("NMPC: call_period must not exceed sample_time")
        if len(self.q_state) != 10:
            raise UvgError("NMPC: q_state needs 10 entries (angles, then rates)")
        weights = (*self.q_stage, *self.r_stage, *self.q_state, self.q_angle, self.q_rate,
                   self.r)
        if min(weights) < 0:
            raise UvgError("NMPC: weights must be >= 0")
        return self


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


class NmpcProblem:
    """The compiled prediction and the QP of one Gauss-Newton iteration."""

    def __init__(self, model: BipedModel, settings: NmpcSettings, slope: float = 0.0):
        s = settings
        p, m, nx = s.horizon, s.control_horizon, 2 * model.n_angles
        self.p, self.m, self.nx = p, m, nx
        x0 = ca.MX.sym("x0", nx)
        U = ca.MX.sym("U", 4 * m)
        xref, uref = ca.MX.sym("xref", nx * p), ca.MX.sym("uref", 4 * p)
        wx, wu = ca.MX.sym("wx", nx * p), ca.MX.sym("wu", 4 * p)
        B = ca.DM(model.actuation)
        h = s.sample_time / s.substeps
        rhs = model.rhs[1]

        def f(x, u):
            return rhs(x, B @ u, slope)

        x, res_x, res_u, heights = x0, [], [], []
        for i in range(p):
            u = U[4 * min(i, m - 1):4 * min(i, m - 1) + 4]
            res_u.append(wu[4 * i:4 * i + 4] * (u - uref[4 * i:4 * i + 4]))
            for _ in range(s.substeps):
                k1 = f(x, u)
                k2 = f(x + h / 2 * k1, u)
                k3 = f(x + h / 2 * k2, u)
                k4 = f(x + h * k3, u)
                x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            res_x.append(wx[nx * i:nx * (i + 1)] * (x - xref[nx * i:nx * (i + 1)]))
            heights.append(model.events_z[1](x)[0])
        r = ca.vertcat(*res_x, *res_u)
        g = ca.vertcat(*heights)
        names = ["x0", "U", "xref", "uref", "wx", "wu"]
        predict = ca.Function("nmpc_predict", [x0, U, xref, uref, wx, wu], [r, g], names,
                              ["r", "g"])
        nu = 4 * m
        self.nu = nu
        # The Jacobians come from forward differences of one batched call (nu + 1
        # rollouts): exact AD of the unrolled RK4 generates ~5 MB of C that takes minutes
        # to compile, and is slower to evaluate (4 ms against ~1 ms here).
        fns = compile_functions({"predict": predict, "batch": predict.map(nu + 1)}, "nmpc")
        self.merit, self._batch = fns["predict"], fns["batch"]
        H = ca.Sparsity.dense(nu + p, nu + p)
        A = ca.Sparsity.dense(p, nu + p)
        self.qp = ca.conic("nmpc_qp", s.qp_solver, {"h": H, "a": A},
                           dict(QP_OPTIONS.get(s.qp_solver, {}), error_on_fail=False))

    #: Forward-difference step on the torques (N m).
    FD_STEP = 1e-6

    def eval(self, z, U, xref, uref, wx, wu):
        """(r, Jr, g, Jg): stage residuals (sqrt-weighted), predicted swing heights (m)
        and their Jacobians with respect to U (forward differences)."""
        n = self.nu + 1
        Us = np.tile(np.asarray(U, float)[:, None], (1, n))
        Us[:, 1:] += self.FD_STEP * np.eye(self.nu)

        def cols(v):
            return np.tile(np.asarray(v, float)[:, None], (1, n))

        R, G = self._batch(cols(z), Us, cols(xref), cols(uref), cols(wx), cols(wu))
        R, G = np.asarray(R).reshape(-1, n), np.asarray(G).reshape(-1, n)
        r, g = R[:, 0], G[:, 0]
        return (r, (R[:, 1:] - r[:, None]) / self.FD_STEP, g,
                (G[:, 1:] - g[:, None]) / self.FD_STEP)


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


class NmpcController:
    """NMPC tracking ``reference`` (a ToptSolution for ``model``'s parameters): the
    simulator's controller interface (``period``, ``torques(state)``) plus ``update``
    (the same, with diagnostics) and counters."""

    name = "nmpc"

    def __init__(self, model: BipedModel, reference: ToptSolution,
                 settings: NmpcSettings | None = None, problem: NmpcProblem | None = None):
        check_model(reference.params, model.params, "the NMPC reference trajectory")
        self.model, self.ref = model, reference
        self.settings = s = (settings or NmpcSettings()).check()
        self.period = s.call_period
        self.problem = problem or NmpcProblem(model, s, reference.settings.slope)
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

    def reset(self):
        """Forget the run: counters, warm start, step timing."""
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
    def torques(self, state) -> np.ndarray:
        return self.update(state).tau

    def update(self, state) -> NmpcUpdate:
        """Torques for ``state`` (library State): a new solve at each sample and right
        after each heelstrike, else the held torques."""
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
        times = np.array(self.solve_times) if self.solve_times else np.full(1, math.nan)
        return {"updates": self.updates, "fallbacks": self.fallbacks,
                "statuses": dict(self.statuses),
                "solve_time_median_s": float(np.median(times)),
                "solve_time_p99_s": float(np.percentile(times, 99)),
                "solve_time_max_s": float(np.max(times)),
                "sample_time_s": self.settings.sample_time,
                "max_tracking_error_deg": float(max(self.errors_deg, default=math.nan)),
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
                hmin[i] = 0.0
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
        ang_err = float(np.degrees(np.max(np.abs(z[:5] - z_ref_now[:5]))))
        rate_err = float(np.degrees(np.max(np.abs(z[5:] - z_ref_now[5:]))))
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
        status, iterations, cost = "", 0, math.nan
        try:
            U, status, iterations, cost = self._gauss_newton(z, U, stages)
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
        self.statuses[status.split(":")[0]] += 1
        if swap:
            tau = tau[relabel.MOTOR_SWAP]
        tau = np.asarray(tau, float).copy()
        elapsed = time.perf_counter() - start
        self.solve_times.append(elapsed)
        return NmpcUpdate(tau, True, status, elapsed, iterations, cost, ang_err, rate_err,
                          fallback)

    def _phase_of(self, t, z) -> float:
        """Reference time (s) the state stands at: time since the heelstrike, or where
        the reference's hip x equals the state's (phase "hip", clamped to [0, T])."""
        if self.settings.phase == "time":
            return t - self._step_start
        hip_x = float(self.model.fast[("reconstruct", 1)](z)[0][0])
        return float(np.interp(hip_x, self._phase_x, self._phase_t))

    def _gauss_newton(self, z, U, st: _Stages):
        s, prob = self.settings, self.problem
        nu, p = prob.nu, prob.p
        lim, rho = s.torque_limit, s.clearance_penalty
        active = np.isfinite(st.hmin)
        args = (st.xref, st.uref, st.wx, st.wu)

        def residual(r, g):
            return np.concatenate([np.atleast_1d(r), st.wh * (np.atleast_1d(g) - st.href)])

        def merit(res, g):
            viol = np.maximum(0.0, st.hmin[active] - g[active]).sum() if active.any() else 0.0
            return float(res @ res) + rho * float(viol)

        r, Jr, g, Jg = prob.eval(z, U, *args)
        g = np.atleast_1d(g)
        res = residual(r, g)
        phi = merit(res, g)
        status, it = "max_iterations", 0
        for it in range(1, s.max_iterations + 1):
            Jg = np.atleast_2d(Jg)
            J = np.vstack([Jr, st.wh[:, None] * Jg])
            if not (np.all(np.isfinite(res)) and np.all(np.isfinite(J))):
                return U, "fallback:nonfinite", it, math.nan
            H = np.zeros((nu + p, nu + p))
            H[:nu, :nu] = 2 * J.T @ J + 1e-8 * np.eye(nu)
            H[nu:, nu:] = 1e-8 * np.eye(p)
            grad = np.concatenate([2 * J.T @ res, np.where(active, rho, 0.0)])
            A = np.hstack([Jg, np.eye(p)])
            lba = np.where(active, st.hmin - g, -np.inf)
            lbx = np.concatenate([-lim - U, np.zeros(p)])
            ubx = np.concatenate([lim - U, np.where(active, np.inf, 0.0)])
            sol = prob.qp(h=H, g=grad, a=A, lba=lba, uba=np.full(p, np.inf), lbx=lbx,
                          ubx=ubx)
            if not prob.qp.stats()["success"]:
                return U, f"fallback:qp_{prob.qp.stats().get('return_status', 'failed')}", \
                    it, math.nan
            d = np.asarray(sol["x"]).ravel()[:nu]
            alpha = 1.0
            while True:
                r_new, g_new = prob.merit(z, U + alpha * d, *args)
                g_new = np.atleast_1d(g_new)
                phi_new = merit(residual(r_new, g_new), g_new)
                if phi_new <= phi or alpha < 0.1:
                    break
                alpha *= 0.5
            if not phi_new <= phi:
                status = "converged"  # no descent along the GN direction: stationary
                break
            U = U + alpha * d
            phi = phi_new
            if alpha * np.max(np.abs(d)) < s.step_tolerance:
                status = "converged"
                break
            r, Jr, g, Jg = prob.eval(z, U, *args)
            g = np.atleast_1d(g)
            res = residual(r, g)
        return U, status, it, phi


def settings_from(values: dict) -> NmpcSettings:
    """NmpcSettings from a mapping of its field names (e.g. node parameters); other
    keys are ignored, sequences become tuples."""
    known = NmpcSettings.__dataclass_fields__
    given = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()
             if k in known}
    return NmpcSettings(**given).check()


def walk_nmpc(params, trajectory, steps: int, initial=None,
              settings: NmpcSettings | None = None, config=None):
    """TOPT + NMPC on level ground in the library simulator: ``steps`` steps tracking
    the trajectory file ``trajectory`` (refused if solved for other parameters), from
    the reference's start state unless ``initial`` (q, dq, stance). Returns a
    ``walk.WalkReport`` (COT over all whole steps; the run starts on the reference)
    whose ``extra`` holds the NMPC summary and the reference's figures."""
    from uvg_ros.gait.walk import report
    from uvg_ros.optim.topt import initial_full_state, load
    from uvg_ros.sim.simulator import SimConfig, Simulator

    if not trajectory:
        raise UvgError("--controller nmpc needs --trajectory PATH (a file from uvg-ros topt)")
    model = BipedModel(params)
    ref = load(trajectory, params)
    controller = NmpcController(model, ref, settings)
    q0, dq0, stance = initial if initial is not None else initial_full_state(model, ref)
    sim = Simulator(model, ref.settings.slope, controller, config or SimConfig())
    traj = sim.run(q0, dq0, stance, steps)
    rep = report(model, traj, None, None, settle_steps=0)
    rep.extra = {"nmpc": controller.summary(),
                 "tracking": tracking_errors(model, ref, traj),
                 "reference": {"file": str(trajectory), "speed_mps": ref.speed,
                               "step_period_s": ref.period, "cost": ref.cost,
                               "cot_open_loop": ref.cot_open_loop, "N": ref.N}}
    return rep


def tracking_errors(model: BipedModel, ref: ToptSolution, traj) -> dict:
    """State tracking error of a run against the reference, re-indexed at each
    heelstrike (time since it): max |angle error| (deg) and |rate error| (deg/s) over
    the run, per step, and the RMS angle error (deg)."""
    W = relabel.minimal(model.n_angles)
    starts = [traj.t[0] if len(traj.t) else 0.0] + [e.time for e in traj.steps]
    per_step, sq, count, worst_rate = [], 0.0, 0, 0.0
    for k, t0 in enumerate(starts):
        t1 = starts[k + 1] if k + 1 < len(starts) else math.inf
        mask = (traj.t >= t0) & (traj.t < t1)
        if k > 0:  # the event sample at t0 is post-impact, of the new stance
            mask &= traj.stance == traj.steps[k - 1].new_stance
        if not mask.any():
            continue
        z = np.hstack([traj.q[mask, 2:], traj.dq[mask, 2:]])
        flip = traj.stance[mask] == 2
        z[flip] = z[flip] @ W.T
        zr = np.array([ref.interp(t - t0)[0] for t in traj.t[mask]])
        err = np.degrees(np.abs(z - zr))
        per_step.append(float(err[:, :5].max()))
        worst_rate = max(worst_rate, float(err[:, 5:].max()))
        sq += float((err[:, :5] ** 2).sum())
        count += err[:, :5].size
    return {"max_angle_error_deg": max(per_step, default=math.nan),
            "max_rate_error_deg_s": worst_rate if per_step else math.nan,
            "rms_angle_error_deg": math.sqrt(sq / count) if count else math.nan,
            "per_step_max_angle_error_deg": per_step}
