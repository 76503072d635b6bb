"""Vehicle models: the paper's sprung mass, a quarter car, a two-axle vehicle with pitch, and a
general linear vehicle read from TOML (as the public MATLAB tool VBI-2D defines its vehicles).

Every model is a frozen dataclass with validated parameters (SI units) and one method that
matters to the engines, :meth:`system`: the vehicle as an ``engines.VehicleSystem`` (mass, damping
and stiffness matrices over named DOFs, contacts, accelerometers). A new vehicle model is one new
class here: the engines only see its system.

Sign conventions: displacements upward from the static equilibrium on a flat rigid road; pitch
positive nose up (the front of the body rises); axle positions along the vehicle positive
forward; the first contact (the front axle) is the vehicle's reference point, ``Record.x``.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

__all__ = ["SprungMass", "QuarterCar", "TwoAxle", "LinearVehicle", "VEHICLE_MODELS", "PRESETS",
           "preset", "vehicle_preset", "vehicle_from_dict", "vehicle_to_dict", "equivalent_vehicle",
           "EQUIVALENT_MODELS"]


def _check(cls, **values) -> None:
    """Each value a finite number inside its range in :data:`scenarios.validate.LIMITS`, by its
    field name less a ``front_``/``rear_`` prefix (``rear_tyre_stiffness_N_m``: the range of
    ``tyre_stiffness_N_m``); a name without a range there must be > 0, or >= 0 if it ends in
    ``_or_zero``. The same ranges as a vehicle file's (``vbi estimate``), so a scenario cannot
    simulate a vehicle that overflows the engines (k_v = 1e300) or writes a job the estimate
    refuses (m_v = 1e300); a 400-digit TOML integer is refused by its length, not an
    OverflowError (issue 13)."""
    from . import validate
    for name, value in values.items():
        allow_zero = name.endswith("_or_zero")
        field = name.removesuffix("_or_zero")
        quantity = field.removeprefix("front_").removeprefix("rear_")
        rng = validate.LIMITS.get(quantity, validate.Range(0.0, lo_open=not allow_zero))
        validate.number(value, f"{cls}.{field}", rng)


def _system(**kwargs):
    from engines.problem import VehicleSystem
    return VehicleSystem(**kwargs)


def _contact(**kwargs):
    from engines.problem import Contact
    return Contact(**kwargs)


def _spring(n, i, j=None, coef_i=1.0, coef_j=-1.0):
    """The outer product e e^T of a spring between DOF i (coefficient ``coef_i``, or a sequence of
    (dof, coefficient) pairs) and DOF j (``coef_j``), as a nested list n x n."""
    import numpy as np
    e = np.zeros(n)
    for dof, coef in (i if isinstance(i, (list, tuple)) else [(i, coef_i)]):
        e[dof] += coef
    if j is not None:
        e[j] += coef_j
    return np.outer(e, e)


@dataclasses.dataclass(frozen=True)
class SprungMass:
    """The paper's vehicle (Table 2): a sprung mass m_v on a spring k_v and dashpot c_v over a
    massless wheel (eqs. 3-6). The same as VBI-2D's ``Sprung_mass``.

    Parameters
    ----------
    mass_kg : float
        Sprung mass m_v [kg].
    stiffness_N_m : float
        Suspension stiffness k_v [N/m].
    damping_N_s_m : float
        Suspension damping c_v [N s/m].
    """

    mass_kg: float = 1000.0
    stiffness_N_m: float = 5.0e4
    damping_N_s_m: float = 5000.0

    model: ClassVar[str] = "sprung_mass"

    def __post_init__(self):
        _check("Vehicle", mass_kg=self.mass_kg, stiffness_N_m=self.stiffness_N_m,
               damping_N_s_m=self.damping_N_s_m)

    @property
    def total_mass_kg(self) -> float:
        return float(self.mass_kg)

    @property
    def length_m(self) -> float:
        return 0.0

    def sprung_mass_equivalent(self) -> tuple:
        """(m, k, c) of the paper's estimator: the model itself."""
        return float(self.mass_kg), float(self.stiffness_N_m), float(self.damping_N_s_m)

    def scaled(self, factor: float) -> "SprungMass":
        """Every mass, stiffness and damping times ``factor`` (same frequencies and damping ratios)."""
        return SprungMass(self.mass_kg * factor, self.stiffness_N_m * factor, self.damping_N_s_m * factor)

    def system(self):
        """The ``engines.VehicleSystem``: one DOF ``body``, the suspension as the wheel's contact
        spring-damper (the massless wheel is the contact point)."""
        return _system(name=self.model, dof_names=("body",), dof_kinds=("translation",),
                       mass=[[self.mass_kg]], damping=[[0.0]], stiffness=[[0.0]],
                       contacts=(_contact(name="wheel", coupling=(1.0,), offset_m=0.0,
                                          stiffness_N_m=self.stiffness_N_m,
                                          damping_N_s_m=self.damping_N_s_m),),
                       sensors={"body": (1.0,)}, primary_sensor="body", body_dof=0)


