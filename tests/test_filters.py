"""estimator.filters (numpy, and its compiled zero-phase filtering) against scipy.signal, and robust.py's numpy replacements of
scipy.linalg.expm, scipy.signal.bilinear and scipy.optimize's Nelder-Mead."""

import math
import subprocess
import sys

import numpy as np
import pytest

signal = pytest.importorskip("scipy.signal")

from estimator import filters  # noqa: E402
from estimator import robust  # noqa: E402

TOL = 1e-9


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - b)) / np.max(np.abs(b)))


@pytest.fixture(params=["numpy", "numba"])
def method(request):
    """Both backends of sosfiltfilt. A narrow band's sections amplify rounding (scipy with its
    sections in reverse order differs from scipy by 4e-12 on (0.0008, 0.98), order 4; numba
    1.4e-11, numpy 2e-11), so both are held to TOL."""
    return request.param


@pytest.mark.parametrize("order", [1, 2, 3, 4, 5, 6, 8])
@pytest.mark.parametrize("band", [(0.002, 0.04), (0.002, 0.99), (0.1, 0.3), (0.3, 0.31), (0.0008, 0.98)])
def test_butter_bandpass_sos_equals_scipy(order, band):
    ref = signal.butter(order, list(band), btype="bandpass", output="sos")
    got = filters.butter_bandpass_sos(order, *band)
    assert got.shape == ref.shape
    np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-300)


@pytest.mark.parametrize("order", [1, 2, 4, 6])
@pytest.mark.parametrize("band", [(0.002, 0.04), (0.1, 0.3), (0.0008, 0.98)])
@pytest.mark.parametrize("padtype", ["odd", "even", "constant", None])
def test_sosfiltfilt_random_data(order, band, padtype, method):
    rng = np.random.default_rng(order)
    x = rng.standard_normal(3001) + 0.3
    sos = signal.butter(order, list(band), btype="bandpass", output="sos")
    for padlen in (None, 900):
        ref = signal.sosfiltfilt(sos, x, padtype=padtype, padlen=padlen)
        assert rel(filters.sosfiltfilt(sos, x, padtype=padtype, padlen=padlen, method=method), ref) <= TOL


def test_sosfiltfilt_axis_and_errors(method):
    rng = np.random.default_rng(3)
    x = rng.standard_normal((3, 500))
    sos = signal.butter(4, [0.05, 0.3], btype="bandpass", output="sos")
    assert rel(filters.sosfiltfilt(sos, x, method=method), signal.sosfiltfilt(sos, x)) <= TOL
    assert rel(filters.sosfiltfilt(sos, x.T, axis=0, method=method), signal.sosfiltfilt(sos, x.T, axis=0)) <= TOL
    cube = rng.standard_normal((2, 3, 400))                 # several leading dimensions, a view
    assert rel(filters.sosfiltfilt(sos, cube[:, ::-1], method=method), signal.sosfiltfilt(sos, cube[:, ::-1])) <= TOL
    with pytest.raises(ValueError, match="padlen"):
        filters.sosfiltfilt(sos, x[0], padlen=500, method=method)
    with pytest.raises(ValueError, match="method must be one of 'numpy', 'numba'; got 'cython'"):
        filters.sosfiltfilt(sos, x, method="cython")
    with pytest.raises(ValueError, match=r"n_sections >= 1; got \(0, 6\)"):
        filters.sosfiltfilt(np.zeros((0, 6)), x, method=method)
    # a negative padlen pads nothing, as in scipy
    assert rel(filters.sosfiltfilt(sos, x, padlen=-1, method=method), signal.sosfiltfilt(sos, x, padlen=0)) <= TOL


