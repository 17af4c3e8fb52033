"""The benchmark's figures in the paper's style (PNG), from results.json and traces.json.

Fig. 8 torso angle and Fig. 9 joint torques (mean and range against speed), Fig. 10 COT
against speed (UVG, sin|a*|, each TOPT open loop and TOPT+NMPC), at the common speed Fig. 6
(phase planes of femur, knee, torso) and Fig. 7 (motor power over a step), and the cost
of one controller update against speed; every TOPT family (``FAMILIES``: the TOPT
objective) has its own curves. Colours as the paper's: UVG blue, TOPT(effort)+NMPC
purple.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from uvg_ros.benchmark.sweep import trace_key  # noqa: E402
from uvg_ros.model.names import MOTOR_NAMES  # noqa: E402
from uvg_ros.report.plots import save_figure  # noqa: E402

UVG_COLOUR = "tab:blue"
#: Per TOPT objective: (label, closed-loop colour (TOPT+NMPC), open-loop colour (TOPT)).
FAMILIES = {"effort": (r"TOPT($\int u^2$)", "tab:purple", "tab:orange"),
            "cot": ("TOPT(COT)", "tab:red", "tab:green")}


def family(row: dict) -> str:
    """The TOPT objective of a TOPT+NMPC row (rows written before there were two: effort)."""
    return row.get("objective", "effort")


def families(results: dict) -> list[str]:
    """The TOPT objectives present in ``results``, in ``FAMILIES`` order."""
    present = {family(r) for r in results["topt_nmpc"]}
    return [f for f in FAMILIES if f in present]


def ok_rows(results: dict, method: str, objective: str | None = None) -> list[dict]:
    """The rows of ``method`` that walked, by speed; TOPT+NMPC rows of ``objective`` only
    when it is given."""
    rows = [r for r in results[method] if r["status"] == "ok"
            and (objective is None or family(r) == objective)]
    return sorted(rows, key=lambda r: r["speed_mps"])


def common_speed(results: dict, target: float = 0.30,
                 objective: str = "effort") -> tuple[dict, dict] | None:
    """(UVG row, TOPT(``objective``)+NMPC row) at the UVG speed nearest ``target`` m/s
    (the paper's 0.30) that both walked; None when they share no speed."""
    nmpc = {round(r["speed_mps"], 9): r for r in ok_rows(results, "topt_nmpc", objective)}

    def asked(u):  # the speed TOPT was given for UVG's point: its seed step's
        return round(u.get("seed_speed_mps", u["speed_mps"]), 9)

    pairs = [(u, nmpc[asked(u)]) for u in ok_rows(results, "uvg") if asked(u) in nmpc]
    if not pairs:
        return None
    return min(pairs, key=lambda p: abs(p[0]["speed_mps"] - target))


def _band(ax, rows, key, colour, label, speed_key="speed_mps"):
    """Mean as a line with markers, [min, max] as error bars."""
    rows = [r for r in rows if r.get(key)]
    if not rows:
        return
    v = np.array([r[speed_key] for r in rows])
    mean = np.array([r[key]["mean"] for r in rows])
    lo = mean - np.array([r[key]["min"] for r in rows])
    hi = np.array([r[key]["max"] for r in rows]) - mean
    ax.errorbar(v, mean, yerr=[lo, hi], fmt="o-", color=colour, capsize=3, label=label)


def _finish_against_speed(fig, ax, ylabel: str, title: str, path: Path,
                          log: bool = False) -> str:
    """Labels, legend and grid of a figure against walking speed; saves it."""
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("walking speed (m/s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend()
    ax.grid(True, which="both" if log else "major", alpha=0.3)
    return save_figure(fig, path)


def fig8_torso(results: dict, path: Path) -> str:
    fig, ax = plt.subplots(figsize=(6, 4))
    for objective in families(results):
        label, colour, _ = FAMILIES[objective]
        _band(ax, ok_rows(results, "topt_nmpc", objective), "torso_deg", colour,
              f"{label}+NMPC")
    _band(ax, ok_rows(results, "uvg"), "torso_deg", UVG_COLOUR, "UVG")  # on top
    return _finish_against_speed(fig, ax, r"torso angle $\theta_c$ (deg)",
                                 "Fig. 8: torso angle, mean and range", path)


def _per_motor(draw, ylabel: str, xlabel: str, title: str, path: Path) -> str:
    """A 2 x 2 grid with one panel per motor (MOTOR_NAMES order): ``draw(ax, motor)``
    fills each; the legend goes in the first."""
    fig, axes = plt.subplots(2, 2, figsize=(9, 6), sharex=True)
    for ax, motor in zip(axes.flat, MOTOR_NAMES, strict=True):
        draw(ax, motor)
        ax.set_title(motor)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel(xlabel)
    axes[0, 0].legend()
    fig.suptitle(title)
    return save_figure(fig, path)


def fig9_torques(results: dict, path: Path) -> str:
    methods = [("topt_nmpc", o, FAMILIES[o][1], f"{FAMILIES[o][0]}+NMPC")
               for o in families(results)] + [("uvg", None, UVG_COLOUR, "UVG")]

    def draw(ax, motor):
        for method, objective, colour, label in methods:  # UVG drawn on top
            rows = [{**r, "_t": r["torque_Nm"][motor]}
                    for r in ok_rows(results, method, objective)]
            _band(ax, rows, "_t", colour, label)
    return _per_motor(draw, "torque (N m)", "walking speed (m/s)",
                      "Fig. 9: joint torques, mean and range", path)


def fig10_cot(results: dict, path: Path) -> str:
    fig, ax = plt.subplots(figsize=(7, 4.8))
    uvg = ok_rows(results, "uvg")
    if uvg:
        v = [r["speed_mps"] for r in uvg]
        ax.plot(v, [r["cot"] for r in uvg], "o-", color=UVG_COLOUR, label="UVG")
        ax.plot(v, [r["cot_theory"] for r in uvg], "x--", color=UVG_COLOUR,
                label=r"UVG theory $\sin|a_*|$")
    for objective in families(results):
        label, closed, open_loop = FAMILIES[objective]
        # TOPT's own COT wherever it solved (also where NMPC then failed); not for a
        # solve that stopped short of optimal
        solved = sorted([r for r in results["topt_nmpc"] if family(r) == objective
                         and r.get("cot_topt") is not None
                         and r.get("topt_status", "Solve_Succeeded") == "Solve_Succeeded"],
                        key=lambda r: r["speed_mps"])
        nmpc = ok_rows(results, "topt_nmpc", objective)
        if solved:
            ax.plot([r["speed_mps"] for r in solved], [r["cot_topt"] for r in solved],
                    "s--", color=open_loop, label=f"{label} (open loop)")
        if nmpc:
            ax.plot([r["speed_mps"] for r in nmpc], [r["cot_nmpc"] for r in nmpc], "s-",
                    color=closed, label=f"{label}+NMPC")
    return _finish_against_speed(fig, ax, "cost of transport (eq. 25)",
                                 "Fig. 10: cost of transport", path, log=True)


def _walks(uvg_trace: dict, nmpc_traces: dict) -> list[tuple]:
    """(trace, colour, line style, label) of UVG and of each family's NMPC walk."""
    out = [(uvg_trace, UVG_COLOUR, "-", "UVG")]
    out += [(trace, FAMILIES[o][1], "--", f"{FAMILIES[o][0]}+NMPC")
            for o, trace in nmpc_traces.items()]
    return out


def fig6_phase_planes(uvg_trace: dict, nmpc_traces: dict, speed: float, path: Path) -> str:
    """``nmpc_traces``: each family's TOPT+NMPC gait cycle, by objective."""
    names = [n for n in ("femur", "knee", "torso") if f"{n}_deg" in uvg_trace]
    fig, axes = plt.subplots(1, len(names), figsize=(4 * len(names), 3.8))
    for ax, name in zip(np.atleast_1d(axes), names, strict=True):
        for trace, colour, style, label in _walks(uvg_trace, nmpc_traces):
            ax.plot(trace[f"{name}_deg"], trace[f"{name}_rate_deg_s"], style, color=colour,
                    label=label)
        ax.set_xlabel(f"{name} angle (deg)")
        ax.set_ylabel(f"{name} rate (deg/s)")
        ax.grid(True, alpha=0.3)
    np.atleast_1d(axes)[0].legend()
    fig.suptitle(f"Fig. 6: phase planes (leg 1, one gait cycle) at {speed:.3f} m/s")
    return save_figure(fig, path)


def fig7_power(uvg_trace: dict, nmpc_traces: dict, speed: float, path: Path) -> str:
    def draw(ax, motor):
        for trace, colour, _, label in _walks(uvg_trace, nmpc_traces):
            t = np.asarray(trace["t_s"])
            p = np.asarray(trace["power_W"][motor])
            ax.plot(t, p, color=colour, label=label)
            ax.fill_between(t, 0, np.abs(p), color=colour, alpha=0.15)
    return _per_motor(draw, "power (W)", "time in the gait cycle (s)",
                      f"Fig. 7: motor power over one gait cycle at {speed:.3f} m/s "
                      "(shaded: |power|)", path)


def update_cost(results: dict, path: Path) -> str:
    fig, ax = plt.subplots(figsize=(6, 4))
    uvg = ok_rows(results, "uvg")
    if uvg:
        ax.plot([r["speed_mps"] for r in uvg], [r["update_us"] for r in uvg], "o-",
                color=UVG_COLOUR, label="UVG (closed form)")
    for objective in families(results):
        label, colour, _ = FAMILIES[objective]
        nmpc = ok_rows(results, "topt_nmpc", objective)
        if nmpc:
            ax.plot([r["speed_mps"] for r in nmpc], [1e3 * r["update_ms"] for r in nmpc],
                    "s-", color=colour, label=f"NMPC on {label} (median solve)")
    return _finish_against_speed(fig, ax, "time per update (us)",
                                 "Cost of one controller update", path, log=True)


def common_traces(results: dict, traces: dict) -> tuple[dict, dict, float] | None:
    """(UVG's gait cycle, {objective: TOPT+NMPC's}, speed) at the common speed of the
    first family (the paper's eq. 26), each other family's at the same speed where it
    walked it; None without a common speed or its traces."""
    found = families(results)
    pair = common_speed(results, objective=found[0]) if found else None
    if pair is None:
        return None
    uvg, first = pair
    ut = traces["uvg"].get(f"{uvg['a_star_deg']:g}")
    nmpc = {}
    for objective in found:
        row = next((r for r in ok_rows(results, "topt_nmpc", objective)
                    if r["speed_mps"] == first["speed_mps"]), None)
        trace = traces["topt_nmpc"].get(trace_key(row)) if row else None
        if trace:
            nmpc[objective] = trace
    if not ut or not nmpc:
        return None
    return ut, nmpc, uvg["speed_mps"]


def write_figures(results: dict, traces: dict, out: Path) -> list[Path]:
    """Every figure under ``out/figures``; Figs. 6-7 only when UVG and TOPT+NMPC walked
    a common speed."""
    folder = out / "figures"
    folder.mkdir(parents=True, exist_ok=True)
    written = [fig8_torso(results, folder / "fig8_torso.png"),
               fig9_torques(results, folder / "fig9_torques.png"),
               fig10_cot(results, folder / "fig10_cot.png"),
               update_cost(results, folder / "update_cost.png")]
    common = common_traces(results, traces)
    if common is not None:
        ut, nmpc, speed = common
        written.append(fig6_phase_planes(ut, nmpc, speed, folder / "fig6_phase_planes.png"))
        written.append(fig7_power(ut, nmpc, speed, folder / "fig7_power.png"))
    return [Path(p) for p in written]
