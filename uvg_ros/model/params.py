"""Biped design parameters: frozen dataclasses loaded from YAML and validated.

Conventions (written once, used everywhere):

* The ground frame has x along the ground in the walking direction and y along the
  ground normal. The ground rises by the slope angle ``a`` in +x, so walking downhill
  means ``a < 0``. Gravity in that frame is ``g * (-sin a, -cos a)``.
* Every link has a local frame whose origin is the link's proximal end and whose
  axis points from proximal to distal along local -y. A link at absolute angle
  ``theta`` maps local ``p`` to ``origin + R(theta) p``; ``theta = 0`` hangs the link
  straight down (along -y), positive angles are counter-clockwise, so a positive femur
  angle puts the knee ahead of the hip.
* ``q = [x_h, y_h, th1f, th1k, th2f, th2k(, th_c)]``. ``th_jf`` is the absolute femur
  angle of leg j, ``th_jk`` the knee flexion (tibia angle = ``th_jf - th_jk``, so flexion
  swings the foot backwards; ``th_jk < 0`` is hyperextension, stopped by the kneecap).
  ``th_c`` is the torso angle from the ground line (counter-clockwise; the torso points
  along ``(cos th_c, sin th_c)`` from the hip, so the 4th quadrant is forward-down).
* Motor torques are generalised forces: a hip motor between torso and femur j adds
  ``+tau`` on ``th_jf`` and ``-tau`` on ``th_c``; a knee motor adds ``+tau`` on ``th_jk``.

Units are SI throughout (kg, m, kg m^2, N m/rad, N m s/rad); angles in YAML files are
given in degrees only where the key ends in ``_deg``.

Files are read as YAML 1.2 for numbers: ``5e3`` and ``1e-3`` are floats (PyYAML's YAML
1.1 resolver would read them as text). Every number must lie in the physical range
of its kind (``_MASS`` ... ``_ANGLE_DEG`` below): generous for any walker, finite so
that the model's float64 arithmetic stays meaningful; a value outside is refused with
the key's name before any model is built.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import yaml

from uvg_ros.errors import ParameterError
from uvg_ros.model.foot import Foot
from uvg_ros.model.fourbar import FourBar


@dataclass(frozen=True)
class LinkParams:
    """A rigid link: mass (kg), COM distance from the proximal end along the link axis
    (m), inertia about the COM (kg m^2), length (m)."""

    mass: float
    com: float
    inertia: float
    length: float


@dataclass(frozen=True)
class KneeParams:
    """Knee joint.

    ``type``: ``fourbar`` (crossed four-bar of two ligaments), ``pin`` (revolute, built
    as a degenerate four-bar by the same code) or ``rigid`` (knee held at 0 by a
    constraint; for compass-gait models). For ``fourbar`` the ligament ends are given in
    the femur frame relative to the femur's distal end (``femur_points``) and in the
    tibia frame (``tibia_points``); at zero flexion the tibia's origin sits at the femur's
    distal end, which fixes the ligament lengths. ``range_deg`` is the flexion range
    (deg) over which the mechanism must close.
    """

    type: str
    femur_points: tuple = ()
    tibia_points: tuple = ()
    range_deg: tuple = (-15.0, 120.0)


@dataclass(frozen=True)
class KneecapParams:
    """Viscoelastic (Hunt-Crossley) kneecap: for hyperextension ``d = engage - th_k > 0``
    the torque on th_k is ``d * (stiffness + damping * d_dot)``, never pulling.
    ``spring`` is an optional linear knee spring, ``-spring * (th_k - engage)`` on th_k at
    every flexion (an elastic band across the knee; conservative).
    Units: stiffness and spring N m/rad, damping N m s/rad^2, engage_deg deg."""

    stiffness: float = 0.0
    damping: float = 0.0
    engage_deg: float = 0.0
    spring: float = 0.0


@dataclass(frozen=True)
class FootParams:
    """Convex rolling foot, rigid with the tibia (tibia frame, m).

    ``points``: contour points (>= 3, convex, all on the hull), fitted by a smooth convex
    curve of Fourier order ``fit_order``; ``arc``: circle ``center``/``radius`` over
    ``range_deg`` of outward-normal angle; ``point``: a point foot at ``position``.
    """

    type: str
    points: tuple = ()
    fit_order: int = 2
    center: tuple = (0.0, 0.0)
    radius: float = 0.0
    range_deg: tuple = (-150.0, -30.0)
    position: tuple = (0.0, 0.0)


@dataclass(frozen=True)
class TorsoParams:
    """Torso at the hip: mass (kg), COM distance from the hip (m), inertia about the COM
    (kg m^2), length (m)."""

    mass: float
    com: float
    inertia: float
    length: float


@dataclass(frozen=True)
class BipedParams:
    """A whole biped design. ``torso is None`` gives the 6-DOF passive biped.

    ``scuff_check = False`` adopts the compass-gait convention of the literature: a
    rigid-legged swing foot may pass through the ground behind the stance foot.
    """

    name: str
    gravity: float
    hip_mass: float
    femur: LinkParams
    tibia: LinkParams
    knee: KneeParams
    kneecap: KneecapParams
    foot: FootParams
    torso: TorsoParams | None = None
    scuff_check: bool = True
    notes: str = field(default="", compare=False)

    @property
    def total_mass(self) -> float:
        torso = self.torso.mass if self.torso else 0.0
        return self.hip_mass + 2 * (self.femur.mass + self.tibia.mass) + torso

    @property
    def leg_length(self) -> float:
        return self.femur.length + self.tibia.length

    def passive_reference(self) -> BipedParams:
        """The passive biped the UVG replicates: torso removed, its mass carried at the
        hip (a torso that does not rotate translates with the hip like a point mass)."""
        if self.torso is None:
            return self
        return replace(self, torso=None, hip_mass=self.hip_mass + self.torso.mass)

    def fingerprint(self) -> dict:
        """Plain-data form, for files that must record what model they were made for."""
        return to_dict(self)


# ---------------------------------------------------------------------------
# Loading and validation


_TOP_KEYS = {"name", "gravity", "hip_mass", "femur", "tibia", "knee", "kneecap", "foot",
             "torso", "scuff_check", "notes"}
_LINK_KEYS = {"mass", "com", "inertia", "length"}
_KNEE_KEYS = {"fourbar": {"type", "femur_points", "tibia_points", "range_deg"},
              "pin": {"type", "range_deg"},
              "rigid": {"type"}}
_KNEECAP_KEYS = {"stiffness", "damping", "engage_deg", "spring"}
_FOOT_KEYS = {"points": {"type", "points", "fit_order"},
              "arc": {"type", "center", "radius", "range_deg"},
              "point": {"type", "position"}}


class _Loader(yaml.SafeLoader):
    """SafeLoader whose floats are YAML 1.2's: an exponent needs no dot (``5e3``)."""


