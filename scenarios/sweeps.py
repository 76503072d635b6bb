"""Parameter sweeps: a base scenario plus runs, executed locally or on Dask, with durable results.

A :class:`Sweep` is a base scenario (plain data, :meth:`Scenario.to_dict` format), an expanded
tuple of runs (each a flat dict of parameters, see :data:`PARAMETERS`), a sweep seed, an engine
and default estimator options. :func:`run_sweep` executes the runs that are not yet in the
results file and appends one CSV row per run as runs finish:

* each row holds every parameter, every metric, engine, seed, wall time, status and error;
* a failed run (any exception, e.g. an impossible parameter) is recorded with its message and
  the sweep goes on;
* rerunning the same sweep into the same folder resumes: finished rows are skipped (a torn last
  line from a crash is dropped), so every run ends up in the file exactly once;
* each run's seed derives from the sweep seed and the run's parameters (a hash), so results
  are identical whatever the executor and the order;
* only plain data (dicts of str/int/float/bool) crosses to the workers, and workers return only
  metrics: the parent never holds a record.

Executors: :class:`SerialExecutor` (in-process), :class:`ProcessExecutor` (a local process pool,
default: all cores) and :class:`DaskExecutor` (an existing ``tcp://`` scheduler or a
``LocalCluster`` bound to 127.0.0.1).

>>> from scenarios import sweeps
>>> sw = sweeps.Sweep.from_spec({"base": "paper", "seed": 7,
...                              "axes": {"roughness_class": ["A", "C"], "replicate": [0, 1]}})
>>> result = sweeps.run_sweep(sw, "results/sweep-demo")          # doctest: +SKIP
"""

from __future__ import annotations

import contextlib
import copy
import functools
import csv
import dataclasses
import hashlib
import io
import itertools
import json
import math
import os
import socket
import sys
import time
from pathlib import Path

import numpy as np

from . import conditions as _conditions

__all__ = ["Sweep", "PARAMETERS", "run_sweep", "SweepResult", "execute_task", "execute_batch",
           "build_scenario",
           "derive_seed", "ResultStore", "SerialExecutor", "ProcessExecutor", "task_function",
           "DaskExecutor", "make_executor", "SweepProgress", "group_summary", "load_spec",
           "EXAMPLE_TOML", "parent_rss_mb"]

#: Tags: parameters that only label a run (and feed its seed), without changing the scenario.
TAG_KEYS = ("replicate", "variant", "panel", "label")
#: Top-level scenario fields a parameter may set directly.
SCENARIO_TOP = ("approach_length_m", "departure_length_m", "solver_step_s")
#: Dataclass sections of a scenario: "bridge.damping_ratio", "physics.contact", ...
SECTIONS = ("bridge", "vehicle", "sensor", "physics")
#: Fields of an ISO 8608 roughness spec: "roughness.gd_n0", "roughness.waviness", ...
ROUGHNESS_FIELDS = ("n_waves", "n_lower", "n_upper", "n_ref", "waviness", "gd_n0")
#: Estimator options: "estimator.initial_state", ... (also the sweep's [estimator] table).
ESTIMATOR_OPTIONS = {
    "name": "paper",                # the estimator: "paper" (eqs. 26-28), "robust", or a member
                                    # of estimator.registry ("tikhonov", "kalman", ...)
    "integration_order": None,      # None: the estimator's default
    "initial_state": "known",       # "known": the true u, du/dt at the record's start; "zero"
    "record_start": "approach",     # "approach": x0 = -approach length; "bridge": wheel at x = 0
}

#: Derived parameters and what they do (applied after the direct ones, in this order).
PARAMETERS = {
    "roughness_class": "ISO 8608 class A-H (Gd(n0) at the class's geometric mean)",
    "roughness_seed": "phase seed of the ISO 8608 profile (default: the run's derived seed)",
    "mass_ratio": "m_v / (m-bar L): scales m_v, k_v, c_v and the added masses together, so the "
                  "vehicle frequency, its damping ratio and lambda stay as in the base",
    "speed_m_s": "speed v [m/s] of every pass",
    "speed_mismatch": "relative speed excess of the passes after the first: v_i = v_1 (1 + d); "
                      "the estimator still assumes v_1 for both",
    "added_mass_kg": "mass added in the second pass [kg]",
    "added_mass_ratio": "lambda = (m_v + added mass of pass 2) / (m_v + added mass of pass 1)",
    "vehicle_model": "sprung_mass (the base's), quarter_car or two_axle: the base's sprung mass "
                     "as the body of that model (scenarios.vehicles.equivalent_vehicle)",
    "unsprung_mass_ratio": "axle mass / body mass of vehicle_model (default 0.15, the Golden Car's)",
    "tyre_stiffness_ratio": "tyre / suspension stiffness of vehicle_model (default 10.3, the Golden Car's)",
    "axle_spacing_ratio": "axle spacing / span of a two_axle vehicle_model (default 3 m)",
    "engine": "engine name (overrides the sweep's engine)",
}
PARAMETERS.update(_conditions.PARAMETERS)      # the field conditions (scenarios.conditions)

METRICS = ("err1", "err2", "err1_band", "err2_band", "lift_off_fraction", "lift_off_fraction_bridge",
           "n_samples")
TIMING = ("wall_s", "cpu_s", "simulate_wall_s", "estimate_wall_s", "worker")
_HEAD = ("run_id", "status", "error", "engine", "seed")
RESERVED = _HEAD + METRICS + TIMING


def _known_parameter(key: str) -> bool:
    if key in TAG_KEYS or key in SCENARIO_TOP or key in PARAMETERS:
        return True
    section, _, field = key.partition(".")
    if section in SECTIONS:
        return field in _field_names(section)
    if section == "roughness":
        return field in ROUGHNESS_FIELDS
    if section == "estimator":
        return field in ESTIMATOR_OPTIONS
    return False


