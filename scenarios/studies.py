"""Built-in assumption-violation studies (``vbi study NAME``): each is a sweep plus a summary.

* ``ablation``: from the exact-as-possible model (reference engine; convective term, vehicle-
  bridge interaction and unilateral contact all on; the estimator told the true initial state
  and the record starting on the approach), each of the paper's simplifications is applied
  alone, and each one's change of err1 and err2 is reported for classes A, C and E; the last
  rows replace the paper's vehicle by a quarter car and by a two-axle vehicle with the same body
  and suspension (the estimator still assumes the massless wheel and one axle).
* ``mismatch``: the estimators against what an independent simulator's or a real vehicle's
  passes may differ in (``scenarios.mismatch``): a sub-sample timing offset, k_v and c_v, the
  added mass, the profile's slope representation; not a sweep (run directly, one process).
* ``atlas``: err2 and the lift-off fraction over the mass ratio m_v/(m-bar L) against the speed,
  the added-mass ratio lambda against the roughness class, a quarter car's unsprung-to-sprung
  mass ratio against its tyre-to-suspension stiffness ratio, and one-parameter curves for the
  bridge damping, the sampling rate, a speed mismatch between the passes, the number of
  elements and a two-axle vehicle's axle spacing over the span; every cell with unilateral
  contact, so it shows where "no bouncing" breaks. The vehicle cells keep the paper's
  estimator, which assumes a sprung mass on one massless wheel: they measure that assumption.

Each study's ``build(...)`` returns a :class:`scenarios.sweeps.Sweep`; ``summarize(rows)`` turns
the sweep's rows into tables (plain data); ``print_summary`` and ``figures`` show them.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .sweeps import Sweep, _stats

__all__ = ["STUDIES", "ABLATION_VARIANTS", "ablation_sweep", "ablation_summary", "atlas_sweep",
           "atlas_summary", "ATLAS_PANELS", "CONDITION_PANELS", "conditions_sweep", "conditions_summary"]


def _exact_base() -> dict:
    """The paper's case (Tables 2-3) with every term on and unilateral contact."""
    from .model import Physics, paper
    sc = paper("C", seed=1, physics=Physics(convective_term=True, interaction=True, contact="unilateral"))
    return dataclasses.replace(sc, name="exact").to_dict()


_CONVECTIVE_OFF = {"physics.convective_term": False}
_MOVING_FORCE = {"physics.interaction": False}
_TRANSIENT = {"estimator.initial_state": "zero", "estimator.record_start": "bridge"}
_BILATERAL = {"physics.contact": "bilateral"}

#: (key, description, parameters, reference variant for the deltas)
ABLATION_VARIANTS = (
    ("exact", "exact model: every term on, unilateral contact, known initial state", {}, "exact"),
    ("no_convective", "convective term v du_b/dx dropped (paper eq. 5)", _CONVECTIVE_OFF, "exact"),
    ("moving_force", "interaction replaced by a moving force (paper eq. 14)", _MOVING_FORCE, "exact"),
    ("transient_ignored", "transient ignored: record from bridge entry, estimator assumes rest",
     _TRANSIENT, "exact"),
    ("initial_state_unknown", "estimator assumes rest at the approach start (record from x0)",
     {"estimator.initial_state": "zero"}, "exact"),
    ("bilateral", "bilateral contact forced (no lift-off)", _BILATERAL, "exact"),
    ("paper_physics", "the three physics simplifications together (eq. 28 exact; known state)",
     {**_CONVECTIVE_OFF, **_MOVING_FORCE, **_BILATERAL}, "exact"),
    # with bilateral contact held, so that a class that bounces still shows the other terms
    ("bilateral+no_convective", "bilateral, convective term dropped",
     {**_BILATERAL, **_CONVECTIVE_OFF}, "bilateral"),
    ("bilateral+moving_force", "bilateral, moving force", {**_BILATERAL, **_MOVING_FORCE}, "bilateral"),
    ("bilateral+transient_ignored", "bilateral, transient ignored", {**_BILATERAL, **_TRANSIENT},
     "bilateral"),
    # the vehicle: real vehicles have unsprung masses and two axles; the estimator still
    # assumes the paper's sprung mass on one massless wheel
    ("unsprung_mass", "a quarter car: axle 0.15 m_v on a tyre 10.3 k_v (Golden Car ratios)",
     {"vehicle_model": "quarter_car"}, "exact"),
    ("second_axle", "a two-axle vehicle 3 m long: the body on two half suspensions and axles",
     {"vehicle_model": "two_axle"}, "exact"),
)


