"""A DDS teardown with a time limit: Fast DDS can deadlock while a process destroys its
nodes or shuts rclpy down.

The deadlock (Fast DDS 3.2, eProsima/Fast-DDS#6502, open): a receive thread that
removes a leaving participant's endpoints holds the discovery (PDP) mutex while it waits
for the event thread to finish its timers, and the event thread waits for that mutex in
its participant announcement. At the end of a run every node leaves at once, so each
process's teardown runs beside such removals; a launcher here once hung for 9 minutes
in its listener's ``destroy_node``. Everything a process has to write (the bag, the
summary, the logs) is written before its teardown, so a teardown that does not end in
time is abandoned: the process exits without it (``os._exit``, after flushing).
"""

from __future__ import annotations

import os
import sys
import threading

#: s a teardown normally takes well under (the launcher's listener: 4-6 ms, node and
#: context), and short beside the launcher's 8 s grace before it kills a node.
TEARDOWN_S = 3.0


def teardown_within(teardown, seconds: float = TEARDOWN_S) -> bool:
    """Call ``teardown()`` in a daemon thread; whether it ended within ``seconds``."""
    done = threading.Event()

    def target():
        try:
            teardown()
        finally:
            done.set()

    threading.Thread(target=target, name="dds-teardown", daemon=True).start()
    return done.wait(seconds)


def exit_without_teardown(who: str, code: int, seconds: float = TEARDOWN_S):
    """End this process with ``code`` at once: its teardown hung (one line on stderr
    says so)."""
    print(f"{who}: DDS teardown did not end within {seconds:g} s (Fast DDS deadlock, "
          "eProsima/Fast-DDS#6502); exiting without it", file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
