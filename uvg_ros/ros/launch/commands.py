"""What ``uvg-ros run --command`` settles before any node starts (no rclpy).

* The schedule: ``--command "0.30@0 0.40@8"`` (m/s at sim seconds; ``stop@T``), a file
  holding one (``#`` comments, any line breaks), or the run file's
  ``walk_commander.command``; checked by ``control.modes.parse_schedule``.
* Where the run starts (:func:`plan_start`): on UVG's cycle at the a* of the first
  command when that one is at 0 s, else at the file's ``a_star_deg``; the a* comes from
  the design's speed table (``gait.speed_table``, kept in the design cache; a first
  run makes it, with progress). A first speed outside the band is an error here: there
  is no walk yet to keep going.
* The UVG laws the schedule's ramps will ask the mode manager for, built now (each a*
  generates and compiles C once per design), so a heelstrike never waits on a compiler
  and the loop never reaches the simulator's command timeout.
* ``--from-rest`` (:func:`plan_rest`): the design's initiation and stopping plans
  (``gait.rest.rest_plans``: stored in config/ or ``--plans DIR``; a missing one is
  named with the command that makes it), the laws of the schedule's ramps (to the
  stopping plan's a* for a stop), and a bound on the run's sim time: the last command
  + ``REST_MARGIN_S`` (a run that stops ends at rest before it).
"""

from __future__ import annotations

import math
from pathlib import Path

from uvg_ros import progress
from uvg_ros.control.modes import WalkRequest, parse_schedule
from uvg_ros.control.uvg import UvgLaw, uvg_settings_from
from uvg_ros.errors import UvgError
from uvg_ros.gait.commands import ramp, ramp_length
from uvg_ros.gait.passive import passive_model
from uvg_ros.gait.speed_table import SpeedTable, speed_table
from uvg_ros.model import params as biped_params
from uvg_ros.model.equations import BipedModel

#: s of sim time a run from rest may take past its last command (``gait.from_rest``'s).
REST_MARGIN_S = 30.0


def schedule_text(given: str) -> str:
    """The schedule ``given`` on the command line: itself, or the text of the file it
    names (comments after ``#`` dropped). Checked: UvgError names what is wrong."""
    path = Path(given).expanduser()
    text = given
    if "@" not in given and path.is_file():
        try:
            lines = path.read_text().splitlines()
        except OSError as err:
            raise UvgError(f"--command {given}: cannot read ({err.strerror})") from None
        text = " ".join(line.partition("#")[0] for line in lines).strip()
    elif "@" not in given:
        raise UvgError(f"--command {given!r}: neither a schedule (SPEED@TIME ... e.g. "
                       "'0.30@0 0.40@8') nor a file")
    try:
        parse_schedule(text)
    except UvgError as err:
        raise UvgError(f"--command: {err}") from None
    return " ".join(text.split())


def plan_start(biped_file, uvg_values: dict, schedule: list[WalkRequest],
               a_star_deg: float, ramp_deg: float) -> tuple[float, float]:
    """(a* deg, speed m/s) the run starts walking at, and the schedule's laws built (see
    the module docstring). ``uvg_values``: the mode manager's UVG settings."""
    model = BipedModel(biped_params.load(biped_file))
    settings = uvg_settings_from(uvg_values)
    table = speed_table(model, settings)
    first = schedule[0] if schedule else None
    if first is not None and first.time_s == 0 and first.speed is not None:
        try:
            a_star = table.a_star_for(first.speed)
        except UvgError as err:
            raise UvgError(f"--command {first}: the run starts walking at this speed, "
                           f"and {err}") from None
        speed = float(first.speed)
    else:
        a_star, speed = math.radians(a_star_deg), table.speed_for(math.radians(a_star_deg))
    build_laws(model, settings, table, a_star, speed, schedule, ramp_deg)
    return math.degrees(a_star), speed


def planned_a_stars(table: SpeedTable, a_star: float, start_speed: float,
                    schedule: list[WalkRequest], ramp_deg: float,
                    stop_a_star: float | None = None) -> list[float]:
    """Every a* (rad) the mode manager walks if each command's ramp ends before the next
    one: the start (at ``start_speed``), then each in-band change's ramp from where the
    previous one ended; a stop ramps to ``stop_a_star`` (None: stops are refused)."""
    out, now, speed = [a_star], a_star, start_speed
    low, high = table.band
    for request in schedule:
        if request.speed is None and stop_a_star is not None:
            out += ramp(now, stop_a_star, ramp_length(now, stop_a_star, 1, ramp_deg)) \
                if abs(stop_a_star - now) > 1e-12 else []
            now, speed = stop_a_star, None
            continue
        if request.speed is None or not low <= request.speed <= high or \
                request.speed == speed:
            continue  # refused, or no change
        speed = request.speed
        target = table.a_star_for(request.speed)
        out += ramp(now, target, ramp_length(now, target, 1, ramp_deg))
        now = target
    return list(dict.fromkeys(round(a, 12) for a in out))


def build_laws(model: BipedModel, settings, table: SpeedTable, a_star: float,
               speed: float, schedule: list[WalkRequest], ramp_deg: float,
               stop_a_star: float | None = None) -> None:
    """Build (and so cache) the UVG law of every a* of ``planned_a_stars``."""
    reference = passive_model(model.params)
    wanted = planned_a_stars(table, a_star, speed, schedule, ramp_deg, stop_a_star)
    with progress.bar("UVG laws of the schedule", total=len(wanted), unit="a*") as shown:
        for value in wanted:
            UvgLaw(reference, value, settings)
            shown.advance(detail=f"{math.degrees(value):.4f} deg")


def plan_rest(biped_file, uvg_values: dict, schedule: list[WalkRequest], a_star_deg: float,
              ramp_deg: float, plans_dir=None) -> tuple[Path, Path, float]:
    """(initiation plan file, stopping plan file, max sim time) of a run from rest at the
    plans' a* (``a_star_deg``), the schedule's laws built."""
    from uvg_ros.gait.rest import CONFIG_DIR, rest_plans
    from uvg_ros.optim import transient

    model = BipedModel(biped_params.load(biped_file))
    settings = uvg_settings_from(uvg_values)
    a_star = math.radians(a_star_deg)
    plans = rest_plans(model, a_star, settings, plans_dir)
    table = speed_table(model, settings)
    build_laws(model, settings, table, plans.initiation.a_star,
               table.speed_for(plans.initiation.a_star), schedule, ramp_deg,
               plans.stopping.a_star)
    directory = Path(plans_dir) if plans_dir is not None else CONFIG_DIR
    files = [transient.plan_path(directory, kind, a_star).resolve()
             for kind in ("initiation", "stopping")]
    return files[0], files[1], (schedule[-1].time_s if schedule else 0.0) + REST_MARGIN_S