# YAML 1.2 core schema float (https://yaml.org/spec/1.2.2/#1032-tag-resolution). Plain
# integers also match but resolve as int first: PyYAML tries resolvers in the order added.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?
                   |[-+]?\.(?:inf|Inf|INF)
                   |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


@dataclass(frozen=True)
class _Range:
    """Physical range of one kind of number: ``low`` <= value <= ``high`` (``unit``)."""

    low: float
    high: float
    unit: str


# Each range holds every walker from a toy to a vehicle with margin; finite limits keep
# the model's float64 arithmetic meaningful (a 1e300 kg tibia overflows the mass matrix
# and the gait search ends in a singular solve). Masses: 1 mg to 100 t; the lower bound
# applies where a mass must be > 0 (a free link needs inertia, else M(q) is singular),
# a mass of 0 stays allowed where the section allows it (rigid knees, the hip).
_MASS = _Range(1e-6, 1e5, "kg")
# Lengths and positions: 1 mm to 100 m (the foot's and knee's geometry included).
_LENGTH = _Range(1e-3, 100.0, "m")
# Inertias: up to the heaviest mass at the longest length, 1e5 kg x (100 m)^2.
_INERTIA = _Range(0.0, 1e9, "kg m^2")
# Gravity: 0.01 m/s^2 (below any body a walker could stand on, Ceres has 0.28) to 100 g.
_GRAVITY = _Range(0.01, 1000.0, "m/s^2")
# Kneecap and knee spring: 1e8 N m/rad deflects 1e-5 rad under 1 kN m, stiffer than any
# steel stop; the integrator's step shrinks with sqrt(stiffness / inertia).
_STIFFNESS = _Range(0.0, 1e8, "N m/rad")
_DAMPING = _Range(0.0, 1e8, "N m s/rad^2")
# Angles in degrees (knee flexion, kneecap engagement, foot normals): one turn each way;
# sin/cos of larger arguments lose their digits.
_ANGLE_DEG = _Range(-360.0, 360.0, "deg")


