"""Cost of transport (paper eq. 25), per-step energetics and walk metrics.

``cot`` (eq. 25 over a trajectory, ``CotAccumulator``), ``cot_stream`` (the same from
a stream of states, torques and heelstrikes, as the COT monitor and the bag analysis
see them), ``walk_report`` (a walk's speed, period, COT, torso range and peak torques,
whatever the controller). May import ``model`` and ``sim``.
"""
