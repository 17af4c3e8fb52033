"""Algorithm 1: the a* grid, the UVG walks, the speed grid, TOPT+NMPC at each speed.

``run_benchmark`` does, in order:

1. the passive scan of the settings' window; its stable range, gridded at
   ``a_star_step_deg``, is the set A* (lines 1-6 walk UVG at each, in parallel);
2. the speed grid over [min V*/1.2, max V* x 1.2] (line 8): ``speeds`` evenly spaced
   speeds plus every UVG speed (a grid speed closer than ``uvg_speed_tolerance`` to a
   UVG speed is that UVG speed);
3. TOPT at each UVG speed seeded with UVG's step (line 10), in parallel;
4. the other speeds in waves outward from solved ones, each seeded with the nearest
   successful TOPT solution on its side (line 12: continuation across speeds), each
   wave in parallel. NMPC tracks every solved step (line 16);
5. once more, from the nearest solutions on each side, each UVG speed whose solve from
   UVG's step failed (UVG's step stays the optimality check's reference);
6. multi-start from neighbouring optima (``_polish_wave``): every solved speed again from
   the nearest solutions on each side it has not started from yet, the lower J kept,
   until no speed improves (TOPT's objective has many local optima: on config/biped.yaml
   the solve from UVG's step at 0.265 m/s stopped at J 1.19 while its neighbour at 0.268
   m/s, continued from a solution above, reached 0.65). A kept re-solve says so
   (``polish_of``: the start it replaced, ``improved_from``: that J).

Each finished point is written at once to ``DIR/points/`` under a key of the design's
fingerprint, the settings and the point, so ``resume`` skips it on the next run; a point
that fails is a row with its reason and the sweep goes on.
"""

from __future__ import annotations

import hashlib
import json
import math
import platform
import time
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

import numpy as np

from uvg_ros import progress
from uvg_ros.benchmark.points import params_data, topt_nmpc_point, uvg_point
from uvg_ros.benchmark.settings import BenchmarkSettings
from uvg_ros.errors import UvgError
from uvg_ros.gait.passive import passive_model
from uvg_ros.gait.slope_scan import scan
from uvg_ros.model.cache import write_json_atomic
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.fingerprint import fingerprint_sha256
from uvg_ros.parallel import map_tasks

#: Bumped when what a cached point means changes (3: TOPT's warm restart,
#: ``optim.solve.RESTART_MU_STRATEGY``; 4: a simulated step's knee bounces read as
#: one contact in its cap schedule, every reading tried, ``optim.solve.cap_schedule``;
#: 5: the cap schedule's local search, ``optim.multistart.solve_searched``, and the
#: projected dynamics, which take IPOPT other ways; 6: the TOPT objective in the key,
#: the clearance floor held on the interpolant, the knee's strike at heelstrike; 7: UVG's
#: step judged on its own clearance, TOPT's moves one attempt each, on one built NLP).
POINT_VERSION = 7
#: Keys of a point row that are kept in its point file only (large).
HEAVY_KEYS = ("trace", "seed_step", "solution")


def a_star_grid(stable_range_deg: tuple[float, float], step_deg: float) -> list[float]:
    """a* (deg): the multiples of ``step_deg`` inside the stable range, shallow first
    (the range's ends themselves are where the gait loses stability or vanishes)."""
    lo, hi = sorted(stable_range_deg)
    first, last = math.ceil(lo / step_deg - 1e-9), math.floor(hi / step_deg + 1e-9)
    return [round(k * step_deg, 6) for k in range(last, first - 1, -1)]


def speed_grid(uvg_speeds: list[float], settings: BenchmarkSettings) -> list[float]:
    """Line 8's speeds (m/s, ascending): ``settings.speeds`` spaced evenly over
    [min/margin, max*margin] of ``uvg_speeds``, those within the tolerance of a UVG
    speed replaced by it, and every UVG speed."""
    if not uvg_speeds:
        return []
    lo, hi = min(uvg_speeds) / settings.speed_margin, max(uvg_speeds) * settings.speed_margin
    grid = list(uvg_speeds)
    for v in np.linspace(lo, hi, settings.speeds):
        if all(abs(v - u) > settings.uvg_speed_tolerance * u for u in uvg_speeds):
            grid.append(float(v))
    return sorted(grid)


