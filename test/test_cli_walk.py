"""`uvg-ros walk`, `torso` and `topt` on a virtual slope a* they cannot use, and every
command on a biped file with a NaN, a decreasing range or a bad fit order: one exact
line on stderr, the exit code, never a traceback.

a* >= 0 is an error (no passive gait exists on a level or uphill slope, so UVG has
nothing to replicate); an a* whose passive gait is unstable is a warning and the command
goes on. The unstable case uses a compass gait with a torso: its passive reference is
the literature's compass gait (max |eigenvalue| 0.903 at -4.3 deg, 1.107 at -4.5 deg),
whose gait is found in seconds, where the kneed design needs minutes.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest
import yaml
from physics_support import BIPED_YAML, COMPASS_YAML

from uvg_ros.cli.main import main

UVG_COMMANDS = [["walk", "--steps", "1"], ["torso"]]


def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _subprocess(*argv):
    return subprocess.run([sys.executable, "-m", "uvg_ros.cli", *map(str, argv)],
                          capture_output=True, text=True, timeout=300,
                          stdin=subprocess.DEVNULL)


@pytest.fixture
def compass_with_torso(tmp_path):
    """The compass gait with half its hip mass moved into a torso: its passive reference
    (torso mass back at the hip) is the literature's compass gait."""
    data = yaml.safe_load(COMPASS_YAML.read_text())
    data["hip_mass"] = 5.0
    # m g r = 14.7 N m balances the hip motors' u_c (about 11 N m at -4.5 deg)
    data["torso"] = {"mass": 5.0, "com": 0.3, "inertia": 0.5, "length": 0.6}
    path = tmp_path / "compass_torso.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


# ----------------------------------------------------------------------- a* >= 0
@pytest.mark.parametrize("command", UVG_COMMANDS, ids=lambda c: c[0])
@pytest.mark.parametrize("a_star", ["0", "0.5"])
def test_a_level_or_uphill_virtual_slope_is_refused(capsys, command, a_star):
    code, out, err = _run(capsys, command[0], "--params", BIPED_YAML, *command[1:],
                          "--a-star", a_star)
    assert code == 2 and out == ""
    assert err == (f"uvg-ros: error: --a-star must be negative, a downhill virtual slope "
                   f"(got {float(a_star):g} deg): on a level or uphill slope there is no "
                   "passive gait for UVG to replicate\n")


@pytest.mark.parametrize("command", UVG_COMMANDS, ids=lambda c: c[0])
def test_a_virtual_slope_that_is_no_number_is_refused(capsys, command):
    code, out, err = _run(capsys, command[0], "--params", BIPED_YAML, *command[1:],
                          "--a-star", "nan")
    assert (code, out) == (2, "")
    assert err == "uvg-ros: error: --a-star must be a finite number of deg (got nan)\n"


def test_an_uphill_slope_for_the_topt_guess_is_refused(tmp_path):
    done = _subprocess("topt", "--params", BIPED_YAML, "--speed", "0.3", "--guess-a-star",
                       "0.2", "-o", tmp_path / "t.json")
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr == ("uvg-ros: error: --guess-a-star must be negative, a downhill "
                           "virtual slope in deg (got 0.2)\n")
    assert not (tmp_path / "t.json").exists()


def test_the_uphill_error_from_a_subprocess_is_one_line():
    done = _subprocess("walk", "--params", BIPED_YAML, "--a-star", "1")
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr.startswith("uvg-ros: error: --a-star must be negative")
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr


# ------------------------------------------------------- outside the stable range
def _warning(path, a_star_deg, eigenvalue):
    return (f"uvg-ros: warning: a* = {a_star_deg:g} deg is outside this design's stable "
            f"passive range: the passive gait there has max |eigenvalue| {eigenvalue} >= 1, "
            "so the UVG gait that replicates it is unstable too; `uvg-ros passive --params "
            f"{path} --scan` reports the range")


# the walk variant takes twice the torso's time (a step of the simulator on top): slow
@pytest.mark.parametrize("command", [
    pytest.param(UVG_COMMANDS[0], marks=pytest.mark.slow, id="walk"),
    pytest.param(UVG_COMMANDS[1], id="torso")])
def test_an_unstable_passive_gait_is_a_warning_line(capsys, empty_seed_cache,
                                                     compass_with_torso, command):
    code, out, err = _run(capsys, command[0], "--params", compass_with_torso, *command[1:],
                          "--a-star", "-4.5", "--json")
    line = _warning(compass_with_torso, -4.5, "1.107")
    assert err == line + "\n"
    report = json.loads(out)
    assert report["warnings"] == [line.removeprefix("uvg-ros: warning: ")]
    # the command goes on: the torso design, or one step replicating the unstable gait
    assert code == 0
    assert report.get("status", "ok") == "ok"


def test_a_stable_passive_gait_gives_no_warning(capsys, empty_seed_cache, compass_with_torso):
    code, out, err = _run(capsys, "torso", "--params", compass_with_torso, "--a-star", "-3",
                          "--json")
    assert (code, err) == (0, "")
    assert json.loads(out)["warnings"] == []


