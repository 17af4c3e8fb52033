"""Passive gaits without a hand-made guess, and their continuation over slopes.

``find_passive_gait(model, slope)`` needs no initial state. ``candidate_states`` makes
heuristic Poincare-section states (just after heelstrike, leg 1 in stance) by staging a
heelstrike: straight legs about +-alpha with the swing foot on the ground, stance rate
-v/L, swing rate a fraction of it, then the model's own impact and relabelling, so
every candidate is a consistent post-impact state. The speed v is either taken from a
grid or chosen so that the impact loses what the slope gives over the step
(``energy_balanced_speed``). Each candidate settles for a few passive steps
(``gait.settle``); Newton (``gait.find_gait``) starts from the ones that survive.

Seeds (``seeds=True``, the default) only shorten the search and never replace it:
gaits found before (a per-design cache, ``seed_file``) and, for the compass gait, the
literature's fixed point. Newton re-verifies every seed; with ``seeds=False`` the
search runs from the heuristics alone (the tests check it still finds the gaits).
``gait.slope_scan.scan`` continues a gait found at one slope to its neighbours in both
directions and reports the stable range. Slopes are in rad here (``a < 0`` is downhill, see
``params.py``); the command line speaks degrees.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from uvg_ros.gait.poincare import Gait, GaitNotFound, find_gait, settle
from uvg_ros.model.cache import CacheTable, cache_dir, cache_key
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.params import BipedParams, KneeParams, to_dict

#: A SEED, not an answer: near the compass gait's fixed point at 3 deg in section
#: coordinates [th1f, th1k, th2f, th2k, rates...], half inter-leg angle 0.27 rad
#: (Goswami et al. 1996). Tried first when seeds are on; the heuristics find the same
#: gait without it (test_gait.py).
COMPASS_SEED = np.array([0.2713, 0.0, -0.2713, 0.0, -1.093, 0.0, -0.376, 0.0])
COMPASS_SEED_SLOPE = 0.0525  # rad

#: Environment variable naming the seed cache file (default: gait_seeds.json in the
#: cache directory, see ``uvg_ros.model.cache.cache_dir``).
SEED_FILE_ENV = "UVG_ROS_GAIT_SEEDS"

#: Heuristic grid, tried in this order (middle values first: most gaits live there):
#: half inter-leg angles at heelstrike (rad), walking speeds (m/s), and the swing
#: femur's rate just before heelstrike as a multiple of the stance leg's (a passive
#: swing leg is usually already swinging back at heelstrike: ratio ~1).
ALPHAS = (0.2, 0.15, 0.27, 0.1)
SPEEDS = (0.6, 0.9, 0.4, 1.2)
SWING_RATIOS = (1.0, 0.5, 0.0)


def passive_model(params: BipedParams) -> BipedModel:
    """The passive reference model: a torso is replaced by its mass at the hip
    (DESIGN.md section 4); a torso-less design is used as it is."""
    return BipedModel(params.passive_reference())


def is_compass_like(model: BipedModel) -> bool:
    """Rigid knees and a point foot: the compass gait's heuristic applies."""
    return model.rigid_knees and model.foot.a0 == 0.0


def section_from_heelstrike(model: BipedModel, alpha: float, speed: float,
                            swing_ratio: float) -> np.ndarray | None:
    """A section state made by a heelstrike: straight legs, stance (leg 1) at -alpha
    rotating forward at speed/L, swing leg (leg 2) turned until its foot touches the
    ground ahead, rotating at swing_ratio times the stance rate; then the impact
    (``model.heelstrike``) and the leg relabelling W. None if no such touchdown."""
    staged = _staged_heelstrike(model, alpha, speed, swing_ratio)
    if staged is None:
        return None
    q, dq = staged
    dq_plus, _ = model.heelstrike(q, dq, 2)
    return model.reduced_from_state(model.W @ q, model.W @ dq_plus)


