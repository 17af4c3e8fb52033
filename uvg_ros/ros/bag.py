"""MCAP recordings the way rosbag2 writes them, and a reader for them (no rclpy here).

Two layouts, as ``ros2 bag record`` has them: a *bag directory* (:class:`BagDirWriter`:
``metadata.yaml`` and split files ``<name>_0.mcap``, ``<name>_1.mcap``, ..., split by
duration or size; rosbags' and rosbag2's readers open the directory) and one MCAP file
(:class:`BagWriter`, a path ending in ``.mcap``). :class:`BagReader` reads both.

Writing (``BagWriter``): profile ``ros2``; one schema per type, encoding ``ros2msg``,
whose text is the type's ``.msg`` file followed by each dependency as rosbag2's local
message-definition source lays it out (a line of 80 ``=``, ``MSG: pkg/Type``, the
text; depth first, each type once); channels with message encoding ``cdr`` and
metadata ``offered_qos_profiles`` (the publishers' QoS, rosbag2's YAML form) and
``topic_type_hash`` (``RIHS01_...`` from the type's description file). Data are the
CDR bytes as received. Times are integer nanoseconds: ``log_time`` when the recorder
received the message (system clock), ``publish_time`` when it was sent.

Reading (``BagReader``): a generator over ``BagMessage`` records, decoded with the
schemas stored in the file (``mcap_ros2``), so no ROS installation is needed, and the
file's statistics (``info``: channels, metadata, counts per topic), from the summary
section or, for a file without one, by a scan of its own. A file cut short by a crash
is read up to its last complete record and says so (``info.truncated``); a missing
file, a file that is not MCAP and an MCAP file of another profile raise ``BagError``
with one line.

Crash safety: ``BagWriter.flush`` closes the chunk in progress and writes it out, and
the recorder flushes every 0.25 s (``nodes.recorder.FLUSH_S``; a chunk also ends when
it reaches ``chunk_size``, 256 KiB uncompressed), so a recorder killed without warning
(SIGKILL, power loss) leaves a file whose complete chunks hold everything it received
up to its last flush: at most the last 0.25 s before the kill is lost. Such a file has
no summary and no footer; ``recover`` (``uvg-ros bag recover PATH``, like ``mcap
recover``) rewrites it into a complete file that any MCAP reader (mcap, rosbags,
Foxglove) opens. In a bag directory every split but the open one is complete and
listed in ``metadata.yaml`` (rewritten atomically after each split), so rosbag2
readers open it as it is, losing at most the open split (``split_duration``, 5 s by
default); ``recover DIR`` rewrites that split in place, as ``ros2 bag reindex`` does,
and lists it, which leaves again at most the last 0.25 s lost.
"""

from __future__ import annotations

import json
import os
import re
import struct
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import yaml
from mcap import records
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from mcap_ros2.decoder import DecoderFactory

from uvg_ros.errors import UvgError
from uvg_ros.ros import rosenv

DELIMITER = "=" * 80 + "\n"
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16",
               "uint16", "int32", "uint32", "int64", "uint64", "string", "wstring"}
#: Metadata record holding the biped design of a run (JSON of params.to_dict).
BIPED_METADATA = "uvg_ros_biped"
#: How a file that ends before its footer ended (``BagInfo.problem``).
NO_FOOTER = "no footer (the writer did not finish)"
#: rmw's "infinite" duration, as rosbag2 writes it.
INFINITE_NS = 9223372036854775807
#: The first bytes of every MCAP file.
MAGIC = b"\x89MCAP0\r\n"
#: A bag directory's index, as rosbag2 names it.
METADATA_FILE = "metadata.yaml"
#: rosbag2's metadata version written (Kilted's).
METADATA_VERSION = 9


class BagError(UvgError):
    """A recording cannot be written or read; the message says which and why."""


# --------------------------------------------------------------------------- definitions


def _share_dirs() -> list[Path]:
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if not prefixes:
        prefix = rosenv.ros_prefix()
        prefixes = [str(prefix)] if prefix else []
    return [Path(p) / "share" for p in prefixes]


def _split_type(type_name: str) -> tuple[str, str, str]:
    parts = type_name.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise BagError(f"{type_name!r} is not a ROS 2 type name (pkg/msg/Type)")


