"""Controllers: the UVG law (paper eqs. 7-13) and NMPC tracking a TOPT step (eq. 24).

May import ``model``, ``sim``, ``metrics`` and ``io``.
"""
