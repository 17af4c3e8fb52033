"""What goes into a TOPT solve and what comes out: settings, a guess, a pass's record,
the solution with its interpolant, the error class and IPOPT's statuses in words.

Time base: seconds from the step's start (just after a heelstrike), leg 1 in stance.
Minimal state z (10,) = [joint angles, joint rates] (rad, rad/s) in the order of
``uvg_ros.model.names.COORDINATES[JOINTS]``; torques u (4,) N m in ``MOTOR_NAMES`` order.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from uvg_ros.errors import UvgError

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
    """``status`` followed by its meaning in words, e.g. for a one-line error."""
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
    """One IPOPT pass: N intervals, its return status, iterations, wall time (s) and
    cost (N^2 m^2 s)."""

    N: int
    status: str
    iterations: int
    solve_time_s: float
    cost: float


@dataclass
class ToptSolution:
    """A solved step. t (N+1,) s, z (10, N+1), dz (10, N+1), u (4, N+1) N m; ``params``
    the model fingerprint (``model.fingerprint.model_fingerprint``) it was solved for,
    ``settings`` the fully resolved settings."""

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
