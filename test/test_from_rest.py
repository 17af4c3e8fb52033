"""From standing to walking to standing: the committed plans' rest posture is static,
double support holds it, the impacts and lift-offs between single and double support
are the physics', and a walk from rest ends at rest (slow ones at the end).

The plans are the committed config/initiation_a-0.600.json and stopping_a-0.600.json
(``benchmarks/rest_to_rest.py --plan`` makes them), for config/biped.yaml.
"""

from __future__ import annotations

import dataclasses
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
from uvg_ros.gait.rest import rest_plans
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


def test_stand_controller_damps_a_push(model, plans):
    """From the stopping plan's landing posture (where a stop stands; both feet carry
    ~120-140 N) with rates up to ~0.07 rad/s (a push, projected onto both feet's
    constraints) the stand controller brings every rate below 1e-3 (REST_RATE) within
    1 s, both feet down throughout. (The initiation's posture leans onto the front
    foot, the rear one at its 30 N bound: a push of 0.02 rad/s lifts the rear foot.)"""
    q, _ = plans.stopping.rest_state(model)
    sim = SupportSimulator(model)
    pushed = sim.both_feet_impact(q, np.full(model.n, 0.005))
    assert np.max(np.abs(pushed)) > 0.01
    sim.stand(q, dq=pushed)
    stand = StandController(model, q, holding(model, q)[0])
    assert sim.hold(1.0, stand) == [] and sim.failure is None
    assert np.max(np.abs(sim.state.dq)) < REST_RATE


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


@pytest.fixture(scope="module")
def on_cycle(model, plans):
    """A walk from rest at the speed of the initiation plan's own cycle (no a* ramp),
    stopped at 6 s, asked to walk again at 7 s (refused: no plan starts there)."""
    from uvg_ros.control.modes import WalkRequest

    table = speed_table(model, SETTINGS)
    speed = table.speed_for(plans.initiation.a_star)
    return rest_walk(model, table, plans, [WalkRequest(0.0, speed), WalkRequest(6.0, None),
                                           WalkRequest(7.0, speed)], settings=SETTINGS)


def _post_impact_errors(model, walked, cycle):
    """Per step after the initiation's: (max |angle error| deg, max |rate error| rad/s)
    of the state just after its heelstrike against the cycle's post-impact state."""
    from uvg_ros.model import relabel

    traj, na = walked.trajectory, model.n_angles
    out = []
    for t, _ in walked.steps[:-1]:
        k = next(i for i in range(len(traj.t)) if traj.t[i] >= t - 1e-12
                 and traj.stance[i] in (1, 2))
        z = model.reduced_from_state(traj.q[k], traj.dq[k])
        if traj.stance[k] == 2:
            z = relabel.minimal(na) @ z
        out.append((float(np.degrees(np.max(np.abs(z[:na] - cycle.z0[:na])))),
                    float(np.max(np.abs(z[na:] - cycle.z0[na:])))))
    return out


@pytest.mark.slow
def test_initiation_reaches_the_cycle(model, plans, on_cycle):
    """The initiation's one step hands over to UVG at its heelstrike, and from there the
    walk is on UVG's cycle: every walking step's speed is within 1 % of the cycle's
    (ModeMachine's settle tolerance), and after the first walking step the post-impact
    state is within 0.05 rad/s of the cycle's, its angles within 0.3 deg over the last
    three steps (the landing's errors, 0.77 deg and 3.4 rad/s at the trailing knee whose
    lock the impact released, decay under UVG's stable cycle)."""
    from uvg_ros.gait.rest import cycle_step

    cycle = cycle_step(model, A_STAR, SETTINGS)
    assert on_cycle.status == "done", on_cycle.failure
    initiation = next(p for p in on_cycle.phases if p.name == INITIATION)
    assert initiation.steps == 1
    handover = next(s for s in on_cycle.switches if s.from_mode == INITIATION)
    assert handover.time_s == pytest.approx(on_cycle.steps[0][0]) and handover.step == 1
    walking = [speed for _, speed in on_cycle.steps[1:-1]]
    assert len(walking) >= 5
    assert all(abs(v - cycle.speed) <= 0.01 * cycle.speed for v in walking)
    errors = _post_impact_errors(model, on_cycle, cycle)
    assert all(rate < 0.05 for _, rate in errors[1:])
    assert all(angle < 0.3 for angle, _ in errors[-3:])
    assert on_cycle.final_mode == STANDING
    assert [r.request.time_s for r in on_cycle.refusals] == [7.0]
    assert "after a stop" in on_cycle.refusals[0].reason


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


def test_plan_nmpc_indexes_the_plan_from_its_start(model, plans):
    """PlanNmpc reads the plan at t - t_start: at the plan's rest state 5 s into a run
    its first update sees no tracking error (the plan's node 0; indexed by the run's
    time it would compare with the plan's end, degrees away), and its torques are
    finite and within the limit. Another design's plan and phase 'hip' are refused."""
    from uvg_ros.control.nmpc import NmpcProblem, NmpcSettings
    from uvg_ros.control.nmpc_plan import PlanNmpc
    from uvg_ros.errors import UvgError
    from uvg_ros.sim.controller import State

    settings = NmpcSettings()
    plan = plans.initiation
    ctrl = PlanNmpc(model, plan, 5.0, settings, NmpcProblem(model, settings))
    q, dq = plan.rest_state(model)
    out = ctrl.update(State(5.0, q, dq, 1))
    assert out.angle_error_deg < 1e-6  # the same state, interpolation round-off only
    assert np.all(np.isfinite(out.tau)) and np.max(np.abs(out.tau)) <= settings.torque_limit
    with pytest.raises(UvgError, match="phase"):
        PlanNmpc(model, plan, 0.0, NmpcSettings(phase="hip"))
    with pytest.raises(UvgError, match="another design"):
        PlanNmpc(model, dataclasses.replace(plan, fingerprint="0" * 64), 0.0, settings)
    with pytest.raises(UvgError, match="tracker"):
        rest_walk(model, None, plans, parse_schedule("0.30@0"), tracker="lqr")