def _plain_value(key, value):
    """A JSON/TOML-safe scalar (numpy scalars converted); lists and tables are refused."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        value = int(value)
        if abs(value) > sys.float_info.max:   # a 400-digit TOML integer: beyond any float
            from .validate import LIMITS, InvalidNumber, number, show
            field = key.rpartition(".")[2].removeprefix("front_").removeprefix("rear_")
            if field in LIMITS:                # refused with the quantity's range
                number(value, f"parameter {key!r}", LIMITS[field])
            raise InvalidNumber(f"parameter {key!r} must be a number within the range of a float "
                                f"(|value| < 1.8e308); got {show(value)}")
        return value
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, str):
        return value
    raise ValueError(f"parameter {key!r} must be a number, a string or a boolean; got {value!r}")


def _flatten(table: dict, prefix: str = "") -> dict:
    """{"bridge": {"damping_ratio": v}} -> {"bridge.damping_ratio": v} (TOML sub-tables)."""
    out = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and not _is_range(value):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


def _merge(into: dict, overrides: dict) -> dict:
    """``into`` with ``overrides`` merged in, table by table (lists and scalars replaced)."""
    out = dict(into)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def _is_range(value) -> bool:
    return isinstance(value, dict) and len(value) == 1 and next(iter(value)) in (
        "range", "linspace", "geomspace")


def _axis_size(key: str, value) -> int:
    """The number of values of an axis, from its definition (nothing is expanded), checked: a
    ``range`` takes integers ([stop], [start, stop] or [start, stop, step]; 2.7 is refused, not
    cut to 2), ``linspace``/``geomspace`` = [start, stop, count] with finite ends and an integer
    count >= 1 (geomspace: ends of one sign, not 0)."""
    from .validate import InvalidNumber, integer, number
    if _is_range(value):
        kind, args = next(iter(value.items()))
        where = f"axis {key!r}: {kind}"
        if not isinstance(args, (list, tuple)):
            raise InvalidNumber(f"{where} takes a list of numbers; got {args!r:.60}")
        if kind == "range":
            if not 1 <= len(args) <= 3:
                raise InvalidNumber(f"{where} = [stop], [start, stop] or [start, stop, step]; got "
                                    f"{len(args)} numbers")
            ints = [integer(a, f"{where} [{i}]") for i, a in enumerate(args)]
            start, stop, step = ([0] + ints + [1]) if len(ints) == 1 else (ints + [1])[:3]
            if step == 0:
                raise InvalidNumber(f"{where}: the step must not be 0")
            # exact integer arithmetic: len(range(...)) overflows past 2^63
            return max(0, (stop - start + step - (1 if step > 0 else -1)) // step)
        if len(args) != 3:
            raise InvalidNumber(f"{where} = [start, stop, count]; got {args!r:.60}")
        a, b = (number(v, f"{where} [{i}]", lo=-1e300, hi=1e300) for i, v in enumerate(args[:2]))
        count = integer(args[2], f"{where} count", 1)
        if kind == "geomspace" and not (a * b > 0):
            raise InvalidNumber(f"{where}: start and stop must be non-zero and of one sign; got "
                                f"{a:g}, {b:g}")
        return count
    if isinstance(value, (list, tuple)):
        if not value:
            raise InvalidNumber(f"axis {key!r} has no values")
        return len(value)
    raise InvalidNumber(f"axis {key!r} must be a list of values or {{range|linspace|geomspace = "
                        f"[...]}}; got {value!r:.60}")


def _axis_values(key: str, value) -> list:
    """The values of an axis (checked by :func:`_axis_size` first)."""
    _axis_size(key, value)
    if _is_range(value):
        kind, args = next(iter(value.items()))
        if kind == "range":
            return list(range(*[int(a) for a in args]))
        fn = np.linspace if kind == "linspace" else np.geomspace
        return [float(v) for v in fn(float(args[0]), float(args[1]), int(args[2]))]
    return list(value)


def derive_seed(sweep_seed: int, params: dict, keys=None) -> int:
    """The run's seed: a hash of the sweep seed and the run's parameters (``keys`` of them).

    By default every parameter counts except ``engine`` and the ``estimator.*`` options, so
    runs that differ only in engine or estimator see the same roughness (paired comparisons).
    """
    if keys is None:
        keys = [k for k in params if k != "engine" and not k.startswith("estimator.")]
    chosen = {k: params[k] for k in sorted(keys) if k in params}
    blob = json.dumps({"sweep_seed": int(sweep_seed), "params": chosen}, sort_keys=True)
    return int(hashlib.sha256(blob.encode()).hexdigest()[:15], 16)


def _digest(data) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


#: A sweep's name: it becomes a folder name (results/sweep-NAME), so one plain path component.
_NAME = __import__("re").compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")


def _checked_seed_keys(keys, runs) -> tuple:
    """``seed_keys`` as a tuple of names of parameters the runs set: a typo ("replicat") would
    leave every run's seed the same, and a string would be read letter by letter."""
    allowed = sorted({k for r in runs for k in r})
    if not isinstance(keys, (list, tuple)) or not all(isinstance(k, str) for k in keys):
        raise ValueError(f"seed_keys must be a list of parameter names (e.g. [\"replicate\"]); got "
                         f"{keys!r:.60}; allowed: {allowed}")
    unknown = [k for k in keys if k not in allowed]
    if unknown:
        raise ValueError(f"seed_keys {unknown} are not parameters of this sweep's runs, so they "
                         f"would not vary the seed; allowed: {allowed}")
    return tuple(keys)


def _check_engines(sweep) -> None:
    """Every engine a run names exists (not found only when each of its runs has failed).
    Whether its package imports is the workers' business (a Dask cluster may differ)."""
    import engines
    known = engines.names()
    named = {sweep.engine} | {r["engine"] for r in sweep.runs if "engine" in r}
    bad = sorted(str(e) for e in named if e not in known)
    if bad:
        raise ValueError(f"engine {', '.join(map(repr, bad))} does not exist; choose from "
                         f"{', '.join(known)}")


# ---------------------------------------------------------------------- the sweep
@dataclasses.dataclass(frozen=True)
class Sweep:
    """A base scenario plus expanded runs. Build one with :meth:`from_spec` or directly.

    Attributes
    ----------
    name : str
    base : dict
        The base scenario's plain data (``Scenario.to_dict`` / scenario-file format).
    runs : tuple of dict
        One flat parameter dict per run (keys: see :data:`PARAMETERS` and :func:`build_scenario`).
    seed : int
        The sweep seed every run seed derives from.
    engine : str
        Default engine (a run's ``engine`` parameter overrides it).
    estimator : dict
        Default estimator options (:data:`ESTIMATOR_OPTIONS`); ``estimator.*`` parameters override.
    seed_keys : tuple of str, optional
        The parameters each run's seed derives from (default: all but engine and estimator.*).
    task : str, optional
        Another run function than :func:`execute_task`, as ``"scenarios.<module>:<function>"``
        (plain data, so workers import it); the module's ``TASK_PARAMETERS`` names the extra
        parameters it reads (e.g. ``scenarios.benchmark``: one simulation, every estimator).
    outputs : tuple of str
        The extra columns the task's rows carry (after the standard ones).
    """

    name: str
    base: dict
    runs: tuple
    seed: int = 0
    engine: str = "reference"
    estimator: dict = dataclasses.field(default_factory=dict)
    seed_keys: tuple | None = None
    task: str = ""
    outputs: tuple = ()

    def __post_init__(self):
        from .validate import integer
        if not isinstance(self.name, str) or not _NAME.fullmatch(self.name):
            raise ValueError(f"name must be a plain name (letters, digits, '.', '_', '-', up to 100; "
                             f"it names the folder results/sweep-NAME); got {self.name!r:.60}")
        object.__setattr__(self, "runs", tuple(
            {k: _plain_value(k, v) for k, v in r.items()} for r in self.runs))
        if not self.runs:
            raise ValueError("a sweep needs at least one run")
        object.__setattr__(self, "seed", integer(self.seed, "sweep seed", -2**63, 2**63 - 1))
        _check_engines(self)
        extra = getattr(_task_module(self.task), "TASK_PARAMETERS", ()) if self.task else ()
        object.__setattr__(self, "outputs", tuple(str(c) for c in self.outputs))
        bad = sorted({k for r in self.runs for k in r if not (_known_parameter(k) or k in extra) or
                      (k in RESERVED and k != "engine")})
        if bad:
            raise ValueError(f"unknown sweep parameters {bad}; use tags {list(TAG_KEYS)}, "
                             f"{list(PARAMETERS)}, {list(SCENARIO_TOP)}, 'bridge.*', 'vehicle.*', "
                             f"'sensor.*', 'physics.*', 'roughness.<{'|'.join(ROUGHNESS_FIELDS)}>' "
                             f"or 'estimator.<{'|'.join(ESTIMATOR_OPTIONS)}>'")
        unknown = set(self.estimator) - set(ESTIMATOR_OPTIONS)
        if unknown:
            raise ValueError(f"unknown estimator options {sorted(unknown)}; allowed: {list(ESTIMATOR_OPTIONS)}")
        if self.seed_keys is not None:
            object.__setattr__(self, "seed_keys", _checked_seed_keys(self.seed_keys, self.runs))
        from .files import from_dict
        from_dict(self.base)                  # the base itself must be a valid scenario
        ids = [t["run_id"] for t in self.tasks()]
        if len(set(ids)) != len(ids):
            raise ValueError("the sweep lists the same run twice (identical parameters)")

    # ------------------------------------------------------------ construction
    @classmethod
    def from_spec(cls, spec: dict, base_dir=None, run_limit: int | None = None) -> "Sweep":
        """A sweep from plain data (a TOML file's contents, see :data:`EXAMPLE_TOML`).

        Keys: ``name``, ``seed``, ``engine``, ``base`` ("paper", a scenario table, or a table
        with ``preset = "paper"`` whose other entries override the paper's case) or
        ``base_file`` (a scenario TOML, relative to ``base_dir``), ``axes`` (parameter -> list of
        values or ``{range|linspace|geomspace = [...]}``; their Cartesian product), ``runs`` (an
        explicit list of parameter tables; each is combined with every point of ``axes``),
        ``estimator`` (default options) and ``seed_keys``. A sweep of more than ``run_limit``
        runs (default :data:`scenarios.resources.DEFAULT_MAX_SWEEP_RUNS`) is refused before its
        runs are expanded.
        """
        from . import model
        from .files import load
        from .resources import DEFAULT_MAX_SWEEP_RUNS
        from .validate import count_product
        if not isinstance(spec, dict):
            raise ValueError(f"a sweep must be a table of keys; got {type(spec).__name__}")
        spec = dict(spec)
        allowed = {"name", "seed", "engine", "base", "base_file", "axes", "runs", "estimator",
                   "seed_keys"}
        unknown = set(spec) - allowed
        if unknown:
            raise ValueError(f"unknown sweep keys {sorted(unknown)}; allowed: {sorted(allowed)}")
        if "base" in spec and "base_file" in spec:
            raise ValueError("give either base or base_file, not both")
        base = spec.get("base", "paper")
        if "base_file" in spec:
            if not isinstance(spec["base_file"], str) or not spec["base_file"].strip() or "\0" in spec["base_file"]:
                raise ValueError(f"base_file must name a scenario file (a string path); got "
                                 f"{spec['base_file']!r:.60}")
            path = Path(spec["base_file"])
            if base_dir is not None and not path.is_absolute():
                path = Path(base_dir) / path
            try:
                base = load(path).to_dict()
            except OSError as exc:              # missing, a folder: the sweep file's error
                raise ValueError(f"base_file {str(spec['base_file'])!r}: {exc}") from None
        elif base == "paper":
            base = model.paper("C", seed=1).to_dict()
        elif isinstance(base, dict) and "preset" in base:
            base = dict(base)
            preset = base.pop("preset")
            if preset != "paper":
                raise ValueError(f"base.preset must be \"paper\"; got {preset!r}")
            base = _merge(model.paper("C", seed=1).to_dict(), base)
        elif not isinstance(base, dict):
            raise ValueError(f"base must be \"paper\" or a scenario table; got {base!r}")
        if not isinstance(spec.get("axes", {}), dict):
            raise ValueError("axes must be a table of parameter = values ([axes] in TOML)")
        axes = _flatten(spec.get("axes", {}))
        explicit = spec.get("runs", [{}])
        if not isinstance(explicit, list) or not all(isinstance(r, dict) for r in explicit):
            raise ValueError("runs must be a list of parameter tables ([[runs]] in TOML)")
        sizes = {k: _axis_size(k, v) for k, v in axes.items()}
        if len(explicit) != 1:
            sizes = {"[[runs]]": len(explicit), **sizes}
        count_product(sizes, "the sweep", DEFAULT_MAX_SWEEP_RUNS if run_limit is None else run_limit)
        axis_values = {k: _axis_values(k, v) for k, v in axes.items()}
        runs = []
        for r in explicit:
            r = _flatten(r)
            for point in itertools.product(*axis_values.values()):
                runs.append({**r, **dict(zip(axis_values, point))})
        for key in ("name", "engine"):
            if key in spec and not isinstance(spec[key], str):
                raise ValueError(f"{key} must be a string; got {spec[key]!r:.60}")
        if not isinstance(spec.get("estimator", {}), dict):
            raise ValueError("estimator must be a table of options ([estimator] in TOML)")
        return cls(name=spec.get("name", "sweep"), base=base, runs=tuple(runs),
                   seed=spec.get("seed", 0), engine=spec.get("engine", "reference"),
                   estimator=dict(spec.get("estimator", {})), seed_keys=spec.get("seed_keys"))

    # ------------------------------------------------------------ views
    def param_names(self) -> list:
        """Every parameter some run sets (the CSV's parameter columns), in first-seen order."""
        names = {}
        for r in self.runs:
            names.update(dict.fromkeys(k for k in r if k != "engine"))
        return list(names)

    def columns(self) -> list:
        """The results file's columns."""
        return list(_HEAD) + self.param_names() + list(METRICS) + list(TIMING) + list(self.outputs)

    def to_spec(self) -> dict:
        """Plain data that :class:`Sweep` (not ``from_spec``) rebuilds; saved as sweep.json."""
        spec = {"name": self.name, "seed": self.seed, "engine": self.engine,
                "estimator": dict(self.estimator), "seed_keys": None if self.seed_keys is None
                else list(self.seed_keys), "base": self.base, "runs": [dict(r) for r in self.runs]}
        if self.task:                    # only then: the digests of plain sweeps stay as they were
            spec.update({"task": self.task, "outputs": list(self.outputs)})
        return spec

    def digest(self) -> str:
        """Hash of the sweep's definition (the name aside): guards a results folder on resume."""
        spec = self.to_spec()
        spec.pop("name")
        return _digest(spec)[:16]

    def tasks(self):
        """The runs as plain-data tasks for :func:`execute_task` (a generator)."""
        base_digest = _digest(self.base)[:16]
        for params in self.runs:
            engine = params.get("engine", self.engine)
            est = dict(self.estimator)
            est.update({k.split(".", 1)[1]: v for k, v in params.items() if k.startswith("estimator.")})
            ident = _digest({"seed": self.seed, "engine": engine, "base": base_digest,
                             "params": params, "estimator": est})[:16]
            yield {"run_id": ident, "engine": engine, "params": dict(params),
                   "seed": derive_seed(self.seed, params, self.seed_keys),
                   "base": self.base, "estimator": est}

    def __len__(self):
        return len(self.runs)