def _interface_file(type_name: str, suffix: str) -> Path:
    pkg, ns, name = _split_type(type_name)
    for share in _share_dirs():
        path = share / pkg / ns / f"{name}{suffix}"
        if path.is_file():
            return path
    raise BagError(f"no {suffix} file for {type_name} in the ament prefixes "
                   f"(AMENT_PREFIX_PATH={os.environ.get('AMENT_PREFIX_PATH', '')!r})")


def message_definition(type_name: str) -> str:
    """The ros2msg schema text of ``type_name`` with all its dependencies."""
    seen: set[str] = set()

    def expand(name: str, depth: int) -> str:
        if depth > 50:
            raise BagError(f"message definitions of {type_name} nest too deeply")
        pkg = _split_type(name)[0]
        text = _interface_file(name, ".msg").read_text()
        deps = set()
        for match in _FIELD_TYPE.finditer(text):
            dep = match.group(1)
            if dep in _PRIMITIVES:
                continue
            deps.add(dep if "/" in dep else f"{pkg}/{dep}")
        out = text
        for dep in sorted(deps):
            if dep not in seen:
                seen.add(dep)
                out += "\n" + DELIMITER + f"MSG: {dep}\n" + expand(dep, depth + 1)
        return out

    return expand(type_name, 0)


