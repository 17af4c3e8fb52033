"""The topic map of the stack: names, types, QoS and what travels on each (no rclpy here).

One table serves the nodes (which build their QoS profiles from it), the recorder
(which topics to record by default, with which type), the bag analysis and the README.

QoS in plain words: every topic is *reliable*, history *keep last* with the depth
given; ``latched`` topics are *transient local* (a late subscriber gets the last
message), all others *volatile*.

Joint-state convention on ``/joint_states`` (``sensor_msgs/JointState``):

* ``name``: the model's generalised coordinates, ``uvg_ros.model.names.coordinate_names``
  (``hip_x, hip_y, leg1_hip, leg1_knee, leg2_hip, leg2_knee[, torso]``), then the
  discrete entry ``stance_leg`` (position 1.0 or 2.0, velocity and effort 0), so a state
  is complete in one message (a controller needs the stance leg with q and dq);
* ``position`` q (m, rad), ``velocity`` dq (m/s, rad/s);
* ``effort``: the generalised forces ``B tau`` (N, N m) of the motor torques held over
  the control period that *ended* at this state (zeros for the first state);
* ``header.stamp``: simulation time of the state (ns), unique per state: it is the
  key a controller echoes in ``EffortCommand.header.stamp``.

Motor names in ``EffortCommand.name``: ``uvg_ros.model.names.MOTOR_NAMES``, the
coordinates the four motors drive (``BipedModel.actuation`` column order).
A hip motor acts between torso and femur; its torque enters q as ``B`` says.
"""

from __future__ import annotations

from dataclasses import dataclass

#: The discrete entry appended to the coordinates in every JointState.
STANCE_NAME = "stance_leg"
#: Frame of all geometry the simulator publishes: x along the ground in the walking
#: direction, z along the ground normal (the model's y), y out of the walking plane.
GROUND_FRAME = "ground"


@dataclass(frozen=True)
class Topic:
    name: str
    type: str          # ROS 2 type name, package/msg/Type
    publisher: str     # node that publishes it
    subscribers: str   # nodes that subscribe (besides the recorder)
    rate: str          # how often, in words
    depth: int = 100   # keep-last history depth
    latched: bool = False  # transient local

    @property
    def package(self) -> str:
        return self.type.split("/")[0]

    @property
    def type_name(self) -> str:
        return self.type.split("/")[-1]


JOINT_STATES = Topic("/joint_states", "sensor_msgs/msg/JointState", "biped_sim",
                     "controller, cot_monitor", "one per control period (lockstep: per reply)")
EFFORT_COMMAND = Topic("/effort_command", "uvg_ros_msgs/msg/EffortCommand", "controller",
                       "biped_sim", "one per joint state received")
APPLIED_EFFORT = Topic("/applied_effort", "uvg_ros_msgs/msg/EffortCommand", "biped_sim",
                       "cot_monitor", "one per control period: the torques actually held "
                       "(after limits), stamped with the state they start from")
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
DIAGNOSTICS = Topic("/controller_diagnostics", "uvg_ros_msgs/msg/ControllerDiagnostics",
                    "controller", "-", "one per controller update")

ALL = (JOINT_STATES, EFFORT_COMMAND, APPLIED_EFFORT, CLOCK, GAIT_EVENTS, SIM_STATUS, MARKERS,
       COT_REPORT, DIAGNOSTICS)
BY_NAME = {t.name: t for t in ALL}


def markdown_table() -> str:
    """The topic map as a Markdown table (README)."""
    rows = ["| topic | type | publisher | subscribers | QoS | rate |",
            "| --- | --- | --- | --- | --- | --- |"]
    for t in ALL:
        qos = f"reliable, keep last {t.depth}" + (", transient local" if t.latched else "")
        rows.append(f"| `{t.name}` | `{t.type}` | {t.publisher} | {t.subscribers}, recorder "
                    f"| {qos} | {t.rate} |")
    return "\n".join(rows)
