"""The double-pass roughness estimator and its error metrics, on plain recorded arrays.

This package never imports an engine: it works on measured data as well as on simulated records.
"""

from .double_pass import DoublePassEstimator, Estimate, estimate_roughness
from .metrics import err1, err2, on_bridge, profile_errors
from .numerics import integrate

__all__ = ["DoublePassEstimator", "Estimate", "estimate_roughness", "err1", "err2", "on_bridge",
           "profile_errors", "integrate"]
