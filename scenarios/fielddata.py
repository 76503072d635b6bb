"""Field data: measured passes, the vehicle file and the job file, checked before any estimate.

A **pass file** is CSV or MATLAB ``.mat``:

* CSV: ``#`` lines are comments; the first other line is a header naming the columns, each
  optionally with its unit in brackets or parentheses (``t [s], x [m], acc [m/s^2]``); the
  delimiter is a comma, semicolon or tab. Required: ``t`` (or ``time``) and ``acc`` (or
  ``acceleration``). Optional: ``x`` (or ``position``: the wheel's position along the record)
  or ``speed``. With a vehicle file that describes a vehicle with several accelerometers
  (below), a column named after each of its channels (``axle``, ``front_axle``, ``pitch``...;
  any case) is that channel, in the units of ``acc`` (or ``rad/s^2`` for a rotation's); the
  body's channel may be named instead of ``acc``. Other columns are ignored.
* ``.mat`` (MATLAB v4-v7.2, read with ``scipy.io.loadmat``): vectors named ``t``, ``acc`` and
  optionally ``x`` or ``speed``; other names and the units are given by options.

Units: ``t`` in s, ms or us; ``acc`` in m/s^2, g (9.80665 m/s^2), mg, cm/s^2 or gal; ``x`` in m,
cm, mm or km; ``speed`` in m/s or km/h. A unit in the header and one given by an option must
agree; with neither, SI is assumed (and said in the summary).

Positions: ``x`` in the record's own coordinate, or the distance travelled (the integral of
``speed``, or a constant speed times the time) from the first sample. The **vehicle file** says
where the bridge's left support is in that coordinate::

    [vehicle]
    mass_kg = 1000.0          # m_v, the empty vehicle [kg]
    stiffness_N_m = 5.0e4     # k_v
    damping_N_s_m = 5000.0    # c_v
    [bridge]
    span_m = 25.0
    start_m = 20.0            # position of the left support along the record [m]
    # optional, what is known of the bridge (e.g. from a modal test); the robust estimator
    # otherwise identifies them from the passes (``vbi estimate --bridge-frequency`` etc. too):
    # frequency_hz = 2.08     # first bending frequency f1 [Hz]
    # damping_ratio = 0.02    # its damping ratio
    # mass_kg = 120000.0      # total mass of the span [kg]
    # [timing]                # optional, the model's timing (``vbi estimate --acc-delay`` etc.):
    # acc_delay_s = 0.0       # how late the acceleration is against the positions [s]
    # damper_delay_s = 0.0    # how late the damper's road input is against the spring's [s]
    # std_s = 0.0005          # the timing's standard uncertainty after those [s]

Any vehicle model of ``scenarios.vehicles`` may stand in ``[vehicle]`` instead, as in a
scenario file: ``model = "quarter_car"`` with its fields, ``model = "two_axle"``, a general
``model = "linear"`` (DOF names, M, C, K, contacts, sensors, VBI-2D's form), or
``preset = "golden-car"``. Pass masses are then the vehicle's total (body and axles); the paper's
estimator, and the robust one when a pass lacks a channel, read it as its sprung mass (the body
on its suspensions, massless wheels).

A **job file** names the vehicle file and the passes with their masses (total ``mass_kg``, or
``added_mass_kg`` on top of m_v) and optionally per-pass ``speed_m_s`` and ``bridge_start_m``;
paths are relative to the job file::

    vehicle = "vehicle.toml"
    [[passes]]
    file = "pass_1.csv"
    mass_kg = 1000.0
    [[passes]]
    file = "pass_2.csv"
    mass_kg = 1100.0

:func:`load` reads and checks everything. Every error is a ``ValueError`` whose message names
the file, the column (or key) and the problem: time not increasing, sampling not uniform
(resampled only when asked), NaN or infinite samples, acceleration that still contains gravity
(removed only when asked), a record that does not cover the bridge, passes that do not overlap,
masses that are not increasing, a sampling rate too low for the roughness band.

Writing (for ``vbi simulate``): :func:`pass_csv_text`, :func:`pass_mat_bytes`,
:func:`vehicle_toml_text`, :func:`job_toml_text`, and :func:`write_files`, which writes a set of
files all or nothing. Floats are written with ``repr``, so a CSV round trip is exact.
"""

from __future__ import annotations

import dataclasses
import io
import math
import re
from pathlib import Path

import numpy as np

from .files import write_files  # noqa: F401  (re-exported: the all-or-nothing writer)
from .outputs import note_input
from .model import GRAVITY

__all__ = ["PassData", "VehicleFile", "FieldJob", "ReadOptions", "UNITS", "read_pass",
           "pass_from_arrays", "read_vehicle", "read_job", "load", "from_arrays", "check_job", "pass_csv_text", "pass_mat_bytes",
           "vehicle_toml_text", "job_toml_text", "write_files", "STANDARD_GRAVITY"]

#: The unit "g" [m/s^2] (standard gravity, by definition).
STANDARD_GRAVITY = 9.80665
#: Accepted names of each column (first = canonical).
COLUMN_NAMES = {"t": ("t", "time"), "acc": ("acc", "acceleration"), "x": ("x", "position"),
                "speed": ("speed",)}
#: Units per column: name -> factor to SI.
UNITS = {
    "t": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6},
    "acc": {"m/s^2": 1.0, "g": STANDARD_GRAVITY, "mg": 1e-3 * STANDARD_GRAVITY, "cm/s^2": 1e-2,
            "gal": 1e-2},
    "x": {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "km": 1e3},
    "speed": {"m/s": 1.0, "km/h": 1.0 / 3.6},
}
SI_UNITS = {"t": "s", "acc": "m/s^2", "x": "m", "speed": "m/s"}
#: Relative tolerance on the sample spacing before a record counts as non-uniform.
SAMPLING_TOLERANCE = 1e-3
#: A mean acceleration within this fraction of g counts as "still contains gravity".
GRAVITY_TOLERANCE = 0.25
#: Fewest samples a pass may hold.
MIN_SAMPLES = 32


def _unit_key(unit: str) -> str:
    u = unit.strip().replace(" ", "").replace("²", "^2").replace("**", "^")
    u = re.sub(r"/s2$", "/s^2", u)
    return {"m/s/s": "m/s^2", "ms^-2": "m/s^2", "kph": "km/h", "kmh": "km/h", "sec": "s"}.get(u, u)


@dataclasses.dataclass(frozen=True)
class ReadOptions:
    """How to read pass files.

    Parameters
    ----------
    units : dict
        Column -> unit for columns whose header states none (or, for ``.mat``, all).
    mat_names : dict
        Column -> variable name in ``.mat`` files (default: the column's name).
    resample : bool
        Interpolate non-uniformly sampled records (and records at another rate than the first
        pass) onto a uniform grid at the first pass's rate, instead of refusing them.
    remove_gravity : bool
        Subtract the record's mean from an acceleration whose mean is near g, instead of
        refusing it.
    sampling_tolerance : float
        Largest relative deviation of a time step from the median step.
    """

    units: dict = dataclasses.field(default_factory=dict)
    mat_names: dict = dataclasses.field(default_factory=dict)
    resample: bool = False
    remove_gravity: bool = False
    sampling_tolerance: float = SAMPLING_TOLERANCE

    def __post_init__(self):
        for col, unit in self.units.items():
            if col not in UNITS:
                raise ValueError(f"units: unknown column {col!r}; choose from {', '.join(UNITS)}")
            if unit is not None and _unit_key(unit) not in UNITS[col]:
                raise ValueError(f"--{col}-unit {unit!r} is not a unit of {col}; choose from "
                                 f"{', '.join(UNITS[col])}")
        if not (math.isfinite(self.sampling_tolerance) and 0 < self.sampling_tolerance < 0.5):
            raise ValueError(f"sampling_tolerance must be in (0, 0.5); got {self.sampling_tolerance!r}")


