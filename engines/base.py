"""The engine interface shared by every backend: one ``Engine`` base class, one ``Record`` type.

An engine turns one :class:`engines.problem.Problem` (a scenario's pass, discretised; built by
:meth:`Engine.simulate` from a duck-typed ``scenarios.Scenario``) into a :class:`Record` sampled at
the sensor rate. Engines never import the estimator.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from typing import Any, ClassVar

import numpy as np

__all__ = ["Record", "Engine", "EngineError", "EngineUnavailable", "UnsupportedFeature",
           "TRUTH_CHANNELS", "DOF_CHANNELS", "CONTACT_CHANNELS"]

#: The truth channels every engine fills (all sampled like ``Record.t`` unless noted). For a
#: vehicle with several DOFs and contacts these name the body DOF (``VehicleSystem.body_dof``) and
#: the first contact; :data:`DOF_CHANNELS` and :data:`CONTACT_CHANNELS` hold every one.
TRUTH_CHANNELS = (
    "vehicle_disp",      # u of the body DOF [m], from static equilibrium on a flat rigid road
    "vehicle_vel",       # its rate [m/s]
    "contact_disp",      # w = u_b(x, t) + R(x) under the first contact [m]
    "bridge_disp",       # u_b(x(t), t) under the first contact [m] (0 off the bridge)
    "contact_force",     # first contact's force F, upward on the deck [N] (paper eq. 6); > 0 pulls
    "midspan_disp",      # u_b(L/2, t) [m]
    "lift_off",          # 1.0 while the first contact is off the deck, else 0.0
)
#: Per-DOF truth channels: ``f"{kind}/{dof name}"`` (u [m or rad], u' and u'').
DOF_CHANNELS = ("dof_disp", "dof_vel", "dof_acc")
#: Per-contact truth channels: ``f"{kind}/{contact name}"``.
CONTACT_CHANNELS = ("contact_x", "contact_disp", "bridge_disp", "contact_force", "lift_off")


class EngineError(RuntimeError):
    """A simulation that failed (no convergence, instability); never a partial record."""


class EngineUnavailable(ImportError):
    """The engine's package does not import; the message says how to install it."""


class UnsupportedFeature(ValueError):
    """The engine cannot represent a feature of the problem (the message names it and says
    which engine can)."""


