"""biped_sim's start-up without ROS: the initial state from the parameters or UVG's
start on the passive fixed point at ``a_star_deg`` (``uvg_ros.gait.walk.uvg_setup``),
kept in the design cache (``start_states.json`` next to the generated C) per design, a*
and library code, so a warm start sends its first state as soon as the other nodes
listen; and the simulator settings of parameter ``integrator``.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import fields
from pathlib import Path

import numpy as np

import uvg_ros
from uvg_ros.errors import ParameterError
from uvg_ros.model.cache import cache_dir, store_json_entry
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.fingerprint import model_fingerprint
from uvg_ros.sim.simulator import SimConfig

NAME = "biped_sim"


def check_a_star(a_star_deg: float, where: str = ""):
    """ParameterError unless ``a_star_deg`` is a downhill virtual slope, as ``uvg-ros walk``
    asks of ``--a-star``: on a level or uphill slope gravity does no net work on a passive
    walker, so there is no gait for UVG to replicate. (Whether the design has a passive
    gait there, stable or not, is the gait search's to say, at the node's start.)"""
    if not a_star_deg < 0:
        raise ParameterError(f"{where}parameter 'a_star_deg' must be negative, a downhill "
                             f"virtual slope (got {a_star_deg:g} deg): on a level or "
                             "uphill slope there is no passive gait for UVG to replicate")


def initial_state(values: dict, params, model: BipedModel, log=print):
    """(q0, dq0, stance) from the parameters, else UVG's start (uvg_ros.gait.walk.uvg_setup)
    from the start cache or, on a miss, computed (``log`` says so) and cached."""
    q, dq = values["initial_q"], values["initial_dq"]
    if q:
        if len(q) != model.n or len(dq) != model.n:
            raise ParameterError(f"{NAME}: parameters 'initial_q' and 'initial_dq' need "
                                 f"{model.n} entries each for this biped (got {len(q)} and "
                                 f"{len(dq)})")
        return np.array(q), np.array(dq), values["initial_stance"]
    if dq:
        raise ParameterError(f"{NAME}: parameter 'initial_dq' is set but 'initial_q' is not")
    check_a_star(values["a_star_deg"], f"{NAME}: ")
    key = start_key(params, values["a_star_deg"])
    cached = start_cache_get(key, model.n)
    if cached is not None:
        return cached
    log(f"no cached start for {params.name} at a* = {values['a_star_deg']:g} deg: finding "
        "the passive gait (Newton on the step map; a first run also generates and "
        "compiles its C code), once per design")
    from uvg_ros.gait.passive import find_passive_gait, passive_model  # scipy.optimize:
    from uvg_ros.gait.poincare import GaitNotFound
    from uvg_ros.gait.walk import uvg_setup  # imported only when there is a search to do

    started = time.monotonic()
    try:
        gait = find_passive_gait(passive_model(params), math.radians(values["a_star_deg"]))
    except GaitNotFound as err:
        raise ParameterError(f"{NAME}: parameter 'a_star_deg': a* = "
                             f"{values['a_star_deg']:g} deg is outside this design's passive "
                             f"range: {err}; `uvg-ros passive --scan` reports the "
                             "range") from None
    if not gait.stable:
        log(f"warning: a* = {values['a_star_deg']:g} deg is outside this design's stable "
            f"passive range (max |eigenvalue| {max(abs(gait.eigenvalues)):.3f} >= 1): the "
            "UVG gait that replicates it is unstable too")
    q0, dq0, stance = uvg_setup(model, gait).initial
    start = np.asarray(q0, float), np.asarray(dq0, float), int(stance)
    start_cache_put(key, start)
    log(f"passive gait found in {time.monotonic() - started:.1f} s; start cached in "
        f"{start_file()}")
    return start


#: The library code the start depends on: its hash is part of the cache key, so a
#: changed model, simulator, gait search or controller never reuses an old start.
_START_CODE = ("model", "sim", "gait", "control")


def start_key(params, a_star_deg: float) -> str:
    """Cache key of UVG's start: the design's fingerprint, a* and the library code."""
    digest = hashlib.sha256(json.dumps({"params": model_fingerprint(params),
                                        "a_star_deg": round(float(a_star_deg), 12)},
                                       sort_keys=True).encode())
    root = Path(uvg_ros.__file__).parent
    for package in _START_CODE:
        for source in sorted((root / package).glob("*.py")):
            digest.update(source.name.encode())
            digest.update(source.read_bytes())
    return digest.hexdigest()[:32]


def start_file() -> Path:
    return cache_dir() / "start_states.json"


def start_cache_get(key: str, n: int):
    """The cached (q0, dq0, stance) for ``key``, None if absent or malformed."""
    try:
        entry = json.loads(start_file().read_text())[key]
        q0, dq0 = np.array(entry["q0"], float), np.array(entry["dq0"], float)
        stance = int(entry["stance"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if q0.shape != (n,) or dq0.shape != (n,) or stance not in (1, 2) or \
            not (np.all(np.isfinite(q0)) and np.all(np.isfinite(dq0))):
        return None
    return q0, dq0, stance


def start_cache_put(key: str, start):
    q0, dq0, stance = start
    store_json_entry(start_file(), key, {"q0": [float(x) for x in q0],
                                         "dq0": [float(x) for x in dq0],
                                         "stance": int(stance)})


def sim_config(integrator: str) -> SimConfig | None:
    """The simulator settings for parameter ``integrator``: ``auto`` is the compiled
    integrator when the library has one (``SimConfig.integrator``), else scipy's."""
    has = "integrator" in {f.name for f in fields(SimConfig)}
    if integrator == "auto":
        return SimConfig(integrator="compiled") if has else None  # type: ignore[call-arg]
    if not has:
        if integrator == "scipy":
            return None
        raise ParameterError(f"{NAME}: parameter 'integrator': {integrator!r} is not "
                             "available in this uvg_ros (scipy only)")
    return SimConfig(integrator=integrator)  # type: ignore[call-arg]
