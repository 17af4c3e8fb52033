"""``uvg-ros run`` and ``uvg-ros analyze`` refuse what cannot work before anything starts:
an output path that cannot be written (under /proc, where even root cannot create a
directory; under /sys, read-only to root; a regular file where a directory is needed),
a step count or timeout out of range, a biped design file given as the run's parameter
file. Each is one line ``uvg-ros: error: ...``, exit 2, no node started (no log
directory made) and nothing left behind.

The run's cases go through ``cli.main.main`` in this process: ``describe`` raises before
a domain is claimed or rclpy imported, so each costs the parameter file's checks only.
"""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from uvg_ros.cli import main as cli
from uvg_ros.ros.launch import launcher, prestart
from uvg_ros.ros.output_paths import CreatedDirectories

REPO = Path(__file__).resolve().parents[1]
UVG = REPO / "config" / "uvg.yaml"


@pytest.fixture(autouse=True)
def no_run_starts(monkeypatch):
    """A case that got past the checks would claim a domain next: fail it there, before
    any node could start."""
    def past_the_checks(_asked):
        pytest.fail("uvg-ros run got past its checks to claim a domain")
    monkeypatch.setattr(launcher, "claim_domain", past_the_checks)


def refused(capsys, *argv: str) -> str:
    """The one error line of ``uvg-ros ARGV``, which must exit 2 without a traceback."""
    assert cli.main(list(argv)) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("uvg-ros: error: "), err
    return lines[0].removeprefix("uvg-ros: error: ")


def test_a_bag_under_proc_is_refused_before_any_node(capsys):
    line = refused(capsys, "run", "--steps", "1", "--bag", "/proc/x/y.mcap")
    assert line == ("--bag /proc/x/y.mcap: cannot write there (/proc): "
                    "No such file or directory")
    assert not Path("/proc/x.logs").exists()


def test_a_bag_under_a_read_only_directory_is_refused(capsys):
    line = refused(capsys, "run", "--steps", "1", "--bag", "/sys/uvg_ros_bag")
    assert line == "--bag /sys/uvg_ros_bag: cannot write there (/sys): Operation not permitted"


