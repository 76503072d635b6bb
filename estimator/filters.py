"""Butterworth band-pass design and IIR filtering without scipy.signal.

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

:func:`sosfiltfilt` can also run the sections compiled (``method="numba"``:
``estimator.filters_kernel``, scipy's own direct form, imported on first use), for processes
that have loaded numba already, where it is seven times faster.

Filtering is vectorized (no Python loop per sample). A second-order section with complex poles
p, conj(p) is split into partial fractions, y = q u + 2 Re(c v) with v_n = p v_(n-1) + u_n;
real or (nearly) repeated poles are kept in cascade form (the section's FIR numerator, then one
first-order recurrence per pole), where partial fractions would cancel. A first-order recurrence
is evaluated in blocks by scaled cumulative sums (within a block v_(b+i) = p^i (p v_(b-1) +
sum_(k<=i) p^-k u_(b+k))), the block length keeping |p|^-k below e^40; the carries from block to
block are a short scalar loop over the blocks. Very fast poles (|p| < e^-2.5) use the truncated
impulse response instead (its tail is below e^-40 of the leading term). The large temporaries
(the complex sums, the padded record and the sections' outputs in :func:`sosfiltfilt`) are
per-thread work arrays reused from call to call; results are always new arrays.
"""

from __future__ import annotations

