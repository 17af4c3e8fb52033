"""The loop's messages on the wire: the fields that change from one /biped_state or
/effort_command to the next, templates of the messages as the stack sends them, and
readers of a raw subscription's CDR bytes through fixed layouts (``LayoutReader``;
``StateReader``, which checks every state).
"""

from __future__ import annotations

import math

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from uvg_ros_msgs.msg import BipedState, EffortCommand

from uvg_ros.errors import UvgError
from uvg_ros.model.finite import all_finite
from uvg_ros.model.names import MOTOR_NAMES, coordinate_names
from uvg_ros.ros.fixed_layout import FixedLayout, LayoutError
from uvg_ros.ros.topics import FIXED_FRAME
from uvg_ros.sim.controller import State

#: The numeric fields of /biped_state that change from one state to the next (the
#: simulator's FixedLayout and the controllers' readers of it).
STATE_FIELDS = ("header.stamp.sec", "header.stamp.nanosec", "seq", "stance_leg", "position",
                "velocity", "effort", "effort_stamp.sec", "effort_stamp.nanosec")


def state_template(n: int, held: bool = True) -> BipedState:
    """A /biped_state message as biped_sim sends it (names of ``n`` coordinates, the
    fixed frame; with ``held``, the motor names and their torques; numbers 0): the
    layouts its writer and its readers share. The first state holds no torques."""
    motors = list(MOTOR_NAMES) if held else []
    msg = BipedState(name=list(coordinate_names(n)), position=[0.0] * n,
                     velocity=[0.0] * n, effort_name=motors, effort=[0.0] * len(motors))
    msg.header.frame_id = FIXED_FRAME
    return msg


def command_template(label: str) -> EffortCommand:
    """An /effort_command as the controller labelled ``label`` sends it."""
    return EffortCommand(name=list(MOTOR_NAMES), effort=[0.0] * len(MOTOR_NAMES),
                         controller=label)


#: The numeric fields of /effort_command that change from one command to the next.
COMMAND_FIELDS = ("header.stamp.sec", "header.stamp.nanosec", "state_seq", "effort")
#: Fixed layouts a reader of serialised messages keeps (one per message size): the
#: simulator's first state (no torques yet) and every later one are two.
READER_LAYOUTS = 4


class LayoutReader:
    """Serialised messages of ``msg_type`` (a raw subscription's bytes), read through a
    ``FixedLayout`` (of ``fields``) of an earlier message of the same shape where one
    matches, deserialised where none does: the first of each shape (which then gives
    its layout, READER_LAYOUTS at most) and any message whose strings differ.
    ``read(data)`` returns ``(layout, None)`` when a layout matches, else
    ``(None, message)``; a message object passes through as ``(None, data)``.
    ``learn(msg)`` makes the layout of a message expected later now: making one takes
    a few ms, which in a realtime run at 1 kHz cost 5 deadlines when the first
    messages of the loop taught the layouts. ``stamp(layout, data)``: the header stamp
    (sec, nanosec) through the layout."""

    def __init__(self, msg_type, fields):
        self.msg_type, self.fields = msg_type, tuple(fields)
        self._layouts: dict[int, FixedLayout | None] = {}  # by size; None: none possible

    def read(self, data) -> tuple:
        if not isinstance(data, bytes):
            return None, data
        layout = self._layouts.get(len(data))
        if layout is not None and layout.matches(data):
            return layout, None
        msg = deserialize_message(data, self.msg_type)
        self._learn(msg, len(data))
        return None, msg

    def learn(self, msg):
        self._learn(msg, len(serialize_message(msg)))

    def _learn(self, msg, size: int):
        if size in self._layouts or len(self._layouts) >= READER_LAYOUTS:
            return
        try:
            layout = FixedLayout(msg, self.fields)
            layout.prepare_reading()
        except LayoutError:  # e.g. a sequence too short for a field: stays slow
            layout = None
        self._layouts[size] = layout

    @staticmethod
    def stamp(layout: FixedLayout, data: bytes) -> tuple[int, int]:
        return (layout.unpack(data, "<i", "header.stamp.sec"),
                layout.unpack(data, "<I", "header.stamp.nanosec"))


class StateReader:
    """BipedState (``/biped_state``) -> library State, for the coordinates of ``model``.
    Every message is checked (array lengths, finite values, the stance leg), not only
    the first of a name list, so a short array, a NaN or a stance leg of 0 is a UvgError,
    not a crash or a NaN torque.

    ``fields(data)`` takes a BipedState or its CDR bytes (a raw subscription's, read
    through a ``LayoutReader``) and returns (stamp (sec, nanosec), names, position,
    velocity, stance_leg); ``state(fields)`` checks them and makes the State;
    calling the reader on a message or its bytes does both. ``raw``: a reader of a raw
    subscription, which makes the layouts of the simulator's two state shapes (without
    and with held torques) before any state comes."""

    def __init__(self, model, raw: bool = False):
        self.names = list(coordinate_names(model.n))
        self._index: list | None = None  # None: the names in our order
        self._key: list | None = None
        self._raw = LayoutReader(BipedState, STATE_FIELDS)
        for held in (False, True) if raw else ():
            self._raw.learn(state_template(model.n, held))

    def fields(self, data) -> tuple:
        layout, msg = self._raw.read(data)
        if layout is not None:
            return (LayoutReader.stamp(layout, data), layout.template.name,
                    layout.read(data, "position"), layout.read(data, "velocity"),
                    layout.unpack(data, "<B", "stance_leg"))
        return ((msg.header.stamp.sec, msg.header.stamp.nanosec), msg.name, msg.position,
                msg.velocity, msg.stance_leg)

    def __call__(self, msg) -> State:
        return self.state(self.fields(msg))

    def state(self, fields) -> State:
        (sec, nanosec), key, pos, vel, stance = fields
        pos, vel = np.array(pos, float), np.array(vel, float)
        if len(pos) != len(key) or len(vel) != len(key):
            raise UvgError(f"biped state has {len(key)} names but {len(pos)} positions and "
                           f"{len(vel)} velocities")
        if not (all_finite(pos) and all_finite(vel)):
            bad = [f"{n} {kind} {x}" for kind, values in (("position", pos), ("velocity", vel))
                   for n, x in zip(key, values.tolist(), strict=True) if not math.isfinite(x)]
            raise UvgError(f"biped state holds non-finite values: {', '.join(bad)}")
        if key != self._key:
            missing = [n for n in self.names if n not in key]
            if missing:
                raise UvgError(f"biped state lacks {missing}")
            index = [key.index(n) for n in self.names]
            self._index = None if index == list(range(len(key))) else index
            self._key = list(key)
        if stance not in (1, 2):
            raise UvgError(f"stance_leg {stance} is not 1 or 2")
        t = sec + 1e-9 * nanosec
        if self._index is not None:
            pos, vel = pos[self._index], vel[self._index]
        return State(t, pos, vel, int(stance))
