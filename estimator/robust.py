"""A multi-pass roughness estimator for real data: noise, unknown initial state, unequal passes.

The paper's estimator (``double_pass``) combines two passes as (lambda ans1 - ans2) / (lambda - 1):
exact on noise-free data with a mass-proportional bridge response, but it multiplies the sensor
noise by about sqrt(lambda^2 + 1) / (lambda - 1) (15 for lambda = 1.1), needs the initial state of
each pass, equal speeds and exactly two passes. This estimator keeps the physics and drops those
needs.

Model
-----
For pass j (mass m_j, acceleration a_j, wheel position x_j(t)) the vehicle's equation of motion
m_j a_j + c (u' - w') + k (u - w) = 0 gives the wheel's (contact point's) vertical displacement
from the acceleration alone, without the bridge:

    w_j = u_j + m_j y_j,   u_j = double integral of a_j,   c y_j' + k y_j = a_j.

An unknown initial state adds an offset and a trend to u_j (annihilated by the band-limiting
operator, which removes the least-squares line) and a transient decaying as exp(-k t / c) to y_j
(a nuisance column of the fit; the first ``settle_m`` metres are not fitted either).
On the bridge the wheel rides on the deflected deck, w_j = R(x_j) + u_b,j, and the deck deflection
is the response of the (linear) bridge to the contact force, which the accelerometer measures:
F_j = -m_j (g + a_j). In modal form (simply supported beam, mode shapes sin(i pi x / L), Rayleigh
damping fitted to xi in modes 1 and 2, oscillators discretized exactly for a piecewise-linear
input):

    u_b,j(t) = theta * c_j(t),   c_j(t) = sum_i phi_i(x_j(t)) [h_i * (phi_i(x_j) F_j)](t),
    h_i: q'' + 2 xi_i w_i q' + w_i^2 q = input,  w_i = i^2 w_1,  theta = 2 / (bridge mass).

Passes are aligned by position on a common grid (their own samples when the speeds are equal;
otherwise local 8-point Lagrange interpolation, ``estimator.interp``: its error in the band is
far below a cubic spline's), and passes with the same mass and positions are averaged first
(everything is linear in the acceleration, so this is exact and N passes cost two).

theta, f1 = w_1 / (2 pi) and xi are the bridge's unknowns. The pass deviations D_j = w_j - mean(w)
do not contain R, so they identify them: least squares in theta, a grid plus Nelder-Mead search
over f1 and xi, in the band-limited domain, weighted by the number of passes and whitened by the
vehicle's transfer function (white sensor noise is then white). The estimate is

    R = mean_j(w_j) - theta_s * mean_j(c_j),

band-limited to the wavelengths the user states. The plain average is what survives noise: the N
passes' noise is averaged, not amplified as by the paper's combination. The bridge term is small
(about 2-3 % of R in the band 0.5-10 m on the paper's case) but above the noise-free target, and
the part of it that differs between two passes at one speed and 10 % apart in mass is tiny (the
deck's response to the added weight): with noise of 0.3 % of the acceleration's RMS or more,
theta is not identifiable from such passes (its least-squares uncertainty is about as large as
theta at 1 %). Passes at different speeds identify it far better (the deck's vibration at f1 maps
to other wavelengths while R stays put): 3 % apart in speed give about ten times the signal.
So theta is shrunk toward zero by its uncertainty (positive-part James-Stein, theta_s =
max(0, 1 - kappa / z^2) theta with z = theta / std and a threshold kappa that accounts for the
search over f1 and xi, :data:`KAPPA`): a well-identified bridge is removed in full, an
unidentifiable one is left in instead of being fitted to the noise. Fits heavier than the
premise allows (a bridge lighter than ``min_bridge_mass_ratio`` vehicles) are rejected. A known
bridge (mass, f1, xi, e.g. from drawings and an ambient vibration test) can be given: the mass
is then a prior on theta.

The per-sample uncertainty ``std_band`` combines the noise of the mean (one pass's band-limited
noise variance from the residuals, within and between groups of passes, over N) and the bridge
term's: the linearized joint covariance of (theta, f1, xi) (a HAC sandwich) propagated to the
profile, plus, for the part shrunk away, its envelope scaled by the fitted value or the detection
threshold. It is about calibrated when noise dominates and conservative when the bridge term is
left in unidentified.

Everything here works on plain arrays; no engine is imported.
"""

from __future__ import annotations

import cmath
import dataclasses
import functools
import math
import statistics

import numpy as np

from .band import DEFAULT_BAND_M, band_limit, check_band
from .filters import lfilter
from .interp import LagrangeInterpolator
from .modes import BridgeModes
from .numerics import DEFAULT_ORDER, integrate

__all__ = ["RobustEstimator", "RobustEstimate", "residual_warning", "wheel_profile", "bridge_regressor",
           "BRIDGE_MODELS"]

GRAVITY = 9.81

#: Stencil of the local Lagrange interpolation that aligns unequal passes on the common grid
#: (``estimator.interp``): 8 points, relative error ~ 43 (omega h)^8 / 8!, ~1e-10 in the band.
REGRID_POINTS = 8

#: How the bridge's own deflection is handled: identified and shrunk by its uncertainty ("auto"),
#: identified and used as is ("full"), or ignored, i.e. the plain average of the passes ("off").
BRIDGE_MODELS = ("auto", "full", "off")

#: How the vehicle's parameters are handled: estimated from the passes with the stated values as
#: a prior ("fit"), or used as stated ("fixed"); see :class:`_VehicleModel`.
VEHICLE_MODELS = ("fit", "fixed")


# ------------------------------------------------------------------------------------ helpers
def _finite_positive(name, value):
    if not (isinstance(value, (int, float, np.integer, np.floating)) and math.isfinite(value)
            and value > 0):
        raise ValueError(f"{name} must be a finite number > 0; got {value!r}")
    return float(value)


def _per_pass(name, value, n, positive=True):
    """A scalar broadcast to n passes, or a sequence of n finite numbers."""
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1:
        arr = np.full(n, float(arr[0]))
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a number or one number per pass ({n}); got {value!r}")
    if not np.all(np.isfinite(arr)) or (positive and np.any(arr <= 0)):
        raise ValueError(f"{name} must be finite{' and > 0' if positive else ''}; got {value!r}")
    return arr


def wheel_profile(acc, sampling_rate_hz: float, mass_kg: float, stiffness_N_m: float,
                  damping_N_s_m: float, order: int = DEFAULT_ORDER) -> np.ndarray:
    """The wheel's vertical displacement w = u + m y from the body acceleration alone.

    u is the double integral of ``acc`` and y solves c y' + k y = acc, both from a zero state
    (the true initial state adds an offset and a trend to u and an exp(-k t / c) transient to y).
    """
    a = np.asarray(acc, dtype=float)
    dt = 1.0 / sampling_rate_hz
    u = integrate(integrate(a, dt, order=order), dt, order=order)
    y = integrate(a / damping_N_s_m, dt, 0.0, decay=stiffness_N_m / damping_N_s_m, order=order)
    return u + mass_kg * y


class _VehicleModel:
    """The passes' wheel profiles as functions of the vehicle's parameters (issue 16).

    With mu_j = m_j / c_v and kappa = k_v / c_v, the wheel profile of pass j is

        w_j = u_j + mu_j y~_j,   u_j = double integral of a_j,   y~_j' + kappa y~_j = a_j

    (:func:`wheel_profile` with y = y~ / c_v), so the passes tell the vehicle only through the
    ratios mu_j and kappa: m_v, k_v, c_v and the masses scaled together leave every profile
    unchanged. The parameters are therefore

        p = (log c_v, log k_v, log m for every pass mass but the lightest),

    relative to the stated values (p = 0), with the lightest mass holding the scale. Wrong
    ratios make the passes disagree in proportion to the profile itself (a 10 % error in c_v
    moves each pass's profile by up to 10 %, differently for different masses), which is what
    lets the fit (:meth:`RobustEstimator._fit`) find them from the passes' differences.

    A stated damper delay tau (the damper's road input c_v w'(t - tau) lagging the spring's
    k_v w(t): a simulator that takes the profile's rate as a backward difference over its step h
    has tau = h / 2) is undone to second order in tau: the profile obtained with the delay is
    w_est(t) = w(t - tau) filtered by (c s + k) / ((c + k tau) s + k), so w(t - tau) = w_est + e
    with (c + k tau) e' + k e = -k tau w_est'; the shift by tau is applied to the positions
    (:meth:`RobustEstimator._estimate`). The neglected term is k tau^2 s / (2 c) relative
    (2e-4 at 20 Hz for half a millisecond on the paper's vehicle).

    Parameters
    ----------
    accs, rates_hz, masses_kg : per pass: the acceleration [m/s^2], fs [Hz], the stated mass [kg]
    stiffness_N_m, damping_N_s_m : the stated k_v, c_v
    order : int
        Quadrature stencil (``estimator.integrate``).
    damper_delay_s : float
        The stated damper delay tau [s] (0: none).
    rel_std, mass_rel_std : float
        Prior standard deviations of log k_v and log c_v, and of each added mass as a fraction
        of it (the added mass m_j - m_lightest is weighed to that accuracy).
    """

    def __init__(self, accs, rates_hz, masses_kg, stiffness_N_m, damping_N_s_m, order=DEFAULT_ORDER,
                 damper_delay_s=0.0, rel_std=0.1, mass_rel_std=0.02):
        self.accs = [np.asarray(a, dtype=float) for a in accs]
        self.dts = [1.0 / float(f) for f in rates_hz]
        self.order, self.tau = int(order), float(damper_delay_s)
        self.k0, self.c0 = float(stiffness_N_m), float(damping_N_s_m)
        masses = np.asarray(masses_kg, dtype=float)
        self.levels = np.unique(masses)                      # distinct masses, lightest first
        self.level_of = np.searchsorted(self.levels, masses)
        self.vel = [integrate(a, dt, order=self.order) for a, dt in zip(self.accs, self.dts)]
        self.disp = [integrate(v, dt, order=self.order) for v, dt in zip(self.vel, self.dts)]
        self.names = (["log damping_N_s_m", "log stiffness_N_m"]
                      + [f"log mass {m:g} kg" for m in self.levels[1:]])
        added = self.levels[1:] - self.levels[0]
        self.prior_std = np.concatenate([[rel_std, rel_std], mass_rel_std * added / self.levels[1:]])
        self._parts = {}

    @property
    def n_params(self) -> int:
        return len(self.names)

    def physical(self, p):
        """(k_v [N/m], c_v [N s/m], mass per pass [kg]) at parameters ``p``."""
        p = np.asarray(p, dtype=float)
        levels = self.levels * np.exp(np.concatenate([[0.0], p[2:]]))
        return self.k0 * math.exp(p[1]), self.c0 * math.exp(p[0]), levels[self.level_of]

    def ratios(self, p):
        """(kappa = k_v / c_v [1/s], mu_j = m_j / c_v per pass [s]) at parameters ``p``."""
        k, c, masses = self.physical(p)
        return k / c, masses / c

    def parts(self, kappa: float):
        """Per pass, at its own samples, what the profile needs at ``kappa``: ``y`` (y~),
        ``z`` (d y~ / d kappa) and, with a damper delay, ``ev`` and ``ea``, its correction
        e = ev + mu ea (linear in mu). The last few kappas are kept (the fit revisits them)."""
        if kappa in self._parts:
            return self._parts[kappa]
        if len(self._parts) >= 4:
            self._parts.pop(next(iter(self._parts)))
        out = []
        for a, v, dt in zip(self.accs, self.vel, self.dts):
            yt = integrate(a, dt, 0.0, decay=kappa, order=self.order)
            part = {"y": yt, "z": integrate(-yt, dt, 0.0, decay=kappa, order=self.order)}
            if self.tau:
                g = kappa / (1.0 + kappa * self.tau)
                part["ev"] = integrate(-self.tau * g * v, dt, 0.0, decay=g, order=self.order)
                part["ea"] = integrate(-self.tau * g * (a - kappa * yt), dt, 0.0, decay=g,
                                       order=self.order)
            out.append(part)
        self._parts[kappa] = out
        return out

    def profiles(self, p, derivatives=False):
        """Per pass its wheel profile w_j at its own samples; with ``derivatives`` also
        dw_j/dp as an (n_params, samples) array (the damper delay's small correction is left
        out of the derivatives in kappa)."""
        kappa, mu = self.ratios(p)
        out, jac = [], []
        for j, part in enumerate(self.parts(float(kappa))):
            y = part["y"] + part.get("ea", 0.0)
            out.append(self.disp[j] + part.get("ev", 0.0) + mu[j] * y)
            if derivatives:
                jac.append(self.derivatives(j, mu[j] * y, mu[j] * kappa * part["z"]))
        return (out, jac) if derivatives else out

    def derivatives(self, j, d_mu, d_kappa):
        """dw_j/dp (n_params rows) from its derivatives in log mu_j and log kappa (any shape):
        log mu_j = log m_j - log c_v and log kappa = log k_v - log c_v."""
        d = np.zeros((self.n_params,) + np.shape(d_mu))
        d[0] = -d_mu - d_kappa
        d[1] = d_kappa
        if self.level_of[j] > 0:
            d[1 + self.level_of[j]] = d_mu
        return d


