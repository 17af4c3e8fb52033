"""SIGINT and SIGTERM for the commands that compute in this process (walk, torso,
passive, benchmark, ...): the signal becomes ``Stopped``, raised where the command is, so
it unwinds like an error and ``cli.main`` prints one line and exits 130, not a
KeyboardInterrupt traceback. A command that has finished work to keep catches
``Stopped`` itself and names what it kept.

IPOPT runs in C and calls back into Python only through its iteration callback
(``optim.stop``), and CasADi swallows an exception raised in that callback: inside it,
the handler only asks IPOPT to stop and raises as soon as Python runs outside CasADi
again (a short timer re-checks).
"""

from __future__ import annotations

import importlib.util
import signal
from contextlib import contextmanager
from pathlib import Path

#: The signals a command stops on.
SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: The re-check of a signal that came while IPOPT ran (s).
RECHECK_S = 0.005

_casadi_spec = importlib.util.find_spec("casadi")
#: Where CasADi's Python code is (a frame there: IPOPT or its callback is running).
_CASADI = str(Path(_casadi_spec.origin).parent) if _casadi_spec and _casadi_spec.origin \
    else None
_STOP_CALLBACK = str(Path(__file__).resolve().parents[1] / "optim" / "stop.py")


class Stopped(KeyboardInterrupt):
    """A signal asked the command to stop: a KeyboardInterrupt (for SIGTERM too), so
    that no ``except Exception`` on the way turns it into a failed result and code
    that handles a Ctrl-C handles it; ``signal`` names the signal."""

    def __init__(self, signum: int):
        self.signal = signal.Signals(signum)
        super().__init__(f"stopped by {self.signal.name}")


def _inside_casadi(frame) -> bool:
    while frame is not None:
        name = frame.f_code.co_filename
        if name == _STOP_CALLBACK or (_CASADI and name.startswith(_CASADI)):
            return True
        frame = frame.f_back
    return False


_pending: list[int] = []


def _on_signal(signum, frame):
    if signum == signal.SIGALRM:  # the re-check of a signal that came inside IPOPT
        if not _pending:
            return
        signum = _pending[0]
    if _inside_casadi(frame):
        from uvg_ros.optim.stop import request_stop

        request_stop(f"stopped by {signal.Signals(signum).name}")
        if not _pending:
            _pending.append(signum)
        signal.setitimer(signal.ITIMER_REAL, RECHECK_S)
        return
    _pending.clear()
    raise Stopped(signum)


@contextmanager
def on_signals():
    """SIGINT and SIGTERM raise ``Stopped`` inside the block; the previous handlers
    come back after it."""
    previous = {s: signal.signal(s, _on_signal) for s in (*SIGNALS, signal.SIGALRM)}
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        _pending.clear()
        for s, handler in previous.items():
            signal.signal(s, handler)