def _check_seeds(seeds) -> None:
    """A study's --seeds: an integer >= 1."""
    if not (isinstance(seeds, int) and seeds >= 1):
        raise ValueError(f"--seeds must be an integer >= 1; got {seeds!r}")


def _chosen_panels(panels, table: dict, kind: str) -> list:
    """The panels asked for (default: all of ``table``), each a key of ``table``."""
    panels = list(table) if panels is None else list(panels)
    bad = [p for p in panels if p not in table]
    if bad:
        raise ValueError(f"unknown {kind} panels {bad}; choose from {list(table)}")
    return panels


def ablation_sweep(classes: str = "ACE", seeds: int = 5, seed: int = 0) -> Sweep:
    """Every variant of :data:`ABLATION_VARIANTS` for each class and ``seeds`` profiles.

    Every variant of a (class, replicate) pair sees the same profile: the run seed derives from
    the class and the replicate only, so the differences are paired.
    """
    classes = _classes(classes)
    _check_seeds(seeds)
    runs = [{"variant": key, "roughness_class": cls, "replicate": rep, **params}
            for cls in classes for rep in range(seeds) for key, _, params, _ in ABLATION_VARIANTS]
    return Sweep(name="ablation", base=_exact_base(), runs=tuple(runs), seed=seed,
                 seed_keys=("roughness_class", "replicate"))


def _classes(text: str) -> list:
    from .roughness import ISO_CLASSES
    classes = list(dict.fromkeys(str(text).upper()))
    bad = [c for c in classes if c not in ISO_CLASSES]
    if bad or not classes:
        raise ValueError(f"--classes must be letters from {''.join(ISO_CLASSES)}; got {text!r}")
    return classes


def ablation_summary(rows: list[dict]) -> dict:
    """Per class and variant: mean err1 [m], mean err2 [%], their change against the variant's
    reference (paired over the same profiles) and the lift-off fraction on the bridge."""
    by = {}
    for r in rows:
        by.setdefault((r["roughness_class"], r["variant"]), []).append(r)
    classes = list(dict.fromkeys(r["roughness_class"] for r in rows))
    table = []
    for cls in classes:
        for key, text, _, ref in ABLATION_VARIANTS:
            members = by.get((cls, key), [])
            if not members:
                continue
            ok = {m["replicate"]: m for m in members if m["status"] == "ok"}
            ref_ok = {m["replicate"]: m for m in by.get((cls, ref), []) if m["status"] == "ok"}
            paired = sorted(set(ok) & set(ref_ok))
            d1 = [ok[i]["err1"] - ref_ok[i]["err1"] for i in paired]
            d2 = [ok[i]["err2"] - ref_ok[i]["err2"] for i in paired]
            e1 = _stats([m["err1"] for m in ok.values()])
            e2 = _stats([m["err2"] for m in ok.values()])
            if key == ref:
                dd1 = dd2 = 0.0
            elif paired:
                dd1, dd2 = float(np.mean(d1)), 100 * float(np.mean(d2))
            else:
                dd1 = dd2 = math.nan
            table.append({
                "class": cls, "variant": key, "description": text, "relative_to": ref,
                "runs": len(members), "failed": len(members) - len(ok),
                "err1_mean_m": e1["mean"], "err2_mean_pct": 100 * e2["mean"],
                "err2_min_pct": 100 * e2["min"], "err2_max_pct": 100 * e2["max"],
                "delta_err1_m": dd1, "delta_err2_pp": dd2,
                "lift_off_bridge": _stats([m["lift_off_fraction_bridge"] for m in ok.values()])["mean"],
            })
    return {"table": table}