def load_spec(path, run_limit: int | None = None) -> Sweep:
    """Read a sweep TOML file (see :data:`EXAMPLE_TOML`); its name defaults to the file's (made
    a plain name). ``run_limit``: see :meth:`Sweep.from_spec`."""
    import re

    from .files import read_toml
    path = Path(path)
    data = read_toml(path, "sweep")
    data.setdefault("name", re.sub(r"[^A-Za-z0-9._-]", "-", path.stem).lstrip(".-_")[:100] or "sweep")
    try:
        return Sweep.from_spec(data, base_dir=path.parent, run_limit=run_limit)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


EXAMPLE_TOML = """\
# A vbi sweep: the paper's case (Tables 2-3), 8 ISO 8608 classes x 125 seeds = 1000 runs.
name = "paper-classes-seeds"
seed = 2024                         # every run's seed is a hash of this and its parameters
engine = "reference"
base = "paper"                      # or base_file = "scenario.toml", or a [base] table (a full
                                    # scenario, or preset = "paper" plus the fields to change)
seed_keys = ["roughness_class", "replicate"]   # default: every parameter

[axes]                              # the Cartesian product of these values
roughness_class = ["A", "B", "C", "D", "E", "F", "G", "H"]
replicate = { range = [0, 125] }    # also { linspace = [a, b, n] }, { geomspace = [a, b, n] }
# "bridge.damping_ratio" = [0.0, 0.02, 0.05]
# "physics.contact" = ["bilateral", "unilateral"]

# [[runs]]                          # or an explicit list; each run is combined with the axes
# "vehicle.mass_kg" = 2000.0

[estimator]                         # defaults; "estimator.*" parameters override per run
# integration_order = 6
# initial_state = "known"           # "zero": the estimator does not know the initial state
# record_start = "approach"         # "bridge": the record starts as the wheel enters the bridge
"""


# ---------------------------------------------------------------------- one run (in a worker)
def build_scenario(base: dict, params: dict, seed: int):
    """The scenario of one run: ``base`` with ``params`` applied; ``seed`` seeds an ISO profile.

    Direct parameters (``bridge.*``, ``vehicle.*``, ``sensor.*``, ``physics.*``, the top-level
    fields and ``roughness.*``) are applied first, then the derived ones of :data:`PARAMETERS`.
    An ISO 8608 profile's phases come from ``roughness_seed`` if given, else from ``seed``.
    """
    from .files import from_dict
    from .model import Vehicle
    from .vehicles import equivalent_vehicle

    data = copy.deepcopy(base)
    rough = {}
    for key, value in params.items():
        section, _, field = key.partition(".")
        if section in SECTIONS and field:
            data.setdefault(section, {})[field] = value
        elif section == "roughness" and field:
            rough[field] = value
        elif key in SCENARIO_TOP:
            data[key] = value
    spec = dict(data.get("roughness", {"kind": "smooth"}))
    cls = params.get("roughness_class")
    if cls is not None or rough:
        if spec.get("kind") != "iso8608":
            spec = {"kind": "iso8608", "roughness_class": "C"}
        if cls is not None:
            spec["roughness_class"] = cls
            spec.pop("gd_n0", None)           # the class sets Gd(n0) unless given explicitly
        spec.update(rough)
    if spec.get("kind") == "iso8608":
        spec["seed"] = int(params.get("roughness_seed", seed))
    data["roughness"] = spec
    if "seed" in _field_names("sensor") and "sensor.seed" not in params:
        data.setdefault("sensor", {})["seed"] = int(seed)     # sensor noise, where modelled
    sc = from_dict(data)

    vehicle, passes = sc.vehicle, list(sc.passes)
    shape = {k: params[k] for k in ("unsprung_mass_ratio", "tyre_stiffness_ratio") if k in params}
    if "axle_spacing_ratio" in params:
        shape["axle_spacing_m"] = params["axle_spacing_ratio"] * sc.bridge.span_m
    if "vehicle_model" in params or shape:
        if not isinstance(vehicle, Vehicle):
            raise ValueError("vehicle_model and its ratios need a sprung-mass base vehicle")
        vehicle = equivalent_vehicle(vehicle, params.get("vehicle_model", "quarter_car"), **shape)
    from .validate import number
    if "mass_ratio" in params:
        ratio = number(params["mass_ratio"], "mass_ratio", lo=0.0, hi=10.0, lo_open=True)
        s = ratio * sc.bridge.mass_kg / vehicle.total_mass_kg
        vehicle = vehicle.scaled(s)
        passes = [dataclasses.replace(p, added_mass_kg=p.added_mass_kg * s) for p in passes]
    if "speed_m_s" in params:
        passes = [dataclasses.replace(p, speed_m_s=params["speed_m_s"]) for p in passes]
    if "speed_mismatch" in params:
        d = number(params["speed_mismatch"], "speed_mismatch", lo=-1.0, hi=10.0, lo_open=True)
        passes = passes[:1] + [dataclasses.replace(p, speed_m_s=passes[0].speed_m_s * (1 + d))
                               for p in passes[1:]]
    if len(passes) < 2 and ("added_mass_kg" in params or "added_mass_ratio" in params):
        raise ValueError("added_mass_kg / added_mass_ratio need a scenario with two passes")
    if "added_mass_kg" in params:
        passes[1] = dataclasses.replace(passes[1], added_mass_kg=params["added_mass_kg"])
    if "added_mass_ratio" in params:
        lam = number(params["added_mass_ratio"], "added_mass_ratio", lo=1.0, hi=1e3, lo_open=True)
        m1 = vehicle.total_mass_kg + passes[0].added_mass_kg
        passes[1] = dataclasses.replace(passes[1], added_mass_kg=lam * m1 - vehicle.total_mass_kg)
    return _conditions.apply(dataclasses.replace(sc, vehicle=vehicle, passes=tuple(passes)), params)


