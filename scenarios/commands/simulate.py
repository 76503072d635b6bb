"""``vbi simulate SCENARIO.toml --out DIR``: a scenario's passes written as field-data files.

Writes, all or nothing, what ``vbi estimate --job DIR/job.toml`` reads
(:mod:`scenarios.fielddata`):

* ``pass_1.csv``, ``pass_2.csv``, ... (or ``.mat`` with ``--format mat``): ``t [s]``,
  ``x [m]`` (the wheel's position from the bridge's left support) and ``acc [m/s^2]`` (the
  sensor's reading: the scenario's ``[sensor]`` error model applied, gravity removed), floats
  written exactly;
* ``vehicle.toml``: m_v, k_v, c_v, the span, and ``start_m = 0`` (the x column already counts
  from the left support);
* ``job.toml``: the vehicle file and each pass's file and total mass, lightest first;
* ``truth.csv``: the scenario's true roughness at pass 1's sample positions, to compare with.
"""

from __future__ import annotations

from pathlib import Path


def add_arguments(p):
    p.add_argument("scenario", metavar="SCENARIO.toml", help="a scenario file (scenarios.save)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--engine", default="reference", help="engine to simulate with (default reference)")
    p.add_argument("--format", choices=("csv", "mat"), default="csv", help="pass file format (default csv)")
    p.add_argument("--json", metavar="PATH", help="also write the table of passes as JSON here")
    p.add_argument("--memory-limit", type=float, metavar="GB",
                   help="refuse a scenario whose estimated memory exceeds this (default 4 GiB, "
                        "or VBI_MEMORY_LIMIT_GB)")


def check_scenario(scenario, where: str, memory_limit_gb=None) -> None:
    """What ``vbi simulate`` refuses before simulating: a run above the memory limit
    (:func:`scenarios.resources.check_run_memory`), and a pass too short for ``vbi estimate``
    to read (fewer than ``fielddata.MIN_SAMPLES`` samples)."""
    from scenarios import fielddata
    from scenarios.resources import check_run_memory, memory_limit_bytes

    check_run_memory(scenario, memory_limit_bytes(memory_limit_gb), where=where)
    for k, p in enumerate(scenario.passes):
        samples = int(scenario.pass_duration_s(k) * scenario.sensor.sampling_rate_hz) + 1
        if samples < fielddata.MIN_SAMPLES:
            raise ValueError(f"{where}: pass {k + 1} would have {samples} samples ("
                             f"{scenario.pass_duration_s(k):.3g} s at "
                             f"{scenario.sensor.sampling_rate_hz:g} Hz, speed {p.speed_m_s:g} m/s); "
                             f"a pass file needs at least {fielddata.MIN_SAMPLES}")


def _check_finite(name: str, columns: dict) -> None:
    """No pass file is written with a non-finite sample (``vbi estimate`` would refuse it)."""
    import numpy as np

    for col, values in columns.items():
        bad = ~np.isfinite(np.asarray(values, dtype=float))
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f"{name}: {col} sample {i} is {float(np.asarray(values)[i])} "
                             f"({int(bad.sum())} non-finite samples); nothing was written")


