"""``uvg-ros benchmark`` (Algorithm 1) and ``uvg-ros report``: the grids, the TOPT
seeding order, a tiny sweep end to end, a one-point sweep serial and on 2 Dask workers
(the same rows), resume, a failing point, the figures and the report.

The tiny sweep: config/biped.yaml, the scan window -0.5 .. -0.6 deg (its stable range
is wider, so the window's ends are the range), a* every 0.1 deg (2 gaits), speeds over
[min V*, max V*] (margin 1: the 2 UVG speeds and the one between them, continued from a
neighbour), walks of 0 + 2 steps, one TOPT pass of N = 20 (N = 10 misses the energy
audit on config/biped.yaml's 0.6 s steps), IPOPT held to 600 iterations per attempt,
without the cap schedule's search (it made the sweep 6x longer, 101 -> 605 s serial;
test_topt.py and test_topt_honest.py test it in solve_best).
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from uvg_ros.benchmark import points as points_mod
from uvg_ros.benchmark.settings import BenchmarkSettings
from uvg_ros.benchmark.sweep import (
    POINT_VERSION,
    UNKEYED_TOPT_MAX_ITER,
    PointStore,
    _keep_better,
    _next_wave,
    _note_starts,
    _polish_wave,
    _retry_wave,
    a_star_grid,
    lean,
    run_benchmark,
    speed_grid,
)
from uvg_ros.cli import main as cli
from uvg_ros.gait.passive import SEED_FILE_ENV, seed_file
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.optim.solution import ToptError
from uvg_ros.parallel import evaluation_client
from uvg_ros.report.results_md import markdown, uvg_wins

ROOT = Path(__file__).resolve().parents[1]
BIPED = ROOT / "config" / "biped.yaml"
TINY = BenchmarkSettings(scan_from_deg=-0.5, scan_to_deg=-0.6, a_star_step_deg=0.1,
                         speeds=3, speed_margin=1.0, steps=2, settle_steps=0,
                         topt_passes=(20,), topt_max_iter=600, topt_schedule_search=False)
#: Row entries that are wall-clock measurements, not results.
TIMINGS = ("solve_s", "update_us", "update_ms", "update_p99_ms")


# ------------------------------------------------------------------------ grids
def test_the_a_star_grid_is_the_step_multiples_inside_the_stable_range():
    assert a_star_grid((-0.75, -0.319), 0.05) == pytest.approx(
        [-0.35 - 0.05 * k for k in range(9)])
    assert a_star_grid((-0.6, -0.5), 0.03) == pytest.approx([-0.51, -0.54, -0.57, -0.6])
    assert a_star_grid((-0.6, -0.5), 0.1) == pytest.approx([-0.5, -0.6])


def test_the_speed_grid_is_the_margin_band_plus_every_uvg_speed():
    settings = BenchmarkSettings(speeds=5, speed_margin=1.2, uvg_speed_tolerance=0.01)
    uvg = [0.40, 0.45, 0.50]
    grid = speed_grid(uvg, settings)
    assert grid[0] == pytest.approx(0.40 / 1.2) and grid[-1] == pytest.approx(0.50 * 1.2)
    assert set(uvg) <= set(grid) and grid == sorted(grid)
    # linspace(1/3, 0.6, 5) = 0.333, 0.400, 0.467, 0.533, 0.600: 0.400 is the UVG speed
    # (not twice), the other four are kept
    assert grid == pytest.approx([0.4 / 1.2, 0.4, 0.45, 0.4 / 1.2 + 0.5 * (0.6 - 0.4 / 1.2),
                                  0.5, 0.4 / 1.2 + 0.75 * (0.6 - 0.4 / 1.2), 0.6])
    # a grid speed within the tolerance of a UVG speed is that UVG speed
    assert speed_grid([0.5], BenchmarkSettings(speeds=3, speed_margin=1.0)) == [0.5]


def test_the_next_wave_continues_from_the_nearest_solution_on_each_side():
    """Line 12: unsolved speeds next to attempted ones start from the nearest solved
    step on each side; a failed neighbour without a solution is passed over."""
    speeds = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]

    def solved(v):
        return {"status": "ok", "speed_mps": v, "cost": 1.0,
                "solution": {"t": [0, 1], "z": [[0] * 10] * 2, "u": [[0] * 4] * 2,
                             "step_period_s": 1.0, "speed_mps": v}}

    rows = {0.3: solved(0.3), 0.4: {"status": "topt_failed"}, 0.6: solved(0.6)}
    wave = {task["speed"]: [seed["source"] for seed in task["seeds"]]
            for task in _next_wave(speeds, rows)}
    assert wave == {0.2: ["TOPT at 0.3000 m/s (effort optimum)"],
                    0.5: ["TOPT at 0.3000 m/s (effort optimum)",
                          "TOPT at 0.6000 m/s (effort optimum)"]}
    assert _next_wave(speeds, {v: {"status": "topt_failed"} for v in speeds[1:]}) == []


def test_a_failed_uvg_speed_is_retried_once_from_its_neighbours():
    """A UVG speed whose solve from UVG's step failed starts again from the nearest
    solutions on each side, UVG's step kept as the optimality check's reference; a
    retried one is not retried again, a failed speed UVG does not walk is not."""
    speeds = [0.1, 0.2, 0.3, 0.4]

    def solved(v):
        return {"status": "ok", "speed_mps": v, "cost": 1.0,
                "solution": {"t": [0, 1], "z": [[0] * 10] * 2, "u": [[0] * 4] * 2,
                             "step_period_s": 1.0, "speed_mps": v}}

    walked = {0.2: {"seed_step": {"source": "UVG 0.2", "kind": "uvg"}},
              0.4: {"seed_step": {"source": "UVG 0.4", "kind": "uvg"}}}
    rows = {0.1: solved(0.1), 0.2: {"status": "topt_failed", "detail": "why"},
            0.3: {"status": "topt_failed"}, 0.4: solved(0.4)}
    wave = _retry_wave(speeds, rows, walked)
    assert [(t["speed"], [s["source"] for s in t["seeds"]], t["check"]["source"],
             t["retry_of"]) for t in wave] == [
        (0.2, ["TOPT at 0.1000 m/s (effort optimum)", "TOPT at 0.4000 m/s (effort optimum)"],
         "UVG 0.2", "topt_failed: why")]
    rows[0.2] = {"status": "topt_failed", "retry_of": "topt_failed: why"}
    assert _retry_wave(speeds, rows, walked) == []


def test_every_solved_speed_starts_again_from_its_neighbours_optima_until_none_improves():
    """Multi-start from neighbouring optima: a speed starts from each neighbour's
    solution once per J that neighbour has; a lower J that NMPC walked replaces the row
    (and makes the neighbours start from it in turn); a failed or worse re-solve does
    not."""
    speeds = [0.1, 0.2, 0.3]

    def solved(v, cost, seed="TOPT at x"):
        return {"status": "ok", "speed_mps": v, "cost": cost, "seed": seed,
                "solution": {"t": [0, 1], "z": [[0] * 10] * 2, "u": [[0] * 4] * 2,
                             "step_period_s": 1.0, "speed_mps": v}}

    rows = {0.1: solved(0.1, 1.0), 0.2: solved(0.2, 5.0, "UVG 0.2"), 0.3: solved(0.3, 1.0)}
    walked = {0.2: {"seed_step": {"source": "UVG 0.2", "kind": "uvg"}}}
    tried = {0.1: {(0.2, 5.0)}, 0.2: set(), 0.3: {(0.2, 5.0)}}  # 0.1, 0.3 continued from 0.2
    wave = _polish_wave(speeds, rows, walked, tried)
    assert [(t["speed"], [s["source"] for s in t["seeds"]], t["from_costs"],
             t["check"]["source"], t["polish_of"]) for t in wave] == [
        (0.2, ["TOPT at 0.1000 m/s (effort optimum)", "TOPT at 0.3000 m/s (effort optimum)"],
         [1.0, 1.0], "UVG 0.2", "UVG 0.2 (J 5)")]
    _note_starts(wave, tried)
    assert _polish_wave(speeds, rows, walked, tried) == []  # nothing new to start from

    assert _keep_better(rows, {0.2: {**solved(0.2, 6.0), "status": "ok"}}) == []
    assert _keep_better(rows, {0.2: {**solved(0.2, 2.0), "status": "off_speed"}}) == []
    assert rows[0.2]["cost"] == 5.0
    assert _keep_better(rows, {0.2: solved(0.2, 2.0)}) == [0.2]
    assert (rows[0.2]["cost"], rows[0.2]["improved_from"]) == (2.0, 5.0)
    # the neighbours now start from the better optimum at 0.2
    assert [(t["speed"], t["from"]) for t in _polish_wave(speeds, rows, walked, tried)] == [
        (0.1, [(0.2, 2.0)]), (0.3, [(0.2, 2.0)])]


# ------------------------------------------------------------------ tiny sweep
@pytest.fixture(scope="module")
def model():
    return BipedModel(params_mod.load(BIPED))


@pytest.fixture(scope="module")
def frozen_seeds(tmp_path_factory) -> str:
    """The gait seed cache as it is now. A scan stores the fixed points it finds, and
    Newton from a stored seed lands within its tolerance of the same gait but not on
    the same bits; every sweep compared here starts its scan from this content."""
    source = seed_file()
    return source.read_text() if source.is_file() else "{}"


def _seeds_from(frozen: str, folder: Path, monkeypatch):
    folder.mkdir(parents=True, exist_ok=True)
    copy = folder / "gait_seeds.json"
    copy.write_text(frozen)
    monkeypatch.setenv(SEED_FILE_ENV, str(copy))


@pytest.fixture(scope="module")
def serial(model, frozen_seeds, tmp_path_factory):
    out = tmp_path_factory.mktemp("bench_serial")
    with pytest.MonkeyPatch.context() as mp:
        _seeds_from(frozen_seeds, out, mp)
        return out, run_benchmark(model, TINY, out)


def _comparable(row: dict, prefix: str = "") -> dict:
    """The row's results (timings dropped), nested entries flattened for approx."""
    flat = {}
    for key, value in lean(row).items():
        if key in TIMINGS:
            continue
        if isinstance(value, dict):
            flat.update(_comparable(value, f"{prefix}{key}."))
        else:
            flat[prefix + key] = value
    return flat


