"""NMPC settings (eq. 24): horizons, sampling, weights, bounds and the SQP's limits.

Each field is a ``settings.setting`` (default, description, range or choices): the
NMPC node derives its ROS parameter descriptors from them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from uvg_ros.errors import UvgError
from uvg_ros.settings import setting

#: How the reference is indexed within a step: time since the heelstrike, or the
#: reference time at which its hip x equals the state's.
PHASES = ("time", "hip")


@dataclass(frozen=True)
class NmpcSettings:
    """Eq. 24 settings. Weights: angles per rad^2, rates per (rad/s)^2, torques per
    (N m)^2; ``clearance_penalty`` per m of clearance violation."""

    horizon: int = setting(4, "prediction horizon p (samples)", range=(1, 50))
    control_horizon: int = setting(3, "control horizon m (samples, <= horizon)",
                                   range=(1, 50))
    sample_time: float = setting(0.013, "NMPC sampling time Ts (s); torques are held in "
                                 "between", range=(1e-3, 1.0))
    substeps: int = setting(5, "RK4 steps per Ts in the prediction model", range=(1, 100))
    q_angle: float = setting(1000.0, "state weight Q on angles (1/rad^2)", range=(0.0, 1e9))
    q_rate: float = setting(0.3, "state weight Q on rates (s^2/rad^2)", range=(0.0, 1e9))
    r: float = setting(0.05, "input weight R on the deviation from the reference torque "
                       "(1/(N m)^2)", range=(0.0, 1e9))
    # The stance femur (whose rotation about the foot no motor drives) is weighed
    # lightly, the stance knee heavily (docs/topt_nmpc.md has the tuning).
    q_state: tuple = setting((0.2, 4.0, 1.0, 0.5, 1.0, 0.2, 4.0, 1.0, 0.5, 1.0),
                             "per-state multipliers of Q [th1f, th1k, th2f, th2k, th_c, "
                             "then rates], stance leg = leg 1", range=(0.0, 1e9),
                             lengths=(10,))
    q_stage: tuple = setting((1.0, 1.0, 1.0, 3.0), "Q_i multiplier per prediction stage "
                             "(horizon entries)", range=(0.0, 1e9))
    r_stage: tuple = setting((1.0, 1.0, 1.0, 1.0), "R_i multiplier per prediction stage "
                             "(horizon entries)", range=(0.0, 1e9))
    torque_limit: float = setting(50.0, "bound on each motor torque in the NMPC (N m)",
                                  range=(0.0, 1e6))
    q_height: float = setting(1e5, "weight on the swing-foot height error (1/m^2)",
                              range=(0.0, 1e12))
    clearance_penalty: float = setting(1e4, "L1 penalty on swing-foot clearance violation "
                                       "(1/m)", range=(0.0, 1e12))
    # Eq. 24's h2, h3 and bounds c on the predicted states, as in TOPT's settings
    # (``ToptSettings``) except the knees: the simulator's compliant cap carries the
    # stance knee ~0.1 deg into hyperextension, so the NMPC bound is -1 deg, not 0.
    knee_min: float = setting(-0.017453292519943295, "h2, h3: lower bound on the "
                              "predicted knee angles (rad)", range=(-1.0, 1.0))
    knee_max: float = setting(1.5, "upper bound on the predicted knee angles (rad)",
                              range=(0.0, 3.2))
    femur_limit: float = setting(1.2, "bound c on |predicted femur angles| (rad)",
                                 range=(0.0, 3.2))
    torso_limit: float = setting(1.6, "bound c on |predicted torso angle| (rad)",
                                 range=(0.0, 3.2))
    rate_limit: float = setting(13.0, "bound c on |predicted joint rates| (rad/s)",
                                range=(0.0, 1e3))
    bound_penalty: float = setting(1e4, "L1 penalty on violations of h2, h3, the knee "
                                   "bounds (1/rad); the bounds c on the other states "
                                   "are hard", range=(0.0, 1e12))
    clearance_active: float = setting(0.005, "clearance constraint applies where the "
                                      "reference foot is higher than this (m)",
                                      range=(0.0, 1.0))
    # The floor: this multiple of the plan's own (TOPT's eq. 21, c sin(pi t / T), the
    # rule every gait is measured by); 0, the ground. The prediction's stages are Ts
    # apart and its model is not the plant: on the 0.3 m/s plans under a 0.1 mm floor,
    # with clearance_active 0, the walks kept 0.062-0.065 mm at 1x and 0.135 mm (cot
    # plan, COT 0.0082 -> 0.0089) and 0.235 mm (effort plan, 0.0115 -> 0.0158) at 2x;
    # on a plan under a 1 cm floor 2x tracks badly (9.8 deg). So the ground stays the
    # default (docs/perf/topt_speed_2026-12.md).
    clearance_scale: float = setting(0.0, "the predicted swing foot is held above this "
                                     "multiple of the plan's clearance floor (0: the "
                                     "ground)", range=(0.0, 100.0))
    # The economic variant: eq. 25's absolute motor power in the stage cost, smoothed
    # as sqrt(P^2 + delta^2) so that Gauss-Newton sees a differentiable residual.
    economic_weight: float = setting(0.0, "weight on the predicted absolute motor work "
                                     "(1/J; 0: tracking only)", range=(0.0, 1e9))
    economic_smoothing: float = setting(0.05, "delta of the smoothed absolute power "
                                        "sqrt(P^2 + delta^2) (W)", range=(1e-6, 1e3))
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



def settings_from(values: dict) -> NmpcSettings:
    """NmpcSettings from a mapping of its field names (e.g. node parameters); other
    keys are ignored, sequences become tuples."""
    known = NmpcSettings.__dataclass_fields__
    given: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v
                             for k, v in values.items() if k in known}
    return NmpcSettings(**given).check()
