"""What a recording is made of, as rosbag2 writes it: the names and constants of the
format, ``BagError``, and each type's schema text (``message_definition``: the ``.msg``
file and its dependencies, rosbag2's layout), type hash and QoS YAML.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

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