def _staged_heelstrike(model, alpha, speed, swing_ratio):
    """The full pre-impact state (q, dq) of ``section_from_heelstrike``, or None."""
    n = model.n_angles
    z = np.zeros(2 * n)
    z[0] = -alpha
    z[n] = -speed / model.params.leg_length
    z[n + 2] = swing_ratio * z[n]

    # scipy.optimize here, not at the top: 0.45 s of the controller nodes' start-up,
    # which import this module for passive_model only.
    from scipy.optimize import brentq

    def swing_height(th2f):
        z[2] = th2f
        q, _ = model.state_from_reduced(z, 1)
        return float(model.events[1](q)[0])

    try:
        z[2] = brentq(swing_height, 0.0, 2.0 * alpha + 0.3, xtol=1e-12)
    except ValueError:
        return None
    q, dq = model.state_from_reduced(z, 1)
    if float(model.events[1](q)[1]) <= 0:  # the touchdown must be ahead
        return None
    return q, dq


def rigid_twin(params: BipedParams) -> BipedParams:
    """The same design with its knees locked (compass-gait convention for the swing
    foot): its gait is easy to find and is where a kneed gait usually starts from."""
    return replace(params, knee=KneeParams("rigid"), scuff_check=False)


def energy_balanced_speed(model: BipedModel, alpha: float, swing_ratio: float,
                          slope: float) -> float | None:
    """The speed (m/s) at which the staged heelstrike of ``section_from_heelstrike``
    loses the energy a periodic gait gains over one step, m g sin|a| d (d: the feet's
    distance along the ground). The impact is linear in the velocities, so its
    kinetic-energy loss is the loss at 1 m/s times v^2. None without a touchdown or
    without loss."""
    staged = _staged_heelstrike(model, alpha, 1.0, swing_ratio)
    if staged is None:
        return None
    q, dq = staged
    dq_plus, _ = model.heelstrike(q, dq, 2)
    M = model.mass_matrix(q)
    loss_at_unit_speed = 0.5 * (dq @ M @ dq - dq_plus @ M @ dq_plus)
    distance = float(model.events[1](q)[1])
    p = model.params
    gain = p.total_mass * p.gravity * math.sin(abs(slope)) * distance
    if loss_at_unit_speed <= 0 or gain <= 0:
        return None
    return math.sqrt(gain / loss_at_unit_speed)


def _balanced_states(model, slope):
    for alpha in ALPHAS:
        for ratio in SWING_RATIOS:
            speed = energy_balanced_speed(model, alpha, ratio, slope)
            z = None if speed is None else section_from_heelstrike(model, alpha, speed, ratio)
            if z is not None:
                yield z


def _grid_states(model):
    for alpha in ALPHAS:
        for speed in SPEEDS:
            for ratio in SWING_RATIOS:
                z = section_from_heelstrike(model, alpha, speed, ratio)
                if z is not None:
                    yield z


def seed_states(model: BipedModel, slope: float):
    """Newton starts that are seeds, not heuristics (a generator): the gait stored for
    this design and slope, then for a compass-like model the literature's gait."""
    stored = _seed_cache_get(model, slope)
    if stored is not None:
        yield stored
    if is_compass_like(model):
        # Step angle and rates grow with slope^(1/3) (Garcia et al. 1998's scaling).
        yield COMPASS_SEED * (max(abs(slope), 1e-4) / COMPASS_SEED_SLOPE) ** (1 / 3)