def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of ``type_name`` from its type-description file ('' if none)."""
    try:
        path = _interface_file(type_name, ".json")
    except BagError:
        return ""
    data = json.loads(path.read_text())
    full = "/".join(_split_type(type_name))
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == full:
            return entry.get("hash_string", "")
    return ""


def _duration(ns: int) -> str:
    ns = INFINITE_NS if ns is None or ns >= INFINITE_NS or ns < 0 else int(ns)
    return f"\n    sec: {ns // 1_000_000_000}\n    nsec: {ns % 1_000_000_000}"


def qos_yaml(profiles: list[dict]) -> str:
    """rosbag2's ``offered_qos_profiles`` text for plain QoS dicts with keys history,
    depth, reliability, durability (rmw names: keep_last, reliable, transient_local,
    ...), deadline, lifespan, liveliness_lease_duration (ns; None = infinite),
    liveliness, avoid_ros_namespace_conventions."""
    if not profiles:
        return ""
    out = []
    for p in profiles:
        out.append(
            f"- history: {p.get('history', 'keep_last')}\n"
            f"  depth: {int(p.get('depth', 0))}\n"
            f"  reliability: {p.get('reliability', 'reliable')}\n"
            f"  durability: {p.get('durability', 'volatile')}\n"
            f"  deadline:{_duration(p.get('deadline'))}\n"
            f"  lifespan:{_duration(p.get('lifespan'))}\n"
            f"  liveliness: {p.get('liveliness', 'automatic')}\n"
            f"  liveliness_lease_duration:{_duration(p.get('liveliness_lease_duration'))}\n"
            f"  avoid_ros_namespace_conventions: "
            f"{'true' if p.get('avoid_ros_namespace_conventions') else 'false'}")
    return "\n".join(out)


# --------------------------------------------------------------------------- writing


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
                 library: str = "uvg_ros recorder"):
        self.path = Path(path)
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
                split_duration: float = 5.0, split_size: int = 0):
    """The writer for ``path``: one MCAP file when it ends in ``.mcap``
    (:class:`BagWriter`), else a bag directory (:class:`BagDirWriter`). Refuses a path
    that holds a recording already, as ``ros2 bag record`` does: a recorder never
    overwrites one."""
    path = Path(path)
    if (reason := earlier_recording(path)) is not None:
        raise BagError(f"{reason}; give another path")
    if path.suffix == ".mcap":
        return BagWriter(path, compression, chunk_size)
    return BagDirWriter(path, compression, chunk_size, split_duration, split_size)


# --------------------------------------------------------------------------- reading


@dataclass
class BagMessage:
    """One recorded message: ``topic``, ``type`` (pkg/msg/Type), ``log_time`` and
    ``publish_time`` (int ns), ``data`` (CDR bytes), ``message`` (decoded, attribute
    access by field name, or None when not decoded)."""

    topic: str
    type: str
    log_time: int
    publish_time: int
    sequence: int
    data: bytes
    message: object = None


@dataclass(frozen=True)
class BagInfo:
    """What a recording holds: its header's ``profile`` and ``library``; ``channels``
    {topic: (type, channel metadata)}; ``metadata`` {record name: {key: value}};
    ``counts`` {topic: messages}, in channel order; ``truncated`` with the ``problem``
    when the file ends before its footer or in a damaged record."""

    profile: str = ""
    library: str = ""
    channels: dict = field(default_factory=dict)
    metadata: dict = field(default_factory=dict)
    counts: dict = field(default_factory=dict)
    truncated: bool = False
    problem: str = ""


#: What a short or damaged file raises inside the mcap readers.
_READ_ERRORS = (McapError, ValueError, EOFError, OSError, struct.error)


class McapFile:
    """One MCAP file: ``messages()`` in file order, ``info`` its statistics."""

    def __init__(self, path):
        self.path = Path(path)
        if not self.path.is_file():
            raise BagError(f"{self.path}: no such file")
        with open(self.path, "rb") as f:
            head = f.read(8)
        if head != MAGIC:
            raise BagError(f"{self.path}: not an MCAP file")

    @cached_property
    def info(self) -> BagInfo:
        """Statistics of the file, computed on first use: from its summary section when
        the file is complete, else by one scan up to its last complete record."""
        return self._summary_info() or self._scan_info()

    def messages(self, topics=None, decode: bool = True) -> Iterator[BagMessage]:
        """Messages in file order (for a recorder, receive order); ``topics`` filters.
        A truncated file ends at its last complete message (``info`` says so)."""
        wanted = set(topics) if topics is not None else None
        factory = DecoderFactory()
        schemas, channels, decoders = {}, {}, {}
        for record in self._records({}):
            if isinstance(record, records.Schema):
                schemas[record.id] = record
            elif isinstance(record, records.Channel):
                channels[record.id] = record
            elif isinstance(record, records.Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    raise BagError(f"{self.path}: message on unknown channel "
                                   f"{record.channel_id}")
                if wanted is not None and channel.topic not in wanted:
                    continue
                schema = schemas.get(channel.schema_id)
                decoded = None
                if decode:
                    if channel.id not in decoders:
                        decoders[channel.id] = factory.decoder_for(channel.message_encoding,
                                                                   schema)
                    decoder = decoders[channel.id]
                    if decoder is None:
                        raise BagError(f"{self.path}: topic {channel.topic}: cannot decode "
                                       f"{channel.message_encoding!r} with this schema")
                    decoded = decoder(record.data)
                yield BagMessage(channel.topic, schema.name if schema else "",
                                 record.log_time, record.publish_time, record.sequence,
                                 record.data, decoded)

    def _records(self, end: dict) -> Iterator:
        """The file's records in order, after a ros2 header; stops at the first short or
        damaged record and leaves ``end["problem"]`` ('' for a complete file)."""
        end["problem"] = ""
        header, finished = False, False
        with open(self.path, "rb") as f:
            try:
                for record in StreamReader(f, validate_crcs=True).records:
                    if isinstance(record, records.Header):
                        header = True
                        _check_profile(self.path, record.profile)
                    elif isinstance(record, records.Footer):
                        finished = True
                    yield record
            except EndOfFile:
                end["problem"] = NO_FOOTER  # cut at or inside a record: the same for a reader
            except _READ_ERRORS as err:
                end["problem"] = f"{type(err).__name__}: {err}"
        if not header:
            raise BagError(f"{self.path}: no MCAP header record")
        if not finished and not end["problem"]:
            end["problem"] = NO_FOOTER

    def _scan_info(self) -> BagInfo:
        schemas, channels, metadata, counts, names = {}, {}, {}, {}, {}
        profile = library = ""
        end: dict = {}
        for record in self._records(end):
            if isinstance(record, records.Header):
                profile, library = record.profile, record.library
            elif isinstance(record, records.Schema):
                schemas[record.id] = record.name
            elif isinstance(record, records.Channel):
                names[record.id] = record.topic
                channels[record.topic] = (schemas.get(record.schema_id, ""),
                                          dict(record.metadata))
                counts.setdefault(record.topic, 0)
            elif isinstance(record, records.Metadata):
                metadata[record.name] = dict(record.metadata)
            elif isinstance(record, records.Message) and record.channel_id in names:
                counts[names[record.channel_id]] += 1
        return BagInfo(profile, library, channels, metadata, counts,
                       bool(end["problem"]), end["problem"])

    def _summary_info(self) -> BagInfo | None:
        """From the summary section; None when the file has none or no statistics."""
        try:
            with open(self.path, "rb") as f:
                reader = make_reader(f)
                header = reader.get_header()
                summary = reader.get_summary()
                if summary is None or summary.statistics is None:
                    return None
                metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        except _READ_ERRORS:
            return None
        _check_profile(self.path, header.profile)
        channels, counts = {}, {}
        stats = summary.statistics.channel_message_counts
        for cid, channel in sorted(summary.channels.items()):
            schema = summary.schemas.get(channel.schema_id)
            channels[channel.topic] = (schema.name if schema else "", dict(channel.metadata))
            counts[channel.topic] = counts.get(channel.topic, 0) + stats.get(cid, 0)
        return BagInfo(header.profile, header.library, channels, metadata, counts)


class BagReader:
    """A recording: one MCAP file, or a bag directory as rosbag2 writes it
    (``metadata.yaml`` and its split files, :class:`BagDirWriter`). ``messages()`` in
    order (split by split, each in file order), ``info`` the statistics of all of it.

    A directory's splits are those ``metadata.yaml`` lists, then any ``.mcap`` file in it
    that the index does not list yet (the split open when a recorder was killed), in
    split order; such a split is read up to its last complete chunk, and ``info`` says
    the recording is truncated."""

    def __init__(self, path):
        self.path = Path(path)
        self.unlisted: list[Path] = []  # a directory's splits its index does not list
        self.empty: list[Path] = []     # unlisted splits killed before their first byte
        if self.path.is_dir():
            listed = (read_metadata(self.path) or {}).get("relative_file_paths", [])
            paths = bag_files(self.path)
            self.empty = [f for f in paths if f.name not in listed and unstarted(f)]
            self.files = [McapFile(f) for f in paths if f not in self.empty]
            self.unlisted = [f.path for f in self.files if f.path.name not in listed]
        else:
            self.files = [McapFile(self.path)]

    @cached_property
    def info(self) -> BagInfo:
        if len(self.files) == 1 and not self.path.is_dir():
            return self.files[0].info
        if not self.files:
            return BagInfo(truncated=True, problem="; ".join(
                f"{f.name}: empty (the writer did not finish)" for f in self.empty))
        infos = [f.info for f in self.files]
        channels, metadata, counts = {}, {}, {}
        for i in infos:
            for topic, channel in i.channels.items():
                channels.setdefault(topic, channel)
            metadata.update(i.metadata)
            for topic, n in i.counts.items():
                counts[topic] = counts.get(topic, 0) + n
        problems = [f"{f.path.name}: {i.problem}" if i.problem else
                    f"{f.path.name}: not in {METADATA_FILE} (the writer did not finish)"
                    for f, i in zip(self.files, infos, strict=True)
                    if i.problem or f.path in self.unlisted]
        problems += [f"{f.name}: empty (the writer did not finish)" for f in self.empty]
        return BagInfo(infos[0].profile, infos[0].library, channels, metadata, counts,
                       bool(problems), "; ".join(problems))

    def messages(self, topics=None, decode: bool = True) -> Iterator[BagMessage]:
        for f in self.files:
            yield from f.messages(topics, decode)


def unstarted(path: Path) -> bool:
    """Whether ``path`` holds no more than the start of an MCAP file's magic (a split
    opened by a writer killed before its first bytes reached the disk)."""
    with open(path, "rb") as f:
        head = f.read(len(MAGIC))
    return MAGIC.startswith(head) and len(head) < len(MAGIC)


def _split_index(path: Path) -> tuple:
    """Sort key of a split file ``<name>_<N>.mcap``: N, then the name."""
    stem, _, index = path.stem.rpartition("_")
    return (int(index), stem) if index.isdigit() else (-1, path.stem)


def read_metadata(directory: Path) -> dict | None:
    """The ``rosbag2_bagfile_information`` of a bag directory's metadata.yaml; None when
    there is none; BagError when it is not rosbag2's."""
    index = Path(directory) / METADATA_FILE
    if not index.is_file():
        return None
    try:
        data = yaml.safe_load(index.read_text())
        info = data["rosbag2_bagfile_information"]
        info["relative_file_paths"] = list(info.get("relative_file_paths") or [])
    except (OSError, yaml.YAMLError, KeyError, TypeError) as err:
        raise BagError(f"{index}: not a rosbag2 metadata file ({type(err).__name__})") \
            from None
    return info