@pytest.mark.parametrize("band_m", [(0.5, 10.0), (0.5, 25.0)])
def test_the_band_limit_filters(band_m, method):
    """The bands used (dx = 0.01 m, order 4) on a roughness-like (red) record."""
    dx = 0.01
    rng = np.random.default_rng(7)
    y = np.cumsum(rng.standard_normal(10001)) * 1e-4
    nyq = 0.5 / dx
    lo, hi = 1.0 / band_m[1] / nyq, min(1.0 / band_m[0] / nyq, 0.99)
    sos = filters.butter_bandpass_sos(4, lo, hi)
    np.testing.assert_allclose(sos, signal.butter(4, [lo, hi], btype="bandpass", output="sos"),
                               rtol=1e-13, atol=1e-300)    # as test_butter_bandpass_sos_equals_scipy
    padlen = min(y.size - 1, int(3 * band_m[1] / dx))
    ref = signal.sosfiltfilt(sos, y, padtype="odd", padlen=padlen)
    assert rel(filters.sosfiltfilt(sos, y, padtype="odd", padlen=padlen, method=method), ref) <= TOL
    from estimator import band_limit                   # the same through band_limit, as rows
    x = np.arange(y.size) * dx
    rows = np.vstack([y, -2 * y])
    got = band_limit(x, rows, band_m, method=method)
    line = np.polyval(np.polyfit(x, y, 1), x)
    ref = signal.sosfiltfilt(sos, y - line, padtype="odd", padlen=padlen)
    assert rel(got[0], ref) <= TOL and rel(got[1], -2 * ref) <= TOL


LFILTERS = [
    ([1, 0.5, 0.2], [1, -1.2, 0.5]),           # complex poles
    ([1, 0.5, 0.2], [1, -1.9, 0.9025]),        # repeated real pole
    ([1, 2, 1], [1, -1.8, 0.8100001]),         # nearly repeated (complex)
    ([1, 2, 1], [1, -1.8, 0.80999]),           # nearly repeated (real)
    ([1, 2, 1], [1, 0.1, 0.001]),              # fast poles (truncated response)
    ([1, -1, 0.5], [1, 1.5, 0.9]),             # negative real part
    ([0.3, 0.1], [1, -0.99]),                  # first order
    ([0.3, 0.1], [1, 0.3]),
    ([0.3, 0.1], [1, -0.2]),
    ([2.0], [1.0]),                            # FIR
    ([1, 1, 1], [2, 0, 0]),
    ([0.0, 1.0], [1, -0.5, 0.1]),
]


@pytest.mark.parametrize("b, a", LFILTERS)
def test_lfilter_random_data(b, a):
    x = np.random.default_rng(1).standard_normal(5000)
    assert rel(filters.lfilter(b, a, x), signal.lfilter(b, a, x)) <= TOL


@pytest.mark.parametrize("f_hz, xi, fs", [(2.0, 0.002, 1000.0), (4.0, 0.02, 500.0), (0.8, 0.2, 2000.0),
                                          (9.0, 0.05, 100.0)])
def test_lfilter_modal_oscillators(f_hz, xi, fs):
    """robust._foh_oscillator's filters (modes 1-3, Rayleigh damping) on a force-like record."""
    rng = np.random.default_rng(2)
    x = 1e4 * (1 + 0.1 * rng.standard_normal(10001))
    for i in (1, 2, 3):
        w = i * i * 2 * math.pi * f_hz
        z = xi * (4.0 / (i * i) + i * i) / 5.0
        b, a = robust._foh_oscillator(w, z, 1.0 / fs)
        assert rel(filters.lfilter(b, a, x), signal.lfilter(b, a, x)) <= TOL


@pytest.mark.parametrize("b, a", LFILTERS)
def test_lfilter_rows_axis_and_uncached(b, a):
    """Leading dimensions (the block carries of every row at once), another axis, cache=False."""
    x = np.random.default_rng(5).standard_normal((3, 4000)) * [[1.0], [1e3], [1e-3]]
    ref = signal.lfilter(b, a, x)
    assert rel(filters.lfilter(b, a, x), ref) <= TOL
    assert rel(filters.lfilter(b, a, x.T, axis=0), ref.T) <= TOL
    np.testing.assert_array_equal(filters.lfilter(b, a, x, cache=False), filters.lfilter(b, a, x))


