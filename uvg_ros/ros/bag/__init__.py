"""MCAP recordings the way rosbag2 writes them, and a reader for them (no rclpy here):
``format`` (names, schemas), ``writer``, ``reader``, ``recovery``; the names below are
the package's interface.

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

Importing the package costs nothing: each name below is imported from its module on
first use (a recorder writes and never reads, and starts faster without the readers).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

#: The package's names, by the module that defines them.
_MODULES = {
    "format": ("BIPED_METADATA", "INFINITE_NS", "MAGIC", "METADATA_FILE", "NO_FOOTER",
               "BagError", "message_definition", "qos_yaml", "type_hash"),
    "reader": ("BagInfo", "BagMessage", "BagReader", "McapFile", "bag_files"),
    "recovery": ("RECOVERED_METADATA", "add_arguments", "main", "recover",
                 "recover_summary", "run"),
    "writer": ("BagDirWriter", "BagWriter", "earlier_recording", "open_writer"),
}
_MODULE_OF = {name: module for module, names in _MODULES.items() for name in names}

if TYPE_CHECKING:
    from uvg_ros.ros.bag.format import (
        BIPED_METADATA,
        INFINITE_NS,
        MAGIC,
        METADATA_FILE,
        NO_FOOTER,
        BagError,
        message_definition,
        qos_yaml,
        type_hash,
    )
    from uvg_ros.ros.bag.reader import BagInfo, BagMessage, BagReader, McapFile, bag_files
    from uvg_ros.ros.bag.recovery import (
        RECOVERED_METADATA,
        add_arguments,
        main,
        recover,
        recover_summary,
        run,
    )
    from uvg_ros.ros.bag.writer import (
        BagDirWriter,
        BagWriter,
        earlier_recording,
        open_writer,
    )


def __getattr__(name: str):
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


__all__ = ["BIPED_METADATA", "INFINITE_NS", "MAGIC", "METADATA_FILE", "NO_FOOTER",
           "RECOVERED_METADATA", "BagDirWriter", "BagError", "BagInfo", "BagMessage",
           "BagReader", "BagWriter", "McapFile", "add_arguments", "bag_files",
           "earlier_recording", "main", "message_definition", "open_writer", "qos_yaml",
           "recover", "recover_summary", "run", "type_hash"]
