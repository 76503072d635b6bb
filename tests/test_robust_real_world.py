"""The robust estimator beyond the paper's world: vehicles with axles and pitch (their contact
response from redundant channels), and bridges that are not a simply supported span (the
bridge term from the FE model's modal basis)."""

import dataclasses

import numpy as np
import pytest

import engines
import scenarios
from estimator import band_limit
from estimator.contact_point import combined_contact_response, contact_response
from estimator.modes import BridgeModes
from estimator.vehicle_model import LinearModel
from scenarios import conditions
from scenarios.vehicles import preset

BAND = (0.5, 10.0)


def _case(vehicle, noise=0.0, seed=1, **conds):
    sc = dataclasses.replace(scenarios.paper("C", seed=seed), vehicle=preset(vehicle),
                             sensor=scenarios.Sensor(noise_percent_rms=noise, seed=seed))
    return conditions.apply(sc, conds) if conds else sc


def _band_noise(x, got, clean, roughness):
    """RMS over the bridge of the band-limited difference, relative to the band-limited R."""
    on = (x >= 0) & (x <= 25.0)
    d = band_limit(x, got - clean, BAND)
    r = band_limit(x, roughness, BAND)
    return float(np.sqrt(np.mean(d[on] ** 2) / np.mean(r[on] ** 2)))


@pytest.fixture(scope="module", params=["golden-car", "vbi2d-two-axle"])
def noisy_pass(request):
    sc = _case(request.param)
    clean = engines.get("reference").simulate(sc, 0)
    noisy = scenarios.sensors.apply_to_record(clean, scenarios.Sensor(noise_percent_rms=1.0, seed=3), 0)
    model = LinearModel.from_vehicle(engines.Problem.from_scenario(sc).vehicle)
    return request.param, sc, clean, noisy, model


def test_combined_contact_response_is_the_plain_one_without_noise(noisy_pass):
    # the correction filters the force-free rows' residual, which vanishes for exact channels
    name, sc, clean, _, model = noisy_pass
    plain, _ = contact_response(model, clean.channels, 1000.0)
    comb = combined_contact_response(model, clean.channels, 1000.0)
    assert comb.redundancy == 2 if name == "vbi2d-two-axle" else comb.redundancy == 1
    for k in range(model.n_contacts):
        assert _band_noise(clean.x, comb.w[:, k], plain[:, k], sc.roughness.height(clean.x)) < 1e-4


def test_combined_contact_response_weighs_channels_by_their_noise(noisy_pass):
    # 1 % noise on each channel's RMS: an axle's channel is ten times noisier than the body's,
    # which also shows the axle's motion (through the suspension); the combination must beat the
    # axle's own reading several times over, and find the body channel's noise from the data
    name, sc, clean, noisy, model = noisy_pass
    plain, _ = contact_response(model, clean.channels, 1000.0)
    noisy_plain, _ = contact_response(model, noisy.channels, 1000.0)
    comb = combined_contact_response(model, noisy.channels, 1000.0)
    rough = sc.roughness.height(clean.x)
    for k in range(model.n_contacts):
        before = _band_noise(clean.x, noisy_plain[:, k], plain[:, k], rough)
        after = _band_noise(clean.x, comb.w[:, k], plain[:, k], rough)
        assert after < before / 3, (name, k, before, after)
    # the noise of every channel from the residual's cross-spectra (Whittle), the axles' too
    for i, c in enumerate(comb.channels):
        true_std = np.std(noisy.channels[c] - clean.channels[c])
        assert comb.noise_std[i] == pytest.approx(true_std, rel=0.1 if c == model.primary else 0.35), c


def test_contact_forces_from_the_rigid_body_balance(noisy_pass):
    # heave (and pitch) balance: the forces from the accelerations alone, the engine's truth
    name, sc, clean, _, model = noisy_pass
    comb = combined_contact_response(model, clean.channels, 1000.0)
    W = model.static_loads(engines.problem.GRAVITY)
    for k, c in enumerate(clean.contact_names):
        want = clean.truth[f"contact_force/{c}"]
        got = comb.f[:, k] - W[k]
        assert np.sqrt(np.mean((got - want) ** 2)) < 1e-6 * np.sqrt(np.mean(want ** 2))


