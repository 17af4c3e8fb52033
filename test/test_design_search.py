"""``uvg-ros design`` (``uvg_ros.design``): the space file, candidate designs from
named parameters, the score's order, and a tiny search end to end (compass gait: 2
parameters, one generation of 5 candidates) with its resume and a Dask LocalCluster of
2 workers that gives the serial result."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml
from physics_support import COMPASS_YAML, ROOT

from uvg_ros.cli.main import main
from uvg_ros.design.candidate import FootArc, apply, scaled, scaled_state, vector_of
from uvg_ros.design.evaluation import BAD_PARAMS_SCORE, Objective, goal_misses, score
from uvg_ros.design.space import Evaluation, Goals, load_space
from uvg_ros.errors import UvgError
from uvg_ros.model import params as params_mod

SPACE = ROOT / "test" / "data" / "design_space_compass.yaml"
#: The first (hand-tuned) design, whose foot is a known arc.
BIPED_V1_YAML = ROOT / "config" / "biped_v1.yaml"


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# ---------------------------------------------------------------- candidate designs
def test_the_foot_arc_of_the_biped_rebuilds_its_points():
    """The first design's foot is an arc of radius 0.25 m centred 40 mm ahead of the tibia
    axis (config/biped_v1.yaml): the fitted arc rebuilds its points to the file's 6
    decimals."""
    start = params_mod.load(BIPED_V1_YAML)
    arc = FootArc.of(start)
    assert arc.radius == pytest.approx(0.25, abs=1e-6)
    assert arc.offset == pytest.approx(0.04, abs=1e-6)
    same = apply(start, ["foot.radius", "foot.offset"], [arc.radius, arc.offset])
    np.testing.assert_allclose(same.foot.points, start.foot.points, atol=1e-6)


def test_a_new_radius_and_a_shorter_tibia_move_the_foot_with_it():
    start = params_mod.load(BIPED_V1_YAML)
    new = apply(start, ["foot.radius", "tibia.length"], [0.15, 0.35])
    points = np.array(new.foot.points)
    arc = FootArc.of(start)  # offset 0.04, lowest point at the tibia's end (to 1e-7)
    centre = np.array([arc.offset, -0.35 + arc.drop + 0.15])
    # the points are rounded to 1e-9 m
    np.testing.assert_allclose(np.linalg.norm(points - centre, axis=1), 0.15, atol=1e-8)
    assert points[:, 1].min() > -0.35 - 1e-6
    assert new.tibia.length == 0.35 and new.femur == start.femur
    assert vector_of(new, ["tibia.length", "foot.radius"]) == pytest.approx([0.35, 0.15])


def test_a_value_the_parameter_file_refuses_is_a_parameter_error():
    start = params_mod.load(COMPASS_YAML)
    with pytest.raises(UvgError, match="hip_mass"):
        apply(start, ["hip_mass"], [-1.0])
    result = Objective(params_mod.to_dict(start), ("hip_mass",), Goals(),
                          Evaluation(closed_loop=False)).evaluate([-1.0])
    assert result["failure"].startswith("parameters:")
    assert score(result, Goals()) == BAD_PARAMS_SCORE


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["parameters"].update({"femur.colour": [0, 1]}), "femur.colour is not a number"),
    (lambda d: d["parameters"].update({"hip_mass": [2, 1]}), "low < high"),
    (lambda d: d["goals"].update({"speedy": 1}), "goals.speedy is not a setting"),
    (lambda d: d["evaluation"].update({"closed_loop": True}), "needs a design with a torso"),
    (lambda d: d["search"].update({"popsize": 0}), "search.popsize must be an integer >= 1"),
])
def test_a_bad_space_file_is_one_error_line(capsys, tmp_path, edit, message):
    data = yaml.safe_load(SPACE.read_text())
    edit(data)
    path = tmp_path / "space.yaml"
    path.write_text(yaml.safe_dump(data))
    code, out, err = _run(capsys, "design", "--params", COMPASS_YAML, "--space", path,
                          "-o", tmp_path / "new.yaml", "--workers", "1")
    assert code == 2 and out == ""
    assert err.startswith("uvg-ros: error: ") and message in err and len(err.splitlines()) == 1


def test_the_score_orders_failures_below_every_walking_design():
    goals = Goals(a_star_deg=-0.6, speed_mps=0.3, step_period_s=None,
                     closed_loop_eig_max=None, torque_max_nm=None)
    walking = {"failure": None, "speed_mps": 0.3, "passive_eig_max": 0.5,
               "range_deg": [-0.9, -0.3]}
    slow = {**walking, "speed_mps": 0.24}   # 20 % slow: one tolerance beyond the 10 %
    unstable = {**walking, "range_deg": None, "passive_eig_max": 1.3}
    no_gait = {"failure": "no passive gait at a*: ..."}
    assert score(walking, goals) == pytest.approx(-0.6)
    assert score(slow, goals) == pytest.approx(-0.6 + 1.0)
    assert score(walking, goals) < score(slow, goals) < score(unstable, goals) \
        < score(no_gait, goals)
    # a range that misses a* costs 10 per degree it misses by
    aside = {**walking, "range_deg": [-0.5, -0.2]}
    assert score(aside, goals) == pytest.approx(-0.3 + 10 * 0.1)


# ------------------------------------------------------------------ the tiny search
def _rows(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def _results(path):
    return {row["key"]: {k: v for k, v in row["result"].items() if k != "seconds"}
            for row in _rows(path)}


def _flat(value, prefix=""):
    if isinstance(value, dict):
        return [x for k in sorted(value) for x in _flat(value[k], f"{prefix}.{k}")]
    if isinstance(value, list):
        return [x for i, v in enumerate(value) for x in _flat(v, f"{prefix}[{i}]")]
    return [(prefix, value)]


def _same_results(a, b):
    """The same candidates with the same results: texts equal, numbers to Newton's
    tolerance (fixed points converge to 1e-9; repeated runs differ in the last bits)."""
    assert sorted(a) == sorted(b)
    fa, fb = _flat(a), _flat(b)
    assert [k for k, _ in fa] == [k for k, _ in fb]
    for (key, x), (_, y) in zip(fa, fb, strict=True):
        if isinstance(x, float) or isinstance(y, float):
            assert x == pytest.approx(y, rel=1e-6, abs=1e-8), key
        else:
            assert x == y, key


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """One serial search with its final verification: (JSON output, output path)."""
    directory = tmp_path_factory.mktemp("design")
    output = directory / "new.yaml"
    code = main(["design", "--params", str(COMPASS_YAML), "--space", str(SPACE), "-o",
                 str(output), "--workers", "1", "--json"])
    assert code == 0
    return output


def test_a_tiny_search_writes_a_verified_design(serial, capsys):
    output = serial
    rows = _rows(output.with_suffix(".evals.jsonl"))
    assert len(rows) == 5  # scipy's smallest population, no further generation
    best = params_mod.load(output)  # a valid parameter file
    header = output.read_text().splitlines()[:5]
    assert any("Re-verified from scratch" in line for line in header)
    scores = [score(r["result"], load_space(SPACE, best).goals) for r in rows]
    chosen = min(range(5), key=lambda i: scores[i])
    assert best.hip_mass == pytest.approx(rows[chosen]["x"][0], rel=1e-12)
    assert best.femur.mass == pytest.approx(rows[chosen]["x"][1], rel=1e-12)
    # every candidate walks at -3 deg and is stable from the window's end (-2) to near
    # the compass gait's period doubling (~ -4.4 deg)
    for row in rows:
        lo, hi = row["result"]["range_deg"]
        assert hi == pytest.approx(-2.0) and -5.5 < lo < -3.5


def test_resume_replays_the_cache_and_evaluates_only_what_is_missing(serial, capsys):
    output = serial
    cache = output.with_suffix(".evals.jsonl")
    before = _results(cache)
    first = params_mod.load(output)
    code, out, _ = _run(capsys, "design", "--params", COMPASS_YAML, "--space", SPACE, "-o",
                        output, "--workers", "1", "--resume", "--no-verify", "--json")
    report = json.loads(out)
    assert code == 0 and report["evaluations"] == 0 and report["replayed_from_cache"] == 5
    # a search killed after two candidates: the resumed one evaluates the other three
    cache.write_text("".join(line + "\n" for line in cache.read_text().splitlines()[:2]))
    code, out, _ = _run(capsys, "design", "--params", COMPASS_YAML, "--space", SPACE, "-o",
                        output, "--workers", "1", "--resume", "--no-verify", "--json")
    report = json.loads(out)
    assert report["evaluations"] == 3 and report["replayed_from_cache"] == 2
    _same_results(_results(cache), before)
    assert params_mod.load(output) == first


def test_a_dask_local_cluster_of_two_workers_gives_the_serial_result(serial, tmp_path,
                                                                     capsys):
    output = tmp_path / "dask.yaml"
    code, out, _ = _run(capsys, "design", "--params", COMPASS_YAML, "--space", SPACE, "-o",
                        output, "--workers", "2", "--no-verify", "--json")
    assert code == 0 and json.loads(out)["evaluations"] == 5
    # the same candidates (same keys) with the same results, and the same best design
    _same_results(_results(output.with_suffix(".evals.jsonl")),
                  _results(serial.with_suffix(".evals.jsonl")))
    assert params_mod.load(output) == params_mod.load(serial)


@pytest.mark.slow
def test_without_resume_the_cache_starts_again(serial, tmp_path, capsys):
    output = tmp_path / "again.yaml"
    cache = output.with_suffix(".evals.jsonl")
    cache.write_text(serial.with_suffix(".evals.jsonl").read_text())
    space = yaml.safe_load(SPACE.read_text())
    space["parameters"] = {"hip_mass": space["parameters"]["hip_mass"]}
    space["search"]["popsize"] = 5
    path = tmp_path / "space.yaml"
    path.write_text(yaml.safe_dump(space))
    # another space is another context: nothing is replayed even with --resume
    code, out, _ = _run(capsys, "design", "--params", COMPASS_YAML, "--space", path, "-o",
                        output, "--workers", "1", "--resume", "--no-verify", "--json",
                        "--maxiter", "0")
    report = json.loads(out)
    assert code == 0 and report["replayed_from_cache"] == 0 and report["evaluations"] == 5
    assert math.isfinite(report["best_score"])


def test_a_scaled_design_walks_the_same_gait_in_dimensionless_form(empty_seed_cache):
    """Lengths x 0.5 with the masses kept: the same angles and eigenvalues, the period
    and the speed x sqrt(0.5) (dimensional analysis of the passive dynamics)."""
    from physics_support import COMPASS_GUESS, COMPASS_SLOPE

    from uvg_ros.gait.passive import passive_model
    from uvg_ros.gait.poincare import find_gait

    start = params_mod.load(COMPASS_YAML)
    small = scaled(start, 0.5)
    assert small.femur.length == 0.25 and small.femur.mass == start.femur.mass
    a = find_gait(passive_model(start), COMPASS_SLOPE, COMPASS_GUESS)
    b = find_gait(passive_model(small), COMPASS_SLOPE,
                  scaled_state(COMPASS_GUESS, 4, 0.5))
    # two Newton fixed points at 1e-9 of maps integrated at rtol 1e-11
    np.testing.assert_allclose(b.z, scaled_state(a.z, 4, 0.5), atol=1e-7)
    assert b.step_period == pytest.approx(a.step_period * math.sqrt(0.5), rel=1e-7)
    assert b.speed == pytest.approx(a.speed * math.sqrt(0.5), rel=1e-7)
    np.testing.assert_allclose(np.sort(np.abs(b.eigenvalues)),
                               np.sort(np.abs(a.eigenvalues)), atol=1e-5)


def test_a_failed_walk_and_a_star_near_an_end_cost_tolerances():
    goals = Goals(a_star_deg=-0.6, speed_mps=None, step_period_s=None,
                     closed_loop_eig_max=None, torque_max_nm=None, a_star_margin_deg=0.1)
    walking = {"failure": None, "speed_mps": 0.3, "passive_eig_max": 0.5,
               "range_deg": [-1.5, -0.3], "walk_failure": None}
    near = {**walking, "range_deg": [-1.5, -0.55]}   # 0.05 deg short of the margin
    scuffs = {**walking, "walk_failure": "scuff", "walk_steps_completed": 3}
    assert goal_misses(walking, goals) == {"range": 0.0, "margin": 0.0}
    assert goal_misses(near, goals)["margin"] == pytest.approx(1.0)
    assert score(near, goals) == pytest.approx(-0.95 + 1.0)
    assert goal_misses(scuffs, goals)["walk"] == pytest.approx(2.5)
    assert score(scuffs, goals) > score(walking, goals)


def test_a_candidate_can_be_asked_to_walk(empty_seed_cache):
    """``walk_steps``: the UVG walk on level ground from the passive start; the compass
    gait at -3 deg (stable, no torso) walks its 3 steps."""
    start = params_mod.load(COMPASS_YAML)
    goals = Goals(a_star_deg=-3.0, speed_mps=None, step_period_s=None,
                     closed_loop_eig_max=None, torque_max_nm=None)
    evaluation = Evaluation(scan_from_deg=-3.0, scan_to_deg=-3.0, closed_loop=False,
                               walk_steps=3)
    result = Objective(params_mod.to_dict(start), ("hip_mass",), goals,
                          evaluation).evaluate([10.0])
    assert result["walk_failure"] is None and result["walk_steps_completed"] == 3
    assert "walk" not in goal_misses(result, goals)
