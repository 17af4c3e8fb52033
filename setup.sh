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

# --- 2. Python packages, from the lock ---------------------------------------------------
# requirements.txt is the lock: every package, transitive ones too, pinned with its sha256
# hashes (generated from requirements.in by pip-compile; how to refresh it: the top of
# requirements.in). Installed with --require-hashes, so nothing unpinned or unhashed gets
# in. --no-build-isolation: the one sdist in the lock (empy) is built with the venv's own
# locked setuptools instead of whatever setuptools an isolated build would fetch.
LOCK="$REPO/requirements.txt"
[[ -f "$LOCK" ]] || fail "no $LOCK (the lock; see requirements.in)"
locked() { sed -n "s/^$1==\([^ ]*\).*/\1/p" "$LOCK"; }
installed() { "$PY" -c "from importlib.metadata import version; print(version('$1'))" 2>/dev/null || true; }
# The lock's entries (pin, hashes, comments) for the given distributions, as a requirements
# file for pip install -r.
lock_entries() {
  awk -v want=" $* " '/^[^ #]/ { split($1, pin, "=="); keep = index(want, " " pin[1] " ") > 0 } keep' "$LOCK"
}
# pip itself, then setuptools (for the build below), are installed from the lock first, and
# only when the venv's version differs from the locked one.
PIP_LOCKED="$(locked pip)"
SETUPTOOLS_LOCKED="$(locked setuptools)"
[[ -n "$PIP_LOCKED" && -n "$SETUPTOOLS_LOCKED" ]] || fail "$LOCK pins no pip or no setuptools"
if [[ "$(installed pip)" != "$PIP_LOCKED" || "$(installed setuptools)" != "$SETUPTOOLS_LOCKED" ]]; then
  step "pip: installing the locked pip $PIP_LOCKED and setuptools $SETUPTOOLS_LOCKED"
  lock_entries pip setuptools >"$VENV/setup-bootstrap-requirements.txt"
  pip install --require-hashes --no-deps -r "$VENV/setup-bootstrap-requirements.txt"
fi
step "pip: installing the lock requirements.txt (hash-checked)"
pip install --require-hashes --no-build-isolation -r "$LOCK"

