"""ISO 8608 classification of a roughness profile from its displacement PSD (paper Table 1).

ISO 8608 describes a road by its one-sided displacement PSD Gd(n) = Gd(n0) (n / n0)^-w with
n0 = 0.1 cycles/m, and defines the classes A-H by Gd(n0) for w = 2 (paper eq. 30 and Table 1:
geometric means 16e-6 * 4^i m^3, limits a factor of 2 either side). :func:`classify` estimates
both from a sampled profile (a measured or estimated one, typically the bridge span only):

1. **PSD.** The profile is pre-whitened by its first difference (the slope, whose spectrum is
   white for w = 2, so a rectangular window leaks nothing that matters and the periodogram bins
   are independent), the slope's mean is removed (= a linear detrend of the profile), and the
   slope periodogram is divided by the difference operator's gain (2 sin(pi n dx) / dx)^2. That
   gives an unbiased displacement PSD on bins k / (length) cycles/m. With a Hann window on the
   profile itself the bins are correlated and the long waves (wavelengths beyond the span) leak
   into the lowest bins: on a 25 m span the class comes out wrong for about 1 seed in 200.
2. **Fit.** Over the bins inside the wavelength band, Whittle's maximum likelihood for
   exponentially distributed periodogram bins: for a given w the best Gd(n0) is
   mean(P_i (n_i / n0)^w), and the profile likelihood in w is convex, so w is found by
   bisection. The standard's line (w = 2) gives the Gd(n0) that sets the class; the free fit
   gives Gd(n0) and w beside it (its Gd(n0) is extrapolated to n0 at the band's edge, so it is
   far less certain: use it to judge whether w = 2 describes the road at all).
3. **Class.** The Table 1 interval (:func:`iso_class_limits`) that holds the
   w = 2 Gd(n0); below A's upper limit is A, above H's lower limit is H.

The relative standard error of the w = 2 Gd(n0) is 1 / sqrt(bins) (mean of independent
exponential variables); :attr:`Iso8608Fit.gd_n0_interval_m3` is its 95 % interval.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .band import DEFAULT_BAND_M, check_band

#: Geometric-mean Gd(n0) [m^3] of the ISO 8608 classes at n0 = 0.1 cycles/m (paper Table 1).
ISO_GD_N0 = {c: 16e-6 * 4**i for i, c in enumerate("ABCDEFGH")}
ISO_CLASSES = tuple(ISO_GD_N0)


def check_class(cls: str) -> str:
    """``cls`` upper-cased if it names an ISO 8608 class A-H, else a ValueError."""
    if not isinstance(cls, str) or cls.upper() not in ISO_GD_N0:
        raise ValueError(f"roughness class must be one of {', '.join(ISO_CLASSES)}; got {cls!r}")
    return cls.upper()


def iso_class_limits(cls: str) -> tuple[float, float]:
    """Lower and upper Gd(n0) limits [m^3] of ISO 8608 class ``cls`` (paper Table 1).

    Class A has no lower limit (returned as 0).
    """
    gm = ISO_GD_N0[check_class(cls)]
    return (0.0 if cls.upper() == "A" else gm / 2.0, gm * 2.0)

__all__ = ["ISO_CLASSES", "ISO_GD_N0", "iso_class_limits", "check_class", "Iso8608Fit", "classify", "displacement_psd", "class_table", "N_REF", "DEFAULT_BAND_M"]

#: Reference spatial frequency n0 [cycles/m] (ISO 8608, paper eq. 30).
N_REF = 0.1
#: Fewest periodogram bins in the band that a fit accepts.
MIN_BINS = 8


def class_table() -> list[dict]:
    """The paper's Table 1, extended to H: class, lower limit, geometric mean, upper limit [m^3]."""
    return [{"class": c, "lower_m3": iso_class_limits(c)[0], "geometric_mean_m3": ISO_GD_N0[c],
             "upper_m3": iso_class_limits(c)[1]} for c in ISO_CLASSES]


