"""Estimators on passes their model does not describe exactly (issue 16): the roughness
representations that make such passes, the quadrature's start, the paper estimator's automatic
quadrature, the robust estimator's vehicle fit and stated timing, its band's coverage, the IRI
and the ERD profile format."""

import dataclasses
import math

import numpy as np
import pytest

import estimator
import scenarios
from estimator import iri as iri_mod
from estimator.numerics import integrate, starts_with_jump
from scenarios import mismatch as mm
from scenarios.erd import erd_text, read_erd


@pytest.fixture(scope="module")
def passes():
    """The paper's case (class C, seed 1), noise-free: as the suite simulates it, with the
    profile handed over linearly interpolated with a backward-difference slope, and starting
    with a jump (the profile's onset at the record's first sample)."""
    return {"exact": mm.make_passes(mm.Mismatch()),
            "linear-backward": mm.make_passes(mm.Mismatch(slope="linear-backward")),
            "jump": mm.make_passes(mm.Mismatch(jump_start=True))}


def _stated(ps, k=1.0, c=1.0, added=1.0):
    """``ps`` with the estimator told k_v, c_v and the added masses times these factors."""
    veh = dataclasses.replace(ps.stated_vehicle, stiffness_N_m=ps.stated_vehicle.stiffness_N_m * k,
                              damping_N_s_m=ps.stated_vehicle.damping_N_s_m * c)
    m_v = veh.mass_kg
    return dataclasses.replace(ps, stated_vehicle=veh,
                               stated_masses_kg=[m_v + (m - m_v) * added for m in ps.stated_masses_kg])


# ---------------------------------------------------------------- roughness representations
def test_linear_backward_representation_lags_the_slope_by_half_the_spacing():
    r = scenarios.Roughness.iso8608("C", seed=3)
    h = 0.01
    lb = r.represented("linear-backward", h)
    nodes = h * np.arange(-500, 3000)
    assert np.allclose(lb.height(nodes), r.height(nodes), rtol=0, atol=1e-13)   # the samples
    mid = nodes[:-1] + 0.5 * h                                                   # linear between
    assert np.allclose(lb.height(mid), 0.5 * (r.height(nodes[:-1]) + r.height(nodes[1:])), atol=1e-15)
    x = np.linspace(0.0, 25.0, 1001)
    assert np.allclose(lb.slope(x), (lb.height(x) - lb.height(x - h)) / h, atol=1e-12)
    # the backward difference is R' half a spacing back (to second order: the profile's content
    # up to 10 cycles/m leaves 2.1 % at h = 1 cm on this profile, the difference of sin(u)/u from
    # 1 at u = pi n h); against R' at x itself it is 18 %
    lag = np.sqrt(np.mean((lb.slope(x) - r.slope(x - h / 2)) ** 2) / np.mean(r.slope(x) ** 2))
    none = np.sqrt(np.mean((lb.slope(x) - r.slope(x)) ** 2) / np.mean(r.slope(x) ** 2))
    assert lag < 0.03 and none > 6 * lag
    back = scenarios.Roughness.from_spec(lb.spec)
    assert back.representation == "linear-backward" and np.array_equal(back.slope(x), lb.slope(x))
    assert lb.represented("analytic").representation == "analytic"
    with pytest.raises(ValueError, match="spacing_m"):
        r.represented("linear-backward")
    with pytest.raises(ValueError, match="representation"):
        r.represented("spline")


def test_onset_starts_flat_and_its_slope_is_the_heights_derivative():
    r = scenarios.Roughness.iso8608("C", seed=3).with_onset(-20.0, 0.05)
    x = np.linspace(-21.0, -19.0, 20001)
    assert np.all(r.height(x[x < -20.0]) == 0.0) and np.all(r.slope(x[x < -20.0]) == 0.0)
    num = np.gradient(r.height(x), x)
    assert np.max(np.abs(num - r.slope(x))[1:-1]) < 1e-3 * np.max(np.abs(r.slope(x)))
    plain = scenarios.Roughness.iso8608("C", seed=3)
    far = np.linspace(0.0, 25.0, 101)
    assert np.allclose(r.height(far), plain.height(far) - plain.height(np.array([-20.0]))[0])
    back = scenarios.Roughness.from_spec(r.represented("linear-backward", 0.01).spec)
    assert back.representation == "linear-backward" and back.spec["onset_m"] == -20.0