@pytest.mark.slow
def test_the_tiny_sweep_runs_algorithm_1(serial):
    _, results = serial
    uvg = results["uvg"]
    assert [r["a_star_deg"] for r in uvg] == [-0.5, -0.6]
    assert all(r["status"] == "ok" for r in uvg), uvg
    # steeper virtual slope, faster walk; COT near sin|a*| (eq. 25 vs its theory)
    assert uvg[0]["speed_mps"] < uvg[1]["speed_mps"]
    for r in uvg:
        assert r["cot"] == pytest.approx(math.sin(math.radians(-r["a_star_deg"])), rel=0.1)
        assert r["cot_net"] <= r["cot"]
    # both TOPT families over the same speed grid, effort first
    assert [r["objective"] for r in results["topt_nmpc"]] == ["effort"] * 3 + ["cot"] * 3
    speeds = [r["speed_mps"] for r in results["topt_nmpc"][:3]]
    assert [r["speed_mps"] for r in results["topt_nmpc"][3:]] == speeds
    assert len(speeds) == 3 and speeds == sorted(speeds)
    # UVG's speeds as TOPT gets them: its seed step's own (eq. 20 holds for that step)
    uvg_speeds = {r["seed_speed_mps"] for r in uvg}
    assert uvg_speeds <= set(speeds)
    for r in uvg:
        # the tiny walks are 2 steps from the start, not yet on their limit cycle: the
        # last step and the 2-step mean differ by ~0.1 % on the first design, 0.85 % on
        # config/biped.yaml (0.2824 vs 0.2801 m/s at -0.5 deg; its torso pair, 0.99
        # without torso damping, settles slowly)
        assert r["seed_speed_mps"] == pytest.approx(r["speed_mps"], rel=1.5e-2)
    assert speeds[0] == min(uvg_speeds) and speeds[-1] == max(uvg_speeds)
    for r in results["topt_nmpc"]:
        # UVG-seeded where UVG walks (line 10), continued from TOPT elsewhere (line 12)
        # and where the solve from UVG's step failed (a retry, ``retry_of``: before
        # solve.RESTART_MU_STRATEGY, 2 of 4 runs here) or where a start from a
        # neighbour's optimum did better (``improved_from``). A row without a seed is a
        # speed with no solved neighbour (status no_seed).
        expected = ("UVG" if r["speed_mps"] in uvg_speeds and "retry_of" not in r
                    and "improved_from" not in r else "TOPT at")
        assert r.get("seed", r["status"]).startswith(expected), r
        if r["objective"] == "cot" and expected == "UVG":
            # multi-start: UVG's step and the effort optimum at the same speed
            assert "(effort optimum)" in r["seed"], r["seed"]
        if r["status"] == "ok":
            assert r["fallbacks"] == 0 and r["cot_nmpc"] > 0 and r["cot_topt"] > 0
            assert abs(r["energy_audit_residual"]) <= 0.01  # the energy audit
        if r["seed"].startswith("UVG") and r["status"] == "ok":
            # the optimality self-check, in each family's own objective: the optimum no
            # worse than UVG's own step (within 2 %), which is a feasible candidate of
            # TOPT's problem under the benchmark's floor (0.1 mm; UVG keeps 0.55 mm
            # and more on these a*)
            check = r["solution"]["uvg_check"]
            assert r["cost_uvg"] == check["cost"]
            if r["objective"] == "effort":
                assert r["cost"] <= 1.02 * r["cost_uvg"]
            else:
                assert r["cot_topt"] <= 1.02 * r["cot_uvg_step"]
    assert sum(r["status"] == "ok" for r in results["topt_nmpc"]) >= 2
    # TINY's settings reach TOPT: each start's cap schedule kept
    assert {r["solution"]["settings"]["schedule_search"] for r in results["topt_nmpc"]
            if r["status"] == "ok"} == {False}
    assert results["design"]["name"] == "uvg_biped"
    assert results["scan"]["stable_range_deg"] == pytest.approx([-0.6, -0.5])
    # UVG's clearance at each a*, as measured on its walk
    assert all(0 < r["min_clearance_m"] < 0.002 for r in uvg)
    # ...and above the benchmark's floor, so its step is a feasible TOPT candidate
    assert all(r["min_clearance_m"] > TINY.clearance_m for r in uvg)