@dataclasses.dataclass(frozen=True)
class Iso8608Fit:
    """The ISO 8608 description of a profile (see the module docstring for the method).

    Attributes
    ----------
    roughness_class : str
        "A" ... "H", from ``gd_n0_m3`` by the limits of paper Table 1.
    gd_n0_m3 : float
        Gd(n0) [m^3] of the standard's line (w = 2) fitted over the band.
    gd_n0_interval_m3 : tuple of float
        95 % interval of ``gd_n0_m3``.
    class_limits_m3 : tuple of float
        Lower and upper Table 1 limits of ``roughness_class`` (A's lower limit is 0).
    fit_gd_n0_m3, waviness : float
        The free two-parameter fit Gd(n0) [m^3] and w [-] (NaN for a flat profile).
    n_ref : float
        n0 [cycles/m].
    band_m : tuple of float
        The (shortest, longest) wavelengths [m] fitted.
    n, psd : ndarray
        The bins used [cycles/m] and the displacement PSD there [m^3].
    note : str
        Anything the numbers do not say (empty when nothing is worth saying).
    """

    roughness_class: str
    gd_n0_m3: float
    gd_n0_interval_m3: tuple
    class_limits_m3: tuple
    fit_gd_n0_m3: float
    waviness: float
    n_ref: float
    band_m: tuple
    n: np.ndarray = dataclasses.field(repr=False)
    psd: np.ndarray = dataclasses.field(repr=False)
    note: str = ""

    @property
    def n_bins(self) -> int:
        return int(self.n.size)

    def to_dict(self) -> dict:
        """Plain data for a JSON summary (the PSD bins included)."""
        return {
            "class": self.roughness_class,
            "gd_n0_m3": self.gd_n0_m3,
            "gd_n0_interval_95_m3": list(self.gd_n0_interval_m3),
            "class_limits_m3": list(self.class_limits_m3),
            "fit": {"gd_n0_m3": self.fit_gd_n0_m3, "waviness": self.waviness},
            "n_ref_cycles_m": self.n_ref,
            "band_m": list(self.band_m),
            "bins": self.n_bins,
            "method": "pre-whitened periodogram, Whittle maximum likelihood; class from Gd(n0) "
                      "at w = 2 (paper Table 1)",
            "table1_m3": class_table(),
            "psd": {"n_cycles_m": self.n.tolist(), "gd_m3": self.psd.tolist()},
            "note": self.note,
        }