@dataclasses.dataclass(frozen=True)
class QuarterCar:
    """A quarter car: a body on a suspension spring-damper over an axle (unsprung mass) on a tyre
    spring-damper, as VBI-2D's ``Vehicle_1``. DOFs ``body`` and ``axle``; accelerometers on both.

    Parameters
    ----------
    body_mass_kg, axle_mass_kg : float
        Sprung and unsprung masses [kg].
    suspension_stiffness_N_m, suspension_damping_N_s_m : float
        Between body and axle.
    tyre_stiffness_N_m : float
        Between axle and road.
    tyre_damping_N_s_m : float
        Between axle and road (>= 0; 0 in ASTM E1926's Golden Car).
    """

    body_mass_kg: float = 1000.0
    axle_mass_kg: float = 150.0
    suspension_stiffness_N_m: float = 6.33e4
    suspension_damping_N_s_m: float = 6.0e3
    tyre_stiffness_N_m: float = 6.53e5
    tyre_damping_N_s_m: float = 0.0

    model: ClassVar[str] = "quarter_car"

    def __post_init__(self):
        _check("QuarterCar", body_mass_kg=self.body_mass_kg, axle_mass_kg=self.axle_mass_kg,
               suspension_stiffness_N_m=self.suspension_stiffness_N_m,
               suspension_damping_N_s_m_or_zero=self.suspension_damping_N_s_m,
               tyre_stiffness_N_m=self.tyre_stiffness_N_m,
               tyre_damping_N_s_m_or_zero=self.tyre_damping_N_s_m)

    @property
    def total_mass_kg(self) -> float:
        return float(self.body_mass_kg + self.axle_mass_kg)

    @property
    def length_m(self) -> float:
        return 0.0

    def sprung_mass_equivalent(self) -> tuple:
        """(m, k, c) the paper's estimator assumes: the body on the suspension, with the axle
        massless and the tyre rigid (its massless-wheel assumption)."""
        return (float(self.body_mass_kg), float(self.suspension_stiffness_N_m),
                float(self.suspension_damping_N_s_m))

    def scaled(self, factor: float) -> "QuarterCar":
        return QuarterCar(*(getattr(self, f.name) * factor for f in dataclasses.fields(self)))

    def system(self):
        ks, cs = self.suspension_stiffness_N_m, self.suspension_damping_N_s_m
        return _system(name=self.model, dof_names=("body", "axle"),
                       dof_kinds=("translation", "translation"),
                       mass=[[self.body_mass_kg, 0.0], [0.0, self.axle_mass_kg]],
                       damping=cs * _spring(2, 0, 1), stiffness=ks * _spring(2, 0, 1),
                       contacts=(_contact(name="tyre", coupling=(0.0, 1.0), offset_m=0.0,
                                          stiffness_N_m=self.tyre_stiffness_N_m,
                                          damping_N_s_m=self.tyre_damping_N_s_m),),
                       sensors={"body": (1.0, 0.0), "axle": (0.0, 1.0)}, primary_sensor="body",
                       body_dof=0)


