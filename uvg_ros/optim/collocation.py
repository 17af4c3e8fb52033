"""Trapezoidal direct collocation of one walking step, shared by passive-gait design
and TOPT (paper §III.A).

One step is single stance on leg 1 over ``[0, T]`` with ``N`` equal intervals; the
decision variables are the minimal states ``Z`` (2 n_a x N+1: joint angles and rates),
optionally the motor torques ``U`` (4 x N+1) and the step time ``T``. The dynamics are
the model's own ``rhs[1]`` (eq. 15), so the optimiser and the simulator integrate the
same expressions. The step closes with the heelstrike map of leg 2 and the leg swap W
(eqs. 17-19): ``Z[:, 0] = W z(T)+``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from uvg_ros.model import relabel
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import JOINTS, KNEES

#: Components of ``BipedModel.events[leg](q)`` used by the constraints: swing foot height
#: (m), swing foot ahead of the stance foot (m), stance normal angle beta (rad).
SWING_HEIGHT, SWING_AHEAD, BETA = 0, 1, 4


def cap_matrix(model: BipedModel) -> np.ndarray:
    """E (n x 2): rigid-cap reaction torques (KNEES order) -> generalised forces."""
    E = np.zeros((model.n, len(KNEES)))
    for col, k in enumerate(KNEES):
        E[k, col] = 1.0
    return E


def partial_lock_impact(model: BipedModel, knees: tuple) -> ca.Function:
    """(q, dq_minus) -> (dq_plus, impulse): the heelstrike of leg 2 (eq. 18) with the
    given knees locked as rigid stops (impulse: the two foot rows, then one per knee),
    the system ``model.heelstrike`` solves for that set of locks."""
    n = model.n
    q, dq = ca.SX.sym("q", n), ca.SX.sym("dq", n)
    M, J = model.M(q), model.J[2](q)
    locks = ca.SX.zeros(n, len(knees))
    for col, k in enumerate(knees):
        locks[k, col] = 1
    A = ca.horzcat(J, locks)
    m = A.shape[1]
    kkt = ca.blockcat([[M, -A], [A.T, ca.SX.zeros(m, m)]])
    sol = ca.solve(kkt, ca.vertcat(ca.mtimes(M, dq), ca.SX.zeros(m)))
    return ca.Function("impact_partial", [q, dq], [sol[:n], sol[n:]])


class StepTranscription:
    """Builds the collocation variables and constraints of one step inside ``opti``.

    Attributes after construction: ``Z``, ``U`` (or None), ``T``, ``q``/``dq`` (lists of
    full coordinates per node, symbolic), ``events`` (per-node [swing height, swing
    ahead, hip height, stance knee, beta]), ``z_plus`` (post-impact relabelled state),
    ``impulse`` and the helpers ``speed`` and ``hip_advance``; ``periodic`` False leaves
    out the closure ``Z[:, 0] = z_plus`` (a transient step's boundaries are its own);
    ``angle(i)`` and ``rate(i)`` are the rows of Z holding coordinate q[i]
    (``model.names``) and its rate.
    """

    def __init__(self, model: BipedModel, slope: float, N: int, opti: ca.Opti,
                 actuated: bool, lock_knees_at_impact: bool, rigid_caps: bool = False,
                 release_trailing: bool = False, periodic: bool = True):
        self.model, self.N, self.opti = model, N, opti
        #: (2, N+1) bool cap schedule and the rows of opti.g per constraint group, set
        #: by problem.build
        self.locks: np.ndarray = np.zeros((len(KNEES), N + 1), bool)
        self.groups: dict[str, tuple[int, int]] = {}
        #: NLP parameters for the speed (m/s) and the step period's bounds (s), set by
        #: problem.build's constraints (problem.set_values changes them)
        self.speed_value: ca.MX | None = None
        self.period_value: ca.MX | None = None
        #: the objective's parts, set by problem.objective: the effort (N^2 m^2 s) and,
        #: for the cot objective, the absolute motor work (J), the motors' power at its
        #: samples (4, K) W and its slacks p+, p- (problem.cot_cost)
        self.effort: ca.MX | None = None
        self.work: ca.MX | None = None
        self.power: ca.MX | None = None
        self.power_plus: ca.MX | None = None
        self.power_minus: ca.MX | None = None
        #: IPOPT's iteration callback (optim.stop), kept alive with the problem
        self.stop_callback: ca.Callback | None = None
        na = model.n_angles
        self.Z = opti.variable(2 * na, N + 1)
        self.T = opti.variable()
        self.U = opti.variable(4, N + 1) if actuated else None
        # Rigid kneecaps: the caps' reaction torques (N m, flexion positive, one row per
        # knee of KNEES) are decision variables; the problem makes them a contact.
        self.L = opti.variable(len(KNEES), N + 1) if rigid_caps else None
        B = ca.DM(model.actuation)
        h = self.T / N
        self.h = h
        U, L = self.U, self.L
        self.u = []
        for k in range(N + 1):
            force = B @ U[:, k] if U is not None else ca.DM.zeros(model.n)
            if L is not None:
                force = force + ca.DM(cap_matrix(model)) @ L[:, k]
            self.u.append(force)
        f = [model.rhs[1](self.Z[:, k], self.u[k], slope) for k in range(N + 1)]
        for k in range(N):
            opti.subject_to(self.Z[:, k + 1] - self.Z[:, k] - h / 2 * (f[k] + f[k + 1]) == 0)
        self.f = f
        self.q, self.dq, self.events = [], [], []
        for k in range(N + 1):
            q, dq = model.reconstruct[1](self.Z[:, k])
            self.q.append(q)
            self.dq.append(dq)
            self.events.append(model.events[1](q))
        impact = model.impact_locked[2] if lock_knees_at_impact else model.impact[2]
        dq_plus, self.impulse = impact(self.q[N], self.dq[N])
        # The impact with both knees locked gives the lock impulses the simulator tests
        # first (model.heelstrike); with release_trailing the trailing (stance) knee's
        # lock would pull, so it is released: the impact locks the landing knee only.
        self.release_trailing = bool(lock_knees_at_impact and release_trailing)
        if self.release_trailing:
            dq_plus, self.impulse_released = partial_lock_impact(model, (KNEES[1],))(
                self.q[N], self.dq[N])
        z_plus = ca.vertcat(self.q[N][2:], dq_plus[2:])
        self.z_plus = ca.DM(relabel.minimal(na)) @ z_plus
        if periodic:  # a transient step (optim.transient) sets its own boundaries
            opti.subject_to(self.Z[:, 0] == self.z_plus)
        self.hip_advance = self.q[N][0] - self.q[0][0]
        self.speed = self.hip_advance / self.T

    def sample(self, k: int, j: int, per_interval: int):
        """(z, u) at point j of ``per_interval`` equal steps into interval k: the
        trapezoid method's own interpolant (``ToptSolution.interp``): z quadratic (its
        rate the linear interpolant of the nodes' rhs), motor torques linear."""
        if j == 0:
            return self.Z[:, k], self.U[:, k] if self.U is not None else None
        frac = j / per_interval
        s = frac * self.h
        f0, f1 = self.f[k], self.f[k + 1]
        z = self.Z[:, k] + f0 * s + (f1 - f0) * (frac * s / 2)
        u = None if self.U is None else self.U[:, k] + (self.U[:, k + 1] - self.U[:, k]) * frac
        return z, u

    def samples(self, per_interval: int):
        """[(phase in [0, 1], z, u)] at ``per_interval`` points per interval, the nodes
        included (N per_interval + 1 points, equally spaced in time)."""
        out = [((k + j / per_interval) / self.N, *self.sample(k, j, per_interval))
               for k in range(self.N) for j in range(per_interval)]
        return out + [(1.0, self.Z[:, self.N], None if self.U is None else self.U[:, self.N])]

    def angle(self, i):
        """Row of Z (1 x N+1): the angle of full coordinate q[i] at every node."""
        return self.Z[i - JOINTS.start, :]

    def rate(self, i):
        """Row of Z (1 x N+1): the rate of full coordinate q[i] at every node."""
        return self.Z[self.model.n_angles + i - JOINTS.start, :]

    def swing_height(self, k):
        """Height (m) of the swing foot's lowest point at node k."""
        return self.events[k][SWING_HEIGHT]

    def swing_ahead(self, k):
        """Distance (m) of the swing foot ahead of the stance foot at node k."""
        return self.events[k][SWING_AHEAD]

    def stance_beta(self, k):
        """Stance foot's normal angle beta (rad) at node k (``foot.beta_range`` bounds it)."""
        return self.events[k][BETA]

    def grf(self, k, slope):
        return self.model.grf[1](self.Z[:, k], self.u[k], slope)

    def liftoff_speed(self):
        """Normal velocity (m/s) of the trailing foot's lowest point at the step start."""
        jac = self.model.swing_foot_jacobian[1](self.q[0])
        return (jac @ self.dq[0])[1]

    def landing_speed(self):
        """Vertical velocity (m/s) of the swing foot's lowest point at T, before the
        impact."""
        jac = self.model.swing_foot_jacobian[1](self.q[self.N])
        return (jac @ self.dq[self.N])[1]

    def initial_guess(self, times, states, controls=None, period=None, caps=None):
        """Seed Z (and U, L, T) by linear interpolation of a sampled trajectory."""
        times = np.asarray(times, float)
        period = float(period if period is not None else times[-1] - times[0])
        grid = times[0] + np.linspace(0.0, period, self.N + 1)
        states = np.asarray(states, float)
        self.opti.set_initial(self.Z, np.vstack([np.interp(grid, times, row)
                                                 for row in states]))
        self.opti.set_initial(self.T, period)
        if controls is not None and self.U is not None:
            controls = np.asarray(controls, float)
            self.opti.set_initial(self.U, np.vstack([np.interp(grid, times, row)
                                                     for row in controls]))
        if caps is not None and self.L is not None:
            caps = np.asarray(caps, float)
            self.opti.set_initial(self.L, np.vstack([np.interp(grid, times, row)
                                                     for row in caps]))
