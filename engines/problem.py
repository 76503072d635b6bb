"""The problem description every engine consumes: one pass of one scenario, discretised.

A :class:`Problem` is built once from a scenario and a pass index (:meth:`Problem.from_scenario`,
duck-typed on ``scenarios.Scenario``) and handed to an engine, as PyBaMM hands its discretised
model to a solver. It holds everything an engine needs and nothing it must derive itself:

* the vehicle as a linear system over named degrees of freedom (:class:`VehicleSystem`: mass,
  damping and stiffness matrices, the contact points with their offsets along the vehicle and
  their tyre (or, for the paper's massless wheel, suspension) spring-dampers, the accelerometers),
  with the pass's added mass already in it;
* each contact's trajectory x_k(t) and the roughness R and its slope R' under it
  (:meth:`Problem.contact_x`, :meth:`Problem.road`);
* the bridge as elements (length, EI and mass per length per element) and supports
  (:class:`BridgeSystem`);
* one gravity constant (:data:`GRAVITY`), one Rayleigh fit (:func:`rayleigh_coefficients`), one
  step rule (:meth:`Problem.substeps`).

Conventions (docs/design.md, "Physics conventions"): displacements upward, measured from the
static equilibrium on a flat rigid road. Contact k couples to the vehicle through a vector a_k
(the displacement of the spring's upper end is a_k . u); its massless contact point follows
w_k = u_b(x_k, t) + R(x_k); the spring-damper force is f_k = k_k (a_k . u - w_k) + c_k (a_k . u'
- w_k') and the force on the bridge, upward, F_k = -W_k + f_k, with W_k the static wheel load
(:meth:`VehicleSystem.static_loads`). For the paper's sprung mass this is eq. 6.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

__all__ = ["GRAVITY", "Contact", "VehicleSystem", "BridgeSystem", "Problem", "Trajectory",
           "rayleigh_coefficients", "DOF_KINDS", "combine_vehicles"]

#: Standard gravity [m/s^2]: the one constant every engine and the scenario model use.
GRAVITY = 9.81
#: Kinds of vehicle degrees of freedom: a vertical translation [m] or a rotation (pitch) [rad].
DOF_KINDS = ("translation", "rotation")


def rayleigh_coefficients(omega_1: float, omega_2: float, damping_ratio: float) -> tuple:
    """(alpha, beta) of Rayleigh damping C = alpha M + beta K with the ratio ``damping_ratio``
    in the two modes of circular frequencies ``omega_1`` and ``omega_2`` [rad/s].

    From 2 xi_j omega_j = alpha + beta omega_j^2 at j = 1, 2 (the paper assumes Rayleigh
    damping, eq. 9; every engine fits it to its own model's first two bending modes).
    """
    w1, w2, xi = float(omega_1), float(omega_2), float(damping_ratio)
    if not (w1 > 0 and w2 > 0 and math.isfinite(w1) and math.isfinite(w2)):
        raise ValueError(f"Rayleigh fit needs two finite frequencies > 0; got {omega_1}, {omega_2}")
    return 2.0 * xi * w1 * w2 / (w1 + w2), 2.0 * xi / (w1 + w2)


def _vector(name, value, n) -> tuple:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be {n} finite numbers (one per vehicle DOF); got {value!r}")
    return tuple(float(v) for v in arr)


@dataclasses.dataclass(frozen=True)
class Contact:
    """One wheel's contact with the road, through its tyre (or massless-wheel) spring-damper.

    Parameters
    ----------
    name : str
        The contact's label (``"wheel"``, ``"front"``, ...): its record channels carry it.
    coupling : tuple of float
        a_k: the spring's upper end moves by a_k . u (a unit vector for a spring on one DOF).
    offset_m : float
        Position along the vehicle relative to its reference point, positive forward [m]. The
        reference point is the first contact (offset 0); the others are behind it (< 0).
    stiffness_N_m, damping_N_s_m : float
        The spring-damper between the vehicle and the massless contact point.
    """

    name: str
    coupling: tuple
    offset_m: float
    stiffness_N_m: float
    damping_N_s_m: float

    def __post_init__(self):
        if not (isinstance(self.name, str) and self.name.replace("_", "").isalnum()):
            raise ValueError(f"Contact.name must be letters, digits and _; got {self.name!r}")
        for key in ("offset_m", "stiffness_N_m", "damping_N_s_m"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"contact {self.name!r}: {key} must be a finite number; got {value!r}")
        if not self.stiffness_N_m > 0:
            raise ValueError(f"contact {self.name!r}: stiffness_N_m must be > 0; got {self.stiffness_N_m}")
        if self.damping_N_s_m < 0:
            raise ValueError(f"contact {self.name!r}: damping_N_s_m must be >= 0; got {self.damping_N_s_m}")
        object.__setattr__(self, "coupling", tuple(float(v) for v in self.coupling))
        object.__setattr__(self, "offset_m", float(self.offset_m))

    @property
    def single_dof(self) -> int | None:
        """The DOF index when the contact's spring acts on one DOF with coefficient 1, else None."""
        a = np.asarray(self.coupling)
        nz = np.flatnonzero(a)
        return int(nz[0]) if nz.size == 1 and a[nz[0]] == 1.0 else None


@dataclasses.dataclass(frozen=True, eq=False)
class VehicleSystem:
    """A linear vehicle over named DOFs: M u'' + C u' + K u = -sum_k a_k f_k (see the module
    docstring), with u from the static equilibrium on a flat rigid road.

    Parameters
    ----------
    name : str
        The vehicle model's name (``"sprung_mass"``, ``"quarter_car"``, ...).
    dof_names, dof_kinds : tuple of str
        One per DOF; kinds from :data:`DOF_KINDS` (a translation feels gravity, a rotation not).
    mass, damping, stiffness : array_like
        M (symmetric positive definite), C and K (symmetric positive semi-definite) of the
        vehicle's own springs and dampers, the contacts' spring-dampers excluded [SI].
    contacts : tuple of Contact
        In order along the vehicle: the first is the reference point (offset 0).
    sensors : dict
        Accelerometer channel name -> coefficient vector s (the channel reads s . u'').
    primary_sensor : str
        The instrumented body's channel (``Record.acc``).
    body_dof : int
        The DOF that carries a pass's added mass (at the body's centre of gravity).
    """

    name: str
    dof_names: tuple
    dof_kinds: tuple
    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    contacts: tuple
    sensors: dict
    primary_sensor: str
    body_dof: int = 0

    def __post_init__(self):
        names = tuple(self.dof_names)
        n = len(names)
        if n == 0 or len(set(names)) != n:
            raise ValueError(f"vehicle {self.name!r}: dof_names must be distinct and non-empty; got {names}")
        kinds = tuple(self.dof_kinds)
        if len(kinds) != n or any(k not in DOF_KINDS for k in kinds):
            raise ValueError(f"vehicle {self.name!r}: dof_kinds must be one of {DOF_KINDS} per DOF; got {kinds}")
        object.__setattr__(self, "dof_names", names)
        object.__setattr__(self, "dof_kinds", kinds)
        for key in ("mass", "damping", "stiffness"):
            arr = np.array(getattr(self, key), dtype=float)
            if arr.shape != (n, n) or not np.all(np.isfinite(arr)):
                raise ValueError(f"vehicle {self.name!r}: {key} must be a finite {n} x {n} matrix; "
                                 f"got shape {arr.shape}")
            if np.max(np.abs(arr - arr.T), initial=0.0) > 1e-9 * max(1.0, np.max(np.abs(arr))):
                raise ValueError(f"vehicle {self.name!r}: {key} must be symmetric")
            arr = 0.5 * (arr + arr.T)
            lam = np.linalg.eigvalsh(arr)
            scale = max(1e-300, float(np.max(np.abs(lam))))
            if key == "mass" and lam.min() <= 1e-12 * scale:
                raise ValueError(f"vehicle {self.name!r}: the mass matrix must be positive definite "
                                 f"(eigenvalues {lam.tolist()})")
            if key != "mass" and lam.min() < -1e-9 * scale:
                raise ValueError(f"vehicle {self.name!r}: the {key} matrix must be positive "
                                 f"semi-definite (eigenvalues {lam.tolist()})")
            arr.setflags(write=False)
            object.__setattr__(self, key, arr)
        contacts = tuple(self.contacts)
        if not contacts or not all(isinstance(c, Contact) for c in contacts):
            raise ValueError(f"vehicle {self.name!r}: needs at least one Contact")
        if len({c.name for c in contacts}) != len(contacts):
            raise ValueError(f"vehicle {self.name!r}: contact names must be distinct")
        for c in contacts:
            _vector(f"contact {c.name!r} coupling", c.coupling, n)
        if contacts[0].offset_m != 0.0 or any(c.offset_m > 0.0 for c in contacts):
            raise ValueError(f"vehicle {self.name!r}: the first contact is the reference point "
                             f"(offset 0) and the others are behind it (offset <= 0)")
        object.__setattr__(self, "contacts", contacts)
        sensors = {str(k): _vector(f"sensor {k!r}", v, n) for k, v in dict(self.sensors).items()}
        if self.primary_sensor not in sensors:
            raise ValueError(f"vehicle {self.name!r}: primary_sensor {self.primary_sensor!r} is not "
                             f"among the sensors {sorted(sensors)}")
        object.__setattr__(self, "sensors", sensors)
        if not (isinstance(self.body_dof, (int, np.integer)) and 0 <= self.body_dof < n
                and kinds[self.body_dof] == "translation"):
            raise ValueError(f"vehicle {self.name!r}: body_dof must index a translation DOF; got {self.body_dof!r}")
        object.__setattr__(self, "body_dof", int(self.body_dof))
        lam = np.linalg.eigvalsh(self.stiffness_on_rigid_road)
        if lam.min() <= 1e-12 * max(1e-300, lam.max()):
            raise ValueError(f"vehicle {self.name!r}: it has no static equilibrium on the road "
                             f"(the stiffness with the contacts is singular: a DOF held by no spring)")

    # ------------------------------------------------------------------ derived
    @property
    def n_dof(self) -> int:
        return len(self.dof_names)

    @property
    def coupling_matrix(self) -> np.ndarray:
        """A: one row a_k per contact (n_contacts x n_dof)."""
        return np.array([c.coupling for c in self.contacts])

    @property
    def contact_stiffness(self) -> np.ndarray:
        return np.array([c.stiffness_N_m for c in self.contacts])

    @property
    def contact_damping(self) -> np.ndarray:
        return np.array([c.damping_N_s_m for c in self.contacts])

    @property
    def contact_offsets_m(self) -> np.ndarray:
        return np.array([c.offset_m for c in self.contacts])

    @property
    def length_m(self) -> float:
        """Distance from the first to the last contact [m]."""
        return float(-min(c.offset_m for c in self.contacts))

    @property
    def stiffness_on_rigid_road(self) -> np.ndarray:
        """K + A^T diag(k_k) A: the stiffness with every contact on a rigid road."""
        A = self.coupling_matrix
        return self.stiffness + A.T @ (self.contact_stiffness[:, None] * A)

    @property
    def damping_on_rigid_road(self) -> np.ndarray:
        A = self.coupling_matrix
        return self.damping + A.T @ (self.contact_damping[:, None] * A)

    @property
    def gravity_vector(self) -> np.ndarray:
        """r: the DOFs' motion in a unit rigid vertical translation (1 translations, 0 rotations)."""
        return np.array([1.0 if k == "translation" else 0.0 for k in self.dof_kinds])

    @property
    def total_mass_kg(self) -> float:
        r = self.gravity_vector
        return float(r @ self.mass @ r)

    def sensor_index(self, name: str) -> np.ndarray:
        return np.asarray(self.sensors[name])

    def static_deflection(self, gravity: float = GRAVITY) -> np.ndarray:
        """The DOFs' sag under gravity from the unloaded springs on a rigid flat road [m, rad]."""
        return np.linalg.solve(self.stiffness_on_rigid_road, -gravity * (self.mass @ self.gravity_vector))

    def static_loads(self, gravity: float = GRAVITY) -> np.ndarray:
        """W_k: the static load of each contact on a flat rigid road [N] (they sum to the weight)."""
        sag = self.static_deflection(gravity)
        return -self.contact_stiffness * (self.coupling_matrix @ sag)

    def with_added_mass(self, added_mass_kg: float) -> "VehicleSystem":
        """The same vehicle with ``added_mass_kg`` on :attr:`body_dof` (at the centre of gravity)."""
        if not (math.isfinite(added_mass_kg) and added_mass_kg >= 0):
            raise ValueError(f"added_mass_kg must be a finite number >= 0; got {added_mass_kg!r}")
        if added_mass_kg == 0:
            return self
        mass = np.array(self.mass)
        mass[self.body_dof, self.body_dof] += added_mass_kg
        return dataclasses.replace(self, mass=mass)

    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies [Hz] on a rigid road: eig(K + A^T k A, M), ascending."""
        import scipy.linalg
        lam = scipy.linalg.eigh(self.stiffness_on_rigid_road, self.mass, eigvals_only=True)
        return np.sqrt(np.clip(lam, 0.0, None)) / (2 * math.pi)

    def describe(self) -> dict:
        """Plain data for a record's meta and the text logs."""
        return {"name": self.name, "dofs": list(self.dof_names), "kinds": list(self.dof_kinds),
                "body_dof": self.dof_names[self.body_dof],
                "contacts": [{"name": c.name, "offset_m": c.offset_m, "stiffness_N_m": c.stiffness_N_m,
                              "damping_N_s_m": c.damping_N_s_m,
                              "dof": None if c.single_dof is None else self.dof_names[c.single_dof]}
                             for c in self.contacts],
                "total_mass_kg": self.total_mass_kg, "primary_sensor": self.primary_sensor,
                "sensors": sorted(self.sensors)}


@dataclasses.dataclass(frozen=True, eq=False)
class BridgeSystem:
    """The bridge as finite elements and supports.

    Attributes
    ----------
    span_m : float
        Length of the deck from the first to the last support [m].
    element_length_m, element_EI_N_m2, element_mass_kg_m : ndarray
        Per element, left to right.
    support_x_m : ndarray
        Support positions [m] (today: both ends).
    support_vertical_N_m, support_rotational_N_m_rad : ndarray
        Support stiffnesses (inf = rigid; 0 = free).
    damping_ratio : float
        Rayleigh ratio in modes 1 and 2.
    """

    span_m: float
    element_length_m: np.ndarray
    element_EI_N_m2: np.ndarray
    element_mass_kg_m: np.ndarray
    support_x_m: np.ndarray
    support_vertical_N_m: np.ndarray
    support_rotational_N_m_rad: np.ndarray
    damping_ratio: float

    @classmethod
    def from_bridge(cls, bridge, stiffness_factor: float = 1.0) -> "BridgeSystem":
        """The FE description of ``bridge`` (``scenarios.Bridge``): nodes at every support and
        damage edge, and between them equal elements no longer than span / n_elements (the
        paper's span: n_elements equal elements); every element's EI times
        ``stiffness_factor`` (a pass's temperature effect) and times (1 - loss) where a damage
        stretch covers its middle."""
        span = float(bridge.span_m)
        supports = tuple(getattr(bridge, "support_x_m", (0.0, span)))
        damage = tuple(getattr(bridge, "damage", ()))
        breaks = sorted({0.0, span, *supports, *(v for d in damage for v in d[:2])})
        target = span / int(bridge.n_elements)
        edges = [0.0]
        for a, b in zip(breaks[:-1], breaks[1:]):
            n = max(1, int(math.ceil((b - a) / target - 1e-9)))
            edges += list(a + (b - a) * np.arange(1, n + 1) / n)
        edges = np.array(edges)
        edges[-1] = span
        lengths = np.diff(edges)
        mid = 0.5 * (edges[:-1] + edges[1:])
        ei = np.full(lengths.size, float(bridge.flexural_rigidity_N_m2) * float(stiffness_factor))
        for a, b, loss in damage:
            ei[(mid > a) & (mid < b)] *= 1.0 - loss
        n_sup = len(supports)
        vertical = getattr(bridge, "support_vertical_N_m", None) or (np.inf,) * n_sup
        rotational = getattr(bridge, "support_rotational_N_m_rad", None) or (0.0,) * n_sup
        return cls(span_m=span, element_length_m=lengths, element_EI_N_m2=ei,
                   element_mass_kg_m=np.full(lengths.size, float(bridge.mass_per_length_kg_m)),
                   support_x_m=np.array(supports, dtype=float),
                   support_vertical_N_m=np.array(vertical, dtype=float),
                   support_rotational_N_m_rad=np.array(rotational, dtype=float),
                   damping_ratio=float(bridge.damping_ratio))

    @property
    def n_elements(self) -> int:
        return int(self.element_length_m.size)

    @property
    def node_x(self) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(self.element_length_m)])

    @property
    def span_midpoints_m(self) -> np.ndarray:
        """The middle of each span (between consecutive supports) [m]."""
        x = np.asarray(self.support_x_m, dtype=float)
        return 0.5 * (x[:-1] + x[1:])

    @property
    def is_simply_supported_uniform(self) -> bool:
        """One span, pinned rigidly at both ends, uniform EI and mass, equal elements."""
        return (self.support_x_m.size == 2 and np.all(np.isinf(self.support_vertical_N_m))
                and np.all(self.support_rotational_N_m_rad == 0.0)
                and np.ptp(self.element_EI_N_m2) == 0 and np.ptp(self.element_mass_kg_m) == 0
                and np.ptp(self.element_length_m) <= 1e-12 * self.span_m)


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """A vehicle's forward motion: its reference point (first contact) at ``start_m`` at t = 0,
    then constant speed, constant acceleration, or a speed profile.

    Parameters
    ----------
    start_m : float
        Position at t = 0 [m].
    speed_m_s : float
        Speed at t = 0 [m/s] (> 0).
    acceleration_m_s2 : float
        Constant acceleration [m/s^2] (0: constant speed); ignored with a profile.
    profile : tuple of (x_m, v_m_s), optional
        Speeds at increasing positions: constant acceleration in time between them (v^2 linear
        in x), constant speed before the first and after the last.
    """

    start_m: float
    speed_m_s: float
    acceleration_m_s2: float = 0.0
    profile: tuple = ()

    def __post_init__(self):
        object.__setattr__(self, "profile", tuple((float(a), float(b)) for a, b in self.profile))
        if self.profile:
            xs = [a for a, _ in self.profile]
            if any(b <= a for a, b in zip(xs, xs[1:])) or any(v <= 0 for _, v in self.profile):
                raise ValueError(f"a speed profile needs increasing positions and speeds > 0; got {self.profile}")
        if not self.speed_m_s > 0:
            raise ValueError(f"speed_m_s must be > 0; got {self.speed_m_s}")

    @property
    def is_uniform(self) -> bool:
        return not self.profile and self.acceleration_m_s2 == 0.0

    def _segments(self):
        """(t_start, x_start, v_start, a) of each constant-acceleration segment, in time order."""
        if not self.profile:
            return [(0.0, self.start_m, self.speed_m_s, self.acceleration_m_s2)]
        pts = [(x, v) for x, v in self.profile if x > self.start_m]
        v0 = self.speed_m_s
        if self.profile[0][0] < self.start_m:     # the start lies inside the profile
            v0 = float(np.sqrt(np.interp(self.start_m, [a for a, _ in self.profile],
                                         [b * b for _, b in self.profile])))
        segs, t, x, v = [], 0.0, self.start_m, v0
        for xb, vb in pts:
            a = (vb * vb - v * v) / (2.0 * (xb - x))
            segs.append((t, x, v, a))
            t += 2.0 * (xb - x) / (v + vb)
            x, v = xb, vb
        segs.append((t, x, v, 0.0))
        return segs

    def x(self, t) -> np.ndarray:
        """Position [m] at times ``t`` [s]."""
        return self._evaluate(np.asarray(t, dtype=float))[0]

    def v(self, t) -> np.ndarray:
        """Speed [m/s] at times ``t`` [s]."""
        return self._evaluate(np.asarray(t, dtype=float))[1]

    def _evaluate(self, t):
        x = np.empty_like(t)
        v = np.empty_like(t)
        segs = self._segments()
        starts = np.array([s_[0] for s_ in segs])
        which = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(segs) - 1)
        for i, (t0, x0, v0, a) in enumerate(segs):
            sel = which == i
            dt = t[sel] - t0
            x[sel] = x0 + v0 * dt + 0.5 * a * dt * dt
            v[sel] = v0 + a * dt
        if np.any(v <= 0):
            raise ValueError("the vehicle stops (its speed reaches 0) before the end of the pass")
        return x, v

    def time_at(self, x_target: float) -> float:
        """The time [s] at which the position is ``x_target`` (>= start)."""
        for t0, x0, v0, a in reversed(self._segments()):
            if x_target >= x0:
                d = x_target - x0
                if a == 0.0:
                    return t0 + d / v0
                disc = v0 * v0 + 2.0 * a * d
                if disc <= 0:
                    raise ValueError("the vehicle stops (its speed reaches 0) before the end of the pass")
                return t0 + (math.sqrt(disc) - v0) / a
        return 0.0


