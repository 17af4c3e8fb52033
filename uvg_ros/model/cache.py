"""The design cache: a directory (``$UVG_ROS_CACHE`` or ``~/.cache/uvg_ros``) of results
that are slow to make and keyed by everything they depend on (generated C libraries,
foot fits, DOP853's tableau, gait seeds, start states). An optimisation only: anything
missing, unreadable or not what its key says is made again, and a cache that cannot be
written is skipped. No CasADi here, so that light users (the launcher's parameter check,
a foot fit) need not load it.

One way to key and keep a result, for every cache:

- ``cache_key(*inputs)``: a hash of what the result depends on; any input that changes
  changes the key, so a stale result is never found, only left behind.
- ``CacheFile``: one result per file (``cache_file(kind, *inputs)`` puts it at
  ``<cache>/<kind>/<key>.json``); written atomically, with its key inside, and handed to
  the caller's ``parse`` on load, so a damaged or foreign file is recomputed, not trusted.
- ``CacheTable``: many small results in one JSON object keyed by ``cache_key`` (seeds,
  start states), each entry checked by ``parse`` the same way.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")

#: What a ``parse`` may raise for a record that is not what it should be.
MALFORMED = (TypeError, KeyError, ValueError, IndexError, AttributeError)


def cache_dir() -> Path:
    base = os.environ.get("UVG_ROS_CACHE") or os.path.join(Path.home(), ".cache", "uvg_ros")
    return Path(base)


def cache_key(*inputs, length: int = 24) -> str:
    """The hex SHA-256 (first ``length`` digits) of ``inputs`` in order: bytes as they
    are, strings as UTF-8, anything else as canonical JSON (sorted keys; floats by their
    shortest round-trip repr, so exact). Each input is framed by its type and length, so
    ("ab", "c") and ("a", "bc") differ."""
    digest = hashlib.sha256()
    for value in inputs:
        if isinstance(value, bytes):
            tag, data = b"b", value
        elif isinstance(value, str):
            tag, data = b"s", value.encode()
        else:
            tag, data = b"j", json.dumps(value, sort_keys=True).encode()
        digest.update(tag + str(len(data)).encode() + b":" + data)
    return digest.hexdigest()[:length]


def write_json_atomic(path: Path, value) -> None:
    """Write ``value`` as JSON to ``path`` through a rename, so that concurrent writers
    and readers never see half a file. A cache is an optimisation only: an OSError
    (read-only or full disk) is swallowed."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(value))
        os.replace(tmp, path)
    except OSError:
        pass


def read_json(path: Path):
    """The JSON value in ``path``, or None when it is missing or unreadable."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _parsed(value, parse: Callable[[Any], T | None]) -> T | None:
    try:
        return parse(value)
    except MALFORMED:
        return None


class CacheFile:
    """One cached result: the JSON file ``path`` holding ``{"key": key, "value": ...}``."""

    def __init__(self, path: Path, key: str):
        self.path, self.key = Path(path), key

    def load(self, parse: Callable[[Any], T | None]) -> T | None:
        """``parse(value)`` of the stored value; None when the file is missing, damaged
        or holds another key, or ``parse`` refuses it (returns None or raises one of
        MALFORMED)."""
        record = read_json(self.path)
        if not isinstance(record, dict) or record.get("key") != self.key \
                or "value" not in record:
            return None
        return _parsed(record["value"], parse)

    def store(self, value) -> None:
        """Keep ``value`` (JSON data), atomically; nothing when the cache is not writable."""
        write_json_atomic(self.path, {"key": self.key, "value": value})

    def get_or_make(self, make: Callable[[], T], parse: Callable[[Any], T | None],
                    dump: Callable[[T], Any]) -> T:
        """The stored result if ``parse`` accepts it, else ``make()``, stored as
        ``dump(result)``."""
        found = self.load(parse)
        if found is None:
            found = make()
            self.store(dump(found))
        return found


def cache_file(kind: str, *inputs) -> CacheFile:
    """The cache file of a result of ``kind`` made from ``inputs`` (``cache_key``)."""
    key = cache_key(kind, *inputs)
    return CacheFile(cache_dir() / kind / f"{key}.json", key)


class CacheTable:
    """Small cached results as entries of one JSON object in ``path`` (a missing or
    unreadable file is an empty table). Concurrent writers may drop each other's new
    entry (each rewrites the whole file atomically): it is made again next time."""

    def __init__(self, path: Path):
        self.path = Path(path)

    def get(self, key: str, parse: Callable[[Any], T | None]) -> T | None:
        """``parse`` of the entry at ``key``; None when absent or refused (see
        ``CacheFile.load``)."""
        entries = read_json(self.path)
        if not isinstance(entries, dict) or key not in entries:
            return None
        return _parsed(entries[key], parse)

    def put(self, key: str, value) -> None:
        """Set the entry ``key`` to ``value`` (JSON data), written atomically."""
        entries = read_json(self.path)
        if not isinstance(entries, dict):
            entries = {}
        entries[key] = value
        write_json_atomic(self.path, entries)


def store_json_entry(path: Path, key: str, value) -> None:
    """Set ``key`` in the JSON object kept in ``path``: ``CacheTable(path).put``
    (kept for callers not moved to ``CacheTable`` yet)."""
    CacheTable(path).put(key, value)


def scipy_version() -> str:
    """SciPy's version, part of the keys of what SciPy computed (a foot's fit, DOP853's
    tableau): the top-level package only, ~0.07 s with NumPy loaded."""
    import scipy

    return scipy.__version__