@dataclasses.dataclass
class PassData:
    """One measured pass, in SI units, after the per-file checks.

    Attributes
    ----------
    source : str
        The file (for messages).
    t : ndarray
        Sample times [s], uniform.
    acc : ndarray
        Vehicle acceleration [m/s^2], gravity removed.
    position : ndarray or None
        Wheel position along the record [m]: the ``x`` column or the integral of ``speed``
        (from 0 at the first sample); None when neither column exists.
    mass_kg : float
        Total vehicle mass in this pass [kg].
    x : ndarray or None
        Wheel position from the bridge's left support [m] (set by :func:`load`).
    speed_m_s : float
        Mean speed [m/s] (set by :func:`load`).
    labels : dict
        Column -> its label in the file (for messages).
    kind : str
        ``"csv"``, ``"mat"`` or ``"memory"``.
    lines : ndarray or None
        File line of each sample (CSV, before any resampling).
    info : dict
        What was read and done: columns, units, gravity removed, resampling.
    channels : dict
        For a vehicle with several accelerometers, its channels other than the body's (which is
        ``acc``): name -> acceleration [m/s^2] (or [rad/s^2] for a rotation's), gravity
        removed; empty for the paper's sprung mass. :meth:`readings` gives them all.
    """

    source: str
    t: np.ndarray
    acc: np.ndarray
    position: np.ndarray | None = None
    mass_kg: float = float("nan")
    x: np.ndarray | None = None
    speed_m_s: float = float("nan")
    labels: dict = dataclasses.field(default_factory=dict)
    kind: str = "memory"
    lines: np.ndarray | None = None
    info: dict = dataclasses.field(default_factory=dict)
    position_source: str = ""
    channels: dict = dataclasses.field(default_factory=dict)

    @property
    def sampling_rate_hz(self) -> float:
        return (self.t.size - 1) / (self.t[-1] - self.t[0])

    def readings(self, names) -> dict:
        """The channels ``names`` (the body's first, which is ``acc``) as name -> array."""
        names = tuple(names)
        return {names[0]: self.acc, **{c: self.channels[c] for c in names[1:] if c in self.channels}}

    @property
    def dx_m(self) -> float:
        """Mean distance between samples [m]."""
        return self.speed_m_s / self.sampling_rate_hz

    def where(self, column: str) -> str:
        """``file: column 'name'`` (or ``variable`` for .mat) for messages."""
        label = self.labels.get(column, column)
        return f"{self.source}: {'variable' if self.kind == 'mat' else 'column'} '{label}'"

    def at(self, i: int) -> str:
        """Where sample ``i`` is in the file (a line of a CSV, an element of a .mat vector)."""
        if self.lines is not None:
            return f"line {int(self.lines[i])}"
        return f"element {i + 1}" if self.kind == "mat" else f"sample {i}"


@dataclasses.dataclass(frozen=True)
class VehicleFile:
    """The vehicle and bridge file: m_v, k_v, c_v [SI], the span and its start along the record,
    and what is known of the bridge (optional: its first frequency [Hz], damping ratio and total
    mass [kg], e.g. from a modal test or drawings; the robust estimator then need not identify
    them from the passes)."""

    mass_kg: float
    stiffness_N_m: float
    damping_N_s_m: float
    span_m: float
    start_m: float
    source: str = "vehicle"
    bridge_frequency_hz: float | None = None
    bridge_damping_ratio: float | None = None
    bridge_mass_kg: float | None = None
    acc_delay_s: float = 0.0
    damper_delay_s: float = 0.0
    timing_std_s: float | None = None
    model: object = None

    def to_dict(self) -> dict:
        out = {"file": self.source, "mass_kg": self.mass_kg, "stiffness_N_m": self.stiffness_N_m,
               "damping_N_s_m": self.damping_N_s_m, "span_m": self.span_m, "start_m": self.start_m,
               "bridge_known": self.bridge_known(),
               "timing": {"acc_delay_s": self.acc_delay_s, "damper_delay_s": self.damper_delay_s,
                          "std_s": self.timing_std_s}}
        if self.model is not None:
            from .vehicles import vehicle_to_dict
            out["model"] = vehicle_to_dict(self.model)
            out["sprung_mass_reading"] = {"body_mass_kg": self.mass_kg - self.unsprung_mass_kg,
                                          "stiffness_N_m": self.stiffness_N_m,
                                          "damping_N_s_m": self.damping_N_s_m}
        return out

    def system(self):
        """The vehicle's ``engines.VehicleSystem`` (None for the paper's sprung mass)."""
        return None if self.model is None else self.model.system()

    @property
    def channel_names(self) -> tuple:
        """The vehicle's accelerometer channels, the instrumented body's first (a sprung mass
        has one, read from the ``acc`` column)."""
        system = self.system()
        if system is None:
            return ()
        return (system.primary_sensor,) + tuple(c for c in system.sensors if c != system.primary_sensor)

    @property
    def unsprung_mass_kg(self) -> float:
        """What the sprung-mass reading leaves out of the total mass ``mass_kg`` [kg] (axles)."""
        if self.model is None:
            return 0.0
        return float(self.mass_kg - _sprung_reading(self.model)[0])

    def sprung_mass_kg(self, pass_mass_kg: float) -> float:
        """A pass's body mass in the sprung-mass reading (its total mass less the axles)."""
        return float(pass_mass_kg) - self.unsprung_mass_kg

    def bridge_known(self) -> dict:
        """The bridge's known properties (only those given)."""
        known = {"frequency_hz": self.bridge_frequency_hz, "damping_ratio": self.bridge_damping_ratio,
                 "mass_kg": self.bridge_mass_kg}
        return {k: v for k, v in known.items() if v is not None}


#: Optional ``[bridge]`` keys of a vehicle file -> VehicleFile field.
BRIDGE_KNOWN_KEYS = {"frequency_hz": "bridge_frequency_hz", "damping_ratio": "bridge_damping_ratio",
                     "mass_kg": "bridge_mass_kg"}


def check_bridge_known(where: str, key: str, value) -> float:
    """A known bridge property, checked: ``frequency_hz`` and ``mass_kg`` finite and > 0,
    ``damping_ratio`` in (0, 1). ``where`` names the file and table or the option."""
    return _number(where, key, value, quantity=f"bridge_{key}")


def with_bridge_known(job, given: dict):
    """``job`` with known bridge properties from options (``given``: ``[bridge]`` key ->
    (option name, value or None)) over the vehicle file's, and f1 checked against the passes'
    Nyquist frequency (wherever it came from)."""
    overrides = {BRIDGE_KNOWN_KEYS[key]: check_bridge_known(option, key, value)
                 for key, (option, value) in given.items() if value is not None}
    if overrides:
        job = dataclasses.replace(job, vehicle=dataclasses.replace(job.vehicle, **overrides))
    f1 = job.vehicle.bridge_frequency_hz
    nyquist = 0.5 * min(p.sampling_rate_hz for p in job.passes)
    if f1 is not None and f1 >= nyquist:
        where = (given["frequency_hz"][0] if "bridge_frequency_hz" in overrides
                 else f"{job.vehicle.source}: [bridge] frequency_hz")
        raise ValueError(f"{where}: {f1:g} Hz is not below the passes' Nyquist frequency "
                         f"{nyquist:g} Hz (a bridge's first frequency is a few Hz)")
    return job


@dataclasses.dataclass
class FieldJob:
    """Checked passes (in the order given) and the vehicle, ready for an estimator."""

    vehicle: VehicleFile
    passes: list
    band_m: tuple
    job_source: str | None = None
    mass_source: str = "--mass"


# --------------------------------------------------------------------------------------------
# reading pass files