# UVG's step is judged on its own clearance: evaluate_step puts its knees on TOPT's rigid
# cap for the grid's constraints, and that flexed knee would dip the swing foot ~16 um
# below the ground 0.16 ms before heelstrike (the sine floor's ratio reads it as -2 cm),
# while the walk itself clears 0.79 mm at -0.6 deg.
@pytest.mark.slow
def test_uvgs_step_is_a_feasible_topt_candidate_under_the_floor(serial):
    _, results = serial
    infeasible = [(r["objective"], r["speed_mps"], r["worst_violation"])
                  for r in results["topt_nmpc"]
                  if r.get("seed", "").startswith("UVG") and r["status"] == "ok"
                  and r["uvg_step_feasible"] is not True]
    assert not infeasible, infeasible


# A known defect, kept visible: TOPT holds its floor at 4 samples per interval, and between
# them the plan's foot dips below it (75 um against 100 um at N = 20).
@pytest.mark.slow
@pytest.mark.xfail(reason="the floor is held at samples; between them the plan's foot "
                   "dips below it", strict=False)
def test_every_topt_plan_clears_the_benchmarks_floor(serial):
    _, results = serial
    plans = [r for r in results["topt_nmpc"] if r["status"] == "ok"]
    assert plans
    for r in plans:
        assert r["min_clearance_topt_m"] >= 0.99 * TINY.clearance_m, r["speed_mps"]


