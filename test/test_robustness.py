"""Robustness trials (``uvg_ros.robustness``, ``uvg-ros robustness``): a disturbance
of nothing is the nominal walk bit for bit, a large push ends it the physical way, the
grid resumes from its log, and the table reads survival the right way round."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import design_support
import numpy as np
import pytest

from uvg_ros.control.uvg import UvgSettings
from uvg_ros.robustness import sweep
from uvg_ros.robustness.families import Disturbance, disturbance
from uvg_ros.robustness.trial import Context, TrialSpec, _walk, run_trial

design = design_support.design
SPEED = 0.30


@pytest.fixture(scope="module")
def context(design):
    return Context(design, UvgSettings(torso_damping=1.0))


@pytest.fixture(scope="module")
def nominal(context):
    return _walk(TrialSpec("uvg", SPEED, "push_forward", 0.0, 0), context, Disturbance())[0]


def test_nothing_disturbed_is_the_nominal_walk_bit_for_bit(context, nominal):
    for name in ("push_forward", "torque_limit", "terrain"):
        dist = disturbance(name, 0.0, 3)
        traj = _walk(TrialSpec("uvg", SPEED, name, 0.0, 3), context, dist)[0]
        np.testing.assert_array_equal(traj.q, nominal.q)
    # a believed design equal to the true one (model error of 1.0) is the nominal run
    ones = Disturbance(model_factors=(("mass", 1.0), ("tibia.length", 1.0)))
    traj = _walk(TrialSpec("uvg", SPEED, "model_error", 0.0, 0), context, ones)[0]
    np.testing.assert_array_equal(traj.q, nominal.q)


def test_small_push_survived_large_push_ends_the_walk(context):
    small = run_trial(TrialSpec("uvg", SPEED, "push_forward", 0.5, 0), context)
    assert small.survived and small.failure == "" and small.steps == 24
    assert small.recover_steps is not None and math.isfinite(small.cot)
    large = run_trial(TrialSpec("uvg", SPEED, "push_forward", 4.0, 0), context)
    assert not large.survived and large.failure in ("scuff", "no_liftoff"), large
    assert large.recover_steps is None and math.isnan(large.cot)


def test_the_grid_resumes_from_its_log(context, tmp_path):
    grid = sweep.Grid(("uvg",), (SPEED,), ("motor_lag",), trials=1, quick=True)
    first = sweep.run(grid, context, tmp_path)
    log = (tmp_path / "trials.jsonl").read_text().splitlines()
    assert len(log) == len(first) == 1
    again = sweep.run(grid, context, tmp_path, resume=True)
    assert again == first
    assert (tmp_path / "trials.jsonl").read_text().splitlines() == log  # nothing re-run
    # another context (torso damping) does not take the old rows
    other = Context(context.params, UvgSettings(torso_damping=0.5))
    sweep.run(grid, other, tmp_path, resume=True)
    assert len((tmp_path / "trials.jsonl").read_text().splitlines()) == 2


def row(family, magnitude, survival):
    return {"controller": "uvg", "speed": SPEED, "family": family, "unit": "",
            "magnitude": magnitude, "survival": survival}


def test_the_95_table_counts_from_the_easiest_magnitude():
    table = [row("push_forward", 2.0, 0.9), row("push_forward", 0.5, 1.0),
             row("push_forward", 1.0, 0.95), row("push_forward", 4.0, 1.0),
             row("torque_limit", 0.2, 0.0), row("torque_limit", 0.8, 1.0),
             row("torque_limit", 0.4, 1.0)]
    best = {r["family"]: r["survived_95"] for r in sweep.bar_table(table)}
    # a survived 4 N s beyond a failed 2 N s does not count: the bar is for every
    # magnitude up to it; a torque limit is harder the smaller it is
    assert best == {"push_forward": 1.0, "torque_limit": 0.4}


def test_quick_command_gives_rows(tmp_path):
    out = tmp_path / "rob"
    done = subprocess.run(
        [sys.executable, "-m", "uvg_ros.cli", "robustness", "--params",
         str(design_support.DESIGN), "--out", str(out), "--quick", "--controllers", "uvg",
         "--families", "push_forward,motor_lag", "--workers", "1", "--json", "--quiet"],
        capture_output=True, text=True, timeout=600, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    rows = {(r["family"], r["magnitude"]): r for r in result["rows"]}
    assert set(rows) == {("push_forward", 1.0), ("push_forward", 4.0), ("motor_lag", 5.0)}
    for r in rows.values():
        assert {"survival", "trials", "recover_steps", "cot", "controller"} <= set(r)
    assert rows[("push_forward", 1.0)]["trials"] == 2 and rows[("motor_lag", 5.0)]["trials"] == 1
    assert json.loads((out / "robustness.json").read_text())["rows"] == result["rows"]


@pytest.mark.parametrize("extra, named", [
    (["--trials", "0"], "--trials"), (["--families", "earthquake"], "earthquake"),
    (["--controllers", "nmpc_cot"], "needs a --plan cot"),
    (["--plan", "cot:0.3:nowhere.json"], "nowhere.json"),
])
def test_bad_arguments_are_one_line(tmp_path, extra, named):
    done = subprocess.run(
        [sys.executable, "-m", "uvg_ros.cli", "robustness", "--params",
         str(design_support.DESIGN), "--out", str(tmp_path / "r"), *extra],
        capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert done.returncode == 2
    assert named in done.stderr and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_report_figures_draw_the_rows(tmp_path):
    from uvg_ros.report.robustness_report import survival_lines, write_report

    rows = [dict(row("push_forward", m, s), unit="N s", trials=2, recover_steps=1.0,
                 cot=0.0106, failures={}) for m, s in ((2.0, 0.5), (1.0, 1.0))]
    rows.append(dict(row("push_forward", 1.0, 0.0), controller="nmpc_effort", unit="N s",
                     trials=2, recover_steps=None, cot=None, failures={"scuff": 2}))
    lines = survival_lines(rows, SPEED)
    assert lines == {"push_forward": {"uvg": ([1.0, 2.0], [1.0, 0.5]),
                                      "nmpc_effort": ([1.0], [0.0])}}
    result = {"rows": rows, "survived_95": sweep.bar_table(rows), "plans": [],
              "grid": {"controllers": ["uvg", "nmpc_effort"], "speeds": [SPEED],
                       "trials": 2, "quick": True}, "wall_s": 1.0}
    written = write_report(result, tmp_path / "R.md", tmp_path / "figures")
    text = (tmp_path / "R.md").read_text()
    assert "| uvg | 0.3 | push_forward | 1 N s | 1, 2 |" in text
    assert "| nmpc_effort | 0.3 | push_forward | none | 1 |" in text
    assert "![survival_0.30](figures/survival_0.30.png)" in text
    assert all(p.exists() for p in written)


def test_uvg_trips_on_millimetre_terrain(context):
    # UVG's swing foot passes about a millimetre above the ground: a quarter of that is
    # walked over, patches of +-1 mm end every trial (measured: 4 of 4 seeds at each)
    gentle = run_trial(TrialSpec("uvg", SPEED, "terrain", 0.25, 0), context)
    rough = run_trial(TrialSpec("uvg", SPEED, "terrain", 1.0, 0), context)
    assert gentle.survived, gentle
    assert not rough.survived and rough.failure in ("scuff", "no_liftoff"), rough
