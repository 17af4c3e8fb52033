#!/usr/bin/env bash
# The one test command: lint, type check of the core, then the pytest suite in the ROS 2
# environment.
#   ./test.sh                       everything
#   ./test.sh -m "not slow"         the fast subset: skips the tests marked slow (each over
#                                   ~15 s: long walks, 10-step graph runs, TOPT from a UVG
#                                   walk, gait searches of the kneed design from scratch)
#   ./test.sh test/test_x.py -k y   extra arguments go to pytest as they are
# Needs ./setup.sh first. Every step always runs; exits non-zero if any fails.
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$REPO"
[[ -x .venv/bin/python ]] || { echo "test.sh: no .venv here: run ./setup.sh first" >&2; exit 2; }

echo "== ruff check ."
lint=0
.venv/bin/ruff check . || lint=$?

echo "== mypy (the core; settings in pyproject.toml)"
types=0
.venv/bin/mypy || types=$?

# AMENT_PREFIX_PATH, LD_LIBRARY_PATH and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, as
# uvg_ros.ros.rosenv gives them to node subprocesses; the suite and each test that talks
# DDS get a ROS_DOMAIN_ID of their own (test/conftest.py).
eval "$(.venv/bin/python -m uvg_ros.ros.rosenv)"

echo "== pytest"
tests=0
.venv/bin/python -m pytest -q "$@" || tests=$?

if ((lint || types || tests)); then
  echo "test.sh: FAILED (ruff exit $lint, mypy exit $types, pytest exit $tests)" >&2
  exit 1
fi
