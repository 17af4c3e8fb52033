"""Trajectory optimisation (TOPT, paper §III.A, problem 16) of one periodic step.

``collocation`` (trapezoidal transcription of one step on the model's equations),
``topt`` (constraints, IPOPT passes, verification). May import everything above it:
``model``, ``sim``, ``metrics``, ``io``, ``control``, ``gait``.
"""
