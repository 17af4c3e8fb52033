"""Cost of transport (paper eq. 25) and per-step energetics, offline and streaming.

``cot`` (eq. 25 over a trajectory, ``CotAccumulator``), ``cot_stream`` (the same from
a stream of states, torques and heelstrikes, as the COT monitor and the bag analysis
see them). May import ``model`` and ``sim``.
"""