_ABLATION_COLUMNS = [("class", "class", ""), ("variant", "simplification applied", ""),
                     ("err1_mean_m", "err1 [m]", ".3e"), ("err2_mean_pct", "err2 [%]", ".3f"),
                     ("delta_err1_m", "d err1 [m]", "+.2e"), ("delta_err2_pp", "d err2 [pp]", "+.3f"),
                     ("relative_to", "vs", ""), ("lift_off_bridge", "lift-off", ".3f"),
                     ("runs", "runs", ""), ("failed", "failed", "")]


def print_ablation(summary: dict) -> None:
    from .report import format_table
    print("Ablation: each of the paper's simplifications applied alone (reference engine).")
    print("d = err(simplification) - err(reference variant 'vs'), paired over the same profiles;")
    print("negative: the term the paper neglects costs that much accuracy in the exact model;")
    print("positive: the simplification itself costs accuracy. lift-off: fraction of the time on")
    print("the bridge with the wheel off the deck. err2 mean over seeds. transient_ignored: the")
    print("records start as the wheel enters the bridge and the estimator assumes the vehicle at")
    print("rest there (u = du/dt = 0, R(0) = 0). moving_force: the engine tests lift-off on the")
    print("bridge load, the constant weight there, so no lift-off is ever reported in that model.")
    print(format_table(summary["table"], _ABLATION_COLUMNS))


def ablation_figures(summary: dict, out) -> list:
    from viz.study_figures import ablation_bars
    if not summary["table"]:                   # no finished run yet (--max-runs 0): no figure
        return []
    path = out / "ablation_err2.png"
    ablation_bars(summary["table"], path)
    return [path]


# ---------------------------------------------------------------------- atlas
#: panel -> (kind, x parameter, y parameter or None, x label, y label)
ATLAS_PANELS = {
    "mass_speed": ("heatmap", "speed_m_s", "mass_ratio", "speed v [m/s]", "mass ratio m_v / (m L)"),
    "lambda_class": ("heatmap", "roughness_class", "added_mass_ratio", "ISO 8608 class",
                     "added-mass ratio lambda"),
    "damping": ("curve", "bridge.damping_ratio", None, "bridge damping ratio xi", None),
    "sampling": ("curve", "sensor.sampling_rate_hz", None, "sampling rate fs [Hz]", None),
    "mismatch": ("curve", "speed_mismatch", None, "speed mismatch of pass 2 (v2/v1 - 1)", None),
    "elements": ("curve", "bridge.n_elements", None, "number of beam elements", None),
    "unsprung_tyre": ("heatmap", "tyre_stiffness_ratio", "unsprung_mass_ratio",
                      "tyre / suspension stiffness k_t / k_v", "axle / body mass m_u / m_v"),
    "axle_spacing": ("curve", "axle_spacing_ratio", None, "axle spacing / span (two-axle)", None),
}


def atlas_grid(grid: int = 8) -> dict:
    """The atlas's axis values with ``grid`` points per heatmap axis (at least 2)."""
    if not (isinstance(grid, int) and grid >= 2):
        raise ValueError(f"--grid must be an integer >= 2; got {grid!r}")
    from .roughness import ISO_CLASSES
    return {
        "mass_ratio": [float(f"{v:.3g}") for v in np.geomspace(0.001, 0.3, grid)],
        "speed_m_s": [float(f"{v:.3g}") for v in np.geomspace(2.0, 40.0, grid)],
        "added_mass_ratio": [float(f"{1 + v:.4g}") for v in np.geomspace(0.01, 1.0, grid)],
        "roughness_class": list(ISO_CLASSES),
        "bridge.damping_ratio": [0.0, 0.005, 0.01, 0.02, 0.03, 0.05],
        "sensor.sampling_rate_hz": [100.0, 200.0, 500.0, 1000.0, 2000.0, 5000.0, 10000.0],
        "speed_mismatch": [0.0, 0.0025, 0.005, 0.01, 0.02, 0.03, 0.05],
        "bridge.n_elements": [2, 4, 8, 16, 25, 50, 100],
        "tyre_stiffness_ratio": [float(f"{v:.3g}") for v in np.geomspace(3.0, 100.0, grid)],
        "unsprung_mass_ratio": [float(f"{v:.3g}") for v in np.geomspace(0.02, 0.3, grid)],
        "axle_spacing_ratio": [0.04, 0.08, 0.12, 0.16, 0.2, 0.3, 0.4],
    }