@dataclasses.dataclass(frozen=True)
class TwoAxle:
    """A two-axle vehicle (half car): a rigid body with heave and pitch on two suspensions over
    two axles (unsprung masses) on their tyres, as VBI-2D's ``Vehicle_2``.

    DOFs ``body`` (heave of the centre of gravity), ``pitch`` [rad, nose up], ``front_axle``,
    ``rear_axle``. The body's point above the front axle moves by body + a_f pitch, above the
    rear one by body - a_r pitch. Contacts ``front`` (the reference point) and ``rear``, the axle
    spacing a_f + a_r behind it. Accelerometers: ``body`` at ``sensor_offset_m`` ahead of the
    centre of gravity (heave + offset pitch; the primary sensor), ``pitch``, and both axles.

    Parameters
    ----------
    body_mass_kg, pitch_inertia_kg_m2 : float
    front_axle_to_cg_m, rear_axle_to_cg_m : float
        a_f, a_r: distances from the centre of gravity to the front and rear axles [m], > 0.
    front_axle_mass_kg, rear_axle_mass_kg : float
    front_suspension_stiffness_N_m, front_suspension_damping_N_s_m : float
    rear_suspension_stiffness_N_m, rear_suspension_damping_N_s_m : float
    front_tyre_stiffness_N_m, front_tyre_damping_N_s_m : float
    rear_tyre_stiffness_N_m, rear_tyre_damping_N_s_m : float
    sensor_offset_m : float
        Position of the body accelerometer ahead of the centre of gravity [m] (0: at it).
    """

    body_mass_kg: float = 10000.0
    pitch_inertia_kg_m2: float = 20000.0
    front_axle_to_cg_m: float = 2.0
    rear_axle_to_cg_m: float = 2.0
    front_axle_mass_kg: float = 1000.0
    rear_axle_mass_kg: float = 1000.0
    front_suspension_stiffness_N_m: float = 1.0e6
    front_suspension_damping_N_s_m: float = 1.0e4
    rear_suspension_stiffness_N_m: float = 1.0e6
    rear_suspension_damping_N_s_m: float = 1.0e4
    front_tyre_stiffness_N_m: float = 1.0e6
    front_tyre_damping_N_s_m: float = 1.0e4
    rear_tyre_stiffness_N_m: float = 1.0e6
    rear_tyre_damping_N_s_m: float = 1.0e4
    sensor_offset_m: float = 0.0

    model: ClassVar[str] = "two_axle"

    def __post_init__(self):
        checks = {}
        for f in dataclasses.fields(self):
            if f.name == "sensor_offset_m":
                continue
            key = f.name + ("_or_zero" if "damping" in f.name else "")
            checks[key] = getattr(self, f.name)
        _check("TwoAxle", **checks)
        from . import validate
        validate.number(self.sensor_offset_m, "TwoAxle.sensor_offset_m (on the body, between the axles)",
                        lo=-self.rear_axle_to_cg_m, hi=self.front_axle_to_cg_m, unit="m")

    @property
    def axle_spacing_m(self) -> float:
        return float(self.front_axle_to_cg_m + self.rear_axle_to_cg_m)

    @property
    def length_m(self) -> float:
        return self.axle_spacing_m

    @property
    def total_mass_kg(self) -> float:
        return float(self.body_mass_kg + self.front_axle_mass_kg + self.rear_axle_mass_kg)

    def sprung_mass_equivalent(self) -> tuple:
        """(m, k, c) the paper's estimator assumes: the body's heave on both suspensions as one
        sprung mass on one massless wheel (its single-axle and massless-wheel assumptions)."""
        return (float(self.body_mass_kg),
                float(self.front_suspension_stiffness_N_m + self.rear_suspension_stiffness_N_m),
                float(self.front_suspension_damping_N_s_m + self.rear_suspension_damping_N_s_m))

    #: the geometry, which :meth:`scaled` keeps
    _LENGTHS: ClassVar[tuple] = ("front_axle_to_cg_m", "rear_axle_to_cg_m", "sensor_offset_m")

    def scaled(self, factor: float) -> "TwoAxle":
        """Every mass, inertia, stiffness and damping times ``factor``; the geometry kept."""
        return TwoAxle(**{f.name: getattr(self, f.name) * (1.0 if f.name in self._LENGTHS else factor)
                          for f in dataclasses.fields(self)})

    def system(self):
        af, ar = self.front_axle_to_cg_m, self.rear_axle_to_cg_m
        front = [(0, 1.0), (1, af), (2, -1.0)]            # body point above the front axle - axle
        rear = [(0, 1.0), (1, -ar), (3, -1.0)]
        K = (self.front_suspension_stiffness_N_m * _spring(4, front)
             + self.rear_suspension_stiffness_N_m * _spring(4, rear))
        C = (self.front_suspension_damping_N_s_m * _spring(4, front)
             + self.rear_suspension_damping_N_s_m * _spring(4, rear))
        M = [[self.body_mass_kg, 0, 0, 0], [0, self.pitch_inertia_kg_m2, 0, 0],
             [0, 0, self.front_axle_mass_kg, 0], [0, 0, 0, self.rear_axle_mass_kg]]
        contacts = (
            _contact(name="front", coupling=(0.0, 0.0, 1.0, 0.0), offset_m=0.0,
                     stiffness_N_m=self.front_tyre_stiffness_N_m,
                     damping_N_s_m=self.front_tyre_damping_N_s_m),
            _contact(name="rear", coupling=(0.0, 0.0, 0.0, 1.0), offset_m=-self.axle_spacing_m,
                     stiffness_N_m=self.rear_tyre_stiffness_N_m,
                     damping_N_s_m=self.rear_tyre_damping_N_s_m))
        sensors = {"body": (1.0, self.sensor_offset_m, 0.0, 0.0), "pitch": (0.0, 1.0, 0.0, 0.0),
                   "front_axle": (0.0, 0.0, 1.0, 0.0), "rear_axle": (0.0, 0.0, 0.0, 1.0)}
        return _system(name=self.model, dof_names=("body", "pitch", "front_axle", "rear_axle"),
                       dof_kinds=("translation", "rotation", "translation", "translation"),
                       mass=M, damping=C, stiffness=K, contacts=contacts, sensors=sensors,
                       primary_sensor="body", body_dof=0)