#: One a* (the scan window's single slope) and its UVG speed alone: the Dask comparison's
#: sweep. The tiny sweep twice over, serial and on Dask, was the suite's longest test
#: (255 s of CI's 720 s); the waves' order is the same code either way, Dask only moves
#: where a point runs: its rows are compared where they are a function of the inputs.
#: IPOPT's outcome is not (below), so it gets 50 iterations per attempt: from this step
#: a solve took 24 (J 1.5845) or 436 (J 1.4258) iterations, or ran out of 1000 + 3000 +
#: 3000 in ~200 s, serial and on Dask alike (a run of this test took 422 s); now the
#: TOPT task still runs to a finished row on the worker, in seconds either way. N = 15:
#: on that grid this step's knee does not bounce, so it is one start (at N = 20 each of
#: the three readings of its bounce starts, optim.solve.cap_schedule: about three
#: times as long).
ONE_POINT = replace(TINY, scan_from_deg=-0.6, scan_to_deg=-0.6, speeds=2, topt_passes=(15,),
                    topt_max_iter=50)


@pytest.mark.slow
def test_two_dask_workers_give_the_serial_results(model, frozen_seeds, tmp_path,
                                                  monkeypatch):
    _seeds_from(frozen_seeds, tmp_path / "serial_seeds", monkeypatch)
    expected = run_benchmark(model, ONE_POINT, tmp_path / "serial")
    _seeds_from(frozen_seeds, tmp_path / "dask_seeds", monkeypatch)
    with evaluation_client(workers=2) as client:
        assert client is not None and len(client.scheduler_info()["workers"]) == 2
        got = run_benchmark(model, ONE_POINT, tmp_path / "dask", client)
    assert [r["a_star_deg"] for r in expected["uvg"]] == [-0.6]
    assert len(got["uvg"]) == len(expected["uvg"])
    for a, b in zip(got["uvg"], expected["uvg"], strict=True):
        assert _same_row(a, b, rel=1e-9)  # other processes, the same code and inputs
    # one speed, a row of each TOPT family
    assert [(r["objective"], r["speed_mps"]) for r in got["topt_nmpc"]] == \
        [(r["objective"], r["speed_mps"]) for r in expected["topt_nmpc"]] == \
        [(o, expected["uvg"][0]["seed_speed_mps"]) for o in ("effort", "cot")]
    for a, b in zip(got["topt_nmpc"], expected["topt_nmpc"], strict=True):
        # the same task: its speed, its start (UVG's step) and UVG's step's J in TOPT's
        # problem (a function of the walked step, ~1e-12 apart between processes)
        assert a.get("seed") == b.get("seed") and b["seed"].startswith("UVG")
        assert a["cost_uvg"] == pytest.approx(b["cost_uvg"], rel=1e-9)
        # ...run to a finished row on the worker: a solve, not an exception there
        for row in (a, b):
            assert row["status"] in ("ok", "topt_failed"), row.get("detail")
            assert math.isfinite(row["cost"]) and row["solve_s"] > 0
        # IPOPT's outcome is not compared: it is not a function of the task across
        # processes. From this UVG step (0.3123 m/s, N = 20) with 1e-12 relative noise,
        # 12 solves ended 6 at J 1.42578, 1 at 1.80837 (another optimum) and 5 at
        # Solved_To_Acceptable_Level after the warm restart; the serial solve can succeed
        # where the Dask one stops at the acceptable level. (The same input
        # from JSON in a fresh process and in the sweep's process also differed.)


