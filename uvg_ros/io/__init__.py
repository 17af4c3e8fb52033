"""Files and machine-readable output: JSON-safe results, the TOPT trajectory file.

May import ``model``, ``sim`` and ``metrics``.
"""