_HEADER_CELL = re.compile(r"^\s*\"?\s*([^\[\]()\"]*?)\s*(?:[\[(]\s*([^\])]*?)\s*[\])])?\s*\"?\s*$")


def _canonical(name: str):
    low = name.strip().lower()
    for col, names in COLUMN_NAMES.items():
        if low in names:
            return col
    return None


def _read_csv(path: Path, channel_names=()) -> tuple[dict, dict, dict, np.ndarray, list]:
    """Columns (SI-less raw values), labels, header units, line numbers, ignored columns.

    ``channel_names`` (the vehicle's accelerometers, the body's first): header cells naming
    one (case-insensitive) are read as ``channel:<name>`` columns; the body's stands for
    ``acc`` when there is no ``acc`` column, and ``acc`` for the body's when it is not named."""
    wanted = {c.lower(): c for c in channel_names}
    text = _decode(path, path.read_bytes())
    header = header_line = delim = None
    rows, linenos = [], []
    for lineno, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        if header is None:
            delim = next((d for d in (",", ";", "\t") if d in s), ",")
            header, header_line = [c for c in s.split(delim)], lineno
            continue
        rows.append(s)
        linenos.append(lineno)
    if header is None:
        raise ValueError(f"{path}: no header line (expected e.g. 't [s],acc [m/s^2]')")
    labels, units, index, ignored = {}, {}, {}, []
    for j, cell in enumerate(header):
        m = _HEADER_CELL.match(cell)
        name = m.group(1) if m else cell.strip()
        col = _canonical(name)
        if col is None and name.strip().lower() in wanted:
            col = f"channel:{wanted[name.strip().lower()]}"
        if col is None:
            ignored.append(name)
            continue
        if col in index:
            raise ValueError(f"{path}: line {header_line}: columns '{labels[col]}' and '{name}' "
                             f"both give {col}; keep one")
        index[col], labels[col] = j, name
        if m and m.group(2):
            units[col] = m.group(2)
    body = f"channel:{channel_names[0]}" if channel_names else None
    if "acc" not in index and body in index:          # the body's channel is the acceleration
        index["acc"], labels["acc"] = index.pop(body), labels.pop(body)
        if body in units:
            units["acc"] = units.pop(body)
    for col in ("t", "acc"):
        if col not in index:
            named = f" (or the body's channel '{channel_names[0]}')" if col == "acc" and channel_names else ""
            raise ValueError(f"{path}: no '{col}' column (the header, line {header_line}, has "
                             f"{', '.join(repr(c.strip()) for c in header)}); a pass needs "
                             f"'t' and 'acc'{named}")
    data = np.empty((len(rows), len(header)))
    for k, row in enumerate(rows):
        cells = row.split(delim)
        if len(cells) != len(header):
            raise ValueError(f"{path}: line {linenos[k]}: {len(cells)} cells, but the header has "
                             f"{len(header)} columns")
        try:
            data[k] = [float(c) for c in cells]
        except ValueError:
            for j, c in enumerate(cells):
                try:
                    float(c)
                except ValueError:
                    what = "an empty cell" if not c.strip() else f"{c.strip()!r} is not a number"
                    if re.fullmatch(r"\s*[-+]?\d+,\d*([eE][-+]?\d+)?\s*", c):
                        what += " (a decimal comma? write numbers with a decimal point)"
                    col = next((k2 for k2, v in index.items() if v == j), None)
                    label = f"column '{labels[col]}'" if col else f"column {j + 1}"
                    raise ValueError(f"{path}: {label}: line {linenos[k]}: {what}") from None
    columns = {col: data[:, j].copy() for col, j in index.items()}
    return columns, labels, units, np.asarray(linenos), ignored


def _decode(path: Path, raw: bytes) -> str:
    """A CSV's text (UTF-8, with or without a byte-order mark); other bytes are an error that
    names the file and the line."""
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise ValueError(f"{path}: line {line}: not UTF-8 text (byte 0x{raw[exc.start]:02x}); save "
                         f"the file as UTF-8 (or plain ASCII)") from None


#: Bytes per item of the MATLAB v5 numeric data types (miINT8 ... miUTF32); 14 is miMATRIX,
#: 15 miCOMPRESSED.
_MAT5_ITEM = {1: 1, 2: 1, 3: 2, 4: 2, 5: 4, 6: 4, 7: 4, 9: 8, 12: 8, 13: 8, 16: 1, 17: 2, 18: 4}
#: Largest decompressed variable of a .mat pass file [bytes] (a zip bomb is refused unread).
MAT_MAX_BYTES = 1 << 30


#: MATLAB v5 array classes (the low byte of an array's flags): 6-15 are numeric.
_MAT5_CLASSES = {1: "a cell array", 2: "a struct", 3: "an object", 4: "text", 5: "a sparse matrix",
                 16: "a function handle", 17: "an opaque object"}


