"""The recorder's write path without DDS: BagWriter (header, schemas, channels, messages,
metadata, compression, chunking, flush, close) and the recorder node's message callback
fed by hand, each read back with the project's reader, mcap's stream reader and rosbags."""

from __future__ import annotations

import time
from types import SimpleNamespace

import pytest
import yaml
from mcap import records
from mcap.stream_reader import StreamReader

from uvg_ros.ros.bag import (
    INFINITE_NS,
    BagError,
    BagReader,
    BagWriter,
    message_definition,
    qos_yaml,
    type_hash,
)

STATUS = "uvg_ros_msgs/msg/SimStatus"
STRING = "std_msgs/msg/String"


def _status(i: int) -> bytes:
    from rclpy.serialization import serialize_message
    from uvg_ros_msgs.msg import SimStatus

    return serialize_message(SimStatus(status="running", steps_completed=i))


def _string(text: str) -> bytes:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    return serialize_message(String(data=text))


def _records(path, kind) -> list:
    with open(path, "rb") as f:
        chunks = kind is records.Chunk  # else chunks are read as the records they hold
        return [r for r in StreamReader(f, emit_chunks=chunks).records if isinstance(r, kind)]


def test_messages_come_back_as_written(tmp_path):
    path = tmp_path / "new" / "deeper" / "run.mcap"  # parents are created
    writer = BagWriter(str(path), compression="none")
    assert writer.path == path and writer.counts == {} and writer.closed is False
    assert not writer.has_topic("/sim_status")
    channel = writer.add_topic("/sim_status", STATUS)
    assert writer.has_topic("/sim_status") and writer.counts == {"/sim_status": 0}
    # The bytes written, kept: CDR's alignment padding is not zeroed by the serialiser,
    # so two serialisations of one message may differ there.
    data = [_status(i) for i in (1, 2, 3, 4)]
    writer.write("/sim_status", data[0], 1000.0)  # a float time is made an int
    writer.write("/sim_status", data[1], 2000, 1500, sequence=7)
    writer.write("/sim_status", data[2], 3000, sequence=(1 << 32) + 5)
    writer.write("/sim_status", data[3], 4000, sequence=-1)
    assert writer.counts == {"/sim_status": 4}
    writer.close()
    assert writer.closed is True and writer._file.closed
    got = list(BagReader(path).messages())
    assert [(m.topic, m.type, m.log_time, m.publish_time, m.sequence,
             m.message.steps_completed) for m in got] == [
        ("/sim_status", STATUS, 1000, 1000, 0, 1), ("/sim_status", STATUS, 2000, 1500, 7, 2),
        ("/sim_status", STATUS, 3000, 3000, 5, 3),
        ("/sim_status", STATUS, 4000, 4000, 0xFFFFFFFF, 4)]
    assert [m.data for m in got] == data
    (message,) = _records(path, records.Message)[:1]
    assert message.channel_id == channel
    info = BagReader(path).info
    assert (info.profile, info.library) == ("ros2", "uvg_ros recorder")
    assert info.counts == {"/sim_status": 4} and not info.truncated


def test_rosbags_reads_the_file(tmp_path):
    from rosbags.highlevel import AnyReader

    path = tmp_path / "run.mcap"
    writer = BagWriter(path, library="test library")
    writer.add_topic("/chatter", STRING, [{"depth": 3}])
    for i in range(3):
        writer.write("/chatter", _string(f"m{i}"), 10 + i)
    writer.close()
    with AnyReader([path]) as reader:
        (connection,) = reader.connections
        assert (connection.topic, connection.msgtype, connection.msgcount) == (
            "/chatter", STRING, 3)
        got = [(t, reader.deserialize(raw, c.msgtype).data)
               for c, t, raw in reader.messages()]
    assert got == [(10, "m0"), (11, "m1"), (12, "m2")]
    assert BagReader(path).info.library == "test library"


def test_an_existing_file_is_overwritten(tmp_path):
    path = tmp_path / "run.mcap"
    path.write_bytes(b"old contents " * 1000)
    writer = BagWriter(path)  # the folder exists already
    writer.close()
    assert path.read_bytes()[:8] == b"\x89MCAP0\r\n"
    assert b"old contents" not in path.read_bytes()


