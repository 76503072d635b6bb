"""The paper's double-pass mass-addition estimator (paper section 2.3, eqs. 26-28).

It works on recorded arrays only (accelerations, sampling rate, speed, vehicle parameters), so it
serves measured data as well as simulated; it never imports an engine.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .numerics import DEFAULT_ORDER, integrate

__all__ = ["DoublePassEstimator", "Estimate", "estimate_roughness"]


def _check_positive(name, value):
    if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value)
            and value > 0):
        raise ValueError(f"{name} must be a finite number > 0; got {value!r}")


def _check_acc(name, acc):
    arr = np.asarray(acc, dtype=float)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a one-dimensional array; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.argmax(~np.isfinite(arr)))
        raise ValueError(f"{name} must contain only finite samples; sample {bad} is {arr[bad]}")
    return arr


@dataclasses.dataclass
class Estimate:
    """The estimated roughness and the intermediate series of eqs. 26-28.

    Attributes
    ----------
    t : ndarray
        Sample times [s] (t_k = k / fs).
    x : ndarray
        Positions [m] of the wheel, x_k = start_position_m + v t_k.
    roughness : ndarray
        Estimated R(x_k) [m].
    ans1, ans2, rhs : ndarray
        The series of eqs. 26, 27 and the right-hand side of eq. 28 [N].
    displacement, velocity : tuple of ndarray
        u_1, u_2 [m] and v_1, v_2 [m/s] integrated from the accelerations.
    """

    t: np.ndarray
    x: np.ndarray
    roughness: np.ndarray
    ans1: np.ndarray
    ans2: np.ndarray
    rhs: np.ndarray
    displacement: tuple
    velocity: tuple


class DoublePassEstimator:
    """The paper's double-pass mass-addition method, faithful to eqs. 26-28.

    Parameters (scikit-learn style: set in the constructor, validated there)
    ----------
    mass_kg : float
        Vehicle mass m_v of the first pass [kg].
    stiffness_N_m, damping_N_s_m : float
        Suspension k_v [N/m] and c_v [N s/m].
    added_mass_ratio : float
        lambda = mass of the second pass / m_v, > 1 (paper: 1.1).
    integration_order : int
        Stencil size of the high-order quadrature (2 = trapezoidal; default 6), used for the
        double integration a -> v -> u and for the ODE of eq. 28.

    Notes
    -----
    Steps (paper section 2.3): integrate a_j -> v_j -> u_j from the given initial state; form
    ans1 = m a1 + c v1 + k u1 (eq. 26) and ans2 = lambda m a2 + c v2 + k u2 (eq. 27); combine
    rhs = ans1 - (ans2 - ans1) / (lambda - 1) (eq. 28); solve c_v v R' + k_v R = rhs, i.e.
    c_v dR/dt + k_v R = rhs in time, forward from R(x0). The ODE is solved by exponential
    quadrature of the interpolated rhs (exact for a polynomial rhs), not by Euler's method.
    """

    def __init__(self, mass_kg: float, stiffness_N_m: float, damping_N_s_m: float,
                 added_mass_ratio: float = 1.1, integration_order: int = DEFAULT_ORDER):
        _check_positive("mass_kg", mass_kg)
        _check_positive("stiffness_N_m", stiffness_N_m)
        _check_positive("damping_N_s_m", damping_N_s_m)
        if not (isinstance(added_mass_ratio, (int, float, np.floating)) and math.isfinite(added_mass_ratio)
                and added_mass_ratio > 1):
            raise ValueError(f"added_mass_ratio must be a finite number > 1 (the second pass is "
                             f"heavier); got {added_mass_ratio!r}")
        if not (isinstance(integration_order, (int, np.integer)) and 2 <= integration_order <= 12):
            raise ValueError(f"integration_order must be an integer in [2, 12]; got {integration_order!r}")
        self.mass_kg = float(mass_kg)
        self.stiffness_N_m = float(stiffness_N_m)
        self.damping_N_s_m = float(damping_N_s_m)
        self.added_mass_ratio = float(added_mass_ratio)
        self.integration_order = int(integration_order)

    def estimate(self, acc_1, acc_2, sampling_rate_hz: float, speed_m_s: float, *,
                 start_position_m: float = 0.0, initial_displacement_m=(0.0, 0.0),
                 initial_velocity_m_s=(0.0, 0.0), initial_roughness_m: float | None = None) -> Estimate:
        """Estimate R(x) from the accelerations of the two passes.

        Parameters
        ----------
        acc_1, acc_2 : array_like
            Vertical accelerations [m/s^2] of the passes with mass m_v and lambda m_v, gravity
            removed, sampled at the same instants relative to each pass's start (same length).
        sampling_rate_hz : float
            fs [Hz].
        speed_m_s : float
            Vehicle speed v [m/s], the same in both passes.
        start_position_m : float
            Wheel position x0 [m] at the first sample (e.g. -approach length).
        initial_displacement_m, initial_velocity_m_s : pair of float
            u_j(0) [m] and v_j(0) [m/s] of the two passes: the paper's known initial state.
        initial_roughness_m : float, optional
            R(x0); by default (lambda u_1(0) - u_2(0)) / (lambda - 1), which is R(x0) when both
            passes start in static equilibrium over the profile.
        """
        a1 = _check_acc("acc_1", acc_1)
        a2 = _check_acc("acc_2", acc_2)
        if a1.size != a2.size:
            raise ValueError(f"acc_1 and acc_2 must have the same length; got {a1.size} and {a2.size}")
        if a1.size < 2 * self.integration_order:
            raise ValueError(f"acc_1 needs at least {2 * self.integration_order} samples; got {a1.size}")
        _check_positive("sampling_rate_hz", sampling_rate_hz)
        _check_positive("speed_m_s", speed_m_s)
        u0 = [float(u) for u in initial_displacement_m]
        v0 = [float(u) for u in initial_velocity_m_s]
        if len(u0) != 2 or len(v0) != 2 or not all(map(math.isfinite, u0 + v0)):
            raise ValueError("initial_displacement_m and initial_velocity_m_s must be pairs of finite numbers")
        if not math.isfinite(start_position_m):
            raise ValueError(f"start_position_m must be finite; got {start_position_m!r}")

        dt = 1.0 / sampling_rate_hz
        m, k, c, lam = self.mass_kg, self.stiffness_N_m, self.damping_N_s_m, self.added_mass_ratio
        order = self.integration_order
        vel = (integrate(a1, dt, v0[0], order=order), integrate(a2, dt, v0[1], order=order))
        disp = (integrate(vel[0], dt, u0[0], order=order), integrate(vel[1], dt, u0[1], order=order))
        ans1 = m * a1 + c * vel[0] + k * disp[0]                     # eq. 26
        ans2 = lam * m * a2 + c * vel[1] + k * disp[1]               # eq. 27
        rhs = ans1 - (ans2 - ans1) / (lam - 1.0)                     # eq. 28, right-hand side
        if initial_roughness_m is None:
            initial_roughness_m = (lam * u0[0] - u0[1]) / (lam - 1.0)
        # eq. 28: c v dR/dx + k R = rhs  <=>  dR/dt = -(k / c) R + rhs / c
        rough = integrate(rhs / c, dt, float(initial_roughness_m), decay=k / c, order=order)
        t = np.arange(a1.size) * dt
        return Estimate(t=t, x=start_position_m + speed_m_s * t, roughness=rough, ans1=ans1,
                        ans2=ans2, rhs=rhs, displacement=disp, velocity=vel)


def estimate_roughness(acc_1, acc_2, sampling_rate_hz, speed_m_s, mass_kg, stiffness_N_m,
                       damping_N_s_m, added_mass_ratio=1.1, **kwargs) -> Estimate:
    """Functional form of :class:`DoublePassEstimator` (keyword arguments go to ``estimate``)."""
    order = kwargs.pop("integration_order", DEFAULT_ORDER)
    est = DoublePassEstimator(mass_kg, stiffness_N_m, damping_N_s_m, added_mass_ratio, order)
    return est.estimate(acc_1, acc_2, sampling_rate_hz, speed_m_s, **kwargs)
