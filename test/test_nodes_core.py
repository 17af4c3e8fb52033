"""The stack's ROS-free core: command checks, limits, the COT stream's ordering, the
MCAP writer/reader (schemas, QoS text, truncation, statistics, foreign files), run-file
checks, node parameters from settings fields."""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from uvg_ros.control.nmpc import NmpcSettings
from uvg_ros.errors import ParameterError
from uvg_ros.metrics.cot import CotAccumulator
from uvg_ros.metrics.cot_stream import CotStream
from uvg_ros.model.names import MOTOR_NAMES
from uvg_ros.ros.bag import BagError, BagReader, BagWriter, message_definition, qos_yaml, type_hash
from uvg_ros.ros.node_params import check_run_file, settings_params, spec
from uvg_ros.settings import described, setting
from uvg_ros.sim.session import CommandRejected, check_command


def test_commands_are_checked_and_reordered_by_name():
    tau = check_command(list(reversed(MOTOR_NAMES)), [4.0, 3.0, 2.0, 1.0])
    assert tau.tolist() == [1.0, 2.0, 3.0, 4.0]
    for names, efforts in [(MOTOR_NAMES[:3], [1.0] * 3), (MOTOR_NAMES, [1.0] * 3),
                           (("a", "b", "c", "d"), [1.0] * 4),
                           (MOTOR_NAMES[:3] + MOTOR_NAMES[:1], [1.0] * 4),
                           (MOTOR_NAMES, [1.0, math.nan, 0.0, 0.0]),
                           (MOTOR_NAMES, [1.0, math.inf, 0.0, 0.0]),
                           (tuple(reversed(MOTOR_NAMES)), [1.0, math.nan, 0.0, 0.0])]:
        with pytest.raises(CommandRejected):
            check_command(names, efforts)


class _Model:
    """Just what CotStream needs: mass, gravity, joint_rates (the identity here)."""

    params = SimpleNamespace(total_mass=10.0, gravity=9.81)

    @staticmethod
    def joint_rates(dq):
        return np.asarray(dq, float)[:4]


