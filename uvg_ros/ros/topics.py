"""The topic map of the stack: names, types, QoS and what travels on each (no rclpy here).

One table serves the nodes (which build their QoS profiles from it), the recorder
(which topics to record by default, with which type), the bag analysis and the README.

QoS in plain words: every topic is *reliable*, history *keep last* with the depth
given; ``latched`` topics are *transient local* (a late subscriber gets the last
message), all others *volatile*.

The state of the biped travels twice, once for the control loop and once as standard
messages for tools (the reasons: ``docs/ros_graph.md``, "State messages"):

* ``/biped_state`` (``uvg_ros_msgs/BipedState``), the control loop's: the full hybrid
  state in one message, so a controller answers one message per period. ``name`` the
  model's generalised coordinates, ``uvg_ros.model.names.coordinate_names``
  (``hip_x, hip_y, leg1_hip, leg1_knee, leg2_hip, leg2_knee[, torso]``), ``position`` q
  (m, rad), ``velocity`` dq, ``stance_leg`` 1 or 2, ``seq`` the state's index.
  ``header.stamp``: simulation time of the state (ns), unique per state: the key a
  controller echoes in ``EffortCommand.header.stamp``. The controller alone reads it.
* ``/biped_state_batch`` (``uvg_ros_msgs/BipedStateBatch``), the bookkeeping's: every
  state of ``/biped_state`` once, in batches of ``state_batch`` states (and the rest at
  the run's end), for the COT monitor, the recorder and tools. One message per batch
  costs the simulator and each reader a tenth of one per state; recorded instead of
  ``/biped_state``, it keeps every state at the control rate.
* ``/joint_states`` (``sensor_msgs/JointState``), as a robot reports its joints: the four
  motor joints (``uvg_ros.model.names.MOTOR_NAMES``) and, on the active biped, the
  ``torso`` (:func:`joint_view`). A motor joint's position and velocity are the relative
  angle the motor turns (``BipedModel.joint_rates``: hip = femur minus torso, knee =
  knee flexion), its ``effort`` the motor torque held over the control period that
  *ended* at this state (zeros for the first state), so effort x velocity is the
  motor's power. ``torso`` is the torso's angle from the horizontal, the joint from the
  base frame (which keeps the fixed frame's orientation) to the torso; effort 0 (no
  motor acts on it alone). ``header.frame_id``: :data:`BASE_FRAME`.
* ``/base_pose`` (``geometry_msgs/PoseStamped``, frame :data:`FIXED_FRAME`) and
  ``/base_twist`` (``geometry_msgs/TwistStamped``, frame :data:`BASE_FRAME`, whose
  axes are the fixed frame's): the floating base, the hip point, at (hip_x, 0, hip_y)
  with identity orientation (nav_msgs/Odometry, which would carry both, is not
  installed). All three carry the same stamp as the ``/biped_state`` they mirror.

Motor names in ``EffortCommand.name``: ``uvg_ros.model.names.MOTOR_NAMES``, the
coordinates the four motors drive (``BipedModel.actuation`` column order).
A hip motor acts between torso and femur; its torque enters q as ``B`` says.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uvg_ros.model.names import MOTOR_NAMES, TORSO

#: The fixed frame of all geometry the simulator publishes (REP 105's world-fixed
#: ``odom``): x along the ground in the walking direction, z along the ground normal (the
#: model's y), y out of the walking plane.
FIXED_FRAME = "odom"
#: The floating base's frame: at the hip point, with the fixed frame's axes.
BASE_FRAME = "hip"
#: The joint of /joint_states besides the motors' (active biped only).
TORSO_JOINT = "torso"


@dataclass(frozen=True)
class Topic:
    name: str
    type: str          # ROS 2 type name, package/msg/Type
    publisher: str     # node that publishes it
    subscribers: str   # nodes that subscribe (besides the recorder)
    rate: str          # how often, in words
    depth: int = 1000  # keep-last: a reader starved ~1 s at 1 kHz (a loaded machine) loses none
    latched: bool = False  # transient local
    recorded: bool = True  # the recorder's default topics (/biped_state: its batches are)

    @property
    def package(self) -> str:
        return self.type.split("/")[0]

    @property
    def type_name(self) -> str:
        return self.type.split("/")[-1]


#: How often the standard views of the state come (biped_sim's views_period).
VIEWS_RATE = "every views_period s of sim time (50 Hz), after its /biped_state"
BIPED_STATE = Topic("/biped_state", "uvg_ros_msgs/msg/BipedState", "biped_sim",
                    "controller", "one per control period (lockstep: per reply), with the "
                    "torques held since the state before (after limits); the first re-sent "
                    "until answered", recorded=False)
BIPED_STATE_BATCH = Topic("/biped_state_batch", "uvg_ros_msgs/msg/BipedStateBatch",
                          "biped_sim", "cot_monitor",
                          "every state_batch states (20: 50 Hz at 1 kHz) and at the run's "
                          "end: each /biped_state once, in order")
JOINT_STATES = Topic("/joint_states", "sensor_msgs/msg/JointState", "biped_sim",
                     "live_view, Foxglove / RViz", VIEWS_RATE)
BASE_POSE = Topic("/base_pose", "geometry_msgs/msg/PoseStamped", "biped_sim",
                  "live_view, Foxglove / RViz", VIEWS_RATE)
BASE_TWIST = Topic("/base_twist", "geometry_msgs/msg/TwistStamped", "biped_sim",
                   "Foxglove / RViz", VIEWS_RATE)
#: Not recorded by default: every state in /biped_state_batch carries the torques held
#: over the period before it (after limits), so the bag has each applied command; a
#: second reader of every command cost the controller's reply, on the loop's path, ~5 %
#: of lockstep throughput (docs/perf/ros_graph_2026-12.md). The recorder's ``topics`` can add it.
EFFORT_COMMAND = Topic("/effort_command", "uvg_ros_msgs/msg/EffortCommand", "controller",
                       "biped_sim", "one per biped state received", recorded=False)
#: Recordings made before the torques held rode in /biped_state (its ``effort``) carry them
#: here, one message per control period; ``uvg-ros analyze`` still reads them.
LEGACY_APPLIED_EFFORT = "/applied_effort"
CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock", "biped_sim", "nodes with use_sim_time",
              "one per control period")
GAIT_EVENTS = Topic("/gait_events", "uvg_ros_msgs/msg/GaitEvent", "biped_sim",
                    "cot_monitor, uvg-ros run", "one per heelstrike, one at the run's end")
SIM_STATUS = Topic("/sim_status", "uvg_ros_msgs/msg/SimStatus", "biped_sim", "uvg-ros run",
                   "every status_period s (wall) and once, final, at the end", depth=1,
                   latched=True)
MARKERS = Topic("/biped_markers", "visualization_msgs/msg/MarkerArray", "biped_sim",
                "Foxglove / RViz", "every marker_period s of sim time", depth=10)
COT_REPORT = Topic("/cot_report", "uvg_ros_msgs/msg/CotReport", "cot_monitor", "uvg-ros run",
                   "one per completed step", depth=10, latched=True)
#: The link frames (``uvg_ros.model.frames``: odom -> hip -> torso, femurs, tibias, feet)
#: with the views, stamped as /joint_states: Foxglove's and RViz's 3D views of the robot.
TF = Topic("/tf", "tf2_msgs/msg/TFMessage", "biped_sim", "live_view, Foxglove / RViz",
           VIEWS_RATE)
#: The design's URDF (``uvg_ros.model.urdf``), once, latched (as robot_state_publisher's):
#: a viewer that comes late, or a bag, still gets it.
ROBOT_DESCRIPTION = Topic("/robot_description", "std_msgs/msg/String", "biped_sim",
                          "live_view, Foxglove / RViz", "once, at the start", depth=1,
                          latched=True)
DIAGNOSTICS = Topic("/controller_diagnostics", "uvg_ros_msgs/msg/ControllerDiagnostics",
                    "controller", "-", "one per controller update")
#: The operator's commands (``uvg_ros_msgs/WalkCommand``: a speed, or stop) and the mode
#: manager's decisions on them (``uvg_ros_msgs/ModeChange``: switches, speed changes,
#: refusals). Both latched, deep enough for a run's whole history: a recorder or viewer
#: that comes late still gets every command and every mode, the current one last.
WALK_COMMAND = Topic("/walk_command", "uvg_ros_msgs/msg/WalkCommand", "walk_commander",
                     "mode_manager", "one per command (at its sim time)", depth=100,
                     latched=True)
MODE_CHANGE = Topic("/mode_change", "uvg_ros_msgs/msg/ModeChange", "mode_manager",
                    "live_view, uvg-ros analyze", "one at the start and one per decision "
                    "(switch, speed change or refusal)", depth=100, latched=True)

#: The hardware profile's sensors (``ros.sensor_wire``): what biped_sim publishes instead
#: of /biped_state when it stands in for a robot, all three with the state's stamp, and
#: what the state_estimator turns into /biped_state for the controller.
SENSOR_RATE = "hardware profile: one per control period, with the state's stamp"
SENSOR_JOINTS = Topic("/sensors/joint_encoders", "sensor_msgs/msg/JointState", "biped_sim",
                      "state_estimator", SENSOR_RATE)
SENSOR_IMU = Topic("/sensors/imu", "sensor_msgs/msg/Imu", "biped_sim", "state_estimator",
                   SENSOR_RATE)
SENSOR_CONTACTS = Topic("/sensors/foot_contacts", "uvg_ros_msgs/msg/FootContacts",
                        "biped_sim", "state_estimator", SENSOR_RATE)
SENSORS = (SENSOR_JOINTS, SENSOR_IMU, SENSOR_CONTACTS)

ALL = (BIPED_STATE, BIPED_STATE_BATCH, JOINT_STATES, BASE_POSE, BASE_TWIST, EFFORT_COMMAND,
       CLOCK, GAIT_EVENTS, SIM_STATUS, MARKERS, COT_REPORT, DIAGNOSTICS, TF,
       ROBOT_DESCRIPTION, WALK_COMMAND, MODE_CHANGE, *SENSORS)
BY_NAME = {t.name: t for t in ALL}


def markdown_table() -> str:
    """The topic map as a Markdown table (README)."""
    rows = ["| topic | type | publisher | subscribers | QoS | rate |",
            "| --- | --- | --- | --- | --- | --- |"]
    for t in ALL:
        qos = f"reliable, keep last {t.depth}" + (", transient local" if t.latched else "")
        readers = f"{t.subscribers}, recorder" if t.recorded else t.subscribers
        rows.append(f"| `{t.name}` | `{t.type}` | {t.publisher} | {readers} "
                    f"| {qos} | {t.rate} |")
    return "\n".join(rows)


def joint_names(n: int) -> list[str]:
    """/joint_states names for a model of ``n`` coordinates: the motors, then the torso
    (on the active biped, n = 7)."""
    return [*MOTOR_NAMES, *([TORSO_JOINT] if n > TORSO else [])]


def joint_view(actuation, q, dq, tau) -> tuple[list[float], list[float], list[float]]:
    """(position, velocity, effort) of /joint_states (:func:`joint_names` order) for the
    state (q, dq) and the motor torques ``tau`` held up to it; ``actuation`` is the
    model's B (n x 4), whose transpose maps q and dq to the motor joints."""
    B = np.asarray(actuation, float)
    q, dq = np.asarray(q, float), np.asarray(dq, float)
    position, velocity = (B.T @ q).tolist(), (B.T @ dq).tolist()
    effort = [float(x) for x in tau]
    if len(q) > TORSO:
        position.append(float(q[TORSO]))
        velocity.append(float(dq[TORSO]))
        effort.append(0.0)
    return position, velocity, effort