class _FixedProfiles:
    """:class:`_VehicleModel`'s interface for a linear vehicle used as stated: each entry (a pass's
    contact) has its contact profile w, computed once from the pass's channels
    (``estimator.contact_point``); no parameters to fit. ``kappa`` is the entries' tyre
    transient rate k_t / c_t (a large number without tyre damping: no transient)."""

    def __init__(self, profiles, masses_kg, stiffness_N_m, damping_N_s_m, kappa):
        self.disp = [np.asarray(w, dtype=float) for w in profiles]
        self.masses = np.asarray(masses_kg, dtype=float)
        self.k0, self.c0, self.kappa = float(stiffness_N_m), float(damping_N_s_m), float(kappa)
        self.names = []
        self.prior_std = np.zeros(0)
        self.zeros = [np.zeros_like(w) for w in self.disp]

    n_params = 0

    def physical(self, p):
        return self.k0, self.c0, self.masses

    def ratios(self, p):
        return self.kappa, np.zeros_like(self.masses)

    def parts(self, kappa: float):
        return [{"y": z, "z": z} for z in self.zeros]

    def derivatives(self, j, d_mu, d_kappa):
        return np.zeros((0,) + np.shape(d_mu))


#: Pade (13, 13) coefficients of exp (Higham 2005, as scipy.linalg.expm's highest degree).
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
           40840800.0, 960960.0, 16380.0, 182.0, 1.0)


def _expm(a):
    """Matrix exponential of a small dense matrix: scaling and squaring with the (13, 13) Pade
    approximant (Higham 2005), to rounding precision (scipy.linalg.expm without its import).

    The matrix is balanced first by a diagonal similarity in powers of two (exact), so a badly
    scaled one (w^2 dt next to dt) needs no more squarings than its eigenvalues call for."""
    a = np.array(a, dtype=float)
    n = a.shape[0]
    # the balancing loop on Python floats: the same sums as numpy's of these short rows and
    # columns, so the same factors and the same result (bitwise); numpy's per-call overhead made
    # the loop most of the cost of a 4 x 4
    rows = a.tolist()
    d = [1.0] * n
    for _ in range(8):
        changed = False
        for i in range(n):
            aii = abs(rows[i][i])
            c = sum(abs(row[i]) for row in rows) - aii
            r = sum(abs(v) for v in rows[i]) - aii
            if c == 0.0 or r == 0.0:
                continue
            f = 2.0 ** round(0.5 * math.log2(r / c))
            if f != 1.0:
                for row in rows:
                    row[i] *= f
                rows[i] = [v / f for v in rows[i]]
                d[i] *= f
                changed = True
        if not changed:
            break
    a = np.array(rows)
    d = np.array(d)
    norm = float(np.abs(a).sum(axis=0).max())
    s = max(0, int(math.ceil(math.log2(norm / 5.371920351148152)))) if norm > 0 else 0
    a = a / 2.0 ** s
    b = _PADE13
    ident = np.eye(a.shape[0])
    a2 = a @ a
    a4 = a2 @ a2
    a6 = a4 @ a2
    u = a @ (a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2) + b[7] * a6 + b[5] * a4 + b[3] * a2
             + b[1] * ident)
    v = a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4 + b[2] * a2 + b[0] * ident
    r = np.linalg.solve(v - u, v + u)
    for _ in range(s):
        r = r @ r
    return r * d[:, None] / d[None, :]


def _bilinear2(b, a, fs):
    """``scipy.signal.bilinear(b, a, fs)`` (the same polynomial arithmetic, so the same
    coefficients): the analog filter b(s) / a(s) mapped by s = 2 fs (z - 1) / (z + 1)."""
    b = np.trim_zeros(np.atleast_1d(np.asarray(b, dtype=float)), "f")
    a = np.trim_zeros(np.atleast_1d(np.asarray(a, dtype=float)), "f")
    fac = np.sqrt(fs * 2)
    zp1 = np.polynomial.Polynomial((+1, 1)) / fac
    zm1 = np.polynomial.Polynomial((-1, 1)) * fac
    n = max(len(a), len(b)) - 1
    num = sum(b_ * zp1 ** (n - q) * zm1 ** q for q, b_ in enumerate(b[::-1]))
    den = sum(a_ * zp1 ** (n - p) * zm1 ** p for p, a_ in enumerate(a[::-1]))
    num, den = num.coef[::-1].copy(), den.coef[::-1].copy()
    den = np.trim_zeros(den, "f")
    num, den = num / den[0], den / den[0]
    lead = 0                                  # scipy's normalize: drop ~zero leading terms
    while lead < num.size - 1 and abs(num[lead]) <= 1e-14:
        lead += 1
    return num[lead:], den


#: 1 / (j + 2)! for j = 0..25: the series of phi_2 (below) to rounding for |lambda| <= 2.
_PHI2_SERIES = tuple(1.0 / math.factorial(j + 2) for j in range(26))


def _foh_oscillator(w: float, z: float, dt: float):
    """First-order-hold discretization of 1 / (s^2 + 2 z w s + w^2), as (b, a) of a filter.

    The same result as ``scipy.signal.cont2discrete(..., method="foh")``, without its
    transfer-function conversions (milliseconds per call, which dominated the estimator's (f1, xi)
    search). Underdamped oscillators (z <= 0.9) with |lambda| = w dt <= 2 (every mode below fs / pi)
    use the closed form :func:`_foh_closed` (a few microseconds); others the 4 x 4 matrix
    exponential of the augmented state matrix (:func:`_foh_expm`). Both agree to about 1e-15 of
    the coefficients' size (tests/test_filters.py).
    """
    if 0.0 <= z <= 0.9 and w * dt <= 2.0:
        return _foh_closed(w, z, dt)
    return _foh_expm(w, z, dt)


def _foh_expm(w: float, z: float, dt: float):
    """:func:`_foh_oscillator` by one 4 x 4 matrix exponential (any damping and time step)."""
    em = np.zeros((4, 4))
    em[0, 1] = dt
    em[1, 0] = -w * w * dt
    em[1, 1] = -2.0 * z * w * dt
    em[1, 2] = dt                       # input column B = (0, 1)
    em[2, 3] = 1.0                      # the hold's ramp
    ms = _expm(em)
    ad = ms[:2, :2]
    m12, m13 = ms[:2, 2], ms[:2, 3]
    bd = m12 - m13 + ad @ m13
    dd = m13[0]                         # C = (1, 0), D = 0
    tr, det = ad[0, 0] + ad[1, 1], ad[0, 0] * ad[1, 1] - ad[0, 1] * ad[1, 0]
    den = np.array([1.0, -tr, det])
    # C adj(zI - A) B = z b1 + (-a22 b1 + a12 b2), with C = (1, 0)
    num = dd * den + np.array([0.0, bd[0], -ad[1, 1] * bd[0] + ad[0, 1] * bd[1]])
    return num, den


def _foh_closed(w: float, z: float, dt: float):
    """:func:`_foh_oscillator` in closed form, for 0 <= z < 1 and w dt <= 2.

    With F = A dt (A = [[0, 1], [-w^2, -2 z w]]), the augmented exponential holds
    Ad = exp(F), Gamma1 = phi_1(F) B dt and Gamma2 = phi_2(F) B dt (B = (0, 1)), where
    phi_1(x) = (e^x - 1) / x and phi_2(x) = (e^x - 1 - x) / x^2. F has the eigenvalues
    lambda = alpha +/- i beta (alpha = -z w dt, beta = w dt sqrt(1 - z^2)), so any such function
    is f(F) = Re f(lambda) I + Im f(lambda) / beta (F - alpha I) (Sylvester's formula for a
    conjugate pair). phi_2 is its power series (26 terms: the tail is below 1e-20 for
    |lambda| <= 2; no cancellation, unlike the quotient at small lambda), phi_1 = 1 + lambda phi_2;
    det Ad = exp(2 alpha) (= exp(trace F)).
    """
    alpha = -z * w * dt
    beta = w * dt * math.sqrt(1.0 - z * z)
    lam = complex(alpha, beta)
    phi2 = 0.0
    for c in reversed(_PHI2_SERIES):
        phi2 = phi2 * lam + c
    phi1 = 1.0 + lam * phi2
    e = cmath.exp(lam)
    er, ei = e.real, e.imag / beta
    # Ad = exp(F), with F - alpha I = [[-alpha, dt], [-w^2 dt, alpha]]
    a00, a01, a10, a11 = er - ei * alpha, ei * dt, -ei * w * w * dt, er + ei * alpha
    # Gamma = f(F) B dt = dt (Im f / beta dt, Re f + Im f / beta alpha), f = phi_1, phi_2
    g10, g11 = dt * (phi1.imag / beta) * dt, dt * (phi1.real + phi1.imag / beta * alpha)
    g20, g21 = dt * (phi2.imag / beta) * dt, dt * (phi2.real + phi2.imag / beta * alpha)
    # Bd = Gamma1 - Gamma2 + Ad Gamma2, C = (1, 0), D = C Gamma2; then as _foh_expm
    bd0 = g10 - g20 + (a00 * g20 + a01 * g21)
    bd1 = g11 - g21 + (a10 * g20 + a11 * g21)
    tr, det = 2.0 * er, math.exp(2.0 * alpha)
    den = np.array([1.0, -tr, det])
    num = np.array([g20, g20 * -tr + bd0, g20 * det + (-a11 * bd0 + a01 * bd1)])
    return num, den


@dataclasses.dataclass(frozen=True)
class _ModalFilters:
    """Exact (first-order-hold) discretizations of the modal oscillators of one (f1, xi)."""
    coefs: tuple

    @staticmethod
    @functools.lru_cache(maxsize=4096)
    def build(f1_hz, xi, ratios, dt, damping="rayleigh"):
        """The filters of modes with w_i = ratios[i] w_1 (an int ``ratios`` n: the simply
        supported span's i^2) and Rayleigh damping fitted to xi in modes 1 and 2
        (docs/design.md; "constant": xi in all)."""
        if isinstance(ratios, (int, np.integer)):
            ratios = tuple(float(i * i) for i in range(1, int(ratios) + 1))
        w1 = 2 * math.pi * f1_hz
        r2 = ratios[1] if len(ratios) > 1 else 1.0
        coefs = []
        for r in ratios:
            z = xi * (r2 / r + r) / (1.0 + r2) if damping == "rayleigh" else xi
            coefs.append(_foh_oscillator(r * w1, z, dt))
        return _ModalFilters(tuple(coefs))


def bridge_regressor(acc, mass_kg: float, x, sampling_rate_hz: float, span_m: float,
                     frequency_hz: float, damping_ratio: float, n_modes: int = 3,
                     damping: str = "rayleigh", _filters=None, _shapes=None, modes=None) -> np.ndarray:
    """c(t) with the deck deflection under the wheel u_b = theta c, theta = 2 / (bridge mass).

    The contact force F = -m (g + a) (measured through ``acc``) drives the modal oscillators of
    the bridge (by default a simply supported beam of span ``span_m``: mode shapes sin(i pi x /
    L), w_i = i^2 w_1; or ``modes``, an ``estimator.BridgeModes``), starting at rest; the wheel
    is on the deck for 0 <= x <= its length.
    """
    a = np.asarray(acc, dtype=float)
    x = np.asarray(x, dtype=float)
    dt = 1.0 / sampling_rate_hz
    modes = modes if modes is not None else BridgeModes.sine(span_m, n_modes)
    filt = _filters or _ModalFilters.build(frequency_hz, damping_ratio, modes.ratios, dt, damping)
    force = -mass_kg * (GRAVITY + a)
    shapes = _shapes if _shapes is not None else modes.shapes(x)
    out = np.zeros_like(a)
    # only the samples [s, e) where a mode shape is nonzero (the wheel on the deck) are filtered:
    # before s every input phi_i F is exactly 0, so the oscillators are still at rest at s (the
    # zero state, exactly); from e on the output is multiplied by phi_i = 0
    s, e = _deck_span(shapes)
    if e > s:
        seg, f = out[s:e], force[s:e]
        for phi, (b, den) in zip(shapes, filt.coefs):
            ph = phi[s:e]
            seg += ph * lfilter(b, den, ph * f)
    return out


def _mode_shapes(x, span_m, n_modes):
    """sin(i pi x / L) on the deck (0 <= x <= L), 0 elsewhere, for i = 1..n_modes."""
    return BridgeModes.sine(span_m, n_modes).shapes(x)


def _deck_span(shapes):
    """(s, e): the smallest index range [s, e) outside which every mode shape is exactly 0."""
    nz = np.flatnonzero(np.any(np.asarray(shapes) != 0.0, axis=0))
    return (int(nz[0]), int(nz[-1]) + 1) if nz.size else (0, 0)


