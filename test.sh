#!/usr/bin/env bash
# The one test command: lint, type check of the core, then the pytest suite in the ROS 2
# environment.
#   ./test.sh                       everything
#   ./test.sh -m "not slow"         the fast subset: skips the tests marked slow (each over
#                                   ~15 s: long walks, 10-step graph runs, TOPT from a UVG
#                                   walk, gait searches of the kneed design from scratch)
#   ./test.sh test/test_x.py -k y   extra arguments go to pytest as they are
#   UVG_ROS_TEST_WORKERS=0 ./test.sh  in one process (default: 2 xdist workers)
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

# Both cores: test files are spread over UVG_ROS_TEST_WORKERS pytest-xdist workers (default
# 2; 0 runs them in this process), a file's tests on one worker (module fixtures shared).
# Every worker and every DDS test has a domain of its own (test/conftest.py).
workers=${UVG_ROS_TEST_WORKERS:-2}
parallel=()
((workers > 0)) && parallel=(-n "$workers" --dist loadfile)

# Tests marked solo measure what a loaded machine changes (a killed recorder's loss, realtime
# deadlines, the live view beside the control loop): they run after the others, one at a
# time, so a neighbouring test's load does not decide them. Given arguments, one run as asked.
echo "== pytest"
tests=0
if (($#)); then
  .venv/bin/python -m pytest -q "${parallel[@]}" "$@" || tests=$?
else
  # --durations: the slowest tests in the log, where the suite's time goes
  .venv/bin/python -m pytest -q "${parallel[@]}" -m "not solo" --durations=15 || tests=$?
  echo "== pytest (solo: load-sensitive, one at a time)"
  .venv/bin/python -m pytest -q -m solo || tests=$((tests ? tests : $?))
fi

if ((lint || types || tests)); then
  echo "test.sh: FAILED (ruff exit $lint, mypy exit $types, pytest exit $tests)" >&2
  exit 1
fi