def _number(value, key, *, positive=False, nonnegative=False, within=None):
    """``value`` as a finite float, within the physical range ``within`` if given."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{key} must be a number (got {value!r})")
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f"{key} must be finite (got {value!r})")
    if positive and value <= 0:
        raise ParameterError(f"{key} must be > 0 (got {value:g})")
    if nonnegative and value < 0:
        raise ParameterError(f"{key} must be >= 0 (got {value:g})")
    if within is not None:
        # The lower bound keeps a positive quantity away from 0; a non-negative one may be 0.
        low = within.low if positive or not nonnegative else min(within.low, 0.0)
        if not low <= value <= within.high:
            raise ParameterError(f"{key} must be from {low:g} to {within.high:g} "
                                 f"{within.unit} (got {value:g})")
    return value


def _vector(value, key, length, bound: _Range):
    """A list of ``length`` numbers, each with magnitude at most ``bound.high``."""
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise ParameterError(f"{key} must be a list of {length} numbers (got {value!r})")
    within = _Range(-bound.high, bound.high, bound.unit)
    return tuple(_number(v, f"{key}[{i}]", within=within) for i, v in enumerate(value))


def _points(value, key, minimum):
    if not isinstance(value, (list, tuple)) or len(value) < minimum:
        raise ParameterError(f"{key} must be a list of at least {minimum} [x, y] points")
    return tuple(_vector(p, f"{key}[{i}]", 2, _LENGTH) for i, p in enumerate(value))


def _mapping(value, key, allowed, required=None):
    if not isinstance(value, dict):
        raise ParameterError(f"{key} must be a mapping (got {type(value).__name__})")
    unknown = sorted(set(value) - allowed)
    if unknown:
        raise ParameterError(f"{key}.{unknown[0]} is not a known key "
                             f"(known: {', '.join(sorted(allowed))})")
    for name in sorted(required if required is not None else allowed):
        if name not in value:
            raise ParameterError(f"{key}.{name} is missing")
    return value


def _link(data, key, cls, *, mass_positive=True):
    _mapping(data, key, _LINK_KEYS)
    link = cls(mass=_number(data["mass"], f"{key}.mass", positive=mass_positive,
                            nonnegative=True, within=_MASS),
               com=_number(data["com"], f"{key}.com", nonnegative=True),
               inertia=_number(data["inertia"], f"{key}.inertia", nonnegative=True,
                               within=_INERTIA),
               length=_number(data["length"], f"{key}.length", positive=True,
                              within=_LENGTH))
    if link.com > link.length:
        raise ParameterError(f"{key}.com must lie on the link (0 <= com <= length "
                             f"{link.length:g}, got {link.com:g})")
    return link


def _kind(data, key, kinds) -> str:
    """The ``type`` entry of section ``key``, one of ``kinds``."""
    words = ", ".join(list(kinds)[:-1]) + f" or {list(kinds)[-1]}"
    if not isinstance(data, dict) or "type" not in data:
        raise ParameterError(f"{key}.type is missing ({words})")
    kind = data["type"]
    if kind not in kinds:
        raise ParameterError(f"{key}.type must be {words} (got {kind!r})")
    return kind


def _knee(data, key):
    kind = _kind(data, key, _KNEE_KEYS)
    required = {"type", "femur_points", "tibia_points"} if kind == "fourbar" else {"type"}
    _mapping(data, key, _KNEE_KEYS[kind], required)
    lo_hi = _vector(data.get("range_deg", [-15.0, 120.0]), f"{key}.range_deg", 2, _ANGLE_DEG)
    if lo_hi[0] >= lo_hi[1]:
        raise ParameterError(f"{key}.range_deg must be increasing (got {list(lo_hi)})")
    if kind == "fourbar":
        ends = []
        for name in ("femur_points", "tibia_points"):
            points = _points(data[name], f"{key}.{name}", 2)
            if len(points) != 2:
                raise ParameterError(f"{key}.{name} must be exactly 2 [x, y] ligament ends, "
                                     f"one per ligament (got {len(points)})")
            ends.append(points)
        return KneeParams(kind, ends[0], ends[1], lo_hi)
    return KneeParams(kind, range_deg=lo_hi)


def _foot(data, key):
    kind = _kind(data, key, _FOOT_KEYS)
    required = {"type", "points"} if kind == "points" else _FOOT_KEYS[kind]
    _mapping(data, key, _FOOT_KEYS[kind], required)
    if kind == "points":
        order = data.get("fit_order", 2)
        if isinstance(order, bool) or not isinstance(order, int) or not 1 <= order <= 6:
            raise ParameterError(f"{key}.fit_order must be an integer from 1 to 6 "
                                 f"(got {order!r})")
        return FootParams(kind, points=_points(data["points"], f"{key}.points", 1),
                          fit_order=order)
    if kind == "arc":
        lo_hi = _vector(data["range_deg"], f"{key}.range_deg", 2, _ANGLE_DEG)
        if lo_hi[0] >= lo_hi[1]:
            raise ParameterError(f"{key}.range_deg must be increasing (got {list(lo_hi)})")
        return FootParams(kind, center=_vector(data["center"], f"{key}.center", 2, _LENGTH),
                          radius=_number(data["radius"], f"{key}.radius", positive=True,
                                         within=_LENGTH),
                          range_deg=lo_hi)
    return FootParams(kind, position=_vector(data["position"], f"{key}.position", 2,
                                             _LENGTH))


def from_dict(data: dict, source: str = "parameters") -> BipedParams:
    """Validate plain data (as read from YAML) into ``BipedParams``.

    Raises ``ParameterError`` whose message starts with ``source`` and names the key.
    """
    try:
        return _from_dict(data)
    except ParameterError as err:
        raise ParameterError(f"{source}: {err}") from None


def _from_dict(data):
    _mapping(data, "biped", _TOP_KEYS,
             _TOP_KEYS - {"torso", "notes", "hip_mass", "name", "kneecap", "scuff_check"})
    knee = _knee(data["knee"], "knee")
    rigid = knee.type == "rigid"
    # With a rigid knee a massless link is fine (the constraint carries it); otherwise
    # every free coordinate needs inertia, or M is singular.
    femur = _link(data["femur"], "femur", LinkParams, mass_positive=not rigid)
    tibia = _link(data["tibia"], "tibia", LinkParams, mass_positive=not rigid)
    cap = data.get("kneecap", {})
    _mapping(cap, "kneecap", _KNEECAP_KEYS, set())
    kneecap = KneecapParams(
        stiffness=_number(cap.get("stiffness", 0.0), "kneecap.stiffness", nonnegative=True,
                          within=_STIFFNESS),
        damping=_number(cap.get("damping", 0.0), "kneecap.damping", nonnegative=True,
                        within=_DAMPING),
        engage_deg=_number(cap.get("engage_deg", 0.0), "kneecap.engage_deg",
                           within=_ANGLE_DEG),
        spring=_number(cap.get("spring", 0.0), "kneecap.spring", nonnegative=True,
                       within=_STIFFNESS))
    if not rigid and kneecap.stiffness <= 0:
        raise ParameterError("kneecap.stiffness must be > 0 for a free knee "
                             f"(got {kneecap.stiffness:g})")
    torso = None
    if data.get("torso") is not None:
        torso = _link(data["torso"], "torso", TorsoParams)
    name = data.get("name", "biped")
    if not isinstance(name, str):
        raise ParameterError(f"name must be a string (got {name!r})")
    notes = data.get("notes", "")
    if not isinstance(notes, str):
        raise ParameterError(f"notes must be a string (got {type(notes).__name__})")
    scuff_check = data.get("scuff_check", True)
    if not isinstance(scuff_check, bool):
        raise ParameterError(f"scuff_check must be true or false (got {scuff_check!r})")
    params = BipedParams(
        name=name,
        gravity=_number(data["gravity"], "gravity", positive=True, within=_GRAVITY),
        hip_mass=_number(data.get("hip_mass", 0.0), "hip_mass", nonnegative=True,
                         within=_MASS),
        femur=femur, tibia=tibia, knee=knee, kneecap=kneecap,
        foot=_foot(data["foot"], "foot"), torso=torso, scuff_check=scuff_check,
        notes=notes)
    if params.total_mass <= 0:
        raise ParameterError("the biped has no mass (hip_mass and every link mass are 0)")
    # Geometry that needs more than a type check: raises ParameterError itself.
    FourBar.from_params(params)
    Foot.from_params(params.foot)
    return params


def load(path) -> BipedParams:
    """Read and validate a biped YAML file."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ParameterError(f"{path}: no such parameter file") from None
    except OSError as err:
        raise ParameterError(f"{path}: cannot read ({err.strerror})") from None
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise ParameterError(f"{path}: not valid YAML{where}") from None
    if not isinstance(data, dict):
        raise ParameterError(f"{path}: expected a mapping of biped parameters")
    if _is_ros_parameter_file(data):
        design = (data.get("/**") or {}).get("ros__parameters", {}) or {}
        named = f" (its biped_file: {design['biped_file']})" if "biped_file" in design else ""
        raise ParameterError(f"{path}: a ROS 2 parameter file (for `uvg-ros run --params`), "
                             f"not a biped design file{named}")
    return from_dict(data, str(path))


