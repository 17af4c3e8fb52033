"""Initial guesses for TOPT from simulated walks: one whole step of a ``Trajectory``,
relabelled to leg 1 in stance (Algorithm 1, lines 9-13, seeds TOPT with a UVG step).

Running the walk itself belongs to the layers that own the controllers (``uvg-ros
topt`` builds its UVG seed in ``uvg_ros.cli.topt``).
"""

from __future__ import annotations

import numpy as np

from uvg_ros.model import relabel
from uvg_ros.model.equations import BipedModel
from uvg_ros.model.names import JOINTS
from uvg_ros.optim.solution import Guess, ToptError
from uvg_ros.sim.simulator import Trajectory


def guess_from_trajectory(model: BipedModel, traj: Trajectory, step: int | None = None) -> Guess:
    """One whole step of a simulated ``Trajectory`` (the last by default, or index
    ``step`` into its heelstrikes, >= 1), relabelled to leg 1 in stance."""
    if len(traj.steps) < 2:
        raise ToptError("a guess needs a trajectory with at least two heelstrikes")
    step = len(traj.steps) - 1 if step is None else step
    if not 1 <= step < len(traj.steps):
        raise ToptError(f"step {step} is not a whole step of the trajectory")
    t0, t1 = traj.steps[step - 1].time, traj.steps[step].time
    stance = traj.steps[step - 1].new_stance
    # The first sample at t0 of the new stance is the post-impact state (recorded at
    # the event); later duplicates of t0 are dropped (np.interp needs rising times).
    first = np.flatnonzero(np.isclose(traj.t, t0, rtol=0, atol=1e-9)
                           & (traj.stance == stance))[:1]
    inside = np.flatnonzero((traj.t > t0 + 1e-9) & (traj.t < t1 - 1e-9))
    idx = np.concatenate([first, inside])
    z = np.hstack([traj.q[idx][:, JOINTS], traj.dq[idx][:, JOINTS]]).T
    u = traj.tau[idx].T
    if stance == 2:
        z = relabel.minimal(model.n_angles) @ z
        u = relabel.motors(u.T).T
    return Guess(traj.t[idx] - t0, z, u, t1 - t0, f"simulated step {step + 1}")


def step_speed(model: BipedModel, guess: Guess) -> float:
    """Mean hip speed (m/s) of a sampled step (leg 1 in stance): the speed that TOPT's
    eq. 20 must be given for this step to be feasible."""
    x0 = float(model.reconstruct[1](guess.states[:, 0])[0][0])
    x1 = float(model.reconstruct[1](guess.states[:, -1])[0][0])
    return (x1 - x0) / guess.period
