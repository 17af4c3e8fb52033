"""A design's speed table: which virtual slope a* makes UVG walk at a commanded speed.

UVG walks at the speed of the passive gait it replicates, so a speed command is an a*
command. The table is made from the design itself: a passive slope scan gives the
stable range of a* (``gait.slope_scan``), and at each a* of a grid inside it the UVG
closed loop's own limit cycle on level ground (``gait.walk.uvg_limit_cycle``, the torso
included) gives the speed the robot really walks at (about 0.5 % below the passive
gait's). Only a* whose closed loop is stable enter the table; the speeds they span are
the band. A speed inside the band maps to a* by linear interpolation of the speed
against sqrt|a*| (the speed is monotonic in a*, checked when the table is made; a
passive walker's speed grows about as sqrt|a*|, so this is nearly linear where a* is
not: the chord in a* itself misses the cycle's speed by ~1 % between the points of a
12-point table); a speed outside is refused with the band in the message.

The table is stored in the design cache, keyed by the design's fingerprint, the scan
window, the grid and the UVG settings: a changed design finds no table and makes its
own.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from uvg_ros import progress
from uvg_ros.control.uvg import UvgSettings
from uvg_ros.errors import UvgError
from uvg_ros.gait.passive import passive_model
from uvg_ros.gait.poincare import GaitNotFound
from uvg_ros.gait.slope_scan import scan, slope_grid_deg
from uvg_ros.gait.walk import uvg_limit_cycle, uvg_setup, verified_passive_gait
from uvg_ros.model.cache import cache_file
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.fingerprint import fingerprint_sha256, model_fingerprint

#: Bumped when what a stored table means changes.
TABLE_VERSION = 1
#: deg kept between the table's a* and the passive stable range's ends: at the end the
#: gait loses stability (or vanishes), and a UVG walk there is one disturbance from a
#: fall (the design's notes record a scuff at 0.06 deg from the upper end).
EDGE_MARGIN_DEG = 0.1
#: The default scan window (deg) and its grid step: the window of config/biped.yaml's
#: notes, which holds the design's whole stable range.
SCAN_WINDOW_DEG = (-4.0, -0.1)
SCAN_STEP_DEG = 0.25
#: a* points of the table.
TABLE_POINTS = 12


@dataclass(frozen=True)
class SpeedTable:
    """Speeds (m/s, increasing) of UVG's level-ground limit cycle at virtual slopes
    ``a_star`` (rad, same order), for the design of fingerprint ``design``; the passive
    stable range the grid lies in (rad) and the largest closed-loop eigenvalue modulus
    at each point."""

    design: str
    a_star: tuple[float, ...]
    speed: tuple[float, ...]
    max_eigenvalue: tuple[float, ...]
    passive_range: tuple[float, float]

    @property
    def band(self) -> tuple[float, float]:
        """(slowest, fastest) commandable speed, m/s."""
        return self.speed[0], self.speed[-1]

    def describe_band(self) -> str:
        lo, hi = self.band
        a_lo, a_hi = (math.degrees(self.a_star[0]), math.degrees(self.a_star[-1]))
        return (f"{lo:.3f} .. {hi:.3f} m/s (a* {a_lo:.2f} .. {a_hi:.2f} deg, where the "
                "passive gait and UVG's closed loop are stable)")

    def a_star_for(self, speed: float) -> float:
        """a* (rad) for ``speed`` (m/s); UvgError naming the band when it is outside."""
        lo, hi = self.band
        if not (isinstance(speed, int | float) and math.isfinite(speed)):
            raise UvgError(f"speed must be a finite number in m/s (got {speed!r})")
        if not lo <= speed <= hi:
            raise UvgError(f"speed {speed:.3f} m/s is outside the stable band "
                           f"{self.describe_band()}")
        root = np.interp(speed, self.speed, np.sqrt(np.abs(self.a_star)))
        return float(-root ** 2)

    def speed_for(self, a_star: float) -> float:
        """The table's speed (m/s) at ``a_star`` (rad, inside the table)."""
        return float(np.interp(math.sqrt(abs(a_star)), np.sqrt(np.abs(self.a_star)),
                               self.speed))

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> SpeedTable:
        table = cls(str(data["design"]), tuple(float(v) for v in data["a_star"]),
                    tuple(float(v) for v in data["speed"]),
                    tuple(float(v) for v in data["max_eigenvalue"]),
                    (float(data["passive_range"][0]), float(data["passive_range"][1])))
        _check_table(table)
        return table


