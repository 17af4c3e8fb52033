"""`uvg-ros passive`: fixed point and slope scan on the command line, its JSON contract,
and its error handling (one line on stderr, exit codes, no tracebacks)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import pytest
import yaml
from physics_support import COMPASS_YAML, ROOT

from uvg_ros.cli.main import main
from uvg_ros.gait.passive import SEED_FILE_ENV

COMPASS = str(COMPASS_YAML)
REQUIRED = {"found", "slope_deg", "step_length_m", "step_period_s", "speed_mps",
            "eigenvalues_abs", "stable"}


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _one_error_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("uvg-ros: error: "), err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture(scope="module")
def compass_json(tmp_path_factory):
    """(parsed output, path of the output saved as a guess file) of one --json run."""
    directory = tmp_path_factory.mktemp("cli")
    path = directory / "gait.json"
    # a search without a guess: from an empty seed cache of its own, not the machine's
    env = {**_env(), SEED_FILE_ENV: str(directory / "gait_seeds.json")}
    proc = subprocess.run([sys.executable, "-m", "uvg_ros.cli", "passive", "--params", COMPASS,
                           "--slope", "-3", "--json"], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    path.write_text(proc.stdout)
    return json.loads(proc.stdout), path


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    return env


# ------------------------------------------------------------------------------ slope
def test_slope_json_is_one_object_with_the_gait(compass_json):
    data, path = compass_json
    assert len(path.read_text().strip().splitlines()) == 1
    assert REQUIRED <= set(data)
    assert data["found"] is True and data["stable"] is True
    assert data["slope_deg"] == pytest.approx(-3.0)
    # the compass gait of the literature: step 2 sin(0.27) m to 2 % (see test_gait.py)
    assert data["step_length_m"] == pytest.approx(2 * math.sin(0.27), rel=0.02)
    assert data["speed_mps"] == pytest.approx(data["step_length_m"] / data["step_period_s"])
    assert max(data["eigenvalues_abs"]) < 1.0
    assert data["eigenvalues_abs"] == sorted(data["eigenvalues_abs"], reverse=True)


def test_slope_human_summary_from_a_guess(capsys, compass_json):
    data, path = compass_json
    code, out, err = _run(capsys, "passive", "--params", COMPASS, "--slope", "-3",
                          "--guess", str(path))
    assert code == 0 and err == ""
    assert "step length" in out and f"{data['step_length_m']:.4f} m" in out
    assert "stable        yes" in out


def test_slope_json_in_process_from_a_plain_list_guess(capsys, compass_json, tmp_path):
    data, _ = compass_json
    guess = tmp_path / "z.json"
    guess.write_text(json.dumps(data["state"]))
    code, out, _ = _run(capsys, "passive", "--params", COMPASS, "--slope", "-3.0",
                        "--guess", str(guess), "--json")
    assert code == 0
    again = json.loads(out)
    assert again["step_length_m"] == pytest.approx(data["step_length_m"], abs=1e-8)


def test_gait_not_found_json(capsys, compass_json):
    _, path = compass_json
    # uphill: no passive gait; Newton fails from the guess at once
    code, out, _ = _run(capsys, "passive", "--params", COMPASS, "--slope", "3",
                        "--guess", str(path), "--json")
    assert code == 1
    data = json.loads(out)
    assert data["found"] is False and data["reason"]


def test_gait_not_found_without_json_is_an_error(capsys, compass_json):
    _, path = compass_json
    code, out, err = _run(capsys, "passive", "--params", COMPASS, "--slope", "3",
                          "--guess", str(path))
    assert code == 2 and out == ""
    _one_error_line(err)


# ------------------------------------------------------------------------------- scan
def test_scan_json_reports_the_stable_range(capsys, compass_json):
    _, path = compass_json
    code, out, _ = _run(capsys, "passive", "--params", COMPASS, "--scan", "--from", "-3.0",
                        "--to", "-3.3", "--step", "0.3", "--guess", str(path), "--json")
    assert code == 0
    data = json.loads(out)
    assert data["found"] is True
    assert [round(g["slope_deg"], 6) for g in data["gaits"]] == [-3.0, -3.3]
    assert all(g["found"] and g["stable"] for g in data["gaits"])
    assert data["stable_range_deg"] == pytest.approx([-3.3, -3.0])
    # both ends are the window's: the compass gait is stable on the whole of it
    assert [(e["side"], e["kind"]) for e in data["edges"]] == [("lower", "window_end"),
                                                              ("upper", "window_end")]
    # continuation follows one branch: the step grows with the slope
    lengths = [g["step_length_m"] for g in data["gaits"]]
    assert lengths[0] < lengths[1]


def test_scan_json_reports_how_each_end_loses_stability(capsys, compass_json):
    """-4.2 .. -4.6 deg: the compass gait's period doubling (~ -4.39 deg) lies inside;
    the lower end is located to 0.01 deg and named."""
    _, path = compass_json
    code, out, _ = _run(capsys, "passive", "--params", COMPASS, "--scan", "--from", "-4.2",
                        "--to", "-4.6", "--step", "0.2", "--guess", str(path), "--json")
    assert code == 0
    data = json.loads(out)
    lower, upper = data["edges"]
    assert upper["kind"] == "window_end" and upper["stable_slope_deg"] == pytest.approx(-4.2)
    assert lower["kind"] == "period_doubling"
    assert data["stable_range_deg"][0] == pytest.approx(lower["stable_slope_deg"])
    assert 0 < lower["stable_slope_deg"] - lower["lost_slope_deg"] <= data["resolution_deg"]
    assert lower["critical_eigenvalue"]["re"] < -1.0
    # the refinement's gaits are reported with the grid's
    assert len(data["branch"]) > len(data["gaits"])


def test_scan_human_table(capsys, compass_json):
    _, path = compass_json
    code, out, _ = _run(capsys, "passive", "--params", COMPASS, "--scan", "--from", "-3",
                        "--to", "-3", "--guess", str(path))
    assert code == 0
    assert "stable range: -3.000 .. -3.000 deg" in out


# ----------------------------------------------------------------------------- errors
def test_missing_params_file(capsys, tmp_path):
    code, out, err = _run(capsys, "passive", "--params", str(tmp_path / "none.yaml"),
                          "--slope", "-3")
    assert code == 2 and out == ""
    assert "no such parameter file" in _one_error_line(err)


def test_invalid_params_name_the_key(capsys, tmp_path):
    data = yaml.safe_load(COMPASS_YAML.read_text())
    data["femur"]["length"] = -1.0
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    code, _, err = _run(capsys, "passive", "--params", str(path), "--slope", "-3", "--json")
    assert code == 2
    assert "femur.length" in _one_error_line(err)


def test_bad_guess_file(capsys, tmp_path):
    path = tmp_path / "guess.json"
    path.write_text("[1, 2, 3]")
    code, _, err = _run(capsys, "passive", "--params", COMPASS, "--slope", "-3",
                        "--guess", str(path))
    assert code == 2
    assert "8 numbers" in _one_error_line(err)


def test_range_options_need_scan(capsys):
    code, _, err = _run(capsys, "passive", "--params", COMPASS, "--slope", "-3",
                        "--from", "-1")
    assert code == 2
    assert "--scan" in _one_error_line(err)


def test_usage_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["passive", "--params", COMPASS])  # neither --slope nor --scan
    assert exc.value.code == 2
    assert "--slope" in capsys.readouterr().err


def test_exit_codes_from_a_subprocess(tmp_path, compass_json):
    _, guess = compass_json

    def cli(*argv):
        return subprocess.run([sys.executable, "-m", "uvg_ros.cli", *argv],
                              capture_output=True, text=True, env=_env(), timeout=120)

    bad = cli("passive", "--params", str(tmp_path / "none.yaml"), "--slope", "-3")
    assert bad.returncode == 2 and bad.stdout == ""
    _one_error_line(bad.stderr)
    lost = cli("passive", "--params", COMPASS, "--slope", "3", "--guess", str(guess), "--json")
    assert lost.returncode == 1 and json.loads(lost.stdout)["found"] is False
    assert lost.stderr == ""


def test_a_passive_gait_reports_its_swing_foot_clearance(capsys):
    """``min_clearance_m`` of the gait's own step (metrics.clearance, from the slope's
    surface): the kneed design's foot clears less on shallower slopes (0.55 mm at -0.5
    deg, 1.17 mm at -0.7 measured), and the figure is the function's on that step."""
    from uvg_ros.gait.passive import find_passive_gait, passive_model
    from uvg_ros.gait.poincare import passive_step
    from uvg_ros.metrics.clearance import trajectory_clearance
    from uvg_ros.model import params as params_mod

    biped = ROOT / "config" / "biped.yaml"
    found = {}
    for slope in ("-0.5", "-0.7"):
        assert main(["passive", "--params", str(biped), "--slope", slope, "--json"]) == 0
        found[slope] = json.loads(capsys.readouterr().out)["min_clearance_m"]
    assert 0 < found["-0.5"] < found["-0.7"] < 0.002
    gait = find_passive_gait(passive_model(params_mod.load(biped)), math.radians(-0.7))
    assert found["-0.7"] == pytest.approx(
        trajectory_clearance(gait.model, passive_step(gait), 0, 1), rel=1e-6)