def atlas_sweep(seeds: int = 1, grid: int = 8, seed: int = 0, panels=None) -> Sweep:
    """The atlas as one sweep (one results file): every cell with unilateral contact.

    Cells use class C unless the class is an axis; the run seed derives from the class and the
    replicate only, so every cell of a panel sees the same profile(s) (smooth maps). The
    sampling-rate curve keeps the engine's step at min(1 ms, 1/fs), so it measures the sensor
    rate, not the solver's step. The speed-mismatch curve starts both records at bridge entry
    (with the true initial state there): otherwise the position error of pass 2 would grow
    from the approach start.
    """
    _check_seeds(seeds)
    g = atlas_grid(grid)
    panels = _chosen_panels(panels, ATLAS_PANELS, "atlas")
    runs = []
    for rep in range(seeds):
        for panel in panels:
            kind, xk, yk, _, _ = ATLAS_PANELS[panel]
            cells = ([{xk: x, yk: y} for y in g[yk] for x in g[xk]] if kind == "heatmap"
                     else [{xk: x} for x in g[xk]])
            for cell in cells:
                run = {"panel": panel, "replicate": rep, "roughness_class": "C", **cell}
                if panel == "sampling":
                    run["solver_step_s"] = min(1e-3, 1.0 / cell[xk])
                if panel == "mismatch":
                    run["estimator.record_start"] = "bridge"
                if panel == "unsprung_tyre":
                    run["vehicle_model"] = "quarter_car"
                if panel == "axle_spacing":
                    run["vehicle_model"] = "two_axle"
                runs.append(run)
    return Sweep(name="atlas", base=_exact_base(), runs=tuple(runs), seed=seed,
                 seed_keys=("roughness_class", "replicate"))


def atlas_summary(rows: list[dict]) -> dict:
    """Per panel: the cells' err2 (mean over seeds, %) and lift-off fraction on the bridge."""
    panels = {}
    for panel, (kind, xk, yk, xl, yl) in ATLAS_PANELS.items():
        members = [r for r in rows if r.get("panel") == panel]
        if not members:
            continue
        xs = sorted(dict.fromkeys(r[xk] for r in members))       # numbers, or classes A-H
        ys = sorted(dict.fromkeys(r[yk] for r in members)) if yk else [None]
        cells = []
        for y in ys:
            for x in xs:
                cell = [r for r in members if r[xk] == x and (yk is None or r[yk] == y)]
                ok = [r for r in cell if r["status"] == "ok"]
                e2 = _stats([r["err2"] for r in ok])
                cells.append({"panel": panel, xk: x, **({yk: y} if yk else {}),
                              "err2_mean_pct": 100 * e2["mean"], "err2_max_pct": 100 * e2["max"],
                              "err1_mean_m": _stats([r["err1"] for r in ok])["mean"],
                              "lift_off_bridge": _stats([r["lift_off_fraction_bridge"] for r in ok])["mean"],
                              "runs": len(cell), "failed": len(cell) - len(ok),
                              "errors": sorted({r["error"] for r in cell if r["status"] != "ok"})})
        panels[panel] = {"kind": kind, "x": xk, "y": yk, "x_label": xl, "y_label": yl,
                         "x_values": xs, "y_values": ys if yk else [], "cells": cells}
    return {"panels": panels}


def _fmt_axis(v) -> str:
    return v if isinstance(v, str) else f"{v:.3g}"


