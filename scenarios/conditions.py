"""Field conditions the paper assumes away, as sweep parameters: continuous spans, elastic
bearings, damage, a second vehicle on the road, a speed that varies within a pass, a bridge that
changes between passes (issue 15). :func:`apply` turns a run's parameters into the scenario.

Each parameter changes one thing of the base scenario (the paper's, by default), so a sweep along
it measures what that one condition costs an estimate.
"""

from __future__ import annotations

import dataclasses
import math

__all__ = ["PARAMETERS", "apply"]

#: name -> what it does (the sweeps' derived parameters for the field conditions)
PARAMETERS = {
    "spans": "number of equal spans of a continuous beam (the base span each; elements per span kept)",
    "bearing_stiffness_N_m": "vertical stiffness of every support [N/m] (inf = the rigid pin)",
    "damage_loss": "EI lost over one damaged stretch (0 = none), in [0, 1)",
    "damage_position_m": "centre of the damaged stretch [m] (default midspan)",
    "damage_length_m": "length of the damaged stretch [m] (default 2 m)",
    "traffic_mass_ratio": "a second vehicle on the road (the base's sprung mass scaled) of this "
                          "total mass over the instrumented vehicle's, in every pass",
    "traffic_start_m": "the second vehicle's start [m] (default 5 m ahead of the instrumented one)",
    "traffic_speed_m_s": "the second vehicle's speed [m/s] (default the instrumented one's)",
    "traffic_in_passes": "the passes the second vehicle is in: 'all' (default), a pass number or "
                         "a list of them, e.g. 2 (traffic that differs between passes)",
    "acceleration_m_s2": "a constant acceleration of the instrumented vehicle in every pass",
    "bridge_stiffness_change": "the bridge's EI in the passes after the first, relative change "
                               "(e.g. -0.03: 3 % softer, a temperature effect)",
}


def _number(key, value, *, minimum=None, maximum=None, open_min=False, allow_inf=False):
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and (
        math.isfinite(value) or (allow_inf and value == math.inf))
    if ok and minimum is not None:
        ok = value > minimum if open_min else value >= minimum
    if ok and maximum is not None:
        ok = value < maximum
    if not ok:
        rng = (f"{'>' if open_min else '>='} {minimum}" if minimum is not None else "") + (
            f" and < {maximum}" if maximum is not None else "")
        raise ValueError(f"{key} must be a {'number' if allow_inf else 'finite number'} {rng}; got {value!r}")
    return float(value)


def apply(sc, params: dict):
    """``sc`` with the field conditions of ``params`` (:data:`PARAMETERS`) applied."""
    from .model import Bridge, Pass, TrafficVehicle  # noqa: F401  (Pass for the type)

    bridge, passes = sc.bridge, list(sc.passes)
    if "spans" in params:
        n = params["spans"]
        if not (isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= 10):
            raise ValueError(f"spans must be an integer in [1, 10]; got {n!r}")
        span = bridge.span_m
        bridge = dataclasses.replace(bridge, span_m=n * span, n_elements=n * bridge.n_elements,
                                     interior_supports_m=tuple(k * span for k in range(1, n)),
                                     support_vertical_N_m=None, support_rotational_N_m_rad=None)
    if "bearing_stiffness_N_m" in params:
        k = _number("bearing_stiffness_N_m", params["bearing_stiffness_N_m"], minimum=0.0,
                    open_min=True, allow_inf=True)
        bridge = dataclasses.replace(bridge, support_vertical_N_m=(k,) * len(bridge.support_x_m))
    if any(key in params for key in ("damage_loss", "damage_position_m", "damage_length_m")):
        loss = _number("damage_loss", params.get("damage_loss", 0.3), minimum=0.0, maximum=1.0)
        length = _number("damage_length_m", params.get("damage_length_m", 2.0), minimum=0.0, open_min=True)
        centre = _number("damage_position_m", params.get("damage_position_m", 0.5 * bridge.span_m))
        a, b = max(0.0, centre - length / 2), min(bridge.span_m, centre + length / 2)
        if not a < b:
            raise ValueError(f"damage_position_m {centre} m puts the damage off the deck")
        bridge = dataclasses.replace(bridge, damage=((a, b, loss),) if loss > 0 else ())
    if "traffic_mass_ratio" in params:
        ratio = _number("traffic_mass_ratio", params["traffic_mass_ratio"], minimum=0.0, open_min=True)
        other = sc.vehicle.scaled(ratio)
        start = _number("traffic_start_m", params.get("traffic_start_m", -sc.approach_length_m + 5.0))
        carry = params.get("traffic_in_passes", "all")
        if carry == "all":
            carry = list(range(1, len(passes) + 1))
        elif isinstance(carry, int) and not isinstance(carry, bool):
            carry = [carry]
        if not (isinstance(carry, (list, tuple)) and carry and all(
                isinstance(k, int) and not isinstance(k, bool) and 1 <= k <= len(passes) for k in carry)):
            raise ValueError(f"traffic_in_passes must be 'all', a pass number or a list of them in "
                             f"[1, {len(passes)}]; got {carry!r}")
        traffic = []
        for k, p in enumerate(passes, 1):
            speed = _number("traffic_speed_m_s", params.get("traffic_speed_m_s", p.speed_m_s),
                            minimum=0.0, open_min=True)
            traffic.append((TrafficVehicle(other, start_m=start, speed_m_s=speed),) if k in carry else ())
        passes = [dataclasses.replace(p, traffic=t) for p, t in zip(passes, traffic)]
    elif any(k in params for k in ("traffic_start_m", "traffic_speed_m_s", "traffic_in_passes")):
        raise ValueError("traffic_start_m, traffic_speed_m_s and traffic_in_passes need traffic_mass_ratio")
    if "acceleration_m_s2" in params:
        a = _number("acceleration_m_s2", params["acceleration_m_s2"])
        passes = [dataclasses.replace(p, acceleration_m_s2=a) for p in passes]
    if "bridge_stiffness_change" in params:
        d = _number("bridge_stiffness_change", params["bridge_stiffness_change"], minimum=-1.0, open_min=True)
        passes = passes[:1] + [dataclasses.replace(p, bridge_stiffness_factor=1.0 + d) for p in passes[1:]]
    return dataclasses.replace(sc, bridge=bridge, passes=tuple(passes))
