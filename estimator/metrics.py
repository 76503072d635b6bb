"""Error indicators of an estimated profile (paper section 3.2)."""

from __future__ import annotations

import numpy as np

__all__ = ["err1", "err2", "on_bridge", "profile_errors"]


def _pair(estimated, true):
    a = np.asarray(estimated, dtype=float)
    b = np.asarray(true, dtype=float)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f"estimated and true must be 1-D arrays of one length; got {a.shape} and {b.shape}")
    if a.size == 0:
        raise ValueError("estimated and true must hold at least one sample")
    return a, b


def err1(estimated, true, p: float = 2.0) -> float:
    """Minkowski distance (sum |a_i - b_i|^p)^(1/p) [m] (paper eq. 33, p = 2: Euclidean)."""
    if not p > 1:
        raise ValueError(f"p must be > 1 (paper eq. 33); got {p!r}")
    a, b = _pair(estimated, true)
    return float(np.sum(np.abs(a - b) ** p) ** (1.0 / p))


def err2(estimated, true) -> float:
    """Relative area difference sum |a_i - b_i| / sum |b_i| [fraction] (paper eq. 34)."""
    a, b = _pair(estimated, true)
    denom = np.sum(np.abs(b))
    if denom == 0:
        raise ValueError("err2 is undefined for an identically zero true profile (smooth bridge)")
    return float(np.sum(np.abs(a - b)) / denom)


def on_bridge(x, span_m: float) -> np.ndarray:
    """Boolean mask of the samples whose position x [m] lies on the bridge, 0 <= x <= L."""
    x = np.asarray(x, dtype=float)
    return (x >= 0.0) & (x <= span_m)


def profile_errors(x, estimated, true, span_m: float) -> dict:
    """err1 [m] and err2 [fraction] over the samples on the bridge span."""
    mask = on_bridge(x, span_m)
    if not mask.any():
        raise ValueError("no sample lies on the bridge (0 <= x <= span_m)")
    a = np.asarray(estimated)[mask]
    b = np.asarray(true)[mask]
    return {"err1": err1(a, b), "err2": err2(a, b) if np.any(b) else float("nan"),
            "n_samples": int(mask.sum())}