def test_a_bag_inside_a_regular_file_is_refused(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    line = refused(capsys, "run", "--steps", "1", "--bag", str(blocker / "run.mcap"))
    assert line == f"--bag {blocker / 'run.mcap'}: {blocker} is not a directory"


def test_a_regular_file_as_bag_directory_is_refused_and_a_retry_is_too(capsys, tmp_path):
    bag = tmp_path / "run"
    bag.write_text("not a bag")
    for _ in range(2):  # nothing left behind that would change the second answer
        line = refused(capsys, "run", "--steps", "1", "--bag", str(bag))
        assert line.startswith(f"--bag {bag}: is a file, not a bag directory")
        assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_directory_where_the_mcap_file_goes_is_refused(capsys, tmp_path):
    bag = tmp_path / "run.mcap"
    bag.mkdir()
    assert refused(capsys, "run", "--steps", "1", "--bag", str(bag)) == \
        f"--bag {bag}: is a directory"


@pytest.mark.parametrize("steps", ["0", "-3"])
def test_steps_below_one_is_refused_and_names_unbounded(capsys, tmp_path, steps):
    line = refused(capsys, "run", "--steps", steps, "--bag", str(tmp_path / "b.mcap"))
    assert line == (f"--steps must be >= 1 (got {steps}); --unbounded for a run without "
                    "a step limit")
    assert list(tmp_path.iterdir()) == []


def test_a_file_without_a_step_limit_needs_unbounded(capsys, tmp_path):
    params = tmp_path / "forever.yaml"
    params.write_text(UVG.read_text().replace("steps: 10 ", "steps: 0  ")
                      .replace("biped_file: biped.yaml",
                               f"biped_file: {REPO / 'config' / 'biped.yaml'}"))
    assert "steps: 0" in params.read_text()
    line = refused(capsys, "run", "--params", str(params), "--bag", str(tmp_path / "b.mcap"))
    assert line == (f"{params}: biped_sim.steps is 0 (no step limit): give --steps N, or "
                    "--unbounded to walk without one")


def test_unbounded_and_steps_together_are_a_usage_error(capsys):
    with pytest.raises(SystemExit) as stop:
        cli.main(["run", "--steps", "3", "--unbounded"])
    assert stop.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err


def test_help_says_how_to_run_without_a_step_limit(capsys):
    with pytest.raises(SystemExit):
        cli.main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--unbounded no step limit" in text
    assert "N >= 1" in text


@pytest.mark.parametrize("timeout", ["0", "-5", "nan"])
def test_a_timeout_not_above_zero_is_refused(capsys, tmp_path, timeout):
    line = refused(capsys, "run", "--steps", "1", "--timeout", timeout,
                   "--bag", str(tmp_path / "b.mcap"))
    assert line == f"--timeout must be > 0 s (got {float(timeout):g})"


def test_a_biped_design_file_as_the_run_file_is_named_as_such(capsys):
    biped = REPO / "config" / "biped.yaml"
    line = refused(capsys, "run", "--params", str(biped), "--steps", "1")
    assert line == (f"{biped}: a biped design file, not a ROS 2 parameter file (a run's "
                    "file, e.g. config/uvg.yaml, names it as biped_file)")


def test_the_domain_line_says_an_exported_id_is_not_used():
    assert prestart.domain_line(17, None, {"ROS_DOMAIN_ID": "5"}) == (
        "uvg-ros run: DDS domain 17 (a free one; the exported ROS_DOMAIN_ID=5 is not used "
        "unless given as --domain)")
    assert prestart.domain_line(17, None, {}) == "uvg-ros run: DDS domain 17 (a free one)"
    assert prestart.domain_line(5, 5, {"ROS_DOMAIN_ID": "5"}) == \
        "uvg-ros run: DDS domain 5 (--domain)"


def test_a_start_that_fails_leaves_nothing_so_a_retry_can_claim_the_same_logs(tmp_path):
    logs = tmp_path / "deep" / "er" / "run.logs"
    made = CreatedDirectories()
    prestart.claim_logs(logs, made)
    assert (logs / prestart.CLAIM_FILE).is_file()
    prestart.release_logs(logs, made)
    assert list(tmp_path.iterdir()) == []
    prestart.claim_logs(logs, CreatedDirectories())  # the retry
    assert (logs / prestart.CLAIM_FILE).read_text() != ""


def test_release_keeps_a_log_directory_it_did_not_make(tmp_path):
    logs = tmp_path / "run.logs"
    logs.mkdir()
    made = CreatedDirectories()
    prestart.claim_logs(logs, made)
    prestart.release_logs(logs, made)
    assert logs.is_dir() and list(logs.iterdir()) == []


def test_analyze_refuses_a_plot_directory_under_proc_before_reading(capsys, tmp_path):
    # The bag does not exist either: the plot directory is checked first.
    line = refused(capsys, "analyze", str(tmp_path / "none.mcap"), "--plot", "/proc/x")
    assert line == "--plot /proc/x: cannot write there (/proc): No such file or directory"


def test_a_live_port_in_use_is_refused_before_any_node(capsys, tmp_path):
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        line = refused(capsys, "run", "--steps", "1", "--live", str(port),
                       "--bag", str(tmp_path / "b.mcap"))
    assert line == (f"--live {port}: 127.0.0.1:{port} is in use (Address already in use); "
                    "give another port")
    assert list(tmp_path.iterdir()) == []
    assert prestart.port_in_use("127.0.0.1", port) is None  # free again once closed


def test_the_wall_time_split_is_the_phases_between_the_runs_moments():
    from uvg_ros.ros.launch.summary import wall_split

    assert wall_split(10.0, 12.5, 16.5, 17.25, 6.0) == {
        "startup_wall_s": 2.5, "loop_wall_s": 4.0, "teardown_wall_s": 0.75,
        "loop_sim_per_wall": 1.5}
    # a run that never started its loop: all start-up, no loop, no rate
    assert wall_split(10.0, None, 13.0, 13.5, float("nan")) == {
        "startup_wall_s": 3.0, "loop_wall_s": None, "teardown_wall_s": 0.5,
        "loop_sim_per_wall": None}
