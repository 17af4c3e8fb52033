"""Process supervision of a run: how a node's exit reads (``exit_text``), the lines of
its log shown with a problem (``last_error_line``, for people: nothing is decided from
them), grace periods, and the scheduling each process got (read from /proc).
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

GRACE_S = {"biped_sim": 10.0, "recorder": 20.0}
DEFAULT_GRACE_S = 8.0


def exit_text(code: int | None) -> str:
    """A process's exit status in words: 'code 1', 'killed by SIGKILL'."""
    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            pass
    return f"code {code}"


def log_line(line: str) -> tuple[str, str]:
    """(level, message) of a line of rclpy's logger, ``[LEVEL] [stamp] [node]: message``;
    ("", line) for any other line (a traceback's, a print's)."""
    if line.startswith("["):
        level, _, rest = line[1:].partition("] [")
        _stamp, _, rest = rest.partition("] [")
        _node, sep, message = rest.partition("]: ")
        if sep and level.isalpha() and level.isupper():
            return level, message
    return "", line


def last_error_line(log: Path) -> str:
    """The last line of a node's log that is not INFO/WARN/DEBUG, without rclpy's prefix
    ("" if there is none): shown with a problem, for people."""
    try:
        lines = log.read_text(errors="replace").splitlines()
    except OSError:
        return ""
    for line in reversed(lines):
        level, message = log_line(line)
        if line.strip() and level not in ("INFO", "WARN", "DEBUG"):
            return message.strip()
    return ""


def fifo_priority(pid: int) -> int | None:
    """The SCHED_FIFO priority of process ``pid``'s main thread (0: another policy;
    None: the process is gone or this system cannot tell)."""
    try:
        if os.sched_getscheduler(pid) != os.SCHED_FIFO:
            return 0
        return os.sched_getparam(pid).sched_priority
    except (OSError, AttributeError):
        return None


def scheduler_slice_us(pid: int) -> float | None:
    """The scheduler slice (us) of process ``pid``'s main thread, from /proc/PID/sched
    (None: the process is gone or this kernel does not show it)."""
    try:
        for line in Path(f"/proc/{pid}/sched").read_text().splitlines():
            if line.startswith("se.slice"):
                return int(line.split()[-1]) / 1000
    except (OSError, ValueError):
        return None
    return None
