"""What a benchmark sweep runs: grids, the COT window, TOPT and NMPC settings."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from uvg_ros.control.nmpc.settings import NmpcSettings
from uvg_ros.errors import UvgError
from uvg_ros.gait.slope_scan import slope_grid_deg
from uvg_ros.metrics.clearance import UVG_SWEEP_FLOOR_M
from uvg_ros.optim.problem import OBJECTIVES
from uvg_ros.optim.solution import ToptSettings

#: The benchmark's clearance floor (m, ``BenchmarkSettings.clearance_m``): the one UVG's
#: gait clears at every a* of the default sweep (``metrics.clearance``).
DEFAULT_CLEARANCE_M = UVG_SWEEP_FLOOR_M


@dataclass(frozen=True)
class BenchmarkSettings:
    """Angles in deg (as on the command line), speeds m/s.

    The a* grid covers the stable passive range that the scan of
    [scan_from_deg, scan_to_deg] finds (lines 1-6); the speed grid covers
    [min V* / speed_margin, max V* x speed_margin] with ``speeds`` points plus every
    UVG speed (line 8). Every walk, UVG or NMPC, discards ``settle_steps`` steps and
    measures the next ``steps`` (the paper's 10 consecutive steps)."""

    a_star_step_deg: float = 0.05
    scan_from_deg: float = -0.1
    scan_to_deg: float = -1.5
    scan_step_deg: float = 0.05
    speeds: int = 12
    speed_margin: float = 1.2
    steps: int = 10
    settle_steps: int = 5
    #: A speed counts as walked by UVG (line 9) within this relative distance.
    uvg_speed_tolerance: float = 0.01
    #: NMPC tracked its reference when its walked speed is within this relative
    #: distance of the reference's (else the point is "off_speed").
    nmpc_speed_tolerance: float = 0.05
    topt_passes: tuple = (15, 40)
    #: IPOPT iterations per attempt of each TOPT pass (``ToptSettings.max_iter``; the
    #: adaptive attempt is held to ``optim.solve.ADAPTIVE_MAX_ITER`` below it). A bound
    #: changes no solve whose attempts all end within it; it shortens the ones that run
    #: out of iterations (a sweep's polish from a far optimum: up to 7000 iterations).
    topt_max_iter: int = ToptSettings.max_iter
    #: TOPT's local search on the rigid caps' schedule (``ToptSettings.schedule_search``)
    topt_schedule_search: bool = ToptSettings.schedule_search
    #: TOPT families, each solved and tracked over the whole speed grid, in this order
    #: (a later one starts from the earlier ones' optima too): "effort" minimises the
    #: integral of the squared torques (the paper's eq. 16), "cot" eq. 25's numerator.
    objectives: tuple = OBJECTIVES
    #: Peak (m) of the swing foot's clearance floor in TOPT (eq. 21 with a sine over the
    #: step, ``ToptSettings.clearance``): one rule for every gait. UVG's gait keeps
    #: 0.14 mm at a* = -0.4 deg, its lowest in the default grid (0.8 mm at -0.6, 3.2 mm
    #: at -1.5), so the default floor is below it and UVG's step is a feasible
    #: TOPT candidate at every UVG speed.
    clearance_m: float = DEFAULT_CLEARANCE_M
    #: Weight of the absolute motor work in the NMPC's stage cost
    #: (``NmpcSettings.economic_weight``; 0: the tracking NMPC) for every TOPT family.
    #: Tracking: at 0.391 m/s it walked the cot plan (open loop 0.0113) at 0.0148, the
    #: economic NMPC (w_e 3) at 0.0257; on the effort plan the economic one was cheaper
    #: (0.0172 against 0.0182) but 3 % slower than the plan (docs/topt_nmpc.md).
    nmpc_economic_weight: float = 0.0
    #: The NMPC's weight on the deviation from the plan's torque (``NmpcSettings.r``).
    nmpc_torque_weight: float = NmpcSettings.r
    #: Walk each plan with the other NMPC variant too, for the record (``nmpc_other``).
    nmpc_compare: bool = True
    control_period_s: float = 0.001
    #: One-step traces kept per point for Figs. 6-7 (samples per step).
    trace_samples: int = 200

    def check(self) -> BenchmarkSettings:
        """Self, or UvgError naming the first unusable setting."""
        if not (math.isfinite(self.a_star_step_deg) and self.a_star_step_deg > 0):
            raise UvgError(f"--a-star-step must be a positive number of deg "
                           f"(got {self.a_star_step_deg})")
        if not (math.isfinite(self.speed_margin) and self.speed_margin >= 1):
            raise UvgError(f"--speed-margin must be >= 1 (got {self.speed_margin})")
        if self.speeds < 2:
            raise UvgError(f"--speeds must be >= 2 (got {self.speeds})")
        if self.steps < 1 or self.settle_steps < 0:
            raise UvgError(f"--steps must be >= 1 and --settle-steps >= 0 "
                           f"(got {self.steps}, {self.settle_steps})")
        if not self.topt_passes or min(self.topt_passes) < 2:
            raise UvgError(f"every TOPT pass needs N >= 2 (got {self.topt_passes})")
        if self.topt_max_iter < 1:
            raise UvgError(f"--topt-max-iter must be >= 1 (got {self.topt_max_iter})")
        if not (self.scan_from_deg < 0 and self.scan_to_deg < 0):
            raise UvgError("the scan window must be downhill (negative deg)")
        if not (math.isfinite(self.scan_step_deg) and self.scan_step_deg > 0):
            raise UvgError(f"the scan step must be a positive number of deg "
                           f"(got {self.scan_step_deg})")
        unknown = [o for o in self.objectives if o not in OBJECTIVES]
        if not self.objectives or unknown or len(set(self.objectives)) < len(self.objectives):
            raise UvgError(f"--objectives must name each of {', '.join(OBJECTIVES)} at "
                           f"most once (got {','.join(self.objectives)})")
        if not (math.isfinite(self.clearance_m) and self.clearance_m >= 0):
            raise UvgError(f"--clearance must be a number of metres >= 0 "
                           f"(got {self.clearance_m})")
        if not (math.isfinite(self.nmpc_economic_weight) and self.nmpc_economic_weight >= 0):
            raise UvgError(f"--nmpc-economic must be a weight >= 0 "
                           f"(got {self.nmpc_economic_weight})")
        if not (math.isfinite(self.nmpc_torque_weight) and self.nmpc_torque_weight >= 0):
            raise UvgError(f"--nmpc-torque-weight must be >= 0 "
                           f"(got {self.nmpc_torque_weight})")
        return self

    def scan_slopes_deg(self) -> list[float]:
        """The slopes (deg) the passive scan tries: from ``scan_from_deg`` to
        ``scan_to_deg`` inclusive every ``scan_step_deg``, whichever is steeper (as
        ``uvg-ros passive --scan --from --to --step`` lists them)."""
        return slope_grid_deg(self.scan_from_deg, self.scan_to_deg, self.scan_step_deg)

    def to_dict(self) -> dict:
        out = asdict(self)
        out["topt_passes"] = list(self.topt_passes)
        out["objectives"] = list(self.objectives)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> BenchmarkSettings:
        known = {k: v for k, v in data.items() if k in cls.__dataclass_fields__}
        for key in ("topt_passes", "objectives"):
            if key in known:
                known[key] = tuple(known[key])
        return cls(**known)
