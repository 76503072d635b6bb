"""``vbi benchmark``: every registered roughness estimator on the same simulated cases, scored
alike (issue 17).

A case is an engine, an ISO 8608 class, a sensor noise level, a vehicle (a preset of
``scenarios.vehicles.PRESETS``), a mismatch between the passes and what the estimators are told
(``scenarios.mismatch``) and a replicate. Each case is simulated once (two passes of the paper's
case, the second :data:`ADDED_MASS_RATIO` times heavier) and every estimator runs on the same
records (:func:`execute_case`), with what a user would state: the nominal vehicle, the nominal
masses, the span; nothing from the truth, except the paper's estimator's initial state (its own
assumption, ``scenarios.runs``). Each estimate is scored by the suite's scorer
(``scenarios.runs.evaluate``): band err2 in ``estimator.DEFAULT_BAND_M`` (0.5-10 m) over the
bridge span, and the full-band err2 (paper eq. 34). An estimator that does not apply to a case
(the two-axle residual on a single-axle vehicle, ...) is "n/a" with the reason
(``estimator.registry.NeedsNotMet``), not a failure.

The cases are a :class:`scenarios.sweeps.Sweep` run by this module's task (one row per case, the
estimators' results in columns ``<estimator>/<field>``), so the benchmark resumes, runs on a
process pool or Dask, and one writer holds its folder, as every sweep.
"""

from __future__ import annotations

import math
import os
import socket
import time
import warnings

import numpy as np

from .mismatch import Mismatch

__all__ = ["benchmark_sweep", "execute_case", "summarize", "print_summary", "figures",
           "MISMATCHES", "DEFAULT_MISMATCHES", "DEFAULT_VEHICLES", "DEFAULT_NOISE_PERCENT",
           "OUTPUT_FIELDS", "TASK_PARAMETERS", "ADDED_MASS_RATIO", "DEFAULT_SEEDS"]

#: The benchmark's own run parameters (``scenarios.sweeps.Sweep.task``): the vehicle preset,
#: the mismatch case (:data:`MISMATCHES`) and the estimators, space-separated.
TASK_PARAMETERS = ("vehicle_preset", "mismatch", "estimators")
#: Per estimator and case: its status ("ok", "caveat": success with the method's own caveat,
#: "n/a": the method does not apply, "failed"), band err2 and err1 (0.5-10 m, over the span),
#: full-band err2 (eq. 34), the estimate's wall time [s], and the caveat, reason or error.
OUTPUT_FIELDS = ("status", "err2_band", "err1_band", "err2", "wall_s", "note")
#: The second pass's total mass over the first's (the paper's 1100 kg / 1000 kg for every vehicle).
ADDED_MASS_RATIO = 1.1
DEFAULT_VEHICLES = ("paper", "golden-car", "vbi2d-two-axle")
DEFAULT_NOISE_PERCENT = (0.0, 1.0, 5.0)
#: key -> (description, the passes' difference from what the estimators are told)
MISMATCHES = {
    "none": ("passes as the estimators' model describes them", Mismatch()),
    "damper-delay": ("half-sample damper delay (linear-backward slope), unstated",
                     Mismatch(slope="linear-backward")),
    "acc-delay": ("acceleration half a sample late, unstated", Mismatch(timing_offset_samples=0.5)),
    "kc+10": ("suspension k and c 10 % above the stated", Mismatch(stiffness_error=0.1, damping_error=0.1)),
    "mass+2": ("added mass 2 % above the stated", Mismatch(added_mass_error=0.02)),
    "jump": ("record starts with a jump", Mismatch(jump_start=True)),
    "all": ("all of them together", Mismatch(slope="linear-backward", timing_offset_samples=0.5,
                                             stiffness_error=0.1, damping_error=0.1,
                                             added_mass_error=0.02, jump_start=True)),
}
DEFAULT_MISMATCHES = ("none", "kc+10")
#: Replicates (roughness phases and noise draws) per cell by default
DEFAULT_SEEDS = 2


def _names(estimators) -> list:
    from .runs import estimator_names
    known = estimator_names()
    if estimators is None:
        return known
    names = list(dict.fromkeys(str(e).strip() for e in estimators if str(e).strip()))
    bad = [e for e in names if e not in known]
    if bad or not names:
        raise ValueError(f"--estimators must name estimators from {', '.join(known)}; got "
                         f"{', '.join(bad) or 'none'}")
    return names


def _choice(values, allowed, option) -> list:
    values = list(dict.fromkeys(values))
    bad = [v for v in values if v not in allowed]
    if bad or not values:
        raise ValueError(f"{option} must be from {', '.join(allowed)}; got {', '.join(map(str, bad)) or 'none'}")
    return values


