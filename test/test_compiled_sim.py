"""The compiled simulator against the SciPy reference: the same dynamics, the same
steps, fixed points, eigenvalues and failures, the same law in C as in Python, and a
recording on the requested grid."""

from __future__ import annotations

import ctypes
import json
import math
import os
import time
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from physics_support import (
    BIPED_YAML,
    COMPASS_GUESS,
    COMPASS_SLOPE,
    compass_model,
    kneed_model,
)

from uvg_ros.control.uvg import CompiledUvgController, UvgController, UvgLaw, UvgSettings
from uvg_ros.gait import walk as walk_mod
from uvg_ros.gait.passive import find_passive_gait, passive_model
from uvg_ros.gait.poincare import MAP_CONFIG, find_gait, map_jacobian, step_map
from uvg_ros.model import params as params_mod
from uvg_ros.model.codegen import compile_library
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import KNEES, angle_index, leg_joints
from uvg_ros.sim import compiled
from uvg_ros.sim.simulator import SimConfig, Simulator

SCIPY = SimConfig(integrator="scipy")
COMPILED = SimConfig(integrator="compiled")


def _run(model, slope, z, steps, config, controller=None):
    q, dq = model.state_from_reduced(np.asarray(z, float), 1)
    sim = Simulator(model, slope, controller, config)
    if config.integrator == "compiled":
        assert sim.compiled_integrator() is not None, "no compiled integrator here"
    return sim.run(q, dq, 1, steps=steps)


@pytest.fixture(scope="module")
def biped_gait():
    model = passive_model(params_mod.load(BIPED_YAML))
    return find_passive_gait(model, math.radians(-0.6))


@pytest.fixture(scope="module")
def compass_gait():
    return find_passive_gait(compass_model(), COMPASS_SLOPE)


# ------------------------------------------------------------------ the dynamics
@pytest.mark.parametrize("which", ["compass", "kneed", "biped_active"])
def test_projected_dynamics_equal_the_kkt_solve(which):
    model = {"compass": compass_model, "kneed": kneed_model,
             "biped_active": lambda: BipedModel(params_mod.load(BIPED_YAML))}[which]()
    rng = np.random.default_rng(3)
    na = model.n_angles
    for _ in range(10):
        z = rng.normal(0.0, 0.4, 2 * na)
        if model.rigid_knees:  # their constraint holds the knees straight
            z[[1, 3, na + 1, na + 3]] = 0.0
        else:  # one knee pressed into its cap, so the cap's torque is in the sums
            z[1] = -abs(z[1]) * 0.01
        u = np.zeros(model.n)
        u[2:] = rng.normal(0.0, 2.0, model.n - 2)
        for leg in (1, 2):
            dz, lam = (np.asarray(v).ravel() for v in model.rhs_projected[leg](z, u, -0.02))
            # the reference: the KKT solve in full coordinates at the same state
            q, dq = model.reconstruct[leg](z)
            qdd, kkt_lam = (np.asarray(v).ravel() for v in model.dynamics[leg](q, dq, u, -0.02))
            ref_dz = np.concatenate([z[na:], qdd[2:]])
            ref_lam = kkt_lam[:2]
            # two derivations of the same equations: equal to rounding (1e-9 relative)
            assert np.max(np.abs(dz - ref_dz)) < 1e-9 * (1 + np.max(np.abs(ref_dz)))
            assert np.max(np.abs(lam - ref_lam)) < 1e-9 * (1 + np.max(np.abs(ref_lam)))


# ------------------------------------------------------------------ walking
def _assert_runs_agree(a, b):
    assert a.failure is None and b.failure is None, (a.failure, b.failure)
    assert a.steps_completed == b.steps_completed == 10
    # both integrate to rtol 1e-9 from the same state of a stable gait
    assert np.max(np.abs(a.final.q - b.final.q)) < 1e-6
    assert np.max(np.abs(a.final.dq - b.final.dq)) < 1e-6
    times = np.array([[x.time, y.time] for x, y in zip(a.steps, b.steps, strict=True)])
    assert np.max(np.abs(times[:, 0] - times[:, 1])) < 1e-7
    # the same recording grid: one sample per record_dt of each segment, same count
    assert len(a.t) == len(b.t)


