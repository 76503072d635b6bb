"""Re-gridding sampled signals: local Lagrange interpolation as a precomputed linear operator.

The robust estimator aligns passes at different speeds (or with measured, non-uniform positions)
on a common grid, and it re-grids many signals from the same positions onto the same grid (every
bridge regressor its search evaluates). :class:`LagrangeInterpolator` does the work that depends
on the positions alone once -- the stencil of each output point and its weights -- so that each
application is one gather of the stencils' samples and a row-wise dot product (numpy only:
importing ``scipy.interpolate`` costs more than all the re-gridding of an estimate).

Accuracy
--------
The interpolant at a point g is the polynomial of degree P - 1 through the P source samples
nearest to it (P / 2 on either side when it can be; shifted inwards at the ends of the record,
never extrapolated). Its error for a smooth signal f is (Cauchy's remainder)

    f(g) - p(g) = f^(P)(zeta) / P! * prod_m (g - x_m),

so for a sinusoid of angular wavenumber omega on samples spaced about h, with g between the
middle two nodes, |prod_m (g - x_m)| <= ((1/2) (3/2) ... ((P - 1)/2))^2 h^P and the relative
error is at most about c_P (omega h)^P / P! with c_6 = 3.5, c_8 = 43 (a few times more at the
ends of the record, where the stencil is one-sided). For the not-a-knot cubic spline
(``scipy.interpolate.make_interp_spline(x, v, k=3)``, used before) it is about (omega h)^4 / 384.
Measured at the robust estimator's shortest default wavelength, 0.5 m, on 1.03 cm samples
(omega h = 0.13): 8e-11 for P = 8 (2e-10 at the ends), 2e-8 for P = 6, 7e-7 for the spline.

Out-of-band content matters too. The error of a component depends on where the output point
falls between the samples, a phase that repeats at the beat of the two spacings (h = 1.03 cm
onto a 1 cm grid: every 0.34 m), so the error of a component at wavenumber k appears at
k +- 2 pi m (1/d - 1/h), m = 1, 2, ..., on a grid of spacing d: a rough profile's components
down to about 0.2 m (omega h = 0.32) fold into a 0.5-10 m band. There the spline's relative
error is about 3e-5, the 8-point stencil's 1e-7. On an ISO 8608 class C profile re-gridded
that way (a pass at 10.3 m/s, 1 kHz, onto a 1 cm grid) the band-limited error over the bridge
is 1.5e-5 of the band-limited profile's RMS for the spline, 2.5e-6 for P = 6, 1.8e-7 for P = 8
and 6e-8 for P = 10 (tests/test_interp.py checks the like on a pass whose speed varies by
+-8 % along it).

Irregular positions (an odometer's) are fine as long as the spacing varies smoothly; nearly
coincident samples make any interpolant through them (a spline's too) steep between them.
"""

from __future__ import annotations

import numpy as np

__all__ = ["LagrangeInterpolator"]


