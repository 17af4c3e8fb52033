"""NMPC (eq. 24) across the speed band with one set of weights: TOPT
references at 0.2, 0.3 and 0.45 m/s tracked for 10 steps each with no fallback, and
the path constraints h1 (clearance), h2, h3 (knees) and the bounds c respected
(no slack taken). The 0.2 and 0.45 m/s references are `uvg-ros topt --speed V --guess
config/topt_v0.30.json` outputs kept in test/data (N = 40, ~12 s each to solve).
"""

from __future__ import annotations

import design_support
import numpy as np
import pytest
from design_support import REPO, TRAJECTORY

from uvg_ros.control import nmpc
from uvg_ros.gait.nmpc_walk import walk_nmpc
from uvg_ros.model.names import KNEES
from uvg_ros.optim import trajectory_file
from uvg_ros.optim.multistart import AUDIT_TOLERANCE

design, model = design_support.design, design_support.model

REFERENCES = {0.2: REPO / "test" / "data" / "topt_v0.20.json", 0.3: TRAJECTORY,
              0.45: REPO / "test" / "data" / "topt_v0.45.json"}


@pytest.fixture(scope="module")
def problem(model):
    return nmpc.NmpcProblem(model, nmpc.NmpcSettings())


@pytest.mark.parametrize("speed", sorted(REFERENCES))
def test_references_are_checked_topt_solutions(design, model, speed):
    ref = trajectory_file.load(REFERENCES[speed], design)
    assert ref.speed == pytest.approx(speed, abs=1e-8) and ref.N == 40
    assert ref.energy_audit["residual_rel"] <= AUDIT_TOLERANCE


@pytest.mark.parametrize("speed", sorted(REFERENCES))
def test_nmpc_tracks_the_band_with_one_set_of_weights(design, model, problem, speed):
    ref = trajectory_file.load(REFERENCES[speed], design)
    ctrl = nmpc.NmpcController(model, ref, nmpc.NmpcSettings(), problem)
    rep = walk_nmpc(model, ctrl, 10)
    assert rep.status == "ok" and rep.steps_completed == 10, rep.detail
    summary = rep.extra["nmpc"]
    assert summary["fallbacks"] == 0
    # the soft constraints took no slack at any update
    assert summary["updates_with_slack"] == 0
    assert max(summary["max_constraint_slack"].values()) == 0.0
    # and the simulated run kept them: knees above h2/h3's -1 deg, rates within c
    s = ctrl.settings
    knees = rep.trajectory.q[:, list(KNEES)]
    assert knees.min() >= s.knee_min
    assert np.abs(rep.trajectory.dq[:, 2:]).max() <= s.rate_limit
    # tracked: within 7 % of the reference speed (the closed loop settles a little
    # slow: 0.196, 0.298, 0.448 m/s measured) and within 2 deg of its angles (0.57, 0.54,
    # 1.48 deg measured)
    assert rep.speed_mps == pytest.approx(speed, rel=0.07)
    assert rep.extra["tracking"]["max_angle_error_deg"] < 2.0
