"""ControllerNode: any library controller (``uvg_ros.sim.controller.Controller``) as a
ROS 2 node; the UVG and NMPC nodes and the graph tests' stand-in subclass it.

What every controller node does the same way lives here: answer each ``/biped_state``
message (the full hybrid state: floating base, joints, stance leg) with an
``/effort_command`` whose ``header.stamp`` echoes the state's stamp and whose
``state_seq`` counts the distinct states answered (0-based); answer a re-sent state
(same stamp) with the same command again; give a state it cannot act on (names missing,
arrays of another length than the names, non-finite values or torques, a ``UvgError`` of
the controller) no answer, count it and log it; publish ``/controller_diagnostics``
every ``diagnostics_every``-th update. A subclass says which parameters it declares
(``PARAMS``), builds the model and the library controller from their values (``build``)
and, if it reports diagnostics, what one update reports (``diagnostics``).
"""

from __future__ import annotations

import time

import numpy as np
from rclpy.node import Node
from uvg_ros_msgs.msg import BipedState, ControllerDiagnostics, EffortCommand

from uvg_ros.errors import UvgError
from uvg_ros.model import params as biped_params
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.finite import all_finite
from uvg_ros.model.names import MOTOR_NAMES
from uvg_ros.ros import topics
from uvg_ros.ros.fixed_layout import FixedLayout
from uvg_ros.ros.nodes import parameters, wire
from uvg_ros.ros.nodes.common import EXIT_OK, qos
from uvg_ros.ros.nodes.parameters import declare
from uvg_ros.ros.nodes.wire import COMMAND_FIELDS, StateReader
from uvg_ros.sim.controller import Controller, State

#: The controller's /biped_state queue: the newest state only.
STATE_DEPTH = 1


