"""Sensor error models (scenarios.sensors), the Sensor fields and their application in runs."""

import dataclasses
import math

import numpy as np
import pytest

import scenarios
from scenarios import sensors
from scenarios.model import GRAVITY, Sensor


def test_default_sensor_is_ideal_and_old_constructors_work():
    assert Sensor().is_ideal
    assert Sensor(500.0).sampling_rate_hz == 500.0
    assert Sensor(sampling_rate_hz=200.0).is_ideal
    assert not Sensor(noise_percent_rms=1.0).is_ideal


@pytest.mark.parametrize("kwargs, field", [
    ({"noise_density_ug_rthz": -1.0}, "noise_density_ug_rthz"),
    ({"noise_percent_rms": float("nan")}, "noise_percent_rms"),
    ({"resolution_m_s2": -1e-3}, "resolution_m_s2"),
    ({"bias_m_s2": float("inf")}, "bias_m_s2"),
    ({"drift_m_s3": "x"}, "drift_m_s3"),
    ({"seed": -1}, "seed"),
    ({"seed": 1.5}, "seed"),
])
def test_sensor_validation_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Sensor(**kwargs)


def test_presets_and_noise_std():
    mems = sensors.preset("mems-adxl355")
    assert mems.noise_density_ug_rthz == 25.0 and mems.sampling_rate_hz == 1000.0
    assert sensors.preset("iepe").noise_density_ug_rthz == 0.3
    assert sensors.preset("smartphone", sampling_rate_hz=200.0).sampling_rate_hz == 200.0
    assert sensors.preset("ideal").is_ideal
    # density: sigma = d * 1e-6 g * sqrt(fs / 2)
    assert sensors.noise_std(mems) == pytest.approx(25e-6 * GRAVITY * math.sqrt(500.0))
    # the two white parts add in variance
    s = Sensor(noise_density_ug_rthz=10.0, noise_percent_rms=1.0)
    d = 10e-6 * GRAVITY * math.sqrt(500.0)
    assert sensors.noise_std(s, 2.0) == pytest.approx(math.hypot(d, 0.02))
    with pytest.raises(ValueError, match="preset"):
        sensors.preset("laser")


def test_apply_is_seeded_independent_per_pass_and_scaled_to_the_rms():
    t = np.arange(20000) / 1000.0
    clean = np.sin(2 * np.pi * 1.3 * t) * 2.0
    s = Sensor(noise_percent_rms=5.0, seed=3)
    a0 = sensors.apply(s, clean, 0)
    assert np.array_equal(a0, sensors.apply(s, clean, 0))             # reproducible
    a1 = sensors.apply(s, clean, 1)
    e0, e1 = a0 - clean, a1 - clean
    assert abs(np.corrcoef(e0, e1)[0, 1]) < 0.05                       # passes independent
    rms = np.sqrt(np.mean(clean ** 2))
    assert np.std(e0) == pytest.approx(0.05 * rms, rel=0.03)
    assert not np.array_equal(a0, sensors.apply(dataclasses.replace(s, seed=4), clean, 0))
    assert np.array_equal(sensors.apply(Sensor(), clean), clean)       # ideal: unchanged copy


def test_bias_drift_and_quantization():
    t = np.arange(1000) / 1000.0
    clean = 0.01 * np.cos(2 * np.pi * 3 * t)
    s = Sensor(bias_m_s2=0.05, drift_m_s3=0.2)
    out = sensors.apply(s, clean, 0, t)
    assert np.allclose(out - clean, 0.05 + 0.2 * t)
    q = Sensor(resolution_m_s2=1e-3)
    out = sensors.apply(q, clean)
    assert np.allclose(out / 1e-3, np.round(out / 1e-3), atol=1e-9)
    assert np.max(np.abs(out - clean)) <= 0.5e-3 + 1e-12


def test_new_fields_round_trip_through_dict_and_toml(tmp_path):
    sc = dataclasses.replace(scenarios.paper("C", 1), sensor=sensors.preset("smartphone", seed=7))
    data = sc.to_dict()
    assert data["sensor"]["noise_density_ug_rthz"] == 150.0 and data["sensor"]["seed"] == 7
    assert scenarios.from_dict(data).sensor == sc.sensor
    path = scenarios.save(sc, tmp_path / "s.toml")
    assert scenarios.load(path).sensor == sc.sensor


def test_run_applies_the_sensor_and_keeps_the_clean_signal():
    sc = scenarios.paper("C", 1)
    clean = scenarios.run(sc)
    noisy = scenarios.run(dataclasses.replace(sc, sensor=Sensor(noise_percent_rms=1.0, seed=2)))
    for rc, rn in zip(clean.records, noisy.records):
        assert np.array_equal(rn.truth["acc_clean"], rc.acc)
        assert np.array_equal(rc.truth["acc_clean"], rc.acc)           # ideal sensor
        assert not np.array_equal(rn.acc, rn.truth["acc_clean"])
        assert rn.meta["sensor"]["noise_percent_rms"] == 1.0
    # the ideal sensor leaves the paper's metrics as they were (Table 4 reproduction)
    import engines
    from scenarios.runs import estimate_from_records
    recs = [engines.get("reference").simulate(sc, i) for i in range(2)]
    est = estimate_from_records(sc, recs)
    import estimator
    ref = estimator.profile_errors(est.x, est.roughness, sc.roughness.height(est.x), 25.0)
    # the run's scoring reads the true profile off the engine's step grid (reuse_grid), a fresh
    # transform here: the two differ by the transform's error (1e-11 of R), not by the sensor
    assert clean.metrics["err2"] == pytest.approx(ref["err2"], rel=1e-9)
    assert clean.metrics["err1"] == pytest.approx(ref["err1"], rel=1e-9)
    assert clean.metrics["band_m"] == [0.5, 10.0]
    assert noisy.metrics["err2_band"] > clean.metrics["err2_band"]


def test_every_channel_gets_its_own_noise_and_the_primary_keeps_the_pass_stream():
    import engines
    from scenarios.vehicles import preset
    sc = dataclasses.replace(scenarios.paper("C", seed=1), vehicle=preset("golden-car"),
                             approach_length_m=5.0)
    rec = engines.get("reference").simulate(sc, 1)
    sensor = scenarios.Sensor(noise_percent_rms=5.0, seed=3)
    noisy = sensors.apply_to_record(rec, sensor, 1)
    assert set(noisy.channels) == {"body", "axle"}
    np.testing.assert_array_equal(noisy.acc, noisy.channels["body"])
    np.testing.assert_array_equal(noisy.acc, sensors.apply(sensor, rec.acc, 1, rec.t))
    e_body = noisy.channels["body"] - rec.channels["body"]
    e_axle = noisy.channels["axle"] - rec.channels["axle"]
    # each 5 % of its own channel's RMS, and independent of each other
    for e, clean in ((e_body, rec.channels["body"]), (e_axle, rec.channels["axle"])):
        assert np.std(e) == pytest.approx(0.05 * np.sqrt(np.mean(clean**2)), rel=0.05)
    assert abs(np.corrcoef(e_body, e_axle)[0, 1]) < 0.05
    np.testing.assert_array_equal(noisy.truth["acc_clean/axle"], rec.channels["axle"])
