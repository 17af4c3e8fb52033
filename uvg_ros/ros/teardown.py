"""A DDS teardown with a time limit: Fast DDS can deadlock while a process destroys its
nodes or shuts rclpy down.

The deadlock (Fast DDS 3.2, eProsima/Fast-DDS#6502, open): a receive thread that
removes a leaving participant's endpoints holds the discovery (PDP) mutex while it waits
for the event thread to finish its timers, and the event thread waits for that mutex in
its participant announcement. At the end of a run every node leaves at once, so each
process's teardown runs beside such removals, and can hang for good (a launcher's
listener in ``destroy_node``, for one). Everything a process has to write (the bag, the
summary, the logs) is written before its teardown, so a teardown that does not end in
time is abandoned: the process exits without it (``os._exit``, after flushing).

rclpy's destroy calls (pybind11) keep the GIL while Fast DDS blocks them, so once
deadlocked no Python thread of the process runs again, the one waiting with a timeout
included (a launcher has sat 15 minutes inside ``Thread.start``). The last resort is
therefore faulthandler's watchdog, a C thread: ``GIL_GRACE_S`` after the time limit it
prints every thread's traceback on stderr and ends the process with exit code 1. The
launcher needs no teardown at all (its nodes are gone when it ends) and skips it
(``end_process``).
"""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
from typing import NoReturn

#: s a teardown normally takes well under (the launcher's listener: 4-6 ms, node and
#: context), and short beside the launcher's 8 s grace before it kills a node.
TEARDOWN_S = 3.0


#: s past ``TEARDOWN_S`` before faulthandler ends a process whose teardown holds the GIL.
GIL_GRACE_S = 1.0


def teardown_within(teardown, seconds: float = TEARDOWN_S) -> bool:
    """Call ``teardown()`` in a daemon thread; whether it ended within ``seconds``. If it
    blocks holding the GIL, this never returns: faulthandler ends the process with exit
    code 1 ``GIL_GRACE_S`` later (module docstring)."""
    done = threading.Event()

    def target():
        try:
            teardown()
        finally:
            done.set()

    faulthandler.dump_traceback_later(seconds + GIL_GRACE_S, exit=True)
    try:
        threading.Thread(target=target, name="dds-teardown", daemon=True).start()
        return done.wait(seconds)
    finally:
        faulthandler.cancel_dump_traceback_later()


def exit_without_teardown(who: str, code: int, seconds: float = TEARDOWN_S) -> NoReturn:
    """End this process with ``code`` at once: its teardown hung (one line on stderr
    says so)."""
    print(f"{who}: DDS teardown did not end within {seconds:g} s (Fast DDS deadlock, "
          "eProsima/Fast-DDS#6502); exiting without it", file=sys.stderr)
    end_process(code)


def end_process(code: int) -> NoReturn:
    """End this process with ``code`` now, after flushing stdout and stderr, without
    rclpy's exit handlers or any DDS teardown (for a process whose work is written and
    whose DDS peers are gone). A reader that went away makes the code 128 + SIGPIPE."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        code = 128 + signal.SIGPIPE
    try:
        sys.stderr.flush()
    except BrokenPipeError:
        pass
    os._exit(code)