def bag_files(directory: Path) -> list[Path]:
    """The MCAP files of bag directory ``directory`` in order: those its metadata.yaml
    lists, then the .mcap files it does not list (see :class:`BagReader`)."""
    directory = Path(directory)
    info = read_metadata(directory)
    listed = [directory / Path(p).name for p in (info or {}).get("relative_file_paths", [])]
    missing = [p.name for p in listed if not p.is_file()]
    if missing:
        raise BagError(f"{directory}: {METADATA_FILE} lists files that are not there: "
                       f"{', '.join(missing)}")
    others = sorted((p for p in directory.glob("*.mcap") if p not in listed), key=_split_index)
    if info is None and not others:
        raise BagError(f"{directory}: not a bag directory (no {METADATA_FILE}, no .mcap "
                       "file)")
    files = listed + others
    if not files:
        raise BagError(f"{directory}: the bag holds no file yet")
    return files


def _check_profile(path: Path, profile: str):
    if profile != "ros2":
        raise BagError(f"{path}: MCAP profile {profile!r}, not a ROS 2 recording ('ros2')")


# --------------------------------------------------------------------------- recovery

#: Metadata record a recovered file gets: where it came from and how that file ended.
RECOVERED_METADATA = "uvg_ros_recovered"


def default_recovered_path(path: Path) -> Path:
    return path.with_name(f"{path.stem}.recovered{path.suffix or '.mcap'}")