@dataclasses.dataclass
class Record:
    """One pass as an instrumented vehicle records it, plus the simulation's truth.

    Attributes
    ----------
    t : ndarray
        Sample times [s], t_k = k / fs, starting when the vehicle is at x0.
    x : ndarray
        Position [m] of the first contact (the wheel, or the front axle) from the left support.
    acc : ndarray
        The instrumented body's accelerometer [m/s^2], gravity removed (the sensor reading): the
        vehicle's primary sensor channel.
    truth : dict of ndarray
        The channels of :data:`TRUTH_CHANNELS`, ``f"{c}/{dof}"`` for ``c`` in :data:`DOF_CHANNELS`
        and ``f"{c}/{contact}"`` for ``c`` in :data:`CONTACT_CHANNELS`, at ``t``; plus ``beam_x``
        (node positions [m]), ``beam_t`` (times [s]) and ``beam_disp`` (nodal displacements [m],
        shape (len(beam_t), len(beam_x))) at a reduced rate for visualization.
    meta : dict
        engine, versions, settings, speed_m_s, vehicle_mass_kg, vehicle (its description),
        wall_time_s, ...
    channels : dict of ndarray
        Every accelerometer of the vehicle [m/s^2 or rad/s^2] (``VehicleSystem.sensors``), the
        primary one included (``channels[meta["primary_sensor"]] is acc``).
    """

    t: np.ndarray
    x: np.ndarray
    acc: np.ndarray
    truth: dict
    meta: dict
    channels: dict = dataclasses.field(default_factory=dict)

    @property
    def sampling_rate_hz(self) -> float:
        return 1.0 / (self.t[1] - self.t[0])

    @property
    def contact_names(self) -> list:
        return [k.split("/", 1)[1] for k in self.truth if k.startswith("contact_x/")]

    @property
    def dof_names(self) -> list:
        return [k.split("/", 1)[1] for k in self.truth if k.startswith("dof_disp/")]

    def check(self) -> "Record":
        """Raise EngineError if any channel is non-finite or mis-sized; return self."""
        n = self.t.size
        series = [(k, v) for k, v in self.truth.items() if k not in ("beam_x", "beam_t", "beam_disp")]
        missing = [k for k in TRUTH_CHANNELS if k not in self.truth]
        if missing:
            raise EngineError(f"{self.meta.get('engine')}: truth channels {missing} are missing")
        # 0 x = 0 for every finite x and NaN for inf and NaN: a channel's dot with zeros is NaN
        # exactly when one of its samples is not finite (one pass and no temporary per channel;
        # a record has dozens of channels)
        zeros = np.zeros(n)
        with np.errstate(invalid="ignore"):
            for name, arr in [("x", self.x), ("acc", self.acc)] + series + [
                    (f"channels[{k}]", v) for k, v in self.channels.items()]:
                arr = np.asarray(arr)
                if arr.shape != (n,):
                    raise EngineError(f"{self.meta.get('engine')}: channel {name} has shape "
                                      f"{arr.shape}, expected ({n},)")
                if not np.isfinite(np.dot(arr, zeros)):
                    bad = int(np.argmax(~np.isfinite(arr)))
                    raise EngineError(f"{self.meta.get('engine')}: channel {name} is not finite "
                                      f"from t = {self.t[bad]:.4f} s (the simulation went unstable)")
        return self

    @classmethod
    def from_states(cls, problem, t, *, u, ud, udd, contact_x, contact_disp, bridge_disp,
                    contact_force, lift_off, midspan_disp, beam_x, beam_t, beam_disp,
                    meta, span_mid_disp=None) -> "Record":
        """A record from the vehicle's states and the contacts' channels at the sample times.

        ``u``, ``ud``, ``udd`` have shape (len(t), n_dof); the contact arrays (len(t), n_contacts);
        ``midspan_disp`` (len(t),); ``span_mid_disp`` (len(t), n_spans), the displacement in the
        middle of each span (``truth["span_mid_disp/<k>"]``, k = 1, 2, ...). The accelerometer
        channels are the vehicle's sensors applied to ``udd``; the legacy truth channels are the
        body DOF's and the first contact's.
        """
        veh = problem.vehicle
        u, ud, udd = (np.asarray(a, dtype=float).reshape(len(t), veh.n_dof) for a in (u, ud, udd))
        contact = {name: np.asarray(a, dtype=float).reshape(len(t), len(veh.contacts))
                   for name, a in (("contact_x", contact_x), ("contact_disp", contact_disp),
                                   ("bridge_disp", bridge_disp), ("contact_force", contact_force),
                                   ("lift_off", lift_off))}
        # each channel a contiguous row of one transposed copy per array (a strided column
        # copy per channel costs more than the transpose)
        u_rows, ud_rows, udd_rows = (np.ascontiguousarray(a.T) for a in (u, ud, udd))
        contact_rows = {name: np.ascontiguousarray(a.T) for name, a in contact.items()}
        b = veh.body_dof
        truth = {"vehicle_disp": u_rows[b].copy(), "vehicle_vel": ud_rows[b].copy(),
                 "contact_disp": contact_rows["contact_disp"][0].copy(),
                 "bridge_disp": contact_rows["bridge_disp"][0].copy(),
                 "contact_force": contact_rows["contact_force"][0].copy(),
                 "midspan_disp": np.asarray(midspan_disp, dtype=float),
                 "lift_off": contact_rows["lift_off"][0].copy()}
        for kind, rows in (("dof_disp", u_rows), ("dof_vel", ud_rows), ("dof_acc", udd_rows)):
            for i, name in enumerate(veh.dof_names):
                truth[f"{kind}/{name}"] = rows[i]
        for kind, rows in contact_rows.items():
            for k, c in enumerate(veh.contacts):
                truth[f"{kind}/{c.name}"] = rows[k]
        if span_mid_disp is not None:
            mids = np.ascontiguousarray(np.asarray(span_mid_disp, dtype=float).reshape(len(t), -1).T)
            for k in range(mids.shape[0]):
                truth[f"span_mid_disp/{k + 1}"] = mids[k]
        truth.update(beam_x=np.asarray(beam_x, float), beam_t=np.asarray(beam_t, float),
                     beam_disp=np.asarray(beam_disp, float))
        channels = {name: np.asarray(s, dtype=float) @ udd_rows for name, s in veh.sensors.items()}
        meta = dict(meta)
        meta.setdefault("primary_sensor", veh.primary_sensor)
        meta.setdefault("vehicle", veh.describe())
        meta.setdefault("lift_off_fraction", float(np.mean(contact["lift_off"].max(axis=1))))
        return cls(t=np.asarray(t, float), x=contact_rows["contact_x"][0].copy(),
                   acc=channels[veh.primary_sensor], truth=truth, meta=meta, channels=channels)


