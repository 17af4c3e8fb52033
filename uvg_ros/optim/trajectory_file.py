"""The TOPT trajectory file: a solved step as JSON, written by ``uvg-ros topt`` and read
by the NMPC controller, its node and the launcher.

Format (``FORMAT``, ``VERSION``)::

    format "uvg_ros.topt_trajectory", version 3
    params          the biped parameters (params.to_dict) the step was solved for
    params_sha256   hash of that mapping (canonical JSON), for display
    status          IPOPT return status of the last pass (only Solve_Succeeded written)
    objective       "effort" (cost in N^2 m^2 s) or "cot" (cost dimensionless, eq. 25
                    plus its regulariser; cot_objective its eq. 25 alone)
    min_clearance_m the swing foot's clearance on the interpolant (metrics.clearance)
    speed_mps, step_period_s, cost, max_constraint_violation,
    max_collocation_defect, cot_open_loop, cot_net_open_loop (net motor work over
    M g distance), slope_rad, N, stance_leg (1), guess
    cost_uvg        J of UVG's step at this speed on this grid (null: no UVG step)
    uvg_check       that evaluation: cost, per-group violations, feasible
    energy_audit    EnergyAudit fields (J): motor_work_net, motor_work_abs,
                    impact_loss, kneecap_dissipation, energy_change, residual,
                    residual_rel; energy_audit_residual = residual_rel
    starts          the multi-start record [{start, status, N, cost, step_period_s,
                    cot_open_loop, cot_net_open_loop, energy_audit_residual}]
    settings        every ToptSettings field
    passes          [{N, status, iterations, solve_time_s, cost}]
    state_names     STATE_NAMES: the joint coordinates of uvg_ros.model.names, then
                    their rates (leg1_hip, ..., torso, leg1_hip_rate, ..., torso_rate)
    input_names     MOTOR_NAMES (leg1_hip, leg1_knee, leg2_hip, leg2_knee)
    t  (N+1,) s from the step's start (just after a heelstrike)
    z  (N+1, 10) minimal state in state_names order (rad, rad/s)
    dz (N+1, 10) its time derivative (model.rhs at the nodes)
    u  (N+1, 4)  motor torques in input_names order (N m)
    cap (N+1, 2) rigid-cap torques (N m, leg1_knee, leg2_knee), or null (compliant)
    cap_locks (N+1, 2) the cap schedule (knee on its cap), or null

Version 1 named the states th1f..dth_c and the inputs hip1..knee2; version 2 had
knees >= 0 with the compliant cap never engaged; both are refused.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict
from pathlib import Path

import numpy as np

from uvg_ros.model.fingerprint import ModelMismatch, check_model, fingerprint_sha256
from uvg_ros.model.names import COORDINATES, JOINTS, MOTOR_NAMES
from uvg_ros.model.params import BipedParams
from uvg_ros.optim.solution import (
    PassResult,
    ToptError,
    ToptSettings,
    ToptSolution,
    status_words,
)

FORMAT = "uvg_ros.topt_trajectory"
VERSION = 3

_JOINT_NAMES: tuple[str, ...] = tuple(COORDINATES[JOINTS])
#: Names of the rows of z: the joint coordinates, then their rates.
STATE_NAMES = _JOINT_NAMES + tuple(f"{name}_rate" for name in _JOINT_NAMES)
#: Names of the rows of u: the motors.
INPUT_NAMES = MOTOR_NAMES


def to_json(sol: ToptSolution) -> dict:
    """The file's content (plain JSON data) for a solution."""
    return {
        "format": FORMAT, "version": VERSION,
        "params": sol.params, "params_sha256": fingerprint_sha256(sol.params),
        "status": sol.status, "speed_mps": sol.speed, "step_period_s": sol.period,
        "cost": sol.cost, "max_constraint_violation": sol.max_violation,
        "max_collocation_defect": sol.max_defect, "cot_open_loop": sol.cot_open_loop,
        "cot_net_open_loop": sol.cot_net_open_loop, "cost_uvg": sol.cost_uvg,
        "uvg_check": sol.uvg_check, "energy_audit": sol.energy_audit,
        "energy_audit_residual": sol.energy_audit.get("residual_rel"),
        "objective": sol.settings.objective,
        "min_clearance_m": _finite_or_none(sol.min_clearance_m),
        "cot_objective": _finite_or_none(sol.cot_objective),
        "starts": sol.starts,
        "slope_rad": sol.settings.slope, "N": sol.N, "stance_leg": 1, "guess": sol.guess,
        "settings": sol.settings.to_dict(),
        "passes": [asdict(p) for p in sol.passes],
        "state_names": list(STATE_NAMES), "input_names": list(INPUT_NAMES),
        "t": sol.t.tolist(), "z": sol.z.T.tolist(), "dz": sol.dz.T.tolist(),
        "u": sol.u.T.tolist(),
        "cap": sol.cap.T.tolist() if sol.cap is not None else None,
        "cap_locks": sol.locks.T.tolist() if sol.locks is not None else None,
    }