def _same_row(a: dict, b: dict, rel: float) -> bool:
    a, b = _comparable(a), _comparable(b)
    assert a.keys() == b.keys()
    numbers = [k for k, v in b.items() if isinstance(v, float)]
    assert [a[k] for k in numbers] == pytest.approx([b[k] for k in numbers], rel=rel,
                                                    nan_ok=True)
    assert {k: a[k] for k in a if k not in numbers} == {k: b[k] for k in b if k not in numbers}
    return True


def forbid_point_runs(monkeypatch):
    """Make any UVG or TOPT+NMPC point that runs (rather than being read back from its
    point file) fail the test."""
    def must_not_run(*args):
        raise AssertionError("a finished point ran again")

    monkeypatch.setattr("uvg_ros.benchmark.sweep.uvg_point", must_not_run)
    monkeypatch.setattr("uvg_ros.benchmark.sweep.topt_nmpc_point", must_not_run)


@pytest.mark.slow
def test_resume_reuses_every_finished_point(model, serial, tmp_path, monkeypatch):
    out, expected = serial
    files = sorted((out / "points").iterdir())
    # a point file per row, and one per retry or re-solve a row did not keep
    assert len(files) >= len(expected["uvg"]) + len(expected["topt_nmpc"])
    forbid_point_runs(monkeypatch)
    again = run_benchmark(model, TINY, out, resume=True)
    for method in ("uvg", "topt_nmpc"):
        assert [lean(r) for r in again[method]] == [lean(r) for r in expected[method]]
    # other settings are other points: nothing reused, so the sweep would run
    for other in (replace(TINY, steps=3), replace(TINY, topt_max_iter=601)):
        with pytest.raises(AssertionError, match="ran again"):
            run_benchmark(model, other, out, resume=True)


@pytest.mark.slow
def test_a_failing_point_is_a_row_and_the_sweep_goes_on(model, serial, tmp_path,
                                                        monkeypatch):
    """The serial sweep again with one TOPT point's file removed and its solve made to
    fail: that point becomes a row with the reason; the sweep finishes and reports it."""
    out, expected = serial
    shutil.copytree(out, tmp_path / "out")
    # every point at one UVG speed: its solve from UVG's step, a retry, re-solves
    cached = {p: json.loads(p.read_text())
              for p in (tmp_path / "out" / "points").glob("topt_nmpc_*.json")}
    victim = min((row for row in cached.values() if row["seed"].startswith("UVG")),
                 key=lambda row: row["speed_mps"])
    for path, row in cached.items():
        if row["speed_mps"] == victim["speed_mps"]:
            path.unlink()

    asked = []

    def solve(model, settings, *args, **kw):
        asked.append(settings)
        raise ToptError("IPOPT stopped (test)")

    monkeypatch.setattr(points_mod, "solve_best", solve)
    results = run_benchmark(model, TINY, tmp_path / "out", resume=True)
    # TOPT is asked with the sweep's passes and iteration bound
    assert asked and {(s.passes, s.max_iter) for s in asked} == {((20,), 600)}
    rows = {(r["objective"], r["speed_mps"]): r for r in results["topt_nmpc"]}
    for objective in ("effort", "cot"):  # every point at that speed, of both families
        failed = rows[(objective, victim["speed_mps"])]
        assert failed["status"] == "topt_error" and "IPOPT stopped (test)" in failed["detail"]
    assert [lean(r) for r in results["uvg"]] == [lean(r) for r in expected["uvg"]]
    assert len(rows) == len(expected["topt_nmpc"])
    assert "`topt_error` IPOPT stopped (test)" in markdown(results)