def _uniform_step(x: np.ndarray) -> float:
    if x.ndim != 1 or x.size < 2 * MIN_BINS + 2:
        raise ValueError(f"x must be a 1-D array of at least {2 * MIN_BINS + 2} positions; got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("x must contain only finite positions")
    dx = (x[-1] - x[0]) / (x.size - 1)
    if not dx > 0 or np.max(np.abs(np.diff(x) - dx)) > 1e-6 * dx:
        raise ValueError("x must be increasing and uniformly spaced (to 1e-6 of a step)")
    return float(dx)


def _checked(x, profile) -> tuple[np.ndarray, float]:
    x = np.asarray(x, dtype=float)
    y = np.asarray(profile, dtype=float)
    dx = _uniform_step(x)
    if y.shape != x.shape:
        raise ValueError(f"profile must have the shape of x {x.shape}; got {y.shape}")
    if not np.all(np.isfinite(y)):
        raise ValueError("profile must contain only finite heights")
    return y, dx


def displacement_psd(x, profile) -> tuple[np.ndarray, np.ndarray]:
    """One-sided displacement PSD Gd(n) [m^3] of a profile sampled uniformly along ``x`` [m].

    Pre-whitened by the first difference and corrected for its gain (module docstring), so that
    the variance is the integral of Gd over n > 0. Returns the bins n > 0 [cycles/m] up to the
    Nyquist frequency and Gd there.
    """
    return _psd(*_checked(x, profile))


def _psd(y: np.ndarray, dx: float) -> tuple[np.ndarray, np.ndarray]:
    slope = np.diff(y) / dx
    slope -= slope.mean()
    n = np.fft.rfftfreq(slope.size, dx)[1:]
    p_slope = 2.0 * dx / slope.size * np.abs(np.fft.rfft(slope)[1:]) ** 2
    if slope.size % 2 == 0:
        p_slope[-1] /= 2.0                   # the Nyquist bin is not doubled
    gain = (2.0 * np.sin(np.pi * n * dx) / dx) ** 2
    return n, p_slope / gain


def _whittle_waviness(n, p, n_ref) -> float:
    """The w that maximizes Whittle's profile likelihood (bisection: the derivative is monotone)."""
    lg = np.log(n / n_ref)
    target = lg.mean()
    scale = p / p.max()

    def excess(w):                            # d/dw [log mean(p e^(w lg))] - mean(lg)
        e = scale * np.exp(w * (lg - lg.max()))
        return float(np.sum(e * lg) / np.sum(e)) - target

    lo, hi = -10.0, 20.0
    if excess(lo) > 0 or excess(hi) < 0:
        return float("nan")
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if excess(mid) < 0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def classify(x, profile, band_m=DEFAULT_BAND_M, n_ref: float = N_REF) -> Iso8608Fit:
    """The ISO 8608 class, Gd(n0) and waviness of a profile sampled uniformly along ``x`` [m].

    Parameters
    ----------
    x : array_like
        Uniformly spaced positions [m] (e.g. the bridge span of an estimate).
    profile : array_like
        Heights [m] at ``x``.
    band_m : pair of float
        (shortest, longest) wavelength [m] to fit; bins outside are ignored.
    n_ref : float
        n0 [cycles/m] (ISO 8608: 0.1).

    Raises
    ------
    ValueError
        For unsampled or non-uniform input, a band the sampling cannot resolve, or fewer than
        :data:`MIN_BINS` bins in the band (a profile too short for the band).
    """
    lo, hi = check_band(band_m)
    if not (isinstance(n_ref, (int, float)) and n_ref > 0):
        raise ValueError(f"n_ref must be > 0 cycles/m; got {n_ref!r}")
    y, dx = _checked(x, profile)
    if lo < 2.0 * dx * (1 - 1e-9):
        raise ValueError(f"band_m's shortest wavelength {lo} m is below the Nyquist wavelength "
                         f"{2 * dx:.4g} m of the profile")
    n, psd = _psd(y, dx)
    keep = (n >= (1.0 - 1e-9) / hi) & (n <= (1.0 + 1e-9) / lo)
    if keep.sum() < MIN_BINS:
        length = dx * (y.size - 1)
        raise ValueError(f"the profile ({length:.4g} m) holds only {int(keep.sum())} PSD bins between "
                         f"wavelengths {lo:g} and {hi:g} m; the fit needs at least {MIN_BINS} "
                         f"(a longer profile or a wider band)")
    n, psd = n[keep], psd[keep]
    gd2 = float(np.mean(psd * (n / n_ref) ** 2.0))
    note = ""
    if gd2 > 0:
        w = _whittle_waviness(n, psd, n_ref)
        fit_gd = float(np.mean(psd * (n / n_ref) ** w)) if math.isfinite(w) else float("nan")
        half = 1.96 / math.sqrt(n.size)
        interval = (gd2 * math.exp(-half), gd2 * math.exp(half))
    else:
        w, fit_gd, interval = float("nan"), float("nan"), (0.0, 0.0)
        note = "flat profile: Gd(n0) = 0, waviness undefined"
    cls = next((c for c in ISO_CLASSES if gd2 < iso_class_limits(c)[1]), ISO_CLASSES[-1])
    top = iso_class_limits(ISO_CLASSES[-1])[1]
    if gd2 >= top:
        note = f"Gd(n0) = {gd2:.3g} m^3 is above class {cls}'s upper limit {top:.3g} m^3"
    elif math.isfinite(w) and abs(w - 2.0) > 4.0 / (math.sqrt(n.size) * max(np.std(np.log(n)), 1e-12)):
        note = (f"the fitted waviness {w:.2f} differs from the standard's w = 2 by more than four "
                f"standard errors: the class describes the band-average level only")
    return Iso8608Fit(roughness_class=cls, gd_n0_m3=gd2, gd_n0_interval_m3=interval,
                      class_limits_m3=iso_class_limits(cls), fit_gd_n0_m3=fit_gd, waviness=float(w),
                      n_ref=float(n_ref), band_m=(lo, hi), n=n, psd=psd, note=note)
