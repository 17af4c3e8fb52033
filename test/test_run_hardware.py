"""The hardware profile (config/uvg_hardware.yaml): biped_sim publishes a robot's
sensors, the state_estimator makes /biped_state of them, and the unchanged UVG node
walks on the estimate: 10 steps through the estimator, the walk the library's Sensed
controller walks on the same sensors, and the sensors in the bag."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from run_support import run_stack

from uvg_ros.control.robot_io import Sensed
from uvg_ros.control.uvg import uvg_settings_from
from uvg_ros.errors import ParameterError
from uvg_ros.estimation.estimator import EstimatorSettings
from uvg_ros.gait.passive import passive_model
from uvg_ros.gait.walk import report, uvg_setup, verified_passive_gait, walk
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.ros import topics
from uvg_ros.ros.bag import BagReader
from uvg_ros.ros.node_params import ESTIMATOR, check_run_file
from uvg_ros.ros.node_settings import sensor_settings_from

REPO = Path(__file__).resolve().parents[1]
RUN_FILE = REPO / "config" / "uvg_hardware.yaml"
STEPS = 10


def library_walk():
    """The same walk in the library: UVG fed the estimator's state of the same sensors
    (same noise, same seed), the estimator with the run file's settings."""
    run = check_run_file(RUN_FILE)
    sim, est = run.values["biped_sim"], run.values[ESTIMATOR]
    design = params_mod.load(REPO / "config" / "biped.yaml")
    active = BipedModel(design)
    gait = verified_passive_gait(passive_model(design), math.radians(sim["a_star_deg"]))
    setup = uvg_setup(active, gait,
                      uvg_settings_from(run.values["uvg_controller"]))
    settings = EstimatorSettings(est["estimator_joint_accel"], est["estimator_torso_accel"],
                                 est["estimator_bias_walk"], est["estimator_bias_std"])
    sensed = Sensed(setup.controller(), active, sensor_settings_from(sim), settings,
                    stance=setup.initial[2])
    traj = walk(active, sensed, setup.initial, STEPS)
    return report(active, traj, setup.gait.slope, setup.gait, settle_steps=0)


def test_hardware_run_walks_through_the_estimator(tmp_path, domain_id):
    bag = tmp_path / "hw.mcap"
    graph = run_stack(RUN_FILE, STEPS, bag, domain_id, timeout=600)
    assert graph["status"] == "done" and graph["steps"] == STEPS

    # the graph's walk is the library's on the same sensor readings (the COT to the
    # monitor's sampling, as test_run_uvg compares the nominal walks)
    library = library_walk()
    assert library.status == "ok" and library.steps_completed == STEPS
    assert graph["speed_mps"] == pytest.approx(library.speed_mps, rel=1e-6)
    assert graph["cot"] == pytest.approx(library.cot, rel=5e-3)

    # the bag holds the sensors, one reading of each kind per state sent
    reader = BagReader(bag)
    for _ in reader.messages(decode=False):
        pass
    counts = reader.info.counts
    sensors = [counts[t.name] for t in topics.SENSORS]
    assert sensors[0] == sensors[1] == sensors[2] == graph["biped_states_published"] > 0
    assert "/biped_state" not in counts  # the estimate, the controller's alone


def test_hardware_profile_cannot_be_composed():
    with pytest.raises(ParameterError, match="state_estimator between them"):
        check_run_file(RUN_FILE, compose=True)
    # and the run's nodes include the estimator
    assert ESTIMATOR in check_run_file(RUN_FILE).nodes
    assert ESTIMATOR not in check_run_file(REPO / "config" / "uvg.yaml").nodes
