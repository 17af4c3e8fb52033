"""The NMPC's prediction (eq. 24): RK4 on the model's single-stance flow, weighted
stage residuals and predicted swing-foot heights, compiled to C.

For the minimal state x = z (stance leg 1), torques U of the control horizon m and the
stage references and square-root weights of the prediction horizon p::

    x_{i+1} = f_d(x_i, u_i)   (``substeps`` RK4 steps per Ts on ``model.rhs[1]``:
                               eq. 15 with the rolling constraint built into z)
    u_i = U_min(i, m-1)
    r = [wx_i * (x_{i+1} - xref_i)]_i ++ [wu_i * (u_i - uref_i)]_i
        ++ [sqrt(w_e Ts / 2) (P_j^2 + delta^2)^(1/4)]   (economic_weight w_e > 0 only)

P_j: each motor's power u_i * omega at both ends of stage i (omega the motor's joint
rate, as ``metrics.cot`` multiplies it), so that the squared residuals add up to w_e
times the trapezoid of eq. 25's absolute power sqrt(P^2 + delta^2) over the horizon.
    g = [swing foot height after stage i (m)]_i ++ [knee angles after stage i]_i
        ++ [x_{i+1}]_i ++ [-x_{i+1}]_i

Eq. 24's path constraints: h1 (clearance, the heights) and h2, h3 (the knees), soft;
the bounds c on the predicted states (lower bounds on x, upper ones as -x >= -ub),
hard (``control.sqp``).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from uvg_ros.control.nmpc.settings import NmpcSettings
from uvg_ros.model.codegen import compile_functions
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import JOINTS, KNEES


def rk4_step(f, x, u, h):
    """One classical Runge-Kutta step of x' = f(x, u) over h (s), u held."""
    k1 = f(x, u)
    k2 = f(x + h / 2 * k1, u)
    k3 = f(x + h / 2 * k2, u)
    k4 = f(x + h * k3, u)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


class NmpcProblem:
    """The compiled prediction for ``model`` on ``slope`` (rad): ``merit(x0, U, xref,
    uref, wx, wu) -> (r, g)`` and ``eval`` (the same with Jacobians in U)."""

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

        motor_rates = ca.DM(model.actuation[JOINTS].T)
        na = model.n_angles

        def work(x, u):  # residuals whose squares are w_e Ts / 2 sqrt(P^2 + delta^2)
            power = u * (motor_rates @ x[na:])
            return (math.sqrt(s.economic_weight * s.sample_time / 2)
                    * (power ** 2 + s.economic_smoothing ** 2) ** 0.25)

        x, res_x, res_u, res_e, heights, states = x0, [], [], [], [], []
        for i in range(p):
            u = U[4 * min(i, m - 1):4 * min(i, m - 1) + 4]
            res_u.append(wu[4 * i:4 * i + 4] * (u - uref[4 * i:4 * i + 4]))
            if s.economic_weight > 0:
                res_e.append(work(x, u))
            for _ in range(s.substeps):
                x = rk4_step(f, x, u, h)
            if s.economic_weight > 0:
                res_e.append(work(x, u))
            res_x.append(wx[nx * i:nx * (i + 1)] * (x - xref[nx * i:nx * (i + 1)]))
            heights.append(model.events_z[1](x)[0])
            states.append(x)
        r = ca.vertcat(*res_x, *res_u, *res_e)
        knees = [x[[k - JOINTS.start for k in KNEES]] for x in states]
        g = ca.vertcat(*heights, *knees, *states, *[-x for x in states])
        names = ["x0", "U", "xref", "uref", "wx", "wu"]
        predict = ca.Function("nmpc_predict", [x0, U, xref, uref, wx, wu], [r, g], names,
                              ["r", "g"])
        nu = 4 * m
        self.nu = nu
        #: entries of g: p heights and 2 p knee angles (soft, ``n_soft``), then p
        #: predicted states and their negatives (hard)
        self.n_soft = 3 * p
        self.ng = self.n_soft + 2 * p * nx
        # The Jacobians come from forward differences of one batched call (nu + 1
        # rollouts): exact AD of the unrolled RK4 generates ~5 MB of C that takes minutes
        # to compile, and is slower to evaluate (4 ms against ~1 ms here).
        fns = compile_functions({"predict": predict, "batch": predict.map(nu + 1)}, "nmpc")
        self.merit, self._batch = fns["predict"], fns["batch"]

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
