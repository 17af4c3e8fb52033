"""The common-speed pair through the ROS graph. UVG at the a* of
config/uvg.yaml and NMPC tracking a TOPT step solved here at that UVG walk's speed,
each run with `uvg-ros run` (real nodes, Fast DDS) and analysed from its bag with
`uvg_ros.ros.analyze` over the benchmark's kind of window (SETTLE steps discarded, the
next STEPS measured), against the library's figure of the same window
(``gait.nmpc_walk.cot_window`` of ``gait.walk.walk`` / ``gait.nmpc_walk.walk_nmpc``).

Tolerance 1 %: the graph integrates motor power at the 1 kHz control instants and counts
the interval across a heelstrike in the new step, the library integrates to the impact
instants; over a window that is at most one control period of power at each end,
1 ms against STEPS steps of ~0.6-0.8 s (2e-3 / 2 s = 0.1 %). For NMPC the closed loop
also amplifies the graph's integer-ns time stamps against the library's float time
(test_nmpc.py measured 5.8e-3 in COT over 2 steps); 1 % allows that, not another gait.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml
from run_support import run_stack

from uvg_ros.control.nmpc import NmpcController
from uvg_ros.errors import UvgError
from uvg_ros.gait.nmpc_walk import cot_window, walk_nmpc
from uvg_ros.gait.passive import find_passive_gait, passive_model
from uvg_ros.gait.walk import uvg_setup, walk
from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.optim.guess import guess_from_trajectory, step_speed
from uvg_ros.optim.solution import ToptSettings
from uvg_ros.optim.solve import solve_topt
from uvg_ros.optim.trajectory_file import load, save
from uvg_ros.optim.verify import initial_full_state
from uvg_ros.ros.analyze import analyze, parse_window, step_window

REPO = Path(__file__).resolve().parents[1]
DESIGN = REPO / "config" / "biped.yaml"
SETTLE, STEPS = 2, 3
#: TOPT's grid here: one pass, small (the benchmark's 15 then 40 is not the point).
N = 15
#: Relative COT tolerance, graph against library (module docstring).
COT_TOL = 0.01


def _run_file(template: str, tmp_path: Path, name: str, change) -> Path:
    run = yaml.safe_load((REPO / "config" / template).read_text())
    run["/**"]["ros__parameters"]["biped_file"] = str(DESIGN)
    change(run)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(run))
    return path


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """The UVG walk's library figures and its run file, the TOPT step at its speed
    (a file) and the NMPC walk's library figures and run file."""
    tmp = tmp_path_factory.mktemp("common_speed")
    design = params_mod.load(DESIGN)
    model = BipedModel(design)
    uvg_run = yaml.safe_load((REPO / "config" / "uvg.yaml").read_text())
    a_star = uvg_run["/**"]["ros__parameters"]["a_star_deg"]
    gait = find_passive_gait(passive_model(design), math.radians(a_star))
    setup = uvg_setup(model, gait)
    traj = walk(model, setup.controller(), setup.initial, SETTLE + STEPS)
    uvg = cot_window(model, traj, SETTLE, STEPS)
    assert uvg is not None, traj.status
    seed = guess_from_trajectory(model, traj)
    speed = step_speed(model, seed)
    sol = solve_topt(model, ToptSettings(speed=speed, passes=(N,)), seed)
    assert sol.success, sol.status
    trajectory = save(sol, tmp / "topt_common.json")
    reference = load(trajectory, design)
    rep = walk_nmpc(model, NmpcController(model, reference), SETTLE + STEPS)
    assert rep.trajectory is not None
    nmpc = cot_window(model, rep.trajectory, SETTLE, STEPS)
    assert nmpc is not None, rep.status
    q0, dq0, stance = initial_full_state(model, reference)

    def nmpc_file(run):
        sim = run["biped_sim"]["ros__parameters"]
        sim.update(initial_q=[float(x) for x in q0], initial_dq=[float(x) for x in dq0],
                   initial_stance=int(stance))
        run["nmpc_controller"]["ros__parameters"]["trajectory_file"] = str(trajectory)

    return {"speed": speed, "a_star_deg": a_star, "uvg": uvg, "nmpc": nmpc,
            "uvg_file": _run_file("uvg.yaml", tmp, "uvg_common.yaml", lambda run: None),
            "nmpc_file": _run_file("nmpc.yaml", tmp, "nmpc_common.yaml", nmpc_file)}


def _graph_window(params_file, tmp_path, domain_id, name) -> dict:
    bag = tmp_path / f"{name}.mcap"
    summary = run_stack(params_file, SETTLE + STEPS, bag, domain_id, timeout=600)
    assert summary["status"] == "done" and summary["steps"] == SETTLE + STEPS
    result = analyze(bag, window=(SETTLE, STEPS))
    assert result["missing_topics"] == [] and result["window"] is not None
    return result["window"]


@pytest.mark.slow
@pytest.mark.solo
def test_common_speed_pair_through_the_graph_matches_the_library(pair, tmp_path,
                                                                 domain_id):
    uvg = _graph_window(pair["uvg_file"], tmp_path, domain_id, "uvg")
    nmpc = _graph_window(pair["nmpc_file"], tmp_path, domain_id, "nmpc")
    print(f"common speed {pair['speed']:.4f} m/s (UVG a* {pair['a_star_deg']} deg): "
          f"UVG COT graph {uvg['cot']:.6f} library {pair['uvg']['cot']:.6f} "
          f"({uvg['cot'] / pair['uvg']['cot'] - 1:+.2e}); NMPC graph {nmpc['cot']:.6f} "
          f"library {pair['nmpc']['cot']:.6f} ({nmpc['cot'] / pair['nmpc']['cot'] - 1:+.2e})")
    # the same steps: a window one step early moved UVG's COT by -2.9 % but NMPC's by
    # +6.5e-4 only (its steps cost nearly the same), so the range itself is checked
    for graph, library in ((uvg, pair["uvg"]), (nmpc, pair["nmpc"])):
        assert (graph["first_step"], graph["last_step"]) == (library["first_step"],
                                                             library["last_step"])
    assert uvg["cot"] == pytest.approx(pair["uvg"]["cot"], rel=COT_TOL)
    assert nmpc["cot"] == pytest.approx(pair["nmpc"]["cot"], rel=COT_TOL)


def test_the_window_is_its_steps_energy_over_their_distance():
    per_step = [{"energy_j": e, "distance_m": d} for e, d in ((9.0, 1.0), (1.0, 0.5),
                                                                (2.0, 0.5), (3.0, 1.0))]
    got = step_window(per_step, 10.0, 1, 2)
    assert got == {"cot": 3.0 / (10.0 * 1.0), "energy_j": 3.0, "distance_m": 1.0,
                   "first_step": 2, "last_step": 3}
    assert step_window(per_step, 10.0, 2, 3) is None  # the run closed 4 steps, not 5


@pytest.mark.parametrize("text", ["3", "a,b", "1,2,3", "-1,3", "2,0"])
def test_a_bad_window_is_one_line(text):
    with pytest.raises(UvgError, match="--window"):
        parse_window(text)