class _DeckRegressors:
    """:func:`bridge_regressor` of several passes, for many (f1, xi): ``self(f1, xi)`` is the list
    of their regressors (each as long as its pass).

    Each entry is a pass's contact: the deck's deflection under it, driven by every load the
    vehicle puts on the deck in that pass (``loads``: per entry a list of (positions [m], force
    [N]) pairs; default the paper's single wheel, F = -m (g + a) at the entry's own positions).
    What does not depend on (f1, xi) is computed once: the modal inputs sum_l phi_i(x_l) F_l over
    each entry's on-deck range [s, e). Entries sampled at the same rate share the modal filters
    and are filtered together, one call per mode on their inputs stacked as rows; a shorter row
    is padded with zeros at its end, which changes none of its outputs (the filters are causal)
    -- those past its end are dropped.
    """

    def __init__(self, accs, masses_kg, xs, rates_hz, span_m, n_modes=3, damping="rayleigh",
                 modes=None, loads=None):
        self.modes = modes if modes is not None else BridgeModes.sine(span_m, n_modes)
        self.n_modes, self.damping = self.modes.n_modes, damping
        self.sizes = [int(np.asarray(x).size) for x in xs]
        self.spans, self.shapes = [], []
        if loads is None:
            loads = [[(x, -m * (GRAVITY + np.asarray(a, dtype=float)))]
                     for a, m, x in zip(accs, masses_kg, xs)]
        inputs = []
        for x, entry_loads in zip(xs, loads):
            shapes = self.modes.shapes(x)
            load_shapes = [(self.modes.shapes(xl), np.asarray(f, dtype=float)) for xl, f in entry_loads]
            s, e = _deck_span(list(shapes) + [phi for ls, _ in load_shapes for phi in ls])
            self.spans.append((s, e))
            self.shapes.append([phi[s:e] for phi in shapes])
            inputs.append([sum(ls[i][s:e] * f[s:e] for ls, f in load_shapes)
                           for i in range(self.n_modes)])
        self.batches = []                       # (dt, entry indices, inputs (modes, entries, n))
        for rate in dict.fromkeys(float(r) for r in rates_hz):
            members = [j for j, r in enumerate(rates_hz) if float(r) == rate]
            width = max(self.spans[j][1] - self.spans[j][0] for j in members)
            u = np.zeros((self.n_modes, len(members), width))
            for row, j in enumerate(members):
                for k in range(self.n_modes):
                    u[k, row, :inputs[j][k].size] = inputs[j][k]
            self.batches.append((1.0 / rate, members, u))

    def __call__(self, f1_hz, xi):
        out = [np.zeros(n) for n in self.sizes]
        for dt, members, u in self.batches:
            if u.shape[-1] == 0:
                continue
            filt = _ModalFilters.build(f1_hz, xi, self.modes.ratios, dt, self.damping)
            for k, (b, den) in enumerate(filt.coefs):
                # (entries, n): one call per mode; not cached, each (f1, xi) is met about once
                y = lfilter(b, den, u[k], cache=False)
                for row, j in enumerate(members):
                    s, e = self.spans[j]
                    out[j][s:e] += self.shapes[j][k] * y[row, :e - s]
        return out


def _truncated_normal_msd(mean, std, low, high, about):
    """E[(t - about)^2] for t normal(mean, std^2) truncated to [low, high] (a flat prior on
    [low, high] times a normal likelihood)."""
    if not (std > 0 and math.isfinite(std)):
        t = min(max(mean, low), high)
        return (t - about) ** 2
    nd = statistics.NormalDist()
    a, b = (low - mean) / std, (high - mean) / std
    mass = nd.cdf(b) - nd.cdf(a)
    if mass < 1e-12:                          # all of the likelihood outside: the nearer end
        t = low if mean < low else high
        return (t - about) ** 2
    pa, pb = nd.pdf(a), nd.pdf(b)
    m = mean + std * (pa - pb) / mass
    var = std ** 2 * (1.0 + (a * pa - b * pb) / mass - ((pa - pb) / mass) ** 2)
    return max(var, 0.0) + (m - about) ** 2


def _projector(mat):
    """v -> v minus its least-squares projection on the columns of ``mat`` (zero columns
    ignored)."""
    keep = np.linalg.norm(mat, axis=0) > 1e-12 * max(1.0, float(np.linalg.norm(mat)))
    Q = np.linalg.qr(mat[:, keep])[0] if keep.any() else np.zeros((mat.shape[0], 0))
    Q = np.asfortranarray(Q)            # column-major: both products below run faster
    return lambda v: v - Q @ (Q.T @ v)                                            # noqa: E731


def _bilinear_vehicle(mass_kg, stiffness, damping, fs):
    """:func:`_bilinear2` of (c s^2 + k s) / (m s^2 + c s + k) in closed form (the whitener is
    rebuilt at every step of the vehicle fit; the polynomial arithmetic cost 11 ms a call):
    s = K (z - 1) / (z + 1) with K = 2 fs gives the numerator c K^2 (z - 1)^2 + k K (z^2 - 1)
    and the denominator m K^2 (z - 1)^2 + c K (z^2 - 1) + k (z + 1)^2, in powers of 1 / z."""
    K = 2.0 * fs
    m, k, c = float(mass_kg), float(stiffness), float(damping)
    num = np.array([c * K * K + k * K, -2.0 * c * K * K, c * K * K - k * K])
    den = np.array([m * K * K + c * K + k, 2.0 * k - 2.0 * m * K * K, m * K * K - c * K + k])
    return num / den[0], den / den[0]


def _whitener(mass_kg, stiffness, damping, dt):
    """The vehicle's transfer w -> a, s^2 (c s + k) / (m s^2 + c s + k), as a proper filter plus
    a final difference: white acceleration noise becomes (nearly) white again."""
    b, a = _bilinear_vehicle(mass_kg, stiffness, damping, 1.0 / dt)

    def apply(v):
        out = lfilter(b, a, v)
        return np.gradient(out, dt)
    return apply


def _contact_psd(response, k, omega):
    """Contact k's noise spectrum from a ``CombinedContactResponse`` (for functools.partial)."""
    return response.noise_psd(omega)[:, k]


def _spectral_whitener(psd, dt):
    """The zero-phase filter 1 / sqrt(psd(omega)) on signals sampled at ``dt`` (FFT, zero-padded
    to twice their length): a noise of that spectrum becomes white. ``psd`` is evaluated once
    per signal length."""
    cache = {}

    def apply(v):
        v = np.asarray(v, dtype=float)
        n = v.shape[-1]
        if n not in cache:
            nfft = 1 << int(math.ceil(math.log2(2 * max(n, 2))))
            p = np.asarray(psd(2 * math.pi * np.fft.rfftfreq(nfft, dt)), dtype=float)
            p = np.maximum(p, 1e-30 * max(float(p.max()), 1e-300))
            cache[n] = (nfft, 1.0 / np.sqrt(p))
        nfft, gain = cache[n]
        return np.fft.irfft(np.fft.rfft(v, nfft) * gain, nfft)[..., :n]
    return apply


def _crosscov(a, b, max_lag):
    """sum_t a_t b_(t+tau) for tau = -max_lag..max_lag."""
    n = a.size
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    r = np.fft.irfft(np.conj(np.fft.rfft(a, nfft)) * np.fft.rfft(b, nfft), nfft)
    return np.concatenate([r[nfft - max_lag:], r[:max_lag + 1]])


def _autocov(v, max_lag):
    n = v.size
    nfft = 1 << int(math.ceil(math.log2(2 * n)))
    f = np.fft.rfft(v, nfft)
    r = np.fft.irfft(f * np.conj(f), nfft)[:max_lag + 1]
    return r


def _nelder_mead(func, initial_simplex, xatol, fatol, maxfev):
    """``scipy.optimize.minimize(func, x0, method="Nelder-Mead", options={"initial_simplex": ...,
    "xatol": ..., "fatol": ..., "maxfev": ...})``'s ``x``: the same algorithm (scipy 1.17's
    ``_minimize_neldermead`` without bounds, not adaptive) and the same arithmetic, so the same
    iterates; numpy only (importing scipy.optimize costs more than the search)."""
    rho, chi, psi, sigma = 1, 2, 0.5, 0.5
    sim = np.asarray(np.atleast_2d(initial_simplex), dtype=float).copy()
    n = sim.shape[1]
    if sim.shape[0] != n + 1:
        raise ValueError("initial_simplex must have shape (N + 1, N)")
    maxiter = math.inf
    ncalls = [0]

    class _MaxCalls(Exception):
        pass

    def f(x):
        if ncalls[0] >= maxfev:
            raise _MaxCalls
        ncalls[0] += 1
        return float(func(np.copy(x)))

    fsim = np.full((n + 1,), np.inf, dtype=float)
    try:
        for k in range(n + 1):
            fsim[k] = f(sim[k])
    except _MaxCalls:
        pass
    finally:
        ind = np.argsort(fsim)
        sim = np.take(sim, ind, 0)
        fsim = np.take(fsim, ind, 0)
    ind = np.argsort(fsim)
    fsim = np.take(fsim, ind, 0)
    sim = np.take(sim, ind, 0)
    iterations = 1
    while ncalls[0] < maxfev and iterations < maxiter:
        try:
            if (np.max(np.ravel(np.abs(sim[1:] - sim[0]))) <= xatol
                    and np.max(np.abs(fsim[0] - fsim[1:])) <= fatol):
                break
            xbar = np.add.reduce(sim[:-1], 0) / n
            xr = (1 + rho) * xbar - rho * sim[-1]
            fxr = f(xr)
            doshrink = 0
            if fxr < fsim[0]:
                xe = (1 + rho * chi) * xbar - rho * chi * sim[-1]
                fxe = f(xe)
                if fxe < fxr:
                    sim[-1], fsim[-1] = xe, fxe
                else:
                    sim[-1], fsim[-1] = xr, fxr
            elif fxr < fsim[-2]:
                sim[-1], fsim[-1] = xr, fxr
            else:
                if fxr < fsim[-1]:
                    xc = (1 + psi * rho) * xbar - psi * rho * sim[-1]
                    fxc = f(xc)
                    if fxc <= fxr:
                        sim[-1], fsim[-1] = xc, fxc
                    else:
                        doshrink = 1
                else:
                    xcc = (1 - psi) * xbar + psi * sim[-1]
                    fxcc = f(xcc)
                    if fxcc < fsim[-1]:
                        sim[-1], fsim[-1] = xcc, fxcc
                    else:
                        doshrink = 1
                if doshrink:
                    for j in range(1, n + 1):
                        sim[j] = sim[0] + sigma * (sim[j] - sim[0])
                        fsim[j] = f(sim[j])
            iterations += 1
        except _MaxCalls:
            pass
        ind = np.argsort(fsim)
        sim = np.take(sim, ind, 0)
        fsim = np.take(fsim, ind, 0)
    return sim[0]


def _fminbound(func, lower, upper, xatol, maxiter=500):
    """``scipy.optimize.minimize_scalar(func, method="bounded", bounds=(lower, upper),
    options={"xatol": ..., "maxiter": ...})``'s ``x``: the same algorithm (scipy 1.17's
    ``_minimize_scalar_bounded``, Brent's parabolic interpolation and golden section, disp 0)
    and the same arithmetic, so the same iterates; pure Python (importing scipy.optimize costs
    more than the search)."""
    lower, upper = float(lower), float(upper)
    if not (math.isfinite(lower) and math.isfinite(upper)):
        raise ValueError("Optimization bounds must be finite scalars.")
    if lower > upper:
        raise ValueError("The lower bound exceeds the upper bound.")

    def step_sign(v):                             # np.sign(v) + (v == 0)
        return 1.0 if v == 0 else (math.copysign(1.0, v) if v == v else v)

    def at_least(v, t):                           # np.maximum(v, t) (nan propagates)
        return v if (v != v or v >= t) else t

    sqrt_eps = math.sqrt(2.2e-16)
    golden_mean = 0.5 * (3.0 - math.sqrt(5.0))
    a, b = lower, upper
    fulc = a + golden_mean * (b - a)
    nfc, xf = fulc, fulc
    rat = e = 0.0
    x = xf
    fx = func(x)
    num = 1
    ffulc = fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = True
        if abs(e) > tol1:                         # try a parabolic fit
            golden = False
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            r = e
            e = rat
            if abs(p) < abs(0.5 * q * r) and p > q * (a - xf) and p < q * (b - xf):
                rat = (p + 0.0) / q
                x = xf + rat
                if (x - a) < tol2 or (b - x) < tol2:
                    rat = tol1 * step_sign(xm - xf)
            else:
                golden = True
        if golden:                                # a golden-section step
            e = (a - xf) if xf >= xm else (b - xf)
            rat = golden_mean * e
        x = xf + step_sign(rat) * at_least(abs(rat), tol1)
        fu = func(x)
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if fu <= fnfc or nfc == xf:
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif fu <= ffulc or fulc == xf or fulc == nfc:
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxiter:
            break
    return xf


