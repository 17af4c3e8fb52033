"""NMPC tracking one transient step (``optim.transient.TransientPlan``).

``NmpcController`` tracks a periodic TOPT step and re-indexes at heelstrikes; a
transient plan is a single step (initiation ends at its heelstrike, where UVG takes
over; stopping at its landing), so here the reference time is the time since
``t_start`` and is never re-indexed. ``PlanReference`` gives the plan the few members
the controller reads from a ``ToptSolution``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uvg_ros.control.nmpc.controller import NmpcController
from uvg_ros.control.nmpc.problem import NmpcProblem
from uvg_ros.control.nmpc.settings import NmpcSettings
from uvg_ros.errors import UvgError
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.fingerprint import fingerprint_sha256, model_fingerprint
from uvg_ros.optim.solution import ToptSettings
from uvg_ros.optim.transient import TransientPlan


@dataclass(frozen=True)
class _PlanSettings:
    """The reference settings the controller reads: level ground (the plans are
    solved on it) and TOPT's clearance floor (m; used only with a non-zero
    ``NmpcSettings.clearance_scale``)."""

    slope: float = 0.0
    clearance: float = ToptSettings.clearance


class PlanReference:
    """A ``TransientPlan`` seen as the controller's reference: ``period``, ``N``,
    ``interp(t)`` (the plan's ``at``), ``settings`` and ``params`` (the model's
    fingerprint, once the plan's own has been checked against it)."""

    def __init__(self, model: BipedModel, plan: TransientPlan):
        params = model_fingerprint(model.params)
        if plan.fingerprint and plan.fingerprint != fingerprint_sha256(params):
            raise UvgError(f"the {plan.kind} plan is for another design (fingerprint differs)")
        self.plan, self.params, self.settings = plan, params, _PlanSettings()

    @property
    def period(self) -> float:
        return self.plan.period

    @property
    def N(self) -> int:
        return len(self.plan.t) - 1

    def interp(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        return self.plan.at(tau)


class PlanNmpc(NmpcController):
    """NMPC on one transient step from sim time ``t_start``: the reference time is
    ``t - t_start`` whatever the stance (the plan's leg 1 in stance; a step on leg 2
    is relabelled by the base class). ``problem``: a prebuilt ``NmpcProblem`` (building
    one compiles C; one serves every plan of the same model and settings)."""

    name = "nmpc_plan"

    def __init__(self, model: BipedModel, plan: TransientPlan, t_start: float,
                 settings: NmpcSettings | None = None, problem: NmpcProblem | None = None):
        settings = settings or NmpcSettings()
        if settings.phase != "time":
            raise UvgError("NMPC on a transient plan: phase must be 'time' (a plan's hip "
                           "need not advance monotonically from rest)")
        self.t_start = float(t_start)
        # PlanReference has every member of ToptSolution the controller reads
        super().__init__(model, PlanReference(model, plan), settings,  # type: ignore[arg-type]
                         problem)

    def _phase_of(self, t, z) -> float:
        return t - self.t_start
