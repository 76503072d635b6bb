"""Zero-phase filtering of records by second-order sections, compiled with numba
(``estimator.filters.sosfiltfilt(..., method="numba")``).

The sections run in the transposed direct form II of ``scipy.signal.sosfilt`` (per sample, the
sections in turn), each started in the steady state of a constant past input, as
``scipy.signal.sosfiltfilt`` starts them (the states derived in closed form, where scipy solves
for them): the results equal scipy's to the filter's conditioning. A first-order
recurrence has no data parallelism along the record, so numpy can only evaluate it in blocks of
scaled cumulative sums (``estimator.filters``), about seven times slower than this scalar loop
(0.21 against 1.45 ms for two 8,000-sample padded rows of the 0.5-10 m band, order 4).

The module imports numba, which with the first call of a cached function costs about 0.4 s:
:mod:`estimator.filters` imports it on the first ``sosfiltfilt(..., method="numba")`` only.
The machine code is cached beside this file (numba's ``cache=True``, or under
``NUMBA_CACHE_DIR``).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["filtfilt_rows"]


@numba.njit(cache=True, nogil=True)
def _run(coefs, x, out, backward):
    """One direction of the cascade over every row of ``x`` (m, n) into ``out`` (which may be
    ``x``): ``coefs`` (n_sections, 5) holds b0 b1 b2 a1 a2 of each section (a0 = 1); the
    sections start in the steady state of the row's first sample in that direction."""
    m, n = x.shape
    ns = coefs.shape[0]
    z1 = np.empty(ns)
    z2 = np.empty(ns)
    for i in range(m):
        level = x[i, n - 1] if backward else x[i, 0]
        for s in range(ns):                  # y = level dc at every section, dc = B(1) / A(1)
            b0, b1, b2, a1, a2 = coefs[s, 0], coefs[s, 1], coefs[s, 2], coefs[s, 3], coefs[s, 4]
            steady = level * (b0 + b1 + b2) / (1.0 + a1 + a2)
            z1[s] = steady - b0 * level
            z2[s] = b2 * level - a2 * steady
            level = steady
        for k in range(n):
            j = n - 1 - k if backward else k
            u = x[i, j]
            for s in range(ns):              # sections inner: their chains overlap in the pipeline
                y = coefs[s, 0] * u + z1[s]
                z1[s] = coefs[s, 1] * u - coefs[s, 3] * y + z2[s]
                z2[s] = coefs[s, 2] * u - coefs[s, 4] * y
                u = y
            out[i, j] = u


@numba.njit(cache=True, nogil=True)
def filtfilt_rows(coefs, x, out):
    """``out`` = the cascade ``coefs`` run forward, then backward, along each row of ``x``.

    Parameters
    ----------
    coefs : (n_sections, 5) float array
        b0 b1 b2 a1 a2 of each section, normalised to a0 = 1.
    x : (m, n) C-contiguous float array
        The (padded) records as rows.
    out : (m, n) float array
        Written; may not overlap ``x`` unless it is ``x``.
    """
    _run(coefs, x, out, False)
    _run(coefs, out, out, True)
