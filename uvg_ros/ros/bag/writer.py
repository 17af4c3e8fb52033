"""Writing recordings: one MCAP file (:class:`BagWriter`) or a bag directory
(:class:`BagDirWriter`: ``metadata.yaml`` and split files), chunks flushed on demand
so a killed writer loses at most its open chunk; :func:`open_writer` picks the layout
from the path, :func:`earlier_recording` refuses to write over one.
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

from uvg_ros.ros.bag.format import (
    INFINITE_NS,
    METADATA_FILE,
    METADATA_VERSION,
    BagError,
    message_definition,
    qos_yaml,
    type_hash,
)


class BagWriter:
    """Writes one MCAP file. ``add_topic`` before the first ``write`` on that topic."""

    def __init__(self, path, compression: str = "zstd", chunk_size: int = 262144,
                 library: str = "uvg_ros recorder"):
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        except OSError as err:
            raise BagError(f"{self.path}: cannot write ({err.strerror})") from None
        kind = {"none": CompressionType.NONE, "lz4": CompressionType.LZ4,
                "zstd": CompressionType.ZSTD}[compression]
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=kind)
        self._writer.start(profile="ros2", library=library)
        self._file.flush()  # the header on disk at once: a file a reader can place
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self.closed = False

    def add_topic(self, topic: str, type_name: str, offered_qos: list[dict] | None = None,
                  hash_string: str | None = None) -> int:
        if topic in self._channels:
            return self._channels[topic]
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding="ros2msg",
                data=message_definition(type_name).encode())
        metadata = {"offered_qos_profiles": qos_yaml(offered_qos or []),
                    "topic_type_hash": type_hash(type_name) if hash_string is None
                    else hash_string}
        channel = self._writer.register_channel(topic=topic, message_encoding="cdr",
                                                schema_id=self._schemas[type_name],
                                                metadata=metadata)
        self._channels[topic] = channel
        self.counts[topic] = 0
        return channel

    def has_topic(self, topic: str) -> bool:
        return topic in self._channels

    def write(self, topic: str, data: bytes, log_time: int, publish_time: int | None = None,
              sequence: int = 0):
        if self.closed:  # else the message would vanish while counted as written
            raise BagError(f"{self.path}: closed; cannot write a message on {topic}")
        self._writer.add_message(self._channels[topic], log_time=int(log_time), data=data,
                                 publish_time=int(log_time if publish_time is None
                                                  else publish_time),
                                 sequence=int(sequence) & 0xFFFFFFFF)
        self.counts[topic] += 1

    def add_metadata(self, name: str, data: dict):
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def flush(self):
        """Close the chunk in progress and write everything out: what was written so far
        survives a crash of this process (see the module docstring)."""
        self._writer.flush()
        self._file.flush()

    def close(self):
        if not self.closed:
            self._writer.finish()
            self._file.close()
            self.closed = True


class BagDirWriter:
    """A bag directory as rosbag2 writes it: ``metadata.yaml`` and MCAP split files
    ``<name>_0.mcap``, ``<name>_1.mcap``, ... (each a complete :class:`BagWriter` file
    with its own schemas and channels). A split ends when its messages span
    ``split_duration`` s of ``log_time`` or hold ``split_size`` bytes of message data
    (0: no limit), as ``ros2 bag record --max-bag-duration/--max-bag-size`` do. The index
    is rewritten (atomically) at the start, after each split and at ``close``; it lists
    the finished splits only, so a crash leaves a directory rosbag2 readers open with
    every finished split, and the open one is left for ``uvg-ros bag recover``. Same
    interface as :class:`BagWriter`; ``add_metadata`` goes into the open split."""

    def __init__(self, path, compression: str = "zstd", chunk_size: int = 262144,
                 split_duration: float = 5.0, split_size: int = 0,
                 library: str = "uvg_ros recorder", repeated: tuple[str, ...] = ()):
        self.path = Path(path)
        # Topics whose last message opens every split again (a latched message sent
        # once, /robot_description): a split read alone still has it.
        self.repeated = frozenset(repeated)
        self._last_of: dict[str, tuple[bytes, int | None, int]] = {}
        if self.path.exists() and not self.path.is_dir():
            raise BagError(f"{self.path}: exists and is not a directory")
        if (reason := earlier_recording(self.path)) is not None:  # a directory by now
            raise BagError(f"{reason}; give another directory")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise BagError(f"{self.path}: cannot write ({err.strerror})") from None
        self.compression, self.chunk_size, self.library = compression, chunk_size, library
        self.split_ns = int(split_duration * 1e9)
        self.split_size = int(split_size)
        self._topics: dict[str, tuple] = {}   # topic -> (type, offered QoS, hash)
        self.counts: dict[str, int] = {}
        self.files: list[dict] = []           # finished splits, as the index lists them
        self.closed = False
        self._write_index()
        self._open_split()

    # ------------------------------------------------------------------ splits
    def _open_split(self):
        self._split_path = self.path / f"{self.path.name}_{len(self.files)}.mcap"
        self._split = BagWriter(self._split_path, self.compression, self.chunk_size,
                                self.library)
        for topic, (kind, qos, hash_string) in self._topics.items():
            self._split.add_topic(topic, kind, qos, hash_string)
        self._first = self._last = None  # log times in this split, ns
        self._bytes = self._messages = 0

    def _close_split(self):
        self._split.close()
        if self._messages or not self.files:
            self.files.append({"path": self._split_path.name,
                               "starting_time": {"nanoseconds_since_epoch": self._first or 0},
                               "duration": {"nanoseconds": (self._last or 0) -
                                            (self._first or 0)},
                               "message_count": self._messages})
        else:
            self._split_path.unlink()  # an empty last split: nothing to list
        self._write_index()

    def _write_index(self):
        write_index(self.path, self.files, {t: (kind, [_qos_v9(q) for q in qos], h)
                                            for t, (kind, qos, h) in self._topics.items()},
                    self._listed_counts(), self.library)

    def _listed_counts(self) -> dict:
        """Messages per topic in the finished splits."""
        listed = dict(self.counts)
        if not self.closed and hasattr(self, "_split"):
            for topic, n in self._split.counts.items():
                listed[topic] -= n
        return listed

    # ------------------------------------------------------------------ BagWriter's API
    def add_topic(self, topic: str, type_name: str, offered_qos: list[dict] | None = None,
                  hash_string: str | None = None) -> int:
        if topic not in self._topics:
            hash_string = type_hash(type_name) if hash_string is None else hash_string
            self._topics[topic] = (type_name, list(offered_qos or []), hash_string)
            self.counts[topic] = 0
        kind, qos, hash_string = self._topics[topic]
        return self._split.add_topic(topic, kind, qos, hash_string)

    def has_topic(self, topic: str) -> bool:
        return topic in self._topics

    def write(self, topic: str, data: bytes, log_time: int, publish_time: int | None = None,
              sequence: int = 0):
        if self.closed:
            raise BagError(f"{self.path}: closed; cannot write a message on {topic}")
        if self._messages and (
                (self.split_ns and log_time - self._first >= self.split_ns)
                or (self.split_size and self._bytes >= self.split_size)):
            self._close_split()
            self._open_split()
            for again, (last, last_publish, last_sequence) in self._last_of.items():
                if again != topic:  # a new one comes now anyway
                    self._write_one(again, last, log_time, last_publish, last_sequence)
        if topic in self.repeated:
            self._last_of[topic] = (data, publish_time, sequence)
        self._write_one(topic, data, log_time, publish_time, sequence)

    def _write_one(self, topic: str, data: bytes, log_time: int, publish_time: int | None,
                   sequence: int):
        self._split.write(topic, data, log_time, publish_time, sequence)
        self.counts[topic] += 1
        self._messages += 1
        self._bytes += len(data)
        self._first = log_time if self._first is None else min(self._first, log_time)
        self._last = log_time if self._last is None else max(self._last, log_time)

    def add_metadata(self, name: str, data: dict):
        self._split.add_metadata(name, data)

    def flush(self):
        self._split.flush()

    def close(self):
        if not self.closed:
            self.closed = True
            self._close_split()


def write_index(directory: Path, files: list[dict], topics: dict, counts: dict,
                writer: str):
    """A bag directory's metadata.yaml (rosbag2's version 9) listing ``files`` (entries
    {path, starting_time, duration, message_count}) and ``topics`` {name: (type, offered
    QoS as version 9 lists it, type hash)} with ``counts``; written to a temporary file
    and renamed over the old one, so a reader never sees half of it."""
    used = [f for f in files if f["message_count"]]
    starts = [f["starting_time"]["nanoseconds_since_epoch"] for f in used]
    ends = [f["starting_time"]["nanoseconds_since_epoch"] + f["duration"]["nanoseconds"]
            for f in used]
    info = {
        "version": METADATA_VERSION, "storage_identifier": "mcap",
        "duration": {"nanoseconds": max(ends) - min(starts) if starts else 0},
        "starting_time": {"nanoseconds_since_epoch": min(starts) if starts else 0},
        "message_count": sum(counts.get(t, 0) for t in topics),
        "topics_with_message_count": [
            {"topic_metadata": {"name": topic, "type": kind, "serialization_format": "cdr",
                                "offered_qos_profiles": qos,
                                "type_description_hash": hash_string},
             "message_count": counts.get(topic, 0)}
            for topic, (kind, qos, hash_string) in topics.items()],
        "compression_format": "", "compression_mode": "",
        "relative_file_paths": [f["path"] for f in files],
        "files": files,
        "custom_data": {"writer": writer},
        "ros_distro": "kilted",
    }
    text = yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)
    tmp = Path(directory) / f".{METADATA_FILE}.tmp"
    tmp.write_text(text)
    os.replace(tmp, Path(directory) / METADATA_FILE)


def _qos_v9(profile: dict) -> dict:
    """A plain QoS dict (``qos_yaml``'s input) as rosbag2's metadata version 9 lists it."""
    def duration(ns):
        ns = INFINITE_NS if ns is None or ns >= INFINITE_NS or ns < 0 else int(ns)
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

    return {"history": profile.get("history", "keep_last"),
            "depth": int(profile.get("depth", 0)),
            "reliability": profile.get("reliability", "reliable"),
            "durability": profile.get("durability", "volatile"),
            "deadline": duration(profile.get("deadline")),
            "lifespan": duration(profile.get("lifespan")),
            "liveliness": profile.get("liveliness", "automatic"),
            "liveliness_lease_duration": duration(profile.get("liveliness_lease_duration")),
            "avoid_ros_namespace_conventions":
                bool(profile.get("avoid_ros_namespace_conventions"))}


def earlier_recording(path) -> str | None:
    """Why a recording to ``path`` would replace an earlier one (None: it would not): an
    MCAP file there already, or a directory holding a bag. Anything else at ``path`` (an
    empty directory named ``*.mcap``, a file without the suffix) is left for the writer's
    own error."""
    path = Path(path)
    if path.suffix == ".mcap" and path.is_file():
        return f"{path}: holds a recording already"
    if path.is_dir() and ((path / METADATA_FILE).exists() or any(path.glob("*.mcap"))):
        return f"{path}: holds a bag already"
    return None


def open_writer(path, compression: str = "zstd", chunk_size: int = 262144,
                split_duration: float = 5.0, split_size: int = 0,
                repeated: tuple[str, ...] = ()):
    """The writer for ``path``: one MCAP file when it ends in ``.mcap``
    (:class:`BagWriter`), else a bag directory (:class:`BagDirWriter`). Refuses a path
    that holds a recording already, as ``ros2 bag record`` does: a recorder never
    overwrites one."""
    path = Path(path)
    if (reason := earlier_recording(path)) is not None:
        raise BagError(f"{reason}; give another path")
    if path.suffix == ".mcap":
        return BagWriter(path, compression, chunk_size)
    return BagDirWriter(path, compression, chunk_size, split_duration, split_size,
                        repeated=repeated)
