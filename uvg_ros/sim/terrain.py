"""Uneven ground made of level patches, one per footfall: the k-th heelstrike lands
on a patch at its own height, the patches meeting halfway between footfalls.

Patch k carries footfall k (k = 0: the start's stance foot). Its height is
``heights[k - 1]`` for k >= 1 (metres above the start's patch; past the list the last
height goes on) and 0 for the start. Where one patch ends and the next begins is set by
the swing foot's lead over the stance foot (the event signal ``swing_ahead``): the
patch behind the stance foot ends ``edge * step_length`` behind it, the one ahead begins
``edge * step_length`` ahead of it, ``step_length`` the gait's nominal one. So a swing
passes two edges: from the patch it lifted off to the stance foot's, then to the one it
lands on.

What the simulator does with it (``Simulator(terrain=...)``): the heelstrike guard
watches the swing foot's height above the patch it is over, an edge crossing with the
foot lower than the patch ahead is a trip (``scuff``), and every state it records and
reports has the hip's height above the start's patch. Each patch is level, so the
dynamics of a stance are those of flat ground; slope changes are not modelled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uvg_ros.errors import UvgError


@dataclass(frozen=True)
class Terrain:
    heights: tuple
    step_length: float
    edge: float = 0.5

    def __post_init__(self):
        if not (math.isfinite(self.step_length) and self.step_length > 0):
            raise UvgError(f"terrain step_length must be > 0 m (got {self.step_length})")
        if not 0 < self.edge < 1:
            raise UvgError(f"terrain edge must be a fraction in (0, 1) (got {self.edge})")
        if not all(math.isfinite(h) for h in self.heights):
            raise UvgError("terrain heights must be finite")

    def height(self, footfall: int) -> float:
        """Height (m) of the patch of footfall ``footfall`` (0: the start's)."""
        if footfall <= 0 or not self.heights:
            return 0.0
        return float(self.heights[min(footfall, len(self.heights)) - 1])

    @property
    def edge_distance(self) -> float:
        return self.edge * self.step_length

    @classmethod
    def random(cls, amplitude: float, footfalls: int, seed: int, step_length: float,
               flat_first: int = 0) -> Terrain:
        """Heights uniform in [-amplitude, amplitude] per footfall, the first
        ``flat_first`` footfalls at 0."""
        rng = np.random.default_rng(seed)
        heights = [0.0] * flat_first + [float(h) for h in rng.uniform(
            -amplitude, amplitude, max(footfalls - flat_first, 0))]
        return cls(tuple(heights), step_length)
