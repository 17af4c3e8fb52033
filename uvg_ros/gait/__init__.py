"""Gaits: the step-to-step map and its fixed points, passive gaits over slopes, the UVG
torso design, and level-ground walks under a controller.

``poincare`` (step map, Newton, eigenvalues), ``passive`` (gaits without a guess,
continuation, slope scans), ``torso`` (eqs. 10-12), ``walk`` (initial states from the
passive fixed point, walks and their reports). May import every subpackage above it:
``model``, ``sim``, ``metrics``, ``io``, ``control``.
"""
