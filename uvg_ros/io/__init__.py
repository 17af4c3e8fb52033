"""Machine-readable output: JSON-safe copies of results (``jsonsafe.plain``).

May import ``model``, ``sim`` and ``metrics``.
"""