def _stream_inputs(seed=0):
    rng = np.random.default_rng(seed)
    inputs, stance, x = [], 1, 0.0
    for k in range(60):
        stamp = 1_000_000 * k
        if k in (20, 41):  # heelstrikes between two control instants
            stance = 3 - stance
            inputs.append(("strike", stamp - 300_000, k // 20 - 1, x, 0.02))
        x += 0.01
        inputs.append(("state", stamp, rng.normal(size=4), x, stance))
        inputs.append(("effort", stamp, rng.normal(size=4)))
    return inputs


def _feed(stream, inputs):
    for item in inputs:
        getattr(stream, f"add_{'heelstrike' if item[0] == 'strike' else item[0]}")(*item[1:])
    stream.flush()
    return stream.reports


def _interleave(inputs, seed):
    """A random merge of the three topics' streams, each kept in its own order (what a
    reliable topic guarantees; across topics there is no order)."""
    rng = random.Random(seed)
    queues = {kind: [i for i in inputs if i[0] == kind] for kind in ("state", "effort",
                                                                    "strike")}
    out = []
    while any(queues.values()):
        kind = rng.choice([k for k, q in queues.items() if q])
        out.append(queues[kind].pop(0))
    return out


def test_cot_stream_reorders_inputs_from_different_topics():
    inputs = _stream_inputs()
    ordered = _feed(CotStream(_Model()), inputs)
    assert [r["step_index"] for r in ordered] == [0, 1]
    for seed in range(20):
        assert _feed(CotStream(_Model()), _interleave(inputs, seed)) == ordered


def test_cot_stream_is_the_accumulator_fed_in_time_order():
    inputs = _stream_inputs(1)
    reports = _feed(CotStream(_Model()), inputs)
    acc, by_stamp, expect = CotAccumulator(10.0, 9.81), {}, []
    for item in inputs:
        if item[0] == "effort":
            by_stamp[item[1]] = item[2]
    for item in inputs:
        if item[0] == "state":
            acc.add_sample(item[1] * 1e-9, by_stamp[item[1]], item[2], item[3])
        elif item[0] == "strike":
            expect.append(acc.heelstrike(item[3])[0])
    assert [r["step_cot"] for r in reports] == expect


def _ending_with_a_heelstrike(seed):
    """A run that ends as the monitor sees it: its last heelstrike between the last two
    states, then an end message (own topic) stamped with the last state."""
    inputs = _stream_inputs(seed)
    last = max(i[1] for i in inputs if i[0] == "state")
    strike = ("strike", last - 300_000, 2, inputs[-2][3], 0.02)
    body = [i for i in inputs if not (i[0] == "state" and i[1] == last)
            and not (i[0] == "effort" and i[1] == last)]
    final = ("state", last, np.zeros(4), inputs[-2][3], 1)  # stance switched back to 1
    return body + [strike, final], ("end", last)


def test_cot_stream_closes_the_last_step_only_when_its_samples_are_in():
    # The end message may overtake the last states and torques (other topics): closing
    # the step then would leave those samples out of the run's last step.
    inputs, end = _ending_with_a_heelstrike(3)
    complete = _feed(CotStream(_Model()), inputs)
    assert [r["step_index"] for r in complete] == [0, 1, 2]
    for seed in range(30):
        merged = _interleave(inputs, seed)
        after_last_state = next(k for k, i in enumerate(merged) if i is inputs[-1]) + 1
        # end first, midway, right after the last state (torques may still be due), last
        for at in (0, len(merged) // 2, after_last_state, len(merged)):
            stream = CotStream(_Model())
            for item in merged[:at] + [end] + merged[at:]:
                if item[0] == "end":
                    stream.end(item[1])
                else:
                    getattr(stream, f"add_{'heelstrike' if item[0] == 'strike' else item[0]}")(
                        *item[1:])
            assert stream.reports == complete, (seed, at)


def test_cot_stream_skips_a_state_whose_torques_were_lost():
    # One effort message lost (a queue overflow): the stream must not stall there, or
    # every later sample would go uncounted and the run's COT would come out far low.
    inputs = _stream_inputs(2)
    lost_stamp = 5_000_000
    kept = [i for i in inputs if not (i[0] == "effort" and i[1] == lost_stamp)]
    stream = CotStream(_Model())
    reports = _feed(stream, kept)
    assert stream.lost == 1
    assert stream.samples == 59  # every other state is still counted
    assert [r["step_index"] for r in reports] == [0, 1]


def test_schemas_carry_their_dependencies_like_rosbag2():
    text = message_definition("uvg_ros_msgs/msg/GaitEvent")
    assert text.startswith("# One discrete event")
    assert "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" in text
    assert "\nMSG: builtin_interfaces/Time\n" in text
    assert text.count("MSG: builtin_interfaces/Time") == 1
    assert type_hash("sensor_msgs/msg/JointState").startswith("RIHS01_")
    qos = yaml.safe_load(qos_yaml([{"history": "keep_last", "depth": 7,
                                    "durability": "transient_local"}]))
    assert qos[0]["depth"] == 7 and qos[0]["durability"] == "transient_local"
    assert qos[0]["deadline"] == {"sec": 9223372036, "nsec": 854775807}


def _cdr_status(i: int) -> bytes:
    """A SimStatus in CDR as it travels (rclpy's serialize_message pads its buffer)."""
    from rclpy.serialization import deserialize_message, serialize_message
    from uvg_ros_msgs.msg import SimStatus

    data = serialize_message(SimStatus(status="running", steps_completed=i))
    assert deserialize_message(data, SimStatus).steps_completed == i
    return data


def test_a_truncated_bag_is_read_up_to_its_last_complete_message(tmp_path):
    path = tmp_path / "whole.mcap"
    writer = BagWriter(path, compression="none", chunk_size=2048)
    writer.add_topic("/sim_status", "uvg_ros_msgs/msg/SimStatus", [{"depth": 1}])
    for i in range(500):
        writer.write("/sim_status", _cdr_status(i), 1000 + i)
    writer.close()
    whole = BagReader(path)
    assert whole.info.counts == {"/sim_status": 500} and not whole.info.truncated
    assert [m.message.steps_completed for m in whole.messages()] == list(range(500))
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    part = BagReader(cut)
    assert part.info.truncated and part.info.problem
    got = [m.message.steps_completed for m in part.messages()]
    assert 0 < len(got) < 500 and got == list(range(len(got)))
    assert part.info.counts == {"/sim_status": len(got)}


def test_bag_statistics_from_the_summary_equal_those_of_a_scan(tmp_path):
    """The same records with a statistics record (BagWriter) and without one: the
    reader takes the first from the summary, scans the second; both agree, and neither
    needs the messages read first."""
    from mcap.writer import CompressionType, Writer

    counts = {"/a": 3, "/b": 5}
    with_stats = tmp_path / "stats.mcap"
    writer = BagWriter(with_stats, compression="none")
    for topic, n in counts.items():
        writer.add_topic(topic, "uvg_ros_msgs/msg/SimStatus", [{"depth": 1}], "h")
        for i in range(n):
            writer.write(topic, _cdr_status(i), 1000 + i)
    writer.add_metadata("run", {"k": "v"})
    writer.close()
    without = tmp_path / "scan.mcap"
    with open(without, "wb") as f:
        w = Writer(f, compression=CompressionType.NONE, use_statistics=False)
        w.start(profile="ros2", library="test")
        schema = w.register_schema("uvg_ros_msgs/msg/SimStatus", "ros2msg",
                                   message_definition("uvg_ros_msgs/msg/SimStatus").encode())
        for topic, n in counts.items():
            channel = w.register_channel(topic, "cdr", schema, BagReader(with_stats)
                                         .info.channels[topic][1])
            for i in range(n):
                w.add_message(channel, 1000 + i, _cdr_status(i), 1000 + i)
        w.add_metadata("run", {"k": "v"})
        w.finish()
    a, b = BagReader(with_stats).info, BagReader(without).info
    assert a.counts == b.counts == counts
    assert a.metadata == b.metadata == {"run": {"k": "v"}}
    assert a.channels == b.channels and a.channels["/a"][0] == "uvg_ros_msgs/msg/SimStatus"
    assert not a.truncated and not b.truncated


def test_foreign_and_missing_files_raise_one_clear_error(tmp_path):
    with pytest.raises(BagError, match="no such file"):
        BagReader(tmp_path / "none.mcap")
    text = tmp_path / "text.mcap"
    text.write_text("hello")
    with pytest.raises(BagError, match="not an MCAP file"):
        BagReader(text)
    from mcap.writer import Writer

    other = tmp_path / "other.mcap"
    with open(other, "wb") as f:
        w = Writer(f)
        w.start(profile="ros1", library="test")
        w.finish()
    with pytest.raises(BagError, match="profile 'ros1'"):
        list(BagReader(other).messages())


def _file(tmp_path, data) -> str:
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_run_files_name_the_section_and_key_at_fault(tmp_path):
    ok = {"/**": {"ros__parameters": {"biped_file": "x.yaml", "a_star_deg": -1.0}},
          "biped_sim": {"ros__parameters": {"steps": 4}}}
    run = check_run_file(_file(tmp_path, ok), {"biped_sim": {"steps": 2}})
    assert run.controller == "uvg" and run.values["biped_sim"]["steps"] == 2
    assert run.values["uvg_controller"]["a_star_deg"] == -1.0
    assert run.nodes[-1] == "biped_sim"
    for data, words in [
        ({"bipd_sim": {"ros__parameters": {}}}, ["bipd_sim", "not a node"]),
        ({"biped_sim": {"steps": 3}}, ["ros__parameters"]),
        ({"/**": {"ros__parameters": {"stepz": 3}}}, ["stepz"]),
        ({"recorder": {"ros__parameters": {"compression": "gzip"}}}, ["compression", "zstd"]),
        ({"biped_sim": {"ros__parameters": {"initial_q": [0.0, 1.0]}}}, ["initial_q", "7"]),
        ({"/**": {"ros__parameters": {"controller": "nmpc"}},
          "nmpc_controller": {"ros__parameters": {"horizon": 0}}}, ["horizon", "[1, 50]"]),
    ]:
        with pytest.raises(ParameterError) as err:
            check_run_file(_file(tmp_path, data))
        assert "\n" not in str(err.value)
        for word in words:
            assert word in str(err.value), str(err.value)


@dataclass(frozen=True)
class _Settings:
    count: int = setting(3, "a count", range=(1, 9))
    length: float = setting(0.5, "a length (m)", range=(0.0, 1.0))
    weights: tuple = setting((1.0, 2.0), "weights", range=(0.0, 5.0), lengths=(2,))
    mode: str = setting("a", "a mode", choices=("a", "b"))
    internal: float = 1.0  # no description: not a parameter


def test_node_parameters_are_the_described_settings_fields():
    params = {p.name: p for p in settings_params(_Settings)}
    assert list(params) == ["count", "length", "weights", "mode"]
    assert [p.kind for p in params.values()] == ["int", "double", "double_array", "string"]
    assert params["weights"].default == [1.0, 2.0] and params["weights"].lengths == (2,)
    assert params["length"].description == "a length (m)"
    for name, bad in [("count", 10), ("length", 1.5), ("weights", [1.0]), ("mode", "c")]:
        with pytest.raises(ParameterError, match=name):
            params[name].check(bad)
    nmpc = spec("nmpc_controller")
    for f in described(NmpcSettings):
        default = getattr(NmpcSettings(), f.name)
        assert nmpc[f.name].default == (list(default) if isinstance(default, tuple)
                                        else default)
        assert nmpc[f.name].range == f.metadata["range"], f.name


def test_joint_states_hold_the_motor_joints_and_the_torso():
    """/joint_states of a state: each motor's own relative angle and rate (hip: femur
    minus torso, as eq. 13's reaction on the torso says; knee: its flexion), the motor
    torques as efforts, then the torso's angle with effort 0; effort x velocity is each
    motor's power. B written out here, not taken from the model."""
    from uvg_ros.ros import topics

    B = np.zeros((7, 4))
    B[2, 0] = B[3, 1] = B[4, 2] = B[5, 3] = 1.0
    B[6, 0] = B[6, 2] = -1.0
    q = np.array([0.4, 0.9, 0.3, 0.1, -0.2, 0.05, 1.4])
    dq = np.array([0.5, -0.1, 1.0, 2.0, -1.5, 0.5, 0.25])
    tau = [1.0, -2.0, 3.0, -4.0]
    assert topics.joint_names(7) == [*MOTOR_NAMES, "torso"]
    position, velocity, effort = topics.joint_view(B, q, dq, tau)
    assert position == pytest.approx([0.3 - 1.4, 0.1, -0.2 - 1.4, 0.05, 1.4], abs=1e-15)
    assert velocity == pytest.approx([1.0 - 0.25, 2.0, -1.5 - 0.25, 0.5, 0.25], abs=1e-15)
    assert effort == [*tau, 0.0]
    # The power the motors put in: tau . omega with omega = B^T dq (the COT's).
    assert np.dot(effort, velocity) == pytest.approx(np.dot(tau, B.T @ dq), rel=1e-15)
    # The passive biped (no torso): the femur angles as they are, no torso joint.
    assert topics.joint_names(6) == list(MOTOR_NAMES)
    position, velocity, effort = topics.joint_view(B[:6], q[:6], dq[:6], tau)
    assert (position, effort) == (q[2:6].tolist(), tau)
