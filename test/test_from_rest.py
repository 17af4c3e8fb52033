"""From standing to walking to standing: the committed plans' rest posture is static,
double support holds it, the impacts and lift-offs between single and double support
are the physics', and a walk from rest ends at rest (slow ones at the end).

The plans are the committed config/initiation_a-0.600.json and stopping_a-0.600.json
(``benchmarks/rest_to_rest.py --plan`` makes them), for config/biped.yaml.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import design_support
import numpy as np
import pytest
from physics_support import BIPED_YAML

from uvg_ros.cli.main import main
from uvg_ros.control.modes import CHANGE, INITIATION, STANDING, STEADY, STOPPING, parse_schedule
from uvg_ros.control.plan_tracker import PlanTracker
from uvg_ros.control.stand import StandController
from uvg_ros.control.uvg import UvgSettings
from uvg_ros.gait.from_rest import REST_RATE, rest_walk
from uvg_ros.gait.rest import CONFIG_DIR, rest_plans
from uvg_ros.gait.speed_table import speed_table
from uvg_ros.gait.standing import Standing, check_static, holding, static_check
from uvg_ros.model.names import HIP_X
from uvg_ros.optim import transient
from uvg_ros.optim.solution import ToptError
from uvg_ros.sim.support import SupportSimulator

design, model = design_support.design, design_support.model
A_STAR = math.radians(-0.6)
SETTINGS = UvgSettings(torso_damping=1.0)


@pytest.fixture(scope="module")
def plans(model):
    return rest_plans(model, A_STAR, SETTINGS)


def _static(model, q) -> list[str]:
    tau, lam = holding(model, q)
    qdd, lam_dynamics = static_check(model, q, tau)
    return check_static(Standing(q, (0.0, 0.0), tau, lam, qdd, A_STAR), lam_dynamics)


def test_rest_posture_is_static(model, plans):
    """The initiation plan's rest posture (chosen by the plan) is static double support
    (gait.standing's check: zero accelerations, both normal forces > 0, friction,
    torques within the limit), and the plan's own holding torques are a static
    solution too: IPOPT's constraint tolerance 1e-6 N m leaves accelerations far below
    1e-4."""
    q, dq = plans.initiation.rest_state(model)
    assert np.all(dq == 0)
    assert _static(model, q) == []
    qdd, lam = static_check(model, q, plans.initiation.standing_torques)
    assert np.max(np.abs(qdd)) < 1e-4
    assert lam[1] > 0 and lam[3] > 0


def test_stopping_plan_lands_static(model, plans):
    """The stopping plan's landing posture is static double support."""
    q, _ = plans.stopping.rest_state(model)
    assert _static(model, q) == []


def test_standing_holds_in_double_support(model, plans):
    """The stand controller holds the rest posture for 1 s of double support: no event,
    no failure, every rate below 1e-9 (the posture is an equilibrium of the closed
    loop, so only the integrator's rounding moves it)."""
    q, _ = plans.initiation.rest_state(model)
    sim = SupportSimulator(model)
    sim.stand(q)
    stand = StandController(model, q, holding(model, q)[0])
    events = sim.hold(1.0, stand)
    assert events == [] and sim.failure is None and sim.double_support
    assert np.max(np.abs(sim.state.dq)) < 1e-9
    assert np.max(np.abs(sim.state.q - q)) < 1e-9


def test_plan_torques_lift_the_rear_foot(model, plans):
    """The initiation plan's first torques pull the rear foot (leg 2) off at once: the
    double-support phase ends in a lift-off onto the front foot (leg 1, the plan's
    stance), at rest."""
    q, _ = plans.initiation.rest_state(model)
    sim = SupportSimulator(model)
    sim.stand(q)
    assert sim.stance == 1
    forces = sim.contact_forces(plans.initiation.u[0])
    assert forces[3] <= 0 < forces[1]
    events = sim.advance(0.002, plans.initiation.u[0])
    assert [e.kind for e in events] == ["liftoff"] and events[0].stance == 1
    assert not sim.double_support and sim.stance == 1


def test_both_feet_impact_is_the_projection(model, plans):
    """The touchdown's impact holding both feet: the rates after it satisfy both feet's
    constraints, lose kinetic energy, are unchanged when they already satisfy them, and
    equal the single-foot impact followed by it (M-orthogonal projections onto nested
    subspaces compose)."""
    q, _ = plans.stopping.rest_state(model)
    sim = SupportSimulator(model)
    rng = np.random.default_rng(3)
    dq = rng.normal(size=model.n)
    plus = sim.both_feet_impact(q, dq)
    for leg in (1, 2):
        assert np.max(np.abs(model.jacobian(q, leg).T @ plus)) < 1e-10
    assert model.kinetic_energy(q, plus) < model.kinetic_energy(q, dq)
    assert np.max(np.abs(sim.both_feet_impact(q, plus) - plus)) < 1e-10
    single = model.heelstrike(q, dq, 2, lock_kneecaps=False)[0]
    assert np.max(np.abs(sim.both_feet_impact(q, single) - plus)) < 1e-10


