"""High-order integration of sampled signals, vectorized (no Python loop per sample).

The estimator integrates accelerations twice and solves a first-order ODE on sampled data.
A plain trapezoidal rule has a relative error of about (w h)^2 / 12 at angular frequency w, which
at fs = 1 kHz leaves an err2 floor of about 0.5 % (docs/design.md). Here every signal is replaced,
interval by interval, by the Lagrange polynomial through ``order`` neighbouring samples (a
centred stencil, shifted at the ends), and the ODE

    y'(t) = -decay * y(t) + f(t)

is integrated exactly for that interpolant (exponential quadrature):

    y_{n+1} = exp(-decay h) y_n + h * sum_j w_j f_{s_n + j},

with weights w_j = int_0^1 exp(-decay h (1 - tau)) l_j(tau) dtau computed once by Gauss-Legendre
quadrature. The recurrence is a first-order linear filter, evaluated in blocks by scaled
cumulative sums (numpy only: importing scipy.signal costs more than the whole estimate), or, for
decay = 0, a plain cumulative sum. Its error is O(h^order) instead of O(h^2).

That holds for a signal that is smooth at the sampling's scale. A record that starts with a
step the sampling does not resolve (an acceleration at rest, then the road's slope a sample
later: 0, 1.26, 0.55, ... m/s^2) makes the first stencils' polynomial ring, and the error of the
first intervals stays in every later sample of the integral (a velocity offset, then a drift of
the displacement). The samples cannot say what happened between samples 0 and 1, so
``integrate(..., start=...)`` offers the two readings besides ``"smooth"``: ``"trapezoid"`` (the
signal went from sample 0 to sample 1 along a straight line) and ``"extrapolate"`` (it jumped
right after sample 0 to where the later samples' polynomial says); either keeps sample 0 out of
every later stencil, so the rest of the record is integrated as if it began at sample 1.
:func:`starts_with_jump` says whether a record starts so; the paper's estimator chooses among
the readings by its own consistency (``estimator.double_pass``).
"""

from __future__ import annotations

import functools
import math

import numpy as np

__all__ = ["integrate", "DEFAULT_ORDER", "starts_with_jump", "STARTS"]

#: How :func:`integrate` treats the first interval (see the module docstring).
STARTS = ("smooth", "trapezoid", "extrapolate")

#: :func:`starts_with_jump` flags a first sample whose departure from the polynomial through the next
#: ``order`` samples exceeds this many times the median such departure along the record (and
#: 1e-3 of the record's RMS, so that rounding on a smooth record is never a jump).
START_JUMP_RATIO = 30.0

#: Points per interpolating stencil (polynomial degree + 1). Even: centred on the interval.
DEFAULT_ORDER = 6


@functools.lru_cache(maxsize=64)
def _weights(order: int, decay_h: float) -> np.ndarray:
    """Weights (order, order): row = offset of the interval in its stencil, col = node."""
    tau, gw = np.polynomial.legendre.leggauss(order + 8)
    tau = 0.5 * (tau + 1.0)
    gw = 0.5 * gw
    kernel = np.exp(-decay_h * (1.0 - tau))
    nodes = np.arange(order, dtype=float)
    out = np.empty((order, order))
    for off in range(order - 1):                      # interval [off, off + 1] of the stencil
        s = tau + off
        for j in range(order):                        # Lagrange basis l_j at s (tiny loops)
            others = np.delete(nodes, j)
            lj = np.prod((s[:, None] - others) / (nodes[j] - others), axis=1)
            out[off, j] = np.sum(gw * kernel * lj)
    # the last row: the interval [-1, 0] before the stencil (the polynomial extrapolated one
    # interval back, for start="extrapolate"); no interval starts at the stencil's last node
    s = tau - 1.0
    for j in range(order):
        others = np.delete(nodes, j)
        lj = np.prod((s[:, None] - others) / (nodes[j] - others), axis=1)
        out[order - 1, j] = np.sum(gw * kernel * lj)
    return out


@functools.lru_cache(maxsize=None)
def _extrapolation_weights(order: int) -> np.ndarray:
    """Weights from nodes 1..order to node 0 (Lagrange, exact for degree order - 1)."""
    nodes = np.arange(1, order + 1, dtype=float)
    w = np.array([np.prod([(0.0 - nodes[m]) / (nodes[j] - nodes[m]) for m in range(order) if m != j])
                  for j in range(order)])
    w.flags.writeable = False
    return w


def starts_with_jump(f, order: int = DEFAULT_ORDER) -> bool:
    """Whether the record ``f`` starts with a step its sampling does not resolve.

    The polynomial through samples 1..order (degree order - 1) extrapolated to sample 0 misses
    it by r_0; the same extrapolation one sample back from every later stretch misses by r_k.
    A smooth start has |r_0| of the order of the r_k; a jump has |r_0| above
    :data:`START_JUMP_RATIO` times their median (and above 1e-3 of the record's RMS)."""
    f = np.asarray(f, dtype=float)
    order = int(order)
    if f.size < 4 * order or order < 2:
        return False
    w = _extrapolation_weights(order)
    # r_k = f_k - sum_j w_j f_(k+1+j), as order shifted slices (a matmul on the sliding
    # windows copied them first: 0.37 ms a record)
    n_res = f.size - order
    resid = f[:n_res].copy()
    for j in range(order):
        resid -= w[j] * f[1 + j:1 + j + n_res]
    typical = float(np.median(np.abs(resid[1:])))
    rms = float(np.sqrt(np.mean(f * f)))
    return bool(abs(resid[0]) > max(START_JUMP_RATIO * typical, 1e-3 * rms))


