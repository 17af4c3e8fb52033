"""Eq. 25 COT from a stream of states, applied torques and heelstrikes (no rclpy).

The COT monitor node, the offline bag analysis and the in-process reference run all
feed this class, so their figures are the same numbers. Inputs are keyed by the
integer stamp (ns) of the state they belong to:

* ``add_state(stamp, dq, hip_x, stance)``: a state at a control instant;
* ``add_effort(stamp, tau)``: the motor torques held from that state on;
* ``add_heelstrike(stamp, step_index, hip_x, step_period)``: a heelstrike;
* ``end(stamp)``: the run ended at the state stamped ``stamp``;
* ``add_states(stamps, dq, hip_x, stance, tau, has_tau)``: many states at once, each
  followed by its torques where ``has_tau`` (a recording, ``uvg-ros analyze``): the
  same reports, counts and sums, to the bit, as ``add_state`` and ``add_effort`` one
  state after the other, in numpy instead of one Python call per state.

The three arrive on different topics, so not necessarily in time order; the stream
puts them back in order. A sample (state + its torques) is fed to
``cot.CotAccumulator`` once both halves are in; a change of the stance leg between
consecutive states means a heelstrike lies between them, and the later sample waits
for it. Each heelstrike closes a step and yields a report (the fields of
``uvg_ros_msgs/CotReport``). The run's end is one more message on its own topic: the
pending steps are closed only once every state before the last one and its torques are
in, so a late sample is never left out of the last step.

Cost: each input is O(log n) in the n inputs waiting (a heap of states, a set of their
stamps, the latest torques' stamp), so a recording is analysed in time linear in its
length up to that log, whatever the order its topics are read in (every state before
any heelstrike, the worst case, makes every state after the first stance change wait;
``uvg-ros analyze`` feeds the heelstrikes first, so its states are taken as they come).

Time base: samples sit at the control instants; the trapezoid between the last
instant before a heelstrike and the first after it is counted in the new step (its
share is at most one control period of motor power per step).
"""

from __future__ import annotations

import bisect
import heapq
import math

import numpy as np

from uvg_ros.metrics.cot import CotAccumulator, summed_power


