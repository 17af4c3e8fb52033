"""How far a gait's basin of attraction reaches: per direction of the Poincare section,
the largest perturbation of the fixed point that the walker still recovers from.

A trial starts on the section (just after heelstrike, leg 1 in stance) at the fixed
point ``z*`` plus ``delta`` along one coordinate, and iterates the step map: it
*recovers* when it survives ``settings.steps`` steps and ends closer to ``z*`` than
``settings.shrink`` times where it started (a stable gait's distance decays like its
largest eigenvalue's modulus to the power of the steps; the criterion asks for that
decay without asking how fast). The edge of the basin along a direction is found by
bisection between a recovering and a failing magnitude.

Directions: the section's rates (every one a degree of freedom, ``section_mask``), and
on the active biped the torso's angle. The other angles are left out: after a heelstrike
both feet are on the ground, so moving a leg angle alone puts a foot into or above the
ground, which is not a state the walker can be in; a push changes the rates, a torso
knocked off its posture its angle.

Compared: UVG's closed loop on level ground (the active biped, torso included) and the
passive gait it replicates (the passive reference on slope a*). Each direction is one
task (``basin``), run on Dask when a client is given.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache

import numpy as np

from uvg_ros import progress
from uvg_ros.control.uvg import UvgSettings
from uvg_ros.errors import UvgError
from uvg_ros.gait.passive import passive_model
from uvg_ros.gait.poincare import GaitNotFound, settle
from uvg_ros.gait.walk import uvg_limit_cycle, uvg_setup, verified_passive_gait
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import TORSO, angle_index
from uvg_ros.parallel import map_tasks
from uvg_ros.sim.simulator import SimConfig

SYSTEMS = ("uvg", "passive")
#: UVG's settings when none are given: the paper's law (no torso damping; its torso
#: then recovers at |eigenvalue| ~0.99 per step, too slowly for the criterion).
PAPER_LAW = UvgSettings()


@dataclass(frozen=True)
class BasinSettings:
    steps: int = 40
    shrink: float = 0.5
    #: Largest magnitude tried per direction (rad/s for rates, rad for the torso).
    max_rate: float = 2.0
    max_angle: float = 0.5
    #: Bisections between the largest recovery and the smallest failure found by
    #: halving: each halves the ratio's logarithm (6: within 1.1 % of the edge).
    bisections: int = 6
    #: Halving stops at this fraction of the largest magnitude (radius 0 below it).
    floor: float = 1e-4

    def check(self) -> BasinSettings:
        if self.steps < 1 or self.bisections < 1:
            raise UvgError(f"basin steps and bisections must be >= 1 (got {self.steps}, "
                           f"{self.bisections})")
        if not 0 < self.shrink < 1:
            raise UvgError(f"basin shrink must be in (0, 1) (got {self.shrink})")
        if not (self.max_rate > 0 and self.max_angle > 0 and 0 < self.floor < 1):
            raise UvgError("basin max_rate and max_angle must be > 0, floor in (0, 1)")
        return self


@dataclass(frozen=True)
class BasinEdge:
    system: str
    coordinate: str     # e.g. "d leg1_hip" (a rate) or "torso" (the angle)
    sign: int           # +1 or -1
    radius: float       # largest magnitude that recovered (0: none did)
    failed_at: float    # smallest that did not (inf: every one tried recovered)
    failure: str        # why failed_at did not recover

    def to_dict(self) -> dict:
        return asdict(self)


@lru_cache(maxsize=4)
def _system(params, a_star: float, system: str, uvg: UvgSettings = PAPER_LAW):
    """(model, slope, z*, controller or None) of ``system`` at a* (per process)."""
    active = BipedModel(params)
    gait = verified_passive_gait(passive_model(params), a_star)
    if system == "passive":
        return gait.model, a_star, np.asarray(gait.z, float), None
    setup = uvg_setup(active, gait, uvg)
    cycle = uvg_limit_cycle(active, setup)
    return active, 0.0, np.asarray(cycle.z, float), setup.controller()


def directions(model: BipedModel) -> list[tuple[int, str]]:
    """(index into z, name) of the perturbed coordinates (see the module)."""
    names = model.joint_names()[2:]
    n = model.n_angles
    out = [(n + i, f"d {names[i]}") for i in range(n) if model.section_mask[n + i]]
    if model.has_torso:
        out.append((angle_index(TORSO), "torso"))
    return out


def recovers(model, slope, z_star, controller, z0, settings: BasinSettings,
             config: SimConfig | None = None) -> tuple[bool, str]:
    """Whether the walker started at section state z0 recovers (see the module)."""
    start = float(np.max(np.abs(z0 - z_star)))
    try:
        z, _ = settle(model, slope, z0, settings.steps, controller, config)
    except GaitNotFound as err:
        return False, str(err)
    end = float(np.max(np.abs(z - z_star)))
    if end <= settings.shrink * start or start == 0.0:
        return True, ""
    return False, f"after {settings.steps} steps still {end / start:.2f} of the start away"


def basin_edge(query: tuple, params, a_star: float, settings: BasinSettings,
               uvg: UvgSettings = PAPER_LAW) -> BasinEdge:
    """One direction's edge, by bisection. ``query``: (system, index, name, sign)."""
    system, index, name, sign = query
    model, slope, z_star, controller = _system(params, a_star, system, uvg)
    top = settings.max_angle if name == "torso" else settings.max_rate

    def trial(magnitude):
        z0 = z_star.copy()
        z0[index] += sign * magnitude
        return recovers(model, slope, z_star, controller, z0, settings)

    ok, why = trial(top)
    if ok:
        return BasinEdge(system, name, sign, top, math.inf, "")
    # halve down to the first magnitude that recovers (edges span decades), then bisect
    # geometrically between it and the smallest failure
    high, failure, low = top, why, 0.0
    while high > top * settings.floor:
        ok, why = trial(high / 2)
        if ok:
            low = high / 2
            break
        high, failure = high / 2, why
    if low == 0.0:
        return BasinEdge(system, name, sign, 0.0, high, failure)
    for _ in range(settings.bisections):
        mid = math.sqrt(low * high)
        ok, why = trial(mid)
        if ok:
            low = mid
        else:
            high, failure = mid, why
    return BasinEdge(system, name, sign, low, high, failure)


def basin(params, a_star: float, systems=SYSTEMS, settings: BasinSettings | None = None,
          uvg: UvgSettings = PAPER_LAW, client=None) -> list[BasinEdge]:
    """Every direction's edge for each of ``systems`` at a* (rad), in a fixed order,
    UVG with the settings ``uvg`` (the run file's: ``uvg_settings_from``)."""
    settings = (settings or BasinSettings()).check()
    unknown = [s for s in systems if s not in SYSTEMS]
    if unknown:
        raise UvgError(f"basin systems are {', '.join(SYSTEMS)} (got {', '.join(unknown)})")
    queries = []
    for system in systems:
        model = BipedModel(params) if system == "uvg" else passive_model(params)
        for index, name in directions(model):
            queries += [(system, index, name, +1), (system, index, name, -1)]
    edges: list[BasinEdge | None] = [None] * len(queries)
    with progress.bar("basin of attraction", len(queries), "directions") as bar:
        for i, edge in map_tasks(basin_edge, queries, client, params, a_star, settings,
                                 uvg):
            edges[i] = edge
            bar.advance(1, f"{edge.system} {edge.coordinate} {edge.sign:+d}: "
                           f"{edge.radius:.3g}")
    return [e for e in edges if e is not None]
