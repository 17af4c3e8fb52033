"""Double support: both feet on the ground, integrated in full coordinates.

The state is (q, dq) with both feet's rolling constraints; the accelerations and the
four contact forces [t_1, n_1, t_2, n_2] come from one KKT solve
(``BipedModel.double_support``). SciPy's ``solve_ivp`` integrates it (the reference
path; the compiled C integrator knows single stance only) and watches, as terminal
events:

* ``liftoff_1`` / ``liftoff_2``: that foot's normal force falls to zero: from there
  the other foot carries the robot alone (single stance on it, ``uvg_ros.sim.simulator``);
* ``slip_1`` / ``slip_2``: that foot needs more friction than ``mu`` (|t| > mu n; not
  watched with ``mu`` None). A foot that unloads while it still pushes sideways
  reaches its friction cone before its normal force reaches zero: it slips first;
* ``fall``: the hip drops below ``fall_height`` x leg length.

The contacts are bilateral while both hold: at ``liftoff_k`` foot k's normal force is
zero but its tangential force need not be, so the hand-over to single stance is exact
only for a controller that unloads the foot sideways too; otherwise, with friction
watched, ``slip_k`` ends the phase first (a sliding contact is not modelled). The
constraints hold at velocity level by the KKT solve; the position drift over a phase
is reported (``DoubleSupportRun.drift``) rather than corrected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import HIP_Y

#: Double-support event names (``DoubleSupportRun.event``).
LIFTOFF = ("liftoff_1", "liftoff_2")
SLIP = ("slip_1", "slip_2")
FALL = "fall"


@dataclass
class DoubleSupportRun:
    """A double-support phase: samples t (N,), q and dq (N, n), forces (N, 4); the
    event that ended it (None: it reached its end time), and the largest constraint
    violation (m) of either foot over the run."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    forces: np.ndarray
    event: str | None
    drift: float


    def single_stance_start(self, x0: tuple[float, float]) -> tuple:
        """After a lift-off: (q, dq, stance, x0) of the foot that stays, the start of
        its single stance (``Simulator.reset``/``run``); the velocities already satisfy
        its constraint (they satisfied both). See the module docstring for the leaving
        foot's tangential force."""
        if self.event not in LIFTOFF:
            raise ValueError(f"double support ended by {self.event!r}, not a lift-off")
        stance = 2 if self.event == LIFTOFF[0] else 1
        return self.q[-1].copy(), self.dq[-1].copy(), stance, x0[stance - 1]


class DoubleSupport:
    """``model`` on ``slope`` (rad) with both feet on the ground at references ``x0``
    (m, per leg), driven by ``torques``: held (4,) or a function (t, q, dq) -> (4,)."""

    def __init__(self, model: BipedModel, x0: tuple[float, float], torques, slope: float = 0.0,
                 mu: float | None = 0.6, fall_height: float = 0.5):
        if model.rigid_knees:
            raise ValueError("double support: rigid knees are not supported")
        self.model, self.x0, self.slope, self.mu = model, tuple(x0), float(slope), mu
        self.torques = torques
        self.fall_y = fall_height * model.params.leg_length

    def _u(self, t, q, dq):
        tau = self.torques(t, q, dq) if callable(self.torques) else self.torques
        return self.model.actuation @ np.asarray(tau, float)

    def accelerations(self, t, q, dq):
        """(qdd (n,), forces (4,)) at (t, q, dq)."""
        qdd, lam = self.model.double_support(q, dq, self._u(t, q, dq), self.slope)
        return np.asarray(qdd, float).ravel(), np.asarray(lam, float).ravel()

    def run(self, q0, dq0, duration: float, rtol: float = 1e-9, atol: float = 1e-10,
            max_step: float = 0.01) -> DoubleSupportRun:
        """Integrate from (q0, dq0) for ``duration`` s or to the first event."""
        from scipy.integrate import solve_ivp

        n = self.model.n

        def f(t, y):
            return np.concatenate([y[n:], self.accelerations(t, y[:n], y[n:])[0]])

        def force(index):
            return lambda t, y: self.accelerations(t, y[:n], y[n:])[1][index]

        def friction(foot):
            def margin(t, y):
                lam = self.accelerations(t, y[:n], y[n:])[1]
                return self.mu * lam[2 * foot + 1] - abs(lam[2 * foot])
            return margin

        events = [force(1), force(3), lambda t, y: y[HIP_Y] - self.fall_y]
        names = [*LIFTOFF, FALL]
        if self.mu is not None:
            events += [friction(0), friction(1)]
            names += list(SLIP)
        for event in events:
            event.terminal, event.direction = True, -1
        y0 = np.concatenate([np.asarray(q0, float), np.asarray(dq0, float)])
        sol = solve_ivp(f, (0.0, duration), y0, method="DOP853", rtol=rtol, atol=atol,
                        events=events, max_step=max_step)
        fired = [names[i] for i, times in enumerate(sol.t_events) if len(times)]
        q, dq = sol.y[:n].T, sol.y[n:].T
        forces = np.array([self.accelerations(t, qi, dqi)[1]
                           for t, qi, dqi in zip(sol.t, q, dq, strict=True)])
        drift = max(float(np.max(np.abs(np.asarray(self.model.s[leg](qi, self.x0[leg - 1]),
                                                    float).ravel()[:2])))
                    for leg in (1, 2) for qi in q)
        return DoubleSupportRun(sol.t, q, dq, forces, fired[0] if fired else None, drift)