# ---------------------------------------------------------------- the quadrature's start
def test_starts_with_jump_and_the_start_readings():
    t = np.arange(2000) * 1e-3
    smooth = np.cos(9.0 * t)
    assert not starts_with_jump(smooth)
    # a step right after sample 0 (the later samples' smooth continuation starts at 1)
    stepped = smooth.copy()
    stepped[0] = 0.0
    assert starts_with_jump(stepped)
    exact = np.sin(9.0 * t) / 9.0                          # the integral of the continuation
    smooth_err = abs(integrate(stepped, 1e-3)[-1] - exact[-1])
    extrap_err = abs(integrate(stepped, 1e-3, start="extrapolate")[-1] - exact[-1])
    assert extrap_err < 1e-9 < 1e-5 < smooth_err
    # "trapezoid" is the trapezoidal rule on the first interval, the high order after it
    trap = integrate(stepped, 1e-3, start="trapezoid")
    assert trap[1] == pytest.approx(0.5e-3 * (stepped[0] + stepped[1]), rel=1e-12)
    assert abs((trap[-1] - trap[1]) - (exact[-1] - exact[1])) < 1e-11
    # every reading is exact on a smooth record to the quadrature's order, with a decay too
    for start in ("smooth", "trapezoid", "extrapolate"):
        y = integrate(np.sin(7 * t), 1e-3, start=start, decay=3.0)
        want = (3 * np.sin(7 * t) - 7 * np.cos(7 * t) + 7 * np.exp(-3 * t)) / 58
        assert np.max(np.abs(y - want)) < (2e-11 if start == "trapezoid" else 1e-14)
    with pytest.raises(ValueError, match="start"):
        integrate(smooth, 1e-3, start="magic")


# ---------------------------------------------------------------- the paper's estimator
def test_paper_estimator_is_never_worse_than_the_trapezoidal_rule(passes):
    """Full-band err2 (the paper's eq. 34), true initial state, noise-free: the automatic
    quadrature keeps the sixth order on the suite's own passes, takes the trapezoid where the
    profile is linear between samples, the extrapolated start where the record starts with a
    step (measured 0.93/4.45 %, 1.95/1.95 %, 0.65/45.7 % auto/trapezoid)."""
    chosen = {}
    for name, ps in passes.items():
        auto = mm.estimate(ps, "paper")
        trap = mm.estimate(ps, "paper", integration_order=2, start="smooth")
        e_auto, e_trap = mm.score(ps, auto)["err2"], mm.score(ps, trap)["err2"]
        assert e_auto <= e_trap * (1 + 1e-9), name
        chosen[name] = (auto.integration["order"], auto.integration["start"])
    assert chosen == {"exact": (6, "smooth"), "linear-backward": (2, "smooth"),
                      "jump": (6, "extrapolate")}
    exact = passes["exact"]
    fixed = mm.estimate(exact, "paper", integration_order=6, start="smooth")
    assert np.array_equal(fixed.roughness, mm.estimate(exact, "paper").roughness)  # Table 4 as was
    assert mm.score(passes["jump"], mm.estimate(passes["jump"], "paper"))["err2"] < 0.02


# ---------------------------------------------------------------- the robust estimator
def test_robust_estimator_fits_a_vehicle_stated_wrong(passes):
    """Told k_v and c_v 10 % high (the passes' vehicle is 10 % softer and less damped) and the
    added mass 2 % high: the fitted vehicle puts the noise-free band err2 at the suite's own
    level (0.06 %; 11.5 % and 1.7 % with the vehicle as stated)."""
    exact = passes["exact"]
    for factors, fixed_err in (({"k": 1.1, "c": 1.1}, 0.05), ({"added": 1.02}, 0.01)):
        ps = _stated(exact, **factors)
        est = mm.estimate(ps, "robust")
        assert mm.score(ps, est)["err2_band"] < 0.003, factors
        assert mm.score(ps, mm.estimate(ps, "robust", vehicle_model="fixed"))["err2_band"] > fixed_err
        v = est.vehicle
        assert v["fitted"]
        assert v["stiffness_N_m"] == pytest.approx(5e4, rel=5e-3)
        assert v["damping_N_s_m"] == pytest.approx(5e3, rel=5e-3)
        assert v["masses_kg"][1] == pytest.approx(1100.0, rel=1e-4)


