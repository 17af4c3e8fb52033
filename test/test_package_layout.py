"""The repository builds as colcon builds it, so `ros2 run uvg_ros <node>` would find it.

The install step is the one colcon-core's Python build task runs for an ament_python
package (non-symlink install), into a temporary prefix: executables must land in
<prefix>/lib/uvg_ros/ (setup.cfg), package.xml and the config files in
<prefix>/share/uvg_ros/, and the ament index marker in
<prefix>/share/ament_index/resource_index/packages/, the launch file in
<prefix>/share/uvg_ros/launch/ (where `ros2 launch uvg_ros uvg.launch.py` looks) and the
Foxglove layout in <prefix>/share/uvg_ros/config/foxglove/. Nothing is run.
"""

from __future__ import annotations

import configparser
import filecmp
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "uvg_ros"
NODES = {"biped_sim", "uvg_controller", "nmpc_controller", "cot_monitor", "recorder"}


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory):
    """Run colcon's `setup.py ... install` into a temporary prefix; return that prefix."""
    root = tmp_path_factory.mktemp("colcon")
    build, install = root / "build" / PACKAGE, root / "install" / PACKAGE
    python_lib = Path(sysconfig.get_path("purelib", vars={"base": str(install)}))
    python_lib.mkdir(parents=True)  # colcon creates it and puts it on PYTHONPATH
    build.mkdir(parents=True)
    cmd = [
        sys.executable, "setup.py",
        "egg_info", "--egg-base", os.path.relpath(build, REPO),
        "build", "--build-base", str(build / "build"),
        "install", "--prefix", str(install), "--record", str(build / "install.log"),
        "--single-version-externally-managed",
    ]
    env = dict(os.environ, PYTHONPATH=str(python_lib))
    before = {p.name for p in REPO.iterdir()}
    result = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True,
                            timeout=300, stdin=subprocess.DEVNULL)
    assert result.returncode == 0, result.stdout + result.stderr
    assert {p.name for p in REPO.iterdir()} == before, "the build wrote into the source tree"
    return install, python_lib


def console_scripts(python_lib: Path) -> set[str]:
    (egg_info,) = python_lib.glob(f"{PACKAGE}-*.egg-info")
    entry_points = configparser.ConfigParser()
    entry_points.read(egg_info / "entry_points.txt")
    return set(entry_points["console_scripts"])


def test_every_executable_lands_where_ros2_run_looks(colcon_install):
    install, python_lib = colcon_install
    scripts = console_scripts(python_lib)
    assert NODES | {"uvg-ros"} <= scripts
    for name in scripts:
        exe = install / "lib" / PACKAGE / name
        assert exe.is_file() and os.access(exe, os.X_OK), exe
    assert not (install / "bin").exists(), "colcon puts executables in lib/<package>, not bin"


def test_package_xml_config_and_ament_marker_land_in_share(colcon_install):
    install, _ = colcon_install
    share = install / "share" / PACKAGE
    assert filecmp.cmp(share / "package.xml", REPO / "package.xml", shallow=False)
    assert (install / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()
    for config in (REPO / "config").glob("*.yaml"):
        assert filecmp.cmp(share / "config" / config.name, config, shallow=False), config.name


def test_launch_file_and_foxglove_layout_land_in_share(colcon_install):
    install, _ = colcon_install
    share = install / "share" / PACKAGE
    installed = {p.relative_to(share) for p in share.rglob("*") if p.is_file()}
    wanted = [Path("launch", "uvg.launch.py"), Path("config", "foxglove", "uvg_live.json")]
    for path in wanted:
        assert path in installed, sorted(map(str, installed))
        assert filecmp.cmp(share / path, REPO / path, shallow=False), path


def test_every_module_of_the_package_is_installed(colcon_install):
    _, python_lib = colcon_install
    modules = sorted(p.relative_to(REPO) for p in (REPO / PACKAGE).rglob("*.py"))
    assert Path(PACKAGE, "ros", "nodes", "biped_sim.py") in modules  # subpackages included
    for module in modules:
        assert (python_lib / module).is_file(), module


def test_manifests_are_valid_format_3_ament_packages():
    pkg = parse_package(str(REPO))
    assert (pkg.name, pkg.package_format, pkg.get_build_type()) == (PACKAGE, 3, "ament_python")
    assert "uvg_ros_msgs" in {d.name for d in pkg.exec_depends}

    msgs = parse_package(str(REPO / "msg_defs"))
    assert (msgs.name, msgs.package_format, msgs.get_build_type()) == (
        "uvg_ros_msgs", 3, "ament_cmake")
    assert "rosidl_interface_packages" in {g.name for g in msgs.member_of_groups}