def _mat5_tags(data, pos: int, end: int, endian: str, padded: bool):
    """(type, offset of the data, bytes) of each data element in ``data[pos:end]`` (MATLAB 5
    MAT-file format, "Data Element Format"), each tag checked: complete, of a known type, inside
    its parent, numeric data of whole items."""
    import struct

    while pos < end:
        if end - pos < 8:
            raise ValueError(f"a data element's tag at byte {pos} is cut short")
        first, second = struct.unpack_from(endian + "II", data, pos)
        if first >> 16:                                    # a small element: data in the tag
            mtype, size = first & 0xFFFF, first >> 16
            if size > 4 or mtype not in _MAT5_ITEM or size % _MAT5_ITEM[mtype]:
                raise ValueError(f"a small data element at byte {pos} has type {mtype} and "
                                 f"{size} bytes")
            yield mtype, pos + 4, size
            pos += 8
            continue
        mtype, size, body = first, second, pos + 8
        if body + size > end:
            raise ValueError(f"a data element at byte {pos} ({size} bytes) runs past its end")
        if mtype not in (14, 15) and (mtype not in _MAT5_ITEM or size % _MAT5_ITEM[mtype]):
            raise ValueError(f"a data element at byte {pos} has type {mtype} and {size} bytes")
        yield mtype, body, size
        pos = body + (-(-size // 8) * 8 if padded else size)


def _mat5_array(data, body: int, size: int, endian: str, depth: int) -> tuple[str, str]:
    """(name, what it holds) of an array element: "numeric" for a numeric array whose flags,
    dimensions and data agree (real part, and imaginary part iff flagged complex, each of
    prod(dims) items), else a description; nested arrays (cells, structs) checked as tags."""
    import struct

    if depth > 16:
        raise ValueError("arrays nested more than 16 deep")
    subs = list(_mat5_tags(data, body, body + size, endian, True))
    for mtype, b, n in subs:
        if mtype == 14:
            _mat5_array(data, b, n, endian, depth + 1)
        elif mtype == 15:
            raise ValueError(f"a compressed element inside an array at byte {b - 8}")
    if not subs:
        return "", "an empty array"
    if len(subs) < 3 or subs[0][0] not in (5, 6) or subs[0][2] != 8 or subs[1][0] != 5 \
            or subs[1][2] < 8 or subs[2][0] not in (1, 2):
        raise ValueError(f"the array at byte {body - 8} lacks its flags, dimensions or name")
    flags = struct.unpack_from(endian + "I", data, subs[0][1])[0]
    cls, cplx = flags & 0xFF, bool(flags & 0x0800)
    dims = struct.unpack_from(endian + f"{subs[1][2] // 4}i", data, subs[1][1])
    name = bytes(data[subs[2][1]:subs[2][1] + subs[2][2]]).decode("latin-1")
    if min(dims) < 0:
        raise ValueError(f"variable '{name}': negative dimensions {dims}")
    if not 6 <= cls <= 15:
        return name, _MAT5_CLASSES.get(cls, f"an array of unknown class {cls}")
    parts = subs[3:]
    count = math.prod(dims)
    if len(parts) != 1 + cplx or any(t not in _MAT5_ITEM or n // _MAT5_ITEM[t] != count
                                     for t, _, n in parts):
        raise ValueError(f"variable '{name}': its {len(parts)} data parts do not hold the "
                         f"{count} {'complex ' if cplx else ''}values its dimensions {dims} need")
    return name, "numeric"


def _mat5_variables(data, pos: int, end: int, endian: str) -> dict:
    """Variable name -> what it holds (see :func:`_mat5_array`) of a v5 file's top level,
    compressed variables inflated (at most :data:`MAT_MAX_BYTES`)."""
    import zlib

    out = {}
    for mtype, body, size in _mat5_tags(data, pos, end, endian, False):
        if mtype == 14:
            name, what = _mat5_array(data, body, size, endian, 0)
            out[name] = what
        elif mtype == 15:
            inflate = zlib.decompressobj()
            try:
                inner = inflate.decompress(bytes(data[body:body + size]), MAT_MAX_BYTES)
            except zlib.error as exc:
                raise ValueError(f"a compressed variable at byte {body - 8} does not inflate "
                                 f"({exc})") from None
            if inflate.unconsumed_tail:
                raise ValueError(f"a compressed variable at byte {body - 8} inflates beyond "
                                 f"{MAT_MAX_BYTES >> 20} MiB")
            for mt, b, n in _mat5_tags(inner, 0, len(inner), endian, False):
                if mt != 14:
                    raise ValueError(f"a compressed variable at byte {body - 8} holds no array")
                name, what = _mat5_array(inner, b, n, endian, 0)
                out[name] = what
        else:
            raise ValueError(f"a top-level data element at byte {body - 8} is not a variable")
    return out


def _check_mat_structure(path: Path):
    """A v5 .mat file's variables (name -> what it holds), its structure checked before scipy
    reads it; None for other versions (scipy reads or refuses those itself).

    scipy's reader (1.17) dereferences an unknown data type or follows a complex flag to an
    imaginary part that is not there, in C, and kills the process (a segmentation fault, found
    by the property tests of issue 13), which no ``except`` can turn into a message."""
    raw = path.read_bytes()
    if len(raw) < 128 or 0 in raw[:4] or raw[126:128] not in (b"IM", b"MI"):
        return None                                        # v4 or not a .mat: scipy says which
    if raw[124:126] not in (b"\x00\x01", b"\x01\x00"):
        return None                                        # v7.3 (HDF5) and others: scipy says
    try:
        return _mat5_variables(memoryview(raw), 128, len(raw), "<" if raw[126:128] == b"IM" else ">")
    except (ValueError, OverflowError) as exc:
        raise ValueError(f"{path}: not a readable MATLAB .mat file (a damaged file: {exc})") from None


def _read_mat(path: Path, names: dict, channel_names=()) -> tuple[dict, dict, list]:
    from scipy import io as sio

    held = _check_mat_structure(path)
    wanted = None
    names = dict(names)
    cols = ["t", "acc", "x", "speed"]
    for c in channel_names[1:]:                  # the vehicle's other channels, by their names
        names[f"channel:{c}"] = c
        cols.append(f"channel:{c}")
    if channel_names and not names.get("acc") and held is not None and "acc" not in held \
            and channel_names[0] in held:
        names["acc"] = channel_names[0]          # the body's channel is the acceleration
    if held is not None:            # read only the numeric variables a pass needs (checked)
        for col in cols:
            name = names.get(col) or col
            if held.get(name, "numeric") != "numeric":
                raise ValueError(f"{path}: variable '{name}': must be a real numeric vector; got "
                                 f"{held[name]}")
        wanted = [n for n in (names.get(c) or c for c in cols) if n in held]
    try:
        content = sio.loadmat(path, squeeze_me=True, variable_names=wanted)
    except NotImplementedError:
        raise ValueError(f"{path}: a MATLAB v7.3 (HDF5) file, which scipy cannot read; save it "
                         f"with save(..., '-v7')") from None
    except Exception as exc:           # scipy raises ValueError, TypeError, OSError... for non-mat files
        raise ValueError(f"{path}: not a readable MATLAB .mat file ({exc})") from None
    variables = sorted(held) if held is not None else sorted(k for k in content if not k.startswith("__"))
    columns, labels = {}, {}
    for col in cols:
        name = names.get(col) or col
        if name not in content:
            if col in ("t", "acc") or (names.get(col) and not col.startswith("channel:")):
                option = f"--mat-{col}"
                raise ValueError(f"{path}: no variable '{name}' for {col} (the file holds "
                                 f"{', '.join(variables) or 'no variables'}); name it with {option}")
            continue
        arr = np.asarray(content[name])
        if arr.dtype.kind not in "fiu" or arr.ndim != 1:
            raise ValueError(f"{path}: variable '{name}': must be a real numeric vector; got "
                             f"{arr.dtype} of shape {arr.shape}")
        columns[col], labels[col] = arr.astype(float), name
    ignored = [v for v in variables if v not in labels.values()]
    return columns, labels, ignored


def _resolve_units(p: PassData, header_units: dict, options: ReadOptions) -> dict:
    out = {}
    for col in labels_present(p):
        stated = header_units.get(col)
        given = options.units.get(col)
        if stated is not None and given is not None and _unit_key(stated) != _unit_key(given):
            raise ValueError(f"{p.where(col)}: the header states unit '{stated}' but "
                             f"--{col}-unit says '{given}'")
        unit = stated if stated is not None else given
        if unit is None:
            out[col] = (SI_UNITS[col], "assumed")
            continue
        key = _unit_key(unit)
        if key not in UNITS[col]:
            raise ValueError(f"{p.where(col)}: unknown unit '{unit}'; choose from "
                             f"{', '.join(UNITS[col])}")
        out[col] = (key, "header" if stated is not None else "option")
    return out


def labels_present(p: PassData) -> list:
    return [c for c in ("t", "acc", "x", "speed") if c in p.labels]


def _check_finite(p: PassData, col: str, values: np.ndarray) -> None:
    bad = ~np.isfinite(values)
    if bad.any():
        i = int(np.argmax(bad))
        more = f" ({int(bad.sum())} such samples)" if bad.sum() > 1 else ""
        raise ValueError(f"{p.where(col)}: {p.at(i)}: the sample is {float(values[i])}{more}; every "
                         f"sample must be finite (fill or cut the gap first)")


def _check_time(p: PassData, t: np.ndarray, options: ReadOptions) -> bool:
    """Raise unless ``t`` is increasing; return whether it needs resampling."""
    dt = np.diff(t)
    if (dt <= 0).any():
        i = int(np.argmax(dt <= 0))
        raise ValueError(f"{p.where('t')}: time is not increasing at {p.at(i + 1)}: "
                         f"{float(t[i + 1])!r} s after {float(t[i])!r} s")
    step = float(np.median(dt))
    dev = np.abs(dt - step)
    if dev.max() > options.sampling_tolerance * step:
        if options.resample:
            return True
        i = int(np.argmax(dev))
        raise ValueError(f"{p.where('t')}: sampling is not uniform: the step at {p.at(i + 1)} is "
                         f"{dt[i]:.6g} s against a median of {step:.6g} s (tolerance "
                         f"{100 * options.sampling_tolerance:g} %); pass --resample to "
                         f"interpolate onto a uniform grid")
    return False


def _resample(p: PassData, fs: float) -> None:
    from scipy.interpolate import CubicSpline

    t_old = p.t
    count = int(math.floor((t_old[-1] - t_old[0]) * fs * (1 + 1e-12))) + 1
    t_new = t_old[0] + np.arange(count) / fs
    p.acc = CubicSpline(t_old, p.acc)(t_new)
    p.channels = {c: CubicSpline(t_old, v)(t_new) for c, v in p.channels.items()}
    if p.position is not None:
        p.position = CubicSpline(t_old, p.position)(t_new)
    p.info["resampled"] = {"from_samples": int(t_old.size), "to_samples": int(count),
                           "sampling_rate_hz": fs, "method": "cubic spline"}
    p.t, p.lines = t_new, None


#: Sampling rates [Hz] below this are implausible for drive-by measurements (records are
#: sampled at 100 Hz to 10 kHz): a time column in ms read as s gives 1 Hz.
PLAUSIBLE_RATE_HZ = 20.0


def _rate_warning(p: PassData, t_unit: tuple) -> None:
    """A warning for an implausibly low sampling rate, with the likely cause when the time
    column's unit was assumed."""
    fs = p.sampling_rate_hz
    if fs >= PLAUSIBLE_RATE_HZ:
        return
    unit, origin = t_unit
    hint = (f"; no unit was stated, so {unit} was assumed: if the column is in ms, say "
            f"'t [ms]' in the header or give --t-unit ms" if origin == "assumed" else "")
    p.info.setdefault("warnings", []).append(
        f"{p.where('t')}: the sampling rate is {fs:.3g} Hz, implausibly low for a drive-by "
        f"record (100 Hz - 10 kHz){hint}")


def _check_gravity(p: PassData, options: ReadOptions, unit_origin: str) -> None:
    mean = float(np.mean(p.acc))
    if abs(abs(mean) - GRAVITY) <= GRAVITY_TOLERANCE * GRAVITY:
        if options.remove_gravity:
            p.acc = p.acc - mean
            p.info["gravity_removed_m_s2"] = mean
            return
        raise ValueError(f"{p.where('acc')}: the mean acceleration is {mean:.4g} m/s^2, near "
                         f"g = {GRAVITY} m/s^2: the record still contains gravity; the estimator "
                         f"needs it removed (pass --remove-gravity to subtract it: one constant "
                         f"for every pass, the mean of the passes' means)")
    p.info["gravity_removed_m_s2"] = 0.0
    if unit_origin == "assumed" and abs(abs(mean) - 1.0) <= GRAVITY_TOLERANCE:
        p.info.setdefault("warnings", []).append(
            f"{p.where('acc')}: mean {mean:.3g} m/s^2 with no unit stated: if the column is in g "
            f"(with gravity), say so ('acc [g]' or --acc-unit g)")


def read_pass(path, options: ReadOptions | None = None, *, mass_kg: float = float("nan"),
              channels=()) -> PassData:
    """Read one pass file (``.csv`` or ``.mat``) and run the per-file checks.

    Converts to SI, checks that the time increases and is uniform (or resamples it when
    ``options.resample``), that every sample is finite, that the acceleration does not still
    contain gravity (or removes it when ``options.remove_gravity``), and that positions (``x``)
    increase and speeds are positive. ``channels``: the vehicle's accelerometer channels
    (:attr:`VehicleFile.channel_names`, the body's first), read from columns (variables) of
    their names.
    """
    options = options or ReadOptions()
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{path}: is a folder, not a pass file")
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such pass file")
    note_input(path)                   # never an output of this command (scenarios.outputs)
    suffix = path.suffix.lower()
    if suffix == ".mat":
        columns, labels, ignored = _read_mat(path, options.mat_names, tuple(channels))
        header_units, lines, kind = {}, None, "mat"
    elif suffix in (".csv", ".txt", ".tsv"):
        columns, labels, header_units, lines, ignored = _read_csv(path, tuple(channels))
        kind = "csv"
    else:
        raise ValueError(f"{path}: unknown pass file type {suffix!r}; use .csv or .mat")
    return _checked_pass(str(path), kind, columns, labels, header_units, lines, ignored, options,
                         mass_kg, tuple(channels))


def pass_from_arrays(name: str, t, acc, *, x=None, speed=None, mass_kg: float = float("nan"),
                     options: ReadOptions | None = None, channels: dict | None = None) -> PassData:
    """A pass from in-memory SI arrays (e.g. a simulated record), with the checks of
    :func:`read_pass`; ``name`` stands for the file in messages; ``channels``: a vehicle's
    accelerometer channels other than the body's (``acc``), name -> acceleration [m/s^2]."""
    columns = {"t": t, "acc": acc}
    if x is not None:
        columns["x"] = x
    if speed is not None:
        columns["speed"] = speed
    for c, v in (channels or {}).items():
        columns[f"channel:{c}"] = v
    columns = {k: np.array(v, dtype=float).ravel() for k, v in columns.items()}
    units = {k: SI_UNITS.get(k, "m/s^2") for k in columns}
    return _checked_pass(name, "memory", columns, {k: k.removeprefix("channel:") for k in columns},
                         units, None, [], options or ReadOptions(), mass_kg)


#: Units of a vehicle's other channels: an acceleration's, or a rotation's (a pitch channel).
CHANNEL_UNITS = {**UNITS["acc"], "rad/s^2": 1.0}


def _channel_units(p: PassData, chans: dict, header_units: dict, options: ReadOptions) -> dict:
    """Each other channel's unit: stated in its header cell, else --acc-unit's, else SI."""
    out = {}
    for col in chans:
        stated = header_units.get(col)
        unit = stated if stated is not None else options.units.get("acc")
        if unit is None:
            out[col] = ("m/s^2", "assumed")
            continue
        key = _unit_key(unit)
        if key not in CHANNEL_UNITS:
            raise ValueError(f"{p.where(col)}: unknown unit '{unit}'; choose from "
                             f"{', '.join(CHANNEL_UNITS)}")
        out[col] = (key, "header" if stated is not None else "option")
    return out


def _checked_pass(source, kind, columns, labels, header_units, lines, ignored, options,
                  mass_kg, channel_names=()) -> PassData:
    chans = {c: columns.pop(c) for c in list(columns) if c.startswith("channel:")}
    p = PassData(source=source, t=columns["t"], acc=columns["acc"], mass_kg=mass_kg,
                 labels=labels, kind=kind, lines=lines)
    units = _resolve_units(p, header_units, options)
    chan_units = _channel_units(p, chans, header_units, options)
    n = p.t.size
    for col, values in {**columns, **chans}.items():
        if values.size != n:
            raise ValueError(f"{p.where(col)}: {values.size} samples, but '{labels['t']}' has {n}")
    if n < MIN_SAMPLES:
        raise ValueError(f"{p.where('t')}: only {n} samples; a pass needs at least {MIN_SAMPLES}")
    if "x" in columns and "speed" in columns:
        ignored.append(labels.pop("speed"))
        del columns["speed"]
        del units["speed"]
    for col, values in columns.items():
        _check_finite(p, col, values)
        columns[col] = values * UNITS[col][units[col][0]]
    for col, values in chans.items():
        _check_finite(p, col, values)
        chans[col] = values * CHANNEL_UNITS[chan_units[col][0]]
    p.t, p.acc = columns["t"], columns["acc"]
    p.channels = {c.removeprefix("channel:"): v for c, v in chans.items()}
    needs_resampling = _check_time(p, p.t, options)
    _rate_warning(p, units["t"])
    if "x" in columns:
        p.position, p.position_source = columns["x"], p.where("x")
        dxs = np.diff(p.position)
        if (dxs <= 0).any():
            i = int(np.argmax(dxs <= 0))
            raise ValueError(f"{p.where('x')}: position is not increasing at {p.at(i + 1)} "
                             f"({float(p.position[i + 1])!r} m after {float(p.position[i])!r} m): the vehicle "
                             f"must drive forward through the record")
    elif "speed" in columns:
        v = columns["speed"]
        if (v <= 0).any():
            i = int(np.argmax(v <= 0))
            raise ValueError(f"{p.where('speed')}: {p.at(i)}: speed {float(v[i])!r} m/s; it must be > 0 "
                             f"(the vehicle drives forward)")
        p.position = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(p.t))])
        p.position_source = p.where("speed")
    p.info.update({"file": source, "format": kind,
                   "columns": {c: labels[c] for c in labels_present(p)},
                   "units": {c: f"{u} ({origin})" for c, (u, origin) in units.items()},
                   "ignored_columns": ignored, "samples_read": int(n)})
    if chans:
        p.info["channels"] = {c.removeprefix("channel:"): f"{labels[c]} [{u} ({origin})]"
                              for c, (u, origin) in chan_units.items()}
    if needs_resampling:
        _resample(p, 1.0 / float(np.median(np.diff(p.t))))
    _check_gravity(p, options, units["acc"][1])
    for name in list(p.channels):                # the other channels: gravity as the body's
        if chan_units[f"channel:{name}"][0] != "rad/s^2":
            p.channels[name] = _channel_gravity(p, name, p.channels[name], options)
    if channel_names:
        p.info.setdefault("channels", {})[channel_names[0]] = f"{labels['acc']} (the acc column)"
    return p


