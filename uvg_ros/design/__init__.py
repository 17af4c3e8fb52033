"""Design search (``uvg-ros design``): named design parameters within bounds, the stable
passive range's width maximised subject to goals (speed and step period at a*, the UVG
closed loop's damping, torque limits) as penalties.

By role:

- ``space``: the space file (names and bounds, goals, evaluation and search settings)
  and its validation;
- ``candidate``: a candidate design from the start design and a vector (the derived foot
  parameters, geometric scaling);
- ``evaluation``: what a candidate does (``measure``) and the number minimised
  (``score``), on a worker (``Objective``);
- ``resume``: the evaluated candidates kept in a JSON-lines file (``EvaluationCache``);
- ``search``: the driver (differential evolution, serial or on Dask), the best design
  written as it goes, and its re-verification from scratch (``verify``).

Optimiser: SciPy's differential evolution (``scipy.optimize.differential_evolution``):
maintained, already a dependency, derivative-free (the score has kinks where the
stability or the gait's contact sequence changes), bounds native, deterministic for a
seed, the start design put in its first population (``x0``), and its ``workers=``
accepts any map-like callable, which is how candidates reach Dask (``DaskMap``; the
deferred update evaluates a whole generation at once). CMA-ES would need a new package.

Resumable: every evaluated candidate is appended to a JSON-lines file keyed by its
parameter vector, the start design's fingerprint and the goals/evaluation settings;
with ``resume`` the same seeded search replays the cached candidates without
evaluating them. The best design so far is written as it goes.
"""