# ------------------------------------------------------------------------------------ result
@dataclasses.dataclass
class RobustEstimate:
    """The result of :meth:`RobustEstimator.estimate`.

    Attributes
    ----------
    x : ndarray
        Common position grid [m] of the passes (the first pass's samples when speeds are equal).
    roughness : ndarray
        Estimated R(x) [m], full resolution, with the unobservable offset and trend removed
        (compare it with the truth through :func:`estimator.band_limit`, as the metrics do).
    roughness_band : ndarray
        ``band_limit(x, roughness, band_m)``: the estimate in the stated band.
    std_band : ndarray
        Per-sample standard uncertainty [m] of ``roughness_band``.
    lower_band, upper_band : ndarray
        ``roughness_band`` -/+ the ``confidence`` quantile times ``std_band``.
    band_m : tuple
        (shortest, longest) wavelength [m] of the band.
    confidence : float
    bridge : dict
        The bridge term: ``frequency_hz``, ``damping_ratio``, ``theta`` (fitted, 1/kg),
        ``theta_std``, ``z`` (theta / theta_std), ``shrinkage`` (the factor applied, 0 = bridge
        term not removed), ``theta_used``, ``mass_kg`` (2 / theta_used, or None), ``model``,
        and with ``bridge_mass_kg`` given ``prior`` ("applied", or "not applied: ..." and why).
    bridge_term_band : ndarray
        theta_used * band-limited mean regressor [m] (what was subtracted).
    noise_std_band : float
        Estimated standard deviation [m] of one pass's band-limited wheel-profile noise.
    wheel_profiles : ndarray
        (n_passes, n) per-pass wheel profiles on ``x`` (detrended, not band-limited); with a
        linear vehicle, one row per pass and contact (``vehicle["entries"]``: [pass, contact]).
    n_passes : int
    vehicle : dict
        The vehicle's parameters: ``fitted`` (whether the passes were used), and when fitted
        ``stiffness_N_m``, ``damping_N_s_m``, ``masses_kg`` (per pass), ``std`` (posterior
        standard deviations of ``names``: log c_v, log k_v, log of each mass but the lightest),
        ``z_data`` (how far the passes alone move each, in their standard deviations),
        ``prior_std``.
    timing : dict
        ``acc_delay_s``, ``damper_delay_s`` (as stated) and ``std_s`` (the timing's standard
        uncertainty in the band).
    std_parts : dict
        The parts of ``std_band`` [m] per sample (``noise``, ``bridge``, ``vehicle``,
        ``timing``); they add in variance.
    deviation_band : ndarray
        RMS over the passes of their band-limited deviations from the mean wheel profile [m]
        along ``x`` (before the bridge term is removed): where the deck is, the passes differ by
        its response to their different weights and speeds.
    diagnostics : dict
        ``residual``: the passes' band-limited residual about the fit on and off the deck
        (:func:`residual_warning`). With ``diagnose``: ``mirror``, the fraction of the deviations' variance the best bridge
        explains with theta >= 0 (``positive``) and with theta <= 0 (``negative``, a deck rising
        under the heavier pass: a negated record), over the search's frequency grid.
    """

    x: np.ndarray
    roughness: np.ndarray
    roughness_band: np.ndarray
    std_band: np.ndarray
    lower_band: np.ndarray
    upper_band: np.ndarray
    band_m: tuple
    confidence: float
    bridge: dict
    bridge_term_band: np.ndarray
    noise_std_band: float
    wheel_profiles: np.ndarray
    n_passes: int
    vehicle: dict = dataclasses.field(default_factory=dict)
    timing: dict = dataclasses.field(default_factory=dict)
    std_parts: dict = dataclasses.field(default_factory=dict)
    deviation_band: np.ndarray | None = None
    diagnostics: dict = dataclasses.field(default_factory=dict)


#: The residual on the deck counts as "far above the noise" at this many times its RMS off the
#: deck, once it is also this fraction of the profile's RMS (below that a noise-free record's
#: numerical residual, 1e-6 of the profile, would trip the ratio). Measured (paper's case,
#: seeds 1-2): no disturbance 1.1-1.4 times at 1 % noise; a second vehicle 0.5-2 times as
#: heavy in one pass only 1.7-12 times (0.4-2.6 % of the profile).
RESIDUAL_RATIO_WARN, RESIDUAL_PROFILE_WARN = 3.0, 0.003


def residual_warning(result) -> str | None:
    """The warning for passes that differ on the deck far more than the model and the noise
    allow (:data:`RESIDUAL_RATIO_WARN`), from ``result.diagnostics["residual"]``, or None. A
    disturbance that is the same in every pass (a vehicle at the same place each time) leaves
    no residual and is not seen."""
    r = result.diagnostics.get("residual") or {}
    ratio, share = r.get("on_to_off", float("nan")), r.get("on_deck_to_profile", float("nan"))
    if not (ratio > RESIDUAL_RATIO_WARN and share > RESIDUAL_PROFILE_WARN):
        return None
    return (f"the passes differ on the deck {ratio:.1f} times more than off it after the bridge "
            f"term ({100 * share:.2g} % of the profile's RMS): something on the deck differs "
            f"between passes that the model does not describe (another vehicle on the bridge, a "
            f"bridge that changed); the estimate there is biased by it")