def benchmark_sweep(estimators=None, engines=("reference",), classes: str = "ACE",
                    noise_percent=DEFAULT_NOISE_PERCENT, vehicles=DEFAULT_VEHICLES,
                    mismatches=DEFAULT_MISMATCHES, seeds: int = DEFAULT_SEEDS, seed: int = 0, base=None):
    """The benchmark's cases as a sweep: engines x vehicles x mismatches x classes x noise
    levels [% of RMS] x ``seeds`` replicates, every estimator of ``estimators`` (default: all,
    ``scenarios.runs.estimator_names``) on each, from ``base`` (plain scenario data; default the
    paper's case, Tables 2-3), its vehicle replaced by each preset. Every case of one class and
    replicate sees the same roughness phases and noise draw (paired across vehicles, noise
    levels, mismatches)."""
    import engines as engines_pkg

    from .model import paper
    from .studies import _classes
    from .sweeps import Sweep
    from .validate import integer, number
    from .vehicles import PRESETS

    names = _names(estimators)
    engines = _choice(engines, engines_pkg.names(), "--engines")
    vehicles = _choice(vehicles, list(PRESETS), "--vehicles")
    mismatches = _choice(mismatches, list(MISMATCHES), "--mismatch")
    noise = [number(n, "--noise", lo=0.0, hi=100.0) for n in noise_percent]
    if not noise:
        raise ValueError("--noise needs at least one level")
    seeds = integer(seeds, "--seeds", 1, 10_000)
    runs = [{"engine": e, "vehicle_preset": v, "mismatch": m, "roughness_class": c,
             "sensor.noise_percent_rms": float(nz), "added_mass_ratio": ADDED_MASS_RATIO,
             "replicate": rep, "estimators": " ".join(names)}
            for e in engines for v in vehicles for m in mismatches for c in _classes(classes)
            for nz in noise for rep in range(seeds)]
    base = paper("C", seed=1).to_dict() if base is None else base
    return Sweep(name="benchmark", base=base, runs=tuple(runs), seed=seed,
                 engine=engines[0], seed_keys=("roughness_class", "replicate"),
                 task="scenarios.benchmark:execute_case",
                 outputs=tuple(f"{n}/{f}" for n in names for f in OUTPUT_FIELDS))


def _case(task):
    """(true scenario, stated scenario, mismatch) of one case: the paper's case with the
    vehicle preset, the class, the noise and the added-mass ratio, and the mismatch."""
    from .mismatch import true_scenario
    from .sweeps import build_scenario

    params = dict(task["params"])
    key = params.pop("mismatch")
    if key not in MISMATCHES:
        raise ValueError(f"mismatch must be one of {', '.join(MISMATCHES)}; got {key!r}")
    base = dict(task["base"])
    base["vehicle"] = {"preset": params.pop("vehicle_preset")}
    params.pop("estimators")
    stated = build_scenario(base, params, task["seed"])
    mismatch = MISMATCHES[key][1]
    return true_scenario(stated, mismatch), stated, mismatch


def _score(stated, records, name, band) -> dict:
    """One estimator's columns on one case's records."""
    from estimator.registry import NeedsNotMet

    from .runs import evaluate
    from .sweeps import _error_text

    out = {f"{name}/{f}": math.nan for f in OUTPUT_FIELDS}
    out[f"{name}/note"] = ""
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            est, _, m = evaluate(stated, records, name, band)
        status, note = "ok", ""
        if getattr(est, "status", 0) == 1:
            status, note = "caveat", est.message
        if caught:
            note = "; ".join(filter(None, [note, f"{len(caught)} warning(s): {caught[0].message}"]))
        if not (math.isfinite(m["err2_band"]) and math.isfinite(m["err1"])):
            status, note = "failed", "the estimate is not finite"
        out.update({f"{name}/err2_band": m["err2_band"], f"{name}/err1_band": m["err1_band"],
                    f"{name}/err2": m["err2"], f"{name}/wall_s": m["estimate_wall_s"]})
    except NeedsNotMet as exc:
        status, note = "n/a", str(exc)
    except Exception as exc:                 # a method that fails on this case: a result
        status, note = "failed", _error_text(exc)
    out[f"{name}/status"] = status
    out[f"{name}/note"] = note.replace("\n", " ")[:300]
    return out


