"""The nodes' parameters come from one source: each node's settings dataclass
(``uvg_ros.ros.node_settings``; the controllers add the library's settings), one default
per quantity across the nodes, the library and the parameter files, the documented
tables generated from them, the defaults the code's docstrings state true, and a* checked
as ``uvg-ros walk`` checks it."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import pytest
import yaml

from uvg_ros.control.nmpc import NmpcSettings
from uvg_ros.control.uvg import UvgSettings
from uvg_ros.errors import ParameterError
from uvg_ros.ros import node_params, node_settings, rosenv
from uvg_ros.ros.node_params import NODES, check_run_file
from uvg_ros.settings import described

REPO = Path(__file__).resolve().parents[1]
UVG, NMPC = REPO / "config" / "uvg.yaml", REPO / "config" / "nmpc.yaml"
SETTINGS = {"biped_sim": (node_settings.BipedSimSettings,),
            "uvg_controller": (node_settings.UvgNodeSettings, UvgSettings),
            "nmpc_controller": (node_settings.NmpcNodeSettings, NmpcSettings),
            "cot_monitor": (node_settings.CotMonitorSettings,),
            "recorder": (node_settings.RecorderSettings,),
            "state_estimator": (node_settings.StateEstimatorSettings,),
            "mode_manager": (node_settings.ModeManagerSettings, UvgSettings),
            "walk_commander": (node_settings.WalkCommanderSettings,)}


@pytest.mark.parametrize("node", sorted(NODES))
def test_each_nodes_table_is_its_settings_fields(node):
    table = {p.name: p for p in NODES[node]}
    expected = [f for cls in SETTINGS[node] for f in described(cls)]
    assert list(table) == [f.name for f in expected]
    for f in expected:
        default = list(f.default) if isinstance(f.default, tuple) else f.default
        assert table[f.name].default == default, f.name
        assert table[f.name].range == f.metadata["range"], f.name


def test_one_default_per_quantity():
    """a*: the nodes, the parameter files and the node_settings constant; the motors'
    torque limit: biped_sim's clamp, NMPC's bound and the parameter files."""
    for node, params in NODES.items():
        for p in params:
            if p.name == "a_star_deg":
                assert p.default == node_settings.A_STAR_DEG == -0.6, node
    for path in (UVG, NMPC):
        data = yaml.safe_load(path.read_text())
        assert data["/**"]["ros__parameters"]["a_star_deg"] == node_settings.A_STAR_DEG
        limits = data["biped_sim"]["ros__parameters"]["torque_limits"]
        assert limits == [NmpcSettings().torque_limit] * 4, path
    sim = {p.name: p.default for p in NODES["biped_sim"]}
    assert sim["torque_limits"] == [node_settings.TORQUE_LIMIT_NM] * 4 == [50.0] * 4


def test_the_documented_tables_are_the_tables():
    doc = (REPO / "docs" / "ros_graph.md").read_text()
    begin, end = doc.index(node_params.DOC_BEGIN), doc.index(node_params.DOC_END)
    assert doc[begin:end + len(node_params.DOC_END)] == node_params.markdown(), \
        "docs/ros_graph.md: regenerate with python -m uvg_ros.ros.node_params"


def stated_defaults(text: str, name: str, quote: str = "``") -> list[str]:
    """The numbers ``text`` states as the default of ``name``: the name in ``quote``s
    followed, within the same sentence, by 'default ' or 'defaults to ' and a value."""
    found = []
    start = text.find(f"{quote}{name}{quote}")
    while start >= 0:
        sentence = text[start:start + 160].split(". ")[0]
        for word in ("defaults to ", "default "):
            at = sentence.find(word)
            if at >= 0:
                value = sentence[at + len(word):].split()[0].strip(",;:)")
                if value.lstrip("-").replace(".", "", 1).isdigit():  # a number
                    found.append(value)
                break
        start = text.find(f"{quote}{name}{quote}", start + 1)
    return found


def test_the_defaults_the_code_and_the_design_document_state_are_the_defaults():
    sources = {p: (p.read_text(), "``") for p in (REPO / "uvg_ros" / "ros").rglob("*.py")}
    doc = REPO / "docs" / "ros_graph.md"
    text = doc.read_text()
    generated = text[text.index(node_params.DOC_BEGIN):text.index(node_params.DOC_END)]
    sources[doc] = (text.replace(generated, ""), "`")
    checked = 0
    for params in NODES.values():
        for p in params:
            if not isinstance(p.default, (int, float)) or isinstance(p.default, bool):
                continue
            for path, (text, quote) in sources.items():
                for value in stated_defaults(text, p.name, quote):
                    assert float(value) == p.default, (path, p.name, value)
                    checked += 1
    assert checked >= 2  # the check read something (views_period, in code and document)


def test_stated_defaults_reads_a_wrong_one():
    text = "views come every ``views_period`` s (default 0.01 s, 100 Hz). Other text."
    assert stated_defaults(text, "views_period") == ["0.01"]
    assert stated_defaults(text, "state_batch") == []


def write_file(tmp_path: Path, a_star: float) -> Path:
    data = yaml.safe_load(UVG.read_text())
    data["/**"]["ros__parameters"]["a_star_deg"] = a_star
    path = tmp_path / "a_star.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(("a_star", "words"), [
    (5.0, "parameter 'a_star_deg' must be in [-10, 0] (got 5)"),
    (0.0, "parameter 'a_star_deg' must be negative, a downhill virtual slope (got 0 deg)")])
def test_uvg_ros_run_refuses_an_a_star_that_is_not_downhill(tmp_path, a_star, words):
    with pytest.raises(ParameterError) as err:
        check_run_file(write_file(tmp_path, a_star))
    assert words in str(err.value) and "\n" not in str(err.value)
    assert check_run_file(write_file(tmp_path, -0.6)).values["biped_sim"]["a_star_deg"] == -0.6


@pytest.mark.parametrize(("a_star", "words"), [
    ("5.0", "biped_sim: parameter 'a_star_deg' must be in [-10, 0] (got 5)"),
    ("0.0", "biped_sim: parameter 'a_star_deg' must be negative, a downhill virtual slope")])
def test_biped_sim_refuses_an_a_star_that_is_not_downhill(domain_id, a_star, words):
    env = rosenv.ros_environment(domain_id=domain_id)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    done = subprocess.run([sys.executable, "-m", "uvg_ros.ros.nodes.biped_sim", "--ros-args",
                           "-p", f"a_star_deg:={a_star}"], env=env, capture_output=True,
                          text=True, timeout=300, stdin=subprocess.DEVNULL)
    assert done.returncode == 1, done.stderr
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    assert lines[-1].startswith(words) and "Traceback" not in done.stderr, done.stderr


def test_every_settings_field_has_a_ros_type():
    for cls in (*node_settings.__dict__.values(),):
        if isinstance(cls, type) and cls.__module__ == node_settings.__name__:
            assert len(node_params.settings_params(cls)) == len(fields(cls)), cls
