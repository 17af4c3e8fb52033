"""The messages biped_sim makes from the session's state: /biped_state as CDR bytes
written in place (``uvg_ros.ros.fixed_layout``), the batch's BipedState copies from a
ring of reused messages, the standard views for tools and the stick figure's markers.
Everything here is built once and filled in place: building these messages anew, with
rclpy's setters checking every name and value, cost tens of microseconds a period.
"""

from __future__ import annotations

from array import array

from geometry_msgs.msg import Point, PoseStamped, TransformStamped, TwistStamped
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage
from uvg_ros_msgs.msg import BipedState
from visualization_msgs.msg import Marker, MarkerArray

from uvg_ros.model.frames import link_transforms
from uvg_ros.model.names import MOTOR_NAMES, coordinate_names
from uvg_ros.model.stick import stick_points
from uvg_ros.ros import topics
from uvg_ros.ros.fixed_layout import FixedLayout
from uvg_ros.ros.nodes.common import set_time, to_time
from uvg_ros.ros.nodes.wire import STATE_FIELDS, state_template
from uvg_ros.sim.session import stamp_ns

#: Line colours (r, g, b) of the stick figure's parts.
PART_COLOURS = {"leg1": (0.2, 0.4, 1.0), "leg2": (1.0, 0.4, 0.2), "torso": (0.2, 0.8, 0.3)}


def marker_array(parts: list[str], points: dict[str, int]) -> MarkerArray:
    """/biped_markers' message: a line strip per part (``points[part]`` points, as
    ``stick_points`` gives them) and the ground, 4 m long; stamps and point coordinates
    are filled in at each publish (``StateMessages.markers``)."""
    markers = MarkerArray()
    for i, part in enumerate(parts):
        m = Marker()
        m.header.frame_id = topics.FIXED_FRAME
        m.ns, m.id, m.type, m.action = "biped", i, Marker.LINE_STRIP, Marker.ADD
        m.pose.orientation.w = 1.0
        m.scale.x = 0.02
        m.color.r, m.color.g, m.color.b = PART_COLOURS[part]
        m.color.a = 1.0
        m.points = [Point() for _ in range(points[part])]
        markers.markers.append(m)
    ground = Marker()
    ground.header.frame_id = topics.FIXED_FRAME
    ground.ns, ground.id, ground.type = "ground", 0, Marker.LINE_STRIP
    ground.pose.orientation.w = 1.0
    ground.scale.x = 0.01
    ground.color.r = ground.color.g = ground.color.b = 0.5
    ground.color.a = 1.0
    ground.points = [Point(), Point()]
    markers.markers.append(ground)
    return markers