#: The largest magnitude of a general linear vehicle's entries: the widest of the models'
#: ranges (validate.LIMITS: inertia 1e10 kg m^2, stiffness 1e12 N/m, damping 1e9 N s/m).
_LINEAR_LIMITS = {"mass": 1e10, "stiffness": 1e12, "damping": 1e9}


def _matrix(name, value, n):
    from . import validate
    try:
        rows = tuple(tuple(validate.number(v, f"LinearVehicle.{name}[{i}][{j}]",
                                           lo=-_LINEAR_LIMITS[name], hi=_LINEAR_LIMITS[name])
                           for j, v in enumerate(row)) for i, row in enumerate(value))
    except TypeError:
        raise ValueError(f"LinearVehicle.{name} must be a list of {n} rows of {n} numbers") from None
    if len(rows) != n or any(len(r) != n for r in rows):
        raise ValueError(f"LinearVehicle.{name} must be {n} x {n} (one row and column per DOF); "
                         f"got {len(rows)} rows of lengths {[len(r) for r in rows]}")
    return rows


@dataclasses.dataclass(frozen=True)
class LinearVehicle:
    """A general linear vehicle, as VBI-2D defines its vehicles: named DOFs, M, C, K, and which
    DOFs touch the road at which offsets (read from a ``[vehicle]`` table with ``model =
    "linear"``).

    Parameters
    ----------
    dof_names : sequence of str
    dof_kinds : sequence of str
        ``"translation"`` or ``"rotation"`` per DOF (default: all translations).
    mass, damping, stiffness : sequence of sequences
        M, C, K of the vehicle's own springs and dampers (the tyres excluded) [SI].
    contacts : sequence of dict
        One table per wheel: ``name``, ``dof`` (the DOF name the tyre acts on) or ``coupling``
        (one coefficient per DOF), ``offset_m`` (<= 0, from the first contact, which is 0),
        ``stiffness_N_m``, ``damping_N_s_m``.
    sensors : sequence of dict, optional
        ``name`` and ``dof`` or ``coupling``; default: one accelerometer per DOF, named as it.
    primary_sensor : str, optional
        Default: the first sensor.
    body_dof : str, optional
        The DOF that carries a pass's added mass; default: the first translation.
    """

    dof_names: tuple
    mass: tuple
    stiffness: tuple
    damping: tuple
    contacts: tuple
    dof_kinds: tuple | None = None
    sensors: tuple | None = None
    primary_sensor: str | None = None
    body_dof: str | None = None
    name: str = "linear"

    model: ClassVar[str] = "linear"

    def __post_init__(self):
        names = tuple(str(n) for n in self.dof_names)
        n = len(names)
        object.__setattr__(self, "dof_names", names)
        kinds = tuple(self.dof_kinds) if self.dof_kinds is not None else ("translation",) * n
        object.__setattr__(self, "dof_kinds", kinds)
        for key in ("mass", "stiffness", "damping"):
            object.__setattr__(self, key, _matrix(key, getattr(self, key), n))
        contacts = []
        for i, c in enumerate(self.contacts):
            if not isinstance(c, dict):
                raise ValueError(f"LinearVehicle.contacts[{i}] must be a table; got {c!r}")
            allowed = {"name", "dof", "coupling", "offset_m", "stiffness_N_m", "damping_N_s_m"}
            unknown = set(c) - allowed
            if unknown:
                raise ValueError(f"LinearVehicle.contacts[{i}]: unknown keys {sorted(unknown)}; "
                                 f"allowed: {sorted(allowed)}")
            from . import validate
            for key, quantity in (("stiffness_N_m", "tyre_stiffness_N_m"),
                                  ("damping_N_s_m", "tyre_damping_N_s_m")):
                if key in c:               # a tyre's ranges
                    validate.number(c[key], f"LinearVehicle.contacts[{i}].{key}", validate.LIMITS[quantity])
            contacts.append(tuple(sorted(c.items())))
        object.__setattr__(self, "contacts", tuple(contacts))
        if self.sensors is not None:
            object.__setattr__(self, "sensors", tuple(tuple(sorted(dict(s).items())) for s in self.sensors))
        self.system()                         # validates everything else, with clear messages

    def _coupling(self, where, entry) -> tuple:
        n = len(self.dof_names)
        if ("dof" in entry) == ("coupling" in entry):
            raise ValueError(f"LinearVehicle.{where}: give either dof (a DOF name) or coupling "
                             f"({n} coefficients)")
        if "dof" in entry:
            if entry["dof"] not in self.dof_names:
                raise ValueError(f"LinearVehicle.{where}: dof {entry['dof']!r} is not among "
                                 f"{list(self.dof_names)}")
            return tuple(1.0 if d == entry["dof"] else 0.0 for d in self.dof_names)
        return tuple(entry["coupling"])

    @property
    def total_mass_kg(self) -> float:
        return self.system().total_mass_kg

    @property
    def length_m(self) -> float:
        return self.system().length_m

    def scaled(self, factor: float) -> "LinearVehicle":
        def times(m):
            return tuple(tuple(v * factor for v in row) for row in m)
        contacts = [dict(c) for c in self.contacts]
        for c in contacts:
            c["stiffness_N_m"] *= factor
            c["damping_N_s_m"] = c.get("damping_N_s_m", 0.0) * factor
        return dataclasses.replace(self, mass=times(self.mass), stiffness=times(self.stiffness),
                                   damping=times(self.damping), contacts=tuple(contacts),
                                   sensors=None if self.sensors is None else
                                   tuple(dict(x) for x in self.sensors))

    def system(self):
        contacts = []
        for i, c in enumerate(map(dict, self.contacts)):
            missing = {"name", "offset_m", "stiffness_N_m"} - set(c)
            if missing:
                raise ValueError(f"LinearVehicle.contacts[{i}]: missing {sorted(missing)}")
            contacts.append(_contact(name=str(c["name"]), coupling=self._coupling(f"contacts[{i}]", c),
                                     offset_m=c["offset_m"], stiffness_N_m=c["stiffness_N_m"],
                                     damping_N_s_m=c.get("damping_N_s_m", 0.0)))
        if self.sensors is None:
            sensors = {d: tuple(1.0 if e == d else 0.0 for e in self.dof_names) for d in self.dof_names}
        else:
            sensors = {}
            for i, s in enumerate(map(dict, self.sensors)):
                if "name" not in s:
                    raise ValueError(f"LinearVehicle.sensors[{i}]: missing name")
                sensors[str(s["name"])] = self._coupling(f"sensors[{i}]", s)
        primary = self.primary_sensor or next(iter(sensors))
        kinds = self.dof_kinds
        if self.body_dof is None:
            body = next((i for i, k in enumerate(kinds) if k == "translation"), 0)
        elif self.body_dof in self.dof_names:
            body = self.dof_names.index(self.body_dof)
        else:
            raise ValueError(f"LinearVehicle.body_dof {self.body_dof!r} is not among {list(self.dof_names)}")
        return _system(name=self.name, dof_names=self.dof_names, dof_kinds=kinds, mass=self.mass,
                       damping=self.damping, stiffness=self.stiffness, contacts=tuple(contacts),
                       sensors=sensors, primary_sensor=primary, body_dof=body)


