"""Numbers read from users, checked in one place: finite, of the right kind, in range, and not
overflowing when combined.

Every number a user gives (a scenario, sweep, vehicle or job file, a pass file's header, a
command-line option, a sweep parameter) goes through :func:`number`, usually by the name of a
physical quantity in :data:`LIMITS`::

    >>> from scenarios import validate
    >>> validate.quantity(25.0, "Bridge.span_m", "span_m")
    25.0
    >>> validate.quantity(-3, "vehicle.toml: [bridge] span_m", "span_m")
    Traceback (most recent call last):
    ...
    scenarios.validate.InvalidNumber: vehicle.toml: [bridge] span_m must be a finite number in [1, 10000] m; got -3

The message always names where the number came from (``where``: the file and key, the option,
the parameter), what it must be (the kind and the allowed range with its unit) and what it got
(a TOML integer of 400 digits is shown by its length, not printed). :class:`InvalidNumber` is a
``ValueError``, so the command line reports it as ``vbi CMD: error: ...`` with exit status 2.

The ranges of :data:`LIMITS` are far wider than any real bridge, vehicle or sensor (a 10 km
span, a 10,000 t vehicle, 150 m/s): they are not a plausibility judgement, they keep every
number inside the range where the simulation and the estimator compute in floating point
(a vehicle mass of 1e300 kg or a bridge mass of 1e-300 kg overflowed to ZeroDivisionError and
OverflowError before, issue 13). Combinations are checked with :func:`finite_result` (a value
computed from checked inputs) and :func:`vehicle_dynamics` (the suspension's frequency and
damping ratio against the sampling rate, which the estimator's filters need).
"""

from __future__ import annotations

import dataclasses
import math
import numbers

__all__ = ["InvalidNumber", "Range", "LIMITS", "number", "quantity", "integer", "finite_result",
           "vehicle_dynamics", "show", "count_product", "VEHICLE_FREQUENCY_HZ",
           "VEHICLE_DAMPING_RATIO"]


class InvalidNumber(ValueError):
    """A number read from a user that is not what it must be (the message says where, what and
    what was got)."""