def _is_ros_parameter_file(data: dict) -> bool:
    """Whether ``data`` has a ROS 2 parameter file's shape: every top-level key a node
    section holding ``ros__parameters`` (a biped design has none)."""
    return bool(data) and all(isinstance(body, dict) and "ros__parameters" in body
                              for body in data.values())


def to_dict(params: BipedParams) -> dict:
    """Inverse of ``from_dict`` (plain lists and floats), e.g. for JSON files."""

    def link(lk):
        return {"mass": lk.mass, "com": lk.com, "inertia": lk.inertia, "length": lk.length}

    knee: dict[str, object] = {"type": params.knee.type}
    if params.knee.type != "rigid":
        knee["range_deg"] = list(params.knee.range_deg)
    if params.knee.type == "fourbar":
        knee["femur_points"] = [list(p) for p in params.knee.femur_points]
        knee["tibia_points"] = [list(p) for p in params.knee.tibia_points]
    f = params.foot
    if f.type == "points":
        foot = {"type": "points", "points": [list(p) for p in f.points], "fit_order": f.fit_order}
    elif f.type == "arc":
        foot = {"type": "arc", "center": list(f.center), "radius": f.radius,
                "range_deg": list(f.range_deg)}
    else:
        foot = {"type": "point", "position": list(f.position)}
    out = {"name": params.name, "gravity": params.gravity, "hip_mass": params.hip_mass,
           "femur": link(params.femur), "tibia": link(params.tibia), "knee": knee,
           "kneecap": {"stiffness": params.kneecap.stiffness, "damping": params.kneecap.damping,
                       "engage_deg": params.kneecap.engage_deg, "spring": params.kneecap.spring},
           "foot": foot}
    if params.torso is not None:
        out["torso"] = link(params.torso)
    if not params.scuff_check:
        out["scuff_check"] = False
    return out