def _finite_or_none(value: float):
    return float(value) if math.isfinite(value) else None


def _read_later_figures(sol: ToptSolution, data: dict):
    """Figures added since the format's first files (absent or null: NaN)."""
    for name in ("min_clearance_m", "cot_objective"):
        if data.get(name) is not None:
            setattr(sol, name, float(data[name]))


def save(sol: ToptSolution, path) -> Path:
    """Write the trajectory file (atomically). Refuses an unsuccessful solution."""
    if not sol.success:
        raise ToptError(f"not writing a trajectory file for a failed solve: IPOPT "
                        f"{status_words(sol.status)}")
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(to_json(sol), indent=1, allow_nan=False) + "\n")
    os.replace(tmp, path)
    return path


def load(path, params: BipedParams | None = None) -> ToptSolution:
    """Read a trajectory file; with ``params``, refuse one solved for another model.
    Raises ToptError naming the file and the problem."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ToptError(f"{path}: no such trajectory file") from None
    except (OSError, ValueError) as err:
        raise ToptError(f"{path}: not a trajectory file ({err})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ToptError(f"{path}: not a TOPT trajectory file (format {FORMAT!r} expected)")
    version = data.get("version")
    if isinstance(version, int) and not isinstance(version, bool) and version < VERSION:
        speed = data.get("speed_mps")
        speed = f"{speed:.4g}" if isinstance(speed, (int, float)) else "<m/s>"
        raise ToptError(f"{path}: trajectory file version {version} is older than this "
                        f"one ({VERSION}); write it again with uvg-ros topt --params "
                        f"<design.yaml> --speed {speed} -o {path}")
    if version != VERSION:
        raise ToptError(f"{path}: trajectory file version {version!r} is not "
                        f"supported (this is version {VERSION})")
    try:
        if data["status"] != "Solve_Succeeded":
            raise ToptError(f"{path}: the trajectory's solve did not succeed "
                            f"({status_words(data['status'])})")
        t = np.asarray(data["t"], float)
        z, dz = np.asarray(data["z"], float).T, np.asarray(data["dz"], float).T
        u = np.asarray(data["u"], float).T
        N = int(data["N"])
        known = set(ToptSettings.__dataclass_fields__)
        given = {k: v for k, v in data["settings"].items() if k in known}
        given["passes"] = tuple(given.get("passes", ()))
        given["period_bounds"] = tuple(given.get("period_bounds", (0.3, 2.0)))
        settings = ToptSettings(**given)
        sol = ToptSolution(data["params"], settings, t, z, dz, u, float(data["cost"]),
                           data["status"], float(data["max_constraint_violation"]),
                           float(data["max_collocation_defect"]),
                           [PassResult(**p) for p in data["passes"]],
                           float(data["cot_open_loop"]), float(data["speed_mps"]),
                           str(data.get("guess", "")))
        if data.get("cap") is not None:
            sol.cap = np.asarray(data["cap"], float).T
            sol.locks = np.asarray(data["cap_locks"], bool).T
        sol.cot_net_open_loop = float(data["cot_net_open_loop"])
        sol.cost_uvg = None if data["cost_uvg"] is None else float(data["cost_uvg"])
        sol.uvg_check, sol.energy_audit = dict(data["uvg_check"]), dict(data["energy_audit"])
        sol.starts = list(data["starts"])
        _read_later_figures(sol, data)
    except ToptError:
        raise
    except (KeyError, TypeError, ValueError) as err:
        raise ToptError(f"{path}: malformed trajectory file ({type(err).__name__}: "
                        f"{err})") from None
    shapes_ok = (t.shape == (N + 1,) and z.shape == (10, N + 1) and dz.shape == (10, N + 1)
                 and u.shape == (4, N + 1) and N >= 1
                 and (sol.cap is None or (sol.cap.shape == (2, N + 1)
                                          and sol.locks is not None
                                          and sol.locks.shape == (2, N + 1))))
    if not shapes_ok:
        raise ToptError(f"{path}: trajectory arrays do not match N = {N}")
    if not all(np.all(np.isfinite(a)) for a in (t, z, dz, u, sol.caps)):
        raise ToptError(f"{path}: trajectory holds non-finite values")
    if params is not None:
        try:
            check_model(sol.params, params, str(path))
        except ModelMismatch as err:
            raise ToptError(str(err)) from None
    return sol