#: model name -> class (the ``model`` key of a ``[vehicle]`` table; absent = the paper's sprung mass)
VEHICLE_MODELS = {cls.model: cls for cls in (SprungMass, QuarterCar, TwoAxle, LinearVehicle)}


def vehicle_from_dict(data: dict):
    """A vehicle model from a ``[vehicle]`` table: ``model`` names it (default ``sprung_mass``,
    the paper's; ``preset`` instead names one of :data:`PRESETS`, whose fields the other keys
    override). Unknown keys are errors naming them."""
    data = dict(data)
    if "preset" in data:
        base = preset(data.pop("preset"))
        model = data.pop("model", base.model)
        if model != base.model:
            raise ValueError(f"[vehicle]: preset is a {base.model} model, not {model!r}")
        data = {**vehicle_to_dict(base), **data}
        data.pop("model", None)
    else:
        model = data.pop("model", SprungMass.model)
    cls = VEHICLE_MODELS.get(model)
    if cls is None:
        raise ValueError(f"[vehicle]: model must be one of {sorted(VEHICLE_MODELS)}; got {model!r}")
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = set(data) - fields
    if unknown:
        raise ValueError(f"[vehicle] ({model}): unknown keys {sorted(unknown)}; allowed: {sorted(fields)}")
    try:
        return cls(**data)
    except TypeError as exc:
        raise ValueError(f"[vehicle] ({model}): {exc}") from None


