"""Trajectory optimisation (TOPT, paper §III.A, problem 16) of one periodic step.

``collocation`` (the method: trapezoidal transcription of one step on the model's
equations), ``problem`` (the objective, ``effort`` eq. 16 or ``cot`` eq. 25, and the
``cst_*`` constraints, combined in ``build``), ``solve`` (the driver: IPOPT passes,
each seeded by the last), ``solution`` (settings, guess and solution types; the
solution's interpolant), ``guess`` (a seed from a simulated step), ``verify``
(defects, periodicity, COT, clearance, open-loop replay), ``trajectory_file`` (the JSON
file format), ``multistart`` (the starts, the schedule's search and the self-check
against UVG's step), ``stop`` (stopping IPOPT on request). May import ``model``,
``sim``, ``metrics`` and ``io``; the controllers and walks (``control``, ``gait``) come
after it.
"""
