"""Fixed-layout CDR (uvg_ros.ros.fixed_layout) and its readers in the nodes: numbers
written in place must be the message rclpy would have serialised, and a reader must
take the fast path only for a message whose strings and lengths are the template's,
so every malformed input still reaches the checks it reached as a message object."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from uvg_ros_msgs.msg import BipedState, EffortCommand

from uvg_ros.model.names import MOTOR_NAMES, coordinate_names
from uvg_ros.ros.fixed_layout import FixedLayout, LayoutError
from uvg_ros.ros.nodes.wire import (
    COMMAND_FIELDS,
    READER_LAYOUTS,
    STATE_FIELDS,
    LayoutReader,
    StateReader,
    command_template,
)

N = 7  # the kneed biped with a torso
NAMES = list(coordinate_names(N))


def state(position=None, velocity=None, effort=None, names=None, frame="odom",
          sec=3, nanosec=250_000_000, seq=41, stance=2, held=(3, 249_000_000)):
    """A BipedState as biped_sim sends it, built the ordinary way."""
    rng = np.random.default_rng(seq)
    msg = BipedState(name=list(names or NAMES), stance_leg=stance, seq=seq,
                     position=list(rng.standard_normal(N) if position is None else position),
                     velocity=list(rng.standard_normal(N) if velocity is None else velocity),
                     effort_name=list(MOTOR_NAMES),
                     effort=list(rng.standard_normal(4) if effort is None else effort))
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.effort_stamp.sec, msg.effort_stamp.nanosec = held
    return msg


def written(layout: FixedLayout, msg: BipedState) -> bytes:
    """``msg``'s numbers written into ``layout`` (as biped_sim.state_encoded does)."""
    values = {"header.stamp.sec": msg.header.stamp.sec,
              "header.stamp.nanosec": msg.header.stamp.nanosec, "seq": msg.seq,
              "stance_leg": msg.stance_leg, "position": msg.position,
              "velocity": msg.velocity, "effort": msg.effort,
              "effort_stamp.sec": msg.effort_stamp.sec,
              "effort_stamp.nanosec": msg.effort_stamp.nanosec}
    for path, value in values.items():
        layout.view(path)[:] = value
    return layout.bytes()


@pytest.fixture
def layout():
    return FixedLayout(state(np.zeros(N), np.zeros(N), np.zeros(4), sec=0, nanosec=0,
                             seq=0, stance=1, held=(0, 0)), STATE_FIELDS)


def test_numbers_written_in_place_are_the_message_rclpy_would_send(layout):
    """Random values, and the ones a bit-level slip would get wrong (signs, -0.0,
    subnormals, the largest stamps): deserialised, every field equals the message built
    the ordinary way, strings included."""
    for seq in range(20):
        msg = state(seq=seq)
        assert deserialize_message(written(layout, msg), BipedState) == msg
    edge = [-0.0, 5e-324, -1.7976931348623157e308, math.pi, 1e-300, -1.0, 0.0]
    msg = state(position=edge, velocity=edge[::-1], effort=edge[:4], sec=2**31 - 1,
                nanosec=999_999_999, seq=2**63 + 5, stance=1, held=(-2**31, 1))
    back = deserialize_message(written(layout, msg), BipedState)
    assert back == msg
    assert math.copysign(1.0, back.position[0]) == -1.0  # -0.0 kept its sign


def test_a_field_that_is_not_numeric_or_not_there_is_refused():
    template = state()
    with pytest.raises(LayoutError, match="name: sequence<string> is not numeric"):
        FixedLayout(template, ["name"])
    with pytest.raises(LayoutError, match="BipedState has no field 'pose'"):
        FixedLayout(template, ["pose"])
    with pytest.raises(LayoutError, match="header.frame_id: string is not numeric"):
        FixedLayout(template, ["header.frame_id"])


