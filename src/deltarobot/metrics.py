"""Tracking metrics of a closed-loop run (SI units).

Keys of :func:`compute` (the contract of ``SimResult.metrics()``):

``joint_err_rms``, ``joint_err_max`` (rad)
    Joint tracking error q_ref - theta over every joint and control instant.
``cart_err_rms``, ``cart_err_max`` (m)
    |p - p_ref| of the platform against the reference at the same instant.
``path_dev_max`` (m)
    Largest distance from the platform to the reference *path* (ISO 9283 path
    accuracy AT: where it went, regardless of when), against the path sampled at
    10 kHz with exact point-to-segment distances.
``torque_rms``, ``torque_peak`` (N m)
    Of the torque the drives applied.
``saturation_frac``
    Fraction of control steps in which any joint's drive saturated.
``energy`` (J)
    Mechanical: integral of sum_i |tau_i thetadot_i| dt.
``compute_us_median``, ``compute_us_p99`` (us)
    Controller compute time per step.
``settle_time`` (s)
    After the reference comes to rest at its final point, the time until the
    platform is within 0.1 mm of that point and stays there; NaN if never.
``diverged`` (bool), ``diverged_at`` (s or None)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

__all__ = ["KEYS", "SETTLE_TOL", "TABLE", "compute", "path_deviation"]

SETTLE_TOL = 1e-4  #: m, the settling band
KEYS = ("joint_err_rms", "joint_err_max", "cart_err_rms", "cart_err_max", "path_dev_max",
        "torque_rms", "torque_peak", "saturation_frac", "energy", "compute_us_median",
        "compute_us_p99", "settle_time", "diverged", "diverged_at")

_TABLE_TEXT = """
joint_err_rms     | joint error RMS        | joint err RMS  | mrad | 1e3
joint_err_max     | joint error max        | joint err max  | mrad | 1e3
cart_err_rms      | Cartesian error RMS    | Cart. err RMS  | mm   | 1e3
cart_err_max      | Cartesian error max    | Cart. err max  | mm   | 1e3
path_dev_max      | path deviation max     | path dev. max  | mm   | 1e3
settle_time       | settling time (0.1 mm) | settle 0.1 mm  | ms   | 1e3
torque_rms        | torque RMS             | torque RMS     | N m  | 1
torque_peak       | torque peak            | torque peak    | N m  | 1
saturation_frac   | saturation             | saturated      | %    | 100
energy            | energy                 | energy         | J    | 1
compute_us_median | compute median         | compute median | µs   | 1
compute_us_p99    | compute p99            | compute p99    | µs   | 1
"""
#: The metrics a comparison table shows, in order: (key, label, short label, unit, scale
#: from SI to that unit). Lower is better in every column.
TABLE: tuple[tuple[str, str, str, str, float], ...] = tuple(
    (key, label, short, unit, float(scale))
    for key, label, short, unit, scale in (
        [c.strip() for c in line.split("|")] for line in _TABLE_TEXT.strip().splitlines()))


_FAN = 8  #: children of a node of the path kernel's box tree
_MAX_LEVELS = 24  #: 8^23 segments: any path


@njit(cache=True, error_model="numpy")
def _segment_distance2(p, path, s):
    """Squared distance from point p (3,) to segment s of `path` (path[s] - path[s + 1]),
    m^2."""
    a0, a1, a2 = path[s, 0], path[s, 1], path[s, 2]
    ab0, ab1, ab2 = path[s + 1, 0] - a0, path[s + 1, 1] - a1, path[s + 1, 2] - a2
    den = ab0 * ab0 + ab1 * ab1 + ab2 * ab2
    u = 0.0
    if den > 0.0:
        u = ((p[0] - a0) * ab0 + (p[1] - a1) * ab1 + (p[2] - a2) * ab2) / den
        u = min(max(u, 0.0), 1.0)
    d0 = p[0] - (a0 + u * ab0)
    d1 = p[1] - (a1 + u * ab1)
    d2 = p[2] - (a2 + u * ab2)
    return d0 * d0 + d1 * d1 + d2 * d2


@njit(cache=True, error_model="numpy")
def _box_tree(path, n_seg):
    """Axis-aligned bounding boxes of runs of 8, 64, 512, ... segments: corners lo, hi
    (k, 3) and where each level starts (level l covers 8^(l + 1) segments a node; its
    nodes are ``start[l]:start[l + 1]``); returns also the number of levels."""
    counts = np.zeros(_MAX_LEVELS, np.int64)
    n_lev = 0
    size = 1
    while True:
        size *= _FAN
        k = (n_seg + size - 1) // size
        counts[n_lev] = k
        n_lev += 1
        if k <= _FAN:
            break
    start = np.zeros(n_lev + 1, np.int64)
    for lev in range(n_lev):
        start[lev + 1] = start[lev] + counts[lev]
    lo = np.empty((start[n_lev], 3))
    hi = np.empty((start[n_lev], 3))
    size = 1
    for lev in range(n_lev):
        size *= _FAN
        for b in range(counts[lev]):
            v0, v1 = b * size, min((b + 1) * size, n_seg)  # the vertices v0..v1
            node = start[lev] + b
            for j in range(3):
                low, high = path[v0, j], path[v0, j]
                for v in range(v0, v1 + 1):
                    low = min(low, path[v, j])
                    high = max(high, path[v, j])
                lo[node, j] = low
                hi[node, j] = high
    return lo, hi, start, n_lev


@njit(cache=True, error_model="numpy")
def path_deviation_kernel(p, path, out):
    """Write into `out` (n,) the distance from each point of `p` (n, 3) to the polyline
    `path` (m >= 2, 3): the minimum over every segment, m.

    A tree of axis-aligned boxes over runs of 8, 64, 512, ... segments prunes the
    search: a box farther than the best distance so far (with a margin far above
    rounding) cannot hold the minimum, so the result is the exhaustive minimum. Boxes
    bound the runs of a path far more tightly than spheres where it is straight. The
    search starts from the previous point's nearest segment (the platform moves
    continuously)."""
    n_seg = path.shape[0] - 1
    lo, hi, start, n_lev = _box_tree(path, n_seg)
    # the margin: rounding of coordinates of this size, many times over
    size = 0.0
    for v in range(path.shape[0]):
        for j in range(3):
            size = max(size, abs(path[v, j]))
    stack_lev = np.empty(_FAN * _MAX_LEVELS + _FAN, np.int64)
    stack_idx = np.empty(_FAN * _MAX_LEVELS + _FAN, np.int64)
    hint = 0
    for i in range(p.shape[0]):
        pi = p[i]
        tol = 1e-12 * (1.0 + size + abs(pi[0]) + abs(pi[1]) + abs(pi[2]))
        best2 = _segment_distance2(pi, path, hint)
        best_seg = hint
        bound2 = (math.sqrt(best2) * (1.0 + 1e-9) + tol) ** 2
        top = 0
        for b in range(start[n_lev] - start[n_lev - 1]):
            stack_lev[top] = n_lev - 1
            stack_idx[top] = b
            top += 1
        while top > 0:
            top -= 1
            lev, b = stack_lev[top], stack_idx[top]
            node = start[lev] + b
            e2 = 0.0  # squared distance from pi to the box
            for j in range(3):
                e = max(lo[node, j] - pi[j], pi[j] - hi[node, j], 0.0)
                e2 += e * e
            if e2 > bound2:
                continue
            if lev == 0:
                for s in range(b * _FAN, min((b + 1) * _FAN, n_seg)):
                    d = _segment_distance2(pi, path, s)
                    if d < best2:
                        best2 = d
                        best_seg = s
                        bound2 = (math.sqrt(best2) * (1.0 + 1e-9) + tol) ** 2
            else:
                n_child = start[lev] - start[lev - 1]
                for c in range(b * _FAN, min((b + 1) * _FAN, n_child)):
                    stack_lev[top] = lev - 1
                    stack_idx[top] = c
                    top += 1
        hint = best_seg
        out[i] = math.sqrt(best2)


def path_deviation(p: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Distance (n,) from each point p (n, 3) to the polyline `path` (m, 3), m: the
    exact minimum over the segments (a compiled search, :func:`path_deviation_kernel`).
    Non-finite points give NaN."""
    p = np.ascontiguousarray(p, dtype=np.float64)
    path = np.ascontiguousarray(path, dtype=np.float64)
    if len(path) < 2:
        return np.linalg.norm(p - path[0], axis=-1)
    out = np.full(len(p), np.nan)
    ok = np.all(np.isfinite(p), axis=-1)
    if np.all(ok):
        path_deviation_kernel(p, path, out)
    elif np.any(ok):
        sub = np.empty(int(ok.sum()))
        path_deviation_kernel(np.ascontiguousarray(p[ok]), path, sub)
        out[ok] = sub
    return out


