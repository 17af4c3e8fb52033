"""Controllers, each a ``sim.controller.Controller``: the UVG law (paper eqs. 7-13) and
NMPC tracking a TOPT step (eq. 24), with its generic Gauss-Newton SQP (``sqp``).

May import ``model``, ``sim``, ``metrics``, ``io`` and ``optim`` (the TOPT solution
NMPC tracks).
"""