def test_an_unwritable_path_is_one_error(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(BagError) as err:
        BagWriter(tmp_path / "file" / "run.mcap")
    assert str(err.value) == f"{tmp_path / 'file' / 'run.mcap'}: cannot write (File exists)"
    (tmp_path / "dir.mcap").mkdir()
    with pytest.raises(BagError) as err:
        BagWriter(tmp_path / "dir.mcap")
    assert str(err.value) == f"{tmp_path / 'dir.mcap'}: cannot write (Is a directory)"


def test_one_schema_per_type_and_one_channel_per_topic(tmp_path):
    path = tmp_path / "run.mcap"
    writer = BagWriter(path, compression="none")
    a = writer.add_topic("/a", STATUS, [{"depth": 7, "durability": "transient_local"}])
    b = writer.add_topic("/b", STATUS, None, hash_string="RIHS01_given")
    c = writer.add_topic("/c", STRING, hash_string="")
    writer.write("/a", _status(0), 1)
    writer.write("/a", _status(1), 2)
    assert writer.add_topic("/a", STRING, [{"depth": 1}]) == a  # known topic: unchanged
    writer.write("/a", _status(2), 3)
    assert writer.counts == {"/a": 3, "/b": 0, "/c": 0}
    writer.close()
    schemas = _records(path, records.Schema)
    assert sorted((s.name, s.encoding, s.data) for s in {s.id: s for s in schemas}.values()) \
        == [(STRING, "ros2msg", message_definition(STRING).encode()),
            (STATUS, "ros2msg", message_definition(STATUS).encode())]
    channels = {ch.topic: ch for ch in _records(path, records.Channel)}
    assert sorted(channels) == ["/a", "/b", "/c"]
    assert (channels["/a"].id, channels["/b"].id, channels["/c"].id) == (a, b, c)
    assert len({a, b, c}) == 3
    assert channels["/a"].schema_id == channels["/b"].schema_id != channels["/c"].schema_id
    assert {ch.message_encoding for ch in channels.values()} == {"cdr"}
    assert dict(channels["/a"].metadata) == {
        "offered_qos_profiles": qos_yaml([{"depth": 7, "durability": "transient_local"}]),
        "topic_type_hash": type_hash(STATUS)}
    assert type_hash(STATUS).startswith("RIHS01_")
    assert dict(channels["/b"].metadata) == {"offered_qos_profiles": "",
                                             "topic_type_hash": "RIHS01_given"}
    assert dict(channels["/c"].metadata) == {"offered_qos_profiles": "",
                                             "topic_type_hash": ""}
    assert BagReader(path).info.counts == {"/a": 3, "/b": 0, "/c": 0}


def test_metadata_values_are_written_as_text(tmp_path):
    path = tmp_path / "run.mcap"
    writer = BagWriter(path)
    writer.add_metadata("run", {"steps": 3, 4: 0.5, "name": "x"})
    writer.close()
    assert BagReader(path).info.metadata == {"run": {"steps": "3", "4": "0.5", "name": "x"}}
    (record,) = _records(path, records.Metadata)
    assert record.name == "run"


@pytest.mark.parametrize(("compression", "stored"),
                         [("none", ""), ("lz4", "lz4"), ("zstd", "zstd"), (None, "zstd")])
def test_chunks_are_compressed_as_asked(tmp_path, compression, stored):
    path = tmp_path / "run.mcap"
    writer = BagWriter(path) if compression is None else BagWriter(path, compression)
    writer.add_topic("/chatter", STRING)
    writer.write("/chatter", _string("x" * 1000), 1)
    writer.close()
    (chunk,) = _records(path, records.Chunk)
    assert chunk.compression == stored
    assert [m.message.data for m in BagReader(path).messages()] == ["x" * 1000]


def test_an_unknown_compression_is_refused(tmp_path):
    with pytest.raises(KeyError):
        BagWriter(tmp_path / "run.mcap", compression="gzip")


def _chunks_after(path, size: int, **kwargs) -> int:
    """Chunks in a file of one message of ``size`` data bytes and then a small one."""
    writer = BagWriter(path, compression="none", **kwargs)
    writer.add_topic("/raw", STRING, hash_string="")
    writer.write("/raw", b"\0" * size, 1)
    writer.write("/raw", b"\0", 2)
    writer.close()
    return len(_records(path, records.Chunk))


def test_the_default_chunk_is_256_kib(tmp_path):
    """A chunk ends once its records exceed chunk_size bytes: find the first message
    size that ends it with chunk_size 262144 given, then the default must agree."""
    low, high = 0, 300_000  # one chunk at low, two at high
    while high - low > 1:
        mid = (low + high) // 2
        if _chunks_after(tmp_path / f"{mid}.mcap", mid, chunk_size=262144) == 2:
            high = mid
        else:
            low = mid
    assert 260_000 < high < 262144
    assert _chunks_after(tmp_path / "default_low.mcap", low) == 1
    assert _chunks_after(tmp_path / "default_high.mcap", high) == 2


def test_a_file_cut_after_a_flush_keeps_every_flushed_message(tmp_path):
    path = tmp_path / "run.mcap"
    writer = BagWriter(path, chunk_size=1 << 30)  # chunks end only at a flush
    writer.add_topic("/sim_status", STATUS)
    writer.add_metadata("run", {"k": "v"})
    for i in range(5):
        writer.write("/sim_status", _status(i), 100 + i)
    writer.flush()
    flushed = path.read_bytes()  # what a SIGKILL now would leave
    for i in range(5, 8):
        writer.write("/sim_status", _status(i), 100 + i)
    assert path.read_bytes() == flushed  # the open chunk is still in memory
    writer.close()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(flushed)
    part = BagReader(cut)
    assert [m.message.steps_completed for m in part.messages()] == [0, 1, 2, 3, 4]
    assert part.info.truncated and part.info.counts == {"/sim_status": 5}
    assert part.info.metadata == {"run": {"k": "v"}}
    assert [m.message.steps_completed for m in BagReader(path).messages()] == list(range(8))


def test_closing_twice_changes_nothing_and_writing_after_close_is_refused(tmp_path):
    path = tmp_path / "run.mcap"
    writer = BagWriter(path)
    writer.add_topic("/sim_status", STATUS)
    writer.write("/sim_status", _status(0), 1)
    writer.close()
    whole = path.read_bytes()
    writer.close()
    assert path.read_bytes() == whole and writer.closed is True
    with pytest.raises(BagError) as err:
        writer.write("/sim_status", _status(1), 2)
    assert str(err.value) == f"{path}: closed; cannot write a message on /sim_status"
    assert writer.counts == {"/sim_status": 1}


# ------------------------------------------------------------------ recorder's callback


class _Publishers:
    """What the recorder asks of its node in on_message: the publishers' QoS."""

    def __init__(self, profiles):
        self.profiles = profiles
        self.asked = []

    def __call__(self, topic):
        self.asked.append(topic)
        return [SimpleNamespace(qos_profile=p) for p in self.profiles]


def test_the_recorder_callback_writes_what_arrives(tmp_path):
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from uvg_ros.ros import topics
    from uvg_ros.ros.nodes.recorder import Recorder, qos_dict

    # none of the settings qos_yaml would assume for a missing key
    profile = QoSProfile(depth=7, history=HistoryPolicy.KEEP_ALL,
                         reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         deadline=Duration(seconds=2, nanoseconds=5))
    path = tmp_path / "run.mcap"
    topic = topics.BY_NAME["/sim_status"]
    node = SimpleNamespace(writer=BagWriter(path), received={topic.name: 0},
                           get_publishers_info_by_topic=_Publishers([profile]))
    Recorder.on_message(node, topic, _status(1), {
        "received_timestamp": 5000, "source_timestamp": 4000,
        "publication_sequence_number": 9})
    before = time.time_ns()
    Recorder.on_message(node, topic, _status(2), {"received_timestamp": 0,
                                                  "source_timestamp": 0})
    after = time.time_ns()
    assert node.get_publishers_info_by_topic.asked == ["/sim_status"]  # once per topic
    assert node.received == {"/sim_status": 2} and node.writer.counts == {"/sim_status": 2}
    node.writer.close()
    got = list(BagReader(path).messages())
    assert [(m.log_time, m.publish_time, m.sequence, m.message.steps_completed)
            for m in got[:1]] == [(5000, 4000, 9, 1)]
    assert before <= got[1].log_time <= after
    assert (got[1].publish_time, got[1].sequence) == (got[1].log_time, 0)
    kind, meta = BagReader(path).info.channels["/sim_status"]
    assert kind == topic.type == STATUS
    assert meta["topic_type_hash"] == type_hash(STATUS)
    assert meta["offered_qos_profiles"] == qos_yaml([qos_dict(profile)])
    (offered,) = yaml.safe_load(meta["offered_qos_profiles"])
    assert offered == {
        "history": "keep_all", "depth": 7, "reliability": "best_effort",
        "durability": "transient_local", "deadline": {"sec": 2, "nsec": 5},
        "lifespan": {"sec": INFINITE_NS // 10**9, "nsec": INFINITE_NS % 10**9},
        "liveliness": "system_default",
        "liveliness_lease_duration": {"sec": INFINITE_NS // 10**9,
                                      "nsec": INFINITE_NS % 10**9},
        "avoid_ros_namespace_conventions": False}


def test_qos_durations_zero_and_beyond_infinite_are_infinite():
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile

    from uvg_ros.ros.nodes.recorder import qos_dict

    d = qos_dict(QoSProfile(depth=1, lifespan=Duration(nanoseconds=1),
                            deadline=Duration(nanoseconds=INFINITE_NS),
                            liveliness_lease_duration=Duration(nanoseconds=INFINITE_NS - 1),
                            avoid_ros_namespace_conventions=True))
    assert (d["lifespan"], d["deadline"], d["liveliness_lease_duration"]) == (
        1, INFINITE_NS, INFINITE_NS - 1)
    assert d["avoid_ros_namespace_conventions"] is True
    assert qos_dict(QoSProfile(depth=1))["deadline"] == INFINITE_NS


# --------------------------------------------------------------------------- bag directories
def _bag_dir(path, n: int, killed: bool = False, **kw):
    """A bag directory of ``n`` String messages 0.1 s apart (log time), split every
    second; ``killed``: flushed, then the process gone (no close)."""
    from uvg_ros.ros.bag import BagDirWriter

    writer = BagDirWriter(path, split_duration=kw.pop("split_duration", 1.0), **kw)
    writer.add_topic("/chatter", STRING, [{"depth": 10}])
    writer.add_metadata("run", {"design": "x"})
    for i in range(n):
        writer.write("/chatter", _string(f"m{i}"), 100 * 10**9 + i * 10**8)
    if killed:
        writer.flush()
        writer._split._file.close()
    else:
        writer.close()
    return writer


def _rosbags_texts(path) -> list[str]:
    from rosbags.highlevel import AnyReader

    with AnyReader([path]) as reader:
        return [reader.deserialize(raw, conn.msgtype).data for conn, _, raw in reader.messages()]


def test_a_bag_directory_splits_by_duration_and_rosbag2_readers_open_it(tmp_path):
    path = tmp_path / "run"
    _bag_dir(path, 25)
    # 25 messages over 2.4 s, a split per second of log time: 10 + 10 + 5.
    files = sorted(p.name for p in path.glob("*.mcap"))
    assert files == ["run_0.mcap", "run_1.mcap", "run_2.mcap"]
    index = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert index["relative_file_paths"] == files and index["storage_identifier"] == "mcap"
    assert [f["message_count"] for f in index["files"]] == [10, 10, 5]
    assert index["message_count"] == 25 and index["version"] == 9
    assert index["duration"]["nanoseconds"] == 24 * 10**8
    topic = index["topics_with_message_count"][0]
    assert topic["message_count"] == 25 and topic["topic_metadata"]["type"] == STRING
    assert topic["topic_metadata"]["offered_qos_profiles"][0]["depth"] == 10
    # rosbags' rosbag2 reader and ours read it all, in order.
    assert _rosbags_texts(path) == [f"m{i}" for i in range(25)]
    reader = BagReader(path)
    assert not reader.info.truncated and reader.info.counts == {"/chatter": 25}
    assert reader.info.metadata["run"] == {"design": "x"}
    assert [m.message.data for m in reader.messages()] == [f"m{i}" for i in range(25)]


def test_a_bag_directory_splits_by_size(tmp_path):
    path = tmp_path / "sized"
    size = len(_string("m0"))
    _bag_dir(path, 7, split_duration=0.0, split_size=3 * size)
    index = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert [f["message_count"] for f in index["files"]] == [3, 3, 1]


def test_a_killed_writer_loses_at_most_its_open_split_and_recover_saves_that(tmp_path):
    path = tmp_path / "killed"
    _bag_dir(path, 25, killed=True)
    # The index lists the two finished splits; the open one has no footer.
    assert _rosbags_texts(path) == [f"m{i}" for i in range(20)]
    info = BagReader(path).info
    assert info.truncated and info.counts == {"/chatter": 25}  # ours reads its chunks
    assert info.problem == "killed_2.mcap: no footer (the writer did not finish)"
    from uvg_ros.ros.bag import recover, recover_summary

    result = recover(path)
    assert recover_summary(result) == (
        f"{path}: recovered 25 messages (0 on /joint_states) of {path}; killed_2.mcap "
        "ended in no footer (the writer did not finish)")
    assert _rosbags_texts(path) == [f"m{i}" for i in range(25)]
    assert not BagReader(path).info.truncated
    assert (path / "killed_2.mcap.unfinished").is_file()  # the original, kept
    with pytest.raises(BagError, match="recovered in place"):
        recover(path, tmp_path / "elsewhere.mcap")


def test_a_bag_directory_is_not_written_over_and_a_stray_directory_is_no_bag(tmp_path):
    from uvg_ros.ros.bag import BagDirWriter

    path = tmp_path / "once"
    _bag_dir(path, 3)
    with pytest.raises(BagError) as err:
        BagDirWriter(path)
    assert str(err.value) == f"{path}: holds a bag already; give another directory"
    with pytest.raises(BagError) as err:
        BagReader(tmp_path / "empty_dir_of_nothing").info  # noqa: B018
    (tmp_path / "plain").mkdir()
    with pytest.raises(BagError) as err:
        BagReader(tmp_path / "plain")
    assert str(err.value) == (f"{tmp_path / 'plain'}: not a bag directory (no metadata.yaml, "
                              "no .mcap file)")


def test_a_split_killed_before_its_first_byte_is_an_empty_truncated_split(tmp_path):
    """Killed right after a split opened: its file is empty (nothing flushed yet). The
    readers skip it and call the bag truncated; recover sets it aside."""
    path = tmp_path / "early"
    writer = _bag_dir(path, 21, killed=True)  # the third split holds one message
    open_split = writer._split_path
    open_split.write_bytes(b"")  # as if killed before its header reached the disk
    assert _rosbags_texts(path) == [f"m{i}" for i in range(20)]
    info = BagReader(path).info
    assert info.truncated and info.counts == {"/chatter": 20}
    assert info.problem == "early_2.mcap: empty (the writer did not finish)"
    from uvg_ros.ros.bag import recover, recover_summary

    assert recover_summary(recover(path)) == (
        f"{path}: recovered 20 messages (0 on /joint_states) of {path}; early_2.mcap was "
        "empty")
    assert not BagReader(path).info.truncated and not open_split.exists()
    assert _rosbags_texts(path) == [f"m{i}" for i in range(20)]


def test_a_recorder_never_overwrites_a_recording(tmp_path):
    """open_writer (the recorder's) refuses a path holding a recording, as `ros2 bag
    record` does, and leaves it as it was; anything else there gets the writer's own
    error. BagWriter itself still overwrites (the test above): copies rely on it."""
    from uvg_ros.ros.bag import earlier_recording, open_writer

    single = tmp_path / "run.mcap"
    single.write_bytes(b"an earlier run")
    with pytest.raises(BagError) as err:
        open_writer(single)
    assert str(err.value) == f"{single}: holds a recording already; give another path"
    assert single.read_bytes() == b"an earlier run"
    directory = tmp_path / "once"
    _bag_dir(directory, 2)
    before = sorted((p.name, p.stat().st_size) for p in directory.iterdir())
    with pytest.raises(BagError) as err:
        open_writer(directory)
    assert str(err.value) == f"{directory}: holds a bag already; give another path"
    assert sorted((p.name, p.stat().st_size) for p in directory.iterdir()) == before
    # An empty directory named like a file, and an empty directory: no recording.
    (tmp_path / "dir.mcap").mkdir()
    (tmp_path / "empty").mkdir()
    assert earlier_recording(tmp_path / "dir.mcap") is None
    assert earlier_recording(tmp_path / "empty") is None
    assert earlier_recording(tmp_path / "new.mcap") is None
    with pytest.raises(BagError, match="cannot write \\(Is a directory\\)"):
        open_writer(tmp_path / "dir.mcap")
    open_writer(tmp_path / "empty").close()  # an empty directory becomes the bag
    assert (tmp_path / "empty" / "metadata.yaml").is_file()
