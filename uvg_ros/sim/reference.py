"""The reference path of one single-stance phase: SciPy's ``solve_ivp`` on the model's
right-hand side, with the named guards of ``uvg_ros.sim.events`` as its events.

It serves what the compiled path (``uvg_ros.sim.compiled``) does not: a controller
evaluated continuously in Python, an integration method other than DOP853, a machine
without a C compiler, and the tests that compare both paths.
"""

from __future__ import annotations

import numpy as np

from uvg_ros.model.equations import BipedModel
from uvg_ros.sim.controller import State
from uvg_ros.sim.events import NONFINITE, Guard, Signals, stance_signals
from uvg_ros.sim.trajectory import PhaseStop

#: Methods that are handed the right-hand side's Jacobian.
IMPLICIT = ("LSODA", "Radau", "BDF")


class ReferencePhase:
    """One phase of stance leg ``stance`` (foot reference ``x0``, m) on ``slope`` (rad)
    under ``torques``: held (4,) or a function of State, called at every evaluation."""

    def __init__(self, model: BipedModel, slope: float, stance: int, x0: float, torques):
        self.model, self.slope, self.stance, self.x0 = model, slope, stance, x0
        fast = model.fast
        self._rhs, self._grf = fast[("rhs", stance)], fast[("grf", stance)]
        self._events = fast[("events_z", stance)]
        self._torques = torques
        self._held = None if callable(torques) else model.actuation @ torques
        # The solver asks every guard at the same (t, z) in turn: computed once per point.
        self._last: dict[tuple, Signals] = {}

    def tau_of(self, t, z):
        """The motor torques (4,) at (t, z)."""
        if not callable(self._torques):
            return self._torques
        q, dq = self.model.state_from_reduced(z, self.stance, self.x0)
        return self._torques(State(t, q, dq, self.stance))

    def _u_of(self, t, z):
        return self.model.actuation @ self.tau_of(t, z) if self._held is None else self._held

    def f(self, t, z):
        """dz/dt; raises PhaseStop where it is not finite."""
        out = self._rhs(z, self._u_of(t, z), self.slope)
        if not np.all(np.isfinite(out)):
            raise PhaseStop(NONFINITE, f"non-finite acceleration at t={t:.4f} s", t)
        return out

    def jacobian(self, t, z):
        return np.asarray(self.model.rhs_jacobian[self.stance](z, self._u_of(t, z),
                                                               self.slope))

    def signals(self, t, z) -> Signals:
        """The guard signals at (t, z)."""
        key = (t, z.tobytes())
        if key not in self._last:
            events = np.asarray(self._events(z), float).ravel()
            lam = np.asarray(self._grf(z, self._u_of(t, z), self.slope), float).ravel()
            self._last.clear()
            self._last[key] = stance_signals(events, z, lam, self.stance)
        return self._last[key]

    def solve(self, t0: float, t1: float, z0, watched: tuple[Guard, ...], config):
        """``solve_ivp`` from (t0, z0) to t1 or the first of ``watched`` (dense output),
        with ``config``'s method, tolerances and largest step (a ``SimConfig``)."""
        # Here, not at the top: scipy.integrate costs 0.65 s of every node's start-up and
        # the compiled integrator (the default) never needs it.
        from scipy.integrate import solve_ivp

        extra = {"jac": self.jacobian} if config.method in IMPLICIT else {}
        sol = solve_ivp(self.f, (t0, t1), z0, method=config.method, rtol=config.rtol,
                        atol=config.atol, events=[_Watch(g, self.signals) for g in watched],
                        dense_output=True, max_step=config.max_solver_step, **extra)
        if sol.status == -1:
            raise PhaseStop(NONFINITE, f"integrator failed: {sol.message}", t0)
        return sol


class _Watch:
    """A guard as a ``solve_ivp`` event: its value at (t, z), direction and terminal."""

    __slots__ = ("guard", "signals", "direction", "terminal")

    def __init__(self, guard: Guard, signals):
        self.guard, self.signals = guard, signals
        self.direction, self.terminal = guard.direction, guard.terminal

    def __call__(self, t, z):
        return self.guard.value(self.signals(t, z))