def _channel_gravity(p: PassData, name: str, values, options: ReadOptions):
    """A channel's gravity, as :func:`_check_gravity` treats the body's: refused, or removed
    with ``options.remove_gravity`` (the mean, recorded per channel)."""
    mean = float(np.mean(values))
    if abs(abs(mean) - GRAVITY) > GRAVITY_TOLERANCE * GRAVITY:
        return values
    if not options.remove_gravity:
        raise ValueError(f"{p.where('channel:' + name)}: the mean acceleration is {mean:.4g} m/s^2, "
                         f"near g: the record still contains gravity (pass --remove-gravity)")
    p.info.setdefault("gravity_removed_channels_m_s2", {})[name] = mean
    return values - mean


# --------------------------------------------------------------------------------------------
# vehicle and job files

def _toml(path: Path, what: str) -> dict:
    from .files import read_toml
    return read_toml(path, what, allow_empty=True)     # an empty one lacks its required keys


def _number(path, key, value, *, quantity: str) -> float:
    """``value`` checked against the range of ``quantity`` (:data:`scenarios.validate.LIMITS`),
    the message naming ``path`` (the file or option) and ``key``."""
    from . import validate
    return float(validate.quantity(value, f"{path}: {key}", quantity))


def _only(path, where, section: dict, allowed) -> None:
    unknown = sorted(set(section) - set(allowed))
    if unknown:
        raise ValueError(f"{path}: {where}unknown keys {unknown}; allowed: {sorted(allowed)}")