def _vehicle_system(vehicle, added_mass_kg: float) -> "VehicleSystem":
    """``vehicle.system().with_added_mass(added_mass_kg)``, kept for the vehicle models that are
    hashable values (frozen dataclasses): a sweep builds thousands of problems of a few vehicles,
    and the checks of a system's matrices (eigenvalues) cost more than the rest of a problem."""
    try:
        hash(vehicle)
    except TypeError:                    # unhashable: built each time
        return vehicle.system().with_added_mass(added_mass_kg)
    return _cached_vehicle_system(vehicle, added_mass_kg)


@functools.lru_cache(maxsize=64)
def _cached_vehicle_system(vehicle, added_mass_kg: float) -> "VehicleSystem":
    return vehicle.system().with_added_mass(added_mass_kg)


def combine_vehicles(systems, names) -> "VehicleSystem":
    """One ``VehicleSystem`` of several vehicles on the road at once: block-diagonal matrices,
    the first vehicle's DOFs, contacts and sensors under their own names (it is the instrumented
    one), the others' prefixed with ``f"{name}."`` and without sensors."""
    if len(systems) == 1:
        return systems[0]
    sizes = [s_.n_dof for s_ in systems]
    n = sum(sizes)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    mats = {key: np.zeros((n, n)) for key in ("mass", "damping", "stiffness")}
    dof_names, kinds, contacts = [], [], []
    for i, (sys_, name, a) in enumerate(zip(systems, names, starts)):
        prefix = "" if i == 0 else f"{name}."
        for key in mats:
            mats[key][a:a + sys_.n_dof, a:a + sys_.n_dof] = getattr(sys_, key)
        dof_names += [prefix + d for d in sys_.dof_names]
        kinds += list(sys_.dof_kinds)
        for c in sys_.contacts:
            coupling = np.zeros(n)
            coupling[a:a + sys_.n_dof] = c.coupling
            contacts.append(dataclasses.replace(c, name=(prefix + c.name).replace(".", "_"),
                                                coupling=tuple(coupling)))
    first = systems[0]
    sensors = {k: tuple(np.concatenate([v, np.zeros(n - first.n_dof)])) for k, v in first.sensors.items()}
    return VehicleSystem(name=first.name, dof_names=tuple(dof_names), dof_kinds=tuple(kinds),
                         contacts=tuple(contacts), sensors=sensors, primary_sensor=first.primary_sensor,
                         body_dof=first.body_dof, **mats)