def _check_table(table: SpeedTable) -> None:
    n = len(table.speed)
    if n < 2 or len(table.a_star) != n or len(table.max_eigenvalue) != n:
        raise ValueError("a speed table needs two or more points of a*, speed, eigenvalue")
    if not np.all(np.diff(table.speed) > 0):
        raise ValueError("speed table: speeds must increase")
    if not all(a < 0 for a in table.a_star):
        raise ValueError("speed table: every a* is downhill (< 0)")


def design_key(active: BipedModel) -> str:
    """The design's fingerprint hash, the key a table is stored under."""
    return fingerprint_sha256(model_fingerprint(active.params))


def speed_table(active: BipedModel, settings: UvgSettings | None = None,
                window_deg: tuple[float, float] = SCAN_WINDOW_DEG,
                step_deg: float = SCAN_STEP_DEG, points: int = TABLE_POINTS) -> SpeedTable:
    """The speed table of ``active`` under UVG with ``settings``: from the design cache
    when this design, window, grid and settings made one before, else ``make_table``
    (and stored)."""
    settings = settings or UvgSettings()
    store = cache_file("speed_table", design_key(active), list(window_deg), step_deg, points,
                       asdict(settings), TABLE_VERSION)
    return store.get_or_make(
        lambda: make_table(active, settings, window_deg, step_deg, points),
        SpeedTable.from_json, SpeedTable.to_json)


def make_table(active: BipedModel, settings: UvgSettings,
               window_deg: tuple[float, float] = SCAN_WINDOW_DEG,
               step_deg: float = SCAN_STEP_DEG, points: int = TABLE_POINTS) -> SpeedTable:
    """Scan the passive reference over ``window_deg`` (grid ``step_deg``), lay ``points``
    a* across its stable range (``EDGE_MARGIN_DEG`` inside each end) and keep those
    where UVG's level-ground limit cycle exists and is stable. UvgError when fewer than
    two remain or the speed is not monotonic in a*."""
    reference = passive_model(active.params)
    found = scan(reference, [math.radians(s) for s in slope_grid_deg(*window_deg, step_deg)])
    stable = found.stable_range()
    if stable is None:
        raise UvgError(f"no stable passive gait in a* {window_deg[0]:g} .. "
                       f"{window_deg[1]:g} deg: the design cannot walk under UVG")
    margin = math.radians(EDGE_MARGIN_DEG)
    lo, hi = stable[0] + margin, stable[1] - margin
    if lo >= hi:
        raise UvgError(f"the passive stable range {math.degrees(stable[0]):.3f} .. "
                       f"{math.degrees(stable[1]):.3f} deg is narrower than twice "
                       f"{EDGE_MARGIN_DEG} deg")
    rows = []
    grid = np.linspace(hi, lo, points)  # from slow (shallow) to fast (steep)
    with progress.bar("speed table", total=points, unit="a*") as shown:
        for a_star in grid:
            row = _table_point(active, reference, float(a_star), settings)
            if row is not None:
                rows.append(row)
            shown.advance(detail=f"{math.degrees(a_star):.2f} deg")
    if len(rows) < 2:
        raise UvgError("UVG's closed loop is stable at fewer than two a* of the passive "
                       "stable range: no speed band")
    a, v, eig = (tuple(c) for c in zip(*rows, strict=True))
    table = SpeedTable(design_key(active), a, v, eig, (float(stable[0]), float(stable[1])))
    if not np.all(np.diff(v) > 0):
        raise UvgError("UVG's speed is not monotonic in a* across the stable range: "
                       "a speed would not name one a*")
    return table


def _table_point(active, reference, a_star, settings):
    """(a*, speed, max |eigenvalue|) of UVG's limit cycle at ``a_star``, None when the
    passive gait or the closed-loop cycle is lost or the closed loop is unstable."""
    try:
        gait = verified_passive_gait(reference, a_star)
        cycle = uvg_limit_cycle(active, uvg_setup(active, gait, settings))
    except (GaitNotFound, UvgError):
        return None
    modulus = float(np.max(np.abs(cycle.eigenvalues)))
    if not modulus < 1.0:
        return None
    return a_star, float(cycle.speed), modulus
