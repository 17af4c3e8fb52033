"""What a simulation records: the completed steps, how a run ended, the final state,
and the sampled trajectory (``Recorder`` collects it in chunks as phases are integrated)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import HIP_Y


@dataclass
class StepEvent:
    """One completed step, recorded at its heelstrike."""

    step: int
    time: float            # s, heelstrike time
    hip_x: float           # m
    step_length: float     # m, this heelstrike's footprint - the previous one's
    step_period: float     # s
    energy_loss: float     # J, kinetic energy lost in the impact
    new_stance: int


@dataclass
class Failure:
    """How a run ended: ``kind`` (one of FAILURES), at heelstrike count ``step`` and time
    ``time`` (s), with a one-line ``detail``."""

    kind: str
    step: int
    time: float
    detail: str


class FinalState(NamedTuple):
    """The state after the last event: time (s), q and dq (n,), stance leg, and X0, the
    stance foot's ground reference (m)."""

    t: float
    q: np.ndarray
    dq: np.ndarray
    stance: int
    x0: float


@dataclass
class Trajectory:
    """Simulation record. Arrays are sampled in time: t (N,), q and dq (N, n), tau (N, 4)
    motor torques, lam (N, 2) stance GRF, stance (N,) stance leg."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    lam: np.ndarray
    stance: np.ndarray
    steps: list = field(default_factory=list)
    failure: Failure | None = None
    final: FinalState | None = None

    @property
    def status(self) -> str:
        return self.failure.kind if self.failure else "ok"

    @property
    def steps_completed(self) -> int:
        return len(self.steps)


class PhaseStop(Exception):
    """A failure met inside a phase: its kind, detail and time (s)."""

    def __init__(self, kind, detail, t):
        super().__init__(detail)
        self.kind, self.detail, self.t = kind, detail, t


class Recorder:
    """Collects samples in chunks: a regular grid of each integrated segment (the
    reference path's samples, or the compiled path's buffer) and the event samples."""

    def __init__(self, model: BipedModel):
        self.model = model
        self.chunks: list[tuple] = []  # (t (k,), q (k, n), dq, tau (k, 4), lam (k, 2), stance)
        #: Height (m) of the stance patch on uneven ground, added to every sample's hip y
        #: (the integrators work in the stance patch's frame).
        self.ground = 0.0

    def last_time(self) -> float | None:
        """Time of the last sample recorded (None: none yet)."""
        return float(self.chunks[-1][0][-1]) if self.chunks else None

    def add_segment(self, sol, t0, t1, stance, x0, torques, sim, dt):
        """Samples [t0, t1) of one integrated segment every ``dt`` s (SciPy's dense
        output ``sol``)."""
        m = self.model
        count = max(1, int(math.ceil((t1 - t0) / dt - 1e-9)))
        times = np.linspace(t0, t1, count, endpoint=False)
        q, dq, tau, lam = [], [], [], []
        for tt in times:
            z = sol.sol(tt)
            qi, dqi = m.state_from_reduced(z, stance, x0)
            qi[HIP_Y] += self.ground
            taui = np.array(torques(tt, z), dtype=float)
            q.append(qi)
            dq.append(dqi)
            tau.append(taui)
            lm = np.asarray(m.grf[stance](z, m.actuation @ taui, sim.slope)).ravel()
            lam.append(lm[:2])  # the rolling contact's [tangential, normal] (N)
        self.chunks.append((times, np.array(q), np.array(dq), np.array(tau), np.array(lam),
                            np.full(count, stance)))

    def add_block(self, rows: np.ndarray, stance: int):
        """Samples from the compiled path: rows [t, q (n), dq (n), tau (4), lam (2)]."""
        n = self.model.n
        rows = np.array(rows)
        rows[:, 1 + HIP_Y] += self.ground
        self.chunks.append((rows[:, 0], rows[:, 1:1 + n], rows[:, 1 + n:1 + 2 * n],
                            rows[:, 1 + 2 * n:5 + 2 * n], rows[:, 5 + 2 * n:7 + 2 * n],
                            np.full(len(rows), stance)))

    def add_event_sample(self, t, q, dq, stance):
        q = np.array(q, float)
        q[HIP_Y] += self.ground
        tau = self.chunks[-1][3][-1] if self.chunks else np.zeros(4)
        self.chunks.append((np.array([t]), np.array([q]), np.array([dq]), np.array([tau]),
                            np.full((1, 2), np.nan), np.array([stance])))

    def finish(self) -> Trajectory:
        n = self.model.n
        if not self.chunks:
            return Trajectory(np.zeros(0), np.zeros((0, n)), np.zeros((0, n)), np.zeros((0, 4)),
                              np.zeros((0, 2)), np.zeros(0, int))
        t, q, dq, tau, lam, stance = (np.concatenate(parts)
                                     for parts in zip(*self.chunks, strict=True))
        return Trajectory(t, q, dq, tau, lam, stance.astype(int))
