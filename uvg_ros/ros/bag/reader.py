"""Reading recordings of either layout (:class:`BagReader`): messages decoded with the
schemas stored in the file, statistics from its summary or a scan; a file cut short is
read up to its last complete record and says so.
"""

from __future__ import annotations

import io
import mmap
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import yaml
from mcap import records
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader, get_chunk_data_stream
from mcap_ros2.decoder import DecoderFactory

from uvg_ros.ros.bag.format import MAGIC, METADATA_FILE, NO_FOOTER, BagError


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

    def messages(self, topics=None, decode: bool = True,
                 undecoded=()) -> Iterator[BagMessage]:
        """Messages in file order (for a recorder, receive order); ``topics`` filters;
        those on ``undecoded`` topics (or all, ``decode`` False) come with their bytes
        alone. A truncated file ends at its last complete message (``info`` says so)."""
        undecoded = frozenset(undecoded)
        wanted = set(topics) if topics is not None else None
        factory = DecoderFactory()
        schemas, channels, decoders = {}, {}, {}
        # A complete file is walked by _chunk_records, which skips the messages of
        # channels not wanted (wanted_ids) unread; a damaged one by mcap's reader.
        wanted_ids: set[int] | None = None if wanted is None else set()
        walk = self._records({}) if self.info.truncated else self._chunk_records(wanted_ids)
        for record in walk:
            if isinstance(record, records.Schema):
                schemas[record.id] = record
            elif isinstance(record, records.Channel):
                channels[record.id] = record
                if wanted_ids is not None and record.topic in wanted:
                    wanted_ids.add(record.id)
            elif isinstance(record, records.Message):
                channel = channels.get(record.channel_id)
                if channel is None:
                    raise BagError(f"{self.path}: message on unknown channel "
                                   f"{record.channel_id}")
                if wanted is not None and channel.topic not in wanted:
                    continue
                schema = schemas.get(channel.schema_id)
                decoded = None
                if decode and channel.topic not in undecoded:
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

    def _chunk_records(self, wanted_ids: set[int] | None) -> Iterator:
        """The records of a complete file as ``_records`` gives them (header, schemas,
        channels, messages, footer), its chunks decompressed and walked here instead of
        by mcap's reader, which builds a Python object for every record and message
        index entry (most of the time a long recording takes to read): a message on a
        channel not in ``wanted_ids`` (None: every channel) is skipped unread, and the
        indexes, statistics and summary are not read at all. Stops, as ``_records``
        does, at the first record that is cut short or whose chunk fails its CRC."""
        with open(self.path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) \
                as data:
            at, size = len(MAGIC), len(data)
            while at + 9 <= size:
                op, length = struct.unpack_from("<BQ", data, at)
                body, at = at + 9, at + 9 + length
                if at > size:
                    return
                if op == Opcode.CHUNK:
                    content = _chunk_content(data, body, at)
                    if content is None:
                        return
                    yield from _inner_records(content, wanted_ids)
                elif op == Opcode.HEADER:
                    header = records.Header.read(_stream(data[body:at]))
                    _check_profile(self.path, header.profile)
                    yield header
                elif op in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
                    yield from _inner_records(data[at - length - 9:at], wanted_ids)
                elif op == Opcode.FOOTER:
                    return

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


def _stream(content: bytes) -> ReadDataStream:
    return ReadDataStream(io.BytesIO(content))


def _chunk_content(data, body: int, end: int) -> bytes | None:
    """The records of the chunk record at ``data[body:end]``, decompressed as mcap's
    reader does; None when that fails or its CRC does not match."""
    try:
        chunk = records.Chunk.read(_stream(data[body:end]))
        stream, size = get_chunk_data_stream(chunk, validate_crc=True)
        return stream.read(size)
    except _READ_ERRORS:
        return None


def _inner_records(content: bytes, wanted_ids: set[int] | None) -> Iterator:
    """The schema, channel and message records of a chunk's ``content`` (the messages
    of channels not in ``wanted_ids`` skipped unread, unless it is None)."""
    at, size = 0, len(content)
    while at + 9 <= size:
        op, length = struct.unpack_from("<BQ", content, at)
        body, at = at + 9, at + 9 + length
        if at > size:
            return
        if op == Opcode.MESSAGE:
            (channel,) = struct.unpack_from("<H", content, body)
            if wanted_ids is None or channel in wanted_ids:
                sequence, log_time, publish_time = struct.unpack_from("<IQQ", content,
                                                                      body + 2)
                yield records.Message(channel_id=channel, sequence=sequence,
                                      log_time=log_time, publish_time=publish_time,
                                      data=bytes(content[body + 22:at]))
        elif op == Opcode.CHANNEL:
            yield records.Channel.read(_stream(content[body:at]))
        elif op == Opcode.SCHEMA:
            yield records.Schema.read(_stream(content[body:at]))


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

    def messages(self, topics=None, decode: bool = True,
                 undecoded=()) -> Iterator[BagMessage]:
        for f in self.files:
            yield from f.messages(topics, decode, undecoded)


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