def integrate(f, dt: float, initial: float = 0.0, decay: float = 0.0,
              order: int = DEFAULT_ORDER, start: str = "smooth") -> np.ndarray:
    """Solve y' = -decay y + f(t) on samples of f at spacing ``dt`` with y(0) = ``initial``.

    Parameters
    ----------
    f : array_like
        Samples f(k dt), k = 0..N-1 (N >= order).
    dt : float
        Sample spacing [s] (> 0).
    initial : float
        y(0).
    decay : float
        Decay rate [1/s] (>= 0); 0 gives the plain integral y = initial + int f dt.
    order : int
        Stencil size of the local interpolant (2 = trapezoidal rule; default 6).
    start : {"smooth", "trapezoid", "extrapolate"}
        The first interval: like every other (``"smooth"``, the default), or, for a record that
        starts with an unresolved step (:func:`starts_with_jump`), by the trapezoidal rule or by
        the polynomial of samples 1..order extrapolated back, with sample 0 in no later stencil
        (see the module docstring).

    Returns
    -------
    ndarray
        y at the same N sample times.
    """
    f = np.asarray(f, dtype=float)
    n = f.size
    if not (isinstance(order, (int, np.integer)) and 2 <= order <= 12):
        raise ValueError(f"order must be an integer in [2, 12]; got {order!r}")
    if n < order:
        raise ValueError(f"need at least order = {order} samples; got {n}")
    if not dt > 0:
        raise ValueError(f"dt must be > 0; got {dt!r}")
    if not decay >= 0:
        raise ValueError(f"decay must be >= 0; got {decay!r}")
    if start not in STARTS:
        raise ValueError(f"start must be one of {STARTS}; got {start!r}")
    w = _weights(int(order), float(decay * dt))
    first = 1 if start != "smooth" and n > order + 1 else 0
    g = dt * _stencil_sums(f, w, _stencil_plan(n, int(order), first), order)
    if first and start == "trapezoid":    # interval 0: the trapezoidal rule with the decay
        w2 = _weights(2, float(decay * dt))
        g[0] = dt * (w2[0, 0] * f[0] + w2[0, 1] * f[1])
    y = np.empty(n)
    y[0] = initial
    if decay == 0.0:
        y[1:] = initial + np.cumsum(g)
    else:
        y[1:] = _first_order_filter(g, math.exp(-decay * dt), decay * dt, initial)
    return y


@functools.lru_cache(maxsize=64)
def _stencil_plan(n: int, order: int, first: int) -> tuple:
    """Where each of the n - 1 intervals takes its stencil: the interior run [lo, hi) of
    intervals whose stencil is centred on them (begin_i = i - (order / 2 - 1)), and for the few
    others (the edges) their stencil's first sample and the row of the weights; cached per
    record length, order and start (a sweep's records share them)."""
    intervals = np.arange(n - 1)
    begin = np.clip(intervals - (order // 2 - 1), first, n - order)
    offset = intervals - begin
    if first:
        offset[0] = order - 1             # interval 0 lies before its stencil: the extrapolation row
    mid = order // 2 - 1
    inner = np.flatnonzero((offset == mid) & (begin == intervals - mid))
    lo, hi = (int(inner[0]), int(inner[-1]) + 1) if inner.size else (0, 0)
    if inner.size != hi - lo:                 # not one run: gather everything
        lo = hi = 0
    edge = np.r_[0:lo, hi:n - 1]
    plan = (lo, hi, edge, begin[edge], offset[edge])
    for arr in plan[2:]:
        arr.flags.writeable = False
    return plan


def _stencil_sums(f, w, plan, order: int) -> np.ndarray:
    """sum_j w[offset_i, j] f[begin_i + j] for every interval i (:func:`_stencil_plan`): the
    edges' few intervals by gathering their stencils, the interior (one offset, begin_i = i -
    offset) as ``order`` shifted slices (a gather of the (N - 1) x order stencils cost 10 times
    more)."""
    lo, hi, edge, edge_begin, edge_offset = plan
    mid = order // 2 - 1
    g = np.empty(f.size - 1)
    if hi > lo:
        acc = w[mid, 0] * f[lo - mid:hi - mid]
        for j in range(1, order):
            acc += w[mid, j] * f[lo - mid + j:hi - mid + j]
        g[lo:hi] = acc
    if edge.size:
        stencil = f[edge_begin[:, None] + np.arange(order)[None, :]]
        g[edge] = np.einsum("ij,ij->i", stencil, w[edge_offset])
    return g


def _first_order_filter(g: np.ndarray, p: float, log_step: float, y0: float) -> np.ndarray:
    """y_n = p y_{n-1} + g_n (n = 0..N-1) with y_{-1} = y0, vectorized in blocks.

    Within a block y_{b+i} = p^(i+1) y_{b-1} + p^i sum_{k<=i} p^-k g_{b+k}; the block length keeps
    p^-k below e^40 so the scaled sums neither overflow nor lose precision to the scaling.
    """
    out = np.empty(g.size)
    block = int(max(1, min(4096, 40.0 / max(log_step, 1e-300))))
    prev = y0
    for start in range(0, g.size, block):          # a few blocks per record, not a loop per sample
        gb = g[start:start + block]
        i = np.arange(gb.size)
        scale = np.exp(-log_step * i)               # p^i
        yb = scale * (p * prev + np.cumsum(gb / scale))
        out[start:start + gb.size] = yb
        prev = yb[-1]
    return out