class CotStream:
    def __init__(self, model):
        self.model = model
        self.acc = CotAccumulator(model.params.total_mass, model.params.gravity)
        self._states: list = []       # heap of (stamp, omega, hip_x, stance), unprocessed
        self._waiting: set = set()    # the stamps in _states
        self._efforts: dict = {}      # stamp -> tau
        self._latest_effort = -1      # the latest stamp whose torques arrived
        self._strikes: list = []      # sorted (stamp, step_index, hip_x, step_period)
        self._last_stance: int | None = None
        self._last_stamp = -1
        self._end: int | None = None  # stamp of the run's last state, once announced
        self.reports: list[dict] = []
        self.samples = 0
        self.lost = 0  # states whose torques never arrived (skipped)

    # ------------------------------------------------------------------ input
    def add_state(self, stamp: int, dq, hip_x: float, stance: int) -> list[dict]:
        if stamp <= self._last_stamp or stamp in self._waiting:
            return []  # a re-sent or stale state
        omega = self.model.joint_rates(np.asarray(dq, float))
        heapq.heappush(self._states, (stamp, tuple(omega), float(hip_x), int(stance)))
        self._waiting.add(stamp)
        return self._drain()

    def add_effort(self, stamp: int, tau) -> list[dict]:
        if stamp > self._last_stamp:
            self._efforts[stamp] = np.asarray(tau, float)
            self._latest_effort = max(self._latest_effort, stamp)
        return self._drain()

    def add_states(self, stamps, dq, hip_x, stance, tau, has_tau) -> list[dict]:
        """``add_state(stamps[k], dq[k], hip_x[k], stance[k])`` then, where
        ``has_tau[k]``, ``add_effort(stamps[k], tau[k])``, for k in order: the same
        result to the bit (shapes (N,), (N, n), (N,), (N,), (N, 4), (N,)).

        The states up to the last one taken that nothing holds up are done at once: the
        heelstrikes closed at their stance changes (the i-th change closes the i-th
        heelstrike waiting, if it is not later than the state), the states without
        torques skipped as lost (a later state's torques came), a re-sent state counted
        once, the rest summed by ``CotAccumulator.add_powers``. What is left (states
        held up by a heelstrike not in yet, states after the last torques, stamps out of
        order, inputs already waiting) goes through ``add_state``/``add_effort``."""
        given = (np.asarray(stamps, np.int64), np.asarray(dq, float),
                 np.asarray(hip_x, float), np.asarray(stance, np.int64),
                 np.asarray(tau, float), np.asarray(has_tau, bool))
        if self._states or self._efforts or self._end is not None \
                or np.any(np.diff(given[0]) < 0):
            return self._add_each(*given, 0)
        # Stale states (not after the last one taken) are dropped, torques and all; a
        # re-sent state (its stamp again) counts once, with its first copy's values and
        # the first torques given with any copy.
        start = int(np.searchsorted(given[0], self._last_stamp, side="right"))
        stamps = given[0][start:]
        if not len(stamps):
            return []
        first = np.flatnonzero(np.concatenate(([True], stamps[1:] != stamps[:-1])))
        copies = np.repeat(np.arange(len(first)), np.diff(np.append(first, len(stamps))))
        with_tau = np.flatnonzero(given[5][start:])
        copy_with_tau, earliest = np.unique(copies[with_tau], return_index=True)
        tau = np.zeros((len(first), given[4].shape[1]))
        tau[copy_with_tau] = given[4][start:][with_tau[earliest]]
        has_tau = np.zeros(len(first), bool)
        has_tau[copy_with_tau] = True
        dq, hip_x, stance = (a[start:][first] for a in given[1:4])
        stamps = stamps[first]

        taken = np.flatnonzero(has_tau)
        if not len(taken):
            return self._add_each(*given, start)
        # Stance changes, each against the state before (every state's check leaves the
        # reference at its own stance); with no reference yet, the states before the
        # first one taken are lost unchecked.
        reference = -1 if self._last_stance is None else self._last_stance
        changes = np.flatnonzero(stance != np.concatenate(([reference], stance[:-1])))
        if self._last_stance is None:
            changes = changes[changes > taken[0]]
        closable = min(len(changes), len(self._strikes))
        ready = np.array([s[0] for s in self._strikes[:closable]], np.int64) \
            <= stamps[changes[:closable]]
        held_up = closable if ready.all() else int(np.argmin(ready))
        stop = int(changes[held_up]) if held_up < len(changes) else len(stamps)
        taken = taken[taken < stop]
        if not len(taken):
            return self._add_each(*given, start)
        done = int(taken[-1]) + 1  # states [0, done) are settled here
        closes = changes[:held_up]
        closes = closes[closes < done]

        # One product for all rates: the same bits as one state's, since B has at most
        # two entries, each +-1, per motor (a - b rounds the same in any order).
        omega = self.model.joint_rates(dq[taken].T).T
        power = summed_power(tau[taken], omega)
        t = stamps[taken] * 1e-9
        cuts = np.searchsorted(taken, closes)  # the first sample after each heelstrike
        out = []
        for i, (lo, hi) in enumerate(zip(np.concatenate(([0], cuts)),
                                         np.append(cuts, len(taken)), strict=True)):
            if lo < hi:
                self.acc.add_powers(t[lo:hi], power[lo:hi], float(hip_x[taken[lo]]))
            if i < len(closes):
                out.append(self._close(self._strikes.pop(0)))
        self.samples += len(taken)
        self.lost += done - len(taken)
        last = int(taken[-1])
        self._last_stance, self._last_stamp = int(stance[last]), int(stamps[last])
        self._latest_effort = max(self._latest_effort, self._last_stamp)
        rest = start + (int(first[done]) if done < len(first) else len(given[0]) - start)
        return out + self._add_each(*given, rest)

    def _add_each(self, stamps, dq, hip_x, stance, tau, has_tau, start: int) -> list[dict]:
        out = []
        for k in range(start, len(stamps)):
            out += self.add_state(int(stamps[k]), dq[k], float(hip_x[k]), int(stance[k]))
            if has_tau[k]:
                out += self.add_effort(int(stamps[k]), tau[k])
        return out

    def add_heelstrike(self, stamp: int, step_index: int, hip_x: float,
                       step_period: float) -> list[dict]:
        bisect.insort(self._strikes, (stamp, int(step_index), float(hip_x), float(step_period)))
        return self._drain()

    def end(self, stamp: int) -> list[dict]:
        """The run ended at the state stamped ``stamp`` (its end event or final status):
        close the pending steps as soon as every input up to that state is in, now or
        when the last of them arrives."""
        self._end = stamp if self._end is None else min(self._end, stamp)
        return self._drain()

    def complete_through(self, stamp: int) -> bool:
        """The state at ``stamp`` has arrived and every earlier one has been fed."""
        arrived = self._last_stamp >= stamp or stamp in self._waiting
        return arrived and (not self._states or self._states[0][0] >= stamp)

    def flush(self) -> list[dict]:
        """Close every heelstrike still pending, whatever is still on the way (the end
        of a recording: nothing more will come)."""
        out = self._drain()
        while self._strikes:
            out.append(self._close(self._strikes.pop(0)))
        return out

    # ------------------------------------------------------------------ output
    @property
    def cumulative_cot(self) -> float:
        return self.acc.cumulative_cot

    def _drain(self) -> list[dict]:
        out = self._drain_samples()
        if self._end is not None and self.complete_through(self._end):
            while self._strikes and self._strikes[0][0] <= self._end:
                out.append(self._close(self._strikes.pop(0)))
        return out

    def _drain_samples(self) -> list[dict]:
        out = []
        while self._states:
            stamp, omega, hip_x, stance = self._states[0]
            if self._last_stance is not None and stance != self._last_stance:
                # A heelstrike lies in (previous instant, stamp]: wait for it.
                if not self._strikes or self._strikes[0][0] > stamp:
                    break
                out.append(self._close(self._strikes.pop(0)))
                self._last_stance = stance
                continue
            tau = self._efforts.pop(stamp, None)
            if tau is None:
                # (torques taken out were those of states before this one: the latest
                # stamp is later than this state's only if those torques are still here)
                if self._latest_effort <= stamp:
                    break  # its torques are still on the way
                # A later state's torques arrived first: this one's were lost (a
                # subscriber queue overflowed). Skip it rather than stall for good.
                self._pop_state()
                self.lost += 1
                continue
            self._pop_state()
            self.acc.add_sample(stamp * 1e-9, tau, np.array(omega), hip_x)
            self.samples += 1
            self._last_stance, self._last_stamp = stance, stamp
        return out

    def _pop_state(self):
        self._waiting.discard(heapq.heappop(self._states)[0])

    def _close(self, strike) -> dict:
        stamp, index, hip_x, period = strike
        step_cot, energy, distance = self.acc.heelstrike(hip_x)
        report = {"stamp": stamp, "step_index": index, "step_cot": step_cot,
                  "cumulative_cot": self.acc.cumulative_cot, "step_energy": energy,
                  "cumulative_energy": self.acc.total_energy, "step_distance": distance,
                  "cumulative_distance": self.acc.total_distance,
                  "speed": distance / period if period > 0 else math.nan}
        self.reports.append(report)
        return report
