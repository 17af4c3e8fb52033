"""MCAP recordings the way rosbag2 writes them, and a reader for them (no rclpy here).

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
Foxglove) opens.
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


class BagReader:
    """One recording: ``messages()`` in file order, ``info`` its statistics."""

    def __init__(self, path):
        self.path = Path(path)
        if not self.path.is_file():
            raise BagError(f"{self.path}: no such file")
        with open(self.path, "rb") as f:
            head = f.read(8)
        if head != b"\x89MCAP0\r\n":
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
        raise BagError(f"{source}: is a directory, not an MCAP file")
    reader = BagReader(source)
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


def recover_summary(result: dict) -> str:
    """The one line ``uvg-ros bag recover`` prints."""
    how = f"it ended in {result['problem']}" if result["problem"] else "it was complete"
    return (f"{result['output']}: recovered {result['messages']} messages "
            f"({result['counts'].get('/joint_states', 0)} on /joint_states) of "
            f"{result['source']}; {how}")


# --------------------------------------------------------------------------- command line


def add_arguments(parser):
    """``uvg-ros bag``'s subcommands (the CLI registers this with ``run``)."""
    sub = parser.add_subparsers(dest="bag_command", metavar="ACTION", required=True)
    p = sub.add_parser("recover", help="make a readable MCAP file of a killed recorder's "
                       "output (every complete chunk)",
                       description="Rewrite an MCAP file without summary or footer (a "
                       "recorder killed mid-run) into a complete one.")
    p.add_argument("bag", metavar="PATH.mcap", help="the unfinished recording")
    p.add_argument("--output", metavar="FILE",
                   help="file to write (default: <stem>.recovered.mcap beside PATH)")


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
