"""``scenarios.run``: simulate every pass of a scenario on one engine, apply the sensor, then
estimate the profile with the estimator chosen by name."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

__all__ = ["Run", "run", "evaluate", "estimate_from_records", "ESTIMATORS", "estimator_names",
           "band_metrics", "sprung_mass_model", "bridge_modes", "instrumented_vehicle",
           "bridge_knowledge", "registry_inputs", "not_applicable", "EstimatorFailed"]


def estimator_names() -> list:
    """The estimators selectable by name: ``"paper"`` (the paper's faithful double-pass method,
    eqs. 26-28, known initial state, first two passes) and ``"robust"`` (``estimator.robust``),
    both from the scenario's inputs here, then every other member of the estimator registry
    (``estimator.registry.names()``: the literature's ``tikhonov``, ``contact_point``, ``kalman``,
    ``two_axle``, and any registered later), run on the records through the registry's
    interface (:func:`registry_inputs`)."""
    from estimator import registry

    return ["paper", "robust"] + [n for n in registry.names() if n not in ("paper", "robust")]


def __getattr__(name):
    # ESTIMATORS is computed when read, so that members registered after this module was
    # imported are selectable too (and importing scenarios.runs does not import the estimators)
    if name == "ESTIMATORS":
        return tuple(estimator_names())
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class EstimatorFailed(RuntimeError):
    """A registry member returned status -1 (a failure on valid input); the message is its."""


@dataclasses.dataclass
class Run:
    """The result of :func:`run`.

    Attributes
    ----------
    scenario : Scenario
    engine : str
    records : list of engines.Record
        One per pass, as the sensor read them (``acc`` carries the sensor's errors; the clean
        acceleration is ``truth["acc_clean"]``).
    estimate : estimator.Estimate, estimator.RobustEstimate or estimator.ProfileResult
        The estimated profile (``.x``, ``.roughness``); a registry member's result for the
        names other than "paper" and "robust".
    true_roughness : ndarray
        R at ``estimate.x``.
    metrics : dict
        err1 [m], err2 [fraction] over the bridge span (paper eqs. 33-34); err1_band, err2_band:
        the same after the band-limiting operator (``estimator.band_limit``) is applied alike to
        the estimate and the truth, with ``band_m`` the band [m]; wall times [s] and the
        lift-off fraction of the passes.
    estimator : str
        The estimator's name (:func:`estimator_names`).
    """

    scenario: object
    engine: str
    records: list
    estimate: object
    true_roughness: np.ndarray
    metrics: dict
    estimator: str = "paper"


def _paper_estimate(scenario, records, integration_order=None, initial_state="known",
                    record_start="approach", require_equal_speeds=True):
    """The paper's estimate from the first two records.

    ``initial_state="known"`` gives the estimator the true vehicle displacement and velocity at
    the record's first sample (the paper's assumption), and, when the record does not start in
    static equilibrium (``record_start="bridge"``), the true R there; ``"zero"`` lets it assume
    the vehicle at rest in static equilibrium on a level road (the transient is ignored).
    ``record_start="bridge"`` starts both records at the first sample with the wheel on the
    bridge (x >= 0), as a measurement triggered at the joint would. With
    ``require_equal_speeds=False`` the estimator assumes the first pass's speed for both passes
    (a speed mismatch it does not know of).
    """
    import estimator as est_pkg

    if initial_state not in ("known", "zero"):
        raise ValueError(f"estimator.initial_state must be 'known' or 'zero'; got {initial_state!r}")
    if record_start not in ("approach", "bridge"):
        raise ValueError(f"estimator.record_start must be 'approach' or 'bridge'; got {record_start!r}")
    from estimator.registry import NeedsNotMet

    if len(records) < 2:
        raise NeedsNotMet("the double-pass estimate needs two passes")
    p1, p2 = scenario.passes[0], scenario.passes[1]
    if require_equal_speeds and abs(p1.speed_m_s - p2.speed_m_s) > 1e-12 * p1.speed_m_s:
        raise NeedsNotMet(f"the paper's estimator needs equal speeds; got {p1.speed_m_s} and {p2.speed_m_s} m/s")
    body, k, c = sprung_mass_model(scenario)
    m1, m2 = body + p1.added_mass_kg, body + p2.added_mass_kg
    opts = {} if integration_order is None else {"integration_order": int(integration_order)}
    est = est_pkg.DoublePassEstimator(m1, k, c, m2 / m1, **opts)
    r1, r2 = records[0], records[1]
    starts = [0, 0]
    if record_start == "bridge":
        tol = 1e-9 * scenario.bridge.span_m
        for j, r in enumerate((r1, r2)):
            on = np.flatnonzero(r.x >= -tol)
            if on.size == 0:
                raise ValueError("record_start='bridge': the record never reaches the bridge")
            starts[j] = int(on[0])
    i1, i2 = starts
    n = min(r1.acc.size - i1, r2.acc.size - i2)
    rough0 = None
    if initial_state == "known":
        u0 = (r1.truth["vehicle_disp"][i1], r2.truth["vehicle_disp"][i2])
        v0 = (r1.truth["vehicle_vel"][i1], r2.truth["vehicle_vel"][i2])
        if i1 > 0:       # off equilibrium the estimator's default R(x0) does not hold: give it
            rough0 = float(scenario.roughness.height(np.array([r1.x[i1]]))[0])
    else:
        u0 = v0 = (0.0, 0.0)
    return est.estimate(r1.acc[i1:i1 + n], r2.acc[i2:i2 + n], scenario.sensor.sampling_rate_hz,
                        p1.speed_m_s, start_position_m=float(r1.x[i1]),
                        initial_displacement_m=u0, initial_velocity_m_s=v0,
                        initial_roughness_m=rough0, span_m=scenario.bridge.span_m)


def sprung_mass_model(scenario) -> tuple:
    """(m, k, c) of the sprung mass the estimators assume: the paper's vehicle itself, or a
    quarter car's body on its suspension (its massless-wheel assumption; the added mass goes on
    the body). Raises ``estimator.registry.NeedsNotMet`` (a ``ValueError``) for a vehicle that
    has no such reading."""
    from estimator.registry import NeedsNotMet

    reading = getattr(scenario.vehicle, "sprung_mass_equivalent", None)
    if reading is None:
        raise NeedsNotMet(f"the estimators assume a sprung mass on one suspension; a "
                         f"{scenario.vehicle.model} vehicle has none (use a sprung-mass or "
                         f"quarter-car vehicle)")
    return reading()


def bridge_modes(bridge, n_modes: int = 3):
    """The robust estimator's modal basis for ``bridge`` (an ``estimator.BridgeModes``): None
    (the estimator's own sin(i pi x / L), w_i = i^2 w_1) for the paper's simply supported
    uniform span, else the first ``n_modes`` modes of the bridge's FE model (``Bridge.modes``:
    interior supports, elastic bearings, damage) sampled every 5 cm."""
    from engines.problem import BridgeSystem
    from estimator.modes import BridgeModes

    if BridgeSystem.from_bridge(bridge).is_simply_supported_uniform:
        return None
    x = np.linspace(0.0, bridge.span_m, int(round(bridge.span_m / 0.05)) + 1)
    phi, omega = bridge.modes(x, n_modes)
    return BridgeModes.from_samples(x, phi.T, omega)


def _robust_estimate(scenario, records, bridge_modes_from="fe", vehicle_channels="auto", **options):
    """``RobustEstimator`` on the records. ``bridge_modes_from="fe"`` gives it the FE modes of
    the scenario's bridge when that is not the paper's span (:func:`bridge_modes`), ``"sine"``
    the paper's sin(i pi x / L) whatever the bridge. ``vehicle_channels="auto"`` reads a vehicle
    with several DOFs through its full linear model when the records measure every DOF
    (``RobustEstimator.estimate``'s ``vehicle``), ``"body"`` through its sprung-mass reading
    from the body channel alone (the paper's massless-wheel assumption)."""
    from engines.problem import Problem
    from estimator.robust import RobustEstimator

    if bridge_modes_from not in ("fe", "sine"):
        raise ValueError(f"estimator.bridge_modes_from must be 'fe' or 'sine'; got {bridge_modes_from!r}")
    if vehicle_channels not in ("auto", "body"):
        raise ValueError(f"estimator.vehicle_channels must be 'auto' or 'body'; got {vehicle_channels!r}")
    if bridge_modes_from == "fe" and "modes" not in options:
        options["modes"] = bridge_modes(scenario.bridge, options.get("n_modes", 3))
    system = Problem.from_scenario(scenario).vehicle
    names = [c for c in system.sensors if all(c in r.channels for r in records)]
    full = (vehicle_channels == "auto" and system.n_dof > 1 and names and np.linalg.matrix_rank(
        np.array([system.sensors[c] for c in names])) == system.n_dof)
    if full:     # the stiffness and damping only set the fit's weighting: the body's own
        b = system.body_dof
        k = float(system.stiffness[b, b]) or float(system.contact_stiffness[0])
        c = float(system.damping[b, b]) or 1e-3 * k
    else:
        body, k, c = sprung_mass_model(scenario)
    est = RobustEstimator(k, c, scenario.bridge.span_m, **options)
    passes = scenario.passes[:len(records)]
    fs = scenario.sensor.sampling_rate_hz
    if all(getattr(p, "constant_speed", True) for p in passes):
        motion = {"speeds_m_s": [p.speed_m_s for p in passes],
                  "start_positions_m": [float(r.x[0]) for r in records]}
    else:              # a speed that varies within a pass: the records' measured positions
        motion = {"speeds_m_s": None, "positions_m": [r.x for r in records]}
    speeds = motion.pop("speeds_m_s")
    if full:
        masses = [system.total_mass_kg + p.added_mass_kg for p in passes]
        return est.estimate([{c: r.channels[c] for c in names} for r in records], masses, speeds,
                            fs, vehicle=system, **motion)
    masses = [body + p.added_mass_kg for p in passes]
    return est.estimate([r.acc for r in records], masses, speeds, fs, **motion)


def instrumented_vehicle(scenario):
    """The instrumented vehicle's ``engines.VehicleSystem`` as the engines see it in the first
    pass (``engines.Problem.from_scenario(scenario).vehicle``, the first pass's added mass
    included); with traffic on the road in that pass, its own block of that combined system (the
    same DOFs, contacts and sensors, without the other vehicles')."""
    from engines.problem import Problem

    if getattr(scenario.passes[0], "traffic", ()):
        return scenario.vehicle.system().with_added_mass(float(scenario.passes[0].added_mass_kg))
    return Problem.from_scenario(scenario).vehicle


def bridge_knowledge(bridge, level: str) -> dict:
    """What a registry member is told of ``bridge`` for its ``Needs.bridge`` ``level``
    (``estimator.registry.BRIDGE_KNOWLEDGE``): nothing; the span [m]; and the first natural
    frequency [Hz] (the FE model's), the damping ratio and the mass m-bar L [kg]."""
    if level == "none":
        return {}
    if level == "span":
        return {"span_m": float(bridge.span_m)}
    return {"span_m": float(bridge.span_m), "frequency_hz": float(bridge.frequencies_hz(1)[0]),
            "damping_ratio": float(bridge.damping_ratio), "mass_kg": float(bridge.mass_kg)}


def registry_inputs(scenario, records, needs) -> dict:
    """The keyword arguments of ``estimator.registry.Member.estimate`` from the sensor's
    ``records`` of ``scenario``: every accelerometer channel of each pass, the sampling rate,
    each record's reference-contact positions, each pass's total mass (the vehicle's and its
    added mass, ``Scenario.vehicle_mass_kg``), the vehicle (:func:`instrumented_vehicle`) and
    the bridge knowledge ``needs.bridge`` asks for (:func:`bridge_knowledge`). Nothing is taken
    from the records' truth."""
    passes = [dict(r.channels) or {r.meta.get("primary_sensor") or "body": r.acc} for r in records]
    return {"passes": passes, "sampling_rate_hz": float(scenario.sensor.sampling_rate_hz),
            "positions_m": [np.asarray(r.x, dtype=float) for r in records],
            "masses_kg": [scenario.vehicle_mass_kg(i) for i in range(len(records))],
            "vehicle": instrumented_vehicle(scenario),
            "bridge": bridge_knowledge(scenario.bridge, needs.bridge)}


def _registry_estimate(scenario, records, name, **options):
    """A registry member (``estimator.registry.get(name, **options)``) on the records."""
    from estimator import registry

    member = registry.get(name, **options)
    out = member.estimate(**registry_inputs(scenario, records, member.needs))
    if not out.success:
        raise EstimatorFailed(f"{name}: {out.message}")
    return out


def estimate_from_records(scenario, records, estimator: str = "paper", **options):
    """The estimate from the records of ``scenario``.

    ``estimator="paper"``: the paper's estimate from the first two records, with the known
    initial state of each pass (the paper's assumption); ``options`` go to
    ``DoublePassEstimator``. ``estimator="robust"``: ``estimator.RobustEstimator`` on all the
    records, nothing taken from the truth; ``options`` go to its constructor (e.g. ``band_m``).
    Any other name of :func:`estimator_names`: that member of ``estimator.registry`` on the
    records through :func:`registry_inputs` (nothing from the truth); ``options`` go to its
    constructor; it returns an ``estimator.ProfileResult`` (status 1: a caveat in its message).

    Raises ``estimator.registry.NeedsNotMet`` where the estimator does not apply to the case
    (too few passes or contacts, no sprung-mass reading, ...), :class:`EstimatorFailed` where a
    member fails on valid input (status -1), ``ValueError`` for an unknown name or option.
    """
    if estimator == "paper":
        return _paper_estimate(scenario, records, **options)
    if estimator == "robust":
        return _robust_estimate(scenario, records, **options)
    names = estimator_names()
    if estimator not in names:
        raise ValueError(f"estimator must be one of {', '.join(names)}; got {estimator!r}")
    return _registry_estimate(scenario, records, estimator, **options)


def band_metrics(x, estimated, true, span_m: float, band_m) -> dict:
    """err1_band [m] and err2_band [fraction] over the bridge span after the same band-limiting
    operator (over the whole record) is applied to the estimate and to the truth."""
    import estimator as est_pkg

    lo, hi = est_pkg.check_band(band_m)
    # one filter pass over both rows, compiled: the scoring runs where an engine ran (numba is
    # loaded), and the numpy recurrences were 1.3 ms of a 12 ms sweep run
    a, b = est_pkg.band_limit(x, np.vstack([estimated, true]), (lo, hi), method="numba")
    errs = est_pkg.profile_errors(x, a, b, span_m)
    return {"err1_band": errs["err1"], "err2_band": errs["err2"], "band_m": [lo, hi]}


def run(scenario, engine: str = "reference", estimator: str = "paper", band_m=None,
        **estimator_options) -> Run:
    """Simulate every pass of ``scenario`` on ``engine``, read it with ``scenario.sensor`` and
    estimate the roughness.

    Parameters
    ----------
    scenario : Scenario
    engine : str or engines.Engine
        An engine name (``engines.names()``) or instance.
    estimator : str or None
        The estimator (:func:`estimator_names`: "paper", "robust", "tikhonov", ...); None
        simulates and reads the passes only.
    band_m : (float, float), optional
        Wavelength band [m] of the band-limited metrics (default ``estimator.DEFAULT_BAND_M``,
        0.5 m to 10 m); the robust estimator and the registry's members estimate in the same
        band unless ``estimator_options`` set their own ``band_m``.
    estimator_options
        Passed to the estimator (``DoublePassEstimator``, ``RobustEstimator`` or the registry
        member's constructor).
    """
    import engines
    import estimator as est_pkg

    from .sensors import apply_to_record

    names = estimator_names()
    if estimator is not None and estimator not in names:
        raise ValueError(f"estimator must be one of {', '.join(names)} or None; got {estimator!r}")
    band = est_pkg.check_band(est_pkg.DEFAULT_BAND_M if band_m is None else band_m)
    eng = engines.get(engine) if isinstance(engine, str) else engine
    start = time.perf_counter()
    records = [eng.simulate(scenario, i) for i in range(len(scenario.passes))]
    sim_wall = time.perf_counter() - start
    records = [apply_to_record(r, scenario.sensor, i) for i, r in enumerate(records)]
    if estimator is None:                  # the passes only (any vehicle)
        return Run(scenario=scenario, engine=eng.name, records=records, estimate=None,
                   true_roughness=np.empty(0), metrics={"simulate_wall_s": sim_wall}, estimator=None)
    est, true, metrics = evaluate(scenario, records, estimator, band, **estimator_options)
    metrics.update({
        "simulate_wall_s": sim_wall,
        "lift_off_fraction": float(np.mean([r.meta.get("lift_off_fraction", 0.0) for r in records])),
    })
    return Run(scenario=scenario, engine=eng.name, records=records, estimate=est,
               true_roughness=true, metrics=metrics, estimator=estimator)


def evaluate(scenario, records, estimator: str = "paper", band_m=None, **options):
    """The pipeline's second half, shared by :func:`run`, the sweeps and studies: the estimate
    of ``estimator`` (:func:`estimator_names`) from the sensor's ``records``, and its score against
    the scenario's true roughness.

    Returns ``(estimate, true_roughness, metrics)``: err1 [m] and err2 [fraction] over the
    bridge span (paper eqs. 33-34; err2 NaN on a smooth bridge), err1_band and err2_band after
    the same band-limiting operator on both, band_m, estimate_wall_s. The robust estimator
    and the registry's members estimate in ``band_m`` (default ``estimator.DEFAULT_BAND_M``)
    unless ``options`` say. Raises what :func:`estimate_from_records` raises.
    """
    import estimator as est_pkg

    band = est_pkg.check_band(est_pkg.DEFAULT_BAND_M if band_m is None else band_m)
    if estimator != "paper":
        options.setdefault("band_m", band)
    start = time.perf_counter()
    est = estimate_from_records(scenario, records, estimator=estimator, **options)
    est_wall = time.perf_counter() - start
    true = scenario.roughness.height(est.x, reuse_grid=True)    # the engine's, where it has it
    span = scenario.bridge.span_m
    metrics = {"err1": float("nan"), "err2": float("nan")}
    if np.any(true[est_pkg.on_bridge(est.x, span)]):
        metrics.update(est_pkg.profile_errors(est.x, est.roughness, true, span))
        metrics.update(band_metrics(est.x, est.roughness, true, span, band))
    else:                              # smooth bridge: err2 undefined, err1 still meaningful
        metrics["err1"] = est_pkg.profile_errors(est.x, est.roughness, true, span)["err1"]
        metrics.update({"err1_band": band_metrics(est.x, est.roughness, true, span, band)["err1_band"],
                        "err2_band": float("nan"), "band_m": list(band)})
    metrics["estimate_wall_s"] = est_wall
    residual = (getattr(est, "diagnostics", None) or {}).get("residual")
    if residual:                       # the robust estimator's tell of a disturbance on the deck
        from estimator.robust import residual_warning
        metrics["residual_on_to_off"] = residual["on_to_off"]
        metrics["residual_warning"] = residual_warning(est) is not None
    return est, true, metrics
