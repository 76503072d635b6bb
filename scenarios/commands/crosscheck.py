"""``vbi crosscheck``: every available engine on fixed scenarios, compared pairwise.

Per scenario and engine pair: the relative RMS difference of the vehicle acceleration, the
midspan displacement and the contact force (pass 1); each engine's f1 and f2 against eq. 13;
wall time per pass; and a verdict against the tolerances of the engines' issues.
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from pathlib import Path

#: Agreement required with the reference engine (issues 3 and 4), by engine.
TOLERANCES = {
    "exudyn": {"acc": 1e-3, "acc_smooth": 1e-3, "midspan": 1e-3, "freq": 1e-4},
    "mujoco": {"acc": 5e-3, "acc_smooth": 3e-2, "midspan": 1e-2, "freq": 5e-3},
    "reference": {"acc": 0.0, "acc_smooth": 0.0, "midspan": 0.0, "freq": 1e-4},
}


#: The vehicle models checked beside the paper's sprung mass (``scenarios.vehicles.PRESETS``).
VEHICLE_PRESETS = ("golden-car", "vbi2d-quarter-car", "vbi2d-two-axle", "vbi2d-two-axle-template")


def scenarios_to_check(vehicle_classes: str = "C"):
    """The fixed set: smooth bridge, the paper's A, C, E (seed 1), a faster, heavier case, and
    every vehicle model of :data:`VEHICLE_PRESETS` on the paper's bridge with the profiles of
    ``vehicle_classes``."""
    import scenarios
    from scenarios.vehicles import preset
    out = {"smooth": scenarios.Scenario(name="smooth")}
    for cls in "ACE":
        out[f"paper-{cls}"] = scenarios.paper(cls, seed=1)
    heavy = scenarios.Vehicle(mass_kg=5000.0, stiffness_N_m=2.5e5, damping_N_s_m=2.5e4)
    out["fast-heavy-C"] = dataclasses.replace(
        scenarios.paper("C", seed=1), vehicle=heavy, name="fast-heavy-C",
        passes=(scenarios.Pass(20.0, 0.0), scenarios.Pass(20.0, 500.0)))
    for name in VEHICLE_PRESETS:
        for cls in vehicle_classes:
            out[f"{name}-{cls}"] = dataclasses.replace(scenarios.paper(cls, seed=1), vehicle=preset(name),
                                                       name=f"{name}-{cls}")
    for cls in vehicle_classes:                 # the general linear model (VBI-2D's M, C, K form)
        out[f"linear-two-axle-{cls}"] = dataclasses.replace(
            scenarios.paper(cls, seed=1), vehicle=as_linear_vehicle(preset("vbi2d-two-axle")),
            name=f"linear-two-axle-{cls}")
    for name, sc in bridge_and_traffic_cases().items():
        out[name] = sc
    return out


def as_linear_vehicle(vehicle):
    """``vehicle`` written as a ``scenarios.LinearVehicle`` (its system's DOFs, M, C, K, each
    tyre on its DOF, one accelerometer per DOF): the general model, checked on the same
    physics as the preset it comes from."""
    import numpy as np

    from scenarios import LinearVehicle
    s = vehicle.system()
    names = list(s.dof_names)
    A = np.atleast_2d(np.asarray(s.coupling_matrix, dtype=float))
    contacts = []
    for k, row in enumerate(A):
        on = np.flatnonzero(row)
        where = ({"dof": names[int(on[0])]} if on.size == 1 and row[on[0]] == 1.0
                 else {"coupling": row.tolist()})
        contacts.append({"name": f"wheel_{k + 1}", "offset_m": float(s.contact_offsets_m[k]),
                         "stiffness_N_m": float(s.contact_stiffness[k]),
                         "damping_N_s_m": float(s.contact_damping[k]), **where})
    return LinearVehicle(dof_names=names, dof_kinds=list(s.dof_kinds),
                         mass=np.asarray(s.mass).tolist(), stiffness=np.asarray(s.stiffness).tolist(),
                         damping=np.asarray(s.damping).tolist(), contacts=contacts,
                         name=f"linear form of {getattr(vehicle, 'name', vehicle.model)}")


def bridge_and_traffic_cases() -> dict:
    """The paper's vehicle and class C profile on the bridges and in the traffic beyond the
    paper (issue 15): two and three spans, elastic bearings, a damaged stretch, a second
    vehicle, an accelerating pass."""
    import scenarios
    from scenarios import Bridge, Pass, TrafficVehicle
    from scenarios.vehicles import preset
    base = scenarios.paper("C", seed=1)
    cases = {
        "two-spans-C": Bridge(span_m=50.0, n_elements=50, interior_supports_m=(25.0,)),
        "three-spans-C": Bridge(span_m=60.0, n_elements=60, interior_supports_m=(20.0, 40.0)),
        "elastic-bearings-C": Bridge(support_vertical_N_m=(2e9, 2e9)),
        "damage-C": Bridge(damage=((10.0, 12.0, 0.3),)),
    }
    out = {name: dataclasses.replace(base, bridge=b, name=name) for name, b in cases.items()}
    second = TrafficVehicle(preset("golden-car"), start_m=-5.0, speed_m_s=8.0)
    out["second-vehicle-C"] = dataclasses.replace(
        base, name="second-vehicle-C", passes=tuple(dataclasses.replace(p, traffic=(second,)) for p in base.passes))
    out["accelerating-C"] = dataclasses.replace(
        base, name="accelerating-C", passes=tuple(Pass(8.0, p.added_mass_kg, acceleration_m_s2=1.0)
                                                  for p in base.passes))
    return out


def _agreement(rb, ra) -> dict:
    """Relative RMS differences of ``rb`` from ``ra``: every accelerometer channel (the worst is
    ``acc``), the midspan displacement, every contact's force (the worst)."""
    from scenarios.report import rel_rms
    channels = {k: rel_rms(rb.channels[k], ra.channels[k]) for k in ra.channels} or {
        "acc": rel_rms(rb.acc, ra.acc)}
    contacts = {c: rel_rms(rb.truth[f"contact_force/{c}"], ra.truth[f"contact_force/{c}"])
                for c in ra.contact_names}
    spans = [k for k in ra.truth if k.startswith("span_mid_disp/")] or ["midspan_disp"]
    return {"acc": max(channels.values()), "acc_channels": channels,
            "midspan": max(rel_rms(rb.truth[k], ra.truth[k]) for k in spans),
            "contact_force": max(contacts.values()), "contact_force_per_contact": contacts}