def recover(path, output=None) -> dict:
    """Rewrite the recording ``path`` (typically one a killed recorder left without
    summary and footer) into a complete MCAP file ``output`` (default
    ``<stem>.recovered.mcap`` beside it) holding every record up to its last complete
    one: schemas, channels, messages, metadata. Returns {output, source, messages,
    counts {topic: n}, problem (how the source ended, '' if complete)}."""
    source = Path(path)
    if source.is_dir():
        if output is not None:
            raise BagError(f"{source}: a bag directory is recovered in place (as ros2 bag "
                           "reindex does); --output is for single files")
        return recover_directory(source)
    reader = McapFile(source)
    out = Path(output) if output is not None else default_recovered_path(source)
    if out.exists():
        raise BagError(f"{out}: exists already; give another --output")
    try:
        file = open(out, "wb")  # noqa: SIM115 (closed below)
    except OSError as err:
        raise BagError(f"{out}: cannot write ({err.strerror})") from None
    schemas: dict[int, int] = {}
    channels: dict[int, tuple[int, str]] = {}
    counts: dict[str, int] = {}
    end: dict = {}
    writer = Writer(file, compression=CompressionType.ZSTD)
    try:
        for record in reader._records(end):
            if isinstance(record, records.Header):
                writer.start(profile=record.profile, library=record.library)
            elif isinstance(record, records.Schema) and record.id not in schemas:
                schemas[record.id] = writer.register_schema(record.name, record.encoding,
                                                            record.data)
            elif isinstance(record, records.Channel) and record.id not in channels:
                channels[record.id] = (writer.register_channel(
                    record.topic, record.message_encoding, schemas.get(record.schema_id, 0),
                    dict(record.metadata)), record.topic)
                counts.setdefault(record.topic, 0)
            elif isinstance(record, records.Message) and record.channel_id in channels:
                channel, topic = channels[record.channel_id]
                writer.add_message(channel, record.log_time, record.data,
                                   record.publish_time, record.sequence)
                counts[topic] += 1
            elif isinstance(record, records.Metadata):
                writer.add_metadata(record.name, dict(record.metadata))
        writer.add_metadata(RECOVERED_METADATA, {"source": str(source),
                                                 "problem": end.get("problem", "")})
        writer.finish()
    except BaseException:
        file.close()
        out.unlink(missing_ok=True)
        raise
    file.close()
    return {"output": str(out), "source": str(source), "messages": sum(counts.values()),
            "counts": counts, "problem": end.get("problem", "")}


