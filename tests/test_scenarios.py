"""Scenario model, ISO 8608 roughness, TOML files and validation."""

import math

import numpy as np
import pytest

import scenarios
from scenarios import Bridge, Pass, Physics, Roughness, Scenario, Sensor, Vehicle


def test_paper_case_is_tables_2_and_3():
    sc = scenarios.paper("C", seed=1)
    assert (sc.vehicle.mass_kg, sc.vehicle.stiffness_N_m, sc.vehicle.damping_N_s_m) == (1000, 5e4, 5000)
    assert [p.speed_m_s for p in sc.passes] == [10, 10]
    assert sc.added_mass_ratio(1) == pytest.approx(1.1)
    assert sc.sensor.sampling_rate_hz == 1000
    b = sc.bridge
    assert (b.span_m, b.flexural_rigidity_N_m2, b.mass_per_length_kg_m, b.damping_ratio, b.n_elements) == \
        (25, 3.3e9, 4800, 0.02, 25)


def test_iso8608_periodogram_matches_gd_over_many_seeds():
    """Averaged over 40 seeds, the one-sided periodogram of R(x) in octave bands from 0.04 to
    5 cycles/m equals the band average of Gd(n) = Gd(n0) (n / n0)^-2 within 10 %.

    Statistics: with fixed amplitudes and random phases, each band's power averaged over 40
    seeds has a relative standard deviation of a few percent; the Hann window's leakage from the
    steep spectrum biases the lowest band by a few percent more.
    """
    cls = "C"
    dx, length = 0.02, 400.0
    x = np.arange(0.0, length, dx)
    win = np.hanning(x.size)
    scale = 2.0 * dx / np.sum(win**2)                  # one-sided PSD [m^3] of a windowed record
    freqs = np.fft.rfftfreq(x.size, dx)
    psd = np.zeros(freqs.size)
    seeds = range(40)
    for seed in seeds:
        r = Roughness.iso8608(cls, seed=seed).height(x)
        psd += scale * np.abs(np.fft.rfft(win * r)) ** 2
    psd /= len(seeds)
    freqs[0] = np.nan                                  # the mean: not part of any band
    gd = scenarios.ISO_GD_N0[cls] * (freqs / 0.1) ** -2.0
    edges = 0.04 * 2.0 ** np.arange(8)                  # 0.04 ... 5.12 cycles/m
    for lo, hi in zip(edges[:-1], edges[1:]):
        band = (freqs >= lo) & (freqs < hi)
        assert abs(psd[band].sum() / gd[band].sum() - 1) < 0.10, (lo, hi)


def test_iso8608_same_seed_same_profile_and_class_scaling():
    x = np.linspace(-20, 30, 5001)
    a = Roughness.iso8608("C", seed=7).height(x)
    assert np.array_equal(a, Roughness.iso8608("C", seed=7).height(x))
    assert not np.allclose(a, Roughness.iso8608("C", seed=8).height(x))
    e = Roughness.iso8608("E", seed=7).height(x)     # Gd(E) = 16 Gd(C): amplitudes four times
    assert np.allclose(e, 4 * a)


def test_harmonic_slope_is_the_exact_derivative_and_fast_path_matches_direct_sum():
    r = Roughness.iso8608("C", seed=3)
    x = np.linspace(-20.0, 30.0, 50001)               # uniform grid: chirp-z fast path
    n, a, ph = r.n, r.amplitude, r.phase
    direct_h = (a * np.cos(2 * np.pi * np.outer(x, n) + ph)).sum(axis=1)
    direct_s = (-2 * np.pi * n * a * np.sin(2 * np.pi * np.outer(x, n) + ph)).sum(axis=1)
    assert np.max(np.abs(r.height(x) - direct_h)) < 1e-9 * np.std(direct_h)
    assert np.max(np.abs(r.slope(x) - direct_s)) < 1e-8 * np.std(direct_s)
    xs = np.array([0.123, 7.7, -3.3])                 # scattered points: direct path
    h = 1e-6
    fd = (r.height(xs + h) - r.height(xs - h)) / (2 * h)
    assert np.allclose(r.slope(xs), fd, rtol=1e-6, atol=1e-9)


