"""Recovery of a killed writer's output (``uvg-ros bag recover``): every complete chunk
of a file without summary or footer rewritten into a complete file; in a bag directory
each such split in place, listed in ``metadata.yaml``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import yaml
from mcap import records
from mcap.writer import CompressionType, Writer

from uvg_ros.errors import UvgError
from uvg_ros.ros.bag.format import METADATA_FILE, BagError
from uvg_ros.ros.bag.reader import McapFile, bag_files, read_metadata, unstarted
from uvg_ros.ros.bag.writer import write_index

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
