"""ISO 8608 classification from the displacement PSD (paper Table 1, eq. 30)."""

import math

import numpy as np
import pytest

from estimator import iso8608
from scenarios.roughness import ISO_CLASSES, ISO_GD_N0, Roughness, iso_class_limits

X = np.arange(2501) * 0.01          # the paper's bridge (25 m) sampled as at 10 m/s and 1 kHz


SEEDS = 60


@pytest.mark.parametrize("cls", ISO_CLASSES)
def test_generated_profiles_of_every_class(cls):
    """60 seeds per class (different phases in every class, 480 profiles): the right class every
    time, Gd(n0) well inside the class (limits 0.5 and 2 times the geometric mean) and within its
    95 % interval nearly always, and the fitted waviness near the generator's 2."""
    base = 1000 * ISO_CLASSES.index(cls)
    fits = [iso8608.classify(X, Roughness.iso8608(cls, base + s).height(X)) for s in range(SEEDS)]
    assert [f.roughness_class for f in fits] == [cls] * SEEDS
    assert all(f.class_limits_m3 == iso_class_limits(cls) for f in fits)
    ratio = np.array([f.gd_n0_m3 / ISO_GD_N0[cls] for f in fits])
    assert np.all((ratio > 0.6) & (ratio < 1.5))
    inside = [f.gd_n0_interval_m3[0] <= ISO_GD_N0[cls] <= f.gd_n0_interval_m3[1] for f in fits]
    assert sum(inside) >= 0.85 * SEEDS
    w = np.array([f.waviness for f in fits])
    assert abs(w.mean() - 2.0) < 0.08
    assert np.all(np.abs(w - 2.0) < 0.65)
    assert all(f.n_bins == 48 for f in fits)                     # n = 0.1 .. 2 cycles/m on 25 m


def test_waviness_over_many_seeds_and_a_wider_band():
    w = np.array([iso8608.classify(X, Roughness.iso8608("D", 5000 + s).height(X), band_m=(0.25, 10)).waviness
                  for s in range(40)])
    assert abs(w.mean() - 2.0) < 0.05 and w.std() < 0.2


@pytest.mark.parametrize("waviness", [1.5, 3.0])
def test_other_waviness_is_fitted(waviness):
    w = [iso8608.classify(X, Roughness.iso8608("C", s, waviness=waviness).height(X)).waviness
         for s in range(20)]
    assert abs(np.mean(w) - waviness) < 0.15


def test_waviness_far_from_2_is_noted():
    fit = iso8608.classify(X, Roughness.iso8608("C", 3, waviness=3.5).height(X))
    assert "waviness" in fit.note and fit.waviness > 3


def test_psd_integrates_to_the_variance():
    """Parseval: the one-sided PSD integrates to the variance of the (linearly detrended) profile."""
    rng = np.random.default_rng(7)
    y = np.cumsum(rng.normal(size=4096)) * 1e-3                  # a w = 2 random walk
    x = np.arange(y.size) * 0.02
    n, psd = iso8608.displacement_psd(x, y)
    slope = np.diff(y) / 0.02
    gain = (2 * np.sin(np.pi * n * 0.02) / 0.02) ** 2
    assert np.sum(psd * gain) * (n[1] - n[0]) == pytest.approx(np.var(slope), rel=1e-9)
    # the profile without its trend closes on itself: one period is its first N - 1 samples
    detrended = np.cumsum(np.concatenate([[0.0], slope - slope.mean()])) * 0.02
    assert np.sum(psd) * (n[1] - n[0]) == pytest.approx(np.var(detrended[:-1]), rel=1e-9)


def test_single_harmonic_lands_in_its_bin():
    x = np.arange(2500) * 0.01
    y = 0.004 * np.cos(2 * np.pi * 0.8 * x)
    n, psd = iso8608.displacement_psd(x, y)
    k = int(np.argmax(psd))
    assert n[k] == pytest.approx(0.8, abs=0.02)
    assert psd[k] * (n[1] - n[0]) == pytest.approx(0.004 ** 2 / 2, rel=0.02)   # the wave's variance


def test_flat_profile_is_class_a():
    fit = iso8608.classify(X, np.zeros_like(X))
    assert fit.roughness_class == "A" and fit.gd_n0_m3 == 0 and math.isnan(fit.waviness)
    assert "flat" in fit.note


def test_beyond_class_h_is_noted():
    fit = iso8608.classify(X, Roughness.iso8608("H", 1, gd_n0=4 * ISO_GD_N0["H"]).height(X))
    assert fit.roughness_class == "H" and "above class H" in fit.note


def test_to_dict_carries_table1_and_the_psd():
    fit = iso8608.classify(X, Roughness.iso8608("B", 2).height(X))
    d = fit.to_dict()
    assert d["class"] == "B" and d["class_limits_m3"] == [32e-6, 128e-6]
    assert [r["class"] for r in d["table1_m3"]] == list(ISO_CLASSES)
    assert d["table1_m3"][2] == {"class": "C", "lower_m3": 128e-6, "geometric_mean_m3": 256e-6,
                                 "upper_m3": 512e-6}
    assert len(d["psd"]["n_cycles_m"]) == len(d["psd"]["gd_m3"]) == d["bins"]
    assert d["fit"]["waviness"] == fit.waviness


@pytest.mark.parametrize("x, y, band, message", [
    (np.arange(200) * 0.01, np.zeros(200), (0.5, 10), "only"),                 # 2 m: too short
    (np.sort(np.random.default_rng(1).uniform(0, 25, 2501)), np.zeros(2501), (0.5, 10), "uniformly"),
    (X, np.zeros_like(X), (0.01, 10), "Nyquist"),
    (X, np.zeros_like(X), (10, 0.5), "0 < shortest < longest"),
    (X, np.full_like(X, np.nan), (0.5, 10), "finite"),
    (X, np.zeros(10), (0.5, 10), "shape"),
])
def test_bad_input(x, y, band, message):
    with pytest.raises(ValueError, match=message):
        iso8608.classify(x, y, band_m=band)


@pytest.mark.parametrize("cls", ["A", "C", "E"])
def test_classifies_the_papers_estimates(cls):
    """The estimator's output (paper case, reference engine) classifies like the true profile."""
    import scenarios

    run = scenarios.run(scenarios.paper(cls, seed=1))
    on = (run.estimate.x >= 0) & (run.estimate.x <= 25.0)
    est = iso8608.classify(run.estimate.x[on], run.estimate.roughness[on])
    true = iso8608.classify(run.estimate.x[on], run.true_roughness[on])
    assert est.roughness_class == true.roughness_class == cls
    assert est.gd_n0_m3 == pytest.approx(true.gd_n0_m3, rel=0.02)
    assert est.waviness == pytest.approx(true.waviness, abs=0.02)
