"""The live view's Foxglove side (no rclpy): a WebSocket server and the layout.

``LiveServer`` serves Foxglove's WebSocket protocol (foxglove-sdk) on 127.0.0.1 only,
one channel per forwarded topic, each as the recording holds it: the topic's name,
schema ``ros2msg`` (the type's ``.msg`` text with its dependencies,
``uvg_ros.ros.bag.message_definition``) and CDR messages forwarded byte for byte. So
one layout (:func:`layout`, checked in as ``config/foxglove/uvg_live.json``) serves a
live run and its bag alike: the stick figure (``/biped_markers``) and the floating base
(``/base_pose``) in one 3D panel, the design's URDF (``/robot_description``) posed by
``/tf`` in another (fixed frame ``odom``, following ``hip``), joint angles and motor
torques (``/joint_states`` positions and efforts: the motor joints and the torso), COT
(``/cot_report``) and the run's status (``/sim_status``).

Viewers: the WebSocket subprotocol is foxglove-sdk's, ``foxglove.sdk.v1`` (and
``foxglove.sdk.v1.1``); the SDK has no option to accept the older name of the same
protocol, ``foxglove.websocket.v1``, and answers a client that offers only that one with
HTTP 400. Current Foxglove (the app that foxglove_bridge 3.x serves) offers the new name;
Lichtblick does from its releases after December 2025 (lichtblick-suite/lichtblick#819,
which offers both names); older Lichtblick and Foxglove Studio releases, and clients
that offer only ``foxglove.websocket.v1``, cannot connect: open the run's bag instead.

    python -m uvg_ros.ros.live > config/foxglove/uvg_live.json   # rewrite the layout
"""

from __future__ import annotations

import json

import foxglove
import foxglove.layouts as fl
from foxglove.websocket import ServerListener

from uvg_ros.errors import UvgError
from uvg_ros.model.names import COORDINATES, MOTOR_NAMES
from uvg_ros.ros import topics
from uvg_ros.ros.bag import message_definition
from uvg_ros.ros.run_description import LIVE_HOST

#: The WebSocket subprotocols a client must offer one of (foxglove-sdk's; see above).
SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.sdk.v1.1")
#: What the live view forwards, in layout order.
FORWARDED = (topics.MARKERS, topics.JOINT_STATES, topics.BASE_POSE, topics.COT_REPORT,
             topics.SIM_STATUS, topics.TF, topics.ROBOT_DESCRIPTION, topics.MODE_CHANGE)
#: Joints plotted, by index into /joint_states (topics.joint_names: the motor joints,
#: then the torso of the active biped).
JOINT_INDEX = {name: i for i, name in enumerate(topics.joint_names(len(COORDINATES)))}


class _Latched(ServerListener):
    """The server's listener: a client that subscribes to a latched topic (the map's
    transient local ones: /robot_description, /sim_status, /cot_report) gets its last
    message at once, as a ROS subscriber of such a topic would; /robot_description comes
    once, at the run's start, before most viewers connect."""

    def __init__(self, server: LiveServer):
        self.server = server

    def on_subscribe(self, client, channel) -> None:
        last = self.server.latched.get(channel.topic)
        if last is not None:
            self.server.channels[channel.topic].log(last[0], log_time=last[1],
                                                    sink_id=None)


class LiveServer:
    """A Foxglove WebSocket server on ``LIVE_HOST``:``port`` with a channel per topic
    of ``FORWARDED``. ``forward(topic, cdr, log_time_ns)`` sends one message to every
    connected client (none: dropped, at no cost); the last of each latched topic goes
    again to a client that subscribes later."""

    def __init__(self, port: int, name: str = "uvg_ros live view"):
        self.context = foxglove.Context()  # this server's channels only, no other sink
        self.latched: dict[str, tuple[bytes, int]] = {}
        try:
            self.server = foxglove.start_server(name=name, host=LIVE_HOST, port=port,
                                                context=self.context,
                                                server_listener=_Latched(self))
        except Exception as err:  # noqa: BLE001 (the SDK raises plain RuntimeError)
            raise UvgError(f"cannot serve the live view on {LIVE_HOST}:{port}: {err}") \
                from None
        self.channels = {
            t.name: foxglove.Channel(t.name, message_encoding="cdr", context=self.context,
                                     schema=foxglove.Schema(
                                         name=t.type, encoding="ros2msg",
                                         data=message_definition(t.type).encode()))
            for t in FORWARDED}

    @property
    def port(self) -> int:
        return self.server.port

    def forward(self, topic: str, data: bytes, log_time: int):
        """One CDR message of ``topic``, ``log_time`` in ns (wall, as the recorder's)."""
        if topics.BY_NAME[topic].latched:
            self.latched[topic] = (bytes(data), int(log_time))
        self.channels[topic].log(data, log_time=int(log_time))

    def stop(self):
        self.server.stop()