import cmath
import functools
import math
import threading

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
    """coef * v for v_n = p v_(n-1) + g_n along the last axis (p real or complex), with the power
    tables of the block evaluation precomputed per block length.

    ``coef`` is the fixed output coefficient (2 c of a partial fraction, 1 in a cascade)."""

    def __init__(self, p, coef=1.0):
        self.p = complex(p) if isinstance(p, complex) or np.iscomplexobj(p) else float(p)
        self.cplx = isinstance(self.p, complex)
        self.coef = coef
        r = abs(self.p)
        if r >= 1.0:
            raise ValueError(f"unstable or marginal pole {p!r} (|p| >= 1)")
        self.log_r = -math.log(r) if r > 0 else math.inf
        self._blocks = {}

    def block(self, n):
        """(L, nb, p^-i, coef p^i, p^(L-1), p^L) for records of n samples: the block length L, the
        number of blocks nb = ceil(n / L) and the tables (i < L)."""
        L = max(1, int(min(n, _LOG_RANGE / self.log_r + 1)))
        got = self._blocks.get(L)
        if got is None:
            got = self._blocks[L] = self._powers(L)
        return (L, -(-n // L)) + got

    def _powers(self, L):
        """p^-i and coef p^i for i < L, p^(L-1) and p^L."""
        # p^i = p^(K j) p^m (i = K j + m): two short exponentials and an outer product
        K = max(1, int(math.isqrt(L)))
        J = -(-L // K)
        m = np.arange(K)
        j = np.arange(J) * K
        if self.cplx:
            lp = cmath.log(self.p)
            down = np.multiply.outer(np.exp(-lp * j), np.exp(-lp * m)).ravel()[:L]
            upc = np.multiply.outer(self.coef * np.exp(lp * j), np.exp(lp * m)).ravel()[:L]
            return down, upc, cmath.exp(lp * (L - 1)), cmath.exp(lp * L)
        sgn = -1.0 if self.p < 0 else 1.0
        lr = self.log_r
        sj, sm = sgn ** (j % 2), sgn ** (m % 2)
        down = np.multiply.outer(np.exp(lr * j) * sj, np.exp(lr * m) * sm).ravel()[:L]
        upc = np.multiply.outer(self.coef * np.exp(-lr * j) * sj, np.exp(-lr * m) * sm).ravel()[:L]
        return (down, upc, math.exp(-lr * (L - 1)) * sgn ** ((L - 1) % 2),
                math.exp(-lr * L) * sgn ** (L % 2))

    def run(self, g, y0=None, real=True, add_to=None):
        """coef * v for v_n = p v_(n-1) + g_n, v_(-1) = y0 (its real part if ``real``).

        ``g``: (..., n) array; ``y0``: None (zero state), a scalar or a (...) array. With a
        complex pole and coef = 2 c, the real part is the output of the conjugate pair. With
        ``add_to`` (an array of g's shape) the result is added to it in place and it is returned
        (no new array); otherwise a new array is returned."""
        cplx = self.cplx or g.dtype.kind == "c" or (y0 is not None and np.iscomplexobj(y0))
        dt = complex if cplx else float
        scratch = False
        if self.p == 0:
            v = self.coef * g
        elif self.log_r > _LOG_RANGE / (_MIN_BLOCK - 1):     # fast pole: truncated response
            v = self._run_fir(g, y0, dt)
        else:
            v = self._run_blocks(g, y0, dt)
            scratch = True
        if real and v.dtype.kind == "c":
            v = v.real
        if add_to is not None:
            add_to += v
            return add_to
        return v.copy() if scratch else v

    def _run_blocks(self, g, y0, dt):
        # v_(bL+i) = p^i (p V_(b-1) + sum_(k<=i) p^-k g_(bL+k)) in block b (V_(b-1): v at the end
        # of the previous block; V_(-1) = y0): scaled cumulative sums within blocks
        n = g.shape[-1]
        lead = g.shape[:-1]
        L, nb, down, upc, p_last, pL = self.block(n)
        G = _work("blocks", lead + (nb * L,), dt)
        Gb = G.reshape(lead + (nb, L))
        nf = n // L                         # full blocks (the last one may be partial)
        if nf:
            np.multiply(g[..., :nf * L].reshape(lead + (nf, L)), down, out=Gb[..., :nf, :])
        if nf < nb:
            r = n - nf * L
            np.multiply(g[..., nf * L:], down[:r], out=Gb[..., nf, :r])
            Gb[..., nf, r:] = 0.0
        if y0 is not None:                  # p y0 enters with the first sample (p^0 = 1)
            G[..., 0] += self.p * np.asarray(y0, dtype=dt)
        if nb > 1:
            # the carries, added to the first sample of each block before the cumulative sums:
            # V_b = E_b + p^L V_(b-1) (V_0 = E_0, with y0), where E_b = p^(L-1) sum_k p^-k g_(bL+k)
            # is block b's own end value from a zero state
            ends = Gb[..., :-1, :].sum(axis=-1) * p_last           # E_0 .. E_(nb-2)
            if lead == ():                                        # one scalar step per block
                c = 0.0
                carry = []
                for e in ends.tolist():
                    c = e + pL * c
                    carry.append(c)
                carry = np.array(carry, dtype=dt)
            else:
                carry = np.empty(lead + (nb - 1,), dtype=dt)
                c = ends[..., 0]
                carry[..., 0] = c
                for b in range(1, nb - 1):
                    c = ends[..., b] + pL * c
                    carry[..., b] = c
            Gb[..., 1:, 0] += self.p * carry
        np.cumsum(Gb, axis=-1, out=Gb)
        Gb *= upc
        return G[..., :n]                   # a view of the work buffer: run() consumes it

    def _run_fir(self, g, y0, dt):
        n = g.shape[-1]
        K = int(_LOG_RANGE / self.log_r) + 1                  # |p|^K < e^-40
        v = g.astype(dt)
        pk = 1.0
        for j in range(1, min(K, n) + 1):
            pk = pk * self.p
            v[..., j:] += pk * g[..., :n - j]
        if y0 is not None:
            j = np.arange(min(K, n))
            v[..., :j.size] += np.asarray(y0, dtype=dt)[..., None] * self.p ** (j + 1)
        return self.coef * v


#: Per-thread work arrays, kept between calls (the block evaluation's complex sums, the padded
#: record and the intermediate sections of :func:`sosfiltfilt`): fresh arrays of this size (up to
#: 256 KB for a padded 16k record) in every filter run made the allocator return the memory to
#: the system and fault it in again, which cost more than the filtering.
_WORK = threading.local()
#: Work arrays up to this many bytes are kept (larger ones are allocated per call).
_WORK_KEEP_BYTES = 1 << 22


def _work(name, shape, dt=float):
    """An uninitialized work array ``name`` of ``shape``, reused between calls in one thread: its
    contents must not outlive the caller, and one caller must not hold two of one name."""
    size = math.prod(shape)
    key = (name, dt)
    buf = getattr(_WORK, "bufs", None)
    if buf is None:
        buf = _WORK.bufs = {}
    arr = buf.get(key)
    if arr is None or arr.size < size:
        arr = np.empty(size, dtype=dt)
        if arr.nbytes <= _WORK_KEEP_BYTES:
            buf[key] = arr
    return arr[:size].reshape(shape)


def _fir3(b, u, u0):
    """b0 u_n + b1 u_(n-1) + b2 u_(n-2) with u_(-1) = u_(-2) = u0 (None: zero)."""
    out = b[0] * u
    n = u.shape[-1]
    for j in (1, 2):
        if b[j] != 0.0:
            out[..., j:] += b[j] * u[..., :n - j]
            if u0 is not None:
                out[..., :j] += b[j] * np.asarray(u0)[..., None]
    return out


class _Section:
    """One section b(z^-1) / a(z^-1) (len <= 3 each), as partial fractions or a cascade."""

    def __init__(self, b, a):
        b = [float(v) for v in b]
        a = [float(v) for v in a]
        if a[0] == 0:
            raise ValueError("a[0] must be nonzero")
        a0 = a[0]
        b = [v / a0 for v in b] + [0.0] * (3 - len(b))
        a = [v / a0 for v in a] + [0.0] * (3 - len(a))
        self.b, self.a = np.array(b), np.array(a)
        self.dc = sum(b) / sum(a)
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
            self.pole = _Pole(p1, 2.0 * self.c)
        else:
            self.stages = [_Pole(p) for p in poles]

    def run(self, u, u0=None, out=None):
        """Filter u (..., n) from the state of a constant past input u0 (scalar or (...); None:
        the zero state), into ``out`` if given (an array of u's shape that does not overlap u)."""
        if u0 is not None:
            u0 = np.asarray(u0, dtype=float)
        if self.pf:
            v0 = None if u0 is None else u0 / (1.0 - self.poles[0])
            return self.pole.run(u, v0, add_to=np.multiply(u, self.q, out=out))
        y = _fir3(self.b, u, u0)
        level = None if u0 is None else u0 * float(self.b.sum())
        for j, st in enumerate(self.stages):
            if level is not None:
                level = level / (1.0 - st.p)
            y = st.run(y, level, real=(j == len(self.stages) - 1))
        if out is None:
            return y
        out[...] = y
        return out


@functools.lru_cache(maxsize=256)
def _sections(sos_bytes, n_sections):
    sos = np.frombuffer(sos_bytes, dtype=float).reshape(n_sections, 6)
    return tuple(_Section(row[:3], row[3:]) for row in sos)


def _plan(sos):
    sos = np.ascontiguousarray(sos, dtype=float)
    if sos.ndim != 2 or sos.shape[1] != 6 or sos.shape[0] < 1:
        raise ValueError(f"sos must have shape (n_sections, 6) with n_sections >= 1; got {sos.shape}")
    return _sections(sos.tobytes(), sos.shape[0])


def _cascade(sections, x, level, bufs):
    """The sections applied in turn along the last axis of x, from the steady state of the
    constant past input ``level``; the outputs alternate between the two arrays ``bufs`` (of x's
    shape, neither overlapping x), and the one holding the result is returned."""
    y = x
    for k, sec in enumerate(sections):
        y = sec.run(y, level, out=bufs[k % 2])
        level = level * sec.dc
    return y


def sosfilt_steady(sos, x, x0=None):
    """The cascade ``sos`` applied along the last axis of ``x``, started in the steady state of a
    constant past input ``x0`` (default: the first sample, as ``sosfilt(sos, x,
    zi=sosfilt_zi(sos) * x[..., :1])``)."""
    x = np.asarray(x, dtype=float)
    level = x[..., 0] if x0 is None else np.asarray(x0, dtype=float)
    return _cascade(_plan(sos), x, level, (np.empty(x.shape), np.empty(x.shape)))


# ---------------------------------------------------------------------------- public filters
def _ext_into(x, n, padtype, out):
    """x (..., m) extended by n samples at either end (scipy's odd, even or constant padding),
    written into ``out`` (..., m + 2 n)."""
    m = x.shape[-1]
    out[..., n:n + m] = x
    if padtype == "odd":
        np.subtract(2 * x[..., :1], x[..., n:0:-1], out=out[..., :n])
        np.subtract(2 * x[..., -1:], x[..., -2:-(n + 2):-1], out=out[..., n + m:])
    elif padtype == "even":
        out[..., :n] = x[..., n:0:-1]
        out[..., n + m:] = x[..., -2:-(n + 2):-1]
    else:                                   # constant
        out[..., :n] = x[..., :1]
        out[..., n + m:] = x[..., -1:]
    return out


#: The backends of :func:`sosfiltfilt` (its ``method``).
FILTFILT_METHODS = ("numpy", "numba")


@functools.lru_cache(maxsize=None)
def _filtfilt_kernel():
    """``estimator.filters_kernel.filtfilt_rows``, imported on first use: numba's import and its
    first cached function cost about 0.4 s in a process that has not loaded numba already."""
    from .filters_kernel import filtfilt_rows
    return filtfilt_rows


@functools.lru_cache(maxsize=256)
def _coefficient_rows(sections):
    """b0 b1 b2 a1 a2 (a0 = 1) of each section, as the compiled kernel reads them."""
    rows = np.array([[*sec.b, sec.a[1], sec.a[2]] for sec in sections])
    rows.setflags(write=False)
    return rows


def sosfiltfilt(sos, x, axis: int = -1, padtype: str | None = "odd", padlen: int | None = None,
                method: str = "numpy"):
    """Zero-phase forward-backward filtering, as ``scipy.signal.sosfiltfilt``.

    ``method`` picks the backend: "numpy" (the recurrences of this module) or "numba" (the
    sections compiled in scipy's direct form, ``estimator.filters_kernel``: about seven times
    faster, 0.21 against 1.45 ms on two padded 8,000-sample rows, but numba's import and first
    call cost about 0.4 s in a process that has not loaded it; the suite's scoring uses it, as
    its processes run the engines, which load numba). Both equal scipy to the filter's
    conditioning (1e-11 of the peak on a 0.0008-0.98 band of order 4, where scipy with its
    sections in reverse order differs from scipy by 4e-12; 1e-12 on the 0.5-10 m band at
    0.01 m), and each other to the same."""
    if method not in FILTFILT_METHODS:
        raise ValueError(f"method must be one of {', '.join(map(repr, FILTFILT_METHODS))}; got {method!r}")
    sos = np.asarray(sos, dtype=float)
    x = np.asarray(x, dtype=float)
    if padtype not in ("even", "odd", "constant", None):
        raise ValueError(f"Unknown value '{padtype}' given to padtype. "
                         "padtype must be 'even', 'odd', 'constant', or None.")
    n_sections = sos.shape[0]
    ntaps = 2 * n_sections + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    # a negative padlen pads nothing, as in scipy
    edge = 0 if padtype is None else max(0, ntaps * 3 if padlen is None else int(padlen))
    xm = np.moveaxis(x, axis, -1)
    if xm.shape[-1] <= edge:
        raise ValueError(f"The length of the input vector x must be greater than padlen, "
                         f"which is {edge}.")
    sections = _plan(sos)
    shape = xm.shape[:-1] + (xm.shape[-1] + 2 * edge,)
    # three work arrays: the padded record, then the sections' outputs, each written into one
    # the running input does not use
    w0, w1, w2 = (_work(f"sosfiltfilt{k}", shape) for k in range(3))
    if method == "numba":                   # the padded rows, forward then backward
        ext = _ext_into(xm, edge, padtype, w0)
        _filtfilt_kernel()(_coefficient_rows(sections), ext.reshape(-1, shape[-1]),
                           w1.reshape(-1, shape[-1]))
        y = w1
    else:
        ext = _ext_into(xm, edge, padtype, w0) if edge > 0 else xm
        y = _cascade(sections, ext, ext[..., 0], (w1, w2))
        free = (w0, w2) if y is w1 else (w0, w1)
        y = _cascade(sections, y[..., ::-1], y[..., -1], free)[..., ::-1]
    if edge > 0:
        y = y[..., edge:-edge]
    return np.moveaxis(y.copy(), -1, axis)            # a copy: y is a view of a work array


def _trim_back(v):
    """``np.trim_zeros(v, "b")`` for a short 1-D array."""
    k = v.size
    while k and v[k - 1] == 0:
        k -= 1
    return v[:k]


@functools.lru_cache(maxsize=256)
def _section(b_bytes, a_bytes):
    b = _trim_back(np.frombuffer(b_bytes, dtype=float))
    a = _trim_back(np.frombuffer(a_bytes, dtype=float))
    if a.size == 0 or a[0] == 0:
        raise ValueError("a[0] must be nonzero")
    if b.size > 3 or a.size > 3:
        raise ValueError("lfilter here handles filters of order <= 2 (len(b), len(a) <= 3)")
    if b.size == 0:
        b = np.zeros(1)
    return _Section(b, a)


def lfilter(b, a, x, axis: int = -1, *, cache: bool = True):
    """``scipy.signal.lfilter(b, a, x)`` (zero initial state) for len(a), len(b) <= 3.

    Parameters
    ----------
    b, a : array_like
        Numerator and denominator coefficients (trailing zeros are ignored).
    x : array_like
        The input; filtered along ``axis``.
    axis : int
    cache : bool
        Keep the prepared filter (its poles and power tables) for later calls with the same
        coefficients (the default). ``False`` for filters used once, as in a parameter search,
        whose tables (two complex numbers per sample of x) would only take up memory.
    """
    prepare = _section if cache else _section.__wrapped__
    sec = prepare(np.atleast_1d(np.asarray(b, dtype=float)).tobytes(),
                  np.atleast_1d(np.asarray(a, dtype=float)).tobytes())
    x = np.asarray(x, dtype=float)
    if x.ndim > 1 and axis % x.ndim != x.ndim - 1:
        return np.moveaxis(sec.run(np.moveaxis(x, axis, -1)), -1, axis)
    return sec.run(x)