#: What a recovered split's unfinished original is renamed to (no longer a ``.mcap``).
UNFINISHED_SUFFIX = ".unfinished"


def recover_directory(directory: Path) -> dict:
    """Recover bag directory ``directory`` in place: each split without its footer (the
    one open when the recorder died) is rewritten by :func:`recover` into a complete
    file under its own name (the original kept as ``<name>.mcap.unfinished``), and
    metadata.yaml is rewritten to list every split. Returns what :func:`recover` does,
    for the whole directory."""
    files = bag_files(directory)
    listed = (read_metadata(directory) or {}).get("relative_file_paths", [])
    problems, counts = [], {}
    entries, topics = [], {}
    for path in files:
        if path.name not in listed and unstarted(path):
            problems.append(f"{path.name} was empty")
            os.replace(path, path.with_name(path.name + UNFINISHED_SUFFIX))
            continue
        problem = McapFile(path).info.problem
        if not problem and path.name not in listed:
            problems.append(f"{path.name} was complete but not in {METADATA_FILE}")
        if problem:
            problems.append(f"{path.name} ended in {problem}")
            work = path.with_name(path.name + ".recovering")
            work.unlink(missing_ok=True)
            recover(path, work)
            os.replace(path, path.with_name(path.name + UNFINISHED_SUFFIX))
            os.replace(work, path)
        split = McapFile(path)
        times = [m.log_time for m in split.messages(decode=False)]
        for topic, (kind, meta) in split.info.channels.items():
            qos = yaml.safe_load(meta.get("offered_qos_profiles") or "[]") or []
            topics.setdefault(topic, (kind, qos, meta.get("topic_type_hash", "")))
        for topic, n in split.info.counts.items():
            counts[topic] = counts.get(topic, 0) + n
        entries.append({"path": path.name,
                        "starting_time": {"nanoseconds_since_epoch": min(times, default=0)},
                        "duration": {"nanoseconds": max(times, default=0) -
                                     min(times, default=0)},
                        "message_count": len(times)})
    write_index(directory, entries, topics, counts, "uvg_ros bag recover")
    return {"output": str(directory), "source": str(directory),
            "messages": sum(counts.values()), "counts": counts, "problem": "; ".join(problems),
            "directory": True}


def recover_summary(result: dict) -> str:
    """The one line ``uvg-ros bag recover`` prints."""
    if result.get("directory"):
        how = result["problem"] if result["problem"] else "every split was complete"
    else:
        how = f"it ended in {result['problem']}" if result["problem"] else "it was complete"
    return (f"{result['output']}: recovered {result['messages']} messages "
            f"({result['counts'].get('/joint_states', 0)} on /joint_states) of "
            f"{result['source']}; {how}")


# --------------------------------------------------------------------------- command line


def add_arguments(parser):
    """``uvg-ros bag``'s subcommands (the CLI registers this with ``run``)."""
    sub = parser.add_subparsers(dest="bag_command", metavar="ACTION", required=True)
    p = sub.add_parser("recover", help="make a readable recording of a killed recorder's "
                       "output (every complete chunk)",
                       description="Rewrite an MCAP file without summary or footer (a "
                       "recorder killed mid-run) into a complete one; in a bag directory, "
                       "each such split, in place, and its metadata.yaml.")
    p.add_argument("bag", metavar="PATH", help="the unfinished recording: an .mcap file or "
                   "a bag directory")
    p.add_argument("--output", metavar="FILE",
                   help="file to write (default: <stem>.recovered.mcap beside PATH; single "
                   "files only)")


def run(args) -> int:
    """``uvg-ros bag recover``: 0 and one summary line on stdout; BagError otherwise."""
    print(recover_summary(recover(args.bag, args.output)))
    return 0


def main(argv=None) -> int:
    """``python -m uvg_ros.ros.bag ACTION ...``: the same as ``uvg-ros bag``."""
    import argparse

    parser = argparse.ArgumentParser(prog="uvg-ros bag", description="MCAP recordings")
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run(args)
    except UvgError as err:
        print(f"uvg-ros: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
