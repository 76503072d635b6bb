"""Wavelength bands: the band-limiting operator applied alike to estimates and truths."""

from __future__ import annotations

import functools

import numpy as np

from .filters import butter_bandpass_sos, sosfiltfilt

__all__ = ["band_limit", "DEFAULT_BAND_M", "check_band", "band_gain"]

#: Default analysis band, as wavelengths [m]: 0.5 m to 10 m.
DEFAULT_BAND_M = (0.5, 10.0)


def check_band(band_m, dx_m: float | None = None) -> tuple[float, float]:
    """Validate a (shortest, longest) wavelength pair [m]; with ``dx_m`` also its resolvability."""
    try:
        lo, hi = (float(b) for b in band_m)
    except (TypeError, ValueError):
        raise ValueError(f"band_m must be a pair (shortest, longest) of wavelengths in metres; got {band_m!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
        raise ValueError(f"band_m must satisfy 0 < shortest < longest wavelength [m]; got {band_m!r}")
    if dx_m is not None and lo < 4 * dx_m:
        raise ValueError(f"band_m's shortest wavelength {lo} m needs samples at least every {lo / 4} m; "
                         f"the record has {dx_m:.4g} m (raise the sampling rate or lower the speed)")
    return lo, hi


def band_limit(x, profile, band_m=DEFAULT_BAND_M, order: int = 4, method: str = "numpy") -> np.ndarray:
    """Keep the wavelengths in ``band_m`` of a profile sampled uniformly along ``x`` [m].

    The least-squares straight line over the whole window is removed first (so the operator
    annihilates offsets and trends exactly: they are unobservable without the initial state),
    then a zero-phase Butterworth band-pass of ``order`` (forward and backward) is applied.
    Apply the same operator, on the same window, to an estimate and to the truth before
    comparing them. ``profile`` may also hold several profiles along ``x`` as rows (shape
    (..., len(x))): each row is band-limited alike, in one pass of the filter. ``method``
    picks the filter's backend (:func:`estimator.filters.sosfiltfilt`: "numpy", or "numba" in
    a process that has loaded numba already).
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(profile, dtype=float)
    if x.ndim != 1 or y.ndim < 1 or y.shape[-1] != x.size or x.size < 16:
        raise ValueError("x and profile must be 1-D arrays of one length (at least 16 samples), "
                         "or profile rows of x's length")
    dx = (x[-1] - x[0]) / (x.size - 1)
    lo, hi = check_band(band_m, dx)
    xc = x - x.mean()
    xc = xc - xc.mean()                  # the least-squares line (as np.polyfit(xc, y, 1) fits it)
    y = y - y.mean(axis=-1, keepdims=True)
    y = y - (y @ xc / np.dot(xc, xc))[..., None] * xc
    nyq = 0.5 / dx
    sos = _butter(int(order), 1.0 / hi / nyq, min(1.0 / lo / nyq, 0.99)).copy()
    return sosfiltfilt(sos, y, padtype="odd", padlen=min(y.shape[-1] - 1, int(3 * hi / dx)),
                       method=method)


def band_gain(band_m, dx_m: float, wavenumber, order: int = 4) -> np.ndarray:
    """The amplitude gain of :func:`band_limit`'s filter at ``wavenumber`` [cycles/m]: |B|^2 of
    the forward-backward Butterworth band-pass on samples ``dx_m`` apart (the straight-line
    removal aside), e.g. to propagate a noise spectrum through the band."""
    lo, hi = check_band(band_m, dx_m)
    nyq = 0.5 / dx_m
    sos = _butter(int(order), 1.0 / hi / nyq, min(1.0 / lo / nyq, 0.99))
    zinv = np.exp(-2j * np.pi * np.asarray(wavenumber, dtype=float) * dx_m)
    h = np.ones(zinv.shape, dtype=complex)
    for b0, b1, b2, _, a1, a2 in sos:
        h *= (b0 + zinv * (b1 + zinv * b2)) / (1.0 + zinv * (a1 + zinv * a2))
    return np.abs(h) ** 2


@functools.lru_cache(maxsize=128)
def _butter(order: int, low: float, high: float) -> np.ndarray:
    sos = butter_bandpass_sos(order, low, high)     # = scipy.signal.butter(..., output="sos")
    sos.setflags(write=False)
    return sos