class Engine:
    """Base class of the simulation backends (cf. PyBaMM's solvers, SciPy's solve_ivp methods).

    Subclasses set ``name`` and implement :meth:`_solve` on a :class:`engines.problem.Problem`;
    :meth:`simulate` builds the problem of a scenario's pass, :meth:`solve` adds the common
    capability check, timing, metadata and validation.
    """

    name: ClassVar[str] = "base"
    #: Physics switches (``scenario.physics`` fields) that this engine can honour besides defaults.
    supports: ClassVar[frozenset] = frozenset()

    def simulate(self, scenario, pass_index: int = 0) -> Record:
        """Simulate pass ``pass_index`` of ``scenario`` and return its :class:`Record`."""
        from .problem import Problem

        if not isinstance(pass_index, (int, np.integer)) or not 0 <= pass_index < len(scenario.passes):
            raise ValueError(f"pass_index must be an integer in [0, {len(scenario.passes) - 1}]; got {pass_index!r}")
        return self.solve(Problem.from_scenario(scenario, int(pass_index)))

    def solve(self, problem) -> Record:
        """Simulate one :class:`engines.problem.Problem` and return its :class:`Record`.

        Raises
        ------
        UnsupportedFeature
            If the problem holds something this engine cannot represent (:meth:`limitations`).
        EngineError
            If the simulation fails.
        """
        self._check_physics(problem.physics)
        reasons = self.limitations(problem)
        if reasons:
            raise UnsupportedFeature(f"engine {self.name!r} cannot simulate this problem: "
                                     f"{'; '.join(reasons)}")
        start = time.perf_counter()
        rec = self._solve(problem)
        rec.meta.setdefault("engine", self.name)
        rec.meta["wall_time_s"] = time.perf_counter() - start
        rec.meta["pass_index"] = problem.pass_index
        rec.meta.setdefault("speed_m_s", problem.speed_m_s)
        rec.meta.setdefault("vehicle_mass_kg", problem.vehicle.total_mass_kg)
        return rec.check()

    def limitations(self, problem) -> list:
        """What in ``problem`` this engine cannot represent (empty: it can run it)."""
        return []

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

    def _solve(self, problem) -> Record:  # pragma: no cover - abstract
        raise NotImplementedError


def sample_times(scenario, pass_index: int) -> "np.ndarray":
    """Sensor sample times [s] of a scenario's pass (``Problem.sample_times``)."""
    from .problem import Problem
    return Problem.from_scenario(scenario, pass_index).sample_times()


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
