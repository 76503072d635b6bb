"""Butterworth band-pass design and IIR filtering in numpy alone (no scipy.signal).

Importing ``scipy.signal`` costs more (about 0.65 s, it pulls in scipy.stats) than a whole
``vbi estimate``; the estimator needs only a few of its functions, re-implemented here to
floating-point precision:

* :func:`butter_bandpass_sos` -- ``scipy.signal.butter(order, [low, high], btype="bandpass",
  output="sos")``: the analog prototype's poles, the low-pass to band-pass transform, the
  bilinear transform with prewarping, and scipy's ``zpk2sos`` "nearest" pairing and ordering;
* :func:`sosfiltfilt` -- ``scipy.signal.sosfiltfilt`` (padding, steady-state initial conditions
  scaled by the first sample, forward then backward);
* :func:`lfilter` -- ``scipy.signal.lfilter(b, a, x)`` with a zero initial state, for filters of
  order <= 2.

Filtering is vectorized (no Python loop per sample). A second-order section with complex poles
p, conj(p) is split into partial fractions, y = q u + 2 Re(c v) with v_n = p v_(n-1) + u_n;
real or (nearly) repeated poles are kept in cascade form (the section's FIR numerator, then one
first-order recurrence per pole), where partial fractions would cancel. A first-order recurrence
is evaluated in blocks by scaled cumulative sums (within a block v_(b+i) = p^i (p v_(b-1) +
sum_(k<=i) p^-k u_(b+k))), the block length keeping |p|^-k below e^40; the carries from block to
block are a short scalar loop over the blocks. Very fast poles (|p| < e^-2.5) use the truncated
impulse response instead (its tail is below e^-40 of the leading term).
"""

from __future__ import annotations

import cmath
import functools
import math

import numpy as np

__all__ = ["butter_bandpass_sos", "sosfiltfilt", "sosfilt_steady", "lfilter"]

#: Largest |p|^-k of the scaled cumulative sums (e^40: ~17 digits of headroom either side).
_LOG_RANGE = 40.0
#: Blocks shorter than this use the truncated impulse response instead of a carry loop.
_MIN_BLOCK = 16


# ------------------------------------------------------------------------------------ design
def butter_bandpass_sos(order: int, low: float, high: float) -> np.ndarray:
    """Digital Butterworth band-pass as second-order sections (n_sections = ``order``, rows
    b0 b1 b2 a0 a1 a2), equal to ``scipy.signal.butter(order, [low, high], btype="bandpass",
    output="sos")``; ``low`` and ``high`` are normalized (1 = Nyquist)."""
    order = int(order)
    if order < 1:
        raise ValueError(f"order must be >= 1; got {order!r}")
    low, high = float(low), float(high)
    if not 0 < low < high < 1:
        raise ValueError(f"need 0 < low < high < 1 (normalized frequencies); got {low!r}, {high!r}")
    # analog prototype (buttap): no zeros, poles on the unit circle in the left half plane
    m = np.arange(-order + 1, order, 2)
    p = -np.exp(1j * np.pi * m / (2 * order))
    k = 1.0
    # prewarp (fs = 2, as scipy does for normalized frequencies)
    fs = 2.0
    warped = 2 * fs * np.tan(np.pi * np.array([low, high]) / fs)
    bw = warped[1] - warped[0]
    wo = math.sqrt(warped[0] * warped[1])
    # lp2bp_zpk
    p_lp = p * bw / 2
    root = np.sqrt(p_lp ** 2 - wo ** 2)
    p_bp = np.concatenate((p_lp + root, p_lp - root))
    z_bp = np.zeros(order)
    k_bp = k * bw ** order
    # bilinear_zpk
    fs2 = 2.0 * fs
    z_z = (fs2 + z_bp) / (fs2 - z_bp)
    p_z = (fs2 + p_bp) / (fs2 - p_bp)
    z_z = np.append(z_z, -np.ones(len(p_bp) - len(z_bp)))
    k_z = k_bp * np.real(np.prod(fs2 - z_bp) / np.prod(fs2 - p_bp))
    return _zpk2sos_nearest(z_z.astype(complex), p_z, float(k_z))


