"""package.xml and setup.py declare exactly the dependencies that the code imports.

Every top-level import in uvg_ros/ (function-local ones too, found with ast) is either the
standard library, uvg_ros itself, a ROS 2 package (a package.xml under share/ of an ament
prefix; declared in package.xml under its own name), or a third-party Python package from
THIRD_PARTY below (declared in package.xml by rosdep key and in setup.py's install_requires
by PyPI name). ROS interface types that uvg_ros names in strings ("pkg/msg/Type", which
the recorder imports by name) count as imports of their package. Nothing may be declared
that nothing imports. test/ gets the same treatment against package.xml's test_depend, and
msg_defs/ against the field types of its .msg files. Nothing here needs ROS running.
"""

from __future__ import annotations

import ast
import base64
import hashlib
import os
import re
import sys
from importlib import metadata
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package

REPO = Path(__file__).resolve().parents[1]
FIRST_PARTY = {"uvg_ros"}

# Third-party Python modules: import name -> (rosdep key, PyPI distribution). The rosdep
# keys are those of rosdistro's rosdep/python.yaml.
THIRD_PARTY = {
    "casadi": ("casadi-pip", "casadi"),
    # Dask's cluster layer (it requires dask itself); the key is Debian's package name
    # (rosdistro's python.yaml has none).
    "distributed": ("python3-distributed", "distributed"),
    # foxglove-sdk has no rosdep key; package.xml says how to resolve this one.
    "foxglove": ("python3-foxglove-sdk-pip", "foxglove-sdk"),
    "matplotlib": ("python3-matplotlib", "matplotlib"),
    # mcap has no rosdep key of its own; it is a PyPI dependency of mcap-ros2-support.
    "mcap": ("mcap-ros2-support", "mcap"),
    "mcap_ros2": ("mcap-ros2-support", "mcap-ros2-support"),
    "numpy": ("python3-numpy", "numpy"),
    "rich": ("python3-rich", "rich"),
    "scipy": ("python3-scipy", "scipy"),
    "yaml": ("python3-yaml", "pyyaml"),
}
# Imported only by the tests: import name -> rosdep key (package.xml's test_depend).
TEST_ONLY = {
    "catkin_pkg": "python3-catkin-pkg",
    "pytest": "python3-pytest",
    "rosbags": "python3-rosbags-pip",
    "std_msgs": "std_msgs",  # test_bag_writer.py writes real String messages
}
INTERFACE_TYPE = re.compile(r"([a-z][a-z0-9_]*)/(?:msg|srv|action)/[A-Z][A-Za-z0-9]*")


def imports_of(path: Path) -> set[str]:
    """Top-level names of the absolute imports anywhere in one file, and the ROS packages
    of the interface types it names in plain string constants."""
    tree = ast.parse(path.read_text(), filename=str(path))
    in_fstrings = {id(v) for n in ast.walk(tree) if isinstance(n, ast.JoinedStr)
                   for v in n.values}
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.partition(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.partition(".")[0])
        elif (isinstance(node, ast.Constant) and isinstance(node.value, str)
              and id(node) not in in_fstrings and (m := INTERFACE_TYPE.fullmatch(node.value))):
            names.add(m.group(1))
    return names


def imports_under(directory: Path) -> dict[str, set[str]]:
    """Import name -> the files (relative to the repository) that import it, for every
    .py file under `directory`, standard library left out."""
    found: dict[str, set[str]] = {}
    for path in sorted(directory.rglob("*.py")):
        for name in imports_of(path) - set(sys.stdlib_module_names):
            found.setdefault(name, set()).add(str(path.relative_to(REPO)))
    return found


def ament_prefixes() -> list[Path]:
    paths = os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) + [sys.prefix]
    return [Path(p) for p in paths if p]


def is_ros_package(name: str) -> bool:
    return any((prefix / "share" / name / "package.xml").is_file()
               for prefix in ament_prefixes())


def normalize(distribution: str) -> str:
    return re.sub(r"[-_.]+", "-", distribution).lower()