class StateMessages:
    """The messages of a state of ``model``'s biped; ``ring`` reused BipedStates (a
    message is reused only after ``ring - 1`` states after it, by which time the batch
    holding it has gone out: a batch holds at most ``ring - 1``)."""

    def __init__(self, model, ring: int):
        self.model = model
        self.ring = [BipedState(name=list(coordinate_names(model.n))) for _ in range(ring)]
        for msg in self.ring:
            msg.header.frame_id = topics.FIXED_FRAME
        self.ring_next = 0
        # the first state's layout (no torques held yet) too, so that the one-off ~2 ms
        # of the first publish of bytes falls before the run, not on its first tick
        self.wires = {held: FixedLayout(state_template(model.n, held), STATE_FIELDS)
                      for held in (False, True)}
        self.wire_views = {held: [wire.view(f) for f in STATE_FIELDS]
                           for held, wire in self.wires.items()}
        self.joint_names = topics.joint_names(model.n)
        self._tf: TFMessage | None = None  # /tf, updated in place (frames)
        self._markers: MarkerArray | None = None  # built at the first, then updated

    def message(self, state, seq: int, held) -> BipedState:
        """``state`` as a BipedState (stamp: its simulated time) with ``held`` = (stamp
        ns, tau) the torques held since the state before (None before the first period):
        the batch's copy, filled off the controller's path."""
        msg = self.ring[self.ring_next]
        self.ring_next = (self.ring_next + 1) % len(self.ring)
        msg.seq = seq
        msg.stance_leg = int(state.stance)
        msg.position = array("d", state.q.tobytes())  # bytes: no per-value check
        msg.velocity = array("d", state.dq.tobytes())
        set_time(msg.header.stamp, stamp_ns(state.t))
        if held is not None:
            if not msg.effort_name:
                msg.effort_name = MOTOR_NAMES
            msg.effort = array("d", held[1].tobytes())
            set_time(msg.effort_stamp, held[0])
        return msg

    def encoded(self, state, seq: int, held) -> tuple[bytes, int]:
        """``state`` as /biped_state sends it, and its stamp (ns): the CDR bytes of the
        layout (by whether torques are held: the first state holds none) with this
        state's numbers written in; the message ``message`` builds, without converting
        a message object."""
        stamp = stamp_ns(state.t)
        has_held = held is not None
        sec, nanosec, seq_v, stance, position, velocity, effort, held_sec, held_nanosec = (
            self.wire_views[has_held])
        sec[0], nanosec[0] = divmod(stamp, 1_000_000_000)
        seq_v[0] = seq
        stance[0] = state.stance
        position[:] = state.q
        velocity[:] = state.dq
        if has_held:
            effort[:] = held[1]
            held_sec[0], held_nanosec[0] = divmod(held[0], 1_000_000_000)
        return self.wires[has_held].bytes(), stamp

    def views(self, state, stamp, tau) -> tuple[JointState, PoseStamped, TwistStamped]:
        """``state`` as standard messages for tools: /joint_states (motor joints and
        torso, the motor torques ``tau`` held up to it), /base_pose, /base_twist (the
        hip), each with ``stamp``."""
        joints = JointState(name=self.joint_names)
        joints.position, joints.velocity, joints.effort = topics.joint_view(
            self.model.actuation, state.q, state.dq, tau)
        joints.header.stamp, joints.header.frame_id = stamp, topics.BASE_FRAME
        x, y = float(state.q[0]), float(state.q[1])
        pose = PoseStamped()
        pose.header.stamp, pose.header.frame_id = stamp, topics.FIXED_FRAME
        pose.pose.position.x, pose.pose.position.z = x, y
        pose.pose.orientation.w = 1.0
        twist = TwistStamped()
        twist.header.stamp, twist.header.frame_id = stamp, topics.BASE_FRAME
        twist.twist.linear.x, twist.twist.linear.z = float(state.dq[0]), float(state.dq[1])
        return joints, pose, twist

    def frames(self, state, stamp) -> TFMessage:
        """The link frames at ``state`` (``frames.link_transforms``), each with ``stamp``
        (its /joint_states'). Updated in place, as the markers are: building the
        transforms anew took ~4x as long (~110 us a views tick)."""
        edges = link_transforms(self.model, state.q)
        if self._tf is None:
            self._tf = TFMessage(transforms=[
                TransformStamped(child_frame_id=e.child) for e in edges])
            for t, e in zip(self._tf.transforms, edges, strict=True):
                t.header.frame_id = e.parent
        for t, e in zip(self._tf.transforms, edges, strict=True):
            t.header.stamp = stamp
            tr, rot = t.transform.translation, t.transform.rotation
            tr.x, tr.y, tr.z = e.translation
            rot.x, rot.y, rot.z, rot.w = e.rotation
        return self._tf

    def markers(self, state) -> MarkerArray:
        """The stick figure at ``state``. Updated in place: building the five Markers
        anew made a marker tick ~1 ms long in 1 kHz runs."""
        parts = stick_points(self.model, state.q)
        if self._markers is None:
            self._markers = marker_array(list(parts), {k: len(v) for k, v in parts.items()})
        stamp = to_time(stamp_ns(state.t))
        *links, ground = self._markers.markers
        for marker, pts in zip(links, parts.values(), strict=True):
            marker.header.stamp = stamp
            for point, (x, y) in zip(marker.points, pts.tolist(), strict=True):
                point.x, point.z = x, y
        ground.header.stamp = stamp
        x = float(state.q[0])
        ground.points[0].x, ground.points[1].x = x - 2.0, x + 2.0
        return self._markers