# ------------------------------------------------------- bad values in biped.yaml
def _biped_with(tmp_path, section, key, literal):
    """config/biped.yaml with ``section.key`` written as the YAML text ``literal``."""
    data = yaml.safe_load(BIPED_YAML.read_text())
    data[section][key] = "LITERAL"
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data).replace("LITERAL", literal))
    return path


BAD_VALUES = [
    ("torso", "mass", ".nan", "torso.mass must be finite (got nan)"),
    ("knee", "range_deg", "[120.0, -15.0]",
     "knee.range_deg must be increasing (got [120.0, -15.0])"),
    ("foot", "fit_order", "0", "foot.fit_order must be an integer from 1 to 6 (got 0)"),
    ("foot", "fit_order", "2.5", "foot.fit_order must be an integer from 1 to 6 (got 2.5)"),
]


@pytest.mark.parametrize("section, key, literal, message", BAD_VALUES,
                         ids=["nan", "decreasing_range", "fit_order_0", "fit_order_2.5"])
@pytest.mark.parametrize("command", [["walk"], ["torso", "--a-star", "-0.6"],
                                     ["passive", "--slope", "-0.6"]], ids=lambda c: c[0])
def test_a_bad_biped_file_is_one_line_naming_the_key(capsys, tmp_path, section, key,
                                                     literal, message, command):
    path = _biped_with(tmp_path, section, key, literal)
    code, out, err = _run(capsys, command[0], "--params", path, *command[1:])
    assert (code, out) == (2, "")
    assert err == f"uvg-ros: error: {path}: {message}\n"


def test_a_bad_biped_file_from_a_subprocess_is_one_line(tmp_path):
    path = _biped_with(tmp_path, "foot", "fit_order", "7")
    done = _subprocess("topt", "--params", path, "--speed", "0.3", "-o", tmp_path / "t.json")
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr == (f"uvg-ros: error: {path}: foot.fit_order must be an integer "
                           "from 1 to 6 (got 7)\n")


# ------------------------------------------------------------ closed-loop eigenvalues
def test_torso_json_reports_the_closed_loop_eigenvalues(capsys, empty_seed_cache,
                                                        compass_with_torso):
    code, out, _ = _run(capsys, "torso", "--params", compass_with_torso, "--a-star", "-3",
                        "--json")
    assert code == 0
    report = json.loads(out)
    moduli = report["closed_loop_eigenvalues_abs"]
    # the active compass's section: femur angles and the torso, with their rates
    assert len(moduli) == 6 and moduli == sorted(moduli, reverse=True)
    assert report["closed_loop_failure"] is None
    # this torso (COM 0.3 m from the hip) couples strongly with the legs: the closed
    # loop is unstable although the passive gait is stable (|eig| 0.58)
    assert moduli[0] > 1.2
    assert report["closed_loop_step_period_s"] > 0


@pytest.mark.slow
def test_the_biped_closed_loop_keeps_the_passive_modes_and_a_torso_pair(capsys):
    """UVG (the paper's law, no torso damping) replicates the passive gait: the closed
    loop's leg modes are the passive gait's (|eig| 0.489 at -0.6 deg), plus the torso's
    weakly damped pair (docs/design.md: 0.9933)."""
    code, out, _ = _run(capsys, "torso", "--params", BIPED_YAML, "--a-star", "-0.6", "--json",
                        "--torso-damping", "0")
    assert code == 0
    report = json.loads(out)
    assert (report["torso_damping"], report["uvg_settings_from"]) == (0.0, "--torso-damping")
    moduli = report["closed_loop_eigenvalues_abs"]
    # the two eigenvalues of the torso pair are conjugates: equal moduli to rounding
    assert moduli[0] == pytest.approx(moduli[1], abs=1e-9)
    # finite differences at eps 1e-6 on maps integrated at rtol 1e-10: 1e-3 has margin
    assert moduli[0] == pytest.approx(0.9933, abs=1e-3)
    assert moduli[2] == pytest.approx(0.4883, abs=1e-3)


@pytest.mark.slow
def test_the_biped_torso_reads_the_damping_of_the_run_file_beside_it(capsys):
    """Without --torso-damping the UVG settings are config/uvg.yaml's (beside
    config/biped.yaml): the torso term puts the whole closed loop inside 0.95."""
    code, out, _ = _run(capsys, "torso", "--params", BIPED_YAML, "--a-star", "-0.6", "--json")
    assert code == 0
    report = json.loads(out)
    assert report["torso_damping"] > 0
    assert report["uvg_settings_from"].endswith("config/uvg.yaml")
    assert report["closed_loop_eigenvalues_abs"][0] <= 0.95


@pytest.mark.parametrize("gain", ["-0.5", "nan"])
def test_a_bad_torso_damping_is_refused(capsys, gain):
    code, _, err = _run(capsys, "torso", "--params", BIPED_YAML, "--a-star", "-0.6",
                        "--torso-damping", gain)
    assert code != 0
    assert "--torso-damping must be a finite number >= 0" in err
    assert len(err.strip().splitlines()) == 1