def test_a_point_key_has_the_iteration_bound_unless_it_is_the_one_before_the_setting(
        tmp_path):
    """Points written before ``topt_max_iter`` existed (IPOPT at 3000 iterations, their
    key without it) are found by the default sweep's resume, not by another bound's."""
    def key(settings, drop=False):
        data = settings.to_dict()
        if drop:
            del data["topt_max_iter"]
        text = json.dumps({"design": "d", "settings": data, "version": POINT_VERSION,
                           "kind": "uvg", "point": {"a_star_deg": -0.5}}, sort_keys=True)
        return f"uvg_{hashlib.sha256(text.encode()).hexdigest()[:16]}.json"

    def path(settings):
        return PointStore(tmp_path, "d", settings).path("uvg", {"a_star_deg": -0.5}).name

    assert BenchmarkSettings().topt_max_iter == UNKEYED_TOPT_MAX_ITER
    assert path(BenchmarkSettings()) == key(BenchmarkSettings(), drop=True)
    assert path(TINY) == key(TINY) != key(TINY, drop=True)


def test_a_uvg_point_without_a_gait_says_so(model):
    row = points_mod.uvg_point({"a_star_deg": -5.0, "guess": None}, points_mod.params_data(model),
                               TINY.to_dict())
    assert row["status"] == "no_gait" and row["detail"], row


# ------------------------------------------------------------- command and report
@pytest.mark.slow
def test_the_command_writes_results_figures_and_the_report(serial, tmp_path, capsys,
                                                          monkeypatch):
    """The command with TINY's settings as flags resumes the serial sweep: every point
    is reused (a point run again fails the test), so the flags are those settings."""
    out, _ = serial
    forbid_point_runs(monkeypatch)
    args = ["benchmark", "--params", str(BIPED), "--out", str(out), "--scan-from", "-0.5",
            "--scan-to", "-0.6", "--a-star-step", "0.1", "--speeds", "3", "--steps", "2",
            "--settle-steps", "0", "--passes", "20", "--topt-max-iter", "600", "--speed-margin",
            "1", "--no-schedule-search", "--workers", "1", "--resume", "--json", "--quiet"]
    assert cli.main(args) == 0
    printed = json.loads(capsys.readouterr().out)
    on_disk = json.loads((out / "results.json").read_text())
    assert printed["uvg"] == on_disk["uvg"] and "trace" not in on_disk["uvg"][0]
    csv_lines = (out / "results.csv").read_text().splitlines()
    assert csv_lines[0].startswith("method,objective,status,a_star_deg,speed_mps")
    header = csv_lines[0].split(",")
    assert "min_clearance_m" in header and "min_clearance_topt_m" in header
    assert len(csv_lines) == 1 + len(on_disk["uvg"]) + len(on_disk["topt_nmpc"])
    figures = {p.name for p in (out / "figures").iterdir()}
    assert {"fig8_torso.png", "fig9_torques.png", "fig10_cot.png", "update_cost.png"} <= \
        figures
    assert any((out / "trajectories").iterdir())
    # without -o the report goes beside its input, never over docs/RESULTS.md
    committed = ROOT / "docs" / "RESULTS.md"
    before = committed.stat().st_mtime_ns if committed.exists() else None
    assert cli.main(["report", str(out), "--quiet"]) == 0
    assert (out / "RESULTS.md").is_file()
    assert (committed.stat().st_mtime_ns if committed.exists() else None) == before
    report = tmp_path / "docs" / "RESULTS.md"
    assert cli.main(["report", str(out), "-o", str(report), "--quiet"]) == 0
    text = report.read_text()
    assert (out / "RESULTS.md").read_text() == text
    # no history in the product: the generator writes none
    assert not re.search(r"\b(stop|issue) \d", text, re.IGNORECASE)
    # UVG against each family, open and closed loop, eq. 25 and net work
    for family in ("TOPT(effort)", "TOPT(COT)"):
        for what in ("open loop, eq. 25", "closed loop, eq. 25", "open loop, net work",
                     "closed loop, net work"):
            assert f"| {family}, {what} |" in text
    assert "| UVG walks at | 0.23 .. 0.42 m/s |" in text
    # the command in the report is the one run, the iteration bound with it
    assert ("--passes 20 --objectives effort,cot --clearance 0.0001 --topt-max-iter 600 "
            "--no-schedule-search`") in text
    assert "topt_max_iter 600 (default" in text
    assert "topt_schedule_search False (default True)" in text
    for name in figures:
        if name in text:
            assert (report.parent / "figures" / name).is_file()
    assert "fig10_cot.png" in text