def layout() -> fl.Layout:
    """Stick figure and the URDF robot left; joint angles, torques and COT right; status,
    the mode (the mode manager's /mode_change, by sim time) and the speed below the
    figures."""
    angles = [fl.PlotSeries(value=f"{topics.JOINT_STATES.name}.position[{i}]", label=name)
              for name, i in JOINT_INDEX.items()]
    torques = [fl.PlotSeries(value=f"{topics.JOINT_STATES.name}.effort[{i}]", label=name)
               for i, name in enumerate(MOTOR_NAMES)]
    cot = [fl.PlotSeries(value=f"{topics.COT_REPORT.name}.cumulative_cot",
                         label="cumulative COT"),
           fl.PlotSeries(value=f"{topics.COT_REPORT.name}.step_cot", label="step COT")]
    figure = fl.ThreeDeePanel(title="biped", config=fl.ThreeDeeConfig(
        fixed_frame=topics.FIXED_FRAME, follow_mode="follow-none",
        topics={topics.MARKERS.name: fl.BaseRendererRosMarkerTopicSettings(visible=True),
                topics.BASE_POSE.name: fl.BaseRendererPoseTopicSettings(visible=True)}))
    # The robot from its URDF (/robot_description) posed by /tf, in odom, the camera
    # following the hip along the walk.
    robot = fl.ThreeDeePanel(title="robot (URDF, /tf)", config=fl.ThreeDeeConfig(
        fixed_frame=topics.FIXED_FRAME, follow_tf=topics.BASE_FRAME,
        follow_mode="follow-position",
        layers={"urdf": fl.BaseRendererUrdfLayerSettings(
            instance_id="urdf", layer_id="foxglove.Urdf", label="biped URDF",
            source_type="topic", topic=topics.ROBOT_DESCRIPTION.name,
            control_mode="transforms")}))
    status = fl.RawMessagesPanel(title="status", config=fl.RawMessagesConfig(
        topic_path=topics.SIM_STATUS.name))
    mode = fl.StateTransitionsPanel(title="mode", config=fl.StateTransitionsConfig(
        paths=[fl.StateTransitionsSeries(value=f"{topics.MODE_CHANGE.name}.mode",
                                         label="mode", timestamp_method="headerStamp")],
        show_points=True))
    # the commanded speed (each decision) against each step's mean speed, by sim time
    speed = [fl.PlotSeries(value=f"{topics.MODE_CHANGE.name}.target_speed",
                           label="commanded", line_interpolation="step",
                           timestamp_method="headerStamp"),
             fl.PlotSeries(value=f"{topics.COT_REPORT.name}.speed", label="step mean",
                           timestamp_method="headerStamp")]

    def plot(title, series, unit):
        return fl.SplitItem(proportion=1, content=fl.PlotPanel(
            title=f"{title} ({unit})", config=fl.PlotConfig(paths=series, show_legend=True)))

    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(proportion=3, content=fl.SplitContainer(direction="row", items=[
                fl.SplitItem(proportion=1, content=figure),
                fl.SplitItem(proportion=1, content=robot)])),
            fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="row", items=[
                fl.SplitItem(proportion=1, content=status),
                fl.SplitItem(proportion=1, content=mode)]))])),
        fl.SplitItem(proportion=2, content=fl.SplitContainer(direction="column", items=[
            plot("joint angles", angles, "rad"), plot("motor torques", torques, "N m"),
            plot("cost of transport", cot, "1"), plot("speed", speed, "m/s")])),
    ]))


def layout_json() -> str:
    """The layout as the file holds it: indented JSON, keys sorted, one final newline."""
    return json.dumps(json.loads(layout().to_json()), indent=2, sort_keys=True) + "\n"


if __name__ == "__main__":
    print(layout_json(), end="")