def _cplxreal(z):
    """scipy's _cplxreal: (complex ones with positive imaginary part, sorted; reals, sorted)."""
    z = np.atleast_1d(np.asarray(z, dtype=complex))
    if z.size == 0:
        return z, z.real
    tol = 100 * np.finfo(float).eps
    z = z[np.lexsort((abs(z.imag), z.real))]
    real_indices = abs(z.imag) <= tol * abs(z)
    zr = z[real_indices].real
    if len(zr) == len(z):
        return np.array([], dtype=complex), zr
    z = z[~real_indices]
    zp = z[z.imag > 0]
    zn = z[z.imag < 0]
    if len(zp) != len(zn):
        raise ValueError("array contains a complex value with no matching conjugate")
    same_real = np.diff(zp.real) <= tol * abs(zp[:-1])
    diffs = np.diff(np.concatenate(([0], same_real, [0])))
    run_starts = np.nonzero(diffs > 0)[0]
    run_stops = np.nonzero(diffs < 0)[0]
    for start, stop in zip(run_starts, run_stops + 1):
        for chunk in (zp[start:stop], zn[start:stop]):
            chunk[...] = chunk[np.lexsort([abs(chunk.imag)])]
    if np.any(abs(zp - zn.conj()) > tol * abs(zn)):
        raise ValueError("array contains a complex value with no matching conjugate")
    return (zp + zn.conj()) / 2, zr


def _nearest_idx(fro, to, which):
    order = np.argsort(np.abs(fro - to))
    if which == "any":
        return order[0]
    mask = np.isreal(fro[order])
    if which == "complex":
        mask = ~mask
    return order[np.nonzero(mask)[0][0]]


def _single_sos(z, p):
    sos = np.zeros(6)
    b = np.real(np.poly(z)) if len(z) else np.ones(1)
    a = np.real(np.poly(p)) if len(p) else np.ones(1)
    sos[3 - len(b):3] = b
    sos[6 - len(a):6] = a
    return sos


def _zpk2sos_nearest(z, p, k):
    """scipy's zpk2sos with pairing="nearest" (digital): the poles closest to the unit circle
    go last, each paired with its nearest zeros; the gain goes into the first section."""
    p = np.concatenate((p, np.zeros(max(len(z) - len(p), 0))))
    z = np.concatenate((z, np.zeros(max(len(p) - len(z), 0))))
    n_sections = (max(len(p), len(z)) + 1) // 2
    if len(p) % 2 == 1:
        p = np.concatenate((p, [0.0]))
        z = np.concatenate((z, [0.0]))
    z = np.concatenate(_cplxreal(z))
    p = np.concatenate(_cplxreal(p))

    def idx_worst(v):
        return np.argmin(np.abs(1 - np.abs(v)))

    sos = np.zeros((n_sections, 6))
    for si in range(n_sections - 1, -1, -1):
        p1_idx = idx_worst(p)
        p1 = p[p1_idx]
        p = np.delete(p, p1_idx)
        if np.isreal(p1) and np.isreal(p).sum() == 0:
            z1_idx = _nearest_idx(z, p1, "real")
            z1 = z[z1_idx]
            z = np.delete(z, z1_idx)
            sos[si] = _single_sos([z1, 0], [p1, 0])
        elif (len(p) + 1 == len(z) and not np.isreal(p1) and np.isreal(p).sum() == 1
              and np.isreal(z).sum() == 1):
            z1_idx = _nearest_idx(z, p1, "complex")
            z1 = z[z1_idx]
            z = np.delete(z, z1_idx)
            sos[si] = _single_sos([z1, z1.conj()], [p1, p1.conj()])
        else:
            if np.isreal(p1):
                prealidx = np.flatnonzero(np.isreal(p))
                p2_idx = prealidx[idx_worst(p[prealidx])]
                p2 = p[p2_idx]
                p = np.delete(p, p2_idx)
            else:
                p2 = p1.conj()
            if len(z) > 0:
                z1_idx = _nearest_idx(z, p1, "any")
                z1 = z[z1_idx]
                z = np.delete(z, z1_idx)
                if not np.isreal(z1):
                    sos[si] = _single_sos([z1, z1.conj()], [p1, p2])
                elif len(z) > 0:
                    z2_idx = _nearest_idx(z, p1, "real")
                    z2 = z[z2_idx]
                    z = np.delete(z, z2_idx)
                    sos[si] = _single_sos([z1, z2], [p1, p2])
                else:
                    sos[si] = _single_sos([z1], [p1, p2])
            else:
                sos[si] = _single_sos([], [p1, p2])
    sos[0][:3] *= k
    return sos


