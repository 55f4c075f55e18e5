"""Reading the reference windows of a control law: row ``j`` of a window ``(rows, 3)`` is
the reference ``j`` samples ahead of the current sample (the closed loop holds the final
value past the end)."""

from __future__ import annotations

import math

from numba import njit

__all__ = ["ahead"]


@njit(cache=True, error_model="numpy", inline="always")
def ahead(w, lead):
    """Row `lead` (fractional) of the window w (rows, 3), linearly interpolated, as a
    3-tuple; the last row beyond the window."""
    i0 = int(math.floor(lead))
    last = w.shape[0] - 1
    if i0 >= last:
        return w[last, 0], w[last, 1], w[last, 2]
    f = lead - i0
    g = 1.0 - f
    return (g * w[i0, 0] + f * w[i0 + 1, 0], g * w[i0, 1] + f * w[i0 + 1, 1],
            g * w[i0, 2] + f * w[i0 + 1, 2])
