"""The engine interface shared by every backend: one ``Engine`` base class, one ``Record`` type.

An engine turns a scenario (duck-typed: see ``scenarios.Scenario``) and a pass index into a
:class:`Record` sampled at the sensor rate. Engines never import the estimator.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from typing import Any, ClassVar

import numpy as np

__all__ = ["Record", "Engine", "EngineError", "EngineUnavailable", "TRUTH_CHANNELS"]

#: The truth channels every engine fills (all sampled like ``Record.t`` unless noted).
TRUTH_CHANNELS = (
    "vehicle_disp",      # u_v [m], from static equilibrium on a flat rigid road
    "vehicle_vel",       # du_v/dt [m/s]
    "contact_disp",      # w = u_b(x, t) + R(x) [m]
    "bridge_disp",       # u_b(x(t), t) under the wheel [m] (0 off the bridge)
    "contact_force",     # wheel-deck contact force F, upward on the deck [N] (paper eq. 6); > 0 pulls
    "midspan_disp",      # u_b(L/2, t) [m]
    "lift_off",          # 1.0 while the wheel is off the deck, else 0.0
)


class EngineError(RuntimeError):
    """A simulation that failed (no convergence, instability); never a partial record."""


class EngineUnavailable(ImportError):
    """The engine's package does not import; the message says how to install it."""


@dataclasses.dataclass
class Record:
    """One pass as an instrumented vehicle records it, plus the simulation's truth.

    Attributes
    ----------
    t : ndarray
        Sample times [s], t_k = k / fs, starting when the vehicle is at x0.
    x : ndarray
        Wheel position [m] from the left support at ``t``.
    acc : ndarray
        Vertical acceleration of the sprung mass [m/s^2], gravity removed (the sensor reading).
    truth : dict of ndarray
        The channels of :data:`TRUTH_CHANNELS` at ``t``, plus ``beam_x`` (node positions [m]),
        ``beam_t`` (times [s]) and ``beam_disp`` (nodal displacements [m], shape
        (len(beam_t), len(beam_x))) at a reduced rate for visualization.
    meta : dict
        engine, versions, settings, speed_m_s, vehicle_mass_kg, wall_time_s, ...
    """

    t: np.ndarray
    x: np.ndarray
    acc: np.ndarray
    truth: dict
    meta: dict

    @property
    def sampling_rate_hz(self) -> float:
        return 1.0 / (self.t[1] - self.t[0])

    def check(self) -> "Record":
        """Raise EngineError if any channel is non-finite or mis-sized; return self."""
        n = self.t.size
        for name, arr in [("x", self.x), ("acc", self.acc)] + [
                (k, self.truth[k]) for k in TRUTH_CHANNELS]:
            arr = np.asarray(arr)
            if arr.shape != (n,):
                raise EngineError(f"{self.meta.get('engine')}: channel {name} has shape {arr.shape}, expected ({n},)")
            if not np.all(np.isfinite(arr)):
                bad = int(np.argmax(~np.isfinite(arr)))
                raise EngineError(f"{self.meta.get('engine')}: channel {name} is not finite from "
                                  f"t = {self.t[bad]:.4f} s (the simulation went unstable)")
        return self


class Engine:
    """Base class of the simulation backends (cf. PyBaMM's solvers, SciPy's solve_ivp methods).

    Subclasses set ``name`` and implement :meth:`_simulate`; :meth:`simulate` adds the common
    validation, timing and metadata.
    """

    name: ClassVar[str] = "base"
    #: Physics switches (``scenario.physics`` fields) that this engine can honour besides defaults.
    supports: ClassVar[frozenset] = frozenset()

    def simulate(self, scenario, pass_index: int = 0) -> Record:
        """Simulate pass ``pass_index`` of ``scenario`` and return its :class:`Record`."""
        if not isinstance(pass_index, (int, np.integer)) or not 0 <= pass_index < len(scenario.passes):
            raise ValueError(f"pass_index must be an integer in [0, {len(scenario.passes) - 1}]; got {pass_index!r}")
        self._check_physics(scenario.physics)
        start = time.perf_counter()
        rec = self._simulate(scenario, int(pass_index))
        rec.meta.setdefault("engine", self.name)
        rec.meta["wall_time_s"] = time.perf_counter() - start
        rec.meta["pass_index"] = int(pass_index)
        rec.meta.setdefault("speed_m_s", scenario.passes[pass_index].speed_m_s)
        rec.meta.setdefault("vehicle_mass_kg",
                            scenario.vehicle.mass_kg + scenario.passes[pass_index].added_mass_kg)
        return rec.check()

    def natural_frequencies_hz(self, scenario, count: int = 2) -> np.ndarray:
        """The first ``count`` bridge natural frequencies [Hz] measured on this engine's model."""
        raise NotImplementedError

    def versions(self) -> dict:
        return {"numpy": np.__version__}

    def _check_physics(self, physics) -> None:
        defaults = type(physics)()
        for f in dataclasses.fields(physics):
            if getattr(physics, f.name) != getattr(defaults, f.name) and f.name not in self.supports:
                raise ValueError(f"engine {self.name!r} does not support physics.{f.name}="
                                 f"{getattr(physics, f.name)!r}; use engine 'reference'")

    def _simulate(self, scenario, pass_index: int) -> Record:  # pragma: no cover - abstract
        raise NotImplementedError


def substeps_per_sample(scenario, default: int) -> int:
    """Internal steps per sensor sample: ``default`` unless ``scenario.solver_step_s`` is set,
    which must then divide the sensor step."""
    if scenario.solver_step_s is None:
        return default
    dt_sensor = 1.0 / scenario.sensor.sampling_rate_hz
    sub = max(1, int(round(dt_sensor / scenario.solver_step_s)))
    if abs(dt_sensor / sub - scenario.solver_step_s) > 1e-6 * scenario.solver_step_s:
        raise ValueError(f"solver_step_s must divide the sensor step {dt_sensor} s; "
                         f"got {scenario.solver_step_s}")
    return sub


def sample_times(scenario, pass_index: int) -> np.ndarray:
    """Sensor sample times [s] of a pass: t_k = k / fs up to the end of the departure slab."""
    fs = scenario.sensor.sampling_rate_hz
    n = int(np.floor(scenario.pass_duration_s(pass_index) * fs + 1e-9)) + 1
    return np.arange(n) / fs


@functools.lru_cache(maxsize=None)
def _version(module: str):
    from importlib import metadata
    try:
        return metadata.version(module)
    except metadata.PackageNotFoundError:
        return None


def versions_of(*modules: str) -> dict[str, Any]:
    """Installed versions of the named packages (missing ones are left out)."""
    return {m: v for m in modules if (v := _version(m)) is not None}