class LagrangeInterpolator:
    """Local P-point Lagrange interpolation from fixed source positions onto fixed points.

    Parameters
    ----------
    x : array_like
        Source positions, one-dimensional, finite and strictly increasing, at least ``points``
        of them (e.g. a pass's measured wheel positions [m]; any spacing).
    at : array_like
        Points to interpolate at, one-dimensional, within ``[x[0], x[-1]]`` (to a tolerance of
        1e-9 of the record's mean spacing, which rounding in a grid's construction may need).
    points : int
        Stencil size P, even, 2 to 16 (default 8): the interpolant is the polynomial of degree
        P - 1 through the P samples nearest to each point.

    Attributes
    ----------
    start : ndarray of int, shape (len(at),)
        Index of the first source sample of each point's stencil.
    weights : ndarray, shape (len(at), points)
        The Lagrange weights: ``out[i] = sum_k weights[i, k] * v[start[i] + k]``.

    Notes
    -----
    An output point equal to a source position gets that sample exactly (weight 1, the others 0),
    so interpolating onto the source positions themselves is the identity.

    Examples
    --------
    >>> x = np.cumsum(np.full(100, 0.01))
    >>> grid = np.linspace(x[0], x[-1], 150)
    >>> op = LagrangeInterpolator(x, grid)
    >>> bool(np.allclose(op(np.sin(x)), np.sin(grid), rtol=0, atol=1e-12))
    True
    """

    def __init__(self, x, at, points: int = 8):
        x = np.asarray(x, dtype=float)
        at = np.asarray(at, dtype=float)
        if not (isinstance(points, (int, np.integer)) and 2 <= points <= 16 and points % 2 == 0):
            raise ValueError(f"points must be an even integer in [2, 16]; got {points!r}")
        p = int(points)
        if x.ndim != 1 or x.size < p:
            raise ValueError(f"x must be one-dimensional with at least {p} samples; got shape {x.shape}")
        if at.ndim != 1:
            raise ValueError(f"at must be one-dimensional; got shape {at.shape}")
        if not np.all(np.isfinite(x)) or np.any(np.diff(x) <= 0):
            raise ValueError("x must be finite and strictly increasing")
        if not np.all(np.isfinite(at)):
            raise ValueError("at must be finite")
        tol = 1e-9 * (x[-1] - x[0]) / (x.size - 1)
        if at.size and (at.min() < x[0] - tol or at.max() > x[-1] + tol):
            raise ValueError(f"the points [{at.min():.12g}, {at.max():.12g}] must lie within the "
                             f"source positions' range [{x[0]:.12g}, {x[-1]:.12g}] (no extrapolation)")
        n = x.size
        # the interval [x[i], x[i + 1]] holding each point, and the stencil centred on it,
        # shifted inwards at the ends (one-sided there: the error bound grows, but stays an
        # interpolation: the point lies within the stencil's span)
        i = np.searchsorted(x, at, side="right") - 1
        self.start = np.clip(i - (p // 2 - 1), 0, n - p)
        nodes = x[self.start[:, None] + np.arange(p)]                # (len(at), P)
        # w_k = prod_{m != k} (g - x_m) / (x_k - x_m). Products in the same order for the
        # numerator and the denominator (not the barycentric quotient) keep a point equal to a
        # node exact: w = 1 there and 0 elsewhere (the factor g - x_k = 0 enters the others).
        # The differences are of close numbers (exact or nearly: Sterbenz), so the weights are
        # good to a few ulps whatever the offset of the positions.
        cols = [np.ascontiguousarray(nodes[:, k]) for k in range(p)]
        d = [at - c for c in cols]
        num = np.ones((p, at.size))
        den = np.ones((p, at.size))
        for k in range(p):
            for m in range(p):
                if m != k:
                    num[k] *= d[m]
                    den[k] *= cols[k] - cols[m]
        w = num / den
        self.points = p
        self.n_source = n
        # the hot path: one gather of the (len(at), P) stencil samples and a row-wise dot
        # product with the weights (einsum: faster than P separate gathers and adds)
        self._idx = self.start[:, None] + np.arange(p)
        self.weights = np.ascontiguousarray(w.T)

    def __call__(self, v):
        """Interpolate samples at the source positions onto the points.

        Parameters
        ----------
        v : array_like, shape (..., len(x))
            Samples at the source positions (the last axis).

        Returns
        -------
        ndarray, shape (..., len(at))
            The interpolated values.
        """
        v = np.asarray(v, dtype=float)
        if v.shape[-1:] != (self.n_source,):
            raise ValueError(f"v must have {self.n_source} samples along its last axis; got shape {v.shape}")
        if v.ndim == 1:                     # (einsum's ellipsis takes a slower path)
            return np.einsum("ij,ij->i", v[self._idx], self.weights)
        return np.einsum("...ij,ij->...i", v[..., self._idx], self.weights)