def execute_case(task: dict) -> dict:
    """Simulate one case once and run every estimator of ``task["params"]["estimators"]`` on the
    same records; the row of ``scenarios.sweeps.execute_task`` (its metric columns left NaN:
    the estimators' are in ``<name>/<field>``) plus :data:`OUTPUT_FIELDS` per estimator. Never
    raises: a case that cannot be simulated is ``status = "failed"`` with its error."""
    import estimator as est_pkg

    from .mismatch import delay_channels
    from .resources import check_run_memory
    from .sweeps import _blank_row, _engine, _error_text, _read_with_sensor

    start, cpu = time.perf_counter(), time.process_time()
    row = _blank_row(task)
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    names = str(task["params"].get("estimators", "")).split()
    for name in names:
        row.update({f"{name}/{f}": math.nan for f in OUTPUT_FIELDS})
        row.update({f"{name}/status": "not run", f"{name}/note": ""})
    try:
        true_sc, stated, mismatch = _case(task)
        check_run_memory(true_sc, task.get("memory_limit_bytes"), where="the case")
        eng = _engine(task["engine"])
        fs = true_sc.sensor.sampling_rate_hz
        t0 = time.perf_counter()
        records = [delay_channels(eng.simulate(true_sc, i), fs, mismatch.timing_offset_samples / fs)
                   for i in range(len(true_sc.passes))]
        records = _read_with_sensor(true_sc, records)
        row["simulate_wall_s"] = time.perf_counter() - t0
        row["n_samples"] = float(records[0].acc.size)
        row["lift_off_fraction"] = float(np.mean([r.meta.get("lift_off_fraction", 0.0) for r in records]))
        on = [np.asarray(r.truth["lift_off"])[est_pkg.on_bridge(r.x, true_sc.bridge.span_m)]
              for r in records]
        row["lift_off_fraction_bridge"] = float(np.mean([lo.mean() if lo.size else 0.0 for lo in on]))
        band = est_pkg.DEFAULT_BAND_M
        wall = 0.0
        for name in names:
            row.update(_score(stated, records, name, band))
            w = row[f"{name}/wall_s"]
            wall += w if math.isfinite(w) else 0.0
        row["estimate_wall_s"] = wall
        row["status"] = "ok"
    except Exception as exc:                 # recorded, never raised: the benchmark goes on
        row["status"] = "failed"
        row["error"] = _error_text(exc)
    row["wall_s"] = time.perf_counter() - start
    row["cpu_s"] = time.process_time() - cpu
    return row