# ------------------------------------------------------------------- first-order recurrences
class _Pole:
    """Precomputed powers for v_n = p v_(n-1) + g_n along the last axis (p real or complex)."""

    def __init__(self, p):
        self.p = complex(p) if isinstance(p, complex) or np.iscomplexobj(p) else float(p)
        self.cplx = isinstance(self.p, complex)
        r = abs(self.p)
        if r >= 1.0:
            raise ValueError(f"unstable or marginal pole {p!r} (|p| >= 1)")
        self.log_r = -math.log(r) if r > 0 else math.inf
        self._blocks = {}

    def block(self, n):
        """Block length, p^i and p^-i (i < L), and p^L for records of n samples."""
        L = n if self.log_r == 0 else int(min(n, _LOG_RANGE / self.log_r + 1))
        L = max(L, 1)
        got = self._blocks.get(L)
        if got is None:
            # p^i = p^(K j) p^m (i = K j + m): two short exponentials and an outer product
            K = max(1, int(math.isqrt(L)))
            J = -(-L // K)
            m = np.arange(K)
            j = np.arange(J) * K
            if self.cplx:
                lp = cmath.log(self.p)
                up = np.multiply.outer(np.exp(lp * j), np.exp(lp * m)).ravel()[:L]
                down = np.multiply.outer(np.exp(-lp * j), np.exp(-lp * m)).ravel()[:L]
                pL = cmath.exp(lp * L)
            else:
                sgn = -1.0 if self.p < 0 else 1.0
                lr = self.log_r
                up = np.multiply.outer(np.exp(-lr * j) * sgn ** (j % 2),
                                       np.exp(-lr * m) * sgn ** (m % 2)).ravel()[:L]
                down = np.multiply.outer(np.exp(lr * j) * sgn ** (j % 2),
                                         np.exp(lr * m) * sgn ** (m % 2)).ravel()[:L]
                pL = math.exp(-lr * L) * sgn ** (L % 2)
            got = (L, up, down, pL)
            self._blocks[L] = got
        return got

    def run(self, g, y0, out_coef=1.0, real=True):
        """out_coef * v for v_n = p v_(n-1) + g_n, v_(-1) = y0 (its real part if ``real``).

        ``g``: (..., n); ``y0``: scalar or (...) array. With a complex pole and ``out_coef`` c,
        returns Re(c v) (the real output of a conjugate pair is 2 Re(c v))."""
        lead = g.shape[:-1]
        y0 = np.broadcast_to(np.asarray(y0), lead)
        cplx = self.cplx or np.iscomplexobj(g) or np.iscomplexobj(y0)
        if self.p == 0:
            v = out_coef * g
        elif self.log_r > _LOG_RANGE / (_MIN_BLOCK - 1):     # fast pole: truncated response
            v = self._run_fir(g, y0, out_coef, complex if cplx else float)
        else:
            v = self._run_blocks(g, y0, out_coef, complex if cplx else float)
        return v.real if (real and np.iscomplexobj(v)) else v

    def _run_blocks(self, g, y0, out_coef, dt):
        n = g.shape[-1]
        lead = g.shape[:-1]
        L, up, down, pL = self.block(n)
        upc = self._blocks.get((L, out_coef))
        if upc is None:
            upc = self._blocks[(L, out_coef)] = up * out_coef
        nb = -(-n // L)
        G = np.empty(lead + (nb * L,), dtype=dt)
        G[..., :n] = g
        G[..., n:] = 0.0
        G = G.reshape(lead + (nb, L))
        np.multiply(G, down, out=G)
        np.cumsum(G, axis=-1, out=G)                          # local sums, zero state
        # carries: v at the end of each block, from the previous block's end
        p = self.p
        if nb == 1:
            if np.any(y0 != 0):
                G += (p * np.asarray(y0, dtype=dt))[..., None, None]
        else:
            ends = G[..., -1] * up[-1]                        # (..., nb) zero-state block ends
            carry = np.empty(lead + (nb,), dtype=dt)          # v_(b L - 1), entering block b
            if lead == ():                                    # one step per block
                c = dt(y0)
                ends = ends.tolist()
                for b in range(nb):
                    carry[b] = c
                    c = ends[b] + pL * c
            else:
                c = np.array(y0, dtype=dt)
                for b in range(nb):
                    carry[..., b] = c
                    c = ends[..., b] + pL * c
            carry *= p
            G += carry[..., None]
        G *= upc
        return G.reshape(lead + (nb * L,))[..., :n]

    def _run_fir(self, g, y0, out_coef, dt):
        n = g.shape[-1]
        K = int(_LOG_RANGE / self.log_r) + 1                  # |p|^K < e^-40
        v = g.astype(dt)
        pk = 1.0
        for j in range(1, min(K, n) + 1):
            pk = pk * self.p
            v[..., j:] += pk * g[..., :n - j]
        j = np.arange(min(K, n))
        v[..., :j.size] += np.asarray(y0, dtype=dt)[..., None] * self.p ** (j + 1)
        return out_coef * v


def _fir3(b, u, u0):
    """b0 u_n + b1 u_(n-1) + b2 u_(n-2) with u_(-1) = u_(-2) = u0."""
    out = b[0] * u
    n = u.shape[-1]
    for j in (1, 2):
        if b[j] != 0.0:
            out[..., j:] += b[j] * u[..., :n - j]
            out[..., :j] += b[j] * np.asarray(u0)[..., None]
    return out


class _Section:
    """One section b(z^-1) / a(z^-1) (len <= 3 each), as partial fractions or a cascade."""

    def __init__(self, b, a):
        b = np.asarray(b, dtype=float)
        a = np.asarray(a, dtype=float)
        if a[0] == 0:
            raise ValueError("a[0] must be nonzero")
        b = np.concatenate((b / a[0], np.zeros(3 - b.size)))
        a = np.concatenate((a / a[0], np.zeros(3 - a.size)))
        self.b, self.a = b, a
        self.dc = float(b.sum() / a.sum())
        a1, a2 = a[1], a[2]
        if a2 != 0.0:
            disc = a1 * a1 - 4.0 * a2
            if disc < 0:
                p1 = complex(-a1 / 2.0, math.sqrt(-disc) / 2.0)
                poles = [p1, p1.conjugate()]
            else:
                s = math.sqrt(disc)
                q = -(a1 + math.copysign(s, a1)) / 2.0
                poles = [q, a2 / q]
        elif a1 != 0.0:
            poles = [-a1]
        else:
            poles = []
        self.poles = poles
        self.pf = (len(poles) == 2 and isinstance(poles[0], complex)
                   and abs(poles[0].imag) >= 0.1 * (1.0 - abs(poles[0])))
        if self.pf:
            p1, p2 = poles
            self.q = b[2] / a2
            self.c = (b[0] * p1 * p1 + b[1] * p1 + b[2]) / (p1 * (p1 - p2))
            self.pole = _Pole(p1)
        else:
            self.stages = [_Pole(p) for p in poles]

    def run(self, u, u0):
        """Filter u (..., n) with the state of a constant past input u0 (scalar or (...))."""
        u0 = np.asarray(u0, dtype=float)
        if self.pf:
            p = self.poles[0]
            v0 = u0 / (1.0 - p)
            return self.q * u + self.pole.run(u, v0, 2.0 * self.c)
        y = _fir3(self.b, u, u0)
        level = u0 * float(self.b.sum())
        for j, st in enumerate(self.stages):
            level = level / (1.0 - st.p)
            y = st.run(y, level, real=(j == len(self.stages) - 1))
        return y


@functools.lru_cache(maxsize=256)
def _sections(sos_bytes, n_sections):
    sos = np.frombuffer(sos_bytes, dtype=float).reshape(n_sections, 6)
    return tuple(_Section(row[:3], row[3:]) for row in sos)


def _plan(sos):
    sos = np.ascontiguousarray(sos, dtype=float)
    if sos.ndim != 2 or sos.shape[1] != 6:
        raise ValueError("sos must have shape (n_sections, 6)")
    return _sections(sos.tobytes(), sos.shape[0])


def sosfilt_steady(sos, x, x0=None):
    """The cascade ``sos`` applied along the last axis of ``x``, started in the steady state of a
    constant past input ``x0`` (default: the first sample, as ``sosfilt(sos, x,
    zi=sosfilt_zi(sos) * x[..., :1])``)."""
    x = np.asarray(x, dtype=float)
    level = x[..., 0] if x0 is None else np.asarray(x0, dtype=float)
    y = x
    for sec in _plan(sos):
        y = sec.run(y, level)
        level = level * sec.dc
    return y


# ---------------------------------------------------------------------------- public filters
def _ext(x, n, padtype):
    if padtype == "odd":
        left = 2 * x[..., :1] - x[..., n:0:-1]
        right = 2 * x[..., -1:] - x[..., -2:-(n + 2):-1]
    elif padtype == "even":
        left = x[..., n:0:-1]
        right = x[..., -2:-(n + 2):-1]
    else:                                   # constant
        left = np.repeat(x[..., :1], n, axis=-1)
        right = np.repeat(x[..., -1:], n, axis=-1)
    return np.concatenate((left, x, right), axis=-1)


def sosfiltfilt(sos, x, axis: int = -1, padtype: str | None = "odd", padlen: int | None = None):
    """Zero-phase forward-backward filtering, as ``scipy.signal.sosfiltfilt``."""
    sos = np.asarray(sos, dtype=float)
    x = np.asarray(x, dtype=float)
    if padtype not in ("even", "odd", "constant", None):
        raise ValueError(f"Unknown value '{padtype}' given to padtype. "
                         "padtype must be 'even', 'odd', 'constant', or None.")
    n_sections = sos.shape[0]
    ntaps = 2 * n_sections + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    edge = 0 if padtype is None else (ntaps * 3 if padlen is None else int(padlen))
    xm = np.moveaxis(x, axis, -1)
    if xm.shape[-1] <= edge:
        raise ValueError(f"The length of the input vector x must be greater than padlen, "
                         f"which is {edge}.")
    ext = _ext(xm, edge, padtype) if (padtype is not None and edge > 0) else xm
    y = sosfilt_steady(sos, ext)
    y = sosfilt_steady(sos, y[..., ::-1])[..., ::-1]
    if edge > 0:
        y = y[..., edge:-edge]
    return np.moveaxis(np.ascontiguousarray(y), -1, axis)


@functools.lru_cache(maxsize=256)
def _section(b_bytes, a_bytes):
    return _Section(np.frombuffer(b_bytes, dtype=float), np.frombuffer(a_bytes, dtype=float))


def lfilter(b, a, x, axis: int = -1):
    """``scipy.signal.lfilter(b, a, x)`` (zero initial state) for len(a), len(b) <= 3."""
    b = np.trim_zeros(np.atleast_1d(np.asarray(b, dtype=float)), "b")
    a = np.trim_zeros(np.atleast_1d(np.asarray(a, dtype=float)), "b")
    if a.size == 0 or a[0] == 0:
        raise ValueError("a[0] must be nonzero")
    if b.size > 3 or a.size > 3:
        raise ValueError("lfilter here handles filters of order <= 2 (len(b), len(a) <= 3)")
    if b.size == 0:
        b = np.zeros(1)
    x = np.moveaxis(np.asarray(x, dtype=float), axis, -1)
    y = _section(b.tobytes(), a.tobytes()).run(x, 0.0)
    return np.moveaxis(y, -1, axis)
