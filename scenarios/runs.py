"""``scenarios.run``: simulate every pass of a scenario on one engine, then estimate the profile."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

__all__ = ["Run", "run", "estimate_from_records"]


@dataclasses.dataclass
class Run:
    """The result of :func:`run`.

    Attributes
    ----------
    scenario : Scenario
    engine : str
    records : list of engines.Record
        One per pass.
    estimate : estimator.Estimate
        The profile estimated from the first two passes (paper eqs. 26-28).
    true_roughness : ndarray
        R at ``estimate.x``.
    metrics : dict
        err1 [m], err2 [fraction] over the bridge span (paper eqs. 33-34), wall times [s] and the
        lift-off fraction of the passes.
    """

    scenario: object
    engine: str
    records: list
    estimate: object
    true_roughness: np.ndarray
    metrics: dict


def estimate_from_records(scenario, records, **options):
    """The paper's estimate from the first two records of ``scenario``, with the known initial
    state of each pass (the paper's assumption). ``options`` go to ``DoublePassEstimator``."""
    import estimator

    if len(records) < 2:
        raise ValueError("the double-pass estimate needs two passes")
    p1, p2 = scenario.passes[0], scenario.passes[1]
    if abs(p1.speed_m_s - p2.speed_m_s) > 1e-12 * p1.speed_m_s:
        raise ValueError(f"the paper's estimator needs equal speeds; got {p1.speed_m_s} and {p2.speed_m_s} m/s")
    m1 = scenario.vehicle.mass_kg + p1.added_mass_kg
    m2 = scenario.vehicle.mass_kg + p2.added_mass_kg
    est = estimator.DoublePassEstimator(m1, scenario.vehicle.stiffness_N_m,
                                        scenario.vehicle.damping_N_s_m, m2 / m1, **options)
    r1, r2 = records[0], records[1]
    n = min(r1.acc.size, r2.acc.size)
    return est.estimate(
        r1.acc[:n], r2.acc[:n], scenario.sensor.sampling_rate_hz, p1.speed_m_s,
        start_position_m=float(r1.x[0]),
        initial_displacement_m=(r1.truth["vehicle_disp"][0], r2.truth["vehicle_disp"][0]),
        initial_velocity_m_s=(r1.truth["vehicle_vel"][0], r2.truth["vehicle_vel"][0]))


def run(scenario, engine: str = "reference", **estimator_options) -> Run:
    """Simulate every pass of ``scenario`` on ``engine`` and estimate the roughness.

    Parameters
    ----------
    scenario : Scenario
    engine : str or engines.Engine
        An engine name (``engines.names()``) or instance.
    estimator_options
        Passed to ``estimator.DoublePassEstimator`` (e.g. ``integration_order``).
    """
    import engines
    import estimator

    eng = engines.get(engine) if isinstance(engine, str) else engine
    start = time.perf_counter()
    records = [eng.simulate(scenario, i) for i in range(len(scenario.passes))]
    sim_wall = time.perf_counter() - start
    start = time.perf_counter()
    est = estimate_from_records(scenario, records, **estimator_options)
    est_wall = time.perf_counter() - start
    true = scenario.roughness.height(est.x)
    metrics = {"err1": float("nan"), "err2": float("nan")}
    if np.any(true[estimator.on_bridge(est.x, scenario.bridge.span_m)]):
        metrics.update(estimator.profile_errors(est.x, est.roughness, true, scenario.bridge.span_m))
    else:                              # smooth bridge: err2 undefined, err1 still meaningful
        metrics["err1"] = estimator.profile_errors(est.x, est.roughness, true, scenario.bridge.span_m)["err1"]
    metrics.update({
        "simulate_wall_s": sim_wall, "estimate_wall_s": est_wall,
        "lift_off_fraction": float(np.mean([r.meta.get("lift_off_fraction", 0.0) for r in records])),
    })
    return Run(scenario=scenario, engine=eng.name, records=records, estimate=est,
               true_roughness=true, metrics=metrics)