def test_robust_estimator_takes_a_stated_delay(passes):
    """A damper input half a sample late (the linear-backward profile) or an acceleration record
    half a sample late: unidentifiable from passes at one speed (every pass's profile moves
    alike), 1.3 % unstated; stated, 0.06 % (noise-free band err2)."""
    lb = passes["linear-backward"]
    assert mm.score(lb, mm.estimate(lb, "robust"))["err2_band"] > 0.01
    assert mm.score(lb, mm.estimate(lb, "robust", damper_delay_s=0.5e-3))["err2_band"] < 0.003
    exact = passes["exact"]
    late = dataclasses.replace(exact, records=[dataclasses.replace(r, acc=mm.delay_record(r.acc, 1e3, 0.5e-3))
                                               for r in exact.records])
    assert mm.score(late, mm.estimate(late, "robust"))["err2_band"] > 0.01
    assert mm.score(late, mm.estimate(late, "robust", acc_delay_s=0.5e-3))["err2_band"] < 0.003


def test_robust_estimator_on_a_record_that_starts_with_a_jump(passes):
    ps = passes["jump"]
    assert starts_with_jump(ps.records[0].acc)
    assert mm.score(ps, mm.estimate(ps, "robust"))["err2_band"] < 0.003


def test_band_covers_the_model_error_noise_free(passes):
    """The 95 % band held the band-limited truth at 10-28 % of the span's samples noise-free
    (its noise part alone); with the timing's and the vehicle's parts it holds about 95 % (one
    case is one draw of the model error: 89-99 % measured), also where a half-sample delay is
    not stated (the 1.3 % error it leaves)."""
    cover = []
    for ps in (passes["exact"], passes["linear-backward"], _stated(passes["exact"], k=1.1, c=1.1)):
        est = mm.estimate(ps, "robust")
        cover.append(mm.score(ps, est)["coverage"])
        assert set(est.std_parts) == {"noise", "bridge", "vehicle", "timing"}
        assert np.allclose(est.std_band ** 2, sum(v ** 2 for v in est.std_parts.values()))
    assert min(cover) >= 0.8 and np.mean(cover) >= 0.9, cover


@pytest.mark.slow
def test_band_coverage_over_a_monte_carlo_of_mismatched_passes():
    """Issue 16's calibration: over 50 cases mixing roughness seeds, noise 0-5 % and every
    mismatch, the 95 % band holds 90-99 % of the span's samples (measured 97.5 %)."""
    res = mm.coverage_study(mm.monte_carlo_cases(50, seed=0))
    assert 0.90 <= res["coverage"] <= 0.99


# ---------------------------------------------------------------- IRI and ERD
def test_timing_offset_delays_every_channel_of_a_mismatched_pass():
    # before the fix the sensor read the engine's undelayed channels: the offset did nothing
    sc = dataclasses.replace(scenarios.paper("C", seed=1, approach_length_m=2.0, departure_length_m=1.0), vehicle=scenarios.vehicle_preset("golden-car"))
    a = mm.make_passes(mm.Mismatch(), scenario=sc)
    b = mm.make_passes(mm.Mismatch(timing_offset_samples=0.5), scenario=sc)
    fs = sc.sensor.sampling_rate_hz
    for name in ("body", "axle"):
        clean, late = a.records[0].channels[name], b.records[0].channels[name]
        shift = np.max(np.abs(late - clean))
        assert shift > 1e-3 * np.max(np.abs(clean))
        # a record read half a sample late is close to the midpoints of the clean one (error
        # ~ h^2 a'' / 8 against the shift's h a' / 2: measured 4 % and 9 % of the shift)
        mid = 0.5 * (clean[8:-9] + clean[7:-10])
        assert np.max(np.abs(late[8:-9] - mid)) < 0.2 * shift
    assert np.array_equal(b.records[0].acc, b.records[0].channels["body"])