def _sprung_reading(model) -> tuple:
    """(m, k, c): a vehicle model's sprung-mass reading (its ``sprung_mass_equivalent``; for a
    general linear vehicle without one, its body DOF on what holds it)."""
    reading = getattr(model, "sprung_mass_equivalent", None)
    if reading is not None:
        return tuple(float(v) for v in reading())
    system = model.system()
    b = system.body_dof
    k = float(system.stiffness[b, b]) or float(system.contact_stiffness[0])
    c = float(system.damping[b, b]) or float(system.contact_damping[0]) or 1e-3 * k
    return float(system.mass[b, b]), k, c


def _vehicle_model(path, sec: dict) -> dict:
    """A ``[vehicle]`` table naming a model (``model = "quarter_car"`` with its fields,
    ``preset = "golden-car"``, or ``model = "linear"``: ``scenarios.vehicles``): the model and
    its sprung-mass reading as the VehicleFile's mass (the total), stiffness and damping."""
    from .vehicles import SprungMass, vehicle_from_dict

    try:
        model = vehicle_from_dict(sec)
        system = model.system()
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{path}: {exc}") from None
    body, k, c = _sprung_reading(model)
    if isinstance(model, SprungMass):
        return {"mass_kg": body, "stiffness_N_m": k, "damping_N_s_m": c}
    return {"mass_kg": float(system.total_mass_kg), "stiffness_N_m": k, "damping_N_s_m": c,
            "model": model}


def read_vehicle(path) -> VehicleFile:
    """Read the vehicle file (``[vehicle]`` m_v, k_v, c_v, or a vehicle model by ``model`` or
    ``preset`` as in a scenario file; ``[bridge]`` span, start, and the optional known
    ``frequency_hz``, ``damping_ratio``, ``mass_kg``)."""
    path = Path(path)
    data = _toml(path, "vehicle")
    _only(path, "", data, ("vehicle", "bridge", "timing"))
    out = {}
    sections = (("vehicle", ("mass_kg", "stiffness_N_m", "damping_N_s_m")),
                ("bridge", ("span_m", "start_m")))
    vsec = data.get("vehicle")
    if isinstance(vsec, dict) and ("model" in vsec or "preset" in vsec):
        out.update(_vehicle_model(path, vsec))
        sections = sections[1:]
    for section, keys in sections:
        sec = data.get(section)
        if not isinstance(sec, dict):
            raise ValueError(f"{path}: no [{section}] table (it holds {', '.join(keys)})")
        optional = tuple(BRIDGE_KNOWN_KEYS) if section == "bridge" else ()
        _only(path, f"[{section}] ", sec, keys + optional)
        for key in keys:
            if key not in sec:
                raise ValueError(f"{path}: [{section}] {key} is missing")
            out[key] = _number(path, f"[{section}] {key}", sec[key], quantity=key)
        for key in optional:
            if key in sec:
                out[BRIDGE_KNOWN_KEYS[key]] = check_bridge_known(f"{path}: [bridge]", key, sec[key])
    out.update(_timing(path, data.get("timing")))
    return VehicleFile(source=str(path), **out)


#: Optional ``[timing]`` keys of a vehicle file -> VehicleFile field.
TIMING_KEYS = {"acc_delay_s": "acc_delay_s", "damper_delay_s": "damper_delay_s", "std_s": "timing_std_s"}


def _timing(path, sec) -> dict:
    """The vehicle file's optional ``[timing]`` table, checked: delays finite with |delay| < 1 s,
    the standard uncertainty >= 0."""
    if sec is None:
        return {}
    if not isinstance(sec, dict):
        raise ValueError(f"{path}: timing must be a table ([timing]) of {', '.join(TIMING_KEYS)}")
    _only(path, "[timing] ", sec, tuple(TIMING_KEYS))
    out = {}
    for key, field in TIMING_KEYS.items():
        if key in sec:
            out[field] = _number(path, f"[timing] {key}", sec[key],
                                 quantity="timing_std_s" if key == "std_s" else "delay_s")
    return out


def read_job(path) -> dict:
    """Read a job file: ``{"vehicle": Path, "passes": [{"file": Path, "mass_kg"?, ...}]}``."""
    path = Path(path)
    data = _toml(path, "job")
    _only(path, "", data, ("vehicle", "passes"))
    base = path.parent
    if not isinstance(data.get("vehicle"), str) or not data["vehicle"].strip() or "\0" in data["vehicle"]:
        raise ValueError(f"{path}: vehicle must name the vehicle file (a string path)")
    passes = data.get("passes")
    if not isinstance(passes, list) or not passes:
        raise ValueError(f"{path}: no [[passes]] (each with file and mass_kg or added_mass_kg)")
    out = []
    for i, entry in enumerate(passes, 1):
        where = f"passes[{i}]"
        if not isinstance(entry, dict):
            raise ValueError(f"{path}: {where} must be a table")
        _only(path, f"{where}: ", entry, ("file", "mass_kg", "added_mass_kg", "speed_m_s",
                                           "bridge_start_m"))
        if not isinstance(entry.get("file"), str) or not entry["file"].strip() or "\0" in entry["file"]:
            raise ValueError(f"{path}: {where}.file must name the pass file (a string path)")
        if ("mass_kg" in entry) == ("added_mass_kg" in entry):
            raise ValueError(f"{path}: {where} needs exactly one of mass_kg and added_mass_kg")
        item = {"file": base / entry["file"]}
        for key in ("mass_kg", "added_mass_kg", "speed_m_s", "bridge_start_m"):
            if key in entry:
                item[key] = _number(path, f"{where}.{key}", entry[key],
                                    quantity="start_m" if key == "bridge_start_m" else key)
        if item.get("added_mass_kg", 0.0) < 0:
            raise ValueError(f"{path}: {where}.added_mass_kg must be >= 0; got {item['added_mass_kg']}")
        out.append(item)
    return {"vehicle": base / data["vehicle"], "passes": out}