# ---------------------------------------------------------------------- summary
def _float(value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


CELL_KEYS = ("engine", "vehicle_preset", "mismatch", "roughness_class", "noise_pct")


def summarize(rows: list[dict]) -> dict:
    """Per cell (engine, vehicle, mismatch, class, noise) and estimator: cases, how many were
    ok, caveat, n/a, failed; mean and worst band err2 [%], mean full-band err2 [%], mean wall
    time per estimate [s]; the reasons (n/a) and errors. Also per estimator over every cell
    where it applies, and per (vehicle, mismatch, noise) the estimators ranked by mean band
    err2 (the README's "which estimator when")."""
    estimators = []
    for r in rows:
        for name in str(r.get("estimators", "")).split():
            if name not in estimators:
                estimators.append(name)
    groups: dict = {}
    for r in rows:
        key = (r["engine"], r["vehicle_preset"], r["mismatch"], r["roughness_class"],
               _float(r["sensor.noise_percent_rms"]))
        groups.setdefault(key, []).append(r)
    cells = []
    for key, members in groups.items():
        done = [m for m in members if m["status"] == "ok"]
        for name in estimators:
            st = [m.get(f"{name}/status", "") for m in done]
            scored = [m for m in done if m.get(f"{name}/status") in ("ok", "caveat")]
            e2b = [_float(m[f"{name}/err2_band"]) for m in scored]
            e2 = [_float(m[f"{name}/err2"]) for m in scored]
            wall = [_float(m[f"{name}/wall_s"]) for m in scored]
            cell = dict(zip(CELL_KEYS, key))
            cell.update({
                "estimator": name, "cases": len(members), "cases_failed": len(members) - len(done),
                "ok": st.count("ok"), "caveat": st.count("caveat"), "n/a": st.count("n/a"),
                "failed": st.count("failed"),
                "err2_band_mean_pct": 100 * float(np.mean(e2b)) if e2b else math.nan,
                "err2_band_worst_pct": 100 * float(np.max(e2b)) if e2b else math.nan,
                "err2_mean_pct": 100 * float(np.nanmean(e2)) if np.isfinite(e2).any() else math.nan,
                "wall_s_mean": float(np.mean(wall)) if wall else math.nan,
                "notes": sorted({m.get(f"{name}/note", "") for m in done
                                 if m.get(f"{name}/status") in ("n/a", "failed", "caveat")} - {""}),
            })
            cells.append(cell)
    by_estimator = []
    for name in estimators:
        mine = [c for c in cells if c["estimator"] == name]
        scored = [c for c in mine if math.isfinite(c["err2_band_mean_pct"])]
        walls = [c["wall_s_mean"] for c in scored]
        by_estimator.append({
            "estimator": name, "cells": len(mine), "cells_scored": len(scored),
            "n/a": sum(c["n/a"] for c in mine), "failed": sum(c["failed"] for c in mine),
            "caveat": sum(c["caveat"] for c in mine),
            "err2_band_mean_pct": float(np.mean([c["err2_band_mean_pct"] for c in scored])) if scored else math.nan,
            "err2_band_worst_pct": float(np.max([c["err2_band_worst_pct"] for c in scored])) if scored else math.nan,
            "wall_s_mean": float(np.mean(walls)) if walls else math.nan})
    ranking = []
    situations: dict = {}
    for c in cells:
        situations.setdefault((c["engine"], c["vehicle_preset"], c["mismatch"], c["noise_pct"]), []).append(c)
    for (eng, veh, mm, nz), members in situations.items():
        means = {}
        for name in estimators:
            v = [c["err2_band_mean_pct"] for c in members if c["estimator"] == name]
            if v and all(math.isfinite(x) for x in v):
                means[name] = float(np.mean(v))
        order = sorted(means, key=means.get)
        ranking.append({"engine": eng, "vehicle_preset": veh, "mismatch": mm, "noise_pct": nz,
                        "best": order[0] if order else "", "order": order,
                        "err2_band_mean_pct": means})
    return {"estimators": estimators, "cells": cells, "by_estimator": by_estimator,
            "ranking": ranking,
            "mismatches": {k: MISMATCHES[k][0] for k in dict.fromkeys(r["mismatch"] for r in rows)
                           if k in MISMATCHES}}


def _pair(cell) -> str:
    if cell["n/a"] and not (cell["ok"] or cell["caveat"]):
        return "n/a"
    if not math.isfinite(cell["err2_band_mean_pct"]):
        return "failed" if cell["failed"] else "-"
    text = f"{cell['err2_band_mean_pct']:.3g} / {cell['err2_band_worst_pct']:.3g}"
    flags = ("*" if cell["caveat"] else "") + ("!" if cell["failed"] else "")
    return text + flags


def print_summary(summary: dict) -> None:
    """The table: one block per (engine, vehicle, mismatch), rows class x noise, columns the
    estimators' mean / worst band err2 [%]; then the runtime per estimate."""
    from .report import format_table

    names = summary["estimators"]
    print("Benchmark: band err2 [%] (0.5-10 m, over the span), mean / worst over the cases of "
          "each cell; * a caveat, ! a failure in the cell; n/a: the method does not apply.")
    for key, text in summary["mismatches"].items():
        print(f"  mismatch {key}: {text}")
    blocks: dict = {}
    for c in summary["cells"]:
        blocks.setdefault((c["engine"], c["vehicle_preset"], c["mismatch"]), {}).setdefault(
            (c["roughness_class"], c["noise_pct"]), {})[c["estimator"]] = c
    for (eng, veh, mm), rows in blocks.items():
        print(f"\n[{eng}, vehicle {veh}, mismatch {mm}]")
        table = [{"class": cls, "noise": nz, **{n: _pair(cs[n]) for n in names if n in cs}}
                 for (cls, nz), cs in sorted(rows.items())]
        print(format_table(table, [("class", "class", ""), ("noise", "noise [%]", ".3g")]
                           + [(n, n, "") for n in names]))
    print("\nPer estimator over the cells where it applies:")
    print(format_table(summary["by_estimator"], [
        ("estimator", "estimator", ""), ("cells_scored", "cells", ""), ("n/a", "n/a cases", ""),
        ("caveat", "caveats", ""), ("failed", "failed", ""),
        ("err2_band_mean_pct", "mean band err2 [%]", ".3g"),
        ("err2_band_worst_pct", "worst [%]", ".3g"), ("wall_s_mean", "s per estimate", ".3f")]))
    notes = {}
    for c in summary["cells"]:
        for n in c["notes"]:
            notes.setdefault((c["estimator"], n), 0)
            notes[(c["estimator"], n)] += 1
    if notes:
        print("\nCaveats, reasons and errors (cells):")
        for (name, text), count in sorted(notes.items())[:20]:
            print(f"  {name}: {text[:150]} ({count})")


def figures(summary: dict, out) -> list:
    from pathlib import Path

    from viz.study_figures import benchmark_curves
    path = Path(out) / "benchmark_err2.png"
    return [path] if benchmark_curves(summary["cells"], summary["estimators"], path) else []