@dataclasses.dataclass(frozen=True)
class Range:
    """An allowed range: [lo, hi] with either end open or missing, a unit, integers only or not."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    unit: str = ""
    integer: bool = False

    def contains(self, v) -> bool:
        if self.lo is not None and (v <= self.lo if self.lo_open else v < self.lo):
            return False
        if self.hi is not None and (v >= self.hi if self.hi_open else v > self.hi):
            return False
        return True

    def text(self) -> str:
        """``a finite number in (0, 150] m/s``, ``an integer >= 1``, ``a finite number``."""
        kind = "an integer" if self.integer else "a finite number"
        unit = f" {self.unit}" if self.unit else ""
        fmt = _fmt_int if self.integer else _fmt
        if self.lo is not None and self.hi is not None:
            return (f"{kind} in {'(' if self.lo_open else '['}{fmt(self.lo)}, {fmt(self.hi)}"
                    f"{')' if self.hi_open else ']'}{unit}")
        if self.lo is not None:
            return f"{kind} {'>' if self.lo_open else '>='} {fmt(self.lo)}{unit}"
        if self.hi is not None:
            return f"{kind} {'<' if self.hi_open else '<='} {fmt(self.hi)}{unit}"
        return kind + (f" [{self.unit}]" if self.unit else "")


def _fmt_int(v: int) -> str:
    return {2**63 - 1: "2^63 - 1", -2**63: "-2^63"}.get(int(v), str(int(v)))


def _fmt(v: float) -> str:
    text = f"{v:g}"
    return str(int(v)) if "e" in text and float(v).is_integer() and abs(v) <= 1e6 else text


#: The allowed range of each physical quantity a user can give, by its name in the scenario
#: model (SI units). Wide on purpose (module docstring): they bound where the numerics hold.
LIMITS = {
    # the bridge (paper Table 3)
    "span_m": Range(1.0, 1e4, unit="m"),
    "flexural_rigidity_N_m2": Range(1e3, 1e20, unit="N m^2"),   # 1e18: a rigid bridge (tests)
    "mass_per_length_kg_m": Range(1.0, 1e6, unit="kg/m"),
    "damping_ratio": Range(0.0, 1.0, hi_open=True),
    "n_elements": Range(2, 2000, integer=True),
    # the vehicle (paper Table 2) and its passes
    "mass_kg": Range(1.0, 1e7, unit="kg"),
    # 1e-3: a suspension so soft the wheel passes the weight alone; 1e11: an unstable MuJoCo run
    "stiffness_N_m": Range(0.0, 1e12, lo_open=True, unit="N/m"),
    "damping_N_s_m": Range(0.0, 1e9, lo_open=True, unit="N s/m"),
    # the other vehicle models' fields (scenarios.vehicles; front_/rear_ share a range): the
    # same bounds; an axle down to 0.1 kg (the quarter car's limit of a massless wheel)
    "body_mass_kg": Range(1.0, 1e7, unit="kg"),
    "axle_mass_kg": Range(0.1, 1e7, unit="kg"),
    "pitch_inertia_kg_m2": Range(0.1, 1e10, unit="kg m^2"),
    "axle_to_cg_m": Range(0.0, 1e3, lo_open=True, unit="m"),
    "suspension_stiffness_N_m": Range(0.0, 1e12, lo_open=True, unit="N/m"),
    "tyre_stiffness_N_m": Range(0.0, 1e12, lo_open=True, unit="N/m"),
    "suspension_damping_N_s_m": Range(0.0, 1e9, unit="N s/m"),
    "tyre_damping_N_s_m": Range(0.0, 1e9, unit="N s/m"),
    "speed_m_s": Range(0.0, 150.0, lo_open=True, unit="m/s"),
    "added_mass_kg": Range(0.0, 1e7, unit="kg"),
    # the sensor
    "sampling_rate_hz": Range(1.0, 1e7, unit="Hz"),
    "noise_density_ug_rthz": Range(0.0, 1e6, unit="ug/sqrt(Hz)"),
    "noise_percent_rms": Range(0.0, 1000.0, unit="%"),
    "bias_m_s2": Range(-1e3, 1e3, unit="m/s^2"),
    "drift_m_s3": Range(-1e3, 1e3, unit="m/s^3"),
    "resolution_m_s2": Range(0.0, 100.0, unit="m/s^2"),
    "seed": Range(0, 2**63 - 1, integer=True),
    # the scenario
    "approach_length_m": Range(0.0, 1e4, unit="m"),
    "departure_length_m": Range(0.0, 1e4, unit="m"),
    "solver_step_s": Range(0.0, 1.0, lo_open=True, unit="s"),
    # field data: the vehicle file's bridge and what is known of it
    "start_m": Range(-1e7, 1e7, unit="m"),
    "bridge_frequency_hz": Range(0.01, 1e3, unit="Hz"),
    # a known damping ratio: measured bridges lie at 0.3-5 % (up to ~10 % with added dampers);
    # below 1e-4 the bridge's filter poles round to the unit circle ("unstable or marginal
    # pole" at 1e-300 before, issue 13)
    "bridge_damping_ratio": Range(1e-4, 0.5),
    "bridge_mass_kg": Range(1.0, 1e10, unit="kg"),
    # the paper estimator's initial state (--initial-*): the body's displacement from the static
    # equilibrium, its velocity and the road under the wheel at the first sample; far beyond a
    # real record's (mm, cm/s) and inside where the quadrature stays finite (1e300 overflowed
    # into class H and a profile of 2e291 m before, issue 13)
    "initial_displacement_m": Range(-1.0, 1.0, unit="m"),
    "initial_velocity_m_s": Range(-10.0, 10.0, unit="m/s"),
    "initial_roughness_m": Range(-1.0, 1.0, unit="m"),
    # the vehicle file's [timing]: delays of a fraction of a sample, their uncertainty
    "delay_s": Range(-1.0, 1.0, lo_open=True, hi_open=True, unit="s"),
    "timing_std_s": Range(0.0, 1.0, hi_open=True, unit="s"),
    # ISO 8608 roughness (paper eqs. 29-32)
    "n_waves": Range(1, 1_000_000, integer=True),
    "n_cycles_m": Range(0.0, 1e3, lo_open=True, unit="cycles/m"),
    "waviness": Range(0.0, 10.0),
    "gd_n0": Range(0.0, 100.0, lo_open=True, unit="m^3"),
}

#: The suspension's natural frequency sqrt(k_v / m) / 2 pi [Hz] and damping ratio
#: c_v / (2 sqrt(k_v m)) accepted for an estimate (a real vehicle's body mode: 1-3 Hz and
#: 0.1-0.5). Measured: both estimators compute finite profiles over the whole box (and well
#: beyond: 1e-4 to 600 Hz, 1e-7 to 1e8 at fs = 1 kHz); the degenerate values that failed
#: before (k_v or c_v of 1e-300 or 1e300: a filter pole at 1 or -1, a division by zero) lie
#: far outside it.
VEHICLE_FREQUENCY_HZ = Range(0.01, 200.0, unit="Hz")
VEHICLE_DAMPING_RATIO = Range(1e-4, 100.0)


def show(value) -> str:
    """``repr(value)``, except that a huge integer is described by its length (a 400-digit
    TOML integer would fill the message; past 4300 digits Python refuses to print it)."""
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        digits = int(value).bit_length() * 0.30103
        if digits > 30:
            return f"an integer of about {int(digits) + 1} digits"
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def number(value, where: str, rng: Range | None = None, **range_kw):
    """``value`` checked: a real number (not a bool), representable as a float, finite, inside
    ``rng`` (or the :class:`Range` built from ``range_kw``); returned as ``float`` (``int`` for
    an integer range).

    Parameters
    ----------
    value : object
        What the user gave.
    where : str
        Where it came from, for the message: ``"vehicle.toml: [vehicle] mass_kg"``, ``"--mass"``.
    rng : Range, optional
    """
    rng = rng if rng is not None else Range(**range_kw)
    need = rng.text()
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidNumber(f"{where} must be {need}; got {show(value)}")
    if rng.integer:
        if not isinstance(value, numbers.Integral):
            raise InvalidNumber(f"{where} must be {need}; got {show(value)}")
        out = int(value)
        if not rng.contains(out):
            raise InvalidNumber(f"{where} must be {need}; got {show(out)}")
        return out
    try:
        out = float(value)
    except OverflowError:
        raise InvalidNumber(f"{where} must be {need}; got {show(value)} (beyond the range of a "
                            f"float)") from None
    if not math.isfinite(out) or not rng.contains(out):
        raise InvalidNumber(f"{where} must be {need}; got {show(value)}")
    return out


def quantity(value, where: str, name: str):
    """:func:`number` with the range of the quantity ``name`` in :data:`LIMITS`."""
    return number(value, where, LIMITS[name])


def integer(value, where: str, lo=None, hi=None, unit: str = "") -> int:
    """An integer in [lo, hi] (a bool, a float such as 2.7 or 2.0, or a string is refused)."""
    return number(value, where, Range(lo, hi, unit=unit, integer=True))


def finite_result(value: float, where: str, inputs: str) -> float:
    """A value computed from checked inputs, checked finite (an overflow in the combination, e.g.
    a ratio of two extreme masses); ``inputs`` says what it was computed from."""
    try:
        out = float(value)
    except (OverflowError, TypeError, ValueError):
        out = math.nan
    if not math.isfinite(out):
        raise InvalidNumber(f"{where} computed from {inputs} is not a finite number ({show(value)})")
    return out


def vehicle_dynamics(where: str, mass_kg: float, stiffness_N_m: float, damping_N_s_m: float,
                     sampling_rate_hz: float | None = None) -> tuple[float, float]:
    """The suspension's natural frequency [Hz] and damping ratio for a (total) mass, checked
    against :data:`VEHICLE_FREQUENCY_HZ`, :data:`VEHICLE_DAMPING_RATIO` and, given the
    sampling rate, below half of it (a record cannot resolve a vehicle mode above Nyquist).
    """
    freq = finite_result(math.sqrt(stiffness_N_m / mass_kg) / (2 * math.pi), f"{where}: the vehicle "
                         "frequency", f"k_v = {stiffness_N_m:g} N/m and m = {mass_kg:g} kg")
    zeta = finite_result(damping_N_s_m / (2 * math.sqrt(stiffness_N_m * mass_kg)), f"{where}: the "
                         "vehicle damping ratio", f"c_v = {damping_N_s_m:g} N s/m, k_v and m")
    lo, hi = VEHICLE_FREQUENCY_HZ.lo, VEHICLE_FREQUENCY_HZ.hi
    nyquist = math.inf if sampling_rate_hz is None else 0.5 * sampling_rate_hz
    if not (lo <= freq <= hi and freq < nyquist):
        raise InvalidNumber(
            f"{where}: the vehicle frequency sqrt(k_v / m) / 2 pi = {freq:.4g} Hz (k_v = "
            f"{stiffness_N_m:g} N/m, m = {mass_kg:g} kg) must be in [{_fmt(lo)}, {_fmt(hi)}] Hz"
            + (f" and below the passes' Nyquist frequency {nyquist:g} Hz" if nyquist < hi else ""))
    if not VEHICLE_DAMPING_RATIO.contains(zeta):
        raise InvalidNumber(
            f"{where}: the vehicle damping ratio c_v / (2 sqrt(k_v m)) = {zeta:.4g} (c_v = "
            f"{damping_N_s_m:g} N s/m) must be in [{_fmt(VEHICLE_DAMPING_RATIO.lo)}, "
            f"{_fmt(VEHICLE_DAMPING_RATIO.hi)}]")
    return freq, zeta


def count_product(sizes: dict, where: str, limit: int) -> int:
    """The number of points of a Cartesian product of axes (``sizes``: axis -> count), computed
    exactly before anything is expanded, refused above ``limit`` with the count in the message."""
    total = 1
    for n in sizes.values():
        total *= int(n)
    if total > limit:
        def count(n):
            return f"{n:,}" if n < 10**15 else f"about 10^{len(str(n)) - 1}"
        axes = " x ".join(f"{k} {count(int(v)) if v >= 10**15 else v}" for k, v in sizes.items())
        raise InvalidNumber(f"{where}: {count(total)} runs ({axes}) exceed the limit of {limit:,} runs")
    return total
