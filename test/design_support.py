"""The project's active biped and its committed TOPT trajectory, for the TOPT and NMPC
tests: paths and module-scoped fixtures.

A test module takes the fixtures by assigning them to module names (pytest finds
fixtures in the module's namespace)::

    design, model, reference = (design_support.design, design_support.model,
                                design_support.reference)
"""

from __future__ import annotations

from pathlib import Path

import pytest

from uvg_ros.model import params as params_mod
from uvg_ros.model.equations import BipedModel
from uvg_ros.optim.trajectory_file import load

REPO = Path(__file__).resolve().parents[1]
#: The active biped (config/biped.yaml).
DESIGN = REPO / "config" / "biped.yaml"
#: The committed TOPT step at 0.3 m/s (N = 40, written by `uvg-ros topt`).
TRAJECTORY = REPO / "config" / "topt_v0.30.json"


@pytest.fixture(scope="module")
def design():
    """BipedParams of DESIGN."""
    return params_mod.load(DESIGN)


@pytest.fixture(scope="module")
def model(design):
    """BipedModel of DESIGN."""
    return BipedModel(design)


@pytest.fixture(scope="module")
def reference(design):
    """The ToptSolution in TRAJECTORY, checked against DESIGN."""
    return load(TRAJECTORY, design)


def uvg_reference_setup(model):
    """UVG at the design's reference a* (-0.6 deg) on ``model``, the paper's law (no
    torso damping): ``gait.walk.UvgSetup``."""
    import math

    from uvg_ros.gait.passive import passive_model
    from uvg_ros.gait.walk import uvg_setup, verified_passive_gait

    return uvg_setup(model, verified_passive_gait(passive_model(model.params),
                                                  math.radians(-0.6)))
