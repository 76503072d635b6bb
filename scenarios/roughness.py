"""Road-surface roughness profiles R(x) with analytic slopes R'(x).

Every profile is a zero-mean function of the position x [m] along the road with a matching slope
function, so that engines can use the exact kinematics of the contact point
(paper eq. 24: d R(vt)/dt = v R'(vt)). Three kinds exist:

* ``harmonics``: R(x) = sum_i a_i cos(2 pi n_i x + phi_i) (paper eq. 29), built directly or by the
  ISO 8608 generator (paper eqs. 29-32);
* ``samples``: a measured profile, interpolated by a C2 cubic spline whose slope is its exact
  derivative;
* ``smooth``: R = 0.

Any of them can be given another **representation** (:meth:`Roughness.represented`), the way a
simulator other than the suite's feeds the profile to its vehicle: ``"analytic"`` (the default:
R and R' exactly) or ``"linear-backward"``: the height is the linear interpolant of R sampled
every ``spacing_m`` (on the grid x = i * spacing_m) and the slope is the backward difference
(R_lin(x) - R_lin(x - spacing_m)) / spacing_m. The second is what a simulator does that
interpolates the profile linearly and takes its rate as a backward difference over its time
step: R'(x) then lags by half the spacing, so the damper's input c w' reaches the vehicle half a
step late (issue 16; with spacing_m = v / fs, half a sample of the record).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

__all__ = ["Roughness", "ISO_CLASSES", "ISO_GD_N0", "iso_class_limits", "REPRESENTATIONS"]

#: How a profile is handed to the engines (see the module docstring).
REPRESENTATIONS = ("analytic", "linear-backward")

# ISO 8608's class table (paper Table 1) lives with the classifier in the estimator package,
# which works on measured profiles without this scenario model; the scenario model composes it.
from estimator.iso8608 import ISO_CLASSES, ISO_GD_N0, iso_class_limits  # noqa: E402
from estimator.iso8608 import check_class as _check_class  # noqa: E402


def _as_finite_1d(name: str, values: Any) -> np.ndarray:
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be a list of numbers; got {values!r:.60}") from None
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a one-dimensional array; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite values")
    return arr


#: kind -> (required keys, optional keys) of a roughness spec (besides ``kind``)
_SPEC_KEYS = {
    "smooth": ((), ()),
    "iso8608": (("roughness_class",), ("seed", "n_waves", "n_lower", "n_upper", "n_ref",
                                       "waviness", "gd_n0")),
    "harmonics": (("n", "amplitude", "phase"), ()),
    "samples": (("x", "h"), ()),
}


@dataclasses.dataclass(frozen=True, eq=False)
class Roughness:
    """A roughness profile R(x) [m] along the road, with its exact slope R'(x) [-].

    Build one with :meth:`iso8608`, :meth:`from_harmonics`, :meth:`from_samples` or
    :meth:`smooth`; do not call the constructor directly.

    Attributes
    ----------
    kind : str
        ``"harmonics"``, ``"samples"`` or ``"smooth"``.
    spec : dict
        The plain-data recipe that rebuilds the profile (saved in scenario files).
    """

    kind: str
    spec: dict
    _n: np.ndarray | None = dataclasses.field(default=None, repr=False)
    _coef: np.ndarray | None = dataclasses.field(default=None, repr=False)
    _spline: Any = dataclasses.field(default=None, repr=False)
    _spacing: float | None = dataclasses.field(default=None, repr=False)
    _onset: tuple | None = dataclasses.field(default=None, repr=False)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def smooth(cls) -> "Roughness":
        """A perfectly smooth surface, R(x) = 0."""
        return cls("smooth", {"kind": "smooth"})

    @classmethod
    def from_harmonics(cls, n, amplitude, phase) -> "Roughness":
        """R(x) = sum_i amplitude_i cos(2 pi n_i x + phase_i) (paper eq. 29).

        Parameters
        ----------
        n : array_like
            Spatial frequencies [cycles/m], all > 0.
        amplitude : array_like
            Amplitudes [m], same length as ``n``.
        phase : array_like
            Phases [rad], same length as ``n``.
        """
        n = _as_finite_1d("n", n)
        amplitude = _as_finite_1d("amplitude", amplitude)
        phase = _as_finite_1d("phase", phase)
        if not (n.size == amplitude.size == phase.size):
            raise ValueError(
                f"n, amplitude and phase must have the same length; got {n.size}, "
                f"{amplitude.size}, {phase.size}")
        if n.size == 0:
            raise ValueError("n must hold at least one spatial frequency")
        if np.any(n <= 0):
            raise ValueError("n must be > 0 cycles/m (a zero-mean profile has no constant term)")
        spec = {"kind": "harmonics", "n": n.tolist(), "amplitude": amplitude.tolist(),
                "phase": phase.tolist()}
        return cls("harmonics", spec, n, amplitude * np.exp(1j * phase))

    @classmethod
    def iso8608(cls, roughness_class: str = "C", seed: int = 0, *, n_waves: int = 1024,
                n_lower: float = 0.01, n_upper: float = 10.0, n_ref: float = 0.1,
                waviness: float = 2.0, gd_n0: float | None = None) -> "Roughness":
        """An ISO 8608 random profile by the harmonic superposition of paper eqs. 29-32.

        Parameters
        ----------
        roughness_class : {"A", ..., "H"}
            Road class; fixes Gd(n0) at the class's geometric mean (paper Table 1) unless
            ``gd_n0`` is given.
        seed : int
            Seed of the numpy Generator that draws the phases, uniform on [0, 2 pi).
        n_waves : int
            Number of harmonic waves N (paper: 1024).
        n_lower, n_upper : float
            Spatial-frequency limits n_l, n_u [cycles/m] (paper: 0.01 and 10).
        n_ref : float
            Reference spatial frequency n0 [cycles/m] (paper: 0.1).
        waviness : float
            PSD exponent w (paper: 2), Gd(n) = Gd(n0) (n/n0)^-w (eq. 30).
        gd_n0 : float, optional
            Gd(n0) [m^3], overriding the class.
        """
        from . import validate

        roughness_class = _check_class(roughness_class)
        seed = validate.quantity(seed, "seed", "seed")
        n_waves = validate.quantity(n_waves, "n_waves", "n_waves")
        n_lower = validate.quantity(n_lower, "n_lower", "n_cycles_m")
        n_upper = validate.quantity(n_upper, "n_upper", "n_cycles_m")
        if not n_lower < n_upper:
            raise ValueError(f"need 0 < n_lower < n_upper [cycles/m]; got {n_lower}, {n_upper}")
        n_ref = validate.quantity(n_ref, "n_ref", "n_cycles_m")
        waviness = validate.quantity(waviness, "waviness", "waviness")
        if gd_n0 is None:
            gd_n0 = ISO_GD_N0[roughness_class]
        gd_n0 = validate.quantity(gd_n0, "gd_n0", "gd_n0")
        rng = np.random.default_rng(seed)
        dn = (n_upper - n_lower) / n_waves                       # eq. 31
        # eq. 32 with i = 1..N, so that the band is (n_l, n_u] and n_i > 0
        n = n_lower + dn * np.arange(1, n_waves + 1)
        gd = gd_n0 * (n / n_ref) ** (-waviness)                  # eq. 30
        amplitude = np.sqrt(2.0 * gd * dn)                       # eq. 29
        phase = rng.uniform(0.0, 2.0 * np.pi, n_waves)
        out = cls.from_harmonics(n, amplitude, phase)
        spec = {"kind": "iso8608", "roughness_class": roughness_class, "seed": int(seed),
                "n_waves": int(n_waves), "n_lower": float(n_lower), "n_upper": float(n_upper),
                "n_ref": float(n_ref), "waviness": float(waviness), "gd_n0": float(gd_n0)}
        return dataclasses.replace(out, spec=spec)

    @classmethod
    def from_samples(cls, x, h) -> "Roughness":
        """A sampled (measured) profile, interpolated by a not-a-knot cubic spline.

        The slope is the spline's exact derivative, so R and R' are consistent. Outside the
        sampled range the profile is zero (with zero slope).

        Parameters
        ----------
        x : array_like
            Strictly increasing positions [m], at least 4.
        h : array_like
            Heights [m] at ``x``.
        """
        x = _as_finite_1d("x", x)
        h = _as_finite_1d("h", h)
        if x.size != h.size:
            raise ValueError(f"x and h must have the same length; got {x.size} and {h.size}")
        if x.size < 4:
            raise ValueError(f"x needs at least 4 samples; got {x.size}")
        if np.any(np.diff(x) <= 0):
            raise ValueError("x must be strictly increasing")
        from scipy import interpolate          # lazy: scipy's import dominates a CLI's start-up
        spline = interpolate.CubicSpline(x, h, bc_type="not-a-knot", extrapolate=False)
        spec = {"kind": "samples", "x": x.tolist(), "h": h.tolist()}
        return cls("samples", spec, _spline=spline)

    @classmethod
    def from_spec(cls, spec: dict) -> "Roughness":
        """Rebuild a profile from its :attr:`spec` (the inverse of ``r.spec``).

        A missing or unknown key is a ``ValueError`` naming it and the kind's keys."""
        if not isinstance(spec, dict):
            raise ValueError(f"a roughness spec must be a table; got {spec!r:.60}")
        spec = dict(spec)
        representation = spec.pop("representation", "analytic")
        spacing = spec.pop("spacing_m", None)
        if representation != "analytic" or spacing is not None:
            return cls.from_spec(spec).represented(representation, spacing)
        if "onset_m" in spec or "onset_length_m" in spec:
            if "onset_m" not in spec:
                raise ValueError("roughness onset_length_m needs onset_m (where the profile starts)")
            onset, length = spec.pop("onset_m"), spec.pop("onset_length_m", 0.0)
            return cls.from_spec(spec).with_onset(onset, length)
        kind = spec.pop("kind", None)
        keys = _SPEC_KEYS.get(kind) if isinstance(kind, str) else None
        if keys is None:
            raise ValueError(f"roughness kind must be smooth, iso8608, harmonics or samples; "
                             f"got {kind!r:.60}")
        required, optional = keys
        missing = [k for k in required if k not in spec]
        unknown = sorted(set(spec) - set(required) - set(optional))
        if missing or unknown:
            raise ValueError(f"kind = {kind!r}: " + "; ".join(
                ([f"missing {', '.join(missing)}"] if missing else [])
                + ([f"unknown keys {unknown}"] if unknown else []))
                + f" (keys: {', '.join(required + optional) or 'none'})")
        if kind == "smooth":
            return cls.smooth()
        if kind == "iso8608":
            cls_name = spec.pop("roughness_class")
            return cls.iso8608(cls_name, **spec)
        if kind == "harmonics":
            return cls.from_harmonics(spec["n"], spec["amplitude"], spec["phase"])
        return cls.from_samples(spec["x"], spec["h"])

    def represented(self, representation: str = "analytic", spacing_m: float | None = None
                    ) -> "Roughness":
        """This profile under another representation (see the module docstring).

        Parameters
        ----------
        representation : {"analytic", "linear-backward"}
            ``"linear-backward"``: height = linear interpolant of the samples R(i spacing_m),
            slope = backward difference of that interpolant over ``spacing_m``, which equals
            R'(x - spacing_m / 2) to second order (a lag of half the spacing).
        spacing_m : float
            Sample spacing [m] of ``"linear-backward"`` (e.g. v h for a simulator's step h).
        """
        if representation not in REPRESENTATIONS:
            raise ValueError(f"roughness representation must be one of {REPRESENTATIONS}; "
                             f"got {representation!r}")
        base = dataclasses.replace(self, _spacing=None, spec={
            k: v for k, v in self.spec.items() if k not in ("representation", "spacing_m")})
        if representation == "analytic":
            if spacing_m is not None:
                raise ValueError("roughness spacing_m applies to representation "
                                 "'linear-backward' only")
            return base
        if not (isinstance(spacing_m, (int, float)) and not isinstance(spacing_m, bool)
                and np.isfinite(spacing_m) and spacing_m > 0):
            raise ValueError(f"roughness spacing_m must be a finite number > 0 [m] for "
                             f"representation {representation!r}; got {spacing_m!r}")
        spec = dict(base.spec, representation=representation, spacing_m=float(spacing_m))
        return dataclasses.replace(base, spec=spec, _spacing=float(spacing_m))

    def with_onset(self, x_m: float, length_m: float = 0.0) -> "Roughness":
        """This profile flat (R = 0) before ``x_m`` [m] and blended in over ``length_m`` [m]:
        R_o(x) = s(x) (R(x) - R(x_m)), s a C1 smoothstep from 0 at x_m to 1 at x_m + length_m
        (a step for length 0), with the matching slope s' (R - R(x_m)) + s R'. Applied before
        any :meth:`represented` representation.
        """
        for name, value, low in (("onset_m", x_m, -math.inf), ("onset_length_m", length_m, 0.0)):
            if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                    and math.isfinite(value) and value >= low):
                raise ValueError(f"roughness {name} must be a finite number"
                                 f"{' >= 0' if low == 0 else ''} [m]; got {value!r}")
        if self._onset is not None:
            raise ValueError("the profile already has an onset")
        rep, spacing = self.representation, self._spacing
        base = self.represented("analytic")
        spec = dict(base.spec, onset_m=float(x_m), onset_length_m=float(length_m))
        out = dataclasses.replace(base, spec=spec, _onset=(float(x_m), float(length_m)))
        return out if rep == "analytic" else out.represented(rep, spacing)

    @property
    def representation(self) -> str:
        """``"analytic"`` or ``"linear-backward"`` (see :meth:`represented`)."""
        return "analytic" if self._spacing is None else "linear-backward"

    # ------------------------------------------------------------------ evaluation
    @property
    def n(self) -> np.ndarray | None:
        """Spatial frequencies [cycles/m] of a harmonic profile (None otherwise)."""
        return None if self._n is None else self._n.copy()

    @property
    def amplitude(self) -> np.ndarray | None:
        """Amplitudes [m] of a harmonic profile (None otherwise)."""
        return None if self._coef is None else np.abs(self._coef)

    @property
    def phase(self) -> np.ndarray | None:
        """Phases [rad] of a harmonic profile (None otherwise)."""
        return None if self._coef is None else np.angle(self._coef)

    def height(self, x, reuse_grid: bool = False) -> np.ndarray:
        """R(x) [m] at positions ``x`` [m] (any shape).

        ``reuse_grid``: read a uniform ``x`` off the last uniform grid this profile was
        evaluated on where its points are every s-th of that grid's (:class:`_GridEvaluations`;
        a run's scoring at the sensor samples, after the engine's steps), instead of a new
        transform: the two differ by the transform's own error, about 1e-11 of R. Off by
        default, so that a value never depends on what was evaluated before."""
        return self._evaluate(x, derivative=0, reuse_grid=reuse_grid)

    def slope(self, x) -> np.ndarray:
        """R'(x) = dR/dx [-] at positions ``x`` [m] (any shape), the exact derivative."""
        return self._evaluate(x, derivative=1)

    def height_and_slope(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Both R(x) [m] and R'(x) [-], sharing the work (one transform plan for both)."""
        return self._evaluate(x, (0, 1))

    def _evaluate(self, x, derivative, reuse_grid: bool = False):
        """R (``derivative`` 0), R' (1), or a tuple of both for ``derivative=(0, 1)``."""
        x = np.asarray(x, dtype=float)
        if (self._spacing is not None or self._onset is not None) and isinstance(derivative, tuple):
            return tuple(self._evaluate(x, d) for d in derivative)
        if self._spacing is not None:
            return self._linear_backward(x, derivative)
        if self._onset is not None:
            return self._with_onset(x, derivative)
        orders = derivative if isinstance(derivative, tuple) else (derivative,)
        if self.kind == "smooth":
            outs = [np.zeros_like(x) for _ in orders]
        elif self.kind == "samples":
            outs = [np.nan_to_num(self._spline(x, d), nan=0.0) for d in orders]
        else:
            coefs = [self._coef if d == 0 else self._coef * (2j * np.pi * self._n) for d in orders]
            flat = x.ravel()
            grid = _uniform_grid(flat)
            if grid is not None and flat.size * self._n.size > 20_000 and _uniform_grid(self._n):
                outs = _LAST_GRID.lookup(self._coef, orders, grid) if reuse_grid else None
                if outs is None:
                    outs = _harmonics_on_grid(self._n, coefs, *grid)
                    _LAST_GRID.keep(self._coef, orders, grid, outs)
            else:
                outs = [np.empty(flat.size) for _ in orders]
                step = max(1, 2_000_000 // self._n.size)
                for i in range(0, flat.size, step):   # chunks bound the memory, not a per-sample loop
                    e = np.exp(2j * np.pi * np.outer(flat[i:i + step], self._n))
                    for out, coef in zip(outs, coefs):
                        out[i:i + step] = (e @ coef).real
            outs = [o.reshape(x.shape) for o in outs]
        return tuple(outs) if isinstance(derivative, tuple) else outs[0]


    def _with_onset(self, x: np.ndarray, derivative: int) -> np.ndarray:
        """The profile with its onset (:meth:`with_onset`)."""
        x0, length = self._onset
        plain = dataclasses.replace(self, _onset=None)
        r0 = float(plain.height(np.array([x0]))[0])
        t = np.clip((x - x0) / length, 0.0, 1.0) if length > 0 else (x >= x0).astype(float)
        s = t * t * (3.0 - 2.0 * t)
        h = plain.height(x) - r0
        if derivative == 0:
            return s * h
        ds = 6.0 * t * (1.0 - t) / length if length > 0 else np.zeros_like(x)
        return ds * h + s * plain.slope(x)

    def _linear_backward(self, x: np.ndarray, derivative: int) -> np.ndarray:
        """The ``"linear-backward"`` representation: the linear interpolant of the exact profile
        sampled on x_i = i h, and for the slope its backward difference over h."""
        h = self._spacing
        exact = dataclasses.replace(self, _spacing=None)
        flat = x.ravel()
        if flat.size == 0:
            return np.zeros_like(x)
        lo = int(np.floor(flat.min() / h)) - 1
        hi = int(np.ceil(flat.max() / h)) + 1
        nodes = h * np.arange(lo, hi + 1)
        heights = exact.height(nodes)
        lin = lambda q: np.interp(q, nodes, heights)                  # noqa: E731
        out = lin(flat) if derivative == 0 else (lin(flat) - lin(flat - h)) / h
        return out.reshape(x.shape)


def _uniform_grid(v: np.ndarray):
    """(start, step, count) if ``v`` is uniformly spaced to rounding, else None."""
    if v.size < 3:
        return None
    step = (v[-1] - v[0]) / (v.size - 1)
    if step == 0 or np.max(np.abs(np.diff(v) - step)) > 1e-9 * max(abs(step), 1e-300):
        return None
    return float(v[0]), float(step), int(v.size)


class _GridEvaluations:
    """The last evaluation of a harmonic profile on a uniform grid, for the next request on a
    grid whose points are every s-th of its own (s = 1, 2, ...): an engine evaluates R and R' on
    its step grid, and the run's scoring then asks for R at the sensor samples, every
    ``substeps``-th step (a sweep run: 0.95 of its 15 ms). Read only on request
    (``Roughness.height(x, reuse_grid=True)``); the points must coincide within
    :data:`GRID_MATCH_M`; the values returned are copies of the kept ones."""

    def __init__(self):
        self._entry = None           # (coef, orders, grid, outs), replaced whole: thread-safe

    def keep(self, coef, orders, grid, outs) -> None:
        # the coefficient array itself is kept, so its id cannot be reused by another profile
        self._entry = (coef, tuple(orders), grid, [o.copy() for o in outs])

    def lookup(self, coef, orders, grid):
        entry = self._entry
        if entry is None or coef is not entry[0] or not set(orders) <= set(entry[1]):
            return None
        _, kept_orders, (x0, dx, count), outs = entry
        y0, dy, n = grid
        s = round(dy / dx)
        a = round((y0 - x0) / dx)
        if s < 1 or a < 0 or a + s * (n - 1) > count - 1:
            return None
        if abs(x0 + a * dx - y0) + (n - 1) * abs(s * dx - dy) > GRID_MATCH_M:
            return None
        rows = slice(a, a + s * (n - 1) + 1, s)
        return [outs[kept_orders.index(d)][rows].copy() for d in orders]


#: Largest distance [m] between a requested grid point and the kept one it is read from (R
#: moves by R' times it: below 1e-14 m on any ISO class).
GRID_MATCH_M = 1e-12
_LAST_GRID = _GridEvaluations()
_CZT_PLANS: dict = {}


def _czt_plan(size: int, m: int, dn_dx: float, n0_dx: float, w: complex):
    """A chirp z-transform plan of ``size`` harmonics onto ``m`` points and the block's phase
    ramp, kept across calls (a sweep's profiles share their wavenumbers and grid step: only
    the phases change), at most 16 of them."""
    key = (size, m, dn_dx, n0_dx)
    plan = _CZT_PLANS.get(key)
    if plan is None:
        from scipy import signal               # lazy: scipy's import dominates a CLI's start-up
        if len(_CZT_PLANS) >= 16:
            _CZT_PLANS.clear()
        plan = _CZT_PLANS[key] = (signal.CZT(size, m=m, w=w, a=1.0),
                                  np.exp(2j * np.pi * n0_dx * np.arange(m)))
    return plan


def _harmonics_on_grid(n: np.ndarray, coefs, x0: float, dx: float, count: int) -> list:
    """Re sum_i c_i exp(2 pi i n_i x_k) on x_k = x0 + k dx, for each coefficient vector of
    ``coefs``, by a chirp z-transform.

    With n_i = n_0 + i dn uniform, the sum is a chirp z-transform in k, O((N + K) log(N + K))
    instead of O(N K). Evaluated in blocks of x so that the chirp phase stays accurate; one
    transform plan serves every block of a size and every coefficient vector.
    """
    n0, dn, _ = _uniform_grid(n)
    outs = [np.empty(count) for _ in coefs]
    block = 4096
    w = np.exp(2j * np.pi * dn * dx)          # czt: z_k = sum_i c_i w^(i k) with a = 1
    for start in range(0, count, block):
        m = min(block, count - start)
        plan, tail = _czt_plan(n.size, m, dn * dx, n0 * dx, w)
        shift = np.exp(2j * np.pi * n * (x0 + start * dx))   # to the block's first point
        # every coefficient vector in one transform (rows of one batch of FFTs)
        block_values = (plan(np.stack([coef * shift for coef in coefs])) * tail).real
        for out, values in zip(outs, block_values):
            out[start:start + m] = values
    return outs
