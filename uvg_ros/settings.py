"""Settings dataclasses whose fields describe themselves.

A field made with ``setting(default, "what it is (unit)", range=(lo, hi))`` carries its
description and its allowed values as dataclass metadata, so that one declaration
serves the library (defaults, ``check``), the ROS parameter descriptors of the nodes
(``uvg_ros.ros.node_params`` reads ``dataclasses.fields``) and the documentation.
"""

from __future__ import annotations

import dataclasses
from typing import Any


def setting(default: Any, description: str, *, range: tuple[float, float] | None = None,
            choices: tuple[str, ...] | None = None, lengths: tuple[int, ...] | None = None):
    """A dataclass field with its description, numeric range, allowed choices or array
    lengths as metadata. List defaults become tuples (settings are frozen)."""
    if isinstance(default, list):
        default = tuple(default)
    meta = {"description": description, "range": range, "choices": choices,
            "lengths": lengths}
    return dataclasses.field(default=default, metadata=meta)


def described(cls) -> list[dataclasses.Field]:
    """The fields of a settings dataclass made with ``setting`` (others are internal)."""
    return [f for f in dataclasses.fields(cls) if "description" in f.metadata]
