"""Figures in the style of the paper (PNG, matplotlib's non-interactive Agg backend)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from uvg_ros.model.names import TORSO, leg_joints  # noqa: E402


def save_figure(fig, path) -> str:
    """Lay out, write as PNG and release ``fig``; returns the path written."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def torso_equilibrium(params, analysis, path):
    """Fig. 3a: u_c (band over the cycle) and w_c(th_c) with the two equilibria."""
    theta = np.linspace(-math.pi / 2, math.pi / 2, 361)
    w_c = params.torso.mass * params.gravity * params.torso.com * np.cos(theta)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(np.degrees(theta), w_c, label=r"$w_c = m_c g r_c \cos\theta_c$")
    ax.axhspan(analysis.u_c_min, analysis.u_c_max, color="tab:purple", alpha=0.3,
               label=r"$u_c$ over the cycle")
    ax.axhline(analysis.u_c_mean, color="tab:purple")
    for th, style, name in ((analysis.theta_stable, "o", "stable"),
                            (analysis.theta_unstable, "x", "unstable")):
        ax.plot(math.degrees(th), analysis.u_c_mean, style, color="k", ms=9, label=name)
    ax.set_xlabel(r"torso angle $\theta_c$ (deg)")
    ax.set_ylabel("torque (N m)")
    ax.legend()
    ax.grid(True, alpha=0.3)
    return save_figure(fig, path)


def femoral_torques(analysis, path):
    """Fig. 2: UVG femoral torques over one step and their negative sum u_c (from a
    ``gait.torso.TorsoAnalysis``)."""
    times, u_c, femoral = analysis.times, analysis.u_c, analysis.u_femoral
    fig, (a, b) = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    a.plot(times, femoral[:, 0], label=r"$u_{\theta 1f}$ (stance)")
    a.plot(times, femoral[:, 1], label=r"$u_{\theta 2f}$ (swing)")
    a.set_ylabel("N m")
    a.legend()
    b.plot(times, u_c, color="tab:purple", label=r"$u_c = -(u_{\theta 1f}+u_{\theta 2f})$")
    b.set_ylabel("N m")
    b.set_xlabel("time in step (s)")
    b.legend()
    for ax in (a, b):
        ax.grid(True, alpha=0.3)
    return save_figure(fig, path)


def phase_portraits(model, traj, path, label="UVG", reference=None):
    """Fig. 6 style: angle vs rate of femur, knee (leg 1) and torso."""
    femur, knee = leg_joints(1)
    panels = [(femur, r"$\theta_{1f}$"), (knee, r"$\theta_{1k}$")]
    if model.has_torso:
        panels.append((TORSO, r"$\theta_c$"))
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.6))
    for ax, (i, name) in zip(np.atleast_1d(axes), panels, strict=True):
        ax.plot(np.degrees(traj.q[:, i]), np.degrees(traj.dq[:, i]), lw=0.8, label=label)
        if reference is not None:
            ax.plot(np.degrees(reference.q[:, i]), np.degrees(reference.dq[:, i]), "--",
                    lw=0.8, label="reference")
        ax.set_xlabel(f"{name} (deg)")
        ax.set_ylabel(f"rate of {name} (deg/s)")
        ax.grid(True, alpha=0.3)
    np.atleast_1d(axes)[0].legend()
    return save_figure(fig, path)


def walk_plot_paths(directory, with_torso: bool) -> list[Path]:
    """The files :func:`walk_plots` writes into ``directory``."""
    out = Path(directory)
    return [out / "phase_portraits.png"] + (
        [out / "femoral_torques.png", out / "torso_equilibrium.png"] if with_torso else [])


def walk_plots(active, rep, torso, directory):
    """The walk's figures into ``directory``, with Figs. 2 and 3a when ``torso`` (the
    UVG torso design, ``gait.torso.TorsoAnalysis``) is given; returns their paths."""
    Path(directory).mkdir(parents=True, exist_ok=True)
    phase, *design = walk_plot_paths(directory, torso is not None)
    paths = [phase_portraits(active, rep.trajectory, phase)]
    if torso is not None:
        paths.append(femoral_torques(torso, design[0]))
        paths.append(torso_equilibrium(active.params, torso, design[1]))
    return paths