def _field_names(section: str) -> set:
    from . import model
    from .vehicles import VEHICLE_MODELS
    if section == "vehicle":           # any model's fields (the model checks its own), or its name
        return {"model", "preset"} | {f.name for cls in VEHICLE_MODELS.values()
                                      for f in dataclasses.fields(cls)}
    cls = {"bridge": model.Bridge, "sensor": model.Sensor, "physics": model.Physics}[section]
    return {f.name for f in dataclasses.fields(cls)}


def _read_with_sensor(sc, records) -> list:
    """The records as the scenario's sensor reads them, where the suite models sensor errors
    (``scenarios.sensors``); otherwise the engine's exact acceleration."""
    try:
        from .sensors import apply_to_record
    except ImportError:
        return records
    return [apply_to_record(r, sc.sensor, i) for i, r in enumerate(records)]


def _task_module(task: str):
    """The module of a sweep's ``task`` ("scenarios.<module>:<function>")."""
    import importlib
    module, _, func = str(task).partition(":")
    if not (module.startswith("scenarios.") and func.isidentifier()):
        raise ValueError(f"a sweep's task must be 'scenarios.<module>:<function>'; got {task!r}")
    return importlib.import_module(module)


def task_function(task: str = ""):
    """The run function of a sweep's ``task`` (default :func:`execute_task`)."""
    if not task:
        return execute_task
    return getattr(_task_module(task), task.partition(":")[2])


def _estimate_and_score(sc, records, options: dict):
    """The run's estimate and metrics through the one pipeline (``scenarios.runs.evaluate``):
    ``options["name"]`` picks the estimator; the paper's takes the sweep's options (and assumes
    the first pass's speed for both: a speed mismatch it does not know of); the others
    (``scenarios.runs.estimator_names``) take none of them."""
    from .runs import estimator_names, evaluate

    options = dict(options)
    name = options.pop("name", "paper") or "paper"
    if name == "paper":
        options["require_equal_speeds"] = False
        options = {k: v for k, v in options.items() if v is not None or k != "integration_order"}
        return evaluate(sc, records, "paper", **options)
    names = estimator_names()
    if name in names:                        # the paper estimator's options do not apply
        return evaluate(sc, records, name)
    raise ValueError(f"estimator.name must be one of {', '.join(names)}; got {name!r}")


_ENGINES: dict = {}


def _engine(name: str):
    """One engine instance per worker process (its FE models stay cached between runs)."""
    eng = _ENGINES.get(name)
    if eng is None:
        import engines
        eng = engines.get(name)
        _ENGINES[name] = eng
    models = getattr(eng, "_models", None)
    if isinstance(models, dict) and len(models) > 32:    # bound the cache over long sweeps
        models.clear()
    return eng


def _error_text(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}".replace("\r", " ").replace("\n", " ")
    return text if len(text) <= 500 else text[:497] + "..."


def _blank_row(task: dict) -> dict:
    row = {"run_id": task["run_id"], "status": "failed", "error": "", "engine": task["engine"],
           "seed": task["seed"]}
    row.update({k: v for k, v in task["params"].items() if k != "engine"})
    row.update({k: math.nan for k in METRICS})
    row.update({"wall_s": math.nan, "cpu_s": math.nan, "simulate_wall_s": math.nan,
                "estimate_wall_s": math.nan, "worker": ""})
    return row


def failed_row(task, exc: BaseException | str):
    """The row of a run that could not complete (used by the executors for lost tasks); for a
    batch of tasks (a list, :func:`execute_batch`), one such row per task."""
    if isinstance(task, list):
        return [failed_row(t, exc) for t in task]
    row = _blank_row(task)
    row["error"] = exc if isinstance(exc, str) else _error_text(exc)
    return row


def execute_task(task: dict) -> dict:
    """Run one task (plain data from :meth:`Sweep.tasks`) and return its row (plain data).

    Never raises: an exception becomes ``status = "failed"`` with its message in ``error``.
    """
    start, cpu = time.perf_counter(), time.process_time()
    row = _blank_row(task)
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    try:
        import estimator
        from .resources import check_run_memory
        sc = build_scenario(task["base"], task["params"], task["seed"])
        check_run_memory(sc, task.get("memory_limit_bytes"), where="the run")   # before allocating
        eng = _engine(task["engine"])
        t0 = time.perf_counter()
        records = _read_with_sensor(sc, [eng.simulate(sc, i) for i in range(len(sc.passes))])
        row["simulate_wall_s"] = time.perf_counter() - t0
        est, true, errs = _estimate_and_score(sc, records, task["estimator"])
        row["estimate_wall_s"] = errs["estimate_wall_s"]
        for key in ("err1", "err2", "err1_band", "err2_band", "n_samples"):
            row[key] = errs.get(key, math.nan)
        row["lift_off_fraction"] = float(np.mean([r.meta.get("lift_off_fraction", 0.0) for r in records]))
        on_bridge = [np.asarray(r.truth["lift_off"])[estimator.on_bridge(r.x, sc.bridge.span_m)]
                     for r in records]
        row["lift_off_fraction_bridge"] = float(np.mean([lo.mean() if lo.size else 0.0 for lo in on_bridge]))
        if not (math.isfinite(row["err1"]) and (math.isfinite(row["err2"]) or not np.any(true))):
            raise FloatingPointError("the estimate is not finite")
        row["status"] = "ok"
    except Exception as exc:                 # recorded, never raised: the sweep goes on
        row["status"] = "failed"
        row["error"] = _error_text(exc)
        for k in METRICS:
            row[k] = math.nan
    row["wall_s"] = time.perf_counter() - start
    row["cpu_s"] = time.process_time() - cpu
    return row


def execute_batch(tasks: list, task: str = "") -> list:
    """Run several tasks one after the other in this worker and return their rows, one per
    task (each as the sweep's run function makes it, :func:`task_function` of ``task``, by
    default :func:`execute_task`: a failed run is that run's row).

    A sweep sends its runs to the workers in batches (:class:`_Batches`) so that a run of a
    few milliseconds does not pay a submission's scheduling and pickling each; the worker's
    caches (the engine instance and its bridge models, the roughness transform plans) serve
    the whole batch.
    """
    run = task_function(task)
    return [run(t) for t in tasks]


#: A batch of runs aims at this much work in a worker [s] (so scheduling costs a per cent or
#: so), holds at most ``MAX_BATCH`` runs and at most a fair share of what is left.
BATCH_TARGET_S = 0.5
MAX_BATCH = 64


