"""The robustness grid: every controller x speed x family x magnitude x trial, run on
Dask (``parallel.map_tasks``), each finished trial appended at once to
``DIR/trials.jsonl`` so a killed run resumes where it stopped (``resume``), then
summed up per controller x speed x family x magnitude (``rows``) and, per controller x
speed x family, the largest magnitude survived in ``SURVIVAL_BAR`` of the trials
(``bar_table``).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from uvg_ros import progress
from uvg_ros.model.cache import cache_key
from uvg_ros.model.fingerprint import fingerprint_sha256, model_fingerprint
from uvg_ros.parallel import map_tasks
from uvg_ros.robustness.families import FAMILIES, family
from uvg_ros.robustness.trial import Context, TrialResult, TrialSpec, run_trial

SURVIVAL_BAR = 0.95
#: The common band's low end, the paper's common speed and a faster one; 0.25 m/s is
#: below this design's UVG speed table (from 0.268 m/s, ``gait.speed_table``).
DEFAULT_SPEEDS = (0.28, 0.30, 0.40)
DEFAULT_TRIALS = 20


@dataclass(frozen=True)
class Grid:
    controllers: tuple
    speeds: tuple = DEFAULT_SPEEDS
    families: tuple = tuple(FAMILIES)
    trials: int = DEFAULT_TRIALS
    quick: bool = False
    #: (controller, speed) pairs left out (an NMPC without a plan at that speed)
    skip: tuple = ()

    def specs(self) -> list[TrialSpec]:
        out = []
        for name in self.families:
            fam = family(name)
            magnitudes = fam.quick if self.quick else fam.magnitudes
            seeds = range(self.trials) if fam.seeded else range(1)
            for controller in self.controllers:
                for speed in self.speeds:
                    if (controller, float(speed)) in self.skip:
                        continue
                    out += [TrialSpec(controller, float(speed), name, float(m), seed)
                            for m in magnitudes for seed in seeds]
        return out


class TrialLog:
    """Finished trials in a JSON-lines file, keyed by spec and the run's context (the
    design's fingerprint and the settings every trial shares)."""

    def __init__(self, path: Path, context: Context, resume: bool):
        self.path = Path(path)
        self.context = cache_key("robustness", fingerprint_sha256(
            model_fingerprint(context.params)), asdict(context.uvg), asdict(context.nmpc),
            [list(p) for p in context.plans], length=32)
        self.done: dict[str, TrialResult] = {}
        if resume and self.path.exists():
            for line in self.path.read_text().splitlines():
                try:
                    row = json.loads(line)
                    if row.get("context") == self.context:
                        self.done[row["key"]] = TrialResult(**row["result"])
                except (ValueError, TypeError, KeyError):
                    continue  # a line cut short by a kill, or another version's
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.write_text("")

    def put(self, spec: TrialSpec, result: TrialResult):
        self.done[spec.key()] = result
        row = {"key": spec.key(), "context": self.context, "result": result.to_dict()}
        with self.path.open("a") as out:
            out.write(json.dumps(row, default=_plain) + "\n")


def _plain(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    raise TypeError(f"not JSON: {type(value).__name__}")


def run(grid: Grid, context: Context, out_dir: Path, resume: bool = False,
        client=None) -> list[TrialResult]:
    """Every trial of ``grid`` (those in the log already are not run again)."""
    log = TrialLog(Path(out_dir) / "trials.jsonl", context, resume)
    specs = grid.specs()
    todo = [s for s in specs if s.key() not in log.done]
    with progress.bar("robustness trials", len(specs), "trials") as bar:
        bar.update(len(specs) - len(todo))
        for i, result in map_tasks(run_trial, todo, client, context):
            log.put(todo[i], result)
            bar.advance(1, f"{result.controller} {result.family} {result.magnitude:g}: "
                           f"{'survived' if result.survived else result.failure}")
    return [log.done[s.key()] for s in specs]


def rows(results: list[TrialResult]) -> list[dict]:
    """Per controller x speed x family x magnitude: survival (fraction), trials,
    recover_steps and cot (medians over the survivors; None without survivors), and the
    failures seen."""
    groups: dict[tuple, list[TrialResult]] = {}
    for r in results:
        groups.setdefault((r.controller, r.speed, r.family, r.magnitude), []).append(r)
    out = []
    for (controller, speed, fam, magnitude), group in groups.items():
        alive = [r for r in group if r.survived]
        recover = [r.recover_steps for r in alive if r.recover_steps is not None]
        cots = [r.cot for r in alive if math.isfinite(r.cot)]
        failures: dict[str, int] = {}
        for r in group:
            if not r.survived:
                failures[r.failure] = failures.get(r.failure, 0) + 1
        out.append({"controller": controller, "speed": speed, "family": fam,
                    "unit": family(fam).unit, "magnitude": magnitude,
                    "survival": len(alive) / len(group), "trials": len(group),
                    "recover_steps": float(np.median(recover)) if recover else None,
                    "cot": float(np.median(cots)) if cots else None,
                    "failures": failures})
    return out


def bar_table(table: list[dict], bar: float = SURVIVAL_BAR) -> list[dict]:
    """Per controller x speed x family, the largest magnitude survived in ``bar`` of
    the trials with every smaller magnitude survived too (0: none), and the magnitudes'
    range tried."""
    groups: dict[tuple, list[dict]] = {}
    for row in table:
        groups.setdefault((row["controller"], row["speed"], row["family"]), []).append(row)
    out = []
    for (controller, speed, fam), group in groups.items():
        # easiest first: a smaller torque limit is harder, a larger anything else
        group.sort(key=lambda r: r["magnitude"], reverse=fam == "torque_limit")
        best = None
        for row in group:
            if row["survival"] < bar:
                break
            best = row["magnitude"]
        out.append({"controller": controller, "speed": speed, "family": fam,
                    "unit": family(fam).unit, "survived_95": best,
                    "tried": [r["magnitude"] for r in group]})
    return out