def test_matches_exactly_the_messages_with_the_templates_strings_and_lengths(layout):
    """Any numbers: a match, whatever the serialiser left in the padding. A name, the
    frame, the effort names changed at the same length, or an array one longer: none."""
    for seq in range(10):
        assert layout.matches(serialize_message(state(seq=seq)))
    other = [state(names=NAMES[:-1] + ["torsx"]), state(frame="odon"),
             state(position=np.zeros(N + 1))]
    swapped = state()
    swapped.effort_name = [MOTOR_NAMES[1], MOTOR_NAMES[0], *MOTOR_NAMES[2:]]
    other.append(swapped)
    for msg in other:
        assert not layout.matches(serialize_message(msg)), msg
    # padding: every byte the layout ignores outside the numbers changes nothing
    data = bytearray(serialize_message(state()))
    ignored = [i for i in range(layout.size)
               if not any(a <= i < b for a, b, _ in layout._fixed)
               and not any(o <= i < o + c * d.itemsize for o, c, d in layout.spans.values())]
    # alignment gaps and the strings' NUL terminators (both ignored by the deserialiser),
    # never a character of a string
    assert 0 < len(ignored) < layout.size // 4
    for text in [*NAMES, *MOTOR_NAMES, "odom"]:
        start = bytes(data).find(text.encode() + b"\0")
        assert start > 0 and not set(range(start, start + len(text))) & set(ignored), text
    for i in ignored:
        data[i] ^= 0xFF
    assert layout.matches(bytes(data))
    assert deserialize_message(bytes(data), BipedState) == state()


def test_a_reader_takes_the_fast_path_only_for_a_shape_it_has_seen():
    reader = LayoutReader(BipedState, STATE_FIELDS)
    first, again = serialize_message(state(seq=1)), serialize_message(state(seq=2))
    layout, msg = reader.read(first)
    assert layout is None and msg == state(seq=1)  # the first: deserialised, learnt
    layout, msg = reader.read(again)
    assert layout is not None and msg is None
    assert layout.read(again, "position").tolist() == state(seq=2).position.tolist()
    assert LayoutReader.stamp(layout, again) == (3, 250_000_000)
    # another name at the same size: deserialised, never read as the template's
    renamed = state(names=NAMES[:-1] + ["torsx"], seq=3)
    layout, msg = reader.read(serialize_message(renamed))
    assert layout is None and list(msg.name) == list(renamed.name)
    # shapes beyond READER_LAYOUTS stay slow (no layout built per message)
    for extra in range(READER_LAYOUTS + 2):
        reader.read(serialize_message(state(position=np.zeros(N + 1 + extra),
                                            velocity=np.zeros(N + 1 + extra))))
    assert len(reader._layouts) == READER_LAYOUTS
    # a message object passes through
    assert reader.read(renamed) == (None, renamed)


@pytest.mark.parametrize("case, change, reason", [
    ("NaN angle", dict(position=[0.0, 1.0, math.nan, 0.0, -0.2, 0.0, 0.1]),
     "biped state holds non-finite values: leg1_hip position nan"),
    ("infinite rate", dict(velocity=[0.0, 0.0, 0.0, 0.0, math.inf, 0.0, 0.0]),
     "biped state holds non-finite values: leg2_hip velocity inf"),
    ("no stance leg", dict(stance=0), "stance_leg 0 is not 1 or 2"),
    ("a name wrong", dict(names=NAMES[:-1] + ["torsx"]), "biped state lacks ['torso']"),
    ("positions short", dict(position=[0.0] * 6),
     "biped state has 7 names but 6 positions and 7 velocities"),
])
def test_bytes_and_message_objects_read_to_the_same_state_or_the_same_refusal(
        case, change, reason):
    """A raw reader knows the simulator's shape before any state (StateReader learns it
    at construction), so a bad state of that shape takes the fast path; as bytes and as
    an object: the same UvgError."""
    from types import SimpleNamespace

    from uvg_ros.errors import UvgError

    read = StateReader(SimpleNamespace(n=N), raw=True)
    good = state()
    assert read._raw.read(serialize_message(good))[0] is not None  # fast from the first
    fast = read(serialize_message(good))
    slow = read(good)
    assert (fast.t, fast.stance) == (slow.t, slow.stance) == (3.25, 2)
    assert np.array_equal(fast.q, slow.q) and np.array_equal(fast.dq, slow.dq)
    bad = state(**change)
    for data in (serialize_message(bad), bad):
        with pytest.raises(UvgError) as err:
            read(data)
        assert str(err.value) == reason


