"""Which biped a stored result was computed for: the parameters as plain JSON data, their
hash, and the check that a stored fingerprint describes a given design.

A TOPT trajectory file carries the fingerprint of the model it was solved for; the NMPC
controller, its node and the launcher refuse a file whose fingerprint is another model's.
"""

from __future__ import annotations

import hashlib
import json

from uvg_ros.errors import UvgError
from uvg_ros.model.params import BipedParams, from_dict, to_dict


class ModelMismatch(UvgError):
    """A stored result was computed for other model parameters (or they cannot be read)."""


def model_fingerprint(params: BipedParams) -> dict:
    """The parameters a trajectory depends on, as plain JSON data (notes dropped)."""
    data = json.loads(json.dumps(to_dict(params)))
    data.pop("notes", None)
    return data


def fingerprint_sha256(fingerprint: dict) -> str:
    """SHA-256 (hex) of the fingerprint as canonical JSON (sorted keys, no spaces)."""
    text = json.dumps(fingerprint, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _differences(a, b, prefix="") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b)):
            out += _differences(a.get(key), b.get(key), f"{prefix}{key}.")
        return out
    return [] if a == b else [f"{prefix[:-1]} ({a!r} vs {b!r})"]


def check_model(fingerprint: dict, params: BipedParams, where: str = "trajectory"):
    """Raise ModelMismatch unless ``fingerprint`` describes ``params``: the stored mapping
    is read back with ``params.from_dict`` and compared as parameters (so a new key with
    its default, or a different notes text, does not matter). ``where`` names the
    stored result in the one-line message."""
    try:
        stored = from_dict(dict(fingerprint), where)
    except UvgError as err:
        raise ModelMismatch(f"{where}: its model parameters cannot be read ({err})") from None
    if stored == params:
        return
    diff = _differences(model_fingerprint(stored), model_fingerprint(params))
    shown = "; ".join(diff[:3]) + (f"; and {len(diff) - 3} more" if len(diff) > 3 else "")
    raise ModelMismatch(f"{where} was solved for other model parameters (file vs this "
                        f"model: {shown or 'they differ'}); solve it again for this design "
                        "with uvg-ros topt")
