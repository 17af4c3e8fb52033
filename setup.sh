#!/usr/bin/env bash
# Set up this repository for work: .venv with ROS 2 Kilted (PyPI wheels) and every
# Python dependency, our interface package msg_defs/ (uvg_ros_msgs) built into the
# venv, and uvg_ros itself installed editable (console scripts in .venv/bin).
#
# Needs only python3.11 (with venv and pip), a C/C++ compiler and cmake. Idempotent:
# run it again after pulling; a second run only checks and rebuilds what changed.
#
#   ./setup.sh                 PYTHON=/path/to/python3.11 ./setup.sh
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="$REPO/.venv"
PYTHON="${PYTHON:-python3.11}"
BUILD="$VENV/build/uvg_ros_msgs"   # cmake build tree; lives and dies with the venv
START=$SECONDS

step() { printf '\n== setup.sh [%3ds] %s\n' "$((SECONDS - START))" "$*"; }
fail() { printf 'setup.sh: FAILED: %s\n' "$*" >&2; exit 1; }

pip_quiet=(--quiet --disable-pip-version-check)
[[ "${VERBOSE:-}" == 1 ]] && pip_quiet=()
# pip, minus the warning these machines' pip config causes for each package (an extra
# index directory that does not exist); everything else pip says goes through.
pip() {
  "$PY" -m pip "${pip_quiet[@]}" "$@" \
    2> >(grep -v 'is ignored: it is neither a file nor a directory' >&2)
}

# --- 1. venv -------------------------------------------------------------------------
command -v "$PYTHON" >/dev/null || fail "$PYTHON not found (set PYTHON=... to a Python 3.11)"
command -v cmake >/dev/null || fail "cmake not found"
command -v c++ >/dev/null || command -v g++ >/dev/null || fail "no C++ compiler found"

if [[ -x "$VENV/bin/python" ]] &&
   ! "$VENV/bin/python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
  step "existing .venv is not a working Python 3.11: recreating it"
  rm -rf "$VENV"
fi
if [[ ! -x "$VENV/bin/python" ]]; then
  step "creating .venv with $PYTHON"
  "$PYTHON" -m venv "$VENV"
fi
PY="$VENV/bin/python"

# --- 2. Python packages ----------------------------------------------------------------
step "pip: upgrading pip, installing requirements.txt"
pip install --upgrade pip
pip install -r "$REPO/requirements.txt"

# --- 3. Fix the wheels' exported CMake files -------------------------------------------
# The *__rosidl_generator_pyExport.cmake files of the message wheels name the build
# host's Python and NumPy include dirs (/opt/python/cp311-cp311/...). CMake refuses an
# imported target whose include dir does not exist, so point them at this venv's.
# Only files still naming /opt/python are touched: a second run changes nothing, and a
# reinstalled wheel is fixed again.
step "rewriting /opt/python/cp311-cp311 include dirs in the wheels' CMake exports"
PY_INCLUDE="$("$PY" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
NP_INCLUDE="$("$PY" -c 'import numpy; print(numpy.get_include())')"
[[ -f "$PY_INCLUDE/Python.h" ]] || fail "no Python.h in $PY_INCLUDE (install the Python 3.11 headers)"
mapfile -t stale < <(grep -l '/opt/python/cp311-cp311' "$VENV"/share/*/cmake/*.cmake || true)
if ((${#stale[@]})); then
  sed -i -e "s#/opt/python/cp311-cp311/include/python3\.11#$PY_INCLUDE#g" \
         -e "s#/opt/python/cp311-cp311/lib/python3\.11/site-packages/numpy/_core/include#$NP_INCLUDE#g" \
         "${stale[@]}"
  echo "fixed ${#stale[@]} file(s)"
fi
if grep -l '/opt/python/' "$VENV"/share/*/cmake/*.cmake; then
  fail "the CMake files above still name /opt/python/...: a path form setup.sh does not know"
fi

# --- 4. Interface package msg_defs/ -> uvg_ros_msgs in the venv -------------------------
step "building msg_defs/ (uvg_ros_msgs) into .venv"
export PATH="$VENV/bin:$PATH"
export CMAKE_PREFIX_PATH="$VENV"
export CMAKE_BUILD_PARALLEL_LEVEL="${CMAKE_BUILD_PARALLEL_LEVEL:-2}"
mkdir -p "$BUILD"
cmake -S "$REPO/msg_defs" -B "$BUILD" --log-level=WARNING \
  -DCMAKE_INSTALL_PREFIX="$VENV" \
  -DCMAKE_BUILD_TYPE=Release \
  -DBUILD_TESTING=OFF \
  -DPython3_EXECUTABLE="$PY" >"$BUILD/setup-configure.log" 2>&1 ||
  { cat "$BUILD/setup-configure.log"; fail "cmake configure of msg_defs"; }
cmake --build "$BUILD" >"$BUILD/setup-build.log" 2>&1 ||
  { tail -50 "$BUILD/setup-build.log"; fail "cmake build of msg_defs (log: $BUILD/setup-build.log)"; }
cmake --install "$BUILD" >"$BUILD/setup-install.log" 2>&1 ||
  { cat "$BUILD/setup-install.log"; fail "cmake install of msg_defs"; }

# --- 5. uvg_ros itself ------------------------------------------------------------------
# Editable, so edits take effect without re-running this script. pip writes the console
# scripts to .venv/bin (setup.cfg's [install] install_scripts=$base/lib/uvg_ros applies
# only to `setup.py install`, i.e. to colcon, which `ros2 run` needs). An editable wheel
# carries no data_files, so their place in the venv's ament index is filled here with
# links into the repo, as colcon --symlink-install would.
step "pip install -e . (uvg_ros)"
pip install --no-build-isolation -e "$REPO"
mkdir -p "$VENV/share/ament_index/resource_index/packages" "$VENV/share/uvg_ros"
touch "$VENV/share/ament_index/resource_index/packages/uvg_ros"
ln -sfn "$REPO/package.xml" "$VENV/share/uvg_ros/package.xml"
ln -sfn "$REPO/config" "$VENV/share/uvg_ros/config"

# --- 6. Check -----------------------------------------------------------------------------
step "checking the result"
for script in uvg-ros biped_sim uvg_controller nmpc_controller cot_monitor recorder; do
  [[ -x "$VENV/bin/$script" ]] || fail "console script $script missing from .venv/bin"
done
[[ ! -e "$VENV/lib/uvg_ros" ]] || fail ".venv/lib/uvg_ros exists: console scripts went astray"
"$PY" - <<'EOF' || fail "ROS 2 import check"
from uvg_ros.ros import rosenv

rosenv.prepare_current_process()
import rclpy
from ament_index_python.packages import get_package_share_directory
from uvg_ros_msgs.msg import ControllerDiagnostics, CotReport, EffortCommand, GaitEvent, SimStatus

for pkg in ("uvg_ros", "uvg_ros_msgs"):
    get_package_share_directory(pkg)
EOF

printf 'setup.sh: OK in %ds: .venv ready (ROS 2 Kilted, uvg_ros_msgs, uvg_ros); run ./test.sh\n' \
  "$((SECONDS - START))"
