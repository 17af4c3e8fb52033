"""Eq. 25 COT from a stream of states, applied torques and heelstrikes (no rclpy).

The COT monitor node, the offline bag analysis and the in-process reference run all
feed this class, so their figures are the same numbers. Inputs are keyed by the
integer stamp (ns) of the state they belong to:

* ``add_state(stamp, dq, hip_x, stance)``: a state at a control instant;
* ``add_effort(stamp, tau)``: the motor torques held from that state on;
* ``add_heelstrike(stamp, step_index, hip_x, step_period)``: a heelstrike;
* ``end(stamp)``: the run ended at the state stamped ``stamp``.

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

from uvg_ros.metrics.cot import CotAccumulator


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