def test_a_command_read_fast_is_the_command_sent():
    """The controller's reply layout written as controller_node.reply does, read by the
    simulator's reader: the stamp and torques as sent, the names the template's."""
    labels = EffortCommand(name=list(MOTOR_NAMES), effort=[0.0] * 4, controller="uvg")
    writer = FixedLayout(labels, COMMAND_FIELDS)
    reader = LayoutReader(EffortCommand, COMMAND_FIELDS)
    sent = []
    for k, tau in enumerate(([1.0, -2.0, 3.5, 0.0], [0.25, 0.5, -0.75, 1e-9])):
        sec, nanosec, state_seq, effort = (writer.view(f) for f in COMMAND_FIELDS)
        sec[0], nanosec[0], state_seq[0], effort[:] = 7, 1_000_000 * k, k, tau
        sent.append((writer.bytes(), tau))
    for k, (data, tau) in enumerate(sent):
        layout, msg = reader.read(data)
        assert (layout is None) == (k == 0)  # the first one teaches the layout
        if layout is None:
            assert msg.effort.tolist() == tau and msg.header.stamp.nanosec == 0
        else:
            assert layout.read(data, "effort").tolist() == tau
            assert LayoutReader.stamp(layout, data) == (7, 1_000_000)
            assert layout.template.name == list(MOTOR_NAMES)