def print_atlas(summary: dict) -> None:
    from .report import format_table
    print("Atlas: err2 [%] (mean over seeds) and lift-off fraction on the bridge, unilateral contact.")
    for panel, p in summary["panels"].items():
        print(f"\n[{panel}] {p['x_label']}" + (f" (columns) against {p['y_label']} (rows)" if p["y"] else ""))
        if p["kind"] == "heatmap":
            for metric, head, spec in (("err2_mean_pct", "err2 [%]", ".3g"),
                                       ("lift_off_bridge", "lift-off", ".3f")):
                rows = []
                for y in p["y_values"]:
                    row = {"y": f"{head} @ {_fmt_axis(y)}"}
                    for c in p["cells"]:
                        if c[p["y"]] == y:
                            row[_fmt_axis(c[p["x"]])] = c[metric]
                    rows.append(row)
                cols = [("y", p["y"], "")] + [(_fmt_axis(x), _fmt_axis(x), spec) for x in p["x_values"]]
                print(format_table(rows, cols))
        else:
            print(format_table(p["cells"], [(p["x"], p["x"], ".4g"), ("err2_mean_pct", "err2 [%]", ".4g"),
                                            ("err1_mean_m", "err1 [m]", ".3e"),
                                            ("lift_off_bridge", "lift-off", ".3f"),
                                            ("runs", "runs", ""), ("failed", "failed", "")]))
        failed = [c for c in p["cells"] if c["failed"]]
        for c in failed[:5]:
            print(f"  failed cell {c}: {c['errors'][:1]}")


def atlas_figures(summary: dict, out) -> list:
    from viz.study_figures import atlas_curves, atlas_heatmap
    paths = []
    for panel, p in summary["panels"].items():
        if p["kind"] != "heatmap":
            continue
        shape = (len(p["y_values"]), len(p["x_values"]))
        err2 = np.full(shape, np.nan)
        lift = np.full(shape, np.nan)
        for c in p["cells"]:
            i, j = p["y_values"].index(c[p["y"]]), p["x_values"].index(c[p["x"]])
            err2[i, j], lift[i, j] = c["err2_mean_pct"], c["lift_off_bridge"]
        path = out / f"atlas_{panel}.png"
        atlas_heatmap(p["x_values"], p["y_values"], err2, lift, p["x_label"], p["y_label"],
                      f"atlas: {panel}", path)
        paths.append(path)
    curves = [dict(p, name=panel) for panel, p in summary["panels"].items() if p["kind"] == "curve"]
    if curves:
        path = out / "atlas_curves.png"
        atlas_curves(curves, path)
        paths.append(path)
    return paths


# ---------------------------------------------------------------------- field conditions
#: panel -> (parameter, values, x label): one field condition each (scenarios.conditions)
CONDITION_PANELS = {
    "spans": ("spans", [1, 2, 3], "number of equal spans (continuous beam)"),
    "bearings": ("bearing_stiffness_N_m", [math.inf, 1e11, 1e10, 3e9, 1e9, 3e8],
                 "vertical stiffness of the bearings [N/m]"),
    "damage_depth": ("damage_loss", [0.0, 0.1, 0.2, 0.3, 0.5], "EI lost over 2 m at midspan"),
    "damage_position": ("damage_position_m", [2.0, 6.0, 10.0, 12.5, 16.0, 23.0],
                        "position of a 30 % loss over 2 m [m]"),
    "traffic_mass": ("traffic_mass_ratio", [0.5, 1.0, 2.0, 5.0, 10.0],
                     "second vehicle's mass / the instrumented one's (5 m ahead, same speed)"),
    "traffic_one_pass": ("traffic_mass_ratio", [0.5, 1.0, 2.0, 5.0, 10.0],
                         "second vehicle's mass / the instrumented one's, in pass 2 only"),
    "traffic_position": ("traffic_start_m", [-18.0, -15.0, -10.0, 0.0, 10.0, 30.0],
                         "second vehicle's start [m] (the instrumented one's: -20 m; same mass "
                         "and speed)"),
    "traffic_speed": ("traffic_speed_m_s", [6.0, 8.0, 10.0, 12.0],
                      "second vehicle's speed [m/s] (same mass, 5 m ahead)"),
    "acceleration": ("acceleration_m_s2", [-0.5, -0.2, 0.0, 0.2, 0.5],
                     "acceleration within every pass [m/s^2]"),
    "speed_between": ("speed_mismatch", [0.0, 0.01, 0.03, 0.05],
                      "speed of pass 2 over pass 1, minus 1"),
    "temperature": ("bridge_stiffness_change", [-0.05, -0.02, 0.0, 0.02, 0.05],
                    "EI change of the bridge in pass 2 (temperature)"),
}
#: the estimators the condition studies compare
CONDITION_ESTIMATORS = ("paper", "robust")