@pytest.mark.parametrize("vehicle,noise,limit", [
    ("golden-car", 0.0, 0.005),        # issue 14's target: <= 0.5 % noise-free
    ("golden-car", 1.0, 0.025),        # and <= 2.5 % at 1 % noise (the paper's case otherwise)
    ("vbi2d-two-axle", 0.0, 0.005),
    ("vbi2d-two-axle", 1.0, 0.02),     # the rear axle identifies the bridge
])
def test_robust_estimator_on_real_vehicles(vehicle, noise, limit):
    sc = _case(vehicle, noise)
    records = scenarios.run(sc, estimator=None).records
    est, _, metrics = scenarios.runs.evaluate(sc, records, "robust")
    assert metrics["err2_band"] < limit, metrics
    # and the massless-wheel reading of the same records is far worse (the paper's assumption)
    if noise == 0.0:
        _, _, body_only = scenarios.runs.evaluate(sc, records, "robust", vehicle_channels="body")
        assert body_only["err2_band"] > 10 * metrics["err2_band"]


@pytest.mark.parametrize("conds", [{"spans": 2}, {"bearing_stiffness_N_m": 1e8},
                                   {"damage_loss": 0.3}])
def test_robust_bridge_term_from_the_fe_modes(conds):
    # noise-free: with the bridge's own modal basis the estimate is as good as on the paper's
    # span; with the paper's sin(i pi x / L) the bridge term is the wrong shape
    sc = conditions.apply(scenarios.paper("C", seed=1), conds)
    records = scenarios.run(sc, estimator=None).records
    _, _, fe = scenarios.runs.evaluate(sc, records, "robust")
    _, _, sine = scenarios.runs.evaluate(sc, records, "robust", bridge_modes_from="sine")
    assert fe["err2_band"] < 0.003, fe
    assert sine["err2_band"] > 2 * fe["err2_band"], (fe, sine)


def test_bridge_modes_of_the_simple_span_are_the_sine():
    sc = scenarios.paper("C", seed=1)
    assert scenarios.runs.bridge_modes(sc.bridge) is None
    x = np.linspace(0.0, 25.0, 501)
    phi, omega = sc.bridge.modes(x, 3)
    fe = BridgeModes.from_samples(x, phi.T, omega)
    sine = BridgeModes.sine(25.0, 3)
    np.testing.assert_allclose(fe.ratios, sine.ratios, rtol=2e-3)      # 1, 4, 9 (FE, 25 elements)
    for a, b in zip(fe.shapes(x), sine.shapes(x)):
        np.testing.assert_allclose(a, b, atol=2e-3)


def test_bridge_modes_validate():
    x = np.linspace(0.0, 10.0, 20)
    with pytest.raises(ValueError, match="ascending"):
        BridgeModes.from_samples(x, np.ones((2, 20)), [2.0, 1.0])
    with pytest.raises(ValueError, match="left end"):
        BridgeModes.from_samples(x + 1.0, np.ones((1, 20)), [1.0])
    with pytest.raises(ValueError, match="one row"):
        BridgeModes.from_samples(x, np.ones((2, 19)), [1.0, 2.0])
    from estimator import RobustEstimator
    with pytest.raises(ValueError, match="not the span"):
        RobustEstimator(5e4, 5e3, 25.0, modes=BridgeModes.sine(30.0))


@pytest.mark.parametrize("conds,noise,warned", [
    ({"traffic_mass_ratio": 2.0, "traffic_in_passes": [2]}, 1.0, True),   # one pass only: seen
    ({}, 1.0, False),                                                      # noise alone: not
    ({"traffic_mass_ratio": 2.0}, 0.0, False),  # the same in every pass: no residual (blind)
])
def test_residual_tells_a_disturbance_that_differs_between_passes(conds, noise, warned):
    from estimator.robust import residual_warning
    sc = conditions.apply(dataclasses.replace(
        scenarios.paper("C", seed=1), sensor=scenarios.Sensor(noise_percent_rms=noise, seed=1)), conds)
    records = scenarios.run(sc, estimator=None).records
    est, _, metrics = scenarios.runs.evaluate(sc, records, "robust")
    assert (residual_warning(est) is not None) == warned, est.diagnostics["residual"]
    assert metrics["residual_warning"] == warned


def test_traffic_in_passes_is_validated():
    sc = scenarios.paper("C", seed=1)
    with pytest.raises(ValueError, match=r"traffic_in_passes must be 'all', a pass number or a list of them in \[1, 2\]"):
        conditions.apply(sc, {"traffic_mass_ratio": 1.0, "traffic_in_passes": [3]})
    with pytest.raises(ValueError, match="need traffic_mass_ratio"):
        conditions.apply(sc, {"traffic_in_passes": [1]})
    two = conditions.apply(sc, {"traffic_mass_ratio": 1.0, "traffic_in_passes": [2]})
    assert not two.passes[0].traffic and len(two.passes[1].traffic) == 1