def vehicle_to_dict(vehicle) -> dict:
    """Plain data (TOML-ready) that :func:`vehicle_from_dict` inverts. The paper's sprung mass
    is written without a ``model`` key (as scenario files always had it, so their digests hold)."""
    if isinstance(vehicle, LinearVehicle):
        out = {"dof_names": list(vehicle.dof_names), "dof_kinds": list(vehicle.dof_kinds),
               "mass": [list(r) for r in vehicle.mass], "stiffness": [list(r) for r in vehicle.stiffness],
               "damping": [list(r) for r in vehicle.damping],
               "contacts": [dict(c) for c in vehicle.contacts]}
        if vehicle.sensors is not None:
            out["sensors"] = [dict(s) for s in vehicle.sensors]
        for key in ("primary_sensor", "body_dof"):
            if getattr(vehicle, key) is not None:
                out[key] = getattr(vehicle, key)
        if vehicle.name != "linear":
            out["name"] = vehicle.name
    else:
        out = dataclasses.asdict(vehicle)
    if vehicle.model != SprungMass.model:
        out = {"model": vehicle.model, **out}
    return out


#: Named vehicles with their sources: name -> (factory, source). VBI-2D's axle coordinates d_j
#: (negative ahead of the centre of gravity) become the distances a_f = -d_1, a_r = d_2 here, and
#: its pitch (positive raising the rear) is minus this suite's (nose up).
PRESETS = {
    "paper": (lambda: SprungMass(1000.0, 5.0e4, 5000.0),
              "the paper's Table 2: m_v = 1000 kg, k_v = 5e4 N/m, c_v = 5000 N s/m"),
    "golden-car": (lambda: QuarterCar(1000.0, 150.0, 6.33e4, 6.0e3, 6.53e5, 0.0),
                   "ASTM E1926 / M. W. Sayers, Transportation Research Record 1501 (1995): the "
                   "IRI's Golden Car, per unit sprung mass k_t = 653 s^-2, k_s = 63.3 s^-2, "
                   "c_s = 6.0 s^-1, m_u = 0.15, no tyre damping; scaled to a 1000 kg body"),
    "vbi2d-quarter-car": (lambda: QuarterCar(10000.0, 1000.0, 1.0e6, 1.0e4, 1.0e6, 1.0e4),
                          "VBI-2D (D. Cantero, SoftwareX 2024), A01_VBI_input_and_run.m, the "
                          "'Vehicle_1' quarter-car template"),
    "vbi2d-two-axle": (lambda: TwoAxle(10500.0, 50000.0, 2.5, 2.5, 900.0, 900.0, 6.0e6, 1.0e4,
                                       6.0e6, 1.0e4, 1.75e6, 0.0, 1.75e6, 0.0),
                       "VBI-2D (D. Cantero, SoftwareX 2024), E01_Example.m (the paper's Fig. 6 "
                       "example), the 'Vehicle_2' two-axle truck"),
    "vbi2d-two-axle-template": (lambda: TwoAxle(),
                                "VBI-2D (D. Cantero, SoftwareX 2024), A01_VBI_input_and_run.m, "
                                "the 'Vehicle_2' two-axle template"),
}


