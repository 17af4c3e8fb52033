"""Gaits: the step-to-step map and its fixed points, passive gaits over slopes, the UVG
torso design, and walks under a controller.

``poincare`` (step map, Newton, eigenvalues), ``passive`` (gaits without a guess, their
seeds), ``slope_scan`` (continuation over slopes, the stable range and its ends),
``torso`` (eqs. 10-12), ``walk`` (the one walk for every controller, its report, UVG's
start from the passive fixed point), ``nmpc_walk`` (NMPC walks from the reference's
start, tracking errors). May import every subpackage above it: ``model``, ``sim``,
``metrics``, ``io``, ``optim``, ``control``.
"""
