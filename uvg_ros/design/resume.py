"""The evaluated candidates of a search, kept to resume it: a JSON-lines file, one row
per candidate keyed by its parameter vector and the search's context."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from uvg_ros.model.cache import cache_key

#: Bumped when what a cached evaluation means changes.
CACHE_VERSION = 1


class EvaluationCache:
    """Evaluated candidates in a JSON-lines file, keyed by the vector and a context
    (start design fingerprint, names, goals, evaluation settings, CACHE_VERSION)."""

    def __init__(self, path: Path, context: dict, resume: bool):
        self.path = Path(path)
        self.context = cache_key("design_search", context, length=64)
        self.entries: dict[str, dict] = {}
        if resume and self.path.exists():
            for line in self.path.read_text().splitlines():
                try:
                    row = json.loads(line)
                except ValueError:
                    continue  # a line cut short by a kill
                if isinstance(row, dict) and row.get("context") == self.context \
                        and isinstance(row.get("key"), str) \
                        and isinstance(row.get("result"), dict):
                    self.entries[row["key"]] = row
        elif not resume:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.write_text("")

    def key(self, x) -> str:
        """The row key of candidate ``x``: the context and the vector's exact values."""
        return cache_key(self.context, [float(v).hex() for v in x], length=32)

    def get(self, x) -> dict | None:
        row = self.entries.get(self.key(x))
        return None if row is None else row["result"]

    def put(self, x, result: dict):
        key = self.key(x)
        row = {"key": key, "context": self.context, "x": [float(v) for v in x],
               "result": result}
        self.entries[key] = row
        with self.path.open("a") as out:
            out.write(json.dumps(row, allow_nan=False, default=_json_default) + "\n")


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    raise TypeError(f"not JSON: {type(value).__name__}")