# --- 3. Wheels exactly as pip installed them -------------------------------------------------
# The message wheels' *__rosidl_generator_pyExport.cmake files name their build host's
# Python and NumPy include dirs (/opt/python/cp311-cp311/...); msg_defs/CMakeLists.txt
# replaces those in its own build and leaves the files alone. Venvs made by an older
# setup.sh had those files edited in place: reinstall any distribution whose CMake files no
# longer match its RECORD, so every venv holds the wheels' own bytes.
mapfile -t edited < <("$PY" - <<'EOF'
import base64
import hashlib
import re
from importlib import metadata

for dist in metadata.distributions():
    for f in dist.files or ():
        if f.hash is None or f.hash.mode != "sha256" or not str(f).endswith(".cmake"):
            continue
        try:
            data = f.locate().read_bytes()
        except OSError:
            data = b""
        digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
        if digest != f.hash.value:
            print(re.sub(r"[-_.]+", "-", dist.metadata["Name"]).lower())  # the lock's spelling
            break
EOF
)
if ((${#edited[@]})); then
  step "reinstalling ${#edited[@]} wheel(s) whose CMake files were edited: ${edited[*]}"
  lock_entries "${edited[@]}" >"$VENV/setup-reinstall-requirements.txt"
  pip install --require-hashes --no-deps --force-reinstall -r "$VENV/setup-reinstall-requirements.txt"
fi

# --- 4. Interface packages msg_defs/ -> uvg_ros_msgs, tf2_msgs in the venv -----------------
# tf2_msgs (the /tf message) has no wheel: msg_defs/tf2_msgs builds its definition.
PY_INCLUDE="$("$PY" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
[[ -f "$PY_INCLUDE/Python.h" ]] || fail "no Python.h in $PY_INCLUDE (install the Python 3.11 headers)"
export PATH="$VENV/bin:$PATH"
export CMAKE_PREFIX_PATH="$VENV"
export CMAKE_BUILD_PARALLEL_LEVEL="${CMAKE_BUILD_PARALLEL_LEVEL:-2}"
build_interfaces() {  # name, source dir
  local build="$VENV/build/$1"  # cmake build tree; lives and dies with the venv
  step "building $2 ($1) into .venv"
  mkdir -p "$build"
  cmake -S "$2" -B "$build" --log-level=WARNING \
    -DCMAKE_INSTALL_PREFIX="$VENV" \
    -DCMAKE_BUILD_TYPE=Release \
    -DBUILD_TESTING=OFF \
    -DPython3_EXECUTABLE="$PY" >"$build/setup-configure.log" 2>&1 ||
    { cat "$build/setup-configure.log"; fail "cmake configure of $2"; }
  cmake --build "$build" >"$build/setup-build.log" 2>&1 ||
    { tail -50 "$build/setup-build.log"; fail "cmake build of $2 (log: $build/setup-build.log)"; }
  cmake --install "$build" >"$build/setup-install.log" 2>&1 ||
    { cat "$build/setup-install.log"; fail "cmake install of $2"; }
}
build_interfaces uvg_ros_msgs "$REPO/msg_defs"
build_interfaces tf2_msgs "$REPO/msg_defs/tf2_msgs"

# --- 5. uvg_ros itself ------------------------------------------------------------------
# Editable, so edits take effect without re-running this script. pip writes the console
# scripts to .venv/bin (setup.cfg's [install] install_scripts=$base/lib/uvg_ros applies
# only to `setup.py install`, i.e. to colcon, which `ros2 run` needs). An editable wheel
# carries no data_files, so their place in the venv's ament index is filled here with
# links into the repo, as colcon --symlink-install would. --no-deps: its requirements all
# come from the lock above (pip check below confirms they are met). Skipped when neither
# setup.py nor setup.cfg changed since the last install from this repository.
EDITABLE_STAMP="$VENV/setup-editable.sha256"
editable_key="$(cat "$REPO/setup.py" "$REPO/setup.cfg" | sha256sum | cut -d' ' -f1) $REPO"
if [[ "$(cat "$EDITABLE_STAMP" 2>/dev/null)" != "$editable_key" || -z "$(installed uvg_ros)" ||
      ! -x "$VENV/bin/uvg-ros" ]]; then
  step "pip install -e . (uvg_ros)"
  pip install --no-build-isolation --no-deps -e "$REPO"
  printf '%s\n' "$editable_key" >"$EDITABLE_STAMP"
fi
mkdir -p "$VENV/share/ament_index/resource_index/packages" "$VENV/share/uvg_ros"
touch "$VENV/share/ament_index/resource_index/packages/uvg_ros"
ln -sfn "$REPO/package.xml" "$VENV/share/uvg_ros/package.xml"
ln -sfn "$REPO/config" "$VENV/share/uvg_ros/config"

# --- 6. Check -----------------------------------------------------------------------------
step "checking the result"
check="$("$PY" -m pip check 2>&1)" || { echo "$check"; fail "pip check: requirements not met"; }
for script in uvg-ros biped_sim uvg_controller nmpc_controller cot_monitor recorder live_view; do
  [[ -x "$VENV/bin/$script" ]] || fail "console script $script missing from .venv/bin"
done
[[ ! -e "$VENV/lib/uvg_ros" ]] || fail ".venv/lib/uvg_ros exists: console scripts went astray"
"$PY" - <<'EOF' || fail "ROS 2 import check"
from uvg_ros.ros import rosenv

rosenv.prepare_current_process()
import rclpy
from ament_index_python.packages import get_package_share_directory
from tf2_msgs.msg import TFMessage
from uvg_ros_msgs.msg import (BipedState, ControllerDiagnostics, CotReport, EffortCommand,
                              GaitEvent, SimStatus)

for pkg in ("uvg_ros", "uvg_ros_msgs", "tf2_msgs"):
    get_package_share_directory(pkg)
EOF

printf 'setup.sh: OK in %ds: .venv ready (ROS 2 Kilted, uvg_ros_msgs, uvg_ros); run ./test.sh\n' \
  "$((SECONDS - START))"
