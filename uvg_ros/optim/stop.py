"""Stopping a TOPT solve on request (SIGINT, SIGTERM): IPOPT runs in C and checks for a
stop only through its intermediate callback, so the request is a flag that callback
reads at every iteration, and the driver raises ``ToptInterrupted`` once IPOPT returns.

``request_stop`` is what a signal handler calls (it only sets the flag: safe in a
handler); ``raise_if_stopped`` is where the driver turns it into the exception.
"""

from __future__ import annotations

import casadi as ca

from uvg_ros.optim.solution import ToptError

_requested: list[str] = []


class ToptInterrupted(ToptError):
    """A stop was requested while TOPT ran: no solution."""


def request_stop(reason: str = "stop requested"):
    if not _requested:
        _requested.append(reason)


def clear_stop():
    _requested.clear()


def stop_requested() -> bool:
    return bool(_requested)


def raise_if_stopped():
    if _requested:
        raise ToptInterrupted(_requested[0])


class StopCallback(ca.Callback):
    """IPOPT's intermediate callback (nlpsol's ``iteration_callback``) for an NLP of nx
    variables, ng constraints and np parameters: asks IPOPT to stop (returns 1) once a
    stop is requested or the solve has run ``budget`` iterations (None: no budget;
    ``start`` resets the count), else 0."""

    def __init__(self, nx: int, ng: int, np_: int):
        ca.Callback.__init__(self)
        self._dims = {"x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "lam_p": np_, "f": 1}
        self.budget: int | None = None
        self.iterations = 0
        self.construct("stop_on_request", {})

    def start(self, budget: int | None):
        """Count a new solve's iterations against ``budget``."""
        self.budget, self.iterations = budget, 0

    @property
    def over_budget(self) -> bool:
        return self.budget is not None and self.iterations > self.budget

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "stop"

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self._dims[ca.nlpsol_out(i)], 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(1, 1)

    def eval(self, arg):
        self.iterations += 1   # called once per iteration, the starting point included
        return [1 if _requested or self.over_budget else 0]