def add_arguments(p):
    p.add_argument("--engine", action="append", help="engines to compare (default: all available)")
    p.add_argument("--scenario", action="append", help="limit to these scenario names")
    p.add_argument("--vehicle-classes", default="C", metavar="CLASSES",
                   help="roughness classes of the vehicle-model cases (default C; e.g. ACE)")
    p.add_argument("--convergence", action="store_true",
                   help="also print agreement with the reference and cost for a few timesteps")
    p.add_argument("--json", metavar="PATH", help="also write the tables as JSON here")
    p.add_argument("--rerun", metavar="DIR", help="write one Rerun recording per scenario and engine")


def _tolerance(names, key):
    return max(TOLERANCES.get(n, {}).get(key, 0.0) for n in names)


def run(args) -> int:
    import engines
    import scenarios
    from scenarios.report import Progress, format_table, write_json

    names = list(dict.fromkeys(args.engine)) if args.engine else engines.available()
    engs = {n: engines.get(n) for n in names}
    from scenarios.roughness import ISO_CLASSES
    classes = "".join(dict.fromkeys(args.vehicle_classes.upper()))
    if not classes or any(c not in ISO_CLASSES for c in classes):
        raise ValueError(f"--vehicle-classes must be letters from {''.join(ISO_CLASSES)}; "
                         f"got {args.vehicle_classes!r}")
    cases = scenarios_to_check(classes)
    if args.scenario:
        unknown = set(args.scenario) - set(cases)
        if unknown:
            raise ValueError(f"--scenario must be among {', '.join(cases)}; got {sorted(unknown)}")
        cases = {k: v for k, v in cases.items() if k in args.scenario}
    progress = Progress(len(cases) * len(engs))
    pair_rows, engine_rows = [], []
    for case, sc in cases.items():
        recs = {}
        for name, eng in engs.items():
            try:
                if args.rerun:
                    r = scenarios.run(sc, engine=eng)
                    recs[name] = r.records[0]
                    from viz.rerun import save_run
                    save_run(r, Path(args.rerun) / f"crosscheck-{case}-{name}.rrd")
                else:
                    recs[name] = eng.simulate(sc, 0)
            except engines.UnsupportedFeature as exc:     # said by the engine's capability check
                engine_rows.append({"scenario": case, "engine": name, "verdict": "refused",
                                    "reason": str(exc)})
                progress.step(f"{case} on {name}: refused ({exc})")
                continue
            f = eng.natural_frequencies_hz(sc, 2)
            # eq. 13 for the paper's span; the reference FE model's for the others
            f_exact = [sc.bridge.natural_frequency_hz(1), sc.bridge.natural_frequency_hz(2)]
            e1, e2 = f[0] / f_exact[0] - 1, f[1] / f_exact[1] - 1
            tol = TOLERANCES.get(name, {}).get("freq", 0.0)
            engine_rows.append({"scenario": case, "engine": name, "f1_hz": f[0], "f2_hz": f[1],
                                "f1_rel_err": e1, "f2_rel_err": e2,
                                "wall_s_per_pass": recs[name].meta["wall_time_s"],
                                "verdict": "ok" if max(abs(e1), abs(e2)) <= tol or tol == 0 else "FAIL"})
            progress.step(f"{case} on {name} ({recs[name].meta['wall_time_s']:.2f} s)")
        for a, b in itertools.combinations(names, 2):
            if b == "reference":
                a, b = b, a
            if a not in recs or b not in recs:
                continue
            row = {"scenario": case, "pair": f"{b} vs {a}", **_agreement(recs[b], recs[a])}
            smooth = sc.roughness.kind == "smooth"
            tol_acc = _tolerance((a, b), "acc_smooth" if smooth else "acc")
            tol_mid = _tolerance((a, b), "midspan")
            row["tol_acc"], row["tol_midspan"] = tol_acc, tol_mid
            row["verdict"] = "ok" if row["acc"] <= tol_acc and row["midspan"] <= tol_mid else "FAIL"
            pair_rows.append(row)

    print("Engine agreement, pass 1 (relative RMS difference, second engine as the reference)")
    if pair_rows:
        print(format_table(pair_rows, [
            ("scenario", "scenario", ""), ("pair", "pair", ""), ("acc", "acc", ".2e"),
            ("midspan", "midspan", ".2e"), ("contact_force", "contact F", ".2e"),
            ("tol_acc", "tol acc", ".0e"), ("tol_midspan", "tol mid", ".0e"), ("verdict", "verdict", "")]))
    else:
        print("(only one engine available: nothing to compare)")
    print("\nBridge frequencies against eq. 13 and wall time")
    print(format_table(engine_rows, [
        ("scenario", "scenario", ""), ("engine", "engine", ""), ("f1_hz", "f1 [Hz]", ".5f"),
        ("f1_rel_err", "f1 err", "+.1e"), ("f2_hz", "f2 [Hz]", ".5f"), ("f2_rel_err", "f2 err", "+.1e"),
        ("wall_s_per_pass", "wall/pass [s]", ".3f"), ("verdict", "verdict", "")]))

    convergence = []
    if args.convergence:
        convergence = _convergence(engs, progress_factory=Progress)
        print("\nTimestep convergence on paper-C (agreement with the reference engine, pass 1)")
        print(format_table(convergence, [
            ("engine", "engine", ""), ("step_s", "step [s]", ".2e"), ("acc", "acc", ".2e"),
            ("midspan", "midspan", ".2e"), ("contact_force", "contact F", ".2e"),
            ("wall_s", "wall/pass [s]", ".3f")]))
    if args.json:
        write_json(args.json, {"pairs": pair_rows, "engines": engine_rows, "convergence": convergence,
                               "tolerances": TOLERANCES})
    failed = any(r["verdict"] not in ("ok", "refused") for r in pair_rows + engine_rows)
    print("\nverdict: " + ("some comparisons are outside their tolerance" if failed else "all within tolerance"))
    return 0


def _convergence(engs, progress_factory):
    import engines
    import scenarios
    from scenarios.report import rel_rms
    sc = scenarios.paper("C", seed=1)
    ref = engines.get("reference").simulate(sc, 0)
    rows = []
    for name, eng in engs.items():
        if name == "reference":
            continue
        # an engine without a default step of its own steps once per sensor sample
        base = getattr(eng, "default_step_s", None) or 1.0 / sc.sensor.sampling_rate_hz
        for factor in (4.0, 2.0, 1.0, 0.5):
            step = base * factor
            if step > 1.0 / sc.sensor.sampling_rate_hz:
                continue
            start = time.perf_counter()
            rec = eng.simulate(dataclasses.replace(sc, solver_step_s=step), 0)
            rows.append({"engine": name, "step_s": step, "acc": rel_rms(rec.acc, ref.acc),
                         "midspan": rel_rms(rec.truth["midspan_disp"], ref.truth["midspan_disp"]),
                         "contact_force": rel_rms(rec.truth["contact_force"], ref.truth["contact_force"]),
                         "wall_s": time.perf_counter() - start})
    return rows