def test_sosfiltfilt_results_do_not_share_the_work_arrays(method):
    """sosfiltfilt reuses per-thread work arrays: its results must not alias them, and threads
    must not share them."""
    import threading

    sos = signal.butter(4, [0.002, 0.04], btype="bandpass", output="sos")
    rng = np.random.default_rng(6)
    xs = [rng.standard_normal(3001) for _ in range(8)]
    refs = [signal.sosfiltfilt(sos, x, padlen=900) for x in xs]
    first = filters.sosfiltfilt(sos, xs[0], padlen=900, method=method)
    kept = first.copy()
    second = filters.sosfiltfilt(sos, xs[1], padlen=900, method=method)
    assert not np.shares_memory(first, second)
    np.testing.assert_array_equal(first, kept)
    got = [None] * len(xs)

    def work(i):
        for _ in range(5):
            got[i] = filters.sosfiltfilt(sos, xs[i], padlen=900, method=method)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(xs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for g, r in zip(got, refs):
        assert rel(g, r) <= TOL


def test_foh_closed_form_equals_the_matrix_exponential():
    """_foh_oscillator's closed form (underdamped, w dt <= 2) against the 4 x 4 exponential
    (equal to scipy.linalg.expm, test_expm_equals_scipy) and, more loosely, against
    scipy.signal.cont2discrete (whose transfer-function conversions keep 7 to 9 digits)."""
    for wdt in np.geomspace(3e-4, 2.0, 25):
        for z in (0.0, 0.001, 0.02, 0.2, 0.5, 0.9):
            for dt in (1e-4, 1e-3, 1e-2):
                w = wdt / dt
                bc, ac = robust._foh_closed(w, z, dt)
                be, ae = robust._foh_expm(w, z, dt)
                assert rel(bc, be) <= 1e-14 and rel(ac, ae) <= 1e-15
                num, den, _ = signal.cont2discrete(([1.0], [1.0, 2 * z * w, w * w]), dt, method="foh")
                assert rel(bc, np.ravel(num)[-3:]) <= 1e-6 and rel(ac, den) <= 1e-12
    # the dispatch: closed form inside its range, the exponential outside
    w = 2 * math.pi * 9.0
    assert np.array_equal(robust._foh_oscillator(w, 0.05, 1e-3)[0], robust._foh_closed(w, 0.05, 1e-3)[0])
    for z, dt in ((0.95, 1e-3), (2.0, 1e-3), (0.05, 0.05)):
        assert np.array_equal(robust._foh_oscillator(w, z, dt)[0], robust._foh_expm(w, z, dt)[0])


@pytest.mark.parametrize("m, k, c, dt", [(1000.0, 4e5, 1e4, 1e-3), (1100.0, 1e6, 2e3, 1e-4),
                                         (500.0, 1e5, 3e4, 1e-2), (1000.0, 4e5, 1e4, 0.01 / 15)])
def test_whitener(m, k, c, dt):
    # The bilinear transform of a second-order system is a few sums of products of positive
    # terms (2 fs m, c, k / (2 fs)) per coefficient: rounding alone separates two
    # implementations, a few ulps of the largest coefficient (scipy 1.13 differs from the
    # port by 1 ulp, 1.17 by none), so 1e-13 relative to it.
    b1, a1 = signal.bilinear([c, k, 0.0], [m, c, k], 1.0 / dt)
    b2, a2 = robust._bilinear2([c, k, 0.0], [m, c, k], 1.0 / dt)
    for got, want in ((b2, b1), (a2, a1)):
        assert got.shape == want.shape
        assert np.max(np.abs(got - want)) <= 1e-13 * np.max(np.abs(want))
    x = np.cumsum(np.random.default_rng(4).standard_normal(10001))
    assert rel(filters.lfilter(b2, a2, x), signal.lfilter(b1, a1, x)) <= TOL


@pytest.mark.parametrize("m, k, c, dt", [(1000.0, 4e5, 1e4, 1e-3), (1100.0, 5e4, 5e3, 1e-3),
                                         (500.0, 1e5, 3e4, 1e-2), (1000.0, 4e5, 1e4, 0.01 / 15)])
def test_whitener_closed_form(m, k, c, dt):
    # the whitener's closed-form bilinear transform against scipy's (and the port's) polynomial
    # arithmetic, to rounding of the largest coefficient
    b1, a1 = signal.bilinear([c, k, 0.0], [m, c, k], 1.0 / dt)
    b2, a2 = robust._bilinear_vehicle(m, k, c, 1.0 / dt)
    for got, want in ((b2, b1), (a2, a1)):
        assert got.shape == want.shape
        assert np.max(np.abs(got - want)) <= 1e-13 * np.max(np.abs(want))


def test_expm_equals_scipy():
    linalg = pytest.importorskip("scipy.linalg")
    rng = np.random.default_rng(0)
    for _ in range(200):
        w = 2 * math.pi * rng.uniform(0.3, 60) * rng.choice([1, 4, 9])
        z = rng.uniform(0.001, 0.5)
        dt = 1 / rng.choice([100, 500, 1000, 2000, 5000])
        em = np.zeros((4, 4))
        em[0, 1], em[1, 0], em[1, 1], em[1, 2], em[2, 3] = dt, -w * w * dt, -2 * z * w * dt, dt, 1.0
        ref = linalg.expm(em)
        assert rel(robust._expm(em), ref) <= 1e-13
    a = rng.standard_normal((5, 5)) * 3
    assert rel(robust._expm(a), linalg.expm(a)) <= 1e-12


def test_nelder_mead_finds_the_minimum_as_scipy_does():
    # The numpy port against the analytic minimizers and against scipy's Nelder-Mead, once both
    # converged (xatol 1e-4: the simplex's vertices within 1e-4 of its best one, so two
    # converged searches of one minimum agree to a few xatol; not bit for bit: a library release
    # may reorder the same arithmetic). Within a budget too small to converge, only the budget
    # and the descent are checked: truncated iterates say nothing about the method.
    optimize = pytest.importorskip("scipy.optimize")

    def rosen(p):
        return float((1 - p[0]) ** 2 + 20 * (p[1] - p[0] ** 2) ** 2)

    def bowl(p):
        return float((p[0] - 0.7) ** 2 + 3.0 * (p[1] + 0.2) ** 2 + 0.5 * (p[0] - 0.7) * (p[1] + 0.2))

    sim = [[0.1, -0.4], [0.13, -0.4], [0.1, -0.3]]
    for func, minimizer in ((rosen, (1.0, 1.0)), (bowl, (0.7, -0.2))):
        calls = []

        def counted(p, func=func):
            calls.append(1)
            return func(p)

        got = robust._nelder_mead(counted, sim, xatol=1e-4, fatol=0.0, maxfev=2000)
        ref = optimize.minimize(func, sim[0], method="Nelder-Mead",
                                options={"xatol": 1e-4, "fatol": 0.0, "maxfev": 2000,
                                         "initial_simplex": sim})
        assert len(calls) < 2000                      # converged, not stopped by the budget
        assert np.max(np.abs(got - minimizer)) < 1e-3, got
        assert np.max(np.abs(got - ref.x)) < 1e-3, (got, ref.x)
        for maxfev in (10, 60):
            calls.clear()
            early = robust._nelder_mead(counted, sim, xatol=1e-4, fatol=0.0, maxfev=maxfev)
            assert len(calls) <= maxfev
            assert func(early) <= min(func(np.asarray(v)) for v in sim)


def test_import_estimator_loads_no_scipy_signal():
    code = ("import sys, estimator, estimator.robust, estimator.filters; "
            "print(sorted(m for m in sys.modules if m.startswith('scipy')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=str(__import__("pathlib").Path(__file__).resolve().parents[1]))
    assert "scipy.signal" not in out.stdout and "scipy.optimize" not in out.stdout