@dataclasses.dataclass(frozen=True, eq=False)
class Problem:
    """One pass of one scenario as the engines consume it (see the module docstring).

    Attributes
    ----------
    vehicle : VehicleSystem
        Every vehicle on the road in the pass (``combine_vehicles``): the instrumented one
        first, its added mass included, then the other traffic.
    trajectories : tuple of Trajectory
        One per vehicle, in the same order.
    contact_vehicle : tuple of int
        Each contact's vehicle (index into ``trajectories``).
    bridge : BridgeSystem
        The pass's bridge (its stiffness factor applied).
    bridge_key : object
        A hashable identity of the pass's bridge (engines cache their bridge models by it).
    bridge_spec : object
        The scenario's ``Bridge`` (span, EI, mass per length, damping ratio, n_elements).
    roughness : object
        ``height(x)`` and ``slope(x)`` [m, -] of the deck and approach surface.
    end_m : float
        The instrumented vehicle's first contact's x at the end of the pass (when its last one
        reaches the departure slab's end).
    sampling_rate_hz : float
        The sensor rate fs; records are sampled at t_k = k / fs.
    solver_step_s : float or None
        The scenario's internal step, or None for the engine's default.
    physics : object
        ``convective_term``, ``interaction``, ``contact`` (``scenarios.Physics``).
    added_mass_kg, pass_index : float, int
    gravity : float
    """

    vehicle: VehicleSystem
    trajectories: tuple
    contact_vehicle: tuple
    bridge: BridgeSystem
    bridge_key: object
    bridge_spec: object
    roughness: object
    end_m: float
    sampling_rate_hz: float
    solver_step_s: float | None
    physics: object
    added_mass_kg: float = 0.0
    pass_index: int = 0
    gravity: float = GRAVITY

    @classmethod
    def from_scenario(cls, scenario, pass_index: int = 0) -> "Problem":
        """The problem of pass ``pass_index`` of ``scenario`` (a ``scenarios.Scenario``)."""
        ps = scenario.passes[pass_index]
        own = _vehicle_system(scenario.vehicle, float(ps.added_mass_kg))
        systems, names = [own], ["vehicle"]
        trajectories = [cls._own_trajectory(scenario, ps)]
        for i, other in enumerate(getattr(ps, "traffic", ()) or ()):
            systems.append(other.vehicle.system())
            names.append(f"traffic{i + 1}")
            trajectories.append(Trajectory(float(other.start_m), float(other.speed_m_s),
                                           float(other.acceleration_m_s2)))
        contact_vehicle = tuple(i for i, s_ in enumerate(systems) for _ in s_.contacts)
        factor = float(getattr(ps, "bridge_stiffness_factor", 1.0))
        end = cls._end_m(scenario, own.length_m)
        return cls(vehicle=combine_vehicles(systems, names), trajectories=tuple(trajectories),
                   contact_vehicle=contact_vehicle,
                   bridge=BridgeSystem.from_bridge(scenario.bridge, factor),
                   bridge_key=(scenario.bridge, factor), bridge_spec=scenario.bridge,
                   roughness=scenario.roughness, end_m=end,
                   sampling_rate_hz=float(scenario.sensor.sampling_rate_hz),
                   solver_step_s=scenario.solver_step_s, physics=scenario.physics,
                   added_mass_kg=float(ps.added_mass_kg), pass_index=int(pass_index))

    @staticmethod
    def _own_trajectory(scenario, ps) -> "Trajectory":
        """The instrumented vehicle's motion in pass ``ps``: its first contact at x0 = -approach."""
        return Trajectory(-float(scenario.approach_length_m), float(ps.speed_m_s),
                          float(getattr(ps, "acceleration_m_s2", 0.0)),
                          tuple(getattr(ps, "speed_profile", ()) or ()))

    @staticmethod
    def _end_m(scenario, vehicle_length_m: float) -> float:
        """Where the first contact is when the pass ends: the last one at L + departure [m]."""
        return (float(scenario.bridge.span_m) + float(scenario.departure_length_m)
                + float(vehicle_length_m))

    @classmethod
    def pass_duration_s(cls, scenario, pass_index: int = 0) -> float:
        """:attr:`duration_s` of pass ``pass_index`` of ``scenario`` without building the problem
        (no vehicle or bridge system: the resource checks call it before every run)."""
        ps = scenario.passes[pass_index]
        return cls._own_trajectory(scenario, ps).time_at(cls._end_m(scenario, scenario.vehicle.length_m))

    # ------------------------------------------------------------------ time
    @property
    def speed_m_s(self) -> float:
        """The instrumented vehicle's speed at t = 0 [m/s]."""
        return self.trajectories[0].speed_m_s

    @property
    def start_m(self) -> float:
        """The instrumented vehicle's first contact's x at t = 0 [m] (x0 = -approach length)."""
        return self.trajectories[0].start_m

    @property
    def uniform_motion(self) -> bool:
        """One vehicle at constant speed (the paper's pass)."""
        return len(self.trajectories) == 1 and self.trajectories[0].is_uniform

    @property
    def duration_s(self) -> float:
        return self.trajectories[0].time_at(self.end_m)

    def sample_times(self) -> np.ndarray:
        """Sensor sample times [s]: t_k = k / fs up to the end of the pass."""
        fs = self.sampling_rate_hz
        n = int(np.floor(self.duration_s * fs + 1e-9)) + 1
        return np.arange(n) / fs

    def substeps(self, default: int) -> int:
        """Internal steps per sensor sample: ``default`` unless ``solver_step_s`` is set, which
        must then divide the sensor step."""
        if self.solver_step_s is None:
            return int(default)
        dt_sensor = 1.0 / self.sampling_rate_hz
        sub = max(1, int(round(dt_sensor / self.solver_step_s)))
        if abs(dt_sensor / sub - self.solver_step_s) > 1e-6 * self.solver_step_s:
            raise ValueError(f"solver_step_s must divide the sensor step {dt_sensor} s; "
                             f"got {self.solver_step_s}")
        return sub

    def step_times(self, sub: int) -> np.ndarray:
        """Internal step times [s] at ``sub`` steps per sample (the samples are every sub-th)."""
        n_steps = (self.sample_times().size - 1) * sub
        return np.arange(n_steps + 1) * (1.0 / self.sampling_rate_hz / sub)

    # ------------------------------------------------------------------ space
    def reference_x(self, t) -> np.ndarray:
        """The instrumented vehicle's reference point (first contact) x(t) [m]."""
        t = np.asarray(t, dtype=float)
        if self.uniform_motion:              # the paper's pass: x0 + v t, exactly as always
            return self.start_m + self.speed_m_s * t
        return self.trajectories[0].x(t)

    def contact_x(self, t) -> np.ndarray:
        """x_k(t) of every contact, shape (len(t), n_contacts) [m]."""
        t = np.asarray(t, dtype=float)
        offsets = self.vehicle.contact_offsets_m
        if self.uniform_motion:
            return self.reference_x(t)[:, None] + offsets[None, :]
        base = np.column_stack([tr.x(t) for tr in self.trajectories])
        return base[:, list(self.contact_vehicle)] + offsets[None, :]

    def contact_speed(self, t) -> np.ndarray:
        """dx_k/dt of every contact, shape (len(t), n_contacts) [m/s]."""
        t = np.asarray(t, dtype=float)
        if self.uniform_motion:
            return np.full((t.size, len(self.vehicle.contacts)), self.speed_m_s)
        base = np.column_stack([tr.v(t) for tr in self.trajectories])
        return base[:, list(self.contact_vehicle)]

    def contact_rows(self, t) -> tuple:
        """The positions under the contacts at times ``t`` as one list of rows: ``(x_rows,
        row_of)`` with ``x_rows[row_of[i, k]]`` the position of contact k at ``t[i]``.

        On a uniform ``t`` whose step divides the contacts' offsets (axles a whole number of
        centimetres apart at 10 m/s and 1 kHz) and one vehicle at constant speed, every
        contact's path is a slice of one grid, so anything evaluated per position (the road, the
        mode shapes) is evaluated once, not once per contact; otherwise the contacts' paths are
        concatenated."""
        t = np.asarray(t, dtype=float)
        offsets = self.vehicle.contact_offsets_m
        n, nc = t.size, offsets.size
        step = t[1] - t[0] if n > 1 else 0.0
        uniform = (self.uniform_motion and n > 2 and step > 0
                   and np.ptp(np.diff(t)) <= 1e-9 * step)
        shifts = -offsets / (self.speed_m_s * step) if uniform else np.zeros(nc)
        if uniform and np.all(np.abs(shifts - np.rint(shifts)) <= 1e-6):
            s_ = np.rint(shifts).astype(np.int64)
            x_rows = self.reference_x(t[0] + (np.arange(n + s_.max()) - s_.max()) * step)
            row_of = np.arange(n)[:, None] + (s_.max() - s_)[None, :]
            return x_rows, row_of
        x = self.contact_x(t)
        return x.T.reshape(-1), np.arange(n)[:, None] + n * np.arange(nc)[None, :]

    def at_contacts(self, t, fn) -> tuple:
        """``fn`` (a function of 1-D positions returning a tuple of arrays, positions first)
        under every contact at the times ``t``: arrays of shape (len(t), n_contacts, ...),
        evaluated once per distinct position (:meth:`contact_rows`)."""
        x_rows, row_of = self.contact_rows(t)
        return tuple(np.asarray(v)[row_of] for v in fn(x_rows))

    def road_at_contacts(self, t) -> tuple:
        """R and R' under every contact at the times ``t``, each (len(t), n_contacts)."""
        return self.at_contacts(t, self.roughness.height_and_slope)

    def road(self, x) -> tuple:
        """R(x) and R'(x) at positions ``x`` [m, -]: a 1-D array, or one column per contact
        (each column on its own, so that a uniform grid keeps the roughness's fast path)."""
        x = np.asarray(x, dtype=float)
        if x.ndim == 2:
            cols = [self.road(x[:, k]) for k in range(x.shape[1])]
            return (np.column_stack([c[0] for c in cols]).reshape(x.shape),
                    np.column_stack([c[1] for c in cols]).reshape(x.shape))
        flat = x.reshape(-1)
        return (self.roughness.height(flat).reshape(x.shape),
                self.roughness.slope(flat).reshape(x.shape))

    @property
    def bridge_for_pass(self):
        """The scenario's ``Bridge`` with this pass's stiffness factor in its EI (engines that
        build their own uniform bridge from its parameters use this)."""
        factor = self.bridge_key[1]
        if factor == 1.0:
            return self.bridge_spec
        return dataclasses.replace(self.bridge_spec,
                                   flexural_rigidity_N_m2=self.bridge_spec.flexural_rigidity_N_m2 * factor)

    def on_bridge(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return (x >= 0.0) & (x <= self.bridge.span_m)

    def static_state(self) -> np.ndarray:
        """The vehicles' initial displacements: static equilibrium over R under each contact at
        t = 0 (u measured from the equilibrium on a flat road, so the road's offset only).
        A new array each call (engines update it in place); computed once per problem."""
        return self._static_state.copy()

    @functools.cached_property
    def _static_state(self) -> np.ndarray:
        R0 = self.roughness.height(self.contact_x(np.zeros(1))[0])
        veh = self.vehicle
        A, k = veh.coupling_matrix, veh.contact_stiffness
        return np.linalg.solve(veh.stiffness_on_rigid_road, A.T @ (k * R0))

    def describe(self) -> dict:
        return {"vehicle": self.vehicle.describe(), "speed_m_s": self.speed_m_s,
                "start_m": self.start_m, "end_m": self.end_m, "added_mass_kg": self.added_mass_kg,
                "trajectories": [dataclasses.asdict(t) for t in self.trajectories]}