def test_ten_compass_steps_agree(compass_gait):
    gait = compass_gait
    _assert_runs_agree(_run(gait.model, gait.slope, gait.z, 10, COMPILED),
                       _run(gait.model, gait.slope, gait.z, 10, SCIPY))


@pytest.mark.slow
def test_ten_biped_steps_agree(biped_gait):
    gait = biped_gait
    _assert_runs_agree(_run(gait.model, gait.slope, gait.z, 10, COMPILED),
                       _run(gait.model, gait.slope, gait.z, 10, SCIPY))


def test_a_phase_that_starts_on_a_kneecap_switch_goes_on(biped_gait):
    """A step may end exactly on a cap switch (the swing knee at its engagement angle,
    extending into the cap): the next step's switch then lies at its very start. The
    retry after the rejection must not shrink the step to that zero distance, which at
    t = 1000 s (step floor 10 ulp = 1.1e-12 s) failed the run as "step size less than
    spacing between numbers"; it takes a small step instead and walks on."""
    gait = biped_gait
    model = gait.model
    sim = Simulator(model, gait.slope, config=COMPILED)
    traj = sim.run(*model.state_from_reduced(gait.z, 1), 1, steps=1)
    strike = int(np.argmax(traj.q[:, KNEES[1]]))  # swing knee flexed most: going back
    q, dq = traj.q[strike], traj.dq[strike]
    z = model.reduced_from_state(q, dq)
    knee = angle_index(KNEES[1])
    assert z[knee] > 0 and z[knee + len(z) // 2] < 0  # flexed, extending
    z[knee] = math.radians(model.params.kneecap.engage_deg)  # exactly on the switch
    sim.reset(*model.state_from_reduced(z, 1), 1, t0=1000.0)
    sim.advance(0.05, np.zeros(4))
    assert sim.failure is None, sim.failure
    assert sim.t == pytest.approx(1000.05, abs=1e-9)


def _assert_gaits_agree(model, slope, z_guess, eigenvalue_tol=1e-6):
    fast = find_gait(model, slope, z_guess, config=replace(MAP_CONFIG, integrator="compiled"))
    # The reference step map at the compiled fixed point: its Jacobian, and the Newton
    # correction to the reference's own fixed point (its distance, to first order).
    config = replace(MAP_CONFIG, integrator="scipy")
    out = step_map(model, slope, fast.z, config=config)
    jac = map_jacobian(model, slope, fast.z, config=config, base=out.z_next)
    mask = model.section_mask
    correction = np.linalg.solve(jac - np.eye(len(jac)), -(out.z_next - fast.z)[mask])
    assert np.max(np.abs(correction)) < 1e-6
    eig = np.sort_complex(fast.eigenvalues), np.sort_complex(np.linalg.eigvals(jac))
    assert np.max(np.abs(eig[0] - eig[1])) < eigenvalue_tol
    assert fast.step_period == pytest.approx(out.step_period, abs=1e-7)


def test_compass_fixed_point_and_eigenvalues_agree():
    _assert_gaits_agree(compass_model(), COMPASS_SLOPE, COMPASS_GUESS)


@pytest.mark.slow
def test_biped_fixed_point_and_eigenvalues_agree(biped_gait):
    # On this stiff-kneecap design the finite-difference eigenvalues at rtol 1e-11 are
    # accurate to ~1e-4 with the compiled map (checked against rtol 1e-13 below: 3e-5 at
    # one fixed point, 2.2e-4 at another 1e-10 away, in CI) and to ~1e-3 with the
    # reference: the swing knee chatters on its cap until heelstrike, and a map error of
    # ~1e-10 there over eps 1e-6 lands in the Jacobian. 1e-6 is out of either's reach.
    model, slope = biped_gait.model, biped_gait.slope
    _assert_gaits_agree(model, slope, biped_gait.z, eigenvalue_tol=2e-3)
    fast = find_gait(model, slope, biped_gait.z, config=replace(MAP_CONFIG, integrator="compiled"))
    tight = replace(MAP_CONFIG, integrator="compiled", rtol=1e-13, atol=1e-14)
    exact = np.sort_complex(np.linalg.eigvals(map_jacobian(model, slope, fast.z, config=tight)))
    assert np.max(np.abs(np.sort_complex(fast.eigenvalues) - exact)) < 5e-4


# ------------------------------------------------------------------ failures
#: The failure scenarios of test_sim.py: (model, slope, section state, steps, kind).
FAILING = {
    "falls_backwards": (compass_model, COMPASS_SLOPE, [0.3, 0, -0.3, 0, 0.8, 0, 0, 0], 3,
                        "fall"),
    "topples_forward": (compass_model, COMPASS_SLOPE, [0.1, 0, -0.1, 0, -3.5, 0, -3.5, 0], 3,
                        "fall"),
    "knee_buckles": (kneed_model, -0.01,
                     [0.0, math.radians(10.0), -0.3, 0.3, math.pi / 2, 0, 0, 0, 0, 0], 3,
                     "knee_buckle"),
    "scuffs": (kneed_model, -0.01, [0.0, 0.0, -0.2, 0.05, math.pi / 2, -0.3, 0, 1.0, 0.0, 0],
               3, "scuff"),
    "trailing_foot": (kneed_model, -0.01,
                      [0.05, 0.0, -0.1, 0.6, math.pi / 2, -1.0, 0.0, 3.0, -1.0, 0.0], 5, None),
    "starts_buckled": (kneed_model, -0.01,
                       [0.0, math.radians(20.0), -0.3, 0.3, math.pi / 2, 0, 0, 0, 0, 0], 3,
                       "knee_buckle"),
    "nonfinite_start": (compass_model, COMPASS_SLOPE, [0.27, 0, -0.27, 0, math.nan, 0, 0, 0],
                        3, "nonfinite"),
}


@pytest.mark.parametrize("scenario", sorted(FAILING))
def test_failures_are_the_reference_failures(scenario):
    make, slope, z, steps, kind = FAILING[scenario]
    model = make()
    a, b = (_run(model, slope, z, steps, cfg) for cfg in (COMPILED, SCIPY))
    assert a.failure is not None and b.failure is not None
    assert (a.failure.kind, a.failure.step) == (b.failure.kind, b.failure.step)
    if kind is not None:  # (the trailing-foot case is whichever the reference says)
        assert a.failure.kind == kind
    # a located crossing: the same time to the event location's accuracy
    assert a.failure.time == pytest.approx(b.failure.time, abs=1e-7)
    assert a.failure.detail.split(" ")[:3] == b.failure.detail.split(" ")[:3]


def test_no_heelstrike_in_time_is_the_reference_fall():
    model, z = compass_model(), COMPASS_GUESS
    a, b = (_run(model, COMPASS_SLOPE, z, 3, replace(cfg, max_step_time=0.1))
            for cfg in (COMPILED, SCIPY))
    assert (a.failure.kind, a.failure.step, a.failure.detail) == (
        b.failure.kind, b.failure.step, b.failure.detail)
    assert a.failure.kind == "fall" and a.failure.time == b.failure.time == 0.1


def test_nonfinite_controller_output_is_reported_as_the_reference_does():
    class Broken:
        period = 0.02

        def torques(self, state):
            return np.array([0.0, math.inf, 0.0, 0.0])

    model = compass_model()
    a, b = (_run(model, COMPASS_SLOPE, COMPASS_GUESS, 3, cfg, Broken())
            for cfg in (COMPILED, SCIPY))
    assert (a.failure.kind, a.failure.step, a.failure.time) == (
        b.failure.kind, b.failure.step, b.failure.time) == ("nonfinite", 0, 0.0)


def test_held_torques_period_by_period_keep_the_guard_table_until_the_phase_changes(
        compass_gait, monkeypatch):
    """Advanced one 1 kHz period at a time (the graph's simulator), the C driver's guard
    table is rewritten only when the watched guards change (a new step, the swing foot
    passing below the ground and back), not every period; and the walk is the one
    advanced in one call per step."""
    gait = compass_gait
    rewrites = []
    original = compiled.StanceIntegrator._set_guards

    def counted(self, watched):
        rewrites.append(watched is not self._watched)
        original(self, watched)

    monkeypatch.setattr(compiled.StanceIntegrator, "_set_guards", counted)
    q, dq = gait.model.state_from_reduced(np.asarray(gait.z, float), 1)
    sim = Simulator(gait.model, gait.slope, None, COMPILED, record=False)
    sim.reset(q, dq, 1)
    while len(sim.steps) < 3 and sim.failure is None:
        sim.advance(0.001, np.zeros(4), max_steps=3 - len(sim.steps))
    assert sim.failure is None and len(rewrites) > 1000  # ~0.7 s steps at 1 kHz
    # The first phase, then per step at most: a new one, foot below, foot back up.
    assert 1 <= sum(rewrites) <= 1 + 3 * len(sim.steps)
    whole = _run(gait.model, gait.slope, gait.z, 3, COMPILED)
    assert [s.time for s in sim.steps] == pytest.approx([s.time for s in whole.steps],
                                                        abs=1e-9)


def test_the_state_after_each_call_is_the_reconstruction_of_its_z(biped_gait):
    """The C call returns the full state at its end (the simulator's ``state`` takes it
    from there): bit for bit what reconstructing z in Python gives, the hip moved to the
    stance foot's X0, period by period and across the heelstrikes of two steps."""
    gait = biped_gait
    q, dq = gait.model.state_from_reduced(np.asarray(gait.z, float), 1)
    sim = Simulator(gait.model, gait.slope, None, COMPILED, record=False)
    sim.reset(q, dq, 1)
    checked = 0
    while len(sim.steps) < 2 and sim.failure is None:
        sim.advance(0.001, np.zeros(4), max_steps=2 - len(sim.steps))
        got = sim.state
        q_ref, dq_ref = gait.model.state_from_reduced(sim.z, sim.stance, sim.x0)
        assert got.t == sim.t and got.stance == sim.stance
        np.testing.assert_array_equal(got.q, q_ref)
        np.testing.assert_array_equal(got.dq, dq_ref)
        checked += 1
    assert sim.failure is None and checked > 500 and sim.x0 != 0.0


# ------------------------------------------------------------------ controllers in C
def _compass_uvg(period, compiled_law):
    """UVG on the compass gait: level ground replicating its 3 deg gait."""
    law = UvgLaw(compass_model(), COMPASS_SLOPE)
    return (CompiledUvgController if compiled_law else UvgController)(law, period)


def test_compiled_law_is_the_python_law_held_each_period(compass_gait):
    model, z = compass_gait.model, compass_gait.z
    in_c = Simulator(model, 0.0, _compass_uvg(0.01, True), COMPILED)
    assert compiled.compiled_law(in_c.controller) is not None
    q, dq = model.state_from_reduced(z, 1)
    a = in_c.run(q, dq, 1, steps=3)
    b = Simulator(model, 0.0, _compass_uvg(0.01, False), COMPILED).run(q, dq, 1, steps=3)
    assert a.failure is None and b.failure is None and a.steps_completed == 3
    # the same calls of the same compiled law at the same times: equal to rounding
    for x, y in zip(a.steps, b.steps, strict=True):
        assert x.time == pytest.approx(y.time, abs=1e-9)
    assert np.max(np.abs(a.final.q - b.final.q)) < 1e-9
    assert np.array_equal(a.t, b.t) and np.max(np.abs(a.tau - b.tau)) < 1e-9


def test_compiled_law_with_torso_damping_reads_the_torso_rate_in_c():
    """The torso-damping term needs dq: the C driver passes (q, dq) to the law, so the
    active biped's walk with the law in C equals the one with the law in Python."""
    design = params_mod.load(Path(__file__).resolve().parents[1] / "config" / "biped.yaml")
    active = BipedModel(design)
    gait = walk_mod.verified_passive_gait(passive_model(design), math.radians(-0.6))
    runs = []
    for compiled_law in (True, False):
        setup = walk_mod.uvg_setup(active, gait, UvgSettings(torso_damping=2.0))
        ctrl = (CompiledUvgController if compiled_law else UvgController)(setup.law, 0.001)
        sim = Simulator(active, 0.0, ctrl, COMPILED)
        assert (compiled.compiled_law(ctrl, active.n) is not None) == compiled_law
        q, dq, stance = setup.initial
        dq = dq.copy()
        dq[6] = 0.3  # a torso swinging, so the term acts
        runs.append(sim.run(q, dq, stance, steps=1))
    a, b = runs
    assert a.failure is None and b.failure is None and a.steps_completed == 1
    assert a.steps[0].time == pytest.approx(b.steps[0].time, abs=1e-9)
    assert np.max(np.abs(a.final.dq - b.final.dq)) < 1e-8
    # the term acted: the hip torques differ from the undamped law's by c/2 dth_c
    undamped = UvgLaw(passive_model(design), math.radians(-0.6))
    assert abs(a.tau[0, 0] - undamped.torques(a.q[0], 1)[0]) == pytest.approx(a.dq[0, 6], rel=1e-9)
    # a law for a model with a torso is not offered to a simulation of one without
    assert compiled.compiled_law(CompiledUvgController(setup.law), 6) is None


def test_continuous_compiled_law_agrees_with_the_reference(compass_gait):
    model, z = compass_gait.model, compass_gait.z
    q, dq = model.state_from_reduced(z, 1)
    a = Simulator(model, 0.0, _compass_uvg(0.0, True), COMPILED).run(q, dq, 1, steps=2)
    # a Python controller with period 0 runs on the reference path
    python_law = Simulator(model, 0.0, _compass_uvg(0.0, False), COMPILED)
    b = python_law.run(q, dq, 1, steps=2)
    assert a.failure is None and b.failure is None and a.steps_completed == 2
    # UVG on level ground replicates the slope gait: the steps end where it does
    for x, y in zip(a.steps, b.steps, strict=True):
        assert x.time == pytest.approx(y.time, abs=1e-7)
    assert np.max(np.abs(a.final.q - b.final.q)) < 1e-6


# ------------------------------------------------------------------ recording
def test_samples_are_on_the_requested_grid_with_their_forces(compass_gait):
    model = compass_gait.model
    dt = 0.004
    traj = _run(model, compass_gait.slope, compass_gait.z, 2,
                replace(COMPILED, record_dt=dt))
    first = traj.t < traj.steps[0].time
    gaps = np.diff(traj.t[first])
    # dt apart, except where a segment restarts: the swing foot's dip through the
    # ground at mid-stance (down, then up again) is two events of the compass gait
    off_grid = ~np.isclose(gaps, dt, rtol=0, atol=1e-12)
    assert np.sum(off_grid) == 2 and np.all(gaps[off_grid] < dt)
    i = len(traj.t[first]) // 2
    z = model.reduced_from_state(traj.q[i], traj.dq[i])
    lam = np.asarray(model.grf[1](z, model.actuation @ traj.tau[i], compass_gait.slope))
    assert traj.lam[i] == pytest.approx(lam.ravel()[:2], rel=1e-9)
    stance_knee = leg_joints(1)[1]
    assert np.all(traj.q[first][:, stance_knee] == 0.0)  # rigid knees stay straight


# ------------------------------------------------------------------ build
def test_the_library_name_hashes_the_driver_source(tmp_path, monkeypatch):
    monkeypatch.setenv("UVG_ROS_CACHE", str(tmp_path))
    x = ca.SX.sym("x")
    functions = {"twice": ca.Function("twice", [x], [2 * x])}
    lib_a, fa = compile_library(functions, "probe", "int probe_a(void) { return 1; }",
                                ("-O2",))
    lib_b, fb = compile_library(functions, "probe", "int probe_b(void) { return 2; }",
                                ("-O2",))
    assert lib_a is not None and lib_b is not None
    assert len(list(tmp_path.glob("probe_*.so"))) == 2
    assert lib_b.probe_b() == 2 and float(fb["twice"](3.0)[0]) == 6.0
    source = compiled.driver_source()
    assert "DOP_E5" in source and "uvg_advance" in source


def test_the_library_name_hashes_the_driver_file(tmp_path, monkeypatch):
    """An edit of hybrid_dop853.c names another library: a stale build is never loaded."""
    from uvg_ros.model import codegen

    monkeypatch.setenv("UVG_ROS_CACHE", str(tmp_path))
    functions = compiled.flow_functions(compass_model())
    source = compiled.driver_source()
    assert source.endswith(compiled.resources.files("uvg_ros.sim").joinpath(
        "hybrid_dop853.c").read_text())
    name = codegen.library_name(functions, "hybrid", source, compiled.FLAGS)
    assert codegen.library_name(functions, "hybrid", source, compiled.FLAGS) == name
    edited = source.replace("SAFETY = 0.9", "SAFETY = 0.8")
    assert edited != source
    assert codegen.library_name(functions, "hybrid", edited, compiled.FLAGS) != name


def test_the_driver_reports_the_layout_its_ctypes_mirror_has():
    lib = compiled.library(compass_model())
    assert lib is not None, "no compiled integrator here"
    reported = compiled.driver_layout(lib.lib)
    assert reported == compiled.expected_layout()
    # every field of every mirrored struct is compared, not only the sizes
    for name, struct in (("problem", compiled._Problem), ("run", compiled._Run)):
        assert {f"{name}.{field}" for field, *_ in struct._fields_} <= set(reported)


def test_a_ctypes_mirror_that_differs_from_the_driver_is_refused_at_load(monkeypatch):
    """A field dropped from the mirror (the driver writes past it) and a constant that
    differs are named in the error, before any call into C."""
    model = compass_model()
    assert compiled.library(model) is not None, "no compiled integrator here"

    class ShortRun(ctypes.Structure):
        _fields_ = compiled._Run._fields_[:-1]

    monkeypatch.setattr(compiled, "_Run", ShortRun)
    with pytest.raises(compiled.LayoutMismatch, match=r"run\.dq: C \d+, ctypes absent.*"
                                                       r"sizeof\(run\): C \d+, ctypes \d+"):
        compiled._Library(model)
    monkeypatch.undo()
    monkeypatch.setattr(compiled, "_NG_MAX", compiled._NG_MAX + 1)
    with pytest.raises(compiled.LayoutMismatch, match=r"^[^;]*NG_MAX: C 8, ctypes 9$"):
        compiled._Library(model)


def test_the_tableau_is_scipys_whether_read_from_scipy_or_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("UVG_ROS_CACHE", str(tmp_path))
    scipys = compiled._tableau_from_scipy()
    assert compiled.tableau_source() == scipys  # cold: read from SciPy and kept
    (path,) = (tmp_path / "dop853_tableau").glob("*.json")
    assert compiled.tableau_source() == scipys  # warm: the same text, so the same library
    key = json.loads(path.read_text())["key"]
    for damaged in (scipys[:len(scipys) // 2], "/* another */\n" + scipys):
        path.write_text(json.dumps({"key": key, "value": damaged}))
        assert compiled.tableau_source() == scipys


def test_a_cached_design_starts_without_scipys_optimiser_or_integrator(tmp_path):
    """What every node of a run does at its start (load the design; biped_sim also names
    its compiled driver): with the design cache warm, no SciPy optimiser (the foot's fit)
    or integrator (DOP853's tableau). Each import took ~0.4-0.6 s of a process's start."""
    import subprocess
    import sys

    code = ("import sys; from uvg_ros.model import params; "
            "from uvg_ros.sim.compiled import tableau_source; "
            "params.load(sys.argv[1]); tableau_source(); "
            "print(sorted(m for m in ('scipy.optimize', 'scipy.integrate') "
            "if m in sys.modules))")
    env = {**os.environ, "UVG_ROS_CACHE": str(tmp_path)}
    imported = [subprocess.run([sys.executable, "-c", code, str(BIPED_YAML)], env=env,
                               capture_output=True, text=True, check=True).stdout.strip()
                for _ in range(2)]
    assert imported == ["['scipy.integrate', 'scipy.optimize']", "[]"]


def test_builders_of_one_library_at_once_compile_it_once(tmp_path, monkeypatch):
    """Two builders asking for the same library at the same moment (node processes
    started together, Dask workers, parallel tests): the first compiles, the second
    waits for the lock and loads that library. Threads stand in for processes: flock
    locks belong to each open file, so two opens in one process exclude each other."""
    import subprocess
    import threading

    from uvg_ros.model import codegen

    monkeypatch.setenv("UVG_ROS_CACHE", str(tmp_path))
    x = ca.SX.sym("x")
    functions = {"thrice": ca.Function("thrice", [x], [3 * x])}
    compiles = []
    run = subprocess.run

    def slow_compiler(cmd, **kwargs):
        compiles.append(cmd)
        time.sleep(0.5)  # both builders are past the cache check before either is done
        return run(cmd, **kwargs)

    monkeypatch.setattr(codegen.subprocess, "run", slow_compiler)
    both_started = threading.Barrier(2)
    results = []

    def build():
        both_started.wait()
        results.append(compile_library(functions, "lockprobe"))

    threads = [threading.Thread(target=build) for _ in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    assert len(results) == 2 and all(lib is not None for lib, _ in results)
    assert [float(fns["thrice"](2.0)[0]) for _, fns in results] == [6.0, 6.0]
    assert len(compiles) == 1
    assert len(list(tmp_path.glob("lockprobe_*.so"))) == 1


def test_unknown_integrator_is_refused():
    with pytest.raises(ValueError, match="integrator"):
        SimConfig(integrator="euler")


# ------------------------------------------------------------------ startup
def test_a_solved_gait_is_read_back_from_the_design_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("UVG_ROS_CACHE", str(tmp_path))
    model = compass_model()
    solved = walk_mod.verified_passive_gait(model, COMPASS_SLOPE)

    def must_not_solve(*args, **kwargs):
        raise AssertionError("the cached gait was solved again")

    monkeypatch.setattr(walk_mod, "find_passive_gait", must_not_solve)
    cached = walk_mod.verified_passive_gait(model, COMPASS_SLOPE)
    assert np.array_equal(cached.z, solved.z) and cached.model is model
    assert np.array_equal(cached.eigenvalues, solved.eigenvalues)
    assert cached.step_period == solved.step_period and cached.stable == solved.stable
    # another design (or slope) is another entry: it would be solved
    heavier = BipedModel(replace(model.params, hip_mass=model.params.hip_mass + 1.0))
    with pytest.raises(AssertionError, match="solved again"):
        walk_mod.verified_passive_gait(heavier, COMPASS_SLOPE)
    with pytest.raises(AssertionError, match="solved again"):
        walk_mod.verified_passive_gait(model, COMPASS_SLOPE * 1.01)


@pytest.mark.parametrize(("period", "in_c"), [(None, False), (0.01, True), (0.01, False)])
def test_reporting_each_step_leaves_the_walk_unchanged(compass_gait, period, in_c):
    """``run(on_step=...)`` (progress) stops each call at a heelstrike: the same steps,
    samples and final state, bit for bit, for passive, law-in-C and held walks."""
    model, z = compass_gait.model, compass_gait.z
    q, dq = model.state_from_reduced(z, 1)
    slope = COMPASS_SLOPE if period is None else 0.0

    def sim():
        ctrl = None if period is None else _compass_uvg(period, in_c)
        return Simulator(model, slope, ctrl, COMPILED)

    seen = []
    plain = sim().run(q, dq, 1, steps=4)
    reported = sim().run(q, dq, 1, steps=4, on_step=seen.append)
    assert [e.step for e in seen] == [1, 2, 3, 4]
    assert seen == reported.steps == plain.steps
    assert np.array_equal(plain.t, reported.t) and np.array_equal(plain.q, reported.q)
    assert np.array_equal(plain.final.q, reported.final.q)