def compute(r: Any) -> dict[str, Any]:
    """The metrics of a :class:`~deltarobot.simresult.SimResult` (see module doc)."""
    n = len(r.t)
    out: dict[str, Any] = {k: math.nan for k in KEYS}
    out["diverged"] = r.diverged_at is not None
    out["diverged_at"] = r.diverged_at
    if n == 0:
        return out
    ej = r.theta_ref - r.theta
    ec = np.linalg.norm(r.p - r.p_ref, axis=-1)
    out["joint_err_rms"] = float(np.sqrt(np.mean(ej**2)))
    out["joint_err_max"] = float(np.max(np.abs(ej)))
    out["cart_err_rms"] = float(np.sqrt(np.mean(ec**2)))
    out["cart_err_max"] = float(np.max(ec))
    out["path_dev_max"] = float(np.max(path_deviation(r.p, r.path_ref)))
    tau = r.tau[np.all(np.isfinite(r.tau), axis=-1)]
    if len(tau):
        out["torque_rms"] = float(np.sqrt(np.mean(tau**2)))
        out["torque_peak"] = float(np.max(np.abs(tau)))
        power = np.abs(r.tau * r.thetadot).sum(axis=-1)
        out["energy"] = float(np.nansum(power) * r.ts)
    out["saturation_frac"] = float(np.mean(np.any(r.saturated, axis=-1)))
    ct = r.compute_time[np.isfinite(r.compute_time)] * 1e6
    if len(ct):
        out["compute_us_median"] = float(np.median(ct))
        out["compute_us_p99"] = float(np.percentile(ct, 99))
    out["settle_time"] = _settle(r)
    return out


def _settle(r: Any) -> float:
    if r.diverged_at is not None:
        return math.nan
    t_rest = r.meta.get("trajectory_duration", r.t[-1])
    after = r.t >= t_rest - 1e-12
    if not np.any(after):
        return math.nan
    d = np.linalg.norm(r.p[after] - r.p_ref[-1], axis=-1)
    outside = np.flatnonzero(d > SETTLE_TOL)
    if len(outside) == 0:
        return 0.0
    last = outside[-1]
    if last == len(d) - 1:
        return math.nan  # still outside at the end of the run
    return float(r.t[after][last + 1] - t_rest)