def test_uvg_wins_only_where_its_cot_is_below_the_interpolated_nmpc_cot():
    results = {"uvg": [{"status": "ok", "speed_mps": 0.3, "cot": 0.02},
                       {"status": "ok", "speed_mps": 0.5, "cot": 0.05},
                       {"status": "ok", "speed_mps": 0.9, "cot": 0.01}],
               "topt_nmpc": [{"status": "ok", "speed_mps": 0.2, "cot_nmpc": 0.03},
                             {"status": "ok", "speed_mps": 0.6, "cot_nmpc": 0.03}]}
    # 0.3: 0.02 < 0.03 wins; 0.5: 0.05 loses; 0.9: outside the tracked speeds
    assert uvg_wins(results) == [0.3]


@pytest.mark.parametrize("argv, message", [
    (["--a-star-step", "0"], "--a-star-step must be a positive number of deg"),
    (["--speeds", "1"], "--speeds must be >= 2"),
    (["--passes", "10,x"], "--passes must be integers"),
    (["--workers", "0"], "--workers must be >= 1"),
    (["--topt-max-iter", "0"], "--topt-max-iter must be >= 1"),
    (["--objectives", "effort,speed"], "--objectives must name each of effort, cot"),
    (["--objectives", "cot,cot"], "--objectives must name each of effort, cot"),
    (["--clearance", "-0.001"], "--clearance must be a number of metres >= 0"),
    (["--nmpc-economic", "nan"], "--nmpc-economic must be a weight >= 0"),
])
def test_bad_benchmark_input_is_one_line_and_exit_2(argv, message, tmp_path, capsys):
    code = cli.main(["benchmark", "--params", str(BIPED), "--out", str(tmp_path / "o"),
                     *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0], err


def test_report_of_a_directory_without_results_is_one_line(tmp_path, capsys):
    assert cli.main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a benchmark output" in err[0]


@pytest.mark.slow
def test_the_figures_plot_the_torso_angles_of_the_rows(serial, tmp_path, monkeypatch):
    """Fig. 8's points are the rows' torso means, per method and family, and Fig. 6's
    torso traces lie inside the range their rows report (the trace is the window's last
    gait cycle): on the tiny sweep's own results."""
    from uvg_ros.cli.benchmark import _traces

    _, results = serial
    _check_torso_figures(results, _traces(results), tmp_path, monkeypatch)


def test_the_figures_plot_the_torso_angles_of_rows_on_either_side_of_the_hip(
        tmp_path, monkeypatch):
    """The same on hand-made rows: UVG's torso below the hip, one family's above it,
    the other's below (both postures are TOPT optima), each row's trace inside its
    row's range."""
    def trace(centre):
        t = np.linspace(0, 1, 50)
        return {"t_s": t.tolist(), "femur_deg": t.tolist(), "femur_rate_deg_s": t.tolist(),
                "knee_deg": t.tolist(), "knee_rate_deg_s": t.tolist(),
                "torso_deg": (centre + np.sin(6 * t)).tolist(),
                "torso_rate_deg_s": np.cos(6 * t).tolist(),
                "power_W": {m: t.tolist() for m in
                            ("leg1_hip", "leg1_knee", "leg2_hip", "leg2_knee")}}

    def row(centre, **extra):
        torques = {m: {"mean": 0.1, "min": -1.0, "max": 1.0}
                   for m in ("leg1_hip", "leg1_knee", "leg2_hip", "leg2_knee")}
        return {"status": "ok", "torso_deg": {"mean": centre, "min": centre - 1,
                                              "max": centre + 1},
                "torque_Nm": torques, **extra}

    uvg = [row(-80.0 + k, a_star_deg=-0.5 - 0.1 * k, speed_mps=0.28 + 0.03 * k,
               seed_speed_mps=0.28 + 0.03 * k, cot=0.01, cot_theory=0.01, update_us=5.0)
           for k in range(2)]
    topt = [row(centre + k, objective=o, speed_mps=0.28 + 0.03 * k, cot_topt=0.01,
                cot_nmpc=0.01, update_ms=2.0)
            for o, centre in (("effort", 81.0), ("cot", -78.0)) for k in range(2)]
    results = {"uvg": uvg, "topt_nmpc": topt}
    traces = {"uvg": {f"{r['a_star_deg']:g}": trace(r["torso_deg"]["mean"]) for r in uvg},
              "topt_nmpc": {f"{r['objective']} {r['speed_mps']:.4f}":
                            trace(r["torso_deg"]["mean"]) for r in topt}}
    _check_torso_figures(results, traces, tmp_path, monkeypatch)


def _check_torso_figures(results, traces, tmp_path, monkeypatch):
    from uvg_ros.report import benchmark_figures as figs

    drawn = {}

    def keep(fig, path):
        drawn[Path(path).name] = fig
        return str(path)

    monkeypatch.setattr(figs, "save_figure", keep)
    figs.write_figures(results, traces, tmp_path)
    labels = {"UVG": ("uvg", None)}
    labels.update({f"{figs.FAMILIES[o][0]}+NMPC": ("topt_nmpc", o) for o in figs.FAMILIES})
    plotted = {c.get_label(): list(c.lines[0].get_ydata())
               for c in drawn["fig8_torso.png"].axes[0].containers}
    assert set(plotted) == {"UVG", *(f"{figs.FAMILIES[o][0]}+NMPC"
                                     for o in figs.families(results))}
    for label, means in plotted.items():
        rows = figs.ok_rows(results, *labels[label])
        assert means == [r["torso_deg"]["mean"] for r in rows]
    torso_panel = drawn["fig6_phase_planes.png"].axes[2]
    u, n = figs.common_speed(results, objective="effort")
    rows = {"UVG": u}
    for o in figs.families(results):
        rows[f"{figs.FAMILIES[o][0]}+NMPC"] = next(
            r for r in figs.ok_rows(results, "topt_nmpc", o)
            if r["speed_mps"] == n["speed_mps"])
    assert len(torso_panel.lines) == len(rows)
    for line in torso_panel.lines:
        row = rows[line.get_label()]
        angles = np.asarray(line.get_xdata())
        assert row["torso_deg"]["min"] - 1e-9 <= angles.min()
        assert angles.max() <= row["torso_deg"]["max"] + 1e-9


def test_the_benchmark_scans_a_window_either_way_as_the_passive_command(model):
    """The benchmark's scan of -0.7 .. -0.5 deg (steeper end first) tries the slopes
    ``uvg-ros passive --scan --from -0.7 --to -0.5`` tries and finds its stable range:
    every one of them stable on config/biped.yaml (the range is -3.38 .. -0.362)."""
    from argparse import Namespace

    from uvg_ros.benchmark.sweep import stable_passive_range
    from uvg_ros.cli.passive import _scan_slopes_deg

    for lo, hi in ((-0.7, -0.5), (-0.5, -0.7)):
        settings = BenchmarkSettings(scan_from_deg=lo, scan_to_deg=hi)
        assert settings.scan_slopes_deg() == pytest.approx(_scan_slopes_deg(
            Namespace(slope_from=lo, slope_to=hi, slope_step=settings.scan_step_deg)))
        assert len(settings.scan_slopes_deg()) == 5
        found, stable = stable_passive_range(model, settings)
        assert sorted(stable) == pytest.approx([-0.7, -0.5])
        assert sum(p.gait is not None and p.gait.stable for p in found.points) == 5


def test_the_tracking_nmpc_stands_in_only_where_the_economic_one_does_not_walk_cleanly():
    economic = {"nmpc_economic_weight": 3.0, "status": "ok", "fallbacks": 0, "cot_nmpc": 0.01}
    tracking = {"nmpc_economic_weight": 0.0, "status": "ok", "fallbacks": 0, "cot_nmpc": 0.02}
    # both clean: the sweep's own variant, even where the other walks cheaper
    assert points_mod.stand_in(tracking, economic) == (tracking, economic)
    assert points_mod.stand_in(economic, tracking) == (economic, tracking)
    for broken in ({"status": "fall"}, {"fallbacks": 2}, {"status": "off_speed"}):
        bad = {**economic, **broken}
        assert points_mod.stand_in(bad, tracking) == (tracking, bad)
        # neither clean: the sweep's own variant, its failure reported
        assert points_mod.stand_in(bad, {**tracking, **broken}) == (bad, {**tracking, **broken})