def conditions_sweep(seeds: int = 1, grid: int = 8, seed: int = 0, panels=None,
                     noise_percent=(0.0, 1.0)) -> Sweep:
    """The field conditions (:data:`CONDITION_PANELS`), each alone from the paper's case (class
    C), for both estimators (:data:`CONDITION_ESTIMATORS`) at each sensor noise of
    ``noise_percent`` (% of RMS). Every cell of a (replicate, noise) sees the same profile and
    noise draw: the differences are paired. ``grid`` is unused (the values are fixed)."""
    from .model import paper
    _check_seeds(seeds)
    panels = _chosen_panels(panels, CONDITION_PANELS, "condition")
    runs = []
    for rep in range(seeds):
        for panel in panels:
            key, values, _ = CONDITION_PANELS[panel]
            for value in values:
                for noise in noise_percent:
                    for name in CONDITION_ESTIMATORS:
                        run = {"panel": panel, "replicate": rep, "roughness_class": "C", key: value,
                               "sensor.noise_percent_rms": float(noise), "estimator.name": name}
                        if panel in ("traffic_speed", "traffic_position"):
                            run["traffic_mass_ratio"] = 1.0
                        if panel == "traffic_one_pass":
                            run["traffic_in_passes"] = 2
                        runs.append(run)
    return Sweep(name="conditions", base=paper("C", seed=1).to_dict(), runs=tuple(runs), seed=seed,
                 seed_keys=("roughness_class", "replicate", "sensor.noise_percent_rms"))


def conditions_summary(rows: list[dict]) -> dict:
    """Per panel: for each value, estimator and noise, the mean err2 and band err2 [%] and their
    ratio to the panel's reference cell (the paper's condition: 1 span, rigid bearings, no
    damage, no traffic, constant and equal speeds, the same bridge)."""
    reference = {"spans": 1, "bearing_stiffness_N_m": math.inf, "damage_loss": 0.0,
                 "speed_mismatch": 0.0, "acceleration_m_s2": 0.0, "bridge_stiffness_change": 0.0}
    panels = {}
    for panel, (key, values, label) in CONDITION_PANELS.items():
        members = [r for r in rows if r.get("panel") == panel]
        if not members:
            continue
        cells = []
        for name in CONDITION_ESTIMATORS:
            for noise in sorted({float(r["sensor.noise_percent_rms"]) for r in members}):
                group = [r for r in members if r["estimator.name"] == name
                         and float(r["sensor.noise_percent_rms"]) == noise]
                base = [r for r in group if r[key] == reference.get(key)]
                base_e2 = _stats([r["err2_band"] for r in base if r["status"] == "ok"])["mean"]
                for value in values:
                    cell = [r for r in group if r[key] == value]
                    ok = [r for r in cell if r["status"] == "ok"]
                    e2 = _stats([r["err2"] for r in ok])
                    b2 = _stats([r["err2_band"] for r in ok])
                    cells.append({"panel": panel, key: value, "estimator": name, "noise_pct": noise,
                                  "err2_mean_pct": 100 * e2["mean"], "err2_band_mean_pct": 100 * b2["mean"],
                                  "err2_band_max_pct": 100 * b2["max"],
                                  "band_ratio_to_reference": (b2["mean"] / base_e2 if base and base_e2
                                                              else math.nan),
                                  "runs": len(cell), "failed": len(cell) - len(ok),
                                  "errors": sorted({r["error"] for r in cell if r["status"] != "ok"})})
        panels[panel] = {"kind": "curve", "x": key, "y": None, "x_label": label, "y_label": None,
                         "x_values": values, "y_values": [], "cells": cells}
    return {"panels": panels}


