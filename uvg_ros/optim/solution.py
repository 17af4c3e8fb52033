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
    # Ours, not IPOPT's: the optimality self-check against UVG's step (solve.py).
    "Not_Optimal_Vs_UVG": "IPOPT converged, but UVG's step at this speed is feasible "
                          "and cheaper: not the optimum",
    "Energy_Audit_Failed": "IPOPT converged, but the step's energy balance does not "
                           "close (the mesh does not resolve the dynamics)",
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
    # Kneecaps: "rigid" (default), a contact scheduled from the seed: th_jk >= the
    # cap's angle (eqs. 22-23), on the cap a reaction torque >= 0 holds the knee
    # (problem.cst_kneecaps); "compliant", the model's own Hunt-Crossley cap in C with
    # th_jk >= knee_min (the mesh does not resolve its stiffness: the energy audit
    # fails, docs/topt_nmpc.md).
    kneecap: str = "rigid"
    # rad: the rigid cap sits this far above the compliant cap's engage angle, so the
    # model's compliant cap (whose torque has a kink at contact) is never touched
    rigid_cap_offset: float = math.radians(0.01)
    knee_min: float = -math.radians(1.0)  # rad, th_jk >= (compliant caps only)
    knee_max: float = 1.5              # rad, th_jk <=
    torso_limit: float = 1.6           # rad, |th_c|
    period_bounds: tuple = (0.3, 2.0)  # s, T
    clearance: float = 0.01            # m, peak of the swing clearance floor
    # the floor holds at the nodes and at this many points per interval of the
    # trapezoid's own interpolant (``ToptSolution.interp``), not at the nodes only
    clearance_samples: int = 4
    # "effort": J = integral |tau|^2 (eq. 16, the paper's); "cot": J = eq. 25, the
    # absolute motor work over the step's distance (M g d), exactly and smoothly
    # (problem.cot_cost), plus cot_regulariser times integral |tau|^2 over M g d
    objective: str = "effort"
    cot_regulariser: float = 1e-3      # epsilon (J / (N^2 m^2 s)) of the cot objective
    cot_samples: int = 8               # samples per interval of the cot objective (even, >= 4)
    # the swing knee may reach its cap at T moving (struck, locked in the heelstrike
    # impact as the simulator does) as well as at rest (landed before T, held)
    knee_strike: bool = True
    min_step: float = 0.05             # m, swing foot ahead of the stance foot at T
    min_normal_force: float = 10.0     # N, stance normal force at every node
    min_liftoff_speed: float = 0.01    # m/s, trailing foot's normal speed after impact
    contour_margin: float = 0.02       # rad, stance contact inside the foot's contour
    lock_knees_at_impact: bool = True  # knees locked in the impact (see lock_margin)
    lock_margin: float = math.radians(0.02)  # rad, knees this far inside the lock
    #                                    window (model.LOCK_TOLERANCE_DEG) at T
    lock_rate: float | None = None     # rad/s: |knee rates| at T bound (None: free)
    tol: float = 1e-8                  # IPOPT tol
    max_iter: int = 3000
    optimality_tol: float = 0.02       # J <= (1 + this) J_UVG when UVG's step is feasible
    # after each pass, the local search on the rigid caps' schedule (multistart.
    # solve_searched: 6x the tiny sweep's time, J up to 36 % lower); off, each start
    # keeps the schedule read from it
    schedule_search: bool = True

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
    caps: np.ndarray | None = None     # (2, K) rigid-cap torques (N m), KNEES order
    locks: np.ndarray | None = None    # (2, K) bool: knee on its rigid cap
    #: intervals of the grid it was solved on (a TOPT solution), None for a simulated
    #: step: ``solve.solve_topt`` runs only the passes at least this fine from it
    grid: int | None = None
    #: a simulated step's cap schedule (``solve.cap_schedule``): each knee free until
    #: its "last" landing on its cap, held from its "first", or its bounces "copied"
    knee_landing: str = "last"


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
    cap: np.ndarray | None = None   # (2, N+1) rigid-cap torques N m (None: compliant)
    locks: np.ndarray | None = None  # (2, N+1) bool: the cap schedule (rigid caps)
    cot_net_open_loop: float = math.nan
    energy_audit: dict = field(default_factory=dict)
    cost_uvg: float | None = None   # J of UVG's step at this speed on this grid
    uvg_check: dict = field(default_factory=dict)
    starts: list = field(default_factory=list)   # multi-start record
    #: the swing foot's clearance on the interpolant (m, metrics.clearance)
    min_clearance_m: float = math.nan
    #: the cot objective's own eq. 25 (its quadrature), NaN for the effort objective
    cot_objective: float = math.nan
    #: a multi-start's repeat of a solve it had run from the same seed, not run again
    #: (``multistart.Repeats``)
    reused: bool = False

    @property
    def success(self) -> bool:
        return self.status == "Solve_Succeeded"

    @property
    def caps(self) -> np.ndarray:
        """(2, N+1) cap torques (zeros for compliant caps, whose torque is in C)."""
        return self.cap if self.cap is not None else np.zeros((2, len(self.t)))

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

    def cap_at(self, tau) -> np.ndarray:
        """Rigid-cap torques (2,) N m at ``tau`` s (linear, like u)."""
        caps = self.caps
        return np.array([np.interp(min(max(float(tau), 0.0), self.period), self.t, row)
                         for row in caps])

    def as_guess(self) -> Guess:
        return Guess(self.t, self.z, self.u, self.period, f"TOPT N={self.N}", self.cap,
                     self.locks, self.N)

    def summary(self) -> dict:
        return {"status": self.status, "objective": self.settings.objective,
                "speed_mps": self.speed,
                "step_period_s": self.period, "cost": self.cost,
                "max_constraint_violation": self.max_violation,
                "max_collocation_defect": self.max_defect,
                "cot_open_loop": self.cot_open_loop,
                "cot_net_open_loop": self.cot_net_open_loop,
                "cot_objective": self.cot_objective,
                "min_clearance_m": self.min_clearance_m,
                "cot_regulariser": (self.settings.cot_regulariser
                                    if self.settings.objective == "cot" else None),
                "cost_uvg": self.cost_uvg,
                "cot_uvg_step": self.uvg_check.get("cot"),
                "uvg_step_feasible": self.uvg_check.get("feasible"),
                "worst_violation": self.uvg_check.get("worst_violation"),
                "energy_audit_residual": self.energy_audit.get("residual_rel"),
                "energy_audit": self.energy_audit, "uvg_check": self.uvg_check,
                "starts": self.starts, "N": self.N,
                "solve_time_s": [p.solve_time_s for p in self.passes],
                "passes": [asdict(p) for p in self.passes]}
