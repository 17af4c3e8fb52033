"""Progress of long work on stderr: a live line on a terminal, plain lines otherwise.

Anything that can take more than about two seconds (a slope scan, a walk, TOPT passes,
code generation, a sweep) reports through :func:`bar` (known amount of work) or
:func:`activity` (unknown amount). What the user sees:

* stderr is a terminal: one live line drawn by rich (bar, count, elapsed, detail),
  replaced by a one-line summary when the work ends;
* stderr is a file or a pipe (CI, ``2> log``): nothing for the first
  :data:`QUIET_START` seconds (so quick commands stay silent), then a plain line every
  ``interval`` seconds and one at the end;
* quiet (``configure(quiet=True)``, the CLI's ``--quiet``, or ``UVG_ROS_QUIET=1`` in
  the environment): nothing.

stdout is never touched, so ``--json`` output stays one object. The core may use this
module (it is shared by every layer, like ``errors``); it knows nothing of ROS.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import IO, Any

#: Seconds of silence before plain (non-terminal) progress lines start.
QUIET_START = 2.0
#: Default seconds between plain progress lines.
PLAIN_INTERVAL = 5.0

_settings: dict = {"quiet": None, "stream": None}
_clock = time.monotonic  # what Progress measures elapsed time with


def configure(quiet: bool | None = None, stream: IO[str] | None = None):
    """Silence progress (``quiet``) or send it to ``stream`` instead of sys.stderr;
    None leaves a setting to the environment (UVG_ROS_QUIET) and sys.stderr."""
    _settings.update(quiet=quiet, stream=stream)


@contextmanager
def silenced():
    """No progress from the block (work run on behalf of a caller that reports it, e.g.
    one point of a sweep); the earlier setting is restored after it."""
    before = _settings["quiet"]
    _settings["quiet"] = True
    try:
        yield
    finally:
        _settings["quiet"] = before


def quiet() -> bool:
    if _settings["quiet"] is not None:
        return bool(_settings["quiet"])
    return os.environ.get("UVG_ROS_QUIET", "") not in ("", "0")


def _stream() -> IO[str]:
    return _settings["stream"] or sys.stderr


class Progress:
    """One piece of work: ``advance`` it, set ``detail``; ``total`` None: unknown."""

    def __init__(self, label: str, total: float | None, unit: str, interval: float):
        self.label, self.total, self.unit, self.interval = label, total, unit, interval
        self.clock = _clock
        self.done = 0.0
        self.detail = ""
        self.start = self.clock()
        self.last_line: float | None = None  # when the last plain line was written
        self.printed = False
        self._live: Any = None  # rich Progress on a terminal
        self._task: Any = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._ticker: threading.Thread | None = None  # writes plain lines meanwhile

    # ------------------------------------------------------------------ reporting
    def advance(self, amount: float = 1, detail: str | None = None):
        self.update(self.done + amount, detail)

    def update(self, done: float | None = None, detail: str | None = None):
        if done is not None:
            self.done = done
        if detail is not None:
            self.detail = detail
        if self._live is not None:
            self._live.update(self._task, completed=self.done, detail=self.detail)
        else:
            self.tick()

    def log(self, message: str):
        """One line of its own (e.g. a finished item), above the live line on a
        terminal; silent when quiet."""
        if self._live is not None:
            self._live.console.print(message, markup=False, highlight=False)
        else:
            print(message, file=_stream(), flush=True)

    def tick(self):
        """Write a plain line if one is due (the ticker thread calls this too, so a
        single long call still reports)."""
        with self._lock:
            now = self.clock()
            due = self.last_line is None and now - self.start >= QUIET_START
            if due or (self.last_line is not None and now - self.last_line >= self.interval):
                self._plain(now)

    def line(self, now: float | None = None, final: bool = False) -> str:
        """The plain progress line: 'label: 3/10 steps (30 %), 4.1 s[, detail]'."""
        elapsed = (self.clock() if now is None else now) - self.start
        if self.total:
            amount = f"{_num(self.done)}/{_num(self.total)}{_unit(self.unit)} " \
                     f"({100 * self.done / self.total:.0f} %)"
        else:
            amount = f"{_num(self.done)}{_unit(self.unit)}" if self.done else ""
        eta = ""
        if self.total and 0 < self.done < self.total and not final:
            eta = f"eta {elapsed / self.done * (self.total - self.done):.0f} s"
        parts = [p for p in (("done" if final else ""), amount, f"{elapsed:.1f} s", eta,
                             self.detail) if p]
        return f"{self.label}: " + ", ".join(parts)

    def _plain(self, now: float):
        print(self.line(now), file=_stream(), flush=True)
        self.last_line, self.printed = now, True

    # ------------------------------------------------------------------ life cycle
    def _open(self, terminal: bool):
        if not terminal:
            self._ticker = threading.Thread(target=self._tick_until_stopped, daemon=True,
                                            name=f"progress {self.label}")
            self._ticker.start()
            return
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            SpinnerColumn,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )
        from rich.progress import Progress as RichProgress

        columns: list[Any] = [SpinnerColumn(), TextColumn("{task.description}")]
        if self.total:
            columns += [BarColumn(), MofNCompleteColumn()]
        columns += [TimeElapsedColumn()]
        if self.total:
            columns += [TextColumn("eta"), TimeRemainingColumn()]
        columns += [TextColumn("{task.fields[detail]}")]
        live = RichProgress(*columns, console=Console(file=_stream()), transient=True)
        live.start()
        self._task = live.add_task(self.label, total=self.total, detail="")
        self._live = live

    def _tick_until_stopped(self):
        while not self._stop.wait(0.25):
            self.tick()

    def _close(self, failed: bool):
        if self._ticker is not None:
            self._stop.set()
            self._ticker.join()
        if self._live is not None:
            self._live.stop()
            self._live = None
        elif not self.printed:
            return  # quick work stays silent off a terminal
        end = " (stopped)" if failed else ""
        print(self.line(final=not failed) + end, file=_stream(), flush=True)


class _Silent(Progress):
    def update(self, done=None, detail=None):
        if done is not None:
            self.done = done

    def log(self, message):
        pass

    def _open(self, terminal):
        pass

    def _close(self, failed):
        pass


@contextmanager
def bar(label: str, total: float | None = None, unit: str = "",
        interval: float = PLAIN_INTERVAL) -> Iterator[Progress]:
    """Report work of ``total`` ``unit`` (None: unknown) while the block runs."""
    kind = _Silent if quiet() else Progress
    progress = kind(label, total, unit, interval)
    stream = _stream()
    progress._open(bool(getattr(stream, "isatty", lambda: False)()))
    failed = True
    try:
        yield progress
        failed = False
    finally:
        progress._close(failed)


def activity(label: str, interval: float = PLAIN_INTERVAL):
    """Report work of unknown amount (e.g. code generation) while the block runs."""
    return bar(label, None, "", interval)


def _num(x: float) -> str:
    return f"{x:g}" if x != int(x) else str(int(x))


def _unit(unit: str) -> str:
    return f" {unit}" if unit else ""
