"""Local Lagrange re-gridding (estimator.interp) against scipy's not-a-knot cubic spline.

The robust estimator used ``scipy.interpolate.make_interp_spline(x, v, k=3)`` to align passes on
the common grid; :class:`estimator.interp.LagrangeInterpolator` (8 points) replaced it. Here
both are checked against the continuous signal on non-uniform positions (a pass whose speed
varies by +-8 % along it), on a smooth band-limited signal and on a rough ISO 8608 profile.
"""

import numpy as np
import pytest

import scenarios
from estimator import band_limit
from estimator.interp import LagrangeInterpolator

interpolate = pytest.importorskip("scipy.interpolate")


@pytest.fixture(scope="module")
def varying_pass():
    """Positions of a 10 s pass at 1000 Hz whose speed varies as 10 (1 + 0.08 sin(2 pi 0.3 t))
    m/s (spacing 9.2-10.8 mm), and a uniform grid at the median spacing spanning all of it (its
    ends exercise the one-sided stencils)."""
    t = np.arange(10000) / 1000.0
    w = 2 * np.pi * 0.3
    x = -20.0 + 10.0 * t + 0.8 / w * (1.0 - np.cos(w * t))
    h = float(np.median(np.diff(x)))
    grid = x[0] + h * np.arange(int((x[-1] - x[0]) / h) + 1)
    return x, grid[grid <= x[-1]]


def _spline(x, v, grid):
    return interpolate.make_interp_spline(x, v, k=3)(grid)


def test_smooth_band_limited_signal(varying_pass):
    # 12 sinusoids, wavelengths 0.5-10 m (the estimator's default band), amplitude ~9:
    # the 8-point error is ~43 (omega h)^8 / 8! ~ 1e-10 relative, the spline's ~(omega h)^4 / 384
    x, grid = varying_pass
    rng = np.random.default_rng(3)
    lams, phases = np.geomspace(0.5, 10.0, 12), rng.uniform(0, 2 * np.pi, 12)
    f = lambda z: sum(np.sin(2 * np.pi * z / lam + ph) for lam, ph in zip(lams, phases))  # noqa: E731
    lag = LagrangeInterpolator(x, grid)(f(x))
    spl = _spline(x, f(x), grid)
    truth = f(grid)
    assert np.abs(lag - truth).max() < 1e-9                  # measured 1.3e-10 (at the ends)
    assert np.abs(spl - truth).max() < 5e-6                  # measured 1.3e-6
    assert np.abs(lag - spl).max() < 5e-6                    # they differ by the spline's error


def test_rough_iso_profile_in_band(varying_pass):
    # an ISO 8608 class C profile (content at all wavelengths): the error of components shorter
    # than the band folds into it (the grid point's phase between samples varies along the
    # pass), so the band-limited comparison is the relevant one
    x, grid = varying_pass
    f = scenarios.paper("C", seed=1).roughness.height
    lag = LagrangeInterpolator(x, grid)(f(x))
    spl = _spline(x, f(x), grid)
    truth = f(grid)
    on = (grid >= 0) & (grid <= 25)
    rms = lambda a: float(np.sqrt(np.mean(a[on] ** 2)))    # noqa: E731
    bt, bl, bs = (band_limit(grid, v) for v in (truth, lag, spl))
    assert rms(lag - truth) < 2e-6 * rms(truth)              # measured 2.7e-7
    assert rms(spl - truth) < 2e-5 * rms(truth)              # measured 5.8e-6
    assert rms(bl - bt) < 5e-7 * rms(bt)                     # measured 6e-8
    assert rms(bs - bt) < 1e-5 * rms(bt)                     # measured 2.1e-6
    assert rms(bl - bt) < 0.1 * rms(bs - bt)
    assert rms(bl - bs) < 1e-5 * rms(bt)                     # measured 2.0e-6


def test_polynomials_are_reproduced_and_nodes_are_exact(varying_pass):
    x, grid = varying_pass
    z = (x - x[0]) / (x[-1] - x[0])
    zg = (grid - x[0]) / (x[-1] - x[0])
    for points in (2, 4, 6, 8, 10):
        op = LagrangeInterpolator(x, grid, points)
        for degree in range(points):
            assert np.allclose(op(z ** degree), zg ** degree, rtol=0, atol=1e-12), (points, degree)
    # onto the source positions themselves: the identity, bit for bit
    v = np.random.default_rng(0).standard_normal(x.size)
    assert np.array_equal(LagrangeInterpolator(x, x)(v), v)
    # at the ends the stencil shifts inwards and stays inside the record
    op = LagrangeInterpolator(x, grid)
    assert op.start.min() == 0 and op.start.max() == x.size - 8
    assert np.allclose(op.weights.sum(axis=1), 1.0, rtol=0, atol=1e-12)


def test_stacked_signals_and_validation(varying_pass):
    x, grid = varying_pass
    op = LagrangeInterpolator(x, grid)
    v = np.random.default_rng(1).standard_normal((3, x.size))
    assert np.allclose(op(v), np.array([op(r) for r in v]), rtol=0, atol=1e-14)
    with pytest.raises(ValueError, match="no extrapolation"):
        LagrangeInterpolator(x, np.array([x[0] - 1e-3, x[5]]))
    with pytest.raises(ValueError, match="even integer"):
        LagrangeInterpolator(x, grid, 7)
    with pytest.raises(ValueError, match="strictly increasing"):
        LagrangeInterpolator(x[::-1], grid)
    with pytest.raises(ValueError, match="samples along its last axis"):
        op(v[0, :-1])
    # rounding in a grid's construction: a hair beyond the last sample is accepted
    LagrangeInterpolator(x, np.array([x[0], x[-1] * (1 + 1e-16) + 1e-13]))
