"""recorder: every message of the run into a bag, as rosbag2 writes it: a bag directory
(metadata.yaml and .mcap splits of ``split_duration`` s or ``split_size`` bytes), or one
MCAP file when ``bag_path`` ends in ``.mcap`` (``uvg_ros.ros.bag.open_writer``).

Subscribes *raw* (the CDR bytes are written as received, never re-serialised) to each
topic of ``topics``, reliable, keep last ``qos_depth``, transient local where the topic
map latches the topic. A channel is created when its first message arrives, with the
publishers' QoS (from the graph) and the type hash (``uvg_ros.ros.bag``). On SIGINT or
SIGTERM it takes what is still queued, then writes the summary and closes the file;
the counts of received messages per topic go to the log and into the file's metadata
record ``uvg_ros_recorder``.

Crash safety: every ``FLUSH_S`` the open chunk is closed and written out
(``BagWriter.flush``), so a recorder killed without warning loses at most the last
``FLUSH_S`` of messages (and a chunk fills at ``chunk_size`` bytes in between); its file
(or, in a bag directory, its open split) lacks only the summary and footer, which
``uvg-ros bag recover`` writes; the directory's other splits are complete and indexed.
"""

from __future__ import annotations

import importlib
import json
import time
from datetime import datetime
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import QoSProfile

from uvg_ros.errors import ParameterError
from uvg_ros.model import params as biped_params
from uvg_ros.ros import topics
from uvg_ros.ros.bag import BIPED_METADATA, INFINITE_NS, BagError, open_writer
from uvg_ros.ros.node_params import RECORDER
from uvg_ros.ros.nodes import parameters, process
from uvg_ros.ros.nodes.common import EXIT_OK, qos
from uvg_ros.ros.nodes.parameters import declare
from uvg_ros.ros.topics import Topic

NAME = "recorder"
#: Interval of the flush that closes the open chunk, wall s: what a SIGKILL can lose.
FLUSH_S = 0.25
#: At a stop, the recorder takes what is still queued until this long (wall s) brings
#: nothing new: 1 s while a publisher of its topics is still there (0.15 s lost the tail
#: of a run whose recorder a loaded machine had left behind), QUIET_ALONE_S once none is
#: (what they sent is then all in this process: nothing more can come), DRAIN_MAX_S in
#: all (within the launcher's 20 s grace).
QUIET_S, QUIET_ALONE_S, DRAIN_MAX_S = 1.0, 0.2, 15.0


def drain(spin, received, publishers_left, clock=time.monotonic) -> float:
    """Call ``spin(0.05)`` until nothing new came (``received()``: the count so far) for
    QUIET_S, or QUIET_ALONE_S while ``publishers_left()`` is 0, or for DRAIN_MAX_S in
    all; the wall time it took."""
    start = clock()
    quiet_since, count = start, received()
    while clock() - start < DRAIN_MAX_S:
        spin(0.05)
        now = clock()
        if received() != count:
            quiet_since, count = now, received()
        elif now - quiet_since >= (QUIET_S if publishers_left() else QUIET_ALONE_S):
            break
    return clock() - start


def parse_topic(entry: str) -> Topic:
    """'/name' (a topic of the stack) or '/name:pkg/msg/Type' -> Topic."""
    name, _, type_name = entry.partition(":")
    if not name.startswith("/"):
        raise ParameterError(f"{NAME}: parameter 'topics': {entry!r} must start with '/'")
    if type_name:
        if len(type_name.split("/")) != 3:
            raise ParameterError(f"{NAME}: parameter 'topics': {entry!r}: type must be "
                                 "pkg/msg/Type")
        known = topics.BY_NAME.get(name)
        return Topic(name, type_name, "?", "?", "?", depth=known.depth if known else 100,
                     latched=known.latched if known else False)
    if name not in topics.BY_NAME:
        raise ParameterError(f"{NAME}: parameter 'topics': {name} is not a topic of the "
                             f"stack; give its type as {name}:pkg/msg/Type")
    return topics.BY_NAME[name]


