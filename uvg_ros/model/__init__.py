"""The biped: design parameters, foot and knee geometry, equations of motion.

``params`` (validated YAML), ``foot`` (convex rolling feet), ``fourbar`` (crossed
four-bar knee, pin knee as a special case), ``equations`` (``BipedModel``: M, C, G,
constraints, KKT dynamics, impact, derived once with CasADi), ``codegen`` (the hot
functions as generated C), ``names`` (coordinate and motor names, state slices, event
vector components), ``relabel`` (the leg exchange W on q, z and motors),
``fingerprint`` (the parameters a result was computed for), ``stick`` (stick-figure
points), ``finite`` (the per-period finiteness check of short vectors). Imports nothing
else of uvg_ros but ``errors`` and ``settings``.
"""