class ControllerNode(Node):
    """``NAME``: node name; ``LABEL``: the ``controller`` field of its messages;
    ``PARAMS``: its node_params table. ``diagnostics_every`` comes from the parameter of
    that name (a node without it publishes no diagnostics)."""

    NAME = ""
    LABEL = ""
    PARAMS: tuple = ()

    def __init__(self):
        super().__init__(self.NAME)
        self.values = declare(self, self.PARAMS)
        self.model, self.controller = self.build(self.values)
        self.read_state = StateReader(self.model, raw=True)
        self.diagnostics_every = self.values.get("diagnostics_every", 0)
        self.realtime_priority = self.values.get("realtime_priority", 0)  # for process.run
        self.sched_slice_us = self.values.get("sched_slice_us", 0)  # for process.run
        self.finished = False
        self.exit_code = EXIT_OK
        self.updates = 0     # updates that reported diagnostics
        self.answered = 0    # distinct states answered
        self.failures = 0    # states left without a command
        self.last: tuple | None = None  # (stamp sec, nanosec), the reply sent for it
        # the replies' fixed layout, refilled for each (``self.last`` keeps the bytes for
        # a re-sent state, which is always the newest)
        self.command = FixedLayout(wire.command_template(self.LABEL), COMMAND_FIELDS)
        self.command_views = [self.command.view(f) for f in COMMAND_FIELDS]
        self.pub_command = self.create_publisher(EffortCommand, topics.EFFORT_COMMAND.name,
                                                 qos(topics.EFFORT_COMMAND))
        self.pub_diag = self.create_publisher(ControllerDiagnostics, topics.DIAGNOSTICS.name,
                                              qos(topics.DIAGNOSTICS))
        # Subscribing to the states last, once the command's listeners are matched,
        # makes the simulator's own wait for /biped_state subscribers wait for them too.
        self.wait_for = parameters.parse_wait_for(
            self.NAME, self.values.get("wait_for_subscribers", []),
            (self.pub_command, self.pub_diag))
        self.wait_timer = self.create_timer(0.02, self.subscribe_when_ready)
        self.subscribe_when_ready()

    def subscribe_when_ready(self):
        if self.wait_timer is None or not parameters.subscribers_ready(self.wait_for):
            return
        self.destroy_timer(self.wait_timer)
        self.wait_timer = None
        # Keep only the newest state: a controller that fell behind (a busy core) must
        # answer the state the simulator is at, not a backlog. With a deep queue it
        # answered states up to 260 periods old in a 1 kHz realtime run, whose torques
        # the simulator then held, and the biped fell. Lockstep has one state in flight.
        self.create_subscription(BipedState, topics.BIPED_STATE.name, self.on_state,
                                 qos(topics.BIPED_STATE, depth=STATE_DEPTH), raw=True)

    # ------------------------------------------------------------------ subclass hooks
    def build(self, values: dict) -> tuple[BipedModel, Controller]:
        """The model and the library controller, from the declared parameter values."""
        raise NotImplementedError

    def diagnostics(self, error: UvgError | None, solve_time: float) -> dict | None:
        """ControllerDiagnostics fields of the call just made (``solve_time`` s, wall;
        ``error`` when it gave no command), or None when the call was no update."""
        return None

    def load_biped(self, values: dict):
        """The design (``uvg_ros.model.params``) named by the ``biped_file`` parameter."""
        return biped_params.load(parameters.data_file(self.NAME, values["biped_file"],
                                                  "biped_file"))

    def summary(self) -> str:
        """What the stop message adds after the counts."""
        return ""

    # ------------------------------------------------------------------ callbacks
    def on_state(self, data: bytes | BipedState):
        """A state (CDR bytes from the subscription, or a BipedState) -> its command."""
        fields = self.read_state.fields(data)
        stamp = fields[0]
        if self.last is not None and self.last[0] == stamp:
            self.pub_command.publish(self.last[1])  # a re-sent state: same answer
            return
        start = time.perf_counter()
        try:
            tau = self.torques(self.read_state.state(fields))
        except UvgError as err:
            self.failures += 1
            self.get_logger().error(f"no command for this state: {err}",
                                    throttle_duration_sec=1.0)
            self.publish_diagnostics(stamp, self.diagnostics(err, time.perf_counter() - start))
            return
        self.reply(stamp, tau)
        self.publish_diagnostics(stamp, self.diagnostics(None, time.perf_counter() - start))

    def torques(self, state: State) -> np.ndarray:
        """The controller's torques (4,) N m for ``state``, checked finite."""
        tau = np.asarray(self.controller.torques(state), float)
        if tau.shape != (len(MOTOR_NAMES),) or not all_finite(tau):
            raise UvgError(f"{self.LABEL} returned {tau!r}")
        return tau

    def reply(self, stamp: tuple[int, int], tau: np.ndarray):
        """Send ``tau`` as the answer to the state of ``stamp`` (sec, nanosec), and keep
        it for a re-send."""
        sec, nanosec, state_seq, effort = self.command_views
        sec[0], nanosec[0] = stamp
        state_seq[0] = self.answered
        effort[:] = tau
        reply = self.command.bytes()
        self.pub_command.publish(reply)
        self.answered += 1
        self.last = (stamp, reply)

    def publish_diagnostics(self, stamp: tuple[int, int], fields: dict | None):
        if fields is None:
            return
        self.updates += 1
        every = self.diagnostics_every
        if not every or self.updates % every:
            return
        diag = ControllerDiagnostics(controller=self.LABEL, **{
            "cost": 0.0, "tracking_error": 0.0, "fallback_count": 0,
            "update_count": self.updates, **fields})
        diag.header.stamp.sec, diag.header.stamp.nanosec = stamp
        self.pub_diag.publish(diag)

    def close(self, reason: str, spin=None):
        extra = self.summary()
        counts = f"{self.answered} states answered, {self.failures} without a command"
        self.get_logger().info(f"stopping ({reason}): {counts}" + (f"; {extra}" if extra
                                                                    else ""))