# ------------------------------------------------------------- swing-foot clearance
def test_a_uvg_walk_reports_the_clearance_of_its_measured_steps(capsys):
    """``min_clearance_m`` is metrics.clearance's figure over the steps the walk's other
    figures measure (after the 5 settling steps), and UVG's foot at a* = -0.6 deg passes
    within 2 mm of the floor at mid-swing (0.8 mm measured; the passive gait's 0.87)."""
    from uvg_ros.gait.passive import passive_model
    from uvg_ros.gait.walk import report, uvg_setup, verified_passive_gait, walk
    from uvg_ros.metrics.clearance import trajectory_clearances
    from uvg_ros.model import params as params_mod
    from uvg_ros.model.equations import BipedModel

    code, out, _ = _run(capsys, "walk", "--params", BIPED_YAML, "--a-star", "-0.6",
                        "--steps", "8", "--json", "--quiet")
    assert code == 0
    assert 0 < json.loads(out)["min_clearance_m"] < 0.002
    params = params_mod.load(BIPED_YAML)
    active = BipedModel(params)
    setup = uvg_setup(active, verified_passive_gait(passive_model(params),
                                                    math.radians(-0.6)))
    traj = walk(active, setup.controller(), setup.initial, 8)
    per_step = trajectory_clearances(active, traj)
    assert len(per_step) == 8
    # the walk's first steps, from the passive start, clear differently
    assert min(per_step[:5]) != pytest.approx(min(per_step[5:]), rel=1e-3)
    assert report(active, traj).min_clearance_m == pytest.approx(min(per_step[5:]),
                                                                 rel=1e-9)


def test_an_nmpc_walk_reports_the_clearance_its_reference_keeps(capsys):
    """config/topt_v0.30.json was solved under a 1 cm floor; NMPC tracks it to a few
    tenths of a degree, so its foot clears well above UVG's millimetre (9.9 mm
    measured); the NMPC's own clearance rows act above 5 mm of reference height."""
    code, out, _ = _run(capsys, "walk", "--params", BIPED_YAML, "--controller", "nmpc",
                        "--trajectory", BIPED_YAML.parent / "topt_v0.30.json",
                        "--steps", "2", "--json", "--quiet")
    assert code == 0
    assert 0.008 < json.loads(out)["min_clearance_m"] < 0.012


# ------------------------------------------------------------------- output paths
@pytest.mark.parametrize("argv, line", [
    (["walk", "--steps", "1", "--plot", "/proc/x"],
     "--plot /proc/x: cannot write there (/proc): No such file or directory"),
    (["torso", "--a-star", "-0.6", "--plot", "/proc/x/t.png"],
     "--plot /proc/x/t.png: cannot write there (/proc): No such file or directory"),
], ids=["walk", "torso"])
def test_a_plot_path_that_cannot_be_written_is_refused_before_the_work(capsys, argv, line):
    # the design file does not exist either: the plot path is checked first
    code, out, err = _run(capsys, argv[0], "--params", "/nonexistent/biped.yaml", *argv[1:])
    assert (code, out, err) == (2, "", f"uvg-ros: error: {line}\n")


@pytest.mark.parametrize("json_flag", [["--json"], []], ids=["json", "text"])
def test_a_walk_plot_that_fails_comes_after_the_results(capsys, tmp_path, json_flag):
    plots = tmp_path / "plots"
    (plots / "phase_portraits.png").mkdir(parents=True)  # the first figure cannot go there
    code, out, err = _run(capsys, "walk", "--params", BIPED_YAML, "--steps", "2",
                          "--plot", plots, *json_flag)
    assert code == 2
    assert err == (f"uvg-ros: error: --plot {plots}: cannot write phase_portraits.png "
                   "(Is a directory)\n")
    if json_flag:
        summary = json.loads(out)
        assert summary["steps_completed"] == 2 and summary["plots"] == [
            str(plots / f"{name}.png")
            for name in ("phase_portraits", "femoral_torques", "torso_equilibrium")]
    else:
        assert out.startswith("uvg walk on level ground: ok after 2 steps\n")
        assert "wrote" not in out


def test_a_torso_plot_that_fails_comes_after_the_results(capsys, tmp_path):
    plot = tmp_path / "t.png"
    plot.mkdir()
    code, out, err = _run(capsys, "torso", "--params", BIPED_YAML, "--a-star", "-0.6",
                          "--plot", plot, "--json")
    assert code == 2
    assert err == f"uvg-ros: error: --plot {plot}: is a directory\n"
    assert out == ""  # a directory is refused before the work, as /proc is


@pytest.mark.parametrize("command", [["walk", "--steps", "1"], ["torso", "--a-star", "-0.6"],
                                     ["passive", "--slope", "-0.6"]], ids=lambda c: c[0])
def test_a_ros_parameter_file_given_for_the_design_is_named_as_such(capsys, command):
    run_file = BIPED_YAML.parent / "uvg.yaml"
    code, out, err = _run(capsys, command[0], "--params", run_file, *command[1:])
    assert (code, out) == (2, "")
    assert err == (f"uvg-ros: error: {run_file}: a ROS 2 parameter file (for `uvg-ros run "
                   "--params`), not a biped design file (its biped_file: biped.yaml)\n")
