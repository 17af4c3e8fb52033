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
* ``--from-rest``: a standing start needs double support in the simulator and the
  initiation and stopping controllers, which this stack does not have yet: refused
  with one line before anything starts.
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

FROM_REST_UNAVAILABLE = ("--from-rest is not available: biped_sim has no double support "
                         "and the stack no initiation or stopping controller yet; runs "
                         "start on UVG's cycle (drop --from-rest, and stop@ from --command)")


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
                    schedule: list[WalkRequest], ramp_deg: float) -> list[float]:
    """Every a* (rad) the mode manager walks if each command's ramp ends before the next
    one: the start (at ``start_speed``), then each in-band change's ramp from where the
    previous one ended."""
    out, now, speed = [a_star], a_star, start_speed
    low, high = table.band
    for request in schedule:
        if request.speed is None or not low <= request.speed <= high or \
                request.speed == speed:
            continue  # refused, or no change
        speed = request.speed
        target = table.a_star_for(request.speed)
        out += ramp(now, target, ramp_length(now, target, 1, ramp_deg))
        now = target
    return list(dict.fromkeys(round(a, 12) for a in out))


def build_laws(model: BipedModel, settings, table: SpeedTable, a_star: float,
               speed: float, schedule: list[WalkRequest], ramp_deg: float) -> None:
    """Build (and so cache) the UVG law of every a* of ``planned_a_stars``."""
    reference = passive_model(model.params)
    wanted = planned_a_stars(table, a_star, speed, schedule, ramp_deg)
    with progress.bar("UVG laws of the schedule", total=len(wanted), unit="a*") as shown:
        for value in wanted:
            UvgLaw(reference, value, settings)
            shown.advance(detail=f"{math.degrees(value):.4f} deg")