# --------------------------------------------------------------------------------------------
# the whole job

def _check_masses(passes, source: str) -> None:
    masses = [p.mass_kg for p in passes]
    for i in range(1, len(masses)):
        if masses[i] < masses[i - 1]:
            raise ValueError(f"{source}: the pass masses are not increasing: pass {i + 1} "
                             f"({passes[i].source}) has {masses[i]:g} kg after pass {i} "
                             f"({passes[i - 1].source}) with {masses[i - 1]:g} kg; order the "
                             f"passes from the lightest to the heaviest")
    if masses[-1] <= masses[0]:
        raise ValueError(f"{source}: the pass masses are not increasing: every pass has "
                         f"{masses[0]:g} kg; the double-pass method needs added mass")


def _check_vehicle_dynamics(passes, vehicle: VehicleFile) -> None:
    """The suspension's frequency and damping ratio with each pass's mass, in the range the
    estimators compute in and below the pass's Nyquist frequency (scenarios.validate): the
    vehicle file's numbers may each be in range and still combine into a degenerate vehicle."""
    from .validate import InvalidNumber, vehicle_dynamics
    for p in passes:
        try:
            vehicle_dynamics(f"{vehicle.source} with {p.source} ({p.mass_kg:g} kg)",
                             vehicle.sprung_mass_kg(p.mass_kg), vehicle.stiffness_N_m,
                             vehicle.damping_N_s_m, p.sampling_rate_hz)
        except InvalidNumber as exc:       # with the likely cause, if the rate was implausible
            hints = [w for w in p.info.get("warnings", []) if "implausibly low" in w]
            raise InvalidNumber(f"{exc}" + (f" (note: {hints[0]})" if hints else "")) from None


def _locate(p: PassData, start_m: float, speed_m_s, vehicle_source: str) -> None:
    if p.position is not None and speed_m_s is not None:
        p.info.setdefault("warnings", []).append(
            f"{p.source}: positions from its own {p.position_source.split(': ')[-1]}; the speed "
            f"{speed_m_s:g} m/s given for it (--speed or speed_m_s) is not used")
    if p.position is None:
        if speed_m_s is None:
            raise ValueError(f"{p.source}: no 'x' or 'speed' column and no speed given: add one "
                             f"of those columns, or give --speed (m/s) or speed_m_s in the job file")
        p.position = speed_m_s * (p.t - p.t[0])
        p.position_source = f"{p.where('t')} at {speed_m_s:g} m/s"
    p.x = p.position - start_m
    p.speed_m_s = float((p.x[-1] - p.x[0]) / (p.t[-1] - p.t[0]))
    p.info["bridge_start_m"] = start_m
    p.info["bridge_start_from"] = vehicle_source


def _check_band(p: PassData, band_m) -> None:
    from estimator.band import check_band
    try:
        check_band(band_m, p.dx_m)
    except ValueError as exc:
        raise ValueError(f"{p.where('t')}: the sampling rate {p.sampling_rate_hz:.6g} Hz at "
                         f"{p.speed_m_s:.4g} m/s is too low for the roughness band "
                         f"{band_m[0]:g}-{band_m[1]:g} m: {exc}") from None


def _check_overlap(passes) -> None:
    lo = max(p.x[0] for p in passes)
    hi = min(p.x[-1] for p in passes)
    if hi <= lo:
        spans = "; ".join(f"{p.position_source} covers x = {p.x[0]:.3f} .. {p.x[-1]:.3f} m"
                          for p in passes)
        raise ValueError(f"the passes do not overlap (positions from the bridge's left support): "
                         f"{spans}")


def _check_coverage(p: PassData, vehicle: VehicleFile) -> None:
    tol = 0.5 * p.dx_m
    if p.x[0] > tol or p.x[-1] < vehicle.span_m - tol:
        start = p.info["bridge_start_m"]
        raise ValueError(f"{p.position_source}: the record covers x = {p.x[0]:.3f} .. "
                         f"{p.x[-1]:.3f} m from the bridge's left support, which does not cover "
                         f"the bridge (0 .. {vehicle.span_m:g} m); the left support is at "
                         f"{start:g} m along the record ({p.info['bridge_start_from']})")


def load(pass_files=(), *, job=None, vehicle=None, masses_kg=None, added_masses_kg=None,
         speed_m_s=None, band_m=None, options: ReadOptions | None = None) -> FieldJob:
    """Read and check a whole estimate's input: the passes, the vehicle file, the masses.

    Give either ``job`` (a job file) or ``pass_files`` with ``vehicle`` and one of
    ``masses_kg`` (total per pass) or ``added_masses_kg`` (on top of m_v). ``speed_m_s`` is the
    speed of passes whose files have neither ``x`` nor ``speed``.

    The checks run in this order: each file (:func:`read_pass`), the masses, the sampling rate
    against ``band_m`` (default ``estimator.band.DEFAULT_BAND_M``), the overlap of the passes,
    their coverage of the bridge.
    """
    from estimator.band import DEFAULT_BAND_M, check_band

    options = options or ReadOptions()
    try:
        band_m = check_band(DEFAULT_BAND_M if band_m is None else band_m)
    except ValueError as exc:
        raise ValueError(f"--band: {exc}") from None
    if speed_m_s is not None:
        _number("--speed", "the speed", speed_m_s, quantity="speed_m_s")
    entries, job_source = [], None
    if job is not None:
        if pass_files or vehicle is not None or masses_kg or added_masses_kg:
            raise ValueError(f"{job}: give the passes, vehicle and masses either in the job file "
                             f"or on the command line, not both")
        spec = read_job(job)
        job_source, vehicle = str(job), spec["vehicle"]
        entries = spec["passes"]
        mass_source = f"{job}: passes[].mass_kg"
    else:
        if not pass_files:
            raise ValueError("no pass files: give two or more (or --job JOB.toml)")
        if vehicle is None:
            raise ValueError("no vehicle file: give --vehicle VEHICLE.toml (m_v, k_v, c_v and the "
                             "bridge's span and start)")
        given = masses_kg if masses_kg else added_masses_kg
        option = "--mass" if masses_kg else "--added-mass"
        if masses_kg and added_masses_kg:
            raise ValueError("give --mass or --added-mass, not both")
        if not given:
            raise ValueError("no pass masses: give --mass M1 M2 ... (the vehicle's total mass in "
                             "each pass [kg]) or --added-mass A1 A2 ...")
        if len(given) != len(pass_files):
            raise ValueError(f"{option}: {len(given)} values for {len(pass_files)} pass files")
        for path, m in zip(pass_files, given):
            _number(option, "each mass", m, quantity="mass_kg" if masses_kg else "added_mass_kg")
            if m < 0:
                raise ValueError(f"{option}: each added mass must be >= 0 [kg]; got {m:g}")
            entries.append({"file": Path(path), ("mass_kg" if masses_kg else "added_mass_kg"): m})
        mass_source = option
    if len(entries) < 2:
        raise ValueError(f"{job_source or 'the command line'}: {len(entries)} pass; the double-pass "
                         f"method needs at least two")
    veh = read_vehicle(vehicle)
    passes = []
    for e in entries:
        mass = e["mass_kg"] if "mass_kg" in e else veh.mass_kg + e["added_mass_kg"]
        passes.append(read_pass(e["file"], options, mass_kg=mass, channels=veh.channel_names))
    starts = [e.get("bridge_start_m") for e in entries]
    origins = [f"{job_source}: bridge_start_m" if s is not None else None for s in starts]
    return check_job(passes, veh, band_m=band_m, speeds_m_s=[e.get("speed_m_s", speed_m_s)
                                                              for e in entries],
                     bridge_starts_m=starts, start_sources=origins, options=options,
                     job_source=job_source, mass_source=mass_source)


