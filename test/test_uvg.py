"""UVG law, torso design and level-ground walking.

Physics checks that fail if the law or the walk were wrong: the law annihilates
A (Gamma - u0) along a trajectory, the closed form equals the general null-space
solution, the torso equilibria balance u_c, and the level-ground gait replicates the
passive one at a COT close to sin|a*|.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace

import design_support
import numpy as np
import pytest
import yaml
from physics_support import potential_energy, random_stance_state

from uvg_ros.control.uvg import UvgController, UvgLaw, UvgSettings, uvg_settings_from
from uvg_ros.errors import ControllerError, UvgError
from uvg_ros.gait.passive import find_passive_gait, passive_model
from uvg_ros.gait.poincare import find_gait, passive_step
from uvg_ros.gait.torso import TorsoCannotBalance, analyze_torso
from uvg_ros.gait.walk import report, uvg_limit_cycle, uvg_setup, walk
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import MOTOR_NAMES, TORSO
from uvg_ros.ros.node_params import check_run_file
from uvg_ros.sim.controller import State
from uvg_ros.sim.simulator import SimConfig, Simulator

A_STAR = math.radians(-0.6)
#: The torso damping gain of the UVG runs (config/uvg.yaml's uvg_controller section).
RUN_SETTINGS = uvg_settings_from(check_run_file(design_support.REPO / "config" / "uvg.yaml")
                                 .values["uvg_controller"])


# the active biped (config/biped.yaml) and its model
design, model = design_support.design, design_support.model


@pytest.fixture(scope="module")
def setup(design, model):
    """UVG at a*: the passive gait of the reference model (``setup.gait.model``), the
    law, the torso design and the start."""
    gait = find_passive_gait(passive_model(design), A_STAR)
    return uvg_setup(model, gait)


def _uvg_walk(model, gait, steps):
    """``steps`` level steps of UVG at a* = gait.slope from the passive fixed point."""
    start = uvg_setup(model, gait)
    return report(model, walk(model, start.controller(), start.initial, steps),
                  gait.slope, gait)


@pytest.fixture(scope="module")
def uvg_walk(model, setup):
    # 100 steps: the acceptance run (about a minute on one core)
    return _uvg_walk(model, setup.gait, 100)


def _A(model, q, stance):
    M = model.mass_matrix(q)
    J = model.jacobian(q, stance)
    delta = np.linalg.inv(J.T @ np.linalg.solve(M, J))
    return np.eye(model.n) - J @ delta @ J.T @ np.linalg.inv(M)


def test_law_satisfies_eq7(law):
    """A (Gamma - u0) = 0 at states of single stance on either leg (the law depends on q
    and the stance leg only, so random states cover it as well as a walk)."""
    for leg, q, _ in _stance_states(law.reference, count=6):
        gamma = np.asarray(law.gamma(q)).ravel()
        residual = _A(law.reference, q, leg) @ (gamma - law.u0(q, leg))
        # |Gamma| ~ M g sin a* ~ 2.5 N; 1e-10 leaves room for the 6x6 inverses' rounding
        assert np.abs(residual).max() < 1e-10


def test_closed_form_equals_general_null_space_solution(law):
    for leg, q, _ in _stance_states(law.reference, count=6):
        # both are solutions of the same 6x6 system; SVD rounding ~1e-12 N m
        np.testing.assert_allclose(law.torques(q, leg), law.general_solution(q, leg),
                                   atol=1e-9, rtol=0)
        # full coordinates of the active biped: its torso angle is not the law's
        q7 = np.r_[q, 0.4]
        assert law.general_solution(q7, leg).tolist() == law.general_solution(q, leg).tolist()


def test_controller_is_the_law_held_for_its_period(law, model):
    ctrl = UvgController(law, period=0.002)
    assert (ctrl.period, ctrl.name) == (0.002, "uvg")
    assert UvgController(law).period == 0.001
    for leg, q, dq in _stance_states(law.reference):
        q7, dq7 = np.r_[q, -0.3], np.r_[dq, 0.1]  # the active biped's torso is ignored
        tau = ctrl.torques(State(0.0, q7, dq7, leg))
        assert tau.tolist() == law.torques(q, leg).tolist()
        assert tau.shape == (4,)


# ------------------------------------------------------------ the law, independently
def _gradient(f, q, h=1e-6):
    """Central differences of scalar f at q (truncation ~h^2 x third derivative)."""
    q = np.asarray(q, float)
    out = np.zeros(len(q))
    for i in range(len(q)):
        dq = np.zeros(len(q))
        dq[i] = h
        out[i] = (f(q + dq) - f(q - dq)) / (2 * h)
    return out


def _stance_states(reference, count=4, seed=3):
    rng = np.random.default_rng(seed)
    return [(leg, *random_stance_state(reference, rng, leg))
            for leg in (1, 2) for _ in range(count // 2)]


@pytest.fixture(scope="module")
def law(design):
    """The law at a* on the passive reference of the design (no gait needed)."""
    return UvgLaw(passive_model(design), A_STAR)


def test_gamma_is_the_gravity_difference_of_the_design_with_its_torso_at_the_hip(design, law):
    """Gamma = G0 - G*, each G the gradient of the potential energy, from the active
    design's parameters by the independent kinematics of physics_support with the torso's
    COM moved onto the hip (DESIGN.md 4: the reference carries the torso mass there)."""
    at_hip = replace(design, torso=replace(design.torso, com=0.0))
    weight = design.total_mass * design.gravity
    for _, q, _ in _stance_states(law.reference):
        def potential(x, slope):
            return potential_energy(at_hip, np.r_[x, 1.2], slope)  # any torso angle

        gamma = (_gradient(lambda x: potential(x, 0.0), q)
                 - _gradient(lambda x: potential(x, A_STAR), q))
        # |Gamma| ~ M g sin|a*| ~ 2.5 N; central differences of V ~ 100 J: 1e-6
        np.testing.assert_allclose(np.asarray(law.gamma(q)).ravel(), gamma, atol=1e-6)
        # the hip rows carry the whole weight's slope component: -M g sin a*
        assert gamma[0] == pytest.approx(-weight * math.sin(A_STAR), rel=1e-6)


def test_reference_is_the_design_with_its_torso_mass_at_the_hip(design, law):
    ref = law.reference.params
    assert not law.reference.has_torso
    assert ref.hip_mass == design.hip_mass + design.torso.mass
    assert ref.total_mass == pytest.approx(design.total_mass, rel=1e-15)
    assert (ref.femur, ref.tibia, ref.gravity) == (design.femur, design.tibia, design.gravity)


def test_law_on_level_ground_replicates_the_slope_dynamics(law):
    """What eq. 7 means: the reference under u0 on level ground has the constrained
    accelerations it has unactuated on the slope a*, at any state of single stance
    (the model's KKT dynamics, not the law's algebra). A law built for -a*, or with a
    term of u0 missing, gives other accelerations."""
    ref = law.reference
    zero = np.zeros(ref.n)
    flipped = UvgLaw(ref, -A_STAR)
    for leg, q, dq in _stance_states(ref):
        level = np.asarray(ref.dynamics[leg](q, dq, law.u0(q, leg), 0.0)[0]).ravel()
        slope = np.asarray(ref.dynamics[leg](q, dq, zero, A_STAR)[0]).ravel()
        passive = np.asarray(ref.dynamics[leg](q, dq, zero, 0.0)[0]).ravel()
        # accelerations of order 10 rad/s^2 through one KKT solve each: rounding only
        np.testing.assert_allclose(level, slope, rtol=0, atol=1e-9)
        # the case is not trivial: the virtual slope changes the motion by far more
        assert np.abs(slope - passive).max() > 1e-2
        wrong = np.asarray(ref.dynamics[leg](q, dq, flipped.u0(q, leg), 0.0)[0]).ravel()
        assert np.abs(wrong - slope).max() > 1e-2
        # the hip cannot be pushed: u0 has no hip components
        assert law.u0(q, leg)[:2].tolist() == [0.0, 0.0]


def test_actuation_is_the_virtual_work_of_the_motors(model):
    """B from the virtual work of each motor's torque on the relative angle it drives:
    hip motors between torso and femur (the torso gets the reaction, eq. 13), knee motors
    on the knee angle. Written from the joint definitions, not from the model."""
    relative = {  # motor -> {coordinate: d(relative angle)/d coordinate}
        "leg1_hip": {2: 1.0, 6: -1.0}, "leg1_knee": {3: 1.0},
        "leg2_hip": {4: 1.0, 6: -1.0}, "leg2_knee": {5: 1.0},
    }
    expected = np.zeros((model.n, 4))
    for col, name in enumerate(MOTOR_NAMES):
        for coordinate, factor in relative[name].items():
            expected[coordinate, col] = factor
    assert model.actuation.tolist() == expected.tolist()
    tau = np.array([1.5, -0.7, 2.5, 0.3])
    assert (model.actuation @ tau)[6] == -(tau[0] + tau[2])  # the torso's reaction
    dq = np.random.default_rng(5).normal(size=model.n)
    np.testing.assert_allclose(model.joint_rates(dq), expected.T @ dq, rtol=0, atol=1e-15)


def test_non_finite_state_is_refused(law):
    ctrl = UvgController(law)
    q = np.zeros(7)
    q[3] = math.nan
    with pytest.raises(ControllerError, match="non-finite"):
        ctrl.law.torques(q, 1)


def test_law_refuses_the_active_model(model):
    # the law replicates the passive reference (torso mass at the hip): built on the
    # active model its Gamma would carry the torso's gravity
    expected = ("UVG: the law is computed on the passive reference biped (torso mass at the "
                "hip), not on the active one: pass gait.passive.passive_model(params)")
    with pytest.raises(UvgError, match=f"^{re.escape(expected)}$"):
        UvgLaw(model, A_STAR)


@pytest.mark.slow
def test_torso_equilibria_balance_u_c(design, model, setup):
    """At both equilibria the torso's gravity torque, the derivative of the design's
    potential energy in the torso angle (independent kinematics), equals the mean of the
    reaction the hip motors put on the torso along the passive step (the active model's
    actuation row applied to the law's torques); the 4th-quadrant one is the minimum
    of potential less u_c's work (stable), the 1st-quadrant one the maximum."""
    t = analyze_torso(design, setup.law, setup.gait)
    traj = passive_step(setup.gait)
    u_c = np.array([(model.actuation @ setup.law.torques(q, int(st)))[TORSO]
                    for q, st in zip(traj.q, traj.stance, strict=True)])
    q = np.r_[traj.q[0][:6], 0.0]

    def potential(theta):
        q[TORSO] = theta
        return potential_energy(design, q, 0.0)

    h = 1e-5  # central differences of V ~ 100 J in theta: ~1e-9 N m
    for theta, curvature in ((t.theta_stable, 1.0), (t.theta_unstable, -1.0)):
        torque = (potential(theta + h) - potential(theta - h)) / (2 * h)
        assert torque == pytest.approx(float(np.mean(u_c)), abs=1e-7)
        second = (potential(theta + h) - 2 * potential(theta) + potential(theta - h)) / h**2
        assert curvature * second > 0
    assert t.u_c_mean == pytest.approx(float(np.mean(u_c)), rel=1e-12)
    assert -math.pi / 2 < t.theta_stable < 0 < t.theta_unstable  # 4th and 1st quadrants
    # the paper's observation (Fig. 2b): u_c is nearly constant over the cycle
    assert (u_c.max() - u_c.min()) < 0.1 * abs(u_c.mean())
    capacity = design.torso.mass * design.gravity * design.torso.com
    assert t.margin == pytest.approx(capacity / np.abs(u_c).max(), rel=1e-12)


@pytest.mark.slow
def test_torso_that_cannot_balance_is_refused_with_the_minimum(design, setup):
    weak = replace(design, torso=replace(design.torso, com=0.005))
    with pytest.raises(TorsoCannotBalance, match=r"need torso.mass \* gravity \* torso.com >"):
        analyze_torso(weak, setup.law, setup.gait)


@pytest.mark.slow
def test_hundred_level_steps_at_the_cost_of_the_slope(uvg_walk):
    rep = uvg_walk
    assert rep.status == "ok", rep.detail
    assert rep.steps_completed == 100
    # eq. 25 uses |power|, the slope's gravity work is signed: the paper finds the two
    # nearly coincident; 15 % is the bound
    assert rep.cot == pytest.approx(rep.cot_theory, rel=0.15)
    assert -90.0 < rep.torso_deg["min"] <= rep.torso_deg["max"] < 0.0  # 4th quadrant
    # the level-ground gait replicates the slope gait (joint angles, deg)
    assert rep.replication_error_deg < 1.0


@pytest.mark.slow
def test_level_gait_replicates_passive_speed_and_period(uvg_walk, setup):
    gait = setup.gait
    # same trajectory => same step period and speed (torso motion perturbs it slightly)
    assert uvg_walk.step_period_s == pytest.approx(gait.step_period, rel=0.01)
    assert uvg_walk.speed_mps == pytest.approx(gait.speed, rel=0.01)


@pytest.mark.slow
def test_without_uvg_the_biped_stops_on_level_ground(model, setup):
    # the control is what sustains the gait: passive on level ground, it runs down
    q0, dq0, stance = setup.initial
    traj = Simulator(model, 0.0, None, SimConfig()).run(q0, dq0, stance, 20)
    assert traj.failure is not None


def _section(model, traj, event):
    """The closed-loop section state just after ``event``, relabelled to leg 1."""
    i = int(np.searchsorted(traj.t, event.time))
    q, dq = traj.q[i], traj.dq[i]
    if event.new_stance == 2:
        q, dq = model.W @ q, model.W @ dq
    return model.reduced_from_state(q, dq)


@pytest.fixture(scope="module")
def limit_cycle(model, setup):
    return uvg_limit_cycle(model, setup)


@pytest.mark.slow
def test_closed_loop_keeps_the_passive_stability(limit_cycle, setup):
    gait = setup.gait
    # UVG replicates the passive dynamics: the leg modes of the closed loop are the
    # passive gait's (finite differences through 1 kHz zero-order hold: 1e-3)
    closed = sorted(np.abs(limit_cycle.eigenvalues), reverse=True)
    passive = sorted(np.abs(gait.eigenvalues), reverse=True)
    assert limit_cycle.stable
    legs = [e for e in closed if abs(e - 1) > 0.01]  # drop the torso's slow pair
    assert legs[0] == pytest.approx(passive[0], abs=1e-3)
    assert limit_cycle.speed == pytest.approx(gait.speed, rel=0.01)


# Rates only: the angles of a section state are tied to the heelstrike geometry (swing
# foot on the ground), so moving one alone would start from an impossible state.
@pytest.mark.parametrize("offset", [(5, 0.02), (5, -0.02), (7, 0.10)],
                         ids=["stance-rate-up", "stance-rate-down", "swing-rate"])
@pytest.mark.slow
def test_converges_to_the_limit_cycle_from_off_cycle_starts(model, setup, limit_cycle, offset):
    """Fig. 4: knee and femoral states at each step's onset approach the limit cycle."""
    z = limit_cycle.z.copy()
    index, delta = offset
    z[index] += delta * (abs(z[index]) if index == 5 else 1.0)
    q0, dq0 = model.state_from_reduced(z, 1)
    traj = Simulator(model, 0.0, setup.controller()).run(q0, dq0, 1, 30)
    assert traj.failure is None, traj.failure
    # Fig. 4's states: the knee and femoral angles at each step's onset (rad). The leg
    # modes decay at the passive rate (|eig| 0.49); what remains is the torso's slow
    # mode (|eig| 0.993 under the paper's law), which the perturbation excites.
    angles = np.r_[0:4]
    distance = np.array([float(np.abs(_section(model, traj, e) - limit_cycle.z)[angles].max())
                         for e in traj.steps])
    assert distance[-1] < 1e-3
    assert distance[-10:].max() < 0.2 * distance[:3].max()


@pytest.fixture(scope="module")
def range_gaits(setup):
    """Passive gaits at five a* across the stable range, continued from -0.6 deg."""
    gait, passive = setup.gait, setup.gait.model
    gaits, z = {}, gait.z
    for a_deg in (-0.5, -0.4):
        gaits[a_deg] = find_gait(passive, math.radians(a_deg), z)
        z = gaits[a_deg].z
    z = gait.z
    for a_deg in (-0.7, -0.75):
        gaits[a_deg] = find_gait(passive, math.radians(a_deg), z)
        z = gaits[a_deg].z
    gaits[-0.6] = gait
    return gaits


@pytest.mark.slow
@pytest.mark.parametrize("a_deg", [-0.4, -0.5, -0.6, -0.7, -0.75])
def test_uvg_walks_across_the_passive_range(model, range_gaits, a_deg):
    gait = range_gaits[a_deg]
    assert gait.stable
    rep = _uvg_walk(model, gait, 20)
    assert rep.status == "ok", rep.detail
    # 20 steps are enough for the COT bound here (the 100-step run above checks it long)
    assert rep.cot == pytest.approx(math.sin(abs(gait.slope)), rel=0.15)
    assert rep.torso_deg["max"] < 0.0


# ------------------------------------------------------------------ torso damping
def test_torso_damping_at_zero_is_the_papers_law_exactly(law):
    """Gain 0 (the default) adds nothing: the controller's torques, the generated C the
    simulator calls with (q, dq) and the interpreted CasADi law are the same numbers."""
    zero = UvgLaw(law.reference, A_STAR, UvgSettings(torso_damping=0.0))
    for leg, q, dq in _stance_states(law.reference):
        q7, dq7 = np.r_[q, -1.2], np.r_[dq, 0.7]
        old = np.asarray(law._uvg[leg](q)).ravel()  # eq. 9 as CasADi evaluates it
        assert zero.torques(q7, leg, dq7).tolist() == old.tolist()
        assert UvgController(zero).torques(State(0.0, q7, dq7, leg)).tolist() == old.tolist()
        assert np.asarray(zero._fast[leg](q, dq)).ravel().tolist() == law.torques(q, leg).tolist()


def test_torso_damping_puts_minus_c_times_the_torso_rate_on_the_torso(law, model):
    """With gain c the hip motors add c/2 dth_c each and nothing else changes: the torso
    receives -c dth_c through the actuation's reaction row (eq. 13), a damping torque
    (it opposes the rate); the knees and the femurs' difference are untouched."""
    c = 0.8
    damped = UvgLaw(law.reference, A_STAR, UvgSettings(torso_damping=c))
    for leg, q, dq in _stance_states(law.reference):
        for rate in (0.35, -1.1):
            q7, dq7 = np.r_[q, -1.2], np.r_[dq, rate]
            tau = UvgController(damped).torques(State(0.0, q7, dq7, leg))
            extra = tau - law.torques(q, leg)
            np.testing.assert_allclose(extra, [c / 2 * rate, 0, c / 2 * rate, 0],
                                       rtol=1e-12, atol=1e-12)
            on_torso = (model.actuation @ extra)[TORSO]
            assert on_torso == pytest.approx(-c * rate, rel=1e-12)
            assert on_torso * rate < 0  # removes the torso's energy
            # the C law the simulator runs is the same expression
            np.testing.assert_allclose(np.asarray(damped._fast[leg](q7, dq7)).ravel(), tau,
                                       rtol=0, atol=1e-14)


def test_torso_damping_is_finite_or_refused(law):
    damped = UvgLaw(law.reference, A_STAR, UvgSettings(torso_damping=100.0))
    rng = np.random.default_rng(11)
    for leg, q, dq in _stance_states(law.reference, count=8):
        # rates far beyond any gait's (1e3 rad/s) still give finite torques
        q7, dq7 = np.r_[q, rng.uniform(-3, 3)], np.r_[dq, rng.uniform(-1e3, 1e3)]
        assert np.all(np.isfinite(damped.torques(q7, leg, dq7)))
    for bad in (math.nan, math.inf):
        with pytest.raises(ControllerError, match="non-finite"):
            damped.torques(np.r_[q, 0.1], 1, np.r_[dq, bad])
    with pytest.raises(ControllerError, match="needs the active biped's q and dq"):
        damped.torques(q, 1, dq)  # the reference has no torso rate
    for gain in (-0.1, math.nan, math.inf):
        with pytest.raises(UvgError, match="torso_damping must be finite and >= 0"):
            UvgSettings(torso_damping=gain)


def test_run_file_sets_a_torso_damping():
    # config/uvg.yaml's gain is the one the slow closed-loop test below checks
    assert RUN_SETTINGS.torso_damping > 0


@pytest.mark.slow
def test_torso_damping_brings_every_closed_loop_eigenvalue_inside_095(model, setup,
                                                                       limit_cycle):
    """The issue's goal at a* = -0.6 deg: |eig| <= 0.95 for the whole UVG closed loop,
    torso pair included, with config/uvg.yaml's gain. Without the term the torso pair
    sits near 1 (only the impacts damp it); with the sign flipped (the term pumping the
    torso) it would be above 1."""
    plain_max = max(abs(limit_cycle.eigenvalues))
    assert plain_max > 0.95  # the undamped torso pair: the term is what is tested
    damped = uvg_setup(model, setup.gait, RUN_SETTINGS)
    cycle = uvg_limit_cycle(model, damped)
    moduli = sorted(np.abs(cycle.eigenvalues), reverse=True)
    assert moduli[0] <= 0.95, moduli[:4]
    # the legs' modes stay the passive gait's (the term acts on the torso's rate only;
    # finite differences through the 1 kHz hold: 1e-2)
    passive = max(abs(setup.gait.eigenvalues))
    assert any(abs(e - passive) < 1e-2 for e in moduli)
    assert cycle.speed == pytest.approx(setup.gait.speed, rel=0.01)


@pytest.mark.slow
def test_torso_damping_puts_the_first_design_inside_095():
    """The same goal on config/biped_v1.yaml (the first, hand-tuned design, whose torso
    pair is 0.9989 under the paper's law): 0.8202 with config/uvg.yaml's gain."""
    candidate = params_mod.load(design_support.REPO / "config" / "biped_v1.yaml")
    active = BipedModel(candidate)
    gait = find_passive_gait(passive_model(candidate), A_STAR)
    cycle = uvg_limit_cycle(active, uvg_setup(active, gait, RUN_SETTINGS))
    assert max(abs(cycle.eigenvalues)) <= 0.95


# ------------------------------------------------------------- settings from a run file
def test_the_run_files_torso_damping_reaches_the_settings():
    """config/uvg.yaml's uvg_controller section sets torso_damping 1.0; the settings
    built from it carry exactly that (the default, 0, is the paper's law: dropping the
    file's value would silently walk another controller)."""
    data = yaml.safe_load((design_support.REPO / "config" / "uvg.yaml").read_text())
    written = data["uvg_controller"]["ros__parameters"]["torso_damping"]
    assert written == 1.0 != UvgSettings().torso_damping
    # built here, not at import (mutation testing forks after the module is imported)
    run_file = check_run_file(design_support.REPO / "config" / "uvg.yaml")
    assert uvg_settings_from(run_file.values["uvg_controller"]) == UvgSettings(
        torso_damping=1.0)


@pytest.mark.parametrize("value", [2, 2.0, "2", "2.0"], ids=["int", "float", "str", "str."])
def test_settings_from_a_mapping_take_its_number_as_a_float_and_ignore_other_keys(value):
    settings = uvg_settings_from({"torso_damping": value, "biped_file": "biped.yaml",
                                  "a_star_deg": -0.6, "control_period": 0.001})
    assert settings == UvgSettings(torso_damping=2.0)
    assert type(settings.torso_damping) is float


def test_settings_from_a_mapping_without_the_key_are_the_defaults():
    assert uvg_settings_from({}) == UvgSettings() == uvg_settings_from({"other": 3.0})
    assert UvgSettings().torso_damping == 0.0


def test_a_bad_torso_damping_in_a_mapping_is_refused():
    with pytest.raises(UvgError, match="torso_damping must be finite and >= 0"):
        uvg_settings_from({"torso_damping": -1.0})
    with pytest.raises(ValueError):
        uvg_settings_from({"torso_damping": "damped"})


@pytest.mark.parametrize("short", ["dq missing", "dq short", "q short"])
def test_the_damped_law_refuses_a_state_without_the_torso_coordinate(law, short):
    """With torso damping the law reads q and dq up to the torso: either one missing or
    short is a ControllerError naming what it needs, whichever of the two is short."""
    damped = UvgLaw(law.reference, A_STAR, UvgSettings(torso_damping=1.0))
    q7, dq7 = np.zeros(TORSO + 1), np.zeros(TORSO + 1)
    q, dq = {"dq missing": (q7, None), "dq short": (q7, dq7[:TORSO]),
             "q short": (q7[:TORSO], dq7)}[short]
    with pytest.raises(ControllerError, match=re.escape(
            "UVG: torso damping needs the active biped's q and dq (>= 7 coordinates, "
            "the torso included)")):
        damped.torques(q, 1, dq)


class _ReferenceWithoutTorsoSlot:
    """A passive reference whose coordinates stop before the torso's index (every
    design of this package has the six of config/biped.yaml): only what UvgLaw reads
    before its guard."""

    has_torso = False
    n = TORSO - 1


@pytest.mark.parametrize("gain", [0.5, 2.0])
def test_torso_damping_on_a_reference_whose_torso_does_not_follow_is_refused(gain):
    with pytest.raises(UvgError, match=re.escape(
            "UVG: torso damping needs the torso right after the reference's 5 "
            "coordinates")):
        UvgLaw(_ReferenceWithoutTorsoSlot(), A_STAR, UvgSettings(torso_damping=gain))