def test_plan_file_is_for_its_design(tmp_path, model, plans):
    """A plan file round-trips; one for another design or not a plan is one error."""
    path = transient.save(plans.stopping, tmp_path / "p.json")
    back = transient.load(path, model)
    assert np.array_equal(back.z, plans.stopping.z) and back.kind == "stopping"
    data = json.loads(path.read_text())
    data["fingerprint"] = "0" * 64
    path.write_text(json.dumps(data))
    with pytest.raises(ToptError, match="another design"):
        transient.load(path, model)
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ToptError, match="not a transient plan"):
        transient.load(tmp_path / "bad.json", model)


def test_tracker_relabels_stance_2(model, plans):
    """On leg 2's stance the tracker sees the relabelled state and returns relabelled
    torques: the same state with the legs exchanged gets the exchanged torques."""
    from uvg_ros.model import relabel
    from uvg_ros.sim.controller import State

    tracker = PlanTracker(model, plans.stopping, 0.0)
    z, _ = plans.stopping.at(0.3)
    q, dq = model.state_from_reduced(z, 1)
    tau1 = tracker.torques(State(0.3, q, dq, 1))
    W = relabel.full(model.n)
    tau2 = tracker.torques(State(0.3, W @ q, W @ dq, 2))
    assert np.allclose(tau2, relabel.motors(tau1), atol=1e-12)


def test_from_rest_needs_a_command(capsys):
    code = main(["walk", "--params", str(BIPED_YAML), "--from-rest"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--command" in err[0]
    code = main(["walk", "--params", str(BIPED_YAML), "--command", "0.3@0"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--from-rest" in err[0]


# ----------------------------------------------------------------------------- slow
@pytest.fixture(scope="module")
def walked(model, plans):
    table = speed_table(model, SETTINGS)
    return rest_walk(model, table, plans, parse_schedule("0.30@0 0.9@2 stop@4"),
                     settings=SETTINGS)


@pytest.mark.slow
def test_walk_from_rest_ends_at_rest(model, walked):
    """Standing, initiation, walking, stopping, standing: done, every rate below
    REST_RATE at the end, in static double support."""
    assert walked.status == "done", walked.failure
    assert walked.final_mode == STANDING
    names = [p.name for p in walked.phases]
    assert names[:2] == [STANDING, INITIATION] and names[-2:] == [STOPPING, STANDING]
    assert set(names[2:-2]) <= {CHANGE, STEADY}
    traj = walked.trajectory
    assert traj.stance[-1] == 0  # double support
    assert np.max(np.abs(traj.dq[-1])) < REST_RATE
    assert walked.final_speed < REST_RATE
    assert _static(model, traj.q[-1]) == []


@pytest.mark.slow
def test_initiation_hands_over_on_the_cycle(model, plans, walked):
    """The initiation's one step lands on UVG's cycle: the steps after it keep the
    cycle's speed within 1 % (ModeMachine's settle tolerance), so the first walking
    phase settles at once."""
    from uvg_ros.gait.rest import cycle_step

    speed = cycle_step(model, A_STAR, SETTINGS).speed
    initiation = next(p for p in walked.phases if p.name == INITIATION)
    assert initiation.steps == 1
    walking = [s for t, s in walked.steps[1:-1]]
    assert walking and all(abs(s - speed) <= 0.01 * speed for s in walking)


@pytest.mark.slow
def test_out_of_band_is_refused_and_walking_goes_on(walked):
    """0.9 m/s is refused with its reason; the robot keeps walking until the stop."""
    assert len(walked.refusals) == 1
    refusal = walked.refusals[0]
    assert refusal.request.speed == 0.9 and "outside" in refusal.reason
    stop = next(s for s in walked.switches if s.to_mode == STOPPING)
    assert stop.time_s > 4.0
    assert any(t > 2.0 for t, _ in walked.steps[1:-1])
    assert walked.trajectory.q[-1, HIP_X] > walked.trajectory.q[0, HIP_X]


@pytest.mark.slow
def test_cli_walk_from_rest_json():
    done = subprocess.run([sys.executable, "-m", "uvg_ros.cli", "walk", "--params",
                           str(BIPED_YAML), "--from-rest", "--command",
                           "0.30@0 stop@3", "--json"], capture_output=True, text=True,
                          timeout=600, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert out["status"] == "done" and out["final_speed_mps"] < REST_RATE
    modes = [p["mode"] for p in out["phases"]]
    assert modes[0] == STANDING and modes[1] == INITIATION and modes[-1] == STANDING
    assert all({"mode", "start", "end", "steps", "cot"} <= set(p) for p in out["phases"])
    assert CONFIG_DIR.is_dir()