def files_for(scenario, records, fmt: str = "csv") -> dict:
    """The files ``vbi simulate`` writes for ``records`` (one per pass): name -> content."""
    import numpy as np

    from scenarios import fielddata

    if fmt not in ("csv", "mat"):
        raise ValueError(f"format must be csv or mat; got {fmt!r}")
    from scenarios.vehicles import SprungMass

    veh = scenario.vehicle
    system = veh.system()
    multi = not isinstance(veh, SprungMass)
    total = float(system.total_mass_kg)
    files, job_passes = {}, []
    for k, rec in enumerate(records):
        mass = total + scenario.passes[k].added_mass_kg
        name = f"pass_{k + 1}.{fmt}"
        # a vehicle with several accelerometers: each its own column (the body's is acc)
        others = ({c: rec.channels[c] for c in system.sensors if c != system.primary_sensor}
                  if multi else {})
        units = {c: ("rad/s^2" if all(system.dof_kinds[i] == "rotation"
                                      for i in np.flatnonzero(system.sensors[c])) else "m/s^2")
                 for c in others}
        _check_finite(name, {"t": rec.t, "x": rec.x, "acc": rec.acc, **others})
        about = (f"scenario {scenario.name!r} (digest {scenario.digest()}), pass {k + 1} of "
                 f"{len(records)}, engine {rec.meta.get('engine')}, vehicle mass {mass:g} kg, "
                 f"speed {scenario.passes[k].speed_m_s:g} m/s")
        read = ("acc is the sensor's reading, gravity removed" + (
            f" (the {system.primary_sensor} channel); the other columns are the vehicle's other "
            f"accelerometers" if others else ""))
        if fmt == "csv":
            files[name] = fielddata.pass_csv_text(rec.t, rec.acc, x=rec.x, channels=others,
                                                  units=units, comments=[
                about, f"x from the bridge's left support; {read}"])
        else:
            files[name] = fielddata.pass_mat_bytes(rec.t, rec.acc, x=rec.x, description=about,
                                                   channels=others)
        job_passes.append({"file": name, "mass_kg": float(mass)})
    if multi:
        files["vehicle.toml"] = fielddata.vehicle_toml_text(
            None, None, None, scenario.bridge.span_m, 0.0, model=veh,
            comment=f"from scenario {scenario.name!r} ({veh.model}); start_m = 0: the passes' x "
                    f"column counts from the left support; pass masses are the vehicle's total")
    else:
        files["vehicle.toml"] = fielddata.vehicle_toml_text(
            veh.mass_kg, veh.stiffness_N_m, veh.damping_N_s_m, scenario.bridge.span_m, 0.0,
            comment=f"from scenario {scenario.name!r}; start_m = 0: the passes' x column counts "
                    f"from the left support")
    # the job lists the passes from the lightest to the heaviest vehicle (as vbi estimate wants
    # them; a stable sort keeps the scenario's order among equal masses)
    job_passes.sort(key=lambda e: e["mass_kg"])
    files["job.toml"] = fielddata.job_toml_text(
        "vehicle.toml", job_passes, comment=f"vbi estimate --job job.toml (scenario {scenario.name!r})")
    x = records[0].x
    files["truth.csv"] = "x [m],roughness [m]\n" + "".join(
        f"{a!r},{b!r}\n" for a, b in zip(x.tolist(), scenario.roughness.height(x).tolist()))
    return files


def run(args) -> int:
    import engines
    import scenarios
    from scenarios import fielddata
    from scenarios.report import format_table, plain
    from scenarios.sensors import apply_to_record

    sc = scenarios.load(args.scenario)
    eng = engines.get(args.engine)
    check_scenario(sc, args.scenario, args.memory_limit)
    # the sensor's reading: the scenario's error model (noise, bias, drift, quantization) applied
    # to the clean acceleration, as scenarios.run does (an ideal sensor reads it unchanged)
    records = [apply_to_record(eng.simulate(sc, i), sc.sensor, i) for i in range(len(sc.passes))]
    out = Path(args.out)
    files = {out / name: content for name, content in files_for(sc, records, args.format).items()}
    rows = [{"file": str(out / f"pass_{k + 1}.{args.format}"),
             "mass_kg": sc.vehicle.system().total_mass_kg + p.added_mass_kg, "speed_m_s": p.speed_m_s,
             "samples": int(r.t.size), "x_start_m": float(r.x[0]), "x_end_m": float(r.x[-1]),
             "wall_s": r.meta["wall_time_s"]} for k, (p, r) in enumerate(zip(sc.passes, records))]
    if args.json:
        import json
        files[Path(args.json)] = json.dumps(plain({"scenario": sc.name, "engine": eng.name,
                                                    "passes": rows,
                                                    "job": str(out / "job.toml")}), indent=2) + "\n"
    fielddata.write_files(files)
    print(f"Scenario {sc.name!r} on {eng.name}: passes written to {out}")
    print(format_table(rows, [("file", "file", ""), ("mass_kg", "mass [kg]", "g"),
                              ("speed_m_s", "speed [m/s]", "g"), ("samples", "samples", "d"),
                              ("x_start_m", "x from [m]", ".3f"), ("x_end_m", "to [m]", ".3f"),
                              ("wall_s", "wall [s]", ".2f")]))
    print(f"next: vbi estimate --job {out / 'job.toml'} --out {out / 'estimate'}")
    return 0
