"""Every node's own parameters, one settings dataclass per node (``uvg_ros.settings``):
each field's default, description and range or choices are written once, here, and
``node_params`` makes the node's ROS 2 parameter table from them (as from the library's
``UvgSettings`` and ``NmpcSettings``, whose fields the controller nodes add).

Shared quantities have one default: the virtual slope ``A_STAR_DEG`` (the design's
passive reference, -0.6 deg, as in the parameter files and ``uvg-ros walk``) and the
motors' torque limit (NMPC's ``torque_limit``, 50 N m, which biped_sim clamps to).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from uvg_ros.control.nmpc import NmpcSettings
from uvg_ros.model.names import MOTOR_NAMES
from uvg_ros.ros import topics
from uvg_ros.settings import setting

#: biped_sim's modes (``uvg-ros run --mode``).
MODES = ("lockstep", "realtime")
#: What biped_sim gives the controller: the full state (simulation) or a robot's
#: sensors, which the state_estimator turns into the state (hardware).
PROFILES = ("simulation", "hardware")
#: Executors a node can spin on (``nodes.process.make_executor``).
EXECUTORS = ("events", "single_threaded")
DEFAULT_EXECUTOR = "events"
#: The virtual slope a* of the passive gait UVG replicates (deg): the design's reference.
A_STAR_DEG = -0.6
#: The motors' torque limit (N m): the bound NMPC plans with, and biped_sim's clamp.
TORQUE_LIMIT_NM = next(f.default for f in fields(NmpcSettings) if f.name == "torque_limit")
#: The documented bound on a realtime run's missed deadlines: 0.20 % at 1 kHz, the bound
#: benchmarks/bench_graph.py asks of the stack over a bare ping-pong that misses none
#: (1.5 x its fraction + 0.2 %).
MAX_MISSED_FRACTION = 0.002
WAIT_FOR_DESCRIPTION = ("before the first state, wait until each listed topic has that "
                        "many subscribers: entries '/topic=N', e.g. '/biped_state=3'; "
                        "empty: start at once")


def _initiation_plan():
    return setting("", "from rest: the initiation plan (optim.transient JSON) whose rest "
                   "posture the run starts standing in, in static double support; empty: "
                   "the run starts on UVG's cycle")


def _stopping_plan():
    return setting("", "from rest: the stopping plan (optim.transient JSON) that brings the "
                   "biped from UVG's cycle to rest")


def _executor():
    return setting(DEFAULT_EXECUTOR, "rclpy executor of the node's process: events "
                   "(EventsExecutor, dispatch in C++) or single_threaded "
                   "(SingleThreadedExecutor)", choices=EXECUTORS)


def _biped_file():
    return setting("biped.yaml", "biped design YAML (uvg_ros.model.params); a relative path "
                   "is looked up in the working directory, then in the uvg_ros share "
                   "config/ directory")


def _a_star():
    return setting(A_STAR_DEG, "virtual slope a* of the passive gait replicated (deg; "
                   "downhill < 0, within the design's stable passive range)",
                   range=(-10.0, 0.0))


def _realtime_priority():
    return setting(0, "SCHED_FIFO priority (1-99) of every thread of this node's process "
                   "(Linux; it needs CAP_SYS_NICE or an rtprio limit, else a warning and the "
                   "normal scheduler); 0 = the normal scheduler. biped_sim applies it in "
                   "realtime mode only, and uvg-ros run sets the controller's to 0 in "
                   "lockstep (no deadline there, and a loop busy above everything else "
                   "would starve the recorder of a small machine)", range=(0, 99))


def _sched_slice():
    return setting(100, "slice (us) asked of Linux's normal scheduler (EEVDF, Linux 6.12+: "
                   "sched_setattr's sched_runtime) for every thread of this node's process "
                   "when it runs without SCHED_FIFO: a woken thread with a shorter slice "
                   "takes the core sooner from one with a longer one, so the controller "
                   "does not wait behind the simulator's bookkeeping. The kernel clamps it "
                   "to 100-100000; 0 = the kernel's default", range=(0, 100_000))


def _controller_wait_for():
    return setting([], "before subscribing to /biped_state, wait until each listed topic "
                   "of this node has that many subscribers: entries '/topic=N', e.g. "
                   "'/effort_command=2'; empty: subscribe at once")


def _diagnostics_every(what: str):
    return setting(1, f"publish ControllerDiagnostics every N {what}; 0 = never",
                   range=(0, 1_000_000))


@dataclass(frozen=True)
class _SensorSettings:
    """The hardware profile's sensors (``estimation.sensors.SensorSettings``): biped_sim
    makes its readings with them, the state_estimator weighs them by them; a run file
    sets them once for both (its ``/**`` section)."""

    sensor_encoder_counts: int = setting(0, "encoder counts per revolution of each motor "
                                         "joint; 0 = not quantised", range=(0, 1 << 24))
    sensor_joint_angle_noise: float = setting(0.0, "encoder angle noise, std (rad)",
                                              range=(0.0, 1.0))
    sensor_joint_rate_noise: float = setting(0.0, "joint rate noise, std (rad/s)",
                                             range=(0.0, 100.0))
    sensor_imu_angle_noise: float = setting(0.0, "IMU pitch noise, std (rad)",
                                            range=(0.0, 1.0))
    sensor_gyro_noise: float = setting(0.0, "gyro rate noise, std (rad/s)",
                                       range=(0.0, 100.0))
    sensor_gyro_bias: float = setting(0.0, "gyro bias (rad/s), constant", range=(-10.0, 10.0))
    sensor_delay_periods: int = setting(0, "readings held back by this many control periods",
                                        range=(0, 1000))
    sensor_seed: int = setting(0, "seed of the sensors' noise", range=(0, 2**31 - 1))


def sensor_settings_from(values: dict):
    """``estimation.sensors.SensorSettings`` of a node's ``sensor_*`` parameters."""
    from uvg_ros.estimation.sensors import SensorSettings

    return SensorSettings(**{f.name.removeprefix("sensor_"): values[f.name]
                             for f in fields(_SensorSettings)}).check()


@dataclass(frozen=True)
class _ControlLoopNodeSettings:
    """What every node on the control loop shares: the design, the executor and the
    scheduling."""

    biped_file: str = _biped_file()
    executor: str = _executor()
    realtime_priority: int = _realtime_priority()
    sched_slice_us: int = _sched_slice()


@dataclass(frozen=True)
class _LoopNodeSettings(_ControlLoopNodeSettings):
    """The loop's UVG nodes (biped_sim, uvg_controller): also the virtual slope a*."""

    a_star_deg: float = _a_star()


@dataclass(frozen=True)
class BipedSimSettings(_LoopNodeSettings, _SensorSettings):
    """biped_sim (``uvg_ros.ros.nodes.biped_sim``)."""

    profile: str = setting("simulation", "simulation: the full state on /biped_state for "
                           "the controller; hardware: what a robot's sensors give "
                           "(/sensors/joint_encoders, /sensors/imu, /sensors/foot_contacts, "
                           "per the sensor_* parameters), the state_estimator making "
                           "/biped_state of them", choices=PROFILES)
    initiation_plan: str = _initiation_plan()
    stopping_plan: str = _stopping_plan()

    slope_deg: float = setting(0.0, "ground slope the biped walks on (deg; downhill < 0)",
                               range=(-10.0, 10.0))
    mode: str = setting("lockstep", "lockstep: step only when the command for the current "
                        "state arrives; realtime: advance one control period per tick of "
                        "the wall clock, holding the newest command", choices=MODES)
    integrator: str = setting("auto", "simulator integrator: compiled (one generated C call "
                              "per control period), scipy (the reference DOP853 loop), auto "
                              "(compiled when this uvg_ros has it)",
                              choices=("auto", "compiled", "scipy"))
    control_period: float = setting(0.001, "control period: zero-order hold of each command "
                                    "(s)", range=(1e-4, 0.1))
    steps: int = setting(10, "heelstrikes to simulate; 0 = until a failure or max_time",
                         range=(0, 1_000_000))
    max_time: float = setting(0.0, "simulated time limit (s); 0 = none", range=(0.0, 1e6))
    torque_limits: tuple[float, ...] = setting(
        [TORQUE_LIMIT_NM] * len(MOTOR_NAMES),
        f"per-motor torque limit |tau| <= limit, N m, order {', '.join(MOTOR_NAMES)}; "
        "larger commands are clamped (and counted)", range=(0.0, 1e6), lengths=(4,))
    initial_q: tuple[float, ...] = setting(
        [], "initial coordinates q (empty: UVG's start on the passive gait at a_star_deg)",
        range=(-1e3, 1e3), lengths=(0, 6, 7))
    initial_dq: tuple[float, ...] = setting([], "initial rates dq (with initial_q)",
                                            range=(-1e3, 1e3), lengths=(0, 6, 7))
    initial_stance: int = setting(1, "stance leg of the initial state (with initial_q)",
                                  range=(1, 2))
    startup_timeout: float = setting(60.0, "wall time (s) to wait for subscribers and the "
                                     "first command before giving up", range=(0.1, 3600.0))
    command_timeout: float = setting(2.0, "wall time (s) without a valid command after "
                                     "which the run ends with status controller_timeout",
                                     range=(0.01, 3600.0))
    resend_period: float = setting(0.1, "wall time (s) between re-sends of the current "
                                   "state until the first command arrives",
                                   range=(0.01, 60.0))
    wait_for_subscribers: tuple[str, ...] = setting([], WAIT_FOR_DESCRIPTION)
    marker_period: float = setting(0.04, "simulated time (s) between stick-figure markers "
                                   "(one falling on a state with views waits a period); "
                                   "0 = none", range=(0.0, 60.0))
    clock_period: float = setting(0.0, "lockstep: simulated time (s) between /clock "
                                  "messages; 0 = with every state (realtime publishes none: "
                                  "the wall clock is the run's clock)", range=(0.0, 60.0))
    views_period: float = setting(0.02, "simulated time (s) between the standard views of "
                                  "the state (/joint_states, /base_pose, /base_twist); 0 = "
                                  "with every state (/biped_state, the controllers' "
                                  "message, always comes with every state)",
                                  range=(0.0, 60.0))
    state_batch: int = setting(20, "states per /biped_state_batch message (the "
                               "bookkeeping's copy of every state: COT monitor, recorder); "
                               "1 = one message per state; the last batch of a run may be "
                               "shorter", range=(1, 10_000))
    status_period: float = setting(0.5, "wall time (s) between SimStatus messages",
                                   range=(0.01, 3600.0))
    max_missed_fraction: float = setting(
        MAX_MISSED_FRACTION, "realtime: the largest fraction of deadlines a run may miss "
        "and still succeed; above it uvg-ros run reports the misses as a problem and exits "
        "1 (read by uvg-ros run from this file, not by biped_sim)", range=(0.0, 1.0))


@dataclass(frozen=True)
class UvgNodeSettings(_LoopNodeSettings):
    """uvg_controller's own parameters (then ``UvgSettings``' fields)."""

    wait_for_subscribers: tuple[str, ...] = _controller_wait_for()
    diagnostics_every: int = _diagnostics_every("updates")


@dataclass(frozen=True)
class ModeManagerSettings(_LoopNodeSettings):
    """mode_manager's own parameters (then ``UvgSettings``' fields): the controller node
    that walks under UVG at the commanded speeds (``uvg_ros.ros.nodes.mode_manager``)."""

    wait_for_subscribers: tuple[str, ...] = _controller_wait_for()
    diagnostics_every: int = _diagnostics_every("updates")
    start_speed: float = setting(0.0, "speed (m/s) the run starts walking at, on UVG's "
                                 "cycle at a_star_deg (uvg-ros run sets it from the first "
                                 "command); 0: the speed table's speed at a_star_deg",
                                 range=(0.0, 10.0))
    ramp_deg_per_step: float = setting(0.25, "a speed change ramps a* by at most this much "
                                       "per step (deg; gait.commands.RAMP_DEG_PER_STEP, "
                                       "where a direct change falls at the band's ends)",
                                       range=(0.001, 10.0))
    settle_tolerance: float = setting(0.01, "a change phase ends at the first step whose "
                                      "mean speed is within this fraction of the target",
                                      range=(1e-6, 1.0))
    initiation_plan: str = _initiation_plan()
    stopping_plan: str = _stopping_plan()
    torque_limit: float = setting(TORQUE_LIMIT_NM, "from rest: the stand controller's and "
                                  "the plan tracker's torque limit (N m)", range=(0.0, 1e4))


@dataclass(frozen=True)
class WalkCommanderSettings:
    """walk_commander (``uvg_ros.ros.nodes.walk_commander``): plays a command schedule on
    /walk_command at sim time (/clock)."""

    executor: str = _executor()
    command: str = setting("", "the schedule: 'SPEED@TIME' (m/s at sim s) or 'stop@TIME', "
                           "separated by spaces, e.g. '0.30@0 0.40@8'; empty: no command")


@dataclass(frozen=True)
class NmpcNodeSettings(_ControlLoopNodeSettings):
    """nmpc_controller's own parameters (then ``NmpcSettings``' fields)."""

    trajectory_file: str = setting("topt_v0.30.json", "TOPT trajectory file (uvg-ros topt) "
                                   "to track; must have been solved for the biped_file's "
                                   "parameters. Relative paths as biped_file")
    wait_for_subscribers: tuple[str, ...] = _controller_wait_for()
    diagnostics_every: int = _diagnostics_every("solves")


@dataclass(frozen=True)
class StateEstimatorSettings(_SensorSettings):
    """state_estimator (``uvg_ros.ros.nodes.state_estimator``; the hardware profile),
    ``estimation.estimator.EstimatorSettings`` in its ``estimator_*`` parameters."""

    biped_file: str = _biped_file()
    executor: str = _executor()
    estimator_joint_accel: float = setting(200.0, "white acceleration noise the joint "
                                           "filters assume (rad/s^2 per period)",
                                           range=(0.0, 1e6))
    estimator_torso_accel: float = setting(50.0, "the torso filter's (rad/s^2 per period)",
                                           range=(0.0, 1e6))
    estimator_bias_walk: float = setting(1e-3, "gyro bias random walk (rad/s per sqrt(s))",
                                         range=(0.0, 10.0))
    estimator_bias_std: float = setting(0.1, "initial gyro bias uncertainty (rad/s)",
                                        range=(0.0, 10.0))
    wait_for_subscribers: tuple[str, ...] = setting(
        [], "before subscribing to the sensors, wait until each listed topic of this node "
        "has that many subscribers: entries '/topic=N', e.g. '/biped_state=1'; empty: "
        "subscribe at once")


@dataclass(frozen=True)
class CotMonitorSettings:
    """cot_monitor (``uvg_ros.ros.nodes.cot_monitor``)."""

    biped_file: str = _biped_file()
    executor: str = _executor()


@dataclass(frozen=True)
class RecorderSettings:
    """recorder (``uvg_ros.ros.nodes.recorder``)."""

    executor: str = _executor()
    biped_file: str = setting("", "biped design to store in the recording (metadata "
                              "uvg_ros_biped) so it can be analysed offline; empty: none")
    bag_path: str = setting("", "where to record: a bag directory (metadata.yaml and split "
                            ".mcap files, as rosbag2 writes it), or one MCAP file when the "
                            "name ends in .mcap; empty: the directory bags/run-<time> in the "
                            "working directory")
    topics: tuple[str, ...] = setting([t.name for t in topics.ALL if t.recorded],
                                      "topics to record: '/name' (a topic of the stack) or "
                                      "'/name:pkg/msg/Type'")
    compression: str = setting("zstd", "chunk compression", choices=("none", "lz4", "zstd"))
    chunk_size: int = setting(262144, "MCAP chunk size (bytes, uncompressed); a chunk also "
                              "ends at every flush (0.25 s)", range=(1024, 1 << 30))
    split_duration: float = setting(5.0, "bag directory: a split file ends when its "
                                    "messages span this many seconds of receive time (0: no "
                                    "limit); a killed recorder loses at most the open split "
                                    "(uvg-ros bag recover saves its flushed chunks)",
                                    range=(0.0, 86400.0))
    split_size: int = setting(0, "bag directory: a split file also ends at this many bytes "
                              "of message data (0: no limit)", range=(0, 1 << 40))
    qos_depth: int = setting(1000, "keep-last depth of each recording subscription",
                             range=(1, 1_000_000))


@dataclass(frozen=True)
class LiveViewSettings:
    """live_view (``uvg_ros.ros.nodes.live_view``)."""

    port: int = setting(8765, "TCP port of the Foxglove WebSocket server (on 127.0.0.1 "
                        "only); 0: any free port", range=(0, 65535))
    rate_hz: float = setting(30.0, "most messages per second forwarded per topic (the "
                             "newest at each tick)", range=(0.1, 1000.0))

