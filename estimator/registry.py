"""The estimator registry: every roughness estimator behind one small interface.

A member declares its ``name``, the ``reference`` it implements and what it needs
(:class:`Needs`: passes, added masses, accelerometer channels, vehicle model, bridge knowledge,
constant speed, contacts), and implements one method, :meth:`Member.estimate`, on recorded
arrays:

    passes             list of dicts, one per pass: channel name -> acceleration [m/s^2]
    sampling_rate_hz   fs [Hz]
    positions_m        per pass, the reference contact's position at each sample [m]; or
    speeds_m_s and start_positions_m  constant speed and first position per pass
    masses_kg          per pass, the vehicle's total mass [kg] (its added mass included)
    vehicle            duck-typed like engines.VehicleSystem (see ``estimator.vehicle_model``),
                       or a sprung mass's (m, k, c); without added mass
    bridge             optional dict: span_m, frequency_hz, damping_ratio, mass_kg

It returns one :class:`ProfileResult`: the profile on a position grid [m], the wavelength band it
is meant for, a per-sample standard uncertainty (NaN where the method has none) and a status and
message as ``scipy.integrate.solve_ivp`` gives them. Input that does not meet the member's needs is
a :class:`NeedsNotMet` (a ``ValueError``) naming the argument, other bad input a ``ValueError``; a
method that fails on valid input returns status -1.

Members: :func:`names`, :func:`get`, :func:`describe`; new ones with :func:`register`. The paper's
estimator (``paper``) and the robust one (``robust``) are adapted here through their public
constructors and ``estimate``; the literature members live in their own modules
(``tikhonov``, ``contact_point``, ``kalman``, ``two_axle``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import ClassVar

import numpy as np

from .band import DEFAULT_BAND_M, check_band
from .vehicle_model import LinearModel

__all__ = ["Needs", "NeedsNotMet", "ProfileResult", "Recording", "Member", "SinglePassMember", "mean_on_grid", "register", "get", "names",
           "describe", "PASSES", "CHANNELS", "VEHICLE_MODELS", "BRIDGE_KNOWLEDGE"]

#: Passes a member needs: one (given more, see the member's ``passes`` option), exactly the first
#: two, or any number from two.
PASSES = (1, 2, "any")
#: Channels: the instrumented body's only, or the body's and the axles' (every channel of the
#: vehicle's sensors).
CHANNELS = ("body", "body+axles")
#: Vehicle model: the sprung-mass reading (m, k, c) of the body, or the full linear model.
VEHICLE_MODELS = ("sprung_mass", "linear")
#: Bridge knowledge, in increasing order: none; the span (where the deck is); and its first
#: frequency; its modes.
BRIDGE_KNOWLEDGE = ("none", "span", "f1", "modes")

#: status codes, as solve_ivp's: 0 success, 1 success with a caveat (the message), -1 failure
SUCCESS, CAVEAT, FAILED = 0, 1, -1


class NeedsNotMet(ValueError):
    """The data lack something the member needs (passes, masses, channels, contacts, a constant
    speed, bridge knowledge): the method does not apply to them, as opposed to input that is
    wrong (a plain ``ValueError``)."""


@dataclasses.dataclass(frozen=True)
class Needs:
    """What a member needs from the data (see the module constants for the allowed values)."""

    passes: object
    masses: bool
    channels: str
    vehicle: str
    bridge: str = "none"
    constant_speed: bool = False
    min_contacts: int = 1

    def __post_init__(self):
        for key, allowed in (("passes", PASSES), ("channels", CHANNELS),
                             ("vehicle", VEHICLE_MODELS), ("bridge", BRIDGE_KNOWLEDGE)):
            if getattr(self, key) not in allowed:
                raise ValueError(f"Needs.{key} must be one of {allowed}; got {getattr(self, key)!r}")

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass
class ProfileResult:
    """The result of :meth:`Member.estimate`.

    Attributes
    ----------
    estimator : str
        The member's name.
    x : ndarray
        Position grid [m] of the reference contact (the first pass's samples).
    roughness : ndarray
        Estimated profile R(x) [m] at full resolution; its offset and trend are unobservable for
        most members, so compare it through ``estimator.band_limit`` in ``band_m``.
    band_m : tuple
        (shortest, longest) wavelength [m] the estimate is meant for.
    std : ndarray
        Per-sample standard uncertainty [m] of ``band_limit(x, roughness, band_m)`` from the
        sensor noise, where the method has one; NaN otherwise.
    status : int
        0 success, 1 success with a caveat (see ``message``), -1 failure (``roughness`` NaN).
    message : str
    wall_s : float
        Wall time of the estimate [s].
    info : dict
        Member-specific extras (a regularization parameter, a fitted bridge, ...).
    """

    estimator: str
    x: np.ndarray
    roughness: np.ndarray
    band_m: tuple
    std: np.ndarray
    status: int = SUCCESS
    message: str = "ok"
    wall_s: float = float("nan")
    info: dict = dataclasses.field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status >= 0


@dataclasses.dataclass
class Recording:
    """Validated input of :meth:`Member.estimate` (built by :meth:`check`)."""

    channels: list
    x: list
    sampling_rate_hz: float
    masses_kg: np.ndarray | None
    vehicle: LinearModel | None
    bridge: dict
    speeds_m_s: np.ndarray
    constant_speed: list

    @property
    def n_passes(self) -> int:
        return len(self.channels)

    def model(self, j: int) -> LinearModel:
        """The vehicle of pass ``j``: the given one plus the pass's added mass on its body DOF
        (masses_kg[j] minus the vehicle's own total mass)."""
        if self.masses_kg is None:
            return self.vehicle
        return LinearModel.from_vehicle(self.vehicle, float(self.masses_kg[j]) - self.vehicle.total_mass_kg)

    @classmethod
    def check(cls, needs: Needs, passes, sampling_rate_hz, positions_m=None, speeds_m_s=None,
              start_positions_m=0.0, masses_kg=None, vehicle=None, bridge=None) -> "Recording":
        if isinstance(passes, dict) or not hasattr(passes, "__len__"):
            raise ValueError("passes must be a list with one dict (channel name -> acceleration) per pass")
        n = len(passes)
        need_n = 1 if needs.passes == 1 else 2
        if n < need_n:
            raise NeedsNotMet(f"passes: this estimator needs at least {need_n} passes; got {n}")
        if not (isinstance(sampling_rate_hz, (int, float, np.integer, np.floating))
                and math.isfinite(sampling_rate_hz) and sampling_rate_hz > 0):
            raise ValueError(f"sampling_rate_hz must be a finite number > 0; got {sampling_rate_hz!r}")
        fs = float(sampling_rate_hz)
        model = None
        if vehicle is None:
            raise ValueError("vehicle is required (a linear vehicle like engines.VehicleSystem, "
                             "or a sprung mass's (m, k, c))")
        model = LinearModel.from_vehicle(vehicle)
        if model.n_contacts < needs.min_contacts:
            raise NeedsNotMet(f"vehicle: this estimator needs a vehicle with at least "
                             f"{needs.min_contacts} contacts; it has {model.n_contacts}")
        chans = []
        for j, p in enumerate(passes):
            if not isinstance(p, dict):
                p = {model.primary: p}
            if not p:
                raise ValueError(f"passes[{j}] holds no channel")
            out = {}
            size = None
            for name, arr in p.items():
                a = np.asarray(arr, dtype=float)
                if a.ndim != 1 or a.size < 64:
                    raise ValueError(f"passes[{j}][{name!r}] must be a 1-D array of at least 64 samples; "
                                     f"got shape {a.shape}")
                if size is not None and a.size != size:
                    raise ValueError(f"passes[{j}]: every channel must have one length; "
                                     f"{name!r} has {a.size}, not {size}")
                if not np.all(np.isfinite(a)):
                    bad = int(np.argmax(~np.isfinite(a)))
                    raise ValueError(f"passes[{j}][{name!r}] must be finite; sample {bad} is {a[bad]}")
                size = a.size
                out[str(name)] = a
            if model.primary not in out:
                raise ValueError(f"passes[{j}] lacks the body channel {model.primary!r}; it has {sorted(out)}")
            if needs.channels == "body+axles":
                missing = sorted(set(model.sensors) - set(out))
                if missing:
                    raise NeedsNotMet(f"passes[{j}] lacks the channels {missing} this estimator needs "
                                     f"(it uses every channel of the vehicle: {sorted(model.sensors)})")
            chans.append(out)
        sizes = [next(iter(c.values())).size for c in chans]
        xs, speeds, constant = [], [], []
        if positions_m is not None:
            if len(positions_m) != n:
                raise ValueError(f"positions_m must hold one array per pass ({n}); got {len(positions_m)}")
            for j, p in enumerate(positions_m):
                x = np.asarray(p, dtype=float)
                if x.shape != (sizes[j],) or not np.all(np.isfinite(x)) or np.any(np.diff(x) <= 0):
                    raise ValueError(f"positions_m[{j}] must be finite, strictly increasing and as long "
                                     f"as its pass's channels ({sizes[j]})")
                xs.append(x)
        else:
            if speeds_m_s is None:
                raise ValueError("give positions_m (per pass) or speeds_m_s (and start_positions_m)")
            sp = _per_pass("speeds_m_s", speeds_m_s, n, positive=True)
            st = _per_pass("start_positions_m", start_positions_m, n, positive=False)
            # as RobustEstimator builds them, so either way gives the same grid
            xs = [st[j] + sp[j] * np.arange(sizes[j]) / fs for j in range(n)]
        for x in xs:
            dx = np.diff(x)
            mean = (x[-1] - x[0]) / (x.size - 1)
            speeds.append(mean * fs)
            constant.append(bool(np.max(np.abs(dx - mean)) <= 1e-6 * mean))
        if needs.constant_speed and not all(constant):
            bad = constant.index(False)
            raise NeedsNotMet(f"positions_m[{bad}]: this estimator needs a constant speed (the "
                             f"positions are not uniform in time)")
        masses = None
        if masses_kg is not None:
            masses = _per_pass("masses_kg", masses_kg, n, positive=True)
        elif needs.masses:
            raise NeedsNotMet("masses_kg is required (each pass's total vehicle mass [kg])")
        bridge = dict(bridge or {})
        unknown = set(bridge) - {"span_m", "frequency_hz", "damping_ratio", "mass_kg"}
        if unknown:
            raise ValueError(f"bridge: unknown keys {sorted(unknown)}; allowed: span_m, frequency_hz, "
                             f"damping_ratio, mass_kg")
        required = {"none": (), "span": ("span_m",), "f1": ("span_m", "frequency_hz"),
                    "modes": ("span_m", "frequency_hz")}[needs.bridge]
        missing = [k for k in required if bridge.get(k) is None]
        if missing:
            raise NeedsNotMet(f"bridge: this estimator needs {', '.join(missing)}")
        return cls(channels=chans, x=xs, sampling_rate_hz=fs, masses_kg=masses, vehicle=model,
                   bridge=bridge, speeds_m_s=np.array(speeds), constant_speed=constant)


def _per_pass(name, value, n, positive=True):
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1:
        arr = np.full(n, float(arr[0]))
    if arr.shape != (n,) or not np.all(np.isfinite(arr)) or (positive and np.any(arr <= 0)):
        raise ValueError(f"{name} must be a finite number{' > 0' if positive else ''} or one per "
                         f"pass ({n}); got {value!r}")
    return arr


class Member:
    """Base class of the registry's estimators: subclasses set ``name``, ``reference`` and
    ``needs`` and implement ``_estimate(recording) -> ProfileResult`` (``wall_s`` and the
    estimator's name are filled in here)."""

    name: ClassVar[str] = ""
    reference: ClassVar[str] = ""
    needs: Needs

    def __init__(self, band_m=DEFAULT_BAND_M):
        self.band_m = check_band(band_m)

    def estimate(self, passes, sampling_rate_hz, *, positions_m=None, speeds_m_s=None,
                 start_positions_m=0.0, masses_kg=None, vehicle=None, bridge=None) -> ProfileResult:
        """The profile from recorded passes (see the module docstring for the arguments)."""
        rec = Recording.check(self.needs, passes, sampling_rate_hz, positions_m, speeds_m_s,
                              start_positions_m, masses_kg, vehicle, bridge)
        start = time.perf_counter()
        try:
            out = self._estimate(rec)
            if not np.all(np.isfinite(out.roughness)):
                bad = int(np.argmax(~np.isfinite(out.roughness)))
                out = self._failed(rec, f"the estimate is not finite from x = {out.x[bad]:.4g} m")
        except np.linalg.LinAlgError as exc:
            out = self._failed(rec, f"{type(exc).__name__}: {exc}")
        out.estimator = self.name
        out.wall_s = time.perf_counter() - start
        return out

    def _estimate(self, rec: Recording) -> ProfileResult:      # pragma: no cover - abstract
        raise NotImplementedError

    def _failed(self, rec, message) -> ProfileResult:
        x = rec.x[0]
        return ProfileResult(self.name, x, np.full_like(x, np.nan), self.band_m,
                             np.full_like(x, np.nan), FAILED, message)

    def _result(self, x, roughness, std=None, status=SUCCESS, message="ok", **info) -> ProfileResult:
        x = np.asarray(x, dtype=float)
        std = np.full(x.shape, np.nan) if std is None else np.broadcast_to(np.asarray(std, float), x.shape).copy()
        return ProfileResult(self.name, x, np.asarray(roughness, dtype=float), self.band_m, std,
                             status, message, info=info)


class SinglePassMember(Member):
    """A member that estimates from one pass: ``passes="first"`` uses the first pass only,
    ``"mean"`` estimates every pass (each with its own mass) and averages them on the first
    pass's grid. Subclasses implement ``_estimate_pass(rec, j) -> ProfileResult``."""

    PASS_MODES = ("first", "mean")

    def __init__(self, band_m=DEFAULT_BAND_M, passes: str = "first"):
        super().__init__(band_m)
        if passes not in self.PASS_MODES:
            raise ValueError(f"passes must be one of {self.PASS_MODES}; got {passes!r}")
        self.passes = passes

    def _estimate(self, rec):
        idx = [0] if self.passes == "first" else list(range(rec.n_passes))
        outs = [self._estimate_pass(rec, j) for j in idx]
        if len(outs) == 1:
            return outs[0]
        grid = outs[0].x
        rough, var = mean_on_grid(grid, [(o.x, o.roughness, o.std ** 2) for o in outs])
        worst = min(outs, key=lambda o: o.status)
        info = {"passes": [o.info for o in outs]}
        return self._result(grid, rough, np.sqrt(var), worst.status,
                            "; ".join(dict.fromkeys(o.message for o in outs)), **info)

    def _estimate_pass(self, rec, j) -> ProfileResult:     # pragma: no cover - abstract
        raise NotImplementedError


def mean_on_grid(grid, series):
    """The mean of profiles ``(x_i, v_i, var_i)`` re-gridded onto ``grid`` [m] (8-point local
    Lagrange interpolation, ``estimator.interp``; each only within its own range), and the
    variance of that mean for independent errors: ``(mean, var)``. A grid point no profile
    covers is NaN."""
    from .interp import LagrangeInterpolator

    grid = np.asarray(grid, dtype=float)
    total = np.zeros_like(grid)
    total_var = np.zeros_like(grid)
    count = np.zeros_like(grid)
    for x, v, var in series:
        x = np.asarray(x, dtype=float)
        inside = (grid >= x[0] - 1e-9) & (grid <= x[-1] + 1e-9)
        if not inside.any():
            continue
        if x.size == grid.size and np.array_equal(x, grid):
            vi, wi = np.asarray(v, float), np.asarray(var, float)
        else:
            op = LagrangeInterpolator(x, grid[inside], 8)
            vi = np.full_like(grid, np.nan)
            wi = np.full_like(grid, np.nan)
            vi[inside] = op(np.asarray(v, float))
            wi[inside] = op(np.asarray(var, float))
        total[inside] += vi[inside]
        total_var[inside] += wi[inside]
        count[inside] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        return total / count, total_var / count ** 2


_REGISTRY: dict = {}


def register(cls):
    """Class decorator: add a :class:`Member` subclass to the registry under ``cls.name``."""
    if not (isinstance(cls, type) and issubclass(cls, Member) and cls.name):
        raise TypeError("register() takes a Member subclass with a name")
    if cls.name in _REGISTRY and _REGISTRY[cls.name] is not cls:
        raise ValueError(f"an estimator named {cls.name!r} is already registered")
    _REGISTRY[cls.name] = cls
    return cls


def names() -> list:
    """The registered estimators' names, in registration order."""
    return list(_REGISTRY)


def get(name: str, **options) -> Member:
    """A registered estimator by name, constructed with ``options``."""
    if name not in _REGISTRY:
        raise ValueError(f"estimator must be one of {', '.join(_REGISTRY)}; got {name!r}")
    return _REGISTRY[name](**options)


def describe() -> list:
    """One dict per member: name, reference and needs (of its default construction)."""
    return [{"name": n, "reference": c.reference, "needs": c().needs.as_dict()}
            for n, c in _REGISTRY.items()]


# ------------------------------------------------------------------------------------ adapters
@register
class PaperMember(Member):
    """The paper's double-pass mass-addition estimator (eqs. 26-28), as
    :class:`estimator.DoublePassEstimator` computes it, on the first two passes.

    The vehicle is read as a sprung mass (:meth:`LinearModel.sprung_mass`); each pass's body
    mass is its body mass plus the pass's added mass. The paper assumes the initial state known:
    by default both passes start at rest in static equilibrium (u = v = 0, the default R(x0)),
    or give ``initial_displacement_m`` and ``initial_velocity_m_s``.
    """

    name = "paper"
    reference = ("Using an instrumented vehicle to estimate surface roughness of a bridge (the "
                 "paper), eqs. 26-28: estimator.DoublePassEstimator")
    needs = Needs(passes=2, masses=True, channels="body", vehicle="sprung_mass", bridge="none",
                  constant_speed=True)

    def __init__(self, band_m=DEFAULT_BAND_M, integration_order=None,
                 initial_displacement_m=(0.0, 0.0), initial_velocity_m_s=(0.0, 0.0),
                 initial_roughness_m=None):
        super().__init__(band_m)
        self.integration_order = integration_order
        self.initial_displacement_m = tuple(initial_displacement_m)
        self.initial_velocity_m_s = tuple(initial_velocity_m_s)
        self.initial_roughness_m = initial_roughness_m

    def _estimate(self, rec):
        from .double_pass import DoublePassEstimator

        m, k, c = rec.vehicle.sprung_mass()
        base = rec.vehicle.total_mass_kg
        m1, m2 = (m + float(rec.masses_kg[j]) - base for j in (0, 1))
        v1, v2 = rec.speeds_m_s[:2]
        if abs(v1 - v2) > 1e-9 * v1:
            raise ValueError(f"speeds: the paper's estimator needs equal speeds; got {v1:.6g} and {v2:.6g} m/s")
        if not m2 > m1:
            raise ValueError(f"masses_kg: the paper's estimator needs the second pass heavier; got "
                             f"{rec.masses_kg[0]} and {rec.masses_kg[1]} kg")
        opts = {} if self.integration_order is None else {"integration_order": int(self.integration_order)}
        est = DoublePassEstimator(m1, k, c, m2 / m1, **opts)
        a1, a2 = (rec.channels[j][rec.vehicle.primary] for j in (0, 1))
        n = min(a1.size, a2.size)
        out = est.estimate(a1[:n], a2[:n], rec.sampling_rate_hz, float(v1),
                           start_position_m=float(rec.x[0][0]),
                           initial_displacement_m=self.initial_displacement_m,
                           initial_velocity_m_s=self.initial_velocity_m_s,
                           initial_roughness_m=self.initial_roughness_m)
        return self._result(rec.x[0][:n], out.roughness, added_mass_ratio=m2 / m1,
                            sprung_mass=(m1, k, c))


@register
class RobustMember(Member):
    """The robust multi-pass estimator (:class:`estimator.RobustEstimator`) on all passes.

    It needs the span (where the deck is) and takes f1, the damping ratio and the bridge mass
    from ``bridge`` when given. ``options`` go to its constructor (``bridge_model``,
    ``settle_m``, ...); ``band_m`` is the registry's.
    """

    name = "robust"
    reference = ("vbi-suite's robust multi-pass estimator (estimator/robust.py): the paper's "
                 "physics with unknown initial states, N passes and a fitted bridge term")
    needs = Needs(passes="any", masses=True, channels="body", vehicle="sprung_mass", bridge="span")

    def __init__(self, band_m=DEFAULT_BAND_M, **options):
        super().__init__(band_m)
        self.options = dict(options)

    def _estimate(self, rec):
        from .robust import RobustEstimator

        m, k, c = rec.vehicle.sprung_mass()
        base = rec.vehicle.total_mass_kg
        masses = [m + float(mj) - base for mj in rec.masses_kg]
        opts = {"bridge_frequency_hz": rec.bridge.get("frequency_hz"),
                "bridge_damping_ratio": rec.bridge.get("damping_ratio"),
                "bridge_mass_kg": rec.bridge.get("mass_kg"), **self.options, "band_m": self.band_m}
        est = RobustEstimator(k, c, float(rec.bridge["span_m"]), **opts)
        out = est.estimate([ch[rec.vehicle.primary] for ch in rec.channels], masses, None,
                           rec.sampling_rate_hz, positions_m=rec.x)
        return self._result(out.x, out.roughness, out.std_band, bridge=out.bridge,
                            noise_std_band=out.noise_std_band)