class _Batches:
    """The tasks grouped into batches sized from the runs' measured wall time (an iterator of
    lists). Until a row has come back a batch holds one run; then about ``BATCH_TARGET_S`` of
    work, at most ``MAX_BATCH`` runs and at most 1 / (2 workers) of the runs left, so that the
    workers finish together. ``size`` fixes the batch size instead."""

    def __init__(self, tasks, total: int, workers: int, size: int | None = None):
        self._tasks = iter(tasks)
        self.left = int(total)
        self.workers = max(1, int(workers))
        self.size = size
        self.run_s = None

    def observe(self, row: dict) -> None:
        """Update the run-time estimate with a finished row's wall time."""
        wall = row.get("wall_s")
        if isinstance(wall, float) and math.isfinite(wall) and wall >= 0:
            self.run_s = wall if self.run_s is None else 0.8 * self.run_s + 0.2 * wall

    def __iter__(self):
        return self

    def __next__(self) -> list:
        if self.size:
            n = self.size
        elif self.run_s is None:
            n = 1
        else:
            n = min(int(BATCH_TARGET_S / max(self.run_s, 1e-4)), MAX_BATCH,
                    self.left // (2 * self.workers))
        batch = list(itertools.islice(self._tasks, max(1, n)))
        if not batch:
            raise StopIteration
        self.left -= len(batch)
        return batch


# ---------------------------------------------------------------------- durable results
class ResultStore:
    """The results CSV: one row per run, appended as runs finish; read back to resume.

    Parameters
    ----------
    path : path-like
    columns : list of str
        The header; an existing file with another header is refused.
    """

    def __init__(self, path, columns, scored: bool = True):
        self.path = Path(path)
        self.columns = list(columns)
        self.scored = scored              # ok rows carry err1 (execute_task; not the benchmark's)
        self._fh = None
        self._writer = None
        self._last_sync = 0.0

    def load(self) -> list[dict]:
        """The complete rows in the file (str values), after dropping a torn last line, rows of
        the wrong width and repeated run ids (the first is kept). Repairs the file in place."""
        if not self.path.exists() or self.path.stat().st_size == 0:
            return []
        raw = self.path.read_bytes()
        torn = not raw.endswith(b"\n")
        if torn:                                # a crash mid-write: drop the partial line
            raw = raw[:raw.rfind(b"\n") + 1]
        reader = csv.reader(io.StringIO(raw.decode("utf-8"), newline=""))
        header = next(reader, None)
        if header is None:
            self.path.write_bytes(b"")
            return []
        if header != self.columns:
            raise ValueError(f"{self.path} has other columns than this sweep's; choose another "
                             f"output folder or pass --fresh")
        rows, seen, dirty = [], set(), torn
        numeric = [(j, c) for j, c in enumerate(header) if c in METRICS + TIMING[:-1]]
        status = header.index("status") if "status" in header else None
        for cells in reader:
            if len(cells) != len(header) or not cells[0] or cells[0] in seen:
                dirty = True
                continue
            bad = _corrupt_cell(cells, numeric)
            if bad is None and status is not None and cells[status] == "ok":
                bad = _damaged_ok_row(cells, numeric, self.scored)
            if bad is not None:                 # a finished row whose numbers do not read back
                dirty = True
                print(f"{self.path}: line {reader.line_num}: run {cells[0]}: {bad[0]} {bad[1]!r} "
                      f"{bad[2]}; the row is dropped and the run will be done again",
                      file=sys.stderr)
                continue
            seen.add(cells[0])
            rows.append(dict(zip(header, cells)))
        if dirty:
            self._rewrite(rows)
        return rows

    def _rewrite(self, rows) -> None:
        from .files import write_files
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(self.columns)
        for r in rows:
            writer.writerow([r.get(c, "") for c in self.columns])
        # owned: this store appends to the file (so it differs from what vbi's manifest recorded)
        # and has checked its header itself
        write_files({self.path: buf.getvalue()}, owned=True)

    def drop(self, run_ids) -> None:
        """Remove the rows of ``run_ids`` (e.g. failed runs to retry)."""
        run_ids = set(run_ids)
        rows = [r for r in self.load() if r["run_id"] not in run_ids]
        self._rewrite(rows)

    def append(self, row: dict) -> None:
        """Append one row and flush it (fsync at most every 2 s and on close)."""
        if self._fh is None:
            new = not self.path.exists() or self.path.stat().st_size == 0
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(self.path, "a", newline="", encoding="utf-8")
            self._writer = csv.writer(self._fh, lineterminator="\n")
            if new:
                self._writer.writerow(self.columns)
        self._writer.writerow([_cell(row.get(c, "")) for c in self.columns])
        self._fh.flush()
        now = time.monotonic()
        if now - self._last_sync > 2.0:
            os.fsync(self._fh.fileno())
            self._last_sync = now

    def close(self) -> None:
        if self._fh is not None:
            from .outputs import record_outputs
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()
            self._fh = self._writer = None
            record_outputs([self.path])       # vbi's own file, as appended (scenarios.outputs)


def _corrupt_cell(cells, numeric):
    """(column, text, why) of the first numeric cell of a row that does not read as a float
    (empty and "nan" are what failed runs hold), else None."""
    for j, col in numeric:
        text = cells[j]
        if text == "":
            continue
        try:
            float(text)
        except ValueError:
            return col, text, "is not a number"
    return None


#: The error metrics of a run's row: all four numbers, err2 and err2_band NaN alone (a smooth
#: bridge: no relative error), or all four NaN (the benchmark's rows: its scores are in their
#: own columns).
_ERRORS = ("err1", "err2", "err1_band", "err2_band")


def _damaged_ok_row(cells, numeric, scored: bool):
    """(column, text, why) of a row marked ok whose numbers no run writes: a non-finite value
    (inf, 1e400), a negative error, fraction, count or time, a lift-off fraction above 1, or
    an error metric missing where its pair has a value (err2 blanked while err2_band holds
    one); ``scored``: the run function writes err1 and err1_band (``execute_task``). Such a
    row would be taken for a finished run and enter the summary (err2 = -1: a mean of -4 %)."""
    values = {}
    for j, col in numeric:
        text = cells[j]
        v = float(text) if text != "" else math.nan
        values[col] = (v, text)
        if math.isinf(v):
            return col, text, "is not finite"
        if v < 0:
            return col, text, "is negative (an error, a fraction, a count or a time is >= 0)"
        if col.startswith("lift_off_fraction") and v > 1:
            return col, text, "is above 1 (a fraction of the samples)"
    have = {c for c in _ERRORS if c in values and math.isfinite(values[c][0])}
    allowed = [set(_ERRORS), {"err1", "err1_band"}] + ([] if scored else [set()])
    if all(c in values for c in _ERRORS) and have not in allowed:
        missing = next(c for c in ("err1", "err1_band", "err2", "err2_band") if c not in have
                       and (c in ("err1", "err1_band") or have & {"err2", "err2_band"}))
        pair = {"err1": "err1_band", "err1_band": "err1", "err2": "err2_band", "err2_band": "err2"}
        why = (f"is missing in a finished run (its {pair[missing]} has a value)"
               if pair[missing] in have else "is missing in a finished run")
        return missing, values[missing][1], why
    return None


def _cell(value):
    if isinstance(value, float):
        return repr(value)                    # round-trips exactly; nan as "nan"
    return value


# ---------------------------------------------------------------------- progress
class SweepProgress:
    """A progress bar on stderr: runs done, failures, runs per second, elapsed and estimated
    time left.

    On a terminal it redraws one line; otherwise it prints a line every 5 % or 15 s.
    """

    def __init__(self, total: int, skipped: int = 0, label: str = "sweep", stream=None,
                 enabled: bool = True):
        self.total, self.skipped, self.label = total, skipped, label
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.done = self.failed = 0
        self.start = time.perf_counter()
        self._last = 0.0
        self._last_done = 0
        if enabled and skipped:
            print(f"{label}: resuming, {skipped} of {skipped + total} runs already in the results file",
                  file=self.stream, flush=True)

    def update(self, row: dict) -> None:
        self.done += 1
        self.failed += row.get("status") != "ok"
        if not self.enabled:
            return
        now = time.perf_counter()
        step = max(1, self.total // 20)
        final = self.done == self.total
        if self.tty and (now - self._last > 0.1 or final):
            self.stream.write("\r" + self._line(now) + ("\n" if final else ""))
            self.stream.flush()
            self._last = now
        elif not self.tty and (final or self.done - self._last_done >= step or now - self._last > 15):
            print(self._line(now), file=self.stream, flush=True)
            self._last, self._last_done = now, self.done

    def _line(self, now) -> str:
        elapsed = now - self.start
        frac = self.done / self.total if self.total else 1.0
        width = 24
        bar = "#" * int(round(frac * width))
        left = elapsed / self.done * (self.total - self.done) if self.done else float("nan")
        fail = f", {self.failed} failed" if self.failed else ""
        rate = f"{self.done / elapsed:.1f} runs/s, " if elapsed > 0 and self.done else ""
        return (f"{self.label} [{bar:<{width}}] {self.done}/{self.total}{fail}  "
                f"{rate}{_clock(elapsed)} elapsed, ~{_clock(left)} left")

    def close(self) -> None:
        if self.enabled and self.tty and self.done < self.total:
            self.stream.write("\n")


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    seconds = int(round(seconds))
    return f"{seconds // 60}:{seconds % 60:02d}"


# ---------------------------------------------------------------------- executors
#: The environment the worker processes start in: single-threaded BLAS (one process per core),
#: and PYTHONSAFEPATH (Python >= 3.11), since multiprocessing starts its forkserver, resource
#: tracker and spawned workers with `python -c`, which puts the current folder first on
#: sys.path: a user's `concurrent.py` (or `numpy.py`) in the folder a sweep is started from
#: replaced the standard library's module there and killed the forkserver (EOFError).
_WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
               "PYTHONSAFEPATH": "1"}


@contextlib.contextmanager
def _environ(values: dict):
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update({k: v for k, v in values.items() if saved[k] is None})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)


