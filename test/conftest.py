"""Shared fixtures: a private DDS domain for the session and for each test that asks;
an empty gait seed cache of its own for each test that asks."""

from __future__ import annotations

import os

import pytest

from uvg_ros.gait.passive import SEED_FILE_ENV
from uvg_ros.ros import rosenv


def pytest_configure(config):
    """Keep in-process rclpy (and children that inherit os.environ) off everyone's domain."""
    if "ROS_DOMAIN_ID" not in os.environ:
        os.environ["ROS_DOMAIN_ID"] = str(rosenv.free_domain_id())  # held until exit
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    # Progress lines start after 2 s of work, so whether a command's stderr holds them
    # depends on the machine's load: quiet for every test (and the processes it starts);
    # test_progress*.py turn it back on where they check it.
    os.environ.setdefault("UVG_ROS_QUIET", "1")
    rosenv.prepare_current_process()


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
