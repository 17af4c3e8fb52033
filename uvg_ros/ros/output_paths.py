"""Output paths checked before any work starts (no rclpy, no node): a path that cannot be
written is one ``UvgError`` line naming it and why, not a traceback after the work.

Writability is tried, not inferred from permission bits: ``os.access`` answers yes to
root for a read-only mount's or /proc's directories, where a ``mkdir`` then fails. The
check creates a directory of its own in the nearest existing ancestor of the path and
removes it at once, so nothing is left behind.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from uvg_ros.errors import UvgError


def _nearest_existing(path: Path) -> Path:
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def directory_problem(path) -> str | None:
    """Why ``path`` cannot be used as a directory to write in (None: it can): it exists
    and is not a directory, its nearest existing ancestor is not one, or writing there
    fails."""
    target = Path(path)
    if target.exists() and not target.is_dir():
        return "is not a directory"
    base = _nearest_existing(target)
    if not base.is_dir():
        return f"{base} is not a directory"
    try:
        probe = tempfile.mkdtemp(prefix=".uvg-ros-write-check-", dir=base)
    except OSError as err:
        where = "" if base == target else f" ({base})"
        return f"cannot write there{where}: {err.strerror or err}"
    os.rmdir(probe)
    return None


def _lead(path, name: str) -> str:
    return f"{name} {path}" if name else str(path)


def check_directory(path, name: str = "") -> None:
    """UvgError unless ``path`` is a directory that exists and can be written, or one
    that can be created. ``name`` (an option) starts the line when given."""
    if (why := directory_problem(path)) is not None:
        raise UvgError(f"{_lead(path, name)}: {why}")


def check_file(path, name: str = "") -> None:
    """UvgError unless a file can be written at ``path``: not a directory, in a directory
    that exists and can be written or can be created."""
    target = Path(path)
    if target.is_dir():
        why: str | None = "is a directory"
    elif target.exists() and not target.is_file():
        why = "is not a regular file"
    else:
        why = directory_problem(target.parent)
        if why == "is not a directory":
            why = f"{target.parent} is not a directory"
    if why is not None:
        raise UvgError(f"{_lead(path, name)}: {why}")


def check_bag(bag: Path, logs: Path) -> None:
    """The checks of ``uvg-ros run``'s ``--bag``: one MCAP file where ``bag`` ends in
    ``.mcap``, else a bag directory; beside it, the run's log directory ``logs``."""
    if bag.suffix == ".mcap":
        check_file(bag, "--bag")
    elif bag.exists() and not bag.is_dir():
        raise UvgError(f"--bag {bag}: is a file, not a bag directory (give a new "
                       "directory, or a path ending in .mcap for one MCAP file)")
    else:
        check_directory(bag, "--bag")
    if (why := directory_problem(logs)) is not None:
        raise UvgError(f"--bag {bag}: its log directory {logs}: {why}")


class CreatedDirectories:
    """Directories made for a run (``make``), removed again by ``undo`` when the run
    never started: a failed start leaves nothing that would refuse a retry."""

    def __init__(self):
        self.made: list[Path] = []

    def make(self, path: Path) -> None:
        missing = []
        p = Path(path)
        while not p.exists() and p != p.parent:
            missing.append(p)
            p = p.parent
        path.mkdir(parents=True, exist_ok=True)
        self.made.extend(reversed(missing))  # outermost first

    def undo(self) -> None:
        for path in reversed(self.made):  # innermost first
            shutil.rmtree(path, ignore_errors=True)
        self.made.clear()
