"""Gain arguments of the controllers: validation and broadcasting to the three joints."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InputError
from ..validate import as_float_array

__all__ = ["gain_vector"]


def gain_vector(value: Any, name: str) -> np.ndarray:
    """A gain as a (3,) float array (a scalar applies to every joint); must be >= 0."""
    a = as_float_array(value, name)
    if a.shape not in ((), (1,), (3,)):
        raise InputError(f"{name} has shape {a.shape}; valid: a scalar or 3 values")
    v = np.broadcast_to(a, (3,)).copy()
    if not np.all(np.isfinite(v)) or np.any(v < 0):
        raise InputError(f"{name} = {value!r} must be finite and >= 0 (a scalar or 3 values)")
    return v
