"""The space file of a design search (YAML, ``config/design_space.yaml``)::

    parameters:            # dotted names into the parameter file -> [low, high]
      femur.mass: [1.0, 3.0]
      foot.radius: [0.1, 0.4]    # derived: the foot rebuilt as an arc (``candidate``)
    goals: {a_star_deg: -0.6, speed_mps: 0.30, speed_tolerance: 0.10, ...}
    evaluation: {scan_from_deg: -0.1, scan_to_deg: -2.0, scan_step_deg: 0.1, ...}
    search: {popsize: 5, maxiter: 8, seed: 1}

A name is a number in the parameter file's structure (``params.to_dict``: ``hip_mass``,
``femur.com``, ``kneecap.damping``, ``torso.inertia`` ...) or one of the derived
parameters ``foot.radius``, ``foot.offset`` and ``scale`` (``candidate.apply``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from uvg_ros.errors import UvgError
from uvg_ros.model import params as params_mod

#: Searched names that are not numbers of the parameter file (``candidate.apply``).
DERIVED = ("foot.radius", "foot.offset", "scale")
#: Goals that may be null (not a goal of this search).
OPTIONAL_GOALS = ("speed_mps", "step_period_s", "closed_loop_eig_max", "torque_max_nm")


@dataclass(frozen=True)
class Goals:
    """What the design should do at ``a_star_deg`` (tolerances relative)."""

    a_star_deg: float = -0.6
    speed_mps: float | None = 0.30
    speed_tolerance: float = 0.10
    step_period_s: float | None = 0.67
    period_tolerance: float = 0.15
    closed_loop_eig_max: float | None = 0.95
    torque_max_nm: float | None = 5.0
    range_min_deg: float = 0.6
    #: deg: a* at least this far inside the stable range (a gait near an end where it
    #: vanishes is fragile: the UVG walk's start transient can scuff)
    a_star_margin_deg: float = 0.0


@dataclass(frozen=True)
class Evaluation:
    """How a candidate is measured: the scan window (deg) and step, the resolution of
    its ends, whether the UVG closed loop is computed (needs a torso)."""

    scan_from_deg: float = -0.1
    scan_to_deg: float = -2.0
    scan_step_deg: float = 0.1
    resolution_deg: float = 0.02
    closed_loop: bool = True
    #: a UVG walk of this many steps on level ground from the passive start (torso at
    #: rest at its equilibrium) must complete; 0: no walk
    walk_steps: int = 0


@dataclass(frozen=True)
class SearchSettings:
    popsize: int = 5
    maxiter: int = 8
    seed: int = 1
    mutation: tuple = (0.5, 1.0)
    recombination: float = 0.7


@dataclass(frozen=True)
class Space:
    names: tuple
    lower: tuple
    upper: tuple
    goals: Goals = field(default_factory=Goals)
    evaluation: Evaluation = field(default_factory=Evaluation)
    search: SearchSettings = field(default_factory=SearchSettings)

    @property
    def bounds(self) -> list:
        return list(zip(self.lower, self.upper, strict=True))


# ------------------------------------------------------------------- the space file
def _section(data, key, cls, path):
    raw = data.get(key) or {}
    if not isinstance(raw, dict):
        raise UvgError(f"{path}: {key} must be a mapping")
    known = set(cls.__dataclass_fields__)
    unknown = sorted(set(raw) - known)
    if unknown:
        raise UvgError(f"{path}: {key}.{unknown[0]} is not a setting (known: "
                       f"{', '.join(sorted(known))})")
    values = {}
    for name, value in raw.items():
        default = cls.__dataclass_fields__[name].default
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise UvgError(f"{path}: {key}.{name} must be true or false")
        elif isinstance(default, tuple):
            if not (isinstance(value, list) and all(_is_number(v) for v in value)):
                raise UvgError(f"{path}: {key}.{name} must be a list of numbers")
            value = tuple(float(v) for v in value)
        elif value is None:
            if name not in OPTIONAL_GOALS:
                raise UvgError(f"{path}: {key}.{name} must be given a value")
        elif not _is_number(value) or not math.isfinite(float(value)):
            raise UvgError(f"{path}: {key}.{name} must be a finite number (got {value!r})")
        elif isinstance(default, int):
            least = 0 if name in ("maxiter", "seed", "walk_steps") else 1
            if float(value) != int(value) or int(value) < least:
                raise UvgError(f"{path}: {key}.{name} must be an integer >= {least}")
            value = int(value)
        else:
            value = float(value)
        values[name] = value
    return cls(**values)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def load_space(path, start: params_mod.BipedParams) -> Space:
    """Read and check a space file against the start design (every name must exist)."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise UvgError(f"{path}: no such space file") from None
    except (OSError, yaml.YAMLError) as err:
        raise UvgError(f"{path}: not a readable YAML space file ({err})") from None
    if not isinstance(data, dict) or not isinstance(data.get("parameters"), dict) \
            or not data["parameters"]:
        raise UvgError(f"{path}: needs 'parameters', a mapping of name: [low, high]")
    unknown = sorted(set(data) - {"parameters", "goals", "evaluation", "search"})
    if unknown:
        raise UvgError(f"{path}: unknown section '{unknown[0]}'")
    base = params_mod.to_dict(start)
    names, lower, upper = [], [], []
    for name, bounds in data["parameters"].items():
        if not (isinstance(bounds, list) and len(bounds) == 2
                and all(_is_number(b) and math.isfinite(b) for b in bounds)
                and bounds[0] < bounds[1]):
            raise UvgError(f"{path}: parameters.{name} must be [low, high] with low < high")
        if name == "scale":
            if bounds[0] <= 0:
                raise UvgError(f"{path}: parameters.scale must be > 0")
        elif name in DERIVED:
            if start.foot.type == "point":
                raise UvgError(f"{path}: {name} needs an arc or points foot (the start "
                               "design has a point foot)")
        elif not _is_number(get_dotted(base, name)):
            raise UvgError(f"{path}: {name} is not a number of the start design "
                           "(dotted names into the parameter file, e.g. femur.mass, or "
                           f"{' / '.join(DERIVED)})")
        names.append(str(name))
        lower.append(float(bounds[0]))
        upper.append(float(bounds[1]))
    space = Space(tuple(names), tuple(lower), tuple(upper),
                  _section(data, "goals", Goals, path),
                  _section(data, "evaluation", Evaluation, path),
                  _section(data, "search", SearchSettings, path))
    if space.goals.a_star_deg >= 0:
        raise UvgError(f"{path}: goals.a_star_deg must be negative (downhill)")
    if space.evaluation.closed_loop and start.torso is None:
        raise UvgError(f"{path}: evaluation.closed_loop needs a design with a torso "
                       "(set it false)")
    return space


def get_dotted(data, dotted):
    node = data
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def set_dotted(data, dotted, value):
    *parents, last = dotted.split(".")
    node = data
    for part in parents:
        node = node[part]
    node[last] = value