#: IPOPT's iteration bound of every point written before ``topt_max_iter`` was a setting:
#: a point key leaves it out at this value, so those points are still found by resume.
UNKEYED_TOPT_MAX_ITER = 3000


class PointStore:
    """One JSON file per finished point under ``DIR/points``."""

    def __init__(self, out_dir: Path, design_sha: str, settings: BenchmarkSettings):
        self.dir = out_dir / "points"
        keyed = settings.to_dict()
        if keyed["topt_max_iter"] == UNKEYED_TOPT_MAX_ITER:
            del keyed["topt_max_iter"]
        self.base = {"design": design_sha, "settings": keyed, "version": POINT_VERSION}

    def path(self, kind: str, point: dict) -> Path:
        text = json.dumps({**self.base, "kind": kind, "point": point}, sort_keys=True)
        digest = hashlib.sha256(text.encode()).hexdigest()[:16]
        return self.dir / f"{kind}_{digest}.json"

    def get(self, kind: str, point: dict) -> dict | None:
        try:
            return json.loads(self.path(kind, point).read_text())
        except (OSError, ValueError):
            return None

    def put(self, kind: str, point: dict, row: dict):
        write_json_atomic(self.path(kind, point), row)


def _versions() -> dict:
    """Versions of what the figures depend on (installed distributions)."""
    out = {"python": platform.python_version()}
    for name in ("uvg_ros", "numpy", "scipy", "casadi", "distributed"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def stable_passive_range(model: BipedModel, settings: BenchmarkSettings):
    """(the scan, its stable range in deg) of the passive reference over the settings'
    window, by the scan ``uvg-ros passive --scan`` runs (``gait.passive.scan`` on the
    same list of slopes, either direction); UvgError when no gait in it is stable."""
    found = scan(passive_model(model.params), np.radians(settings.scan_slopes_deg()))
    stable = found.stable_range()
    if stable is None:
        raise UvgError(f"the design has no stable passive gait in the scan window "
                       f"{settings.scan_from_deg:g} .. {settings.scan_to_deg:g} deg")
    return found, (math.degrees(stable[0]), math.degrees(stable[1]))


def run_benchmark(model: BipedModel, settings: BenchmarkSettings, out_dir: Path,
                  client=None, resume: bool = False,
                  log: Callable[[str], None] | None = None,
                  on_partial: Callable[[dict], None] | None = None) -> dict:
    """Algorithm 1 for ``model`` (the active biped); the results (results.json's
    content, ``complete`` True). ``client``: a Dask client (None: serial here);
    ``resume``: reuse the point files of an earlier run with the same design and
    settings; ``on_partial``: given the results so far (``complete`` False: the rows
    finished, ``pending`` what is not) after the UVG walks and after each TOPT wave."""
    settings.check()
    began = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    data = params_data(model)
    design_sha = fingerprint_sha256(data)
    store = PointStore(out_dir, design_sha, settings)
    say = log or (lambda line: None)
    shared = (data, settings.to_dict())

    # lines 1-6: A* from the passive scan, UVG at each a*
    found, stable_deg = stable_passive_range(model, settings)
    grid = a_star_grid(stable_deg, settings.a_star_step_deg)
    say(f"benchmark: stable passive range {stable_deg[0]:.3f} .. {stable_deg[1]:.3f} deg; "
        f"{len(grid)} a* values")
    # each walk's passive gait from the scan's nearest fixed point (a worker has no
    # seed of its own near an end of the range)
    gaits = [p for p in found.points if p.gait is not None]
    tasks = [{"a_star_deg": a,
              "guess": min(gaits, key=lambda p: abs(p.slope - math.radians(a))).gait.z
              .tolist()} for a in grid]
    uvg_rows = _run_points("UVG", "uvg", tasks, uvg_point, store, resume, shared, client,
                            say, lambda t: {"a_star_deg": t["a_star_deg"]})

    def results(topt_rows: list[dict], pending: str = "") -> dict:
        out = {"format": "uvg_ros.benchmark", "version": 1,
               "design": {"name": model.params.name, "fingerprint_sha256": design_sha},
               "settings": settings.to_dict(),
               "scan": {"window_deg": [settings.scan_from_deg, settings.scan_to_deg],
                        "step_deg": settings.scan_step_deg,
                        "stable_range_deg": list(stable_deg)},
               "uvg": uvg_rows, "topt_nmpc": topt_rows, "complete": not pending,
               "wall_time_s": time.perf_counter() - began, "versions": _versions()}
        if pending:
            out["pending"] = pending
        return out

    # lines 7-8: the speed grid
    # a UVG speed is that of the last step, the step TOPT is seeded with (equal to the
    # window's mean speed to the limit cycle's convergence)
    walked = {r["seed_speed_mps"]: r for r in uvg_rows if r["status"] == "ok"}
    speeds = speed_grid(sorted(walked), settings)
    say(f"benchmark: {len(speeds)} speeds from {speeds[0]:.3f} to {speeds[-1]:.3f} m/s"
        if speeds else "benchmark: no UVG gait walked: no speeds for TOPT+NMPC")

    # lines 9-19 once per TOPT objective; a later family starts from the earlier ones'
    # optima at the same speed too (multi-start: UVG's step, the effort optimum,
    # neighbours)
    topt_rows: list[dict] = []
    solved: dict[float, list[dict]] = {v: [] for v in speeds}
    partial = on_partial or (lambda snapshot: None)
    partial(results([], "every TOPT+NMPC point"))
    for objective in settings.objectives:
        def wave_done(rows: dict, objective=objective, done=topt_rows):
            partial(results(done + [rows[v] for v in speeds if v in rows],
                            f"TOPT({objective})+NMPC still running; later families"))

        family = _topt_family(objective, speeds, walked, solved,
                              (store, resume, shared, client, say), wave_done)
        for v in speeds:
            if "solution" in family[v]:
                solved[v].append(family[v]["solution"])
        topt_rows += [family[v] for v in speeds]
    return results(topt_rows)


def _topt_family(objective: str, speeds: list[float], walked: dict, solved: dict,
                 run: tuple, wave_done: Callable[[dict], None]) -> dict[float, dict]:
    """TOPT(``objective``)+NMPC at every speed (lines 9-19), by speed: first from UVG's
    step where UVG walks and from the earlier families' optima at the same speed
    (``solved``), then waves outward from solved speeds, retries, and the polish from
    neighbouring optima until none improves."""
    store, resume, shared, client, say = run

    def wave_rows(wave):
        for task in wave:
            task["objective"] = objective
        done = _topt_wave(wave, store, resume, shared, client, say)
        wave_done({**rows, **done})
        return done

    rows: dict[float, dict] = {}
    tried: dict[float, set] = {v: set() for v in speeds}  # neighbour starts, per speed
    first = [{"speed": v,
              "seeds": ([walked[v]["seed_step"]] if v in walked else [])
              + [_solution_seed(sol) for sol in solved[v]]}
             for v in speeds if v in walked or solved[v]]
    rows.update(wave_rows(first))
    while True:
        wave = _next_wave(speeds, rows) or _retry_wave(speeds, rows, walked)
        if not wave:
            break
        _note_starts(wave, tried)
        rows.update(wave_rows(wave))
    # line 12's continuation, both ways, until TOPT's optima stop improving
    while wave := _polish_wave(speeds, rows, walked, tried):
        _note_starts(wave, tried)
        better = _keep_better(rows, wave_rows(wave))
        say(f"benchmark: {objective}: multi-start from neighbouring optima: "
            f"{len(better)} of {len(wave)} speeds improved")
    for v in speeds:
        rows.setdefault(v, {"speed_mps": v, "objective": objective, "status": "no_seed",
                            "detail": "no solved TOPT step to continue from"})
    return rows


def _run_points(label, kind, points, function, store, resume, shared, client, say,
                describe) -> list[dict]:
    """Rows of ``function`` at each point (cached ones reused with ``resume``)."""
    rows: list[dict | None] = [None] * len(points)
    todo = []
    for i, p in enumerate(points):
        cached = store.get(kind, describe(p)) if resume else None
        if cached is not None:
            rows[i] = cached
            say(f"{label} {_name(kind, p)}: {cached['status']} (from an earlier run)")
        else:
            todo.append(i)
    with progress.bar(f"benchmark {label}", total=len(points), unit="points") as shown:
        shown.update(len(points) - len(todo))
        failed = 0
        for j, row in map_tasks(function, [points[i] for i in todo], client, *shared):
            i = todo[j]
            rows[i] = row
            store.put(kind, describe(points[i]), row)
            failed += row["status"] != "ok"
            line = f"{label} {_name(kind, points[i])}: {_outcome(row)}"
            shown.log(line)
            shown.advance(detail=f"{failed} failed; last {line}")
    return [r for r in rows if r is not None]


def _topt_wave(tasks, store, resume, shared, client, say) -> dict[float, dict]:
    """The rows of one wave of TOPT+NMPC points, by speed."""
    if not tasks:
        return {}
    keyed = {t["speed"]: t for t in tasks}
    objective = tasks[0]["objective"]

    def describe(v):
        # a polish starts from neighbours' current optima: their J is part of the point
        task = keyed[v]
        return {"speed": v, "objective": objective,
                "seeds": [g["source"] for g in task["seeds"]],
                **({"from_costs": task["from_costs"]} if "from_costs" in task else {})}

    done = _run_points(f"TOPT({objective})+NMPC", "topt_nmpc", list(keyed), _topt_task,
                       store, resume, (keyed, *shared), client, say, describe)
    return {row["speed_mps"]: row for row in done}


def _topt_task(speed, tasks, params, settings_data):
    return topt_nmpc_point(tasks[speed], params, settings_data)


def _next_wave(speeds: list[float], rows: dict) -> list[dict]:
    """Unattempted speeds next to attempted ones, each started from the nearest
    successful solution on each side that has one (one or two starts; a failed
    neighbour without a solution is passed over)."""
    wave = []
    for i, v in enumerate(speeds):
        if v in rows:
            continue
        near = _neighbours(speeds, i, rows)
        if near:
            wave.append(_start_from(v, near))
    return wave


def _neighbours(speeds: list[float], i: int, rows: dict) -> list[dict]:
    """The rows of the nearest solution on each side of ``speeds[i]`` among attempted
    speeds next to it (a failed neighbour without a solution is passed over)."""
    found = []
    for j in (i - 1, i + 1):
        step = j - i
        while 0 <= j < len(speeds) and speeds[j] in rows:
            if "solution" in rows[speeds[j]]:  # solved, whether or not NMPC walked it
                found.append(rows[speeds[j]])
                break
            j += step
    return found


def _start_from(speed: float, near: list[dict], **extra) -> dict:
    """A TOPT+NMPC task at ``speed`` started from the solutions of the rows ``near``
    (``from``: their start keys), with ``extra`` entries."""
    return {"speed": speed, "seeds": [_solution_seed(r["solution"]) for r in near],
            "from": [_start_key(r) for r in near], **extra}


def _start_key(row: dict) -> tuple:
    """A neighbour's solution as a start: its speed and J (a better optimum there is
    another start)."""
    return (row["speed_mps"], row["cost"])


def _note_starts(wave: list[dict], tried: dict) -> None:
    for task in wave:
        tried[task["speed"]] |= set(map(tuple, task["from"]))


def _polish_wave(speeds: list[float], rows: dict, walked: dict, tried: dict) -> list[dict]:
    """Every solved speed once more from the nearest solutions on each side that it has
    not started from (with their current J): multi-start from neighbouring optima. UVG's
    step, where UVG walks this speed, goes along as the optimality check's reference."""
    wave = []
    for i, v in enumerate(speeds):
        row = rows.get(v)
        if row is None or "solution" not in row:
            continue
        new = [r for r in _neighbours(speeds, i, rows) if _start_key(r) not in tried[v]]
        if not new:
            continue
        task = _start_from(v, new, from_costs=[r["cost"] for r in new],
                           polish_of=f"{row['seed']} (J {row['cost']:.6g})")
        if v in walked:
            task["check"] = walked[v]["seed_step"]
        wave.append(task)
    return wave


def _keep_better(rows: dict, done: dict) -> list[float]:
    """Each re-solve that NMPC walked and whose J is lower than the row's replaces it;
    the speeds that improved."""
    better = []
    for v, new in done.items():
        old = rows[v]
        if new["status"] == "ok" and (old["status"] != "ok"
                                      or new["cost"] < old["cost"] * (1 - 1e-6)):
            rows[v] = {**new, "improved_from": old["cost"]}
            better.append(v)
    return better


def _retry_wave(speeds: list[float], rows: dict, walked: dict) -> list[dict]:
    """UVG speeds whose TOPT from UVG's step failed (no solution) and was not retried,
    each from the nearest solutions on each side; UVG's step goes along as the
    optimality check's reference (``check``)."""
    wave = []
    for i, v in enumerate(speeds):
        row = rows.get(v)
        if (v not in walked or row is None or "solution" in row or "retry_of" in row
                or not row["status"].startswith("topt_")):
            continue
        near = _neighbours(speeds, i, rows)
        if near:
            wave.append(_start_from(v, near, check=walked[v]["seed_step"],
                                    retry_of=f"{row['status']}: {row.get('detail', '')}"))
    return wave


def _solution_seed(sol: dict) -> dict:
    """A neighbouring solution (trajectory-file content) as guess data, its rigid-cap
    torques and schedule included."""
    seed = {"times": sol["t"], "states": np.asarray(sol["z"]).T.tolist(),
            "controls": np.asarray(sol["u"]).T.tolist(), "period": sol["step_period_s"],
            "source": f"TOPT at {sol['speed_mps']:.4f} m/s "
                      f"({sol.get('objective', 'effort')} optimum)", "kind": "topt",
            "grid": len(sol["t"]) - 1}
    if sol.get("cap") is not None:
        seed["caps"] = np.asarray(sol["cap"]).T.tolist()
        seed["locks"] = np.asarray(sol["cap_locks"]).T.tolist()
    return seed


def _name(kind, point) -> str:
    return f"a*={point['a_star_deg']:g} deg" if kind == "uvg" else f"v={point:.4f} m/s"


def _outcome(row: dict) -> str:
    if row["status"] != "ok":
        return f"{row['status']} ({row.get('detail', '')})"
    if "cot_nmpc" in row:
        return (f"ok, NMPC walked {row['speed_nmpc_mps']:.3f} m/s, COT TOPT "
                f"{row['cot_topt']:.4f}, NMPC {row['cot_nmpc']:.4f}")
    return f"ok, {row['speed_mps']:.3f} m/s, COT {row['cot']:.4f}"


def trace_key(row: dict) -> str:
    """The key of a TOPT+NMPC row's gait cycle in traces.json: its objective and speed."""
    return f"{row.get('objective', 'effort')} {row['speed_mps']:.4f}"


def lean(row: dict) -> dict:
    """A row without its heavy parts (kept in the point files)."""
    return {k: v for k, v in row.items() if k not in HEAVY_KEYS}
