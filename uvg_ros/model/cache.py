"""The design cache: a directory (``$UVG_ROS_CACHE`` or ``~/.cache/uvg_ros``) of results
that are slow to make and keyed by everything they depend on (generated C libraries,
foot fits, gaits, start states). An optimisation only: anything missing or unreadable
is made again. No CasADi here, so that light users (the launcher's parameter check, a
foot fit) need not load it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path


def cache_dir() -> Path:
    base = os.environ.get("UVG_ROS_CACHE") or os.path.join(Path.home(), ".cache", "uvg_ros")
    return Path(base)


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


def store_json_entry(path: Path, key: str, value) -> None:
    """Set ``key`` in the JSON object kept in ``path`` (a missing or unreadable file
    starts empty), written atomically."""
    entries = read_json(path)
    if not isinstance(entries, dict):
        entries = {}
    entries[key] = value
    write_json_atomic(path, entries)


def read_json(path: Path):
    """The JSON value in ``path``, or None when it is missing or unreadable."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def scipy_version() -> str:
    """SciPy's version, part of the keys of what SciPy computed (a foot's fit, DOP853's
    tableau): the top-level package only, ~0.07 s with NumPy loaded."""
    import scipy

    return scipy.__version__