def test_a_sub_grid_is_read_off_the_last_grid_only_on_request_and_equals_the_direct_sum():
    """``height(x, reuse_grid=True)`` on every s-th point of the last uniform grid returns that
    grid's values; they equal the direct sum of the harmonics as the transform does (1e-9 of
    the profile's spread), and without the request a value does not depend on what was
    evaluated before (bit-equal before and after)."""
    r = Roughness.iso8608("C", seed=5)
    other = Roughness.iso8608("C", seed=6)
    x_fine = -20.0 + 0.005 * np.arange(10001)       # an engine's steps at h / 2 = 0.5 ms, 10 m/s
    x_samples = -20.0 + 0.01 * np.arange(5001)      # the sensor samples: every 2nd step
    fresh = r.height(x_samples)
    fine_h, fine_s = r.height_and_slope(x_fine)
    reused = r.height(x_samples, reuse_grid=True)
    assert np.array_equal(reused, fine_h[::2])                    # read off the last grid
    assert not np.array_equal(reused, fresh)                      # (another transform's rounding)
    n, a, ph = r.n, r.amplitude, r.phase
    direct = (a * np.cos(2 * np.pi * np.outer(x_samples, n) + ph)).sum(axis=1)
    assert np.max(np.abs(reused - direct)) < 1e-9 * np.std(direct)
    r.height_and_slope(x_fine)
    assert np.array_equal(r.height(x_samples), fresh)             # not reused unless asked
    r.height_and_slope(x_fine)
    off = -20.0 + 0.005 * 3 + 0.015 * np.arange(3000)            # every 3rd step from step 3
    assert np.array_equal(r.height(off, reuse_grid=True), fine_h[3:3 + 3 * 3000:3])
    # not every s-th point of the kept grid, another profile, or beyond the grid: a new transform
    for prof, xs in ((r, -20.0 + 0.0051 * np.arange(5001)), (other, x_samples),
                     (r, -20.0 + 0.01 * np.arange(5002))):
        expected = prof.height(xs)
        r.height_and_slope(x_fine)
        assert np.array_equal(prof.height(xs, reuse_grid=True), expected)


def test_from_samples_interpolates_and_its_slope_is_its_derivative():
    xk = np.linspace(0, 10, 101)
    hk = 0.01 * np.sin(xk)
    r = Roughness.from_samples(xk, hk)
    assert np.allclose(r.height(xk), hk)
    xs = np.linspace(0.5, 9.5, 37)
    fd = (r.height(xs + 1e-6) - r.height(xs - 1e-6)) / 2e-6
    assert np.allclose(r.slope(xs), fd, atol=1e-8)
    assert np.allclose(r.slope(xs), 0.01 * np.cos(xs), atol=1e-5)
    assert r.height(np.array([-1.0, 11.0])).tolist() == [0.0, 0.0]


def test_smooth_profile_is_zero():
    r = Roughness.smooth()
    assert not np.any(r.height(np.linspace(-5, 5, 11)))
    assert not np.any(r.slope(np.linspace(-5, 5, 11)))


def test_toml_round_trip(tmp_path):
    for rough in (Roughness.iso8608("E", seed=4), Roughness.from_harmonics([0.5, 1.0], [1e-3, 2e-3], [0.1, 0.2]),
                  Roughness.from_samples(np.linspace(0, 5, 6), np.arange(6) * 1e-3), Roughness.smooth()):
        sc = Scenario(roughness=rough, passes=(Pass(12.0, 0.0), Pass(12.0, 150.0)),
                      physics=Physics(contact="unilateral"), solver_step_s=5e-4, name="trip")
        path = scenarios.save(sc, tmp_path / "sc.toml")
        back = scenarios.load(path)
        assert back.to_dict() == sc.to_dict()
        x = np.linspace(-3, 8, 101)
        assert np.allclose(back.roughness.height(x), rough.height(x))


def test_toml_errors_name_the_problem(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[bridge]\nspan_m = -3.0\n")
    with pytest.raises(ValueError, match=r"bad.toml: Bridge.span_m must be a finite number in \[1, 10000\] m; got -3.0"):
        scenarios.load(bad)
    bad.write_text("[bridge]\nspan = 3.0\n")
    with pytest.raises(ValueError, match="span"):
        scenarios.load(bad)
    bad.write_text("speed = 3\n")
    with pytest.raises(ValueError, match="unknown scenario keys"):
        scenarios.load(bad)


@pytest.mark.parametrize("make, match", [
    (lambda: Bridge(damping_ratio=1.5), "damping_ratio"),
    (lambda: Bridge(n_elements=1), "n_elements"),
    (lambda: Vehicle(mass_kg=0), "mass_kg"),
    (lambda: Pass(speed_m_s=-1), "speed_m_s"),
    (lambda: Pass(added_mass_kg=-5), "added_mass_kg"),
    (lambda: Sensor(sampling_rate_hz=float("nan")), "sampling_rate_hz"),
    (lambda: Physics(contact="sticky"), "contact"),
    (lambda: Scenario(passes=()), "passes"),
    (lambda: Scenario(solver_step_s=0.01), "solver_step_s"),
    (lambda: Roughness.iso8608("Z"), "roughness class"),
    (lambda: Roughness.from_harmonics([0.0], [1.0], [0.0]), "n must be > 0"),
    (lambda: Roughness.from_samples([0, 1, 1, 2], [0, 0, 0, 0]), "strictly increasing"),
])
def test_bad_scenario_values_raise_named_errors(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_run_composes_engine_and_estimator():
    sc = scenarios.paper("A", seed=5)
    run = scenarios.run(sc, engine="reference")
    assert len(run.records) == 2 and run.engine == "reference"
    mask = (run.estimate.x >= 0) & (run.estimate.x <= 25)
    true = sc.roughness.height(run.estimate.x[mask])
    est = run.estimate.roughness[mask]
    assert run.metrics["err2"] == pytest.approx(np.abs(est - true).sum() / np.abs(true).sum())
    assert run.metrics["err1"] == pytest.approx(math.sqrt(((est - true) ** 2).sum()))
    assert run.metrics["err2"] < 0.02                  # the method works (paper: about 0.5 %)