# ------------------------------------------------------------------------------------ estimator
class RobustEstimator:
    """Roughness from N >= 2 passes of any masses and speeds, with unknown initial states.

    Parameters (scikit-learn style: set and validated in the constructor)
    ----------
    stiffness_N_m, damping_N_s_m : float
        Suspension k_v [N/m] and c_v [N s/m] (the same vehicle in every pass; the mass is given
        per pass to :meth:`estimate`).
    span_m : float
        Bridge span L [m]; positions are measured from the left support (the deck is 0 <= x <= L).
    band_m : (float, float)
        Wavelength band [m] of the estimate (default 0.5 m to 10 m).
    bridge_model : {"auto", "full", "off"}
        See :data:`BRIDGE_MODELS`.
    bridge_frequency_hz, bridge_damping_ratio : float, optional
        The bridge's f1 [Hz] and damping ratio, if known; otherwise identified from the passes.
    bridge_mass_kg : float, optional
        The bridge's mass [kg] if known: a prior on theta = 2 / mass with relative standard
        deviation ``bridge_mass_rel_std``, combined with the data (no shrinkage toward zero).
        With f1 searched, the prior is applied only once the data's own fit is significant (the
        search's threshold, :data:`KAPPA`): a bridge term imposed at a frequency found in the
        noise does more harm than none (``bridge["prior"]`` says which).
    min_bridge_mass_ratio : float
        The bridge is at least this many times heavier than the vehicle (the method's premise,
        paper section 2.1): fits with theta > 2 / (ratio * mean vehicle mass) are rejected.
        Default 5: VBI-2D's two-axle truck (12.3 t on its 120 t span, a ratio of 9.8) is a
        realistic test inside the premise (at 10 its theta was clipped 2 % low: band err2 33 %
        instead of 0.2 %).
    n_modes : int
        Bridge modes in the bridge term (default 3).
    frequency_range_hz : (float, float)
        Search range for f1 [Hz].
    settle_m : float
        Length [m] at the start of the record left out of the fit (the initial-state transient
        decays as exp(-k x / (c v)), 1/e in about 1 m on the paper's case).
    confidence : float
        Coverage of ``lower_band``/``upper_band`` (default 0.95).
    integration_order : int
        Stencil of the high-order quadrature (``estimator.integrate``).
    vehicle_model : {"fit", "fixed"}
        "fit" (default): the vehicle's k_v, c_v and the added masses are estimated from the
        passes (:class:`_VehicleModel`; only m / c_v and k_v / c_v are identifiable, the
        lightest pass's mass holds the scale), starting from and pulled toward the stated
        values with the prior below; "fixed": used as stated. Either way their uncertainty is
        in the band.
    vehicle_rel_std : float
        Prior standard deviation of the stated k_v and c_v, as a fraction (default 0.1).
    added_mass_rel_std : float
        Prior standard deviation of each stated added mass (a pass's mass minus the lightest
        pass's), as a fraction of it (default 0.02).
    vehicle_iterations : int
        Gauss-Newton steps of the vehicle fit at most (default 4).
    acc_delay_s : float
        How late the acceleration record is against the positions [s] (a sensor's anti-alias
        filter group delay, an acquisition delay): sample t is the motion at t - delay. Not
        identifiable from passes at one speed (a pure delay changes every pass's profile alike),
        so it is stated (default 0).
    damper_delay_s : float
        How late the damper's road input c_v w' is against the spring's k_v w [s]: a simulator
        that interpolates the profile linearly and takes its rate as a backward difference over
        its step h has h / 2 (:class:`_VehicleModel`). Default 0.
    timing_std_s : float, optional
        Standard uncertainty [s] of the timing after the stated delays, in the band as a shift
        of the profile by v timing_std_s; default half a sample, 0.5 / fs (see ``_timing_std``).
    diagnose : bool
        Also compute the tells of inputs gone wrong (``RobustEstimate.diagnostics``): the best
        fit of a bridge that rises under the heavier pass (a negated record) and where along the
        record the passes differ (a bridge placed wrongly). About 0.2 s more.
    modes : estimator.BridgeModes, optional
        The bridge's modal basis for the bridge term (mode shapes over the deck and frequency
        ratios, e.g. a continuous beam's or a damaged span's from an FE model, or identified);
        default the simply supported span's, sin(i pi x / L) with w_i = i^2 w_1 (``n_modes``).
        f1 is still searched (or stated); the ratios scale the other modes with it.
    """

    def __init__(self, stiffness_N_m: float, damping_N_s_m: float, span_m: float, *,
                 band_m=DEFAULT_BAND_M, bridge_model: str = "auto",
                 bridge_frequency_hz: float | None = None, bridge_damping_ratio: float | None = None,
                 bridge_mass_kg: float | None = None, bridge_mass_rel_std: float = 0.2,
                 min_bridge_mass_ratio: float = 5.0,
                 n_modes: int = 3, frequency_range_hz=(0.5, 20.0), settle_m: float = 3.0,
                 confidence: float = 0.95, integration_order: int = DEFAULT_ORDER,
                 vehicle_model: str = "fit", vehicle_rel_std: float = 0.1,
                 added_mass_rel_std: float = 0.02, vehicle_iterations: int = 4,
                 acc_delay_s: float = 0.0, damper_delay_s: float = 0.0,
                 timing_std_s: float | None = None, diagnose: bool = False, modes=None):
        self.stiffness_N_m = _finite_positive("stiffness_N_m", stiffness_N_m)
        self.damping_N_s_m = _finite_positive("damping_N_s_m", damping_N_s_m)
        self.span_m = _finite_positive("span_m", span_m)
        self.band_m = check_band(band_m)
        if bridge_model not in BRIDGE_MODELS:
            raise ValueError(f"bridge_model must be one of {BRIDGE_MODELS}; got {bridge_model!r}")
        self.bridge_model = bridge_model
        self.bridge_frequency_hz = (None if bridge_frequency_hz is None
                                    else _finite_positive("bridge_frequency_hz", bridge_frequency_hz))
        if bridge_damping_ratio is not None and not (
                isinstance(bridge_damping_ratio, (int, float)) and 0 < bridge_damping_ratio < 1):
            raise ValueError(f"bridge_damping_ratio must be in (0, 1); got {bridge_damping_ratio!r}")
        self.bridge_damping_ratio = None if bridge_damping_ratio is None else float(bridge_damping_ratio)
        self.bridge_mass_kg = (None if bridge_mass_kg is None
                               else _finite_positive("bridge_mass_kg", bridge_mass_kg))
        self.bridge_mass_rel_std = _finite_positive("bridge_mass_rel_std", bridge_mass_rel_std)
        self.min_bridge_mass_ratio = _finite_positive("min_bridge_mass_ratio", min_bridge_mass_ratio)
        if not (isinstance(n_modes, (int, np.integer)) and 1 <= n_modes <= 10):
            raise ValueError(f"n_modes must be an integer in [1, 10]; got {n_modes!r}")
        self.n_modes = int(n_modes)
        try:
            flo, fhi = (float(f) for f in frequency_range_hz)
        except (TypeError, ValueError):
            raise ValueError(f"frequency_range_hz must be a pair (low, high) [Hz]; got {frequency_range_hz!r}") from None
        if not (0 < flo < fhi and math.isfinite(fhi)):
            raise ValueError(f"frequency_range_hz must satisfy 0 < low < high; got {frequency_range_hz!r}")
        self.frequency_range_hz = (flo, fhi)
        if not (isinstance(settle_m, (int, float)) and math.isfinite(settle_m) and settle_m >= 0):
            raise ValueError(f"settle_m must be a finite number >= 0; got {settle_m!r}")
        self.settle_m = float(settle_m)
        if not (isinstance(confidence, (int, float)) and 0 < confidence < 1):
            raise ValueError(f"confidence must be in (0, 1); got {confidence!r}")
        self.confidence = float(confidence)
        if not (isinstance(integration_order, (int, np.integer)) and 2 <= integration_order <= 12):
            raise ValueError(f"integration_order must be an integer in [2, 12]; got {integration_order!r}")
        self.integration_order = int(integration_order)
        if vehicle_model not in VEHICLE_MODELS:
            raise ValueError(f"vehicle_model must be one of {VEHICLE_MODELS}; got {vehicle_model!r}")
        self.vehicle_model = vehicle_model
        self.vehicle_rel_std = _finite_positive("vehicle_rel_std", vehicle_rel_std)
        self.added_mass_rel_std = _finite_positive("added_mass_rel_std", added_mass_rel_std)
        if not (isinstance(vehicle_iterations, (int, np.integer)) and 1 <= vehicle_iterations <= 20):
            raise ValueError(f"vehicle_iterations must be an integer in [1, 20]; got {vehicle_iterations!r}")
        self.vehicle_iterations = int(vehicle_iterations)
        for name, value in (("acc_delay_s", acc_delay_s), ("damper_delay_s", damper_delay_s)):
            if not (isinstance(value, (int, float, np.integer, np.floating)) and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number [s]; got {value!r}")
        self.acc_delay_s, self.damper_delay_s = float(acc_delay_s), float(damper_delay_s)
        if not (-0.1 < self.damper_delay_s < 0.1):
            raise ValueError(f"damper_delay_s must be a fraction of a sample [s] (|tau| < 0.1 s); "
                             f"got {damper_delay_s!r}")
        self.diagnose = bool(diagnose)
        if modes is not None and not isinstance(modes, BridgeModes):
            raise ValueError(f"modes must be an estimator.BridgeModes (or None: the simply supported "
                             f"span's); got {type(modes).__name__}")
        if modes is not None and abs(modes.length_m - self.span_m) > 1e-6 * self.span_m:
            raise ValueError(f"modes cover a deck of {modes.length_m} m, not the span {self.span_m} m")
        self.modes = modes if modes is not None else BridgeModes.sine(self.span_m, self.n_modes)
        self.timing_std_s = (None if timing_std_s is None else
                             _finite_positive("timing_std_s", timing_std_s) if timing_std_s != 0 else 0.0)

    # ------------------------------------------------------------------ public
    def estimate(self, accelerations, masses_kg, speeds_m_s, sampling_rate_hz, *,
                 start_positions_m=0.0, positions_m=None, vehicle=None) -> RobustEstimate:
        """Estimate R(x) from N >= 2 passes.

        Parameters
        ----------
        accelerations : sequence of array_like
            One acceleration record [m/s^2] per pass (gravity removed), any lengths.
        masses_kg : sequence of float
            The vehicle's mass in each pass [kg]. The bridge is identified from the differences
            between passes, in mass or in speed; identical passes leave the bridge term in.
        speeds_m_s : float or sequence of float
            Constant speed of each pass [m/s] (ignored for a pass whose ``positions_m`` is given).
        sampling_rate_hz : float or sequence of float
            fs of each pass [Hz].
        start_positions_m : float or sequence of float
            Wheel position [m] at each pass's first sample (e.g. -approach length).
        positions_m : sequence of (array_like or None), optional
            Measured wheel positions [m] per sample (increasing), e.g. from an odometer: passes
            at varying speed are aligned by position.
        vehicle : linear vehicle, optional
            A vehicle with several DOFs or contacts (duck-typed like ``engines.VehicleSystem``:
            mass, damping, stiffness, coupling_matrix, contact_stiffness, contact_damping,
            contact_offsets_m, sensors, dof_names, dof_kinds): then each entry of
            ``accelerations`` is a dict channel name -> acceleration that measures every DOF
            (e.g. body and axles), ``masses_kg`` the vehicle's total mass per pass (the
            difference on its body), positions are the first contact's; every contact's profile
            (``estimator.contact_point``) is a pass of its own at its own positions (a two-axle
            vehicle's rear axle is a second pass for free), and the bridge term is driven by
            every contact's force. The vehicle is used as stated (its uncertainty is not in the
            band).
        """
        if vehicle is not None:
            return self._estimate_vehicle(accelerations, masses_kg, speeds_m_s, sampling_rate_hz,
                                          start_positions_m, positions_m, vehicle)
        accs = [self._check_acc(i, a) for i, a in enumerate(accelerations)]
        n = len(accs)
        if n < 2:
            raise ValueError(f"the estimator needs at least two passes; got {n}")
        masses = _per_pass("masses_kg", masses_kg, n)
        fs = _per_pass("sampling_rate_hz", sampling_rate_hz, n)
        if positions_m is None:
            positions_m = [None] * n
        if len(positions_m) != n:
            raise ValueError(f"positions_m must hold one entry per pass ({n}); got {len(positions_m)}")
        need_speed = any(p is None for p in positions_m)
        speeds = _per_pass("speeds_m_s", speeds_m_s, n) if need_speed else np.full(n, np.nan)
        starts = _per_pass("start_positions_m", start_positions_m, n, positive=False)
        xs = []
        for j, (a, p) in enumerate(zip(accs, positions_m)):
            if p is None:
                xs.append(starts[j] + speeds[j] * np.arange(a.size) / fs[j])
            else:
                xj = np.asarray(p, dtype=float)
                if xj.shape != a.shape or not np.all(np.isfinite(xj)) or np.any(np.diff(xj) <= 0):
                    raise ValueError(f"positions_m[{j}] must be finite, strictly increasing and as "
                                     f"long as its acceleration record ({a.size})")
                xs.append(xj)
        return self._estimate(accs, masses, fs, xs)

    def _estimate_vehicle(self, passes, masses_kg, speeds_m_s, sampling_rate_hz, start_positions_m,
                          positions_m, vehicle):
        """:meth:`estimate` with a linear vehicle (see its ``vehicle``)."""
        from .contact_point import channel_noise, combined_contact_response
        from .vehicle_model import LinearModel

        base = LinearModel.from_vehicle(vehicle)
        if not isinstance(passes, (list, tuple)) or not all(isinstance(p, dict) for p in passes):
            raise ValueError("with a vehicle, accelerations must be one dict (channel -> record) per pass")
        n = len(passes)
        if n < 1:
            raise ValueError("the estimator needs at least one pass")
        masses = _per_pass("masses_kg", masses_kg, n)
        fs = _per_pass("sampling_rate_hz", sampling_rate_hz, n)
        positions_m = [None] * n if positions_m is None else list(positions_m)
        if len(positions_m) != n:
            raise ValueError(f"positions_m must hold one entry per pass ({n}); got {len(positions_m)}")
        need_speed = any(q is None for q in positions_m)
        speeds = _per_pass("speeds_m_s", speeds_m_s, n) if need_speed else np.full(n, np.nan)
        starts = _per_pass("start_positions_m", start_positions_m, n, positive=False)
        total = float(base.gravity_vector @ base.M @ base.gravity_vector)
        entries, entry_mass, entry_fs, entry_x, loads, psds, responses = [], [], [], [], [], [], []
        checked = [{k: self._check_acc(j, v) for k, v in channels.items()}
                   for j, channels in enumerate(passes)]
        if any(set(c) != set(checked[0]) for c in checked):
            raise ValueError(f"every pass must hold the same channels; got "
                             f"{[sorted(c) for c in checked]}")
        models = [LinearModel.from_vehicle(base, added_mass_kg=float(masses[j]) - total)
                  for j in range(n)]
        # the same sensors in every pass: their noise from all passes' residuals together
        noise = channel_noise(list(zip(models, checked)), fs, self.integration_order)
        for j, chans in enumerate(checked):
            size = next(iter(chans.values())).size
            model = models[j]
            resp = combined_contact_response(model, chans, float(fs[j]), self.integration_order,
                                             noise_std=noise)
            responses.append(resp)
            w, f = resp.w, resp.f
            psds.extend(functools.partial(_contact_psd, resp, k) for k in range(model.n_contacts))
            if positions_m[j] is None:
                x0 = starts[j] + speeds[j] * np.arange(size) / fs[j]
            else:
                x0 = np.asarray(positions_m[j], dtype=float)
                if x0.shape != (size,) or not np.all(np.isfinite(x0)) or np.any(np.diff(x0) <= 0):
                    raise ValueError(f"positions_m[{j}] must be finite, strictly increasing and as "
                                     f"long as its records ({size})")
            W = model.static_loads(GRAVITY)
            pass_loads = [(x0 + off, f[:, k] - W[k]) for k, off in enumerate(model.offsets_m)]
            for k, off in enumerate(model.offsets_m):
                entries.append(w[:, k])
                entry_mass.append(float(masses[j]))
                entry_fs.append(float(fs[j]))
                entry_x.append(x0 + off)
                loads.append(pass_loads)
        if len(entries) < 2:
            raise ValueError("the estimator needs at least two passes (or contacts)")
        rates = base.kc / np.where(base.cc > 0, base.cc, 1.0)
        kappa = float(np.min(np.where(base.cc > 0, rates, 1e6)))
        # the whitener's sprung mass: the body on what holds it (its suspension's stiffness and
        # damping, or its own contact's): only the fit's weighting
        b = base.body_dof
        k_eq = float(base.K[b, b]) if base.K[b, b] > 0 else float(base.kc[0])
        c_eq = float(base.C[b, b]) if base.C[b, b] > 0 else float(max(base.cc[0], 1e-9 * k_eq))
        profiles = _FixedProfiles(entries, entry_mass, k_eq, c_eq, kappa)
        # the fit's weighting: each contact's own noise spectrum (the channels' noise through
        # the combination), not the sprung mass's
        profiles.noise_psd = psds
        result = self._estimate(entries, np.asarray(entry_mass), np.asarray(entry_fs),
                                entry_x, profiles=profiles, loads=loads)
        nc = base.n_contacts
        result.vehicle.update(
            model="linear", dof_names=list(base.dof_names), contacts=nc,
            contact_offsets_m=base.offsets_m.tolist(),
            entries=[[j, k] for j in range(n) for k in range(nc)],
            channel_noise_std=[dict(zip(r.channels, r.noise_std.tolist())) for r in responses],
            channel_noise_estimated=True)
        return result

    # ------------------------------------------------------------------ internals
    def _check_acc(self, j, acc):
        a = np.asarray(acc, dtype=float)
        if a.ndim != 1:
            raise ValueError(f"accelerations[{j}] must be one-dimensional; got shape {a.shape}")
        if a.size < 64:
            raise ValueError(f"accelerations[{j}] needs at least 64 samples; got {a.size}")
        if not np.all(np.isfinite(a)):
            bad = int(np.argmax(~np.isfinite(a)))
            raise ValueError(f"accelerations[{j}] must contain only finite samples; sample {bad} is {a[bad]}")
        return a

    def _grid(self, xs):
        lo = max(x[0] for x in xs)
        hi = min(x[-1] for x in xs)
        dx = min(float(np.median(np.diff(x))) for x in xs)
        if hi - lo < self.band_m[1]:
            raise ValueError(f"the passes overlap over {hi - lo:.3g} m only, less than the band's longest "
                             f"wavelength {self.band_m[1]} m")
        if lo > 0 or hi < self.span_m:
            raise ValueError(f"the passes' common stretch [{lo:.3g}, {hi:.3g}] m must cover the bridge "
                             f"[0, {self.span_m}] m")
        check_band(self.band_m, dx)
        for x in xs:                      # equal grids: use the first pass's samples as they are
            if x[0] == lo and x.size and abs((x[-1] - x[0]) / (x.size - 1) - dx) < 1e-12 * max(1.0, abs(dx)):
                m = int(math.floor((hi - lo) / dx + 1e-9)) + 1
                if all(xx.size >= m and np.allclose(xx[:m], x[:m], rtol=0, atol=1e-9 * dx) for xx in xs):
                    return x[:m].copy(), [slice(0, m)] * len(xs)
        m = int(math.floor((hi - lo) / dx + 1e-9)) + 1
        return lo + dx * np.arange(m), None

    @staticmethod
    def _regridders(grid, maps, xs):
        """Per pass, the map of a signal at its samples onto the common grid: its own samples
        (a slice) on equal grids, else a local Lagrange interpolator, built once per distinct
        set of positions (the search re-grids every regressor through it).

        The interpolant is the degree-7 polynomial through the 8 nearest samples. Its error
        is ~ 43 (omega h)^8 / 8! of a component: ~1e-10 in the band (wavelengths >= 0.5 m on
        ~1 cm samples), against ~7e-7 for the not-a-knot cubic spline used before; and ~1e-7
        for the rough profile's components down to ~0.2 m, whose error the beat of the pass's
        and the grid's spacings folds into the band (3e-5 for the spline; ``estimator.interp``).
        On noise-free passes 3 % apart in speed the spline's error was most of the pass-to-pass
        residual. The common grid lies within every pass's range (``_grid``); at the ends of
        a pass the stencil shifts inwards (never extrapolates)."""
        if maps is not None:
            return [lambda v, sl=sl: v[sl] for sl in maps]
        ops = []
        for j, x in enumerate(xs):
            same = next((ops[i] for i in range(j) if xs[i] is x
                         or (xs[i].size == x.size and np.array_equal(xs[i], x))), None)
            ops.append(same if same is not None else LagrangeInterpolator(x, grid, REGRID_POINTS))
        return ops

    @staticmethod
    def _groups(masses, fs, xs):
        """Passes with the same mass, rate and positions: their records are averaged first (the
        wheel profile and the bridge regressor are linear in the acceleration, so this is exact
        for the estimate and costs one pass per group)."""
        groups = []
        for j in range(len(xs)):
            for g in groups:
                i = g[0]
                if (masses[i] == masses[j] and fs[i] == fs[j] and xs[i].size == xs[j].size
                        and np.array_equal(xs[i], xs[j])):
                    g.append(j)
                    break
            else:
                groups.append([j])
        return groups

    def _estimate(self, accs, masses, fs, xs, profiles=None, loads=None):
        """The estimate (see the module docstring), in steps:

        1. the stated timing moves each sample to where the wheel was when the motion it records
           happened (:meth:`_delayed`);
        2. the passes' wheel profiles on a common grid, averaged within groups of equal passes;
        3. the vehicle's parameters and the bridge from the passes' deviations
           (:meth:`_fit`), linearized about the stated vehicle and iterated;
        4. the profile, mean wheel profile minus the bridge term, band-limited;
        5. its uncertainty: sensor noise, bridge term, vehicle parameters, timing
           (:meth:`_uncertainty`).
        """
        n = len(accs)
        xs = self._delayed(xs, fs)
        grid, maps = self._grid(xs)
        to_grid = self._regridders(grid, maps, xs)
        dx = grid[1] - grid[0]
        band = self.band_m
        # the fitted samples: those at least settle_m from the start (the grid increases, so
        # they are a slice: views instead of copies in the search's hot path)
        valid = slice(int(np.searchsorted(grid, grid[0] + self.settle_m)), None)
        B = lambda v: band_limit(grid, v, band)                                   # noqa: E731
        groups = self._groups(masses, fs, xs)
        ng = len(groups)
        cnt = np.array([len(g) for g in groups], dtype=float)
        rep = [g[0] for g in groups]                        # a representative pass per group
        g_acc = [np.mean([accs[j] for j in g], axis=0) for g in groups]
        g_mass = masses[rep]
        g_fs = fs[rep]
        g_x = [xs[j] for j in rep]
        g_to_grid = [to_grid[j] for j in rep]
        sw = np.sqrt(cnt)                                   # row weights of the group means
        # the local speed of each group on the grid (for the whitening filter's time step)
        g_speed = np.array([float(np.median(np.diff(x))) * f for x, f in zip(g_x, g_fs)])
        # the bridge is identifiable when the passes differ (in mass or in speed)
        # (or known: mass, f1 and damping given)
        known = (self.bridge_mass_kg is not None and self.bridge_frequency_hz is not None
                 and self.bridge_damping_ratio is not None)
        differ = ng >= 2 and (np.ptp(g_mass) > 1e-9 * g_mass.mean()
                              or np.ptp(g_speed) > 1e-6 * g_speed.mean())
        identify = self.bridge_model != "off" and (differ or known)
        theta_max = 2.0 / (self.min_bridge_mass_ratio * float(masses.mean()))
        m_rows = grid[valid].size
        if profiles is None:
            vehicle = _VehicleModel(accs, fs, masses, self.stiffness_N_m, self.damping_N_s_m,
                                    self.integration_order, self.damper_delay_s,
                                    self.vehicle_rel_std, self.added_mass_rel_std)
        else:                        # a linear vehicle's contacts, used as stated
            vehicle = profiles
        fit_vehicle = self.vehicle_model == "fit" and differ and profiles is None
        g_loads = None
        if loads is not None:        # each group's loads: its representative's (the same pass)
            g_loads = [[(x, np.mean([dict(enumerate(loads[j]))[k][1] for j in g], axis=0))
                        for k, (x, _) in enumerate(loads[g[0]])] for g in groups]
        deck = _DeckRegressors(g_acc, g_mass, g_x, g_fs, self.span_m, modes=self.modes, loads=g_loads)

        def regressors(f1, xi):
            return np.array([g_to_grid[i](ci) for i, ci in enumerate(deck(f1, xi))])

        # what does not depend on the vehicle's parameters, once: the displacements u_j and the
        # time trends of the nuisance, on the grid and band-limited (B is linear, so a profile's
        # band-limited form is assembled from its band-limited parts)
        u_grid = np.array([to_grid[j](vehicle.disp[j]) for j in range(n)])
        u_band = B(u_grid)
        trend_band = B(np.array([g_to_grid[i](np.arange(g_acc[i].size) / g_fs[i]) for i in range(ng)]))
        names = ("y", "z", "ev", "ea") if self.damper_delay_s else ("y", "z")

        def deviations(p):
            """What the fit needs at vehicle parameters ``p``: the per-pass wheel profiles on the
            grid (full resolution and band-limited), the band-limited group deviations and their
            derivatives in p, the whitened rows, and the projection that removes the nuisance
            (:func:`linearize` adds the vehicle's directions)."""
            p = np.asarray(p, float)
            k, c, m_fit = vehicle.physical(p)
            kappa, mu = vehicle.ratios(p)
            parts = vehicle.parts(float(kappa))
            grid_parts = np.array([[to_grid[j](parts[j][nm]) for nm in names] for j in range(n)])
            band_parts = B(grid_parts)                               # (passes, parts, grid)
            P = dict(zip(names, np.moveaxis(grid_parts, 1, 0)))
            PB = dict(zip(names, np.moveaxis(band_parts, 1, 0)))
            ea, ea_b = P.get("ea", 0.0), PB.get("ea", 0.0)
            w = u_grid + P.get("ev", 0.0) + mu[:, None] * (P["y"] + ea)
            w_band = u_band + PB.get("ev", 0.0) + mu[:, None] * (PB["y"] + ea_b)
            g_w = np.array([w[g].mean(axis=0) for g in groups])
            g_wb = np.array([w_band[g].mean(axis=0) for g in groups])
            Dband = g_wb - w_band.mean(axis=0)
            # d(band-limited wheel profile)/dp per pass: (params, passes, grid)
            dwb = np.array([vehicle.derivatives(j, mu[j] * (PB["y"][j] + (ea_b[j] if self.damper_delay_s else 0.0)),
                                                mu[j] * kappa * PB["z"][j]) for j in range(n)])
            dwb = np.moveaxis(dwb, 1, 0)
            dD = np.array([[dwb[q][g].mean(axis=0) for g in groups] - dwb[q].mean(axis=0)
                           for q in range(vehicle.n_params)])       # (params, groups, grid)
            # the whitener of each group with its own (fitted) vehicle: it maps that pass's
            # wheel-profile noise back to the white acceleration noise, whatever p is, so the
            # whitened residual's noise does not depend on p (a fit of the unwhitened residual
            # would favour the parameters that transmit the least noise: c_v 3-4 % high at 1 %)
            def whiteners(pp):
                kk, cc, mm = vehicle.physical(pp)
                psds = getattr(vehicle, "noise_psd", None)
                if psds is not None:
                    return [_spectral_whitener(psds[rep[i]], dx / g_speed[i]) for i in range(ng)]
                return [_whitener(float(np.mean(mm)), kk, cc, dx / g_speed[i]) for i in range(ng)]
            whiten = whiteners(p)

            def stack(rows_band, filters=whiten):
                """Rows of the whitened, weighted fit from band-limited group signals."""
                out = np.empty(ng * m_rows)
                for i in range(ng):
                    np.multiply(filters[i](rows_band[i])[valid], sw[i],
                                out=out[i * m_rows:(i + 1) * m_rows])
                return out

            # nuisance per group: the unknown initial state's transient exp(-k t / c) of y and a
            # trend in time (not linear in x for a varying speed), band-limited like the data;
            # projected out of the fit (Frisch-Waugh)
            decay_band = B(np.array([g_to_grid[i](np.exp(-kappa * np.arange(g_acc[i].size) / g_fs[i]))
                                     for i in range(ng)]))
            cols, nuisance_band = [], []
            for i in range(ng):
                nuisance_band.append([decay_band[i], trend_band[i]])
                for nb in nuisance_band[i]:
                    col = np.zeros((ng, grid.size))
                    col[i] = nb
                    cols.append(stack(col))
            Nw = np.array(cols).T
            project_n = _projector(Nw)                            # the nuisance alone
            raw = stack(Dband)
            # the rows' derivatives in p: the deviations' own, plus the whiteners' (central
            # differences; they keep the fit unbiased under noise, see above); the nuisance
            # projection's dependence on p is left out (a variable-projection approximation)
            h = 1e-4
            vcols = []
            for q in range(vehicle.n_params if fit_vehicle else 0):
                e = np.zeros(vehicle.n_params)
                e[q] = h
                dwhite = (stack(Dband, whiteners(p + e)) - stack(Dband, whiteners(p - e))) / (2 * h)
                vcols.append(project_n(stack(dD[q]) + dwhite))
            mass_scale = m_fit[rep] / g_mass                     # the bridge regressors' forces
            return {"p": p, "w": w, "wbar": w.mean(axis=0), "w_band": w_band, "g_w": g_w,
                    "g_wb": g_wb, "Dband": Dband,
                    "dmean": dwb.mean(axis=1), "stack": stack, "nuisance_band": nuisance_band,
                    "project_n": project_n, "yw_n": project_n(raw), "raw": raw, "Nw": Nw,
                    "Vw_n": np.array(vcols).T if vcols else np.zeros((raw.size, 0)),
                    "project": project_n, "yw": project_n(raw),
                    "mass_scale": mass_scale}

        def linearize(st, basis=None):
            """``st`` with the projection that also removes the vehicle's directions (for the
            bridge's search and its theta): all of them, or those along the columns of ``basis``
            (the ones the shrunk fit uses: a vehicle the passes leave as stated is the stated
            one for the bridge's fit too, as with ``vehicle_model="fixed"``)."""
            V = st["Vw_n"] if basis is None else st["Vw_n"] @ basis
            st["project"] = _projector(np.hstack([st["Nw"], V])) if V.shape[1] else st["project_n"]
            st["yw"] = st["project"](st["raw"])
            return st

        def prepare(st, f1, xi):
            """Mean regressor, band-limited group deviations and their weighted whitened rows."""
            C = regressors(f1, xi) * st["mass_scale"][:, None]
            cbar = (cnt[:, None] * C).sum(axis=0) / n
            # the weighted deviations sum to zero and B is linear: the last group's follows
            # from the others (one band-limiting less per evaluation of the search)
            Z = np.empty((ng, grid.size))
            for i in range(ng - 1):
                Z[i] = B(C[i] - cbar)
            Z[-1] = (-(cnt[:-1, None] * Z[:-1]).sum(axis=0) / cnt[-1] if ng > 1
                     else B(C[-1] - cbar))
            return cbar, Z, st["stack"](Z)

        lags = int(round(2 * band[1] / dx))
        st = deviations(np.zeros(vehicle.n_params))
        if fit_vehicle:
            st = linearize(st)
        # 3. the vehicle's parameters and the bridge (below)
        f1 = xi = None
        searched = "none"
        vehicle_info = {"fitted": False, "names": vehicle.names,
                        "prior_std": vehicle.prior_std.tolist()}
        post_cov = np.diag(vehicle.prior_std ** 2)

        def gauss_newton(st, with_bridge):
            """The passes' own estimate of p (Gauss-Newton, each step limited to three prior
            standard deviations), with its covariance; theta fitted along at the searched
            (f1, xi) when ``with_bridge``."""
            cov = np.diag(np.full(vehicle.n_params, np.inf))
            for _ in range(self.vehicle_iterations):
                zraw = prepare(st, f1, xi)[2] if with_bridge else None
                step, cov = self._fit(st, zraw, ng, m_rows, lags)
                step = np.clip(step, -3 * vehicle.prior_std, 3 * vehicle.prior_std)
                st = linearize(deviations(st["p"] + step))
                if np.max(np.abs(step) / vehicle.prior_std) < 1e-3:
                    break
            return st, cov

        def fit(f1_, xi_):
            """The search's objective: residual sum of squares with 0 <= theta <= theta_max."""
            zw_ = st["project"](prepare(st, f1_, xi_)[2])
            zz_ = float(zw_ @ zw_)
            yw_ = st["yw"]
            t = min(max(float(zw_ @ yw_) / zz_, 0.0), theta_max) if zz_ > 0 else 0.0
            return float(((yw_ - t * zw_) ** 2).sum())

        # the vehicle first, without the bridge (a stated vehicle 10 % off would otherwise pass
        # for a bridge), then the bridge's (f1, xi) searched with the vehicle's directions that
        # the passes determine projected out, then both together at that (f1, xi)
        if fit_vehicle:
            st, cov_data = gauss_newton(st, False)
            p_fit = st["p"]
            p_search, _, shrink, evecs = self._shrink_vehicle(p_fit, cov_data, vehicle.prior_std)
            st = linearize(deviations(p_search), evecs[:, shrink >= 0.5])
        with_bridge = False
        if identify:
            f1, xi, searched = self._search(fit)
            with_bridge = self._bridge_significant(st, prepare(st, f1, xi)[2], searched,
                                                   theta_max, ng, m_rows, lags) or known
        if fit_vehicle:
            if with_bridge:
                # (only a bridge the passes show: a theta fitted at a frequency found in the
                # noise would take part of the vehicle's signal, c_v 6 % off at 1 % noise)
                st, cov_data = gauss_newton(st, True)
                p_fit = st["p"]
            p_used, post_cov, shrink, evecs = self._shrink_vehicle(p_fit, cov_data, vehicle.prior_std)
            z_data = np.abs(p_fit) / np.sqrt(np.maximum(np.diag(cov_data), 1e-300))
            k_fit, c_fit, m_fit = vehicle.physical(p_fit)
            st = linearize(deviations(p_used), evecs[:, shrink >= 0.5])
            if (with_bridge and searched != "none"
                    and np.max(np.abs(p_used - p_search) / vehicle.prior_std) > 1e-3):
                # the search ran at the vehicle fitted without the bridge (which the bridge's
                # own signal moves): refine (f1, xi) about it at the vehicle used
                f1, xi, searched = self._search(fit, near=(f1, xi))
            k_used, c_used, m_used = vehicle.physical(p_used)
            vehicle_info.update(
                fitted=True, stiffness_N_m=k_used, damping_N_s_m=c_used,
                masses_kg=[float(m) for m in m_used], std=np.sqrt(np.diag(post_cov)).tolist(),
                fitted_stiffness_N_m=k_fit, fitted_damping_N_s_m=c_fit,
                fitted_masses_kg=[float(m) for m in m_fit], z_data=z_data.tolist(),
                shrinkage=shrink.tolist(),
                note="k_v, c_v and the pass masses with the lightest pass's mass held: the "
                     "passes determine only m / c_v and k_v / c_v; fitted = the passes' own "
                     "estimate, the values used are shrunk toward the stated ones by its "
                     "significance (shrinkage per principal direction)")
        else:
            vehicle_info["note"] = ("not fitted (vehicle_model='fixed')" if self.vehicle_model == "fixed"
                                    else "not fitted: the passes do not differ in mass or speed")
        yw, project, Dband = st["yw"], st["project"], st["Dband"]
        wbar, w = st["wbar"], st["w"]

        info = {"model": self.bridge_model, "frequency_hz": None, "damping_ratio": None,
                "theta": 0.0, "theta_std": float("inf"), "theta_std_conditional": float("inf"),
                "z": 0.0, "shrinkage": 0.0, "theta_used": 0.0, "mass_kg": None, "searched": "none",
                "groups": ng}
        cbar = np.zeros_like(grid)
        Z = np.zeros_like(Dband)
        theta_used = 0.0
        var_bridge = np.zeros_like(grid)
        if identify:
            cbar, Z, zw = prepare(st, f1, xi)
            zw = project(zw)
            zz = float(zw @ zw)
            theta = float(zw @ yw) / zz if zz > 0 else 0.0
            # joint covariance of (theta, log f1, log xi) -- the searched ones -- by the
            # linearized model and a HAC sandwich (residuals are correlated along x)
            cb = B(cbar)
            jac, gband = [zw], [cb]
            h = 1e-3
            free = {"none": (), "damping": (1,), "frequency": (0,),
                    "frequency+damping": (0, 1)}[searched]
            for kk in free:
                lo_p = (f1 * math.exp(-h), xi) if kk == 0 else (f1, xi * math.exp(-h))
                hi_p = (f1 * math.exp(h), xi) if kk == 0 else (f1, xi * math.exp(h))
                c_lo, _, z_lo = prepare(st, *lo_p)
                c_hi, _, z_hi = prepare(st, *hi_p)
                z_lo, z_hi = project(z_lo), project(z_hi)
                jac.append(theta * (z_hi - z_lo) / (2 * h))
                gband.append(theta * (B(c_hi) - B(c_lo)) / (2 * h))
            J = np.array(jac).T                                   # (groups * m, p)
            resid_w = yw - theta * zw
            if differ and zz > 0:
                cov = self._sandwich(J, resid_w, ng, m_rows, lags)
                std = math.sqrt(max(cov[0, 0], 0.0))              # marginal over f1, xi
                # the significance uses the conditional std (f1, xi at the fit), on which the
                # shrinkage thresholds KAPPA are calibrated
                std_c = math.sqrt(max(self._sandwich(J[:, :1], resid_w, ng, m_rows, lags)[0, 0], 0.0))
            else:                                                  # nothing to learn from the data
                cov = np.zeros((J.shape[1], J.shape[1]))
                std = std_c = float("inf")
            z = theta / std_c if 0 < std_c < float("inf") else (0.0 if std_c else float("inf"))
            G = np.array(gband).T                                 # (grid, p)
            var_id = np.einsum("ik,kl,il->i", G, cov, G)
            period = float(np.mean(g_speed)) / f1
            # (at most the grid: np.convolve's "same" returns the longer of its two inputs)
            width = min(grid.size, max(1, int(round(2 * period / dx))))
            env2 = np.convolve(cb ** 2, np.ones(width), mode="same") / width   # envelope^2
            # a prior on the scale helps only where the bridge's frequency is the bridge's: with
            # f1 searched, the data's own fit must be significant first (else the prior would
            # impose a bridge term at a frequency found in the noise)
            f1_found = searched in ("none", "damping") or (
                0.0 < theta <= theta_max and z ** 2 >= self._kappa(searched))
            if self.bridge_mass_kg is not None:
                info["prior"] = ("applied" if f1_found else
                                 f"not applied: the searched f1 = {f1:.4g} Hz is not significant "
                                 f"(z = {z:.3g}, below {math.sqrt(self._kappa(searched)):.3g})")
            if self.bridge_mass_kg is not None and f1_found:       # prior on theta: combine
                tp = 2.0 / self.bridge_mass_kg
                sp = self.bridge_mass_rel_std * tp
                wdat, wpri = 1.0 / std**2, 1.0 / sp**2
                theta_used = (theta * wdat + tp * wpri) / (wdat + wpri)
                shrink = theta_used / theta if theta != 0 else float("nan")
                post = 1.0 / (wdat + wpri)
                var_bridge = (var_id * (post / std**2) if 0 < std < float("inf")
                              else post * cb ** 2)
            elif self.bridge_model == "full":
                theta_used, shrink = theta, 1.0
                var_bridge = var_id
            else:
                kappa = self._kappa(searched)
                plausible = 0.0 < theta <= theta_max
                shrink = max(0.0, 1.0 - kappa / z**2) if plausible else 0.0
                theta_used = shrink * theta
                # the part shrunk away: the bridge term's scale is uncertain as theta's
                # posterior is (normal about the fit, truncated to the premise's 0 .. theta_max),
                # its mean square about theta_used, with the phase unknown (the envelope of the
                # bridge term, not its oscillation). (It was max(theta^2, kappa std^2), the
                # detection threshold as a standard deviation: the 95 % band then held 100 % of
                # the samples wherever the bridge went undetected, issue 16.)
                bias2 = (1.0 - shrink) ** 2 * _truncated_normal_msd(theta, std_c, 0.0, theta_max,
                                                                    theta_used)
                var_bridge = shrink**2 * var_id + bias2 * env2
            info.update(frequency_hz=f1, damping_ratio=xi, theta=theta, theta_std=std,
                        theta_std_conditional=std_c, z=z, shrinkage=shrink, theta_used=theta_used,
                        searched=searched, mass_kg=(2.0 / theta_used if theta_used > 0 else None))

        rough = wbar - theta_used * cbar
        # the offset and trend are unobservable without the initial state: remove the LS line
        xc = grid - grid[valid].mean()
        rough = rough - np.polyval(np.polyfit(xc[valid], rough[valid], 1), xc)
        rough_band = B(rough)
        cbar_band = cb if identify else B(cbar)                  # cb = B(cbar) when identified
        # one pass's band-limited noise variance from the residuals: between the group means
        # (about the model) and within the groups (pure noise); (N - 1) degrees of freedom
        # (the transient nuisance is fitted to the band-limited residual of each group)
        resid_band = Dband - theta_used * Z
        for i in range(ng):
            Nb = np.array([nb[valid] for nb in st["nuisance_band"][i]]).T
            coef = np.linalg.lstsq(Nb, resid_band[i][valid], rcond=None)[0]
            resid_band[i][valid] -= Nb @ coef
        ss = sum(cnt[i] * float(np.sum(resid_band[i][valid] ** 2)) for i in range(ng))
        for i, g in enumerate(groups):
            if len(g) > 1:
                ss += float(sum(np.sum((st["w_band"][j] - st["g_wb"][i])[valid] ** 2) for j in g))
        sigma2 = ss / (m_rows * (n - 1))
        parts = self._uncertainty(grid, rough_band, B, st["dmean"], post_cov, sigma2 / n,
                                  var_bridge, float(np.mean(g_speed)), float(np.min(fs)))
        std_band = np.sqrt(sum(v ** 2 for v in parts.values()))
        q = statistics.NormalDist().inv_cdf(0.5 + 0.5 * self.confidence)   # = scipy.special.ndtri
        timing = {"acc_delay_s": self.acc_delay_s, "damper_delay_s": self.damper_delay_s,
                  "std_s": self._timing_std(float(np.min(fs)))}
        deviation = np.sqrt((cnt[:, None] * st["Dband"] ** 2).sum(axis=0) / n)
        diagnostics = {"residual": self._residual_on_deck(grid, valid, resid_band, cnt, rough_band)}
        if self.diagnose and identify:
            # a negated record: the deck would rise under the heavier pass, so the best bridge
            # has theta < 0 (which the fit excludes)
            xi_m = xi if xi is not None else 0.02
            flo, fhi = self.frequency_range_hz
            fgrid = np.geomspace(flo, fhi, max(8, int(math.ceil(math.log(fhi / flo) / math.log(1.06)))))
            rss0 = float(yw @ yw)
            best = {"positive": 0.0, "negative": 0.0}
            for f in fgrid:
                zw_ = project(prepare(st, float(f), xi_m)[2])
                zz_, cz = float(zw_ @ zw_), float(zw_ @ yw)
                if zz_ > 0 and rss0 > 0:
                    side = "positive" if cz > 0 else "negative"
                    best[side] = max(best[side], cz * cz / zz_ / rss0)
            diagnostics["mirror"] = best
        if self.diagnose and np.ptp(g_mass) > 0:
            # the static sag: under the heavier pass the deck sags more (u_b < 0), a smooth dip
            # of the wheel profile's difference over the deck, which the band limit removes;
            # against a line through the off-deck part (the unknown initial states' offset and
            # trend), its mean over the deck is negative, positive for a negated record
            heavy, light = int(np.argmax(g_mass)), int(np.argmin(g_mass))
            diff = st["g_w"][heavy] - st["g_w"][light]
            after = grid >= grid[valid][0]
            deck = (grid >= 0.0) & (grid <= self.span_m)
            off = after & ~deck
            if off.sum() >= 8 and deck.any():
                line = np.polyfit(grid[off], diff[off], 1)
                resid = diff - np.polyval(line, grid)
                diagnostics["sag"] = {
                    "mean_on_deck_m": float(resid[deck].mean()),
                    "rms_off_deck_m": float(np.sqrt(np.mean(resid[off] ** 2))),
                    "masses_kg": [float(g_mass[light]), float(g_mass[heavy])]}
        return RobustEstimate(
            x=grid, roughness=rough, roughness_band=rough_band, std_band=std_band,
            lower_band=rough_band - q * std_band, upper_band=rough_band + q * std_band,
            band_m=band, confidence=self.confidence, bridge=info,
            bridge_term_band=theta_used * cbar_band, noise_std_band=math.sqrt(sigma2),
            wheel_profiles=w, n_passes=n, vehicle=vehicle_info, timing=timing,
            std_parts=parts, deviation_band=deviation, diagnostics=diagnostics)

    def _residual_on_deck(self, grid, valid, resid_band, cnt, rough_band) -> dict:
        """The passes' band-limited residual about the fitted model (what neither the profile nor
        the bridge term explains), RMS on the deck and off it (before and after, half the band's
        longest wavelength away from the supports, where the band limit mixes them), and
        relative to the profile's band-limited RMS on the deck. Off the deck the residual is the
        sensor's noise; on it, also what the model of the deck misses: another vehicle on the
        bridge, a bridge that changed between passes."""
        idx = np.arange(grid.size)
        use = idx >= (valid.start or 0)
        margin = 0.5 * self.band_m[1]
        deck = use & (grid >= 0.0) & (grid <= self.span_m)
        off = use & ((grid < -margin) | (grid > self.span_m + margin))
        w = cnt / cnt.sum()
        ms = (w[:, None] * resid_band ** 2).sum(axis=0)
        on_rms = float(np.sqrt(ms[deck].mean())) if deck.any() else float("nan")
        off_rms = float(np.sqrt(ms[off].mean())) if off.sum() >= 8 else float("nan")
        prof = float(np.sqrt(np.mean(rough_band[deck] ** 2))) if deck.any() else float("nan")
        return {"on_deck_rms_m": on_rms, "off_deck_rms_m": off_rms,
                "on_to_off": on_rms / off_rms if off_rms > 0 else float("nan"),
                "on_deck_to_profile": on_rms / prof if prof > 0 else float("nan"),
                "off_deck_samples": int(off.sum())}

    def _delayed(self, xs, fs):
        """The positions the samples belong to under the stated timing: sample t records the
        motion at t - delay (delay = acc_delay_s + damper_delay_s, see :class:`_VehicleModel`),
        when the wheel was at x(t - delay) = x(t) - delay dx/dt (to first order in the delay:
        exact at constant speed)."""
        delay = self.acc_delay_s + self.damper_delay_s
        if not delay:
            return xs
        return [x - delay * np.gradient(x) * f for x, f in zip(xs, fs)]

    def _timing_std(self, fs_hz):
        """The timing's standard uncertainty [s]: as stated, or by default half a sample: a
        sampling convention (a sample for its instant, its interval's start or middle), a
        simulator's finite-difference rate (half its step) and a sensor's filter each move the
        record by a fraction of a sample to a sample against the model."""
        return self.timing_std_s if self.timing_std_s is not None else 0.5 / fs_hz

    def _bridge_significant(self, st, zraw, searched, theta_max, ng, m_rows, lags) -> bool:
        """Whether the searched bridge is significant (theta in the premise's range and
        theta^2 / var > the search's threshold, :data:`KAPPA`, as the shrinkage uses it)."""
        zw = st["project"](zraw)
        zz = float(zw @ zw)
        if not zz > 0:
            return False
        theta = float(zw @ st["yw"]) / zz
        var = self._sandwich(zw[:, None], st["yw"] - theta * zw, ng, m_rows, lags)[0, 0]
        return bool(0.0 < theta <= theta_max and var > 0 and theta * theta / var > self._kappa(searched))

    def _fit(self, st, zraw, ng, m_rows, lags):
        """One Gauss-Newton step of the vehicle's parameters (and theta, at the searched f1, xi).

        The linearized model of the whitened, nuisance-projected group deviations is
        yw = -V dp + theta z + e (V: their derivatives in p, z: the bridge regressor). Returns
        its least-squares step in p and the covariance of p + step from the HAC sandwich of the
        correlated rows (:meth:`_sandwich`), marginal over theta.
        """
        V = st["Vw_n"]
        cols = [-V[:, q] for q in range(V.shape[1])]
        if zraw is not None:
            cols.append(st["project_n"](zraw))
        X = np.array(cols).T
        scale = np.linalg.norm(X, axis=0)
        scale[scale == 0] = 1.0
        Xs = X / scale
        y = st["yw_n"]
        beta_s = np.linalg.lstsq(Xs, y, rcond=None)[0]
        cov_s = self._sandwich(Xs, y - Xs @ beta_s, ng, m_rows, lags)
        npar = V.shape[1]
        beta, cov = beta_s / scale, cov_s / np.outer(scale, scale)
        return beta[:npar], cov[:npar, :npar]

    @staticmethod
    def _shrink_vehicle(p_fit, cov, prior_std, kappa=None):
        """The vehicle's parameters used: the passes' estimate shrunk toward the stated values
        (p = 0) by its significance, as theta is (positive-part James-Stein), separately along
        each principal direction of its covariance (a mass the passes pin down is used even
        when k_v and c_v are not). Along direction e_i, with a_i = e_i . p_fit and z_i = a_i /
        sd_i: s_i = max(0, 1 - kappa / z_i^2); the variance is s_i^2 sd_i^2 plus the part
        shrunk away, (1 - s_i)^2 max(a_i^2, kappa sd_i^2), at most the prior's along e_i.

        Why: the passes determine the vehicle only through their mass differences, so two
        passes 10 % apart determine c_v to about 1.2 % at 1 % noise, and each 1 % of c_v moves
        the band err2 by about 0.6 pp on the paper's case: fitted in full, a right stated vehicle
        costs 0.25 pp on average at 1 % noise (:data:`VEHICLE_KAPPA`); a vehicle 10 % off is
        fitted almost in full. Returns (p used, its covariance, s per direction, the directions
        as columns).
        """
        kappa = VEHICLE_KAPPA if kappa is None else kappa
        cov = 0.5 * (cov + cov.T)
        evals, evecs = np.linalg.eigh(cov)
        evals = np.maximum(evals, 0.0)
        a = evecs.T @ p_fit
        prior_var = np.einsum("ki,k,ki->i", evecs, prior_std ** 2, evecs)
        sd = np.sqrt(evals)
        z2 = np.where(sd > 0, (a / np.where(sd > 0, sd, 1.0)) ** 2, np.inf)
        shrink = np.where(z2 > 0, np.maximum(0.0, 1.0 - kappa / np.where(z2 > 0, z2, 1.0)), 0.0)
        # a direction the passes do not resolve well within the prior (to a third of its
        # standard deviation) keeps the stated value: there a "significant" fit is as likely
        # the noisy passes' or the bridge's as the vehicle's (at 5 % noise k_v came out 13 % off,
        # z = 4.2, and used so the band err2 went 2.0 -> 8.1 %)
        shrink = np.where(evals < prior_var / PRIOR_RESOLUTION ** 2, shrink, 0.0)
        var = shrink ** 2 * evals + (1.0 - shrink) ** 2 * np.maximum(a ** 2, kappa * evals)
        var = np.minimum(var, prior_var)
        p_used = evecs @ (shrink * a)
        return p_used, (evecs * var) @ evecs.T, shrink, evecs

    def _uncertainty(self, grid, rough_band, B, dmean, post_cov, var_noise, var_bridge, speed,
                     fs_hz) -> dict:
        """The parts of the band's standard uncertainty [m] per sample (they add in variance).

        * ``noise``: the sensor noise of the mean of the passes (from their residuals);
        * ``bridge``: the bridge term's (see the module docstring);
        * ``vehicle``: the vehicle parameters' covariance C (:meth:`_shrink_vehicle`) propagated
          to the profile, g^T C g with g = ``dmean`` = d B(mean wheel profile) / dp;
        * ``timing``: a timing offset of standard uncertainty sigma_t moves the profile along
          x by v sigma_t: v sigma_t |d B(R) / dx|.
        """
        if dmean.size:
            G = dmean                                             # (params, grid), band-limited
            var_vehicle = np.einsum("ki,kl,li->i", G, post_cov, G)
        else:
            var_vehicle = np.zeros_like(grid)
        slope = np.gradient(rough_band, grid)
        timing = speed * self._timing_std(fs_hz) * np.abs(slope)
        return {"noise": np.full(grid.shape, math.sqrt(var_noise)),
                "bridge": np.sqrt(np.maximum(var_bridge, 0.0)),
                "vehicle": np.sqrt(np.maximum(var_vehicle, 0.0)), "timing": timing}

    def _search(self, fit, near=None):
        """(f1, xi, what was searched): the bridge parameters minimizing the whitened residual.

        ``near``: a previous (f1, xi) to refine locally (a short Nelder-Mead, or Brent for one
        parameter, about it) instead of searching the whole range."""
        f_fix, xi_fix = self.bridge_frequency_hz, self.bridge_damping_ratio
        if f_fix is not None and xi_fix is not None:
            return f_fix, xi_fix, "none"
        flo, fhi = self.frequency_range_hz
        xi_lo, xi_hi = 0.002, 0.2

        def obj(p):
            f, z = float(np.exp(p[0])), float(np.exp(p[1]))
            if not (flo <= f <= fhi and xi_lo <= z <= xi_hi):
                return float("inf")
            return fit(f, z)
        if near is not None:
            f0, z0 = near
            if f_fix is not None:
                lz = _fminbound(lambda lz: fit(f_fix, float(np.exp(lz))), math.log(z0) - 0.3,
                                math.log(z0) + 0.3, xatol=1e-2)
                return f_fix, float(np.exp(lz)), "damping"
            if xi_fix is not None:
                lf = _fminbound(lambda lf: fit(float(np.exp(lf)), xi_fix), math.log(f0) - 0.02,
                                math.log(f0) + 0.02, xatol=1e-4)
                return float(np.exp(lf)), xi_fix, "frequency"
            x = _nelder_mead(obj, [[math.log(f0), math.log(z0)], [math.log(f0 * 1.01), math.log(z0)],
                                   [math.log(f0), math.log(z0 * 1.2)]], xatol=1e-4, fatol=0.0,
                             maxfev=30)
            return float(np.exp(x[0])), float(np.exp(x[1])), "frequency+damping"
        if f_fix is not None:
            grid = np.geomspace(0.005, 0.1, 7)
            best = min(grid, key=lambda z: fit(f_fix, z))
            lz = _fminbound(lambda lz: fit(f_fix, float(np.exp(lz))),
                            math.log(max(xi_lo, best / 2)), math.log(min(xi_hi, best * 2)), xatol=1e-2)
            return f_fix, float(np.exp(lz)), "damping"
        step = 1.06
        fgrid = np.geomspace(flo, fhi, max(8, int(math.ceil(math.log(fhi / flo) / math.log(step)))))
        xgrid = [xi_fix] if xi_fix is not None else [0.02]
        scores = [(fit(f, z), f, z) for f in fgrid for z in xgrid]
        _, f0, z0 = min(scores)
        if xi_fix is not None:
            lf = _fminbound(lambda lf: fit(float(np.exp(lf)), xi_fix),
                            math.log(f0 / step), math.log(f0 * step), xatol=1e-4)
            return float(np.exp(lf)), xi_fix, "frequency"
        x = _nelder_mead(obj, [[math.log(f0), math.log(z0)], [math.log(f0 * 1.03), math.log(z0)],
                               [math.log(f0), math.log(z0 * 1.5)]], xatol=1e-4, fatol=0.0, maxfev=60)
        return float(np.exp(x[0])), float(np.exp(x[1])), "frequency+damping"

    @staticmethod
    def _sandwich(J, resid, n, m, max_lag):
        """Covariance (J^T J)^-1 M (J^T J)^-1 of a least-squares fit whose residuals are
        stationary and correlated along the rows: M from the pooled residual autocovariance
        (Bartlett window up to ``max_lag``); the rows hold n (weighted) group means of m samples
        each, whose weighted noise variance is n / (n - 1) times the residual's."""
        max_lag = max(1, min(m - 1, max_lag))
        res = resid.reshape(n, m)
        r_cov = sum(_autocov(res[j], max_lag) for j in range(n)) / (n * m) * n / (n - 1)
        w = r_cov * (1.0 - np.arange(max_lag + 1) / (max_lag + 1))
        p = J.shape[1]
        meat = np.zeros((p, p))
        for j in range(n):
            Jj = J[j * m:(j + 1) * m]
            for a in range(p):
                for b in range(a, p):
                    cc = _crosscov(Jj[:, a], Jj[:, b], max_lag)     # lags -L..L
                    val = w[0] * cc[max_lag] + np.sum(w[1:] * (cc[max_lag + 1:] + cc[:max_lag][::-1]))
                    meat[a, b] += val
                    meat[b, a] = meat[a, b]
        bread = np.linalg.pinv(J.T @ J)
        return bread @ meat @ bread

    @staticmethod
    def _kappa(searched):
        """Shrinkage threshold: 1 (James-Stein) for a fixed bridge, more after a search, where
        the best of many candidate frequencies fits the noise by chance."""
        return KAPPA[searched]


#: Shrinkage thresholds kappa (theta is scaled by max(0, 1 - kappa / z^2)), by what was searched.
#: Calibrated on the paper's case (classes C, seeds 1-3, 0.36 %, 1 % and 5 % white noise, equal
#: speeds and speeds 3 % apart): a search over f1 finds z up to about 4.5 in pure noise.
KAPPA = {"none": 1.0, "damping": 2.0, "frequency": 16.0, "frequency+damping": 16.0}

#: Shrinkage threshold of the vehicle's parameters (see :meth:`RobustEstimator._shrink_vehicle`):
#: a principal direction is used only beyond two of its standard deviations (s = 1 - 4 / z^2).
#: Measured on the paper's case, class C, 1 % noise, 10 noise draws (mean band err2): with the
#: stated vehicle right, 2.01 % for 1 (the fixed vehicle's 1.77 %), 1.75 % for 4 and 16; with
#: k_v and c_v 10 % off, 2.61 %, 2.47 %, 2.38 %; noise-free 0.06 % for all. A larger threshold
#: keeps more of a stated vehicle that is moderately off (3 % off: z ~ 2.5 at 1 % noise).
VEHICLE_KAPPA = 4.0

#: A vehicle direction is fitted only where the passes resolve it to 1 / PRIOR_RESOLUTION of the
#: prior's standard deviation along it (:meth:`RobustEstimator._shrink_vehicle`).
PRIOR_RESOLUTION = 5.0
