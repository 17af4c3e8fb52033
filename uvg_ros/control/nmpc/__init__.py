"""Nonlinear MPC tracking a TOPT step (paper §III.B, eq. 24).

At every sample (``Ts``, default 13 ms) the controller solves::

    min_{u_k..u_k+m-1} sum_{i=1..p} |x_i - x_ref(tau + i Ts)|^2_{Q_i}
                                 + |u_{i-1} - u_ref(tau + (i-1) Ts)|^2_{R_i}
                                 + rho * sum_i max(0, h_min,i - y_swing(x_i))
    s.t.  x_{i+1} = f_d(x_i, u_i)  (RK4, ``substeps`` per Ts, on the model's rhs[1]:
                                    eq. 15 with the rolling constraint s(x) = 0 built
                                    into the minimal coordinates),
          u_i = u_{m-1} for i >= m (control horizon m, default 3, of prediction horizon p,
                                    default 4; NmpcSettings),
          |u| <= torque_limit,  swing-foot clearance h (eq. 21) as an exact L1 penalty,

with ``tau`` the time since the last heelstrike (the reference is re-indexed at every
heelstrike: stance on leg 2 is relabelled by W to the reference's leg-1 stance, and the
torques back). Choices the paper leaves open: R weighs the deviation from the
reference feedforward torque, not the torque itself (so a perfect model tracks the
reference exactly); a stage past the reference's step time T keeps only its torque
term, with u_ref(T) (a late heelstrike is not fought: the actual one re-indexes);
Q_i, R_i are diagonal, per state (``q_state``) and per stage (``q_stage``,
``r_stage``).

Solver: Gauss-Newton SQP (the cost is a sum of squares; ``control.sqp``), each QP by a
casadi conic plugin (DAQP by default: dense, small, no start-up banner), warm started
from the previous solution shifted by one sample, up to ``max_iterations`` iterations
with a backtracking line search on the merit function. The prediction and its
residuals are one CasADi function compiled to C like the simulator's
(``codegen.compile_functions``); the Gauss-Newton Jacobians are forward differences of
a batched call of it.

Fallback (documented policy): if an update fails (QP failure, non-finite values), the
controller applies the reference feedforward torque ``u_ref(tau)`` clipped to the
torque limit, counts it in ``fallbacks`` and reports the status; it never returns
non-finite torques. Between samples the last torques are held (zero-order hold over
Ts), so a simulator or node may call ``torques`` at a faster period (``call_period``).

Modules: ``settings`` (NmpcSettings), ``problem`` (the compiled prediction),
``controller`` (NmpcController, the sampling and fallback state machine). Walks and
their tracking analysis are in ``gait.nmpc_walk``.
"""

from uvg_ros.control.nmpc.controller import NmpcController, NmpcUpdate
from uvg_ros.control.nmpc.problem import NmpcProblem
from uvg_ros.control.nmpc.settings import PHASES, NmpcSettings, settings_from

__all__ = ["PHASES", "NmpcController", "NmpcProblem", "NmpcSettings", "NmpcUpdate",
           "settings_from"]