def from_arrays(passes: list[dict], vehicle: VehicleFile, *, band_m=None, speed_m_s=None,
                options: ReadOptions | None = None) -> FieldJob:
    """A checked job from in-memory passes: dicts with ``t``, ``acc``, ``mass_kg`` and
    optionally ``x`` or ``speed`` (arrays, SI), ``channels`` (a vehicle's other accelerometers,
    name -> array) and ``name``; the same checks as :func:`load`."""
    from estimator.band import DEFAULT_BAND_M, check_band

    options = options or ReadOptions()
    made = [pass_from_arrays(d.get("name", f"pass {i + 1}"), d["t"], d["acc"], x=d.get("x"),
                             speed=d.get("speed"), mass_kg=float(d["mass_kg"]), options=options,
                             channels=d.get("channels"))
            for i, d in enumerate(passes)]
    return check_job(made, vehicle, band_m=check_band(DEFAULT_BAND_M if band_m is None else band_m),
                     speeds_m_s=[speed_m_s] * len(made),
                     options=options, mass_source="mass_kg")


def _common_gravity(passes) -> None:
    """Gravity removed from several passes: one constant for all of them, the mean of their means
    (the sensor's gravity reading and offset are the same in every pass, but a pass's own mean
    also holds its dynamic mean, which differs from pass to pass: subtracting each pass's own
    mean made the passes inconsistent, and the paper case's band err2 0.05 % -> 0.79 %)."""
    for name in {c for p in passes for c in p.info.get("gravity_removed_channels_m_s2", {})}:
        held = [p for p in passes if name in p.info.get("gravity_removed_channels_m_s2", {})]
        if len(held) < 2:
            continue
        means = [p.info["gravity_removed_channels_m_s2"][name] for p in held]
        for p, m in zip(held, means):
            p.channels[name] = p.channels[name] + (m - float(np.mean(means)))
            p.info["gravity_removed_channels_m_s2"][name] = float(np.mean(means))
    removed = [p for p in passes if p.info.get("gravity_removed_m_s2")]
    if len(removed) < 2:
        return
    common = float(np.mean([p.info["gravity_removed_m_s2"] for p in removed]))
    for p in removed:
        p.acc = p.acc + (p.info["gravity_removed_m_s2"] - common)
        p.info["gravity_removed_m_s2"] = common
        p.info["gravity_removed_as"] = "the mean of the passes' mean accelerations"


def check_job(passes, vehicle: VehicleFile, *, band_m, speeds_m_s, bridge_starts_m=None,
              start_sources=None, options: ReadOptions, job_source=None,
              mass_source="--mass") -> FieldJob:
    """The checks across passes, in order: the masses, positions from the bridge's left
    support, the sampling rate against ``band_m``, the overlap, the coverage of the bridge."""
    n = len(passes)
    _common_gravity(passes)
    if options.resample:
        fs = passes[0].sampling_rate_hz
        for p in passes[1:]:
            if abs(p.sampling_rate_hz - fs) > options.sampling_tolerance * fs:
                _resample(p, fs)
    _check_masses(passes, mass_source)
    _check_vehicle_dynamics(passes, vehicle)
    starts = bridge_starts_m or [None] * n
    sources = start_sources or [None] * n
    for p, start, source, speed in zip(passes, starts, sources, speeds_m_s):
        _locate(p, vehicle.start_m if start is None else start, speed,
                source or f"{vehicle.source}: [bridge] start_m")
    for p in passes:
        _check_band(p, band_m)
    _check_overlap(passes)
    for p in passes:
        _check_coverage(p, vehicle)
    return FieldJob(vehicle=vehicle, passes=passes, band_m=band_m, job_source=job_source,
                    mass_source=mass_source)


# --------------------------------------------------------------------------------------------
# writing

def _floats(a) -> list:
    return np.asarray(a, dtype=float).tolist()


def pass_csv_text(t, acc, *, x=None, speed=None, comments=(), channels=None, units=None) -> str:
    """A pass as CSV text: ``t [s]``, then ``x [m]`` or ``speed [m/s]`` if given, ``acc [m/s^2]``,
    then a vehicle's other channels (``channels``: name -> array, in ``units[name]``, default
    m/s^2).

    Floats are written with ``repr`` (the shortest text that reads back to the same double).
    """
    cols = [("t [s]", _floats(t))]
    if x is not None:
        cols.append(("x [m]", _floats(x)))
    if speed is not None:
        cols.append(("speed [m/s]", _floats(speed)))
    cols.append(("acc [m/s^2]", _floats(acc)))
    for name, values in (channels or {}).items():
        cols.append((f"{name} [{(units or {}).get(name, 'm/s^2')}]", _floats(values)))
    n = len(cols[0][1])
    if any(len(c) != n for _, c in cols):
        raise ValueError("t, acc and x/speed must have the same length")
    lines = [f"# {c}" for c in comments] + [",".join(h for h, _ in cols)]
    lines += [",".join(map(repr, row)) for row in zip(*(c for _, c in cols))]
    return "\n".join(lines) + "\n"


def pass_mat_bytes(t, acc, *, x=None, speed=None, description: str = "", channels=None) -> bytes:
    """A pass as a MATLAB v5 ``.mat`` file (column vectors ``t``, ``acc``, ``x``/``speed``, and
    a vehicle's other channels by name, SI)."""
    from scipy import io as sio

    data = {"t": np.asarray(t, float), "acc": np.asarray(acc, float)}
    data.update({name: np.asarray(v, float) for name, v in (channels or {}).items()})
    if x is not None:
        data["x"] = np.asarray(x, float)
    if speed is not None:
        data["speed"] = np.asarray(speed, float)
    if description:
        data["description"] = description
    buf = io.BytesIO()
    sio.savemat(buf, data, oned_as="column")
    return buf.getvalue()


def vehicle_toml_text(mass_kg, stiffness_N_m, damping_N_s_m, span_m, start_m, comment="",
                      model=None) -> str:
    """The vehicle file (see the module docstring); ``model``: a ``scenarios.vehicles`` model
    written as its ``[vehicle]`` table instead of m_v, k_v, c_v."""
    import tomli_w
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    if model is not None:
        from .vehicles import vehicle_to_dict
        table = vehicle_to_dict(model)
    else:
        table = {"mass_kg": float(mass_kg), "stiffness_N_m": float(stiffness_N_m),
                 "damping_N_s_m": float(damping_N_s_m)}
    return head + tomli_w.dumps({"vehicle": table,
                                 "bridge": {"span_m": float(span_m), "start_m": float(start_m)}})


def job_toml_text(vehicle_file: str, passes: list[dict], comment="") -> str:
    """A job file: ``passes`` holds dicts with ``file`` and ``mass_kg`` (and optional keys)."""
    import tomli_w
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    return head + tomli_w.dumps({"vehicle": str(vehicle_file), "passes": passes})