def test_the_simulators_wire_state_is_its_state_message(domain_id):
    """biped_sim's /biped_state bytes (``StateMessages.encoded``) against the message it
    keeps for the batch (``StateMessages.message``), over states of both stances with
    torques held: the same message, field for field."""
    import rclpy
    from graph_support import COMPASS

    from uvg_ros.ros.nodes.biped_sim import BipedSim
    from uvg_ros.ros.nodes.common import from_time

    rclpy.init(domain_id=domain_id, args=["--ros-args", "-p", f"biped_file:={COMPASS}",
                                          "-p", "slope_deg:=-3.0"])
    try:
        sim = BipedSim()
        sim.protocol.start()

        def encoded_and_kept():
            state, seq = sim.session.state, sim.session.counters.states_published
            return (*sim.messages.encoded(state, seq, sim.held),
                    sim.messages.message(state, seq, sim.held))

        first, stamp, kept = encoded_and_kept()  # no torques held yet: the other layout
        assert stamp == 0 and len(kept.effort) == len(kept.effort_name) == 0
        assert deserialize_message(first, BipedState) == deserialize_message(
            serialize_message(kept), BipedState)
        stances = set()
        for k in range(3000):  # the compass gait's step takes ~0.7 s: 1 kHz periods
            sim.step(np.array([0.1, -0.2, 0.3, -0.4]) * 1e-3 * math.sin(k),
                     sim.protocol.awaiting or 0)
            wire, stamp, kept = encoded_and_kept()
            sent = deserialize_message(wire, BipedState)
            assert sent == deserialize_message(serialize_message(kept), BipedState), k
            assert stamp == from_time(kept.header.stamp)
            stances.add(sent.stance_leg)
            if sim.session.finished or len(stances) == 2 and k % 50 == 0:
                break
        assert stances == {1, 2}  # a heelstrike on the way
        sim.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_the_simulator_refuses_a_bad_command_on_the_fast_path_too(domain_id):
    """Commands as the raw subscription delivers them: a good one teaches the layout;
    the next, same label and shape but a NaN, is read fast and still refused (never
    held); one with the names in another order is read the slow way and reordered."""
    import rclpy
    from graph_support import COMPASS

    from uvg_ros.ros.nodes.biped_sim import BipedSim
    from uvg_ros.ros.nodes.common import to_time

    def command(stamp, effort, names=MOTOR_NAMES):
        msg = EffortCommand(name=list(names), effort=list(effort), controller="uvg")
        msg.header.stamp = to_time(stamp)
        return serialize_message(msg)

    rclpy.init(domain_id=domain_id, args=["--ros-args", "-p", f"biped_file:={COMPASS}",
                                          "-p", "slope_deg:=-3.0"])
    try:
        sim = BipedSim()
        # the stack's controllers' command layouts are made before the loop: making one
        # at the loop's first commands cost a 1 kHz realtime run 5 deadlines
        learnt = {size for size, layout in sim.command_reader._layouts.items() if layout}
        assert learnt == {len(serialize_message(command_template(label)))
                          for label in ("uvg", "nmpc", "modes")}
        sim.get_logger = lambda: type("Quiet", (), {"warning": lambda *a, **k: None})()
        sim.protocol.start()
        sim.publish_state()
        counters = sim.session.counters
        sim.on_effort_command(command(sim.protocol.awaiting, [0.0, 0.1, 0.0, 0.2]), {})
        assert counters.commands_applied == 1
        sim.on_effort_command(command(sim.protocol.awaiting, [0.0, math.nan, 0.0, 0.0]), {})
        assert (counters.commands_applied, counters.rejected) == (1, 1)
        assert sim.command_reader._layouts  # the NaN came the fast way
        assert np.all(np.isfinite(sim.session.held))
        sim.on_effort_command(command(sim.protocol.awaiting, [1.0, 2.0, 3.0, 4.0],
                                      list(reversed(MOTOR_NAMES))), {})
        assert counters.commands_applied == 2
        assert sim.held[1].tolist() == [4.0, 3.0, 2.0, 1.0]
        sim.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_a_state_reader_knows_both_of_the_simulators_shapes_before_any_state():
    """The first state (no torques held) and every later one: both read the fast way
    from the first message on. A layout made at a message instead cost a 1 kHz
    realtime run an overrun and missed deadlines (a few ms each)."""
    from types import SimpleNamespace

    from uvg_ros.ros.nodes.wire import state_template

    assert StateReader(SimpleNamespace(n=N))._raw._layouts == {}  # not raw: none made
    read = StateReader(SimpleNamespace(n=N), raw=True)
    for held in (False, True):
        msg = state_template(N, held)
        msg.position, msg.stance_leg = list(np.arange(N, dtype=float)), 1
        layout, _ = read._raw.read(serialize_message(msg))
        assert layout is not None, held
        assert read(serialize_message(msg)).q.tolist() == list(range(N))


def test_layouts_are_found_whatever_the_serialiser_leaves_in_the_padding(monkeypatch):
    """The padding of a serialised message holds whatever the serialiser's buffer held
    before, so two serialisations of one message can differ there: a layout located by
    comparing two serialisations can fail ("header.stamp.nanosec: its bytes
    are not one range") when the padding changed in between. Here every padding byte
    is random in every serialisation; the layouts must still write the messages
    rclpy would send."""
    from uvg_ros.ros import fixed_layout

    template = state()
    reader = FixedLayout(template, STATE_FIELDS)
    reader.prepare_reading()
    numeric = {i for o, c, d in reader.spans.values() for i in range(o, o + c * d.itemsize)}
    kept = {i for a, b, _ in reader._fixed for i in range(a, b)}
    padding = [i for i in range(reader.size) if i not in numeric | kept]
    rng = np.random.default_rng(7)
    real = fixed_layout.serialize_message

    def noisy(msg):
        data = bytearray(real(msg))
        if len(data) == reader.size:
            for i in padding:
                data[i] = int(rng.integers(256))
        return bytes(data)

    monkeypatch.setattr(fixed_layout, "serialize_message", noisy)
    for seq in range(30):
        layout = FixedLayout(template, STATE_FIELDS)
        assert layout.spans == reader.spans
        msg = state(seq=seq)
        assert deserialize_message(written(layout, msg), BipedState) == msg