def print_conditions(summary: dict) -> None:
    from .report import format_table
    print("Field conditions, each alone from the paper's case (class C): err2 (full band, eq. 34)")
    print("and band err2 (0.5-10 m) per estimator and sensor noise; ratio: band err2 over the")
    print("paper's condition (1 span, rigid pins, no damage, no traffic, equal constant speeds).")
    for panel, p in summary["panels"].items():
        print(f"\n[{panel}] {p['x_label']}")
        print(format_table(p["cells"], [(p["x"], p["x"], ".4g"), ("estimator", "estimator", ""),
                                        ("noise_pct", "noise [%]", ".3g"),
                                        ("err2_mean_pct", "err2 [%]", ".3g"),
                                        ("err2_band_mean_pct", "band err2 [%]", ".3g"),
                                        ("band_ratio_to_reference", "ratio", ".2f"),
                                        ("runs", "runs", ""), ("failed", "failed", "")]))


def conditions_figures(summary: dict, out) -> list:
    from viz.study_figures import condition_curves
    path = out / "conditions.png"
    condition_curves(summary["panels"], path)
    return [path]


@dataclasses.dataclass(frozen=True)
class Study:
    name: str
    description: str
    build: object
    summarize: object
    show: object
    figures: object
    #: a study that is not a sweep: run(seeds, progress) -> its result (plain data)
    direct: object = None


def print_mismatch(result: dict) -> None:
    from .mismatch import study_table
    from .report import format_table
    print(f"Mismatch: err2 of each estimator against each mismatch alone (class "
          f"{result['roughness_class']}, seeds {', '.join(map(str, result['seeds']))}, mean); the "
          f"estimators are told the nominal model (paper estimator: the true initial state).")
    print("robust: estimator.RobustEstimator (vehicle fitted from the passes, timing not stated "
          "unless said); paper: eqs. 26-28, automatic quadrature; paper, trapezoidal: the same "
          "with a trapezoidal rule.")
    table = study_table(result)
    print(format_table(table, [("axis", "mismatch", ""), ("value", "value", ""),
                               ("estimator", "estimator", ""), ("err2_band_pct", "band err2 [%]", ".3f"),
                               ("err2_pct", "full-band err2 [%]", ".3f"), ("seeds", "seeds", "")]))


def mismatch_figures(result: dict, out) -> list:
    from viz.study_figures import mismatch_curves

    from .mismatch import study_table
    path = out / "mismatch_err2.png"
    mismatch_curves(study_table(result), result["axes"], path, result["estimators"])
    return [path]


def _mismatch_run(seeds, progress=None, panels=None):
    from .mismatch import mismatch_study
    return mismatch_study(seeds=tuple(range(1, seeds + 1)), axes=panels, progress=progress)


STUDIES = {
    "ablation": Study("ablation", "each of the paper's simplifications alone, classes A, C, E",
                      ablation_sweep, ablation_summary, print_ablation, ablation_figures),
    "atlas": Study("atlas", "err2 and lift-off over mass ratio x speed, lambda x class, and curves "
                   "for damping, sampling rate, speed mismatch, elements",
                   atlas_sweep, atlas_summary, print_atlas, atlas_figures),
    "conditions": Study("conditions", "every field condition (spans, bearings, damage, traffic, "
                        "speed, temperature) alone, paper and robust estimators, 0 and 1 % noise",
                        conditions_sweep, conditions_summary, print_conditions, conditions_figures),
    "mismatch": Study("mismatch", "err2 of both estimators against a timing offset, k_v and c_v "
                      "errors, an added-mass error and the profile's slope representation",
                      None, None, print_mismatch, mismatch_figures, direct=_mismatch_run),
}


def _one_condition(panel):
    def build(seeds: int = 1, grid: int = 8, seed: int = 0, panels=None):
        return dataclasses.replace(conditions_sweep(seeds, grid, seed, [panel]), name=panel)
    return build


for _panel, (_key, _values, _label) in CONDITION_PANELS.items():
    STUDIES[_panel] = Study(_panel, f"{_label}: paper and robust estimators, 0 and 1 % noise",
                            _one_condition(_panel), conditions_summary, print_conditions,
                            conditions_figures)
