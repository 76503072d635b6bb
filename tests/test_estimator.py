"""The paper's estimator: accuracy on a rigid bridge, numerics, metrics and input validation."""

import dataclasses
import math

import numpy as np
import pytest

import estimator
import scenarios
from estimator import DoublePassEstimator, err1, err2, integrate


def test_rigid_bridge_recovers_profile_below_0p05_percent():
    # EI -> infinity: the bridge does not move, so the method is exact and only numerics remain
    sc = dataclasses.replace(scenarios.paper("C", seed=1),
                             bridge=scenarios.Bridge(flexural_rigidity_N_m2=1e18))
    run = scenarios.run(sc)
    assert run.metrics["err2"] < 5e-4


def test_trapezoidal_integration_leaves_a_floor_that_the_default_removes():
    sc = dataclasses.replace(scenarios.paper("C", seed=2),
                             bridge=scenarios.Bridge(flexural_rigidity_N_m2=1e18))
    import engines
    recs = [engines.get("reference").simulate(sc, i) for i in range(2)]
    from scenarios.runs import estimate_from_records
    errs = {}
    for order in (2, 6):
        est = estimate_from_records(sc, recs, integration_order=order)
        errs[order] = estimator.profile_errors(est.x, est.roughness, sc.roughness.height(est.x), 25.0)["err2"]
    assert errs[2] > 10 * errs[6]


@pytest.mark.parametrize("order, tol", [(2, 4e-2), (4, 8e-3), (6, 4e-4), (8, 1.5e-4)])
def test_integrate_against_analytic_first_order_response(order, tol):
    # y' = -b y + cos(w t), y(0) = 0, at 10 samples per period (100 Hz at 1 kHz)
    dt, w, b = 1e-3, 2 * math.pi * 100.0, 10.0
    t = np.arange(3000) * dt
    y = integrate(np.cos(w * t), dt, 0.0, decay=b, order=order)
    a_, b_ = b / (b**2 + w**2), w / (b**2 + w**2)
    exact = a_ * np.cos(w * t) + b_ * np.sin(w * t) - a_ * np.exp(-b * t)
    assert np.max(np.abs(y - exact)) / np.max(np.abs(exact)) < tol


def test_integrate_is_exact_for_polynomials_of_its_degree():
    dt = 0.01
    t = np.arange(50) * dt
    f = 1 + 2 * t - 3 * t**2 + t**5
    y = integrate(f, dt, 0.5, order=6)
    exact = 0.5 + t + t**2 - t**3 + t**6 / 6
    assert np.allclose(y, exact, atol=1e-13)


def test_metrics_by_hand():
    true = np.array([1.0, -2.0, 3.0])
    est = np.array([1.5, -2.0, 2.0])
    assert err1(est, true) == pytest.approx(math.sqrt(0.25 + 1.0))          # eq. 33, p = 2
    assert err2(est, true) == pytest.approx(1.5 / 6.0)                      # eq. 34
    with pytest.raises(ValueError, match="p must be > 1"):
        err1(est, true, p=1)
    with pytest.raises(ValueError, match="same length|one length"):
        err2(est[:2], true)


def _est(**kw):
    args = dict(mass_kg=1000.0, stiffness_N_m=5e4, damping_N_s_m=5000.0, added_mass_ratio=1.1)
    args.update(kw)
    return DoublePassEstimator(**args)


@pytest.mark.parametrize("kw, name", [
    ({"added_mass_ratio": 1.0}, "added_mass_ratio"),
    ({"added_mass_ratio": 0.9}, "added_mass_ratio"),
    ({"added_mass_ratio": float("nan")}, "added_mass_ratio"),
    ({"mass_kg": 0.0}, "mass_kg"),
    ({"stiffness_N_m": -1.0}, "stiffness_N_m"),
    ({"damping_N_s_m": float("inf")}, "damping_N_s_m"),
    ({"integration_order": 1}, "integration_order"),
])
def test_bad_estimator_parameters_name_the_argument(kw, name):
    with pytest.raises(ValueError, match=name):
        _est(**kw)


def test_bad_estimator_arrays_name_the_argument():
    e = _est()
    a = np.zeros(100)
    with pytest.raises(ValueError, match="same length"):
        e.estimate(a, a[:90], 1000.0, 10.0)
    bad = a.copy()
    bad[7] = np.nan
    with pytest.raises(ValueError, match="acc_2 must contain only finite"):
        e.estimate(a, bad, 1000.0, 10.0)
    with pytest.raises(ValueError, match="sampling_rate_hz"):
        e.estimate(a, a, 0.0, 10.0)
    with pytest.raises(ValueError, match="speed_m_s"):
        e.estimate(a, a, 1000.0, -10.0)
    with pytest.raises(ValueError, match="acc_1 must be a one-dimensional"):
        e.estimate(np.zeros((10, 10)), a, 1000.0, 10.0)


def test_estimate_positions_and_linearity():
    # the estimator is linear in the accelerations: scaling both records scales the profile
    rng = np.random.default_rng(0)
    a1, a2 = rng.normal(size=(2, 500))
    e = _est()
    base = e.estimate(a1, a2, 1000.0, 10.0, start_position_m=-2.0)
    twice = e.estimate(2 * a1, 2 * a2, 1000.0, 10.0, start_position_m=-2.0)
    assert np.allclose(twice.roughness, 2 * base.roughness)
    assert base.x[0] == -2.0 and base.x[-1] == pytest.approx(-2.0 + 10.0 * 0.499)