def message_class(type_name: str):
    pkg, ns, name = type_name.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.{ns}"), name)
    except (ImportError, AttributeError):
        raise ParameterError(f"{NAME}: parameter 'topics': type {type_name} is not "
                             "installed") from None


def _ns(duration) -> int:
    ns = int(duration.nanoseconds)
    return INFINITE_NS if ns <= 0 or ns >= INFINITE_NS else ns


def qos_dict(profile: QoSProfile) -> dict:
    """A publisher's QoS as the plain dict uvg_ros.ros.bag.qos_yaml writes."""
    return {"history": profile.history.short_key, "depth": profile.depth,
            "reliability": profile.reliability.short_key,
            "durability": profile.durability.short_key,
            "deadline": _ns(profile.deadline), "lifespan": _ns(profile.lifespan),
            "liveliness": profile.liveliness.short_key,
            "liveliness_lease_duration": _ns(profile.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": profile.avoid_ros_namespace_conventions}


class Recorder(Node):
    def __init__(self):
        super().__init__(NAME)
        v = self.values = declare(self, RECORDER)
        path = v["bag_path"] or f"bags/run-{datetime.now():%Y%m%d-%H%M%S}"
        self.path = Path(path).expanduser().resolve()
        self.topics = [parse_topic(entry) for entry in v["topics"]]
        classes = {t.name: message_class(t.type) for t in self.topics}
        try:
            # the URDF, sent once, opens every split: a split opened alone shows the robot
            self.writer = open_writer(self.path, v["compression"], v["chunk_size"],
                                      v["split_duration"], v["split_size"],
                                      repeated=(topics.ROBOT_DESCRIPTION.name,))
        except BagError as err:
            raise ParameterError(f"{NAME}: parameter 'bag_path': {err}") from None
        if v["biped_file"]:
            design = biped_params.load(parameters.data_file(NAME, v["biped_file"], "biped_file"))
            self.writer.add_metadata(BIPED_METADATA, {
                "name": design.name, "source": v["biped_file"],
                "params_json": json.dumps(biped_params.to_dict(design))})
            self.writer.flush()
        self.finished = False
        self.exit_code = EXIT_OK
        self.received = {t.name: 0 for t in self.topics}
        self.started = time.time()
        for t in self.topics:
            self.create_subscription(classes[t.name], t.name, self._callback(t),
                                     qos(t, v["qos_depth"]), raw=True)
        self.create_timer(FLUSH_S, self.writer.flush)
        self.get_logger().info(f"recording {len(self.topics)} topics to {self.path}")

    def _callback(self, topic: Topic):
        def on_message(data: bytes, info):
            self.on_message(topic, data, info)
        return on_message

    def on_message(self, topic: Topic, data: bytes, info):
        if not self.writer.has_topic(topic.name):
            offered = [qos_dict(e.qos_profile)
                       for e in self.get_publishers_info_by_topic(topic.name)]
            self.writer.add_topic(topic.name, topic.type, offered)
        received = info.get("received_timestamp") or time.time_ns()
        sent = info.get("source_timestamp") or received
        self.writer.write(topic.name, data, received, sent,
                          info.get("publication_sequence_number") or 0)
        self.received[topic.name] += 1

    def publishers_left(self) -> int:
        """Publishers on the graph of the topics recorded (this node publishes none)."""
        return sum(self.count_publishers(t.name) for t in self.topics)

    def close(self, reason: str, spin=None):
        if spin is not None:  # take what is still queued (``drain``)
            drain(spin, lambda: sum(self.received.values()), self.publishers_left)
        counts = {name: n for name, n in self.received.items()}
        self.writer.add_metadata("uvg_ros_recorder", {
            **{f"received {name}": n for name, n in counts.items()},
            "stopped_by": reason, "started_unix": f"{self.started:.3f}",
            "stopped_unix": f"{time.time():.3f}"})
        self.writer.close()
        total = sum(counts.values())
        self.get_logger().info(f"wrote {total} messages to {self.path} ({reason}): "
                               + ", ".join(f"{k} {n}" for k, n in counts.items() if n))


def main(args=None) -> int:
    return process.run(Recorder, NAME, args)


if __name__ == "__main__":
    raise SystemExit(main())