def _forkserver_context():
    """A forkserver context whose server has numpy, scipy and the suite imported, with
    single-threaded BLAS (one process per core, as Dask's nanny sets it for its workers)."""
    import multiprocessing
    from multiprocessing import forkserver
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["scenarios.sweeps", "engines.reference", "estimator"])
    with _environ(_WORKER_ENV):
        forkserver.ensure_running()
    return ctx


def _ignore_sigint() -> None:
    """Pool workers leave Ctrl-C to the parent, which stops the sweep cleanly (a worker killed
    by it would otherwise turn its run into a failed row)."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _watch_parent(pid: int) -> None:
    """Exit this process as soon as process ``pid`` has ended (however it ended).

    Pool workers are children of the forkserver, not of the sweep's process, and each holds both
    ends of its task queue, so nothing else tells them that the sweep was killed (SIGKILL cannot
    be handled): they stayed alive, kept the forkserver and the resource tracker alive, and held
    the parent's stdout and stderr open (a pipe reading the sweep's output never ended). A pidfd
    becomes readable when its process exits; where there is none, a poll every 0.2 s.
    """
    import select

    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        os._exit(1)                            # already gone
    except (AttributeError, OSError):
        fd = None
    if fd is not None:
        select.select([fd], [], [])
    else:                                      # pragma: no cover - no pidfd (old kernel, not Linux)
        while True:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            except PermissionError:
                pass
            time.sleep(0.2)
    os._exit(1)                                # nobody is left to report to


def _init_worker(parent_pid: int) -> None:
    """A pool worker: Ctrl-C left to the parent, and gone when the parent is (see
    :func:`_watch_parent`)."""
    import threading

    from .resources import reuse_freed_memory
    _ignore_sigint()
    reuse_freed_memory()
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True,
                     name="vbi-parent-watch").start()


def _warm_up() -> int:
    """Import numpy, scipy and the suite in a worker and run one short pass of the paper's case
    with its estimate, so that the compiled kernels are loaded from numba's cache (about a
    second) and scipy.signal is imported before the sweep's clock starts. The worker's
    allocator keeps freed memory for the next run (:func:`scenarios.resources.reuse_freed_memory`)."""
    import estimator  # noqa: F401
    from .model import paper
    from .resources import reuse_freed_memory
    reuse_freed_memory()
    sc = paper("C", seed=1, approach_length_m=1.0, departure_length_m=0.5)
    records = [_engine("reference").simulate(sc, i) for i in range(len(sc.passes))]
    _estimate_and_score(sc, records, {})
    return os.getpid()


class _Executor:
    """Entering starts the executor, leaving stops it; nested ``with`` blocks share one start
    (so a caller can keep a pool or cluster up across several :func:`run_sweep` calls)."""

    name = "base"
    workers = 1
    start_s = 0.0
    _depth = 0

    def __enter__(self):
        if self._depth == 0:
            start = time.perf_counter()
            self._start()
            self.start_s = time.perf_counter() - start
        self._depth += 1
        return self

    def __exit__(self, *exc):
        self._depth -= 1
        if self._depth == 0:
            self._stop()
        return False

    def _start(self) -> None:
        pass

    def _stop(self) -> None:
        pass


class SerialExecutor(_Executor):
    """Runs the tasks one after the other in this process (debugging, tiny sweeps)."""

    name = "serial"

    def map_unordered(self, fn, tasks):
        for task in tasks:
            yield fn(task)

    def describe(self) -> str:
        return "serial (this process)"


class ProcessExecutor(_Executor):
    """A local process pool (``concurrent.futures``, forkserver), ``workers`` processes
    (default: every core), at most ``4 * workers`` tasks in flight."""

    name = "process"

    def __init__(self, workers: int | None = None):
        if workers is not None and not (isinstance(workers, int) and workers >= 1):
            raise ValueError(f"workers must be an integer >= 1; got {workers!r}")
        self.workers = workers or os.cpu_count() or 1
        self.start_s = 0.0
        self._pool = None

    def _start(self):
        self._ctx = _forkserver_context()
        self._pool = self._new_pool()

    def _new_pool(self):
        from concurrent.futures import ProcessPoolExecutor, wait
        pool = ProcessPoolExecutor(self.workers, mp_context=self._ctx, initializer=_init_worker,
                                   initargs=(os.getpid(),))
        # start every worker now (and let the forkserver finish its imports), so that the
        # sweep's wall time measures runs, not start-up
        wait([pool.submit(_warm_up) for _ in range(self.workers)])
        return pool

    def _stop(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def abort(self) -> None:
        """Stop at once (Ctrl-C, SIGTERM): the workers are terminated, their runs left for a
        resume, instead of waiting for the runs in flight to finish."""
        if self._pool is None:
            return
        procs = list((getattr(self._pool, "_processes", None) or {}).values())
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.terminate()
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.join(5)
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._pool = None

    def describe(self) -> str:
        return f"process pool ({self.workers} workers)"

    def map_unordered(self, fn, tasks):
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        tasks = iter(tasks)
        pending = {}
        window = 4 * self.workers

        def fill():
            while len(pending) < window:
                task = next(tasks, None)
                if task is None:
                    return
                pending[self._pool.submit(fn, task)] = task

        try:
            fill()
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                broken = False
                for fut in done:
                    task = pending.pop(fut)
                    try:
                        row = fut.result()
                    except BrokenProcessPool as exc:
                        broken = True
                        row = failed_row(task, f"worker process died ({_error_text(exc)})")
                    except Exception as exc:
                        row = failed_row(task, exc)
                    yield row
                if broken:                     # every pending future of a broken pool fails too
                    self._pool.shutdown(wait=False, cancel_futures=True)
                    self._pool = self._new_pool()
                fill()
        finally:
            for fut in pending:
                fut.cancel()


class DaskExecutor(_Executor):
    """Dask distributed: an existing scheduler (``address``, e.g. ``tcp://host:8786``) or a
    ``LocalCluster`` of ``n_workers`` single-threaded worker processes bound to 127.0.0.1.

    Workers of an external cluster must have this suite importable (``pip install -e .``).
    At most ``4 * threads`` tasks are in flight.
    """

    name = "dask"

    def __init__(self, address: str | None = None, n_workers: int | None = None):
        if address is None and not (isinstance(n_workers, int) and n_workers >= 1):
            raise ValueError(f"--dask-local needs a number of workers >= 1; got {n_workers!r}")
        self.address, self.n_workers = address, n_workers
        self.cluster = self.client = None
        self.start_s = 0.0
        self._threads = n_workers or 1
        self.scheduler_address, self.worker_addresses = address, []

    def _start(self):
        import logging
        try:
            import distributed
        except ImportError as exc:           # pragma: no cover - dask is a dependency
            raise ValueError("Dask is not installed: pip install 'dask[distributed]'") from exc
        if self.address is None:
            import dask
            # the workers' statistical profiler samples every thread each 10 ms: measurable CPU
            # stolen from 0.15 s tasks, and nothing here reads the profiles
            # Dask's nannies export MALLOC_TRIM_THRESHOLD_ = 64 kB, which returns freed memory
            # at once and switches off glibc's adaptive mmap threshold: every array above 128 kB
            # is then mmap'ed and page-faulted afresh. The workers get the allocator of the
            # process pool's instead (scenarios.resources.ALLOCATOR_ENV; glibc ignores an mmap
            # threshold above 32 MiB, as the 64 MiB set here before was)
            # The scheduler runs in this process, beside the sweep's own loop: its periodic work
            # cost 0.10 cores of the 2 against the process pool's 0.025 (measured: 4,000 runs).
            # Work stealing only moves the few queued batches between workers (at most 4 per
            # worker are in flight), the system monitor feeds the dashboard, which is off, and
            # the 20 ms tick of every process only warns of a blocked event loop: without them
            # 0.075 cores, and vbi bench's 10,000 runs 0.94 of the pool's throughput (was 0.92)
            from .resources import ALLOCATOR_ENV
            dask.config.set({"distributed.scheduler.work-stealing": False,
                             "distributed.admin.system-monitor.interval": "5s",
                             "distributed.admin.tick.interval": "1s",
                             "distributed.worker.profile.enabled": False,
                             **{f"distributed.nanny.pre-spawn-environ.{name}": value
                                for name, value in ALLOCATOR_ENV.items()}})
            with _environ({"PYTHONSAFEPATH": "1"}):       # see _WORKER_ENV
                self.cluster = distributed.LocalCluster(
                    n_workers=self.n_workers, threads_per_worker=1, processes=True,
                    host="127.0.0.1", dashboard_address=None, worker_dashboard_address=None,
                    silence_logs=logging.ERROR)
            self.client = distributed.Client(self.cluster)
        else:
            try:
                self.client = distributed.Client(self.address, timeout=30)
            except OSError as exc:
                raise ValueError(f"cannot reach the Dask scheduler at {self.address}: {exc}") from None
        if self.address is None:
            self.client.wait_for_workers(self.n_workers, timeout=120)
        self.client.run(_warm_up)                # import numpy, scipy and the suite on every worker
        self._threads = max(1, sum(self.client.nthreads().values()))
        info = self.client.scheduler_info()
        self.scheduler_address = info.get("address", self.address)
        self.worker_addresses = sorted(info.get("workers", {}))

    def _stop(self):
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        self.client = self.cluster = None

    @property
    def workers(self) -> int:
        return self._threads

    def describe(self) -> str:
        where = self.address or "LocalCluster on 127.0.0.1"
        return f"dask ({where}, {self.workers} single-threaded workers)"

    def map_unordered(self, fn, tasks):
        from distributed import as_completed

        tasks = iter(tasks)
        pending = {}
        window = 4 * self.workers
        stream = as_completed()

        def submit_one():
            task = next(tasks, None)
            if task is None:
                return False
            fut = self.client.submit(fn, task, pure=False)
            pending[fut.key] = (fut, task)
            stream.add(fut)
            return True

        try:
            for _ in range(window):
                if not submit_one():
                    break
            for fut in stream:
                _, task = pending.pop(fut.key)
                try:
                    row = fut.result()
                except Exception as exc:        # a lost worker (KilledWorker), cancellation, ...
                    row = failed_row(task, exc)
                fut.release()
                yield row
                submit_one()
        finally:
            for fut, _ in pending.values():
                fut.cancel()


def make_executor(workers: int | None = None, scheduler: str | None = None,
                  dask_local: int | None = None):
    """The executor the command-line options ask for (process pool by default)."""
    if scheduler and dask_local:
        raise ValueError("give either --scheduler or --dask-local, not both")
    if scheduler:
        if not scheduler.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
            raise ValueError(f"--scheduler must be an address like tcp://HOST:PORT; got {scheduler!r}")
        return DaskExecutor(address=scheduler)
    if dask_local:
        return DaskExecutor(n_workers=dask_local)
    if workers == 0:
        return SerialExecutor()
    return ProcessExecutor(workers)


# ---------------------------------------------------------------------- running a sweep
@dataclasses.dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    rows : list of dict
        Every row of the results file, typed (parameters as in the sweep, metrics as float).
    path : Path
        The results CSV.
    total, ran, skipped, failed : int
        Runs in the sweep, run now, skipped (already finished), failed (in the whole file).
    wall_s : float
        Wall time of this call's runs, from the first submission to the last row [s].
    executor : str
    executor_start_s : float
        Time to start the executor (pool or cluster) [s], not in ``wall_s``.
    parent_rss_mb : tuple
        Resident memory of this (parent) process before and after the runs [MB].
    interrupted : bool
    stopped_by : str
        What interrupted it: ``"SIGINT"`` (Ctrl-C), ``"SIGTERM"``, ``"SIGHUP"``, or "".
    """

    rows: list
    path: Path
    total: int
    ran: int
    skipped: int
    failed: int
    wall_s: float
    executor: str
    executor_start_s: float
    parent_rss_mb: tuple
    interrupted: bool = False
    stopped_by: str = ""
    machine: dict = dataclasses.field(default_factory=dict)

    @property
    def throughput(self) -> float:
        """Runs per second of this call."""
        return self.ran / self.wall_s if self.wall_s > 0 else float("nan")


def _cpu_times():
    """(total, idle) jiffies of the whole machine from /proc/stat (None where unavailable)."""
    try:
        with open("/proc/stat") as fh:
            fields = [int(v) for v in fh.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    return sum(fields[:8]), fields[3] + fields[4]


def machine_load(before, after, own_cpu_s: float, wall_s: float) -> dict:
    """How busy the machine was during a sweep, and how much of it was not this sweep.

    ``busy_cores``: average cores in use by everything; ``own_cores``: this sweep's workers
    (their CPU time / wall); ``other_cores``: the rest (other users of the machine).
    """
    ncpu = os.cpu_count() or 1
    out = {"cores": ncpu, "loadavg": None}
    with contextlib.suppress(OSError):
        out["loadavg"] = [float(v) for v in Path("/proc/loadavg").read_text().split()[:3]]
    if before is None or after is None or wall_s <= 0:
        return out
    total, idle = after[0] - before[0], after[1] - before[1]
    busy = (1 - idle / total) * ncpu if total > 0 else math.nan
    own = own_cpu_s / wall_s
    out.update({"busy_cores": busy, "own_cores": own, "other_cores": max(0.0, busy - own)})
    return out


def parent_rss_mb() -> float:
    """This process's resident memory [MB] (psutil, else the peak from ``resource``)."""
    try:
        import psutil
        return psutil.Process().memory_info().rss / 2**20
    except ImportError:                       # pragma: no cover
        import resource
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _typed_rows(sweep: Sweep, raw: list[dict]) -> list[dict]:
    params = {t["run_id"]: t for t in sweep.tasks()}
    out = []
    for r in raw:
        task = params.get(r["run_id"])
        if task is None:                      # a row of another sweep version: keep it out
            continue
        row = {"run_id": r["run_id"], "status": r["status"], "error": r["error"],
               "engine": r["engine"], "seed": task["seed"]}
        row.update({k: v for k, v in task["params"].items() if k != "engine"})
        for k in METRICS + TIMING[:-1]:
            try:
                row[k] = float(r[k]) if r[k] != "" else math.nan
            except ValueError:
                row[k] = math.nan
        row["worker"] = r["worker"]
        row.update({k: r.get(k, "") for k in sweep.outputs})    # as read (the task's columns)
        out.append(row)
    return out


def _adopt(sweep: Sweep, csv_path: Path, keep_as: Path) -> None:
    """The folder holds another definition's results: keep that file as ``keep_as`` and carry
    over the rows of the runs this sweep also has (same run id = same run), e.g. when a sweep
    gains seeds or axis values."""
    with open(csv_path, newline="", encoding="utf-8") as fh:
        old_rows = [r for r in csv.DictReader(fh) if r.get("run_id")]
    os.replace(csv_path, keep_as)
    tasks = {t["run_id"]: t for t in sweep.tasks()}
    kept = {}
    for r in old_rows:
        task = tasks.get(r["run_id"])
        if task is None or r["run_id"] in kept or r.get("worker") is None:
            continue                               # not in this sweep, repeated, or torn
        merged = {**r, **{k: _cell(v) for k, v in task["params"].items() if k != "engine"}}
        kept[r["run_id"]] = merged
    ResultStore(csv_path, sweep.columns())._rewrite(list(kept.values()))
    print(f"{sweep.name}: the folder held another sweep definition (kept as {keep_as.name}); "
          f"{len(kept)} of its runs belong to this sweep and are reused", file=sys.stderr)


def run_sweep(sweep: Sweep, out_dir, executor=None, *, progress: bool = True,
              retry_failed: bool = False, fresh: bool = False, max_runs: int | None = None,
              label: str | None = None, memory_limit_bytes: int | None = None,
              batch_size: int | None = None) -> SweepResult:
    """Run the unfinished runs of ``sweep`` and append their rows to ``out_dir/runs.csv``.

    Parameters
    ----------
    sweep : Sweep
    out_dir : path-like
        Holds ``sweep.json`` (the definition) and ``runs.csv``. If the folder holds another
        definition's results, that file is kept as ``runs-<digest>.csv`` and the rows of the
        runs both definitions share (same run id) are carried over.
    executor : SerialExecutor, ProcessExecutor or DaskExecutor, optional
        Default: a process pool on every core. Entered and left here.
    retry_failed : bool
        Run the failed runs again (their old rows are removed first).
    fresh : bool
        Discard the folder's previous results.
    max_runs : int, optional
        Stop after this many new rows (>= 0; the rest stay for a later resume).
    memory_limit_bytes : int, optional
        Refuse a run whose estimated memory exceeds this (a failed row saying so; default
        :func:`scenarios.resources.memory_limit_bytes`).
    batch_size : int, optional
        Runs per submission to a worker (default: sized from the runs' wall time, see
        :class:`_Batches`); a batch's rows are written as it finishes.
    """
    from .folderlock import folder_lock
    from .outputs import MANIFEST
    from .validate import integer

    if max_runs is not None:
        max_runs = integer(max_runs, "max_runs (--max-runs)", 0)
    if batch_size is not None:
        batch_size = integer(batch_size, "batch_size (--batch-size)", 1, 100_000)
    out = Path(out_dir)
    # what this call creates, to remove again if it fails before any result exists (an
    # unreachable scheduler left sweep.json in a folder of its own)
    created = [p for p in (*reversed(out.parents), out, out / "sweep.json", out / MANIFEST)
               if not p.exists()]
    try:
        # one writer per folder: a second process appending to runs.csv while this one
        # replaces it by rename (a repair, --retry-failed) would lose rows
        with folder_lock(out, f"sweep {sweep.name!r}"):
            return _run_sweep_locked(sweep, out, executor, progress=progress,
                                     retry_failed=retry_failed, fresh=fresh, max_runs=max_runs,
                                     label=label, memory_limit_bytes=memory_limit_bytes,
                                     batch_size=batch_size)
    except BaseException:
        if not (out / "runs.csv").exists():
            for path in reversed(created):            # files, then folders innermost first
                with contextlib.suppress(OSError):
                    path.unlink() if path.name in ("sweep.json", MANIFEST) else path.rmdir()
        raise


def _run_sweep_locked(sweep, out, executor, *, progress, retry_failed, fresh, max_runs, label,
                      memory_limit_bytes, batch_size):
    from .report import write_json

    meta_path, csv_path = out / "sweep.json", out / "runs.csv"
    digest = sweep.digest()
    old = None
    if meta_path.exists():
        try:
            old = json.loads(meta_path.read_text()).get("digest")
        except (json.JSONDecodeError, AttributeError):
            old = None
    if fresh:
        csv_path.unlink(missing_ok=True)
    elif old != digest and csv_path.exists() and csv_path.stat().st_size:
        _adopt(sweep, csv_path, out / f"runs-{old or 'unknown'}.csv")
    if fresh or old != digest:
        write_json(meta_path, {"digest": digest, "columns": sweep.columns(), **sweep.to_spec()})

    store = ResultStore(csv_path, sweep.columns(), scored=not sweep.task)
    existing = store.load()
    if retry_failed:
        failed_ids = {r["run_id"] for r in existing if r["status"] != "ok"}
        if failed_ids:
            store.drop(failed_ids)
            existing = [r for r in existing if r["run_id"] not in failed_ids]
    finished = {r["run_id"] for r in existing}
    todo = [t["run_id"] for t in sweep.tasks() if t["run_id"] not in finished]
    if max_runs is not None:
        todo = todo[:max_runs]
    todo_set = set(todo)
    skipped = len(finished)
    executor = executor or ProcessExecutor()
    bar = SweepProgress(len(todo), skipped=len(finished), label=label or sweep.name, enabled=progress)
    rss0 = parent_rss_mb()
    ran, interrupted, wall, start_s, own_cpu, stopped_by = 0, False, 0.0, 0.0, 0.0, ""
    cpu_before = cpu_after = None
    if todo:
        with executor:
            start_s = getattr(executor, "start_s", 0.0)
            cpu_before = _cpu_times()
            start = time.perf_counter()
            try:
                batches = _Batches(({**t, "memory_limit_bytes": memory_limit_bytes}
                                    for t in sweep.tasks() if t["run_id"] in todo_set),
                                   len(todo), getattr(executor, "workers", 1), batch_size)
                run_batch = functools.partial(execute_batch, task=sweep.task)
                for rows in executor.map_unordered(run_batch, batches):
                    for row in rows:
                        store.append(row)
                        bar.update(row)
                        batches.observe(row)
                        ran += 1
                        if isinstance(row.get("cpu_s"), float) and math.isfinite(row["cpu_s"]):
                            own_cpu += row["cpu_s"]
            except KeyboardInterrupt as exc:      # Ctrl-C, or SIGTERM/SIGHUP (scenarios.cli)
                interrupted = True
                stopped_by = type(exc).__name__ if type(exc) is not KeyboardInterrupt else "SIGINT"
                stopped_by = getattr(exc, "signal_name", stopped_by)
                if hasattr(executor, "abort"):
                    executor.abort()
            finally:
                wall = time.perf_counter() - start
                cpu_after = _cpu_times()
                store.close()
                bar.close()
    if interrupted:
        print(f"{sweep.name}: interrupted after {ran} runs; run the same command again to resume",
              file=sys.stderr, flush=True)
    rows = _typed_rows(sweep, store.load())
    from .outputs import record_outputs
    record_outputs([p for p in (meta_path, csv_path) if p.exists()])   # this run's (resumed or not)
    return SweepResult(rows=rows, path=csv_path, total=len(sweep), ran=ran, skipped=skipped,
                       failed=sum(r["status"] != "ok" for r in rows), wall_s=wall,
                       executor=executor.describe() if todo else (
                           "none (all runs finished)" if skipped == len(sweep) else "none (--max-runs 0)"),
                       executor_start_s=start_s, parent_rss_mb=(rss0, parent_rss_mb()),
                       interrupted=interrupted, stopped_by=stopped_by,
                       machine=machine_load(cpu_before, cpu_after, own_cpu, wall) if todo else {})


# ---------------------------------------------------------------------- summaries
def _stats(values) -> dict:
    v = np.asarray([x for x in values if isinstance(x, float) and math.isfinite(x)])
    if v.size == 0:
        return {"mean": math.nan, "median": math.nan, "min": math.nan, "max": math.nan}
    return {"mean": float(v.mean()), "median": float(np.median(v)), "min": float(v.min()),
            "max": float(v.max())}


def group_summary(rows: list[dict], keys: list[str]) -> list[dict]:
    """One row per distinct combination of ``keys``: counts and err1, err2, lift-off statistics
    over the finished runs (err2 in % here, lift-off as a fraction)."""
    groups: dict = {}
    for r in rows:
        groups.setdefault(tuple(r.get(k) for k in keys), []).append(r)
    out = []
    for key, members in groups.items():
        ok = [m for m in members if m["status"] == "ok"]
        e1, e2 = _stats([m["err1"] for m in ok]), _stats([m["err2"] for m in ok])
        lo = _stats([m["lift_off_fraction_bridge"] for m in ok])
        row = dict(zip(keys, key))
        row.update({"runs": len(members), "failed": len(members) - len(ok),
                    "err1_mean_m": e1["mean"], "err2_mean_pct": 100 * e2["mean"],
                    "err2_median_pct": 100 * e2["median"], "err2_min_pct": 100 * e2["min"],
                    "err2_max_pct": 100 * e2["max"], "lift_off_bridge_mean": lo["mean"],
                    "lift_off_bridge_max": lo["max"],
                    "wall_s_mean": _stats([m["wall_s"] for m in members])["mean"]})
        out.append(row)
    return out