def candidate_states(model: BipedModel, slope: float, seeds: bool = True):
    """Heuristic section states (2 n_angles,), most plausible first (a generator).
    ``seeds`` is passed on to the search for a kneed model's rigid twin."""
    compass = is_compass_like(model)
    if not model.rigid_knees:
        # A kneed walker released from its rigid-knee twin's gait usually settles onto
        # its own gait (the swing knee then flexes and locks again before heelstrike).
        try:
            twin = find_passive_gait(BipedModel(rigid_twin(model.params)), slope,
                                     seeds=seeds)
        except GaitNotFound:
            pass
        else:
            yield twin.z
    # The compass gait's basin is too narrow for the speed grid (none of its speeds
    # settles at 3 deg): energy-balanced speeds first there, after the grid elsewhere.
    if compass:
        yield from _balanced_states(model, slope)
    yield from _grid_states(model)
    if not compass:
        yield from _balanced_states(model, slope)


@dataclass
class Settled:
    """A candidate that survived ``steps`` passive steps."""

    start: np.ndarray
    z: np.ndarray
    change: float  # max |step-to-step change| of the section state over the last step


def settled_states(model: BipedModel, slope: float, steps: int = 4, seeds: bool = True):
    """Candidates that walk ``steps`` passive steps on ``slope`` (rad), in the order of
    ``candidate_states`` (a generator: stop reading when you have enough)."""
    for z0 in candidate_states(model, slope, seeds):
        try:
            z, changes = settle(model, slope, z0, steps=steps)
        except GaitNotFound:
            continue
        yield Settled(z0, z, changes[-1])


def find_passive_gait(model: BipedModel, slope: float, guess=None,
                      attempts: int = 3, seeds: bool = True) -> Gait:
    """Fixed point of the passive step map on ``slope`` (rad).

    With ``guess`` (a section state) Newton starts there; otherwise from each settled
    heuristic state in turn, up to ``attempts`` of them. ``seeds`` (see the module's
    docstring) lets the seed cache and the compass seed go first, and stores the gait
    found as a seed. Raises GaitNotFound."""
    if guess is not None:
        return find_gait(model, slope, np.asarray(guess, float))
    # Newton starts from a seed directly (settling first would walk away from an
    # unstable gait) and re-verifies it; a seed that fails leaves the search to it.
    for seed in seed_states(model, slope) if seeds else ():
        try:
            gait = find_gait(model, slope, seed)
        except GaitNotFound:
            continue
        store_seed(model, slope, gait.z)
        return gait
    gait = _search(model, slope, attempts, seeds)
    if seeds:
        store_seed(model, slope, gait.z)
    return gait


def _seed_key(model: BipedModel, slope: float) -> str:
    return cache_key("gait_seeds", to_dict(model.params), round(slope, 12))


def seed_file() -> Path:
    """The seed cache: ``$UVG_ROS_GAIT_SEEDS``, else gait_seeds.json in the cache
    directory (tests point it at a private file)."""
    return Path(os.environ.get(SEED_FILE_ENV) or cache_dir() / "gait_seeds.json")


def _seed_cache_get(model, slope):
    """A fixed point found earlier for this design and slope (only a seed for Newton,
    never a result: the gait is always recomputed from it)."""
    return CacheTable(seed_file()).get(_seed_key(model, slope),
                                       lambda z: _section_state(model, z))


def _section_state(model: BipedModel, values) -> np.ndarray | None:
    z = np.array(values, dtype=float)
    return z if z.shape == (2 * model.n_angles,) and np.all(np.isfinite(z)) else None


def store_seed(model, slope, z):
    """Keep the fixed point ``z`` of this design and slope as a seed for later searches."""
    CacheTable(seed_file()).put(_seed_key(model, slope), [float(v) for v in z])


def _search(model, slope, attempts, seeds=True):
    reasons = []
    for settled in settled_states(model, slope, seeds=seeds):
        try:
            return find_gait(model, slope, settled.z)
        except GaitNotFound as err:
            reasons.append(str(err))
        if len(reasons) >= attempts:
            break
    where = f"{math.degrees(slope):.3g} deg"
    if not reasons:
        raise GaitNotFound(f"no heuristic initial state walks passively on {where}")
    raise GaitNotFound(f"Newton failed from {len(reasons)} settled initial states on "
                       f"{where} (first: {reasons[0]})")