def preset(name: str):
    """A vehicle of :data:`PRESETS` by name."""
    if name not in PRESETS:
        raise ValueError(f"vehicle preset must be one of {', '.join(PRESETS)}; got {name!r}")
    return PRESETS[name][0]()


#: ``scenarios.vehicle_preset``: :func:`preset` under the package's name for it
vehicle_preset = preset


#: The Golden Car's ratios (ASTM E1926): unsprung to sprung mass, tyre to suspension stiffness.
GOLDEN_UNSPRUNG_MASS_RATIO = 0.15
GOLDEN_TYRE_STIFFNESS_RATIO = 653.0 / 63.3
#: Vehicle models a sprung mass can be turned into (:func:`equivalent_vehicle`).
EQUIVALENT_MODELS = ("sprung_mass", "quarter_car", "two_axle")


def equivalent_vehicle(base: SprungMass, model: str, *,
                       unsprung_mass_ratio: float = GOLDEN_UNSPRUNG_MASS_RATIO,
                       tyre_stiffness_ratio: float = GOLDEN_TYRE_STIFFNESS_RATIO,
                       axle_spacing_m: float = 3.0):
    """The vehicle of ``model`` whose body and suspension are the sprung mass ``base``: the
    studies' way to add one real-vehicle feature at a time to the paper's vehicle.

    ``quarter_car``: an axle of ``unsprung_mass_ratio`` m_v under the body on a tyre of
    ``tyre_stiffness_ratio`` k_v (no tyre damping; the defaults are the Golden Car's ratios).
    ``two_axle``: the body (pitch inertia m_v (s/2)^2, so that pitch and heave share one
    frequency) on two such axles ``axle_spacing_m`` = s apart, each with half the suspension,
    half the unsprung mass and half the tyre stiffness.
    """
    if model not in EQUIVALENT_MODELS:
        raise ValueError(f"vehicle_model must be one of {', '.join(EQUIVALENT_MODELS)}; got {model!r}")
    _check("equivalent_vehicle", unsprung_mass_ratio=unsprung_mass_ratio,
           tyre_stiffness_ratio=tyre_stiffness_ratio, axle_spacing_m=axle_spacing_m)
    m, k, c = base.sprung_mass_equivalent()
    if model == "sprung_mass":
        return base
    mu, kt = unsprung_mass_ratio * m, tyre_stiffness_ratio * k
    if model == "quarter_car":
        return QuarterCar(m, mu, k, c, kt, 0.0)
    half = 0.5 * axle_spacing_m
    return TwoAxle(m, m * half * half, half, half, mu / 2, mu / 2, k / 2, c / 2, k / 2, c / 2,
                   kt / 2, 0.0, kt / 2, 0.0)
