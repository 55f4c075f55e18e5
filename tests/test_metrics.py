"""Metrics on hand-built results with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deltarobot.metrics import compute, path_deviation
from deltarobot.simresult import SimResult


def test_path_deviation_exact_distances():
    path = np.stack([np.linspace(0, 1, 11), np.zeros(11), np.zeros(11)], axis=-1)
    p = np.array([[0.55, 0.003, -0.004], [0.0, 0.0, 0.0], [1.2, 0.0, 0.0], [0.31, 0.0, 0.02]])
    np.testing.assert_allclose(path_deviation(p, path), [0.005, 0.0, 0.2, 0.02], atol=1e-15)


def synthetic(n=1000, ts=1e-3):
    t = np.arange(n) * ts
    z = np.zeros((n, 3))
    # moves along x until t = 0.5 s, then rests
    ref = np.stack([0.3 * np.minimum(t, 0.5), z[:, 0], z[:, 0] - 1.0], axis=-1)
    p = ref + np.array([0.0, 2e-4, 0.0]) * np.exp(-t / 0.1)[:, None]
    theta = z + 1e-3
    tau = np.tile([2.0, -1.0, 0.5], (n, 1))
    thetadot = np.tile([1.0, 2.0, -4.0], (n, 1))
    sat = np.zeros((n, 3), bool)
    sat[:100, 1] = True
    comp = np.full(n, 5e-6)
    comp[::100] = 50e-6
    return SimResult(t=t, theta=theta, theta_ref=z, thetadot=thetadot, thetadot_ref=z,
                     theta_meas=theta, thetadot_meas=thetadot, tau_cmd=tau, tau=tau,
                     saturated=sat, p=p, p_ref=ref, compute_time=comp,
                     path_ref=ref.copy(), ts=ts, meta={"trajectory_duration": 0.5})


def test_metrics_known_values():
    m = compute(synthetic())
    assert m["joint_err_rms"] == pytest.approx(1e-3) and m["joint_err_max"] == pytest.approx(1e-3)
    assert m["cart_err_max"] == pytest.approx(2e-4)
    e = 2e-4 * np.exp(-np.arange(1000) * 1e-3 / 0.1)
    assert m["cart_err_rms"] == pytest.approx(np.sqrt(np.mean(e**2)))
    assert m["torque_peak"] == 2.0
    assert m["torque_rms"] == pytest.approx(math.sqrt((4 + 1 + 0.25) / 3))
    # |2*1| + |-1*2| + |0.5*-4| = 6 W for 1 s
    assert m["energy"] == pytest.approx(6.0)
    assert m["saturation_frac"] == pytest.approx(0.1)
    assert m["compute_us_median"] == pytest.approx(5.0)
    assert m["compute_us_p99"] > 5.0
    # within 0.1 mm once 2e-4 exp(-t/0.1) < 1e-4: t > 0.1 ln 2, already before t = 0.5
    assert m["settle_time"] == 0.0 and m["diverged"] is False and m["diverged_at"] is None


def test_settle_time():
    r = synthetic()
    r.p_ref[:] = r.p_ref[-1]  # at rest from the start
    r.p = r.p_ref + np.array([0.0, 2e-4, 0.0]) * np.exp(-r.t / 0.1)[:, None]
    r.meta["trajectory_duration"] = 0.0
    t_in = 0.1 * math.log(2)  # 2e-4 exp(-t / 0.1) = 1e-4
    assert compute(r)["settle_time"] == pytest.approx(t_in, abs=1.5e-3)
    r.p = r.p_ref + [0.0, 0.0, 2e-4]  # never settles
    assert math.isnan(compute(r)["settle_time"])


def _exhaustive(p, path):
    """Distance from each point to every segment (numpy, no pruning): the definition."""
    a, b = path[:-1], path[1:]
    ab = b - a
    pa = p[:, None, :] - a[None]
    den = np.einsum("ij,ij->i", ab, ab)
    s = np.where(den > 0, np.einsum("kij,ij->ki", pa, ab) / np.where(den > 0, den, 1), 0.0)
    s = np.clip(s, 0.0, 1.0)
    return np.linalg.norm(pa - s[..., None] * ab, axis=-1).min(axis=1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_path_deviation_is_the_exhaustive_minimum(seed):
    rng = np.random.default_rng(seed)
    # a pick-and-place-like path: up, across, down and back again (legs that overlap),
    # with rests (many coincident and zero-length segments) and 3001 vertices
    s = np.linspace(0.0, 1.0, 3001)
    x = 0.15 * np.clip(np.sin(2 * np.pi * s) * 1.4, -1, 1)
    z = -0.9 + 0.025 * np.abs(np.sin(np.pi * s * 2))
    path = np.stack([x, 0.01 * np.sin(5 * s), z], axis=-1)
    path[1000:1100] = path[1000]  # a rest
    t = rng.uniform(0.0, 1.0, 400)
    p = np.stack([np.interp(t, s, path[:, j]) for j in range(3)], axis=-1)
    p += rng.normal(0.0, [2e-4, 1e-3, 3e-3][seed], p.shape)
    p[:5] = [[0.3, 0.3, -0.5], [0.0, 0.0, -0.9], path[0], path[-1], path[1050]]
    # rounding only: the kernel takes the root of the smallest squared distance
    np.testing.assert_allclose(path_deviation(p, path), _exhaustive(p, path), rtol=1e-13,
                               atol=1e-16)


def test_path_deviation_short_paths_and_non_finite_points():
    path = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    p = np.array([[0.5, 2.0, 0.0], [np.nan, 0.0, 0.0], [-3.0, 0.0, 4.0]])
    d = path_deviation(p, path)
    assert d[0] == 2.0 and np.isnan(d[1]) and d[2] == 5.0
    assert path_deviation(p[:1], path[:1])[0] == pytest.approx(np.hypot(0.5, 2.0))


def _exhaustive_same_rounding(p, path):
    """The minimum over every segment of the kernel's own distance formula, evaluated
    in the same order of operations with numpy (IEEE arithmetic: the same bits), with
    no pruning."""
    a, ab = path[:-1], path[1:] - path[:-1]
    den = ab[:, 0] * ab[:, 0] + ab[:, 1] * ab[:, 1] + ab[:, 2] * ab[:, 2]
    out = np.empty(len(p))
    for i, q in enumerate(p):
        num = ((q[0] - a[:, 0]) * ab[:, 0] + (q[1] - a[:, 1]) * ab[:, 1]
               + (q[2] - a[:, 2]) * ab[:, 2])
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.where(den > 0.0, np.minimum(np.maximum(num / den, 0.0), 1.0), 0.0)
        d = [q[j] - (a[:, j] + u * ab[:, j]) for j in range(3)]
        out[i] = math.sqrt(np.min(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]))
    return out


@pytest.mark.parametrize(("offset", "noise"), [(0.0, 1e-12), (100.0, 1e-9), (-0.9, 3e-4)])
def test_path_deviation_pruning_is_exact(offset, noise):
    """Points on or very near a path far from the origin: the pruned search returns
    exactly the exhaustive minimum (the margin covers the rounding of the boxes)."""
    rng = np.random.default_rng(3)
    s = np.linspace(0.0, 1.0, 2501)
    path = offset + np.stack([0.2 * np.sin(2 * np.pi * s), 0.05 * s, 0.03 * np.cos(6 * s)],
                             axis=-1)
    path[700:800] = path[700]  # a rest: zero-length segments
    idx = rng.integers(0, len(path), 300)
    p = path[idx] + rng.normal(0.0, noise, (300, 3))
    p[:3] = path[0], path[750], path[-1]  # on vertices
    np.testing.assert_array_equal(path_deviation(p, path), _exhaustive_same_rounding(p, path))