def install_requires() -> set[str]:
    """setup.py's install_requires, as normalized distribution names (versions dropped)."""
    tree = ast.parse((REPO / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "install_requires":
            return {normalize(re.split(r"[\s<>=!~;\[]", r, maxsplit=1)[0])
                    for r in ast.literal_eval(node.value)}
    raise AssertionError("setup.py has no install_requires")


def names(deps) -> set[str]:
    return {d.name for d in deps}


@pytest.fixture(scope="module")
def manifest():
    return parse_package(str(REPO / "package.xml"))


@pytest.fixture(scope="module")
def code_imports():
    found = imports_under(REPO / "uvg_ros")
    assert {"numpy", "rclpy"} <= set(found), "the import scan found too little"
    return {k: v for k, v in found.items() if k not in FIRST_PARTY}


def runtime_declarations(code_imports) -> dict[str, set[str]]:
    """The package.xml run-time dependency each import of uvg_ros/ needs -> the files."""
    unknown = {k: sorted(v) for k, v in code_imports.items()
               if k not in THIRD_PARTY and not is_ros_package(k)}
    assert not unknown, (
        f"imports that are neither a ROS 2 package nor in THIRD_PARTY: {unknown}; add each "
        "to THIRD_PARTY with its rosdep key and PyPI name, and declare it")
    needed: dict[str, set[str]] = {}
    for name, files in code_imports.items():
        key = THIRD_PARTY[name][0] if name in THIRD_PARTY else name
        needed.setdefault(key, set()).update(files)
    return needed


def test_package_xml_declares_every_runtime_import_and_nothing_else(manifest, code_imports):
    needed = runtime_declarations(code_imports)
    declared = names(manifest.exec_depends)  # <exec_depend> and <depend>
    missing = {k: sorted(v) for k, v in needed.items() if k not in declared}
    assert not missing, f"package.xml lacks <exec_depend> for (key: importing files) {missing}"
    assert declared <= set(needed), (
        f"package.xml declares run-time dependencies nothing in uvg_ros/ imports: "
        f"{sorted(declared - set(needed))}")


def test_setup_py_requires_every_third_party_import_and_nothing_else(code_imports):
    needed = {normalize(THIRD_PARTY[k][1]): sorted(v)
              for k, v in code_imports.items() if k in THIRD_PARTY}
    declared = install_requires()
    missing = {k: v for k, v in needed.items() if k not in declared}
    assert not missing, f"setup.py install_requires lacks (PyPI name: importing files) {missing}"
    assert declared <= set(needed), (
        f"setup.py install_requires lists what uvg_ros/ does not import: "
        f"{sorted(declared - set(needed))}")


def test_third_party_table_names_the_installed_distributions():
    """THIRD_PARTY's PyPI names are the distributions that really provide those modules."""
    provided = metadata.packages_distributions()
    for module, (_, distribution) in THIRD_PARTY.items():
        assert normalize(distribution) in {normalize(d) for d in provided.get(module, [])}, (
            f"import {module} is not provided by the distribution {distribution}")


def test_test_depend_covers_what_only_the_tests_import(manifest, code_imports):
    local = {p.stem for p in (REPO / "test").rglob("*.py")}
    found = imports_under(REPO / "test")
    test_only = {k: sorted(v) for k, v in found.items()
                 if k not in FIRST_PARTY | local and k not in code_imports}
    unknown = {k: v for k, v in test_only.items() if k not in TEST_ONLY}
    assert not unknown, f"test imports missing from TEST_ONLY: {unknown}"
    needed = {TEST_ONLY[k] for k in test_only}
    declared = names(manifest.test_depends)
    assert needed <= declared, f"package.xml lacks <test_depend> {sorted(needed - declared)}"
    assert declared <= needed, f"unused <test_depend> {sorted(declared - needed)}"


def test_build_tool_is_declared(manifest):
    """setup.py is a setuptools script: the one build-time dependency of an ament_python
    package."""
    assert "setuptools" in imports_of(REPO / "setup.py")
    assert names(manifest.buildtool_depends) == {"python3-setuptools"}
    assert not manifest.build_depends and not manifest.build_export_depends


def test_interface_package_declares_the_rosidl_dependencies():
    msgs = parse_package(str(REPO / "msg_defs"))
    used = set()
    for msg in (REPO / "msg_defs" / "msg").glob("*.msg"):
        for line in msg.read_text().splitlines():
            field_type = line.partition("#")[0].split()[:1]
            if field_type and "/" in field_type[0]:
                used.add(field_type[0].split("/")[0])
    # std_msgs/Header; builtin_interfaces/Time (BipedState.effort_stamp)
    assert used == {"std_msgs", "builtin_interfaces"}, used
    # <depend> is build + build_export + exec; rosidl_default_runtime is exec only.
    assert names(msgs.build_depends) == names(msgs.build_export_depends) == used
    assert names(msgs.exec_depends) == used | {"rosidl_default_runtime"}
    assert {"ament_cmake", "rosidl_default_generators"} == names(msgs.buildtool_depends)
    assert "rosidl_interface_packages" in {g.name for g in msgs.member_of_groups}
    cmake = (REPO / "msg_defs" / "CMakeLists.txt").read_text()
    for pkg in used:
        assert f"find_package({pkg} REQUIRED)" in cmake
        assert re.search(rf"DEPENDENCIES[^)]*\b{pkg}\b", cmake), pkg


def test_installed_wheels_cmake_files_are_as_pip_installed_them():
    """The include-dir fix lives in msg_defs/CMakeLists.txt: no CMake file of an installed
    distribution differs from its RECORD (setup.sh used to edit them with sed)."""
    checked, edited = 0, []
    for dist in metadata.distributions():
        for f in dist.files or ():
            if f.hash is None or f.hash.mode != "sha256" or not str(f).endswith(".cmake"):
                continue
            digest = hashlib.sha256(Path(f.locate()).read_bytes()).digest()
            checked += 1
            if base64.urlsafe_b64encode(digest).rstrip(b"=").decode() != f.hash.value:
                edited.append(f"{dist.metadata['Name']}: {f}")
    if not checked:
        pytest.skip("no distribution with CMake files in RECORD (not the setup.sh venv)")
    assert not edited, f"installed CMake files differ from their wheel's RECORD: {edited}"


def test_a_hung_test_fails_at_its_timeout(tmp_path):
    """pytest-timeout is on for the suite (pyproject.toml's ``timeout``): a test that
    never returns fails, here with the timeout lowered to 1 s, instead of stalling."""
    import subprocess
    import tomllib

    (tmp_path / "test_hang.py").write_text("import time\n\n\ndef test_hang():\n"
                                           "    while True:\n        time.sleep(0.05)\n")
    config = Path(__file__).resolve().parents[1] / "pyproject.toml"
    assert tomllib.loads(config.read_text())["tool"]["pytest"]["ini_options"]["timeout"] > 0
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "-c", str(config), "--rootdir", str(tmp_path), "-o", "timeout=1",
                          str(tmp_path / "test_hang.py")],
                         capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "Timeout" in run.stdout and "1 failed" in run.stdout, run.stdout