def test_suspension_errors_change_the_suspension_only():
    qc = scenarios.vehicle_preset("golden-car")
    p = mm.perturbed_vehicle(qc, 0.1, -0.2)
    assert p.suspension_stiffness_N_m == pytest.approx(1.1 * qc.suspension_stiffness_N_m)
    assert p.suspension_damping_N_s_m == pytest.approx(0.8 * qc.suspension_damping_N_s_m)
    assert (p.tyre_stiffness_N_m, p.body_mass_kg) == (qc.tyre_stiffness_N_m, qc.body_mass_kg)
    ta = mm.perturbed_vehicle(scenarios.vehicle_preset("vbi2d-two-axle"), 0.1)
    assert ta.rear_suspension_stiffness_N_m == pytest.approx(6.6e6)
    assert ta.front_tyre_stiffness_N_m == 1.75e6


@pytest.mark.parametrize("wavelength", [1.0, 2.4, 5.0, 15.4])
def test_iri_of_a_sinusoid_matches_its_closed_form(wavelength):
    # ASTM E1926's algorithm on 2 km of y = 1 mm sin(2 pi x / lambda) at 1 cm against the golden
    # car's steady state (iri_of_sinusoid); measured within 0.25 %
    x = np.arange(0.0, 2000.0, 0.01)
    got = iri_mod.iri(x, 1e-3 * np.sin(2 * np.pi * x / wavelength))
    want = iri_mod.iri_of_sinusoid(1e-3, wavelength)
    assert got == pytest.approx(want, rel=0.01)
    # the closed form itself: the golden car's response peaks near 2.4 m and 15.4 m (ASTM E1926)
    if wavelength == 2.4:
        grid = np.linspace(1.5, 4.0, 51)
        peak = grid[np.argmax([iri_mod.iri_of_sinusoid(1e-3, w) / (2 * math.pi * 1e-3 / w) for w in grid])]
        assert 2.0 < peak < 3.0


def test_iri_checks_its_input():
    x = np.arange(0.0, 30.0, 0.01)
    with pytest.raises(ValueError, match="11"):
        iri_mod.iri(x[:500], np.zeros(500))
    with pytest.raises(ValueError, match="0.25"):
        iri_mod.iri(np.arange(0.0, 30.0, 0.5), np.zeros(60))
    assert iri_mod.iri(x, 0.01 * x) == pytest.approx(0.0, abs=1e-9)   # a constant slope: no stroke


def test_erd_round_trip_and_ltpp_layout(tmp_path):
    x = np.arange(0.0, 25.0, 0.01)
    y = 1e-3 * np.sin(x)
    path = tmp_path / "p.erd"
    path.write_text(erd_text(x, y))
    xb, yb = read_erd(path)
    assert np.allclose(xb, x - x[0], atol=1e-9) and np.allclose(yb, y, atol=1e-9)
    ltpp = tmp_path / "ltpp.erd"
    ltpp.write_text("ERDFILEV2.00\n      2,      3,     -1,      1,      5,       0.0250,     -1,\n"
                    "TITLE   LTPP\nUNITSNAMmm      mm\nXUNITS  m\n\nEND\n 1.0 2.0\n 3.0 4.0\n 5.0 6.0\n")
    xl, yl = read_erd(ltpp)
    assert np.allclose(xl, [0.0, 0.025, 0.05]) and np.allclose(yl, [1e-3, 3e-3, 5e-3])
    bad = tmp_path / "bad.erd"
    bad.write_text("ERDFILEV2.00\n 1, 5, -1, 1, 5, 0.01, -1,\nEND\n1\n2\n")
    with pytest.raises(ValueError, match="records"):
        read_erd(bad)
