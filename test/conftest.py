"""Shared fixtures: a private DDS domain for the session and for each test that asks;
an empty gait seed cache of its own for each test that asks."""

from __future__ import annotations

import os

# One BLAS thread, as in the Dask workers (distributed's nanny sets these), before numpy
# loads: the tests compare serial sweeps with Dask ones, and with two threads numpy's
# Newton in the scan differs in the last bits, which IPOPT on config/biped.yaml turns
# into another optimum (seen: J 1.6322797618 vs 1.6322797501, or a retry in one only).
for _threads in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_threads, "1")

import pytest  # noqa: E402

from uvg_ros.gait.passive import SEED_FILE_ENV  # noqa: E402
from uvg_ros.ros import rosenv  # noqa: E402


def pytest_configure(config):
    """Keep in-process rclpy (and children that inherit os.environ) off everyone's domain."""
    # An xdist worker inherits its controller's domain: each worker takes one of its own.
    if "ROS_DOMAIN_ID" not in os.environ or os.environ.get("PYTEST_XDIST_WORKER"):
        os.environ["ROS_DOMAIN_ID"] = str(rosenv.free_domain_id())  # held until exit
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    # Progress lines start after 2 s of work, so whether a command's stderr holds them
    # depends on the machine's load: quiet for every test (and the processes it starts);
    # test_progress*.py turn it back on where they check it.
    os.environ.setdefault("UVG_ROS_QUIET", "1")
    rosenv.prepare_current_process()


def pytest_sessionfinish(session, exitstatus):
    """The shared-memory segments of the nodes the tests started and killed (they end
    without DDS teardown) go with the session, not with the machine's RAM."""
    rosenv.remove_dead_shm_segments()


@pytest.fixture
def domain_id():
    """A ROS_DOMAIN_ID no other test or test run on this machine is using."""
    domain = rosenv.free_domain_id()
    yield domain
    rosenv.release_domain_id(domain)


@pytest.fixture
def empty_seed_cache(tmp_path, monkeypatch):
    """An empty seed cache of this test's own (subprocesses inherit it): a gait search
    here starts from the heuristics, whatever other tests found before."""
    path = tmp_path / "gait_seeds.json"
    monkeypatch.setenv(SEED_FILE_ENV, str(path))
    return path
