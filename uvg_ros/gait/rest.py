"""UVG's cycle step as the transient plans meet it, and the plans for a design.

``cycle_step`` simulates one step of UVG's level-ground cycle at a* and records it in
the transcription's frame (leg 1 in stance): its post-impact start (where stopping
starts, on the Poincare section), its pre-impact end (where initiation ends, so that
the simulator's own impact lands it on the section) and the torques either side.
``rest_plans`` loads the stored plans of a design and a* (``config/initiation_*.json``,
``config/stopping_*.json``) or solves and stores them (``optim.transient``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uvg_ros.control.uvg import UvgSettings
from uvg_ros.errors import UvgError
from uvg_ros.gait.commands import uvg_cycle
from uvg_ros.gait.passive import passive_model
from uvg_ros.gait.walk import uvg_setup, verified_passive_gait
from uvg_ros.model.equations import BipedModel
from uvg_ros.optim import transient
from uvg_ros.optim.solution import ToptError
from uvg_ros.optim.transient import CycleStep, TransientPlan
from uvg_ros.sim.controller import State
from uvg_ros.sim.simulator import SimConfig, Simulator

#: Where the default design's plans are committed.
CONFIG_DIR = Path(__file__).resolve().parents[2] / "config"


def cycle_step(active: BipedModel, a_star: float,
               settings: UvgSettings | None = None) -> CycleStep:
    """UVG's cycle (``gait.commands.uvg_cycle``) at ``a_star`` simulated for one step."""
    cycle = uvg_cycle(active, a_star, settings)
    q0, dq0, stance = cycle.initial
    setup = uvg_setup(active, verified_passive_gait(passive_model(active.params), a_star),
                      settings)
    sim = Simulator(active, 0.0, setup.controller(), SimConfig(record_dt=0.002))
    traj = sim.run(q0, dq0, stance, 1)
    if traj.failure is not None or not traj.steps:
        raise UvgError(f"UVG's cycle at a* {math.degrees(a_star):.3f} deg did not walk a "
                       f"step ({traj.failure})")
    strike = traj.steps[0].time
    # the samples of the step, up to the pre-impact one (the impact's sample follows it
    # at the same time on the new stance leg)
    last = int(np.flatnonzero((traj.t <= strike) & (traj.stance == stance))[-1])
    z = np.array([active.reduced_from_state(q, dq) for q, dq in
                  zip(traj.q[:last + 1], traj.dq[:last + 1], strict=True)])
    tau_plus = np.asarray(setup.controller().torques(State(0.0, q0, dq0, stance)), float)
    return CycleStep(float(a_star), traj.t[:last + 1], z, traj.tau[:last + 1],
                     active.reduced_from_state(q0, dq0), z[-1], traj.tau[last], tau_plus,
                     float(cycle.speed))


@dataclass(frozen=True)
class RestPlans:
    initiation: TransientPlan
    stopping: TransientPlan


#: Collocation intervals of each plan's passes, each seeded by the last (as TOPT's):
#: the initiation solves at 16 (32 from it ran out of IPOPT's 3000 iterations); the
#: stopping plan's landing needs the finer grid.
PASSES = {"initiation": (16,), "stopping": (16, 32)}


def solve_plans(active: BipedModel, a_star: float, settings: UvgSettings | None = None,
                directory=None) -> list[TransientPlan]:
    """Solve both plans of ``active`` at ``a_star`` (``PASSES``) and save them in
    ``directory`` (default config/); UvgError when one does not converge."""
    directory = Path(directory) if directory is not None else CONFIG_DIR
    cycle = cycle_step(active, a_star, settings)
    out = []
    for kind in transient.KINDS:
        plan = None
        for N in PASSES[kind]:
            try:
                plan = transient.plan_transient(active, kind, cycle, N=N, guess=plan)
            except ToptError as err:
                raise UvgError(f"{err} (N = {N})") from None
        assert plan is not None
        transient.save(plan, transient.plan_path(directory, kind, a_star))
        out.append(plan)
    return out


def rest_plans(active: BipedModel, a_star: float, settings: UvgSettings | None = None,
               directory=None) -> RestPlans:
    """The initiation and stopping plans of ``active`` at ``a_star`` from ``directory``
    (default config/); UvgError naming a missing plan and the command that makes it."""
    directory = Path(directory) if directory is not None else CONFIG_DIR
    plans = {}
    for kind in transient.KINDS:
        path = transient.plan_path(directory, kind, a_star)
        if not path.is_file():
            raise UvgError(f"no {kind} plan {path} for a* {math.degrees(a_star):.3f} deg: "
                           "make it with `python benchmarks/rest_to_rest.py --plan` "
                           "(or give the a* of a stored plan)")
        plans[kind] = transient.load(path, active)
    return RestPlans(plans["initiation"], plans["stopping"])
