"""``vbi design``: predict the estimate's error for candidate experiments, recommend the cheapest.

    vbi design --sensor mems-adxl355 --lambdas 1.1 1.2 1.5 --passes 2 4 10 --target 2
    vbi design --noise-percent 0 1 5 --passes 2 10 --speed-spread 0 3 --band 0.5 10

For every sensor candidate (a preset, a noise density or a percent-of-RMS noise), added-mass
ratio lambda, number of passes N (N/2 with the vehicle's own mass, N/2 with lambda times it) and
speed spread (the heavier passes driven that many percent faster), the passes are simulated on
the reference engine for a few roughness seeds, read through the sensor with a few independent
noise realizations, and estimated by the robust estimator (``estimator.RobustEstimator``); the
table gives the band-limited err2 (mean and worst over seeds and realizations), with the paper's
estimator beside it on the same data (two passes; with more, the mean of its estimates over the
pairs; it needs equal speeds and lambda > 1).

The cheapest experiment reaching ``--target`` (mean band-limited err2) is the one with the
fewest passes, then the smallest added mass, then the smallest speed spread. The clean
simulations are shared: repeated passes of one vehicle at one speed differ only in their noise.

The table also gives the **coverage** of the robust estimator's 95 % band: the fraction of the
span's samples, over the seeds and realizations, where the band-limited truth lies inside it.
``--coverage N`` adds the band's calibration on N Monte Carlo cases of passes that differ from
the stated model as real or independently simulated ones do (``scenarios.mismatch``: roughness
seeds, noise 0-5 %, an unstated timing offset, k_v and c_v off by up to 10 %, the added mass by
up to 2 %, a linearly interpolated profile with backward-difference rate, a record that starts
with a jump): the pooled coverage, and per noise level.
"""

from __future__ import annotations

import dataclasses
import statistics


def add_arguments(p):
    p.add_argument("--scenario", metavar="FILE", help="base scenario (TOML); default: the paper's case")
    p.add_argument("--class", dest="roughness_class", default="C",
                   help="ISO 8608 roughness class of the paper's case (default C)")
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2],
                   help="roughness seeds (default 1 2; ignored with --scenario)")
    p.add_argument("--reps", type=int, default=2, help="noise realizations per seed (default 2)")
    p.add_argument("--sensor", action="append", default=[], metavar="PRESET",
                   help="sensor preset (repeatable): ideal, iepe, mems-adxl355, smartphone")
    p.add_argument("--noise-density", type=float, nargs="+", default=[], metavar="UG",
                   help="white noise densities [ug/sqrt(Hz)] to try")
    p.add_argument("--noise-percent", type=float, nargs="+", default=[], metavar="P",
                   help="white noise levels [%% of the clean record's RMS] to try")
    p.add_argument("--speed", type=float, help="speed [m/s] of the lighter passes (default: the scenario's)")
    p.add_argument("--speed-spread", type=float, nargs="+", default=[0.0], metavar="PCT",
                   help="speed differences [%%] of the heavier passes to try (default 0)")
    p.add_argument("--lambdas", type=float, nargs="+", default=[1.1], metavar="L",
                   help="added-mass ratios to try (default 1.1; 1 = no added mass)")
    p.add_argument("--passes", type=int, nargs="+", default=[2], metavar="N",
                   help="total numbers of passes to try, even (default 2)")
    p.add_argument("--band", type=float, nargs=2, default=[0.5, 10.0], metavar=("LO", "HI"),
                   help="wavelength band [m] (default 0.5 10)")
    p.add_argument("--target", type=float, default=2.0, metavar="PCT",
                   help="target band-limited err2 [%%] (default 2)")
    p.add_argument("--bridge-model", default="auto", choices=("auto", "full", "off"),
                   help="the robust estimator's bridge term (default auto)")
    p.add_argument("--known-bridge", action="store_true",
                   help="give the robust estimator the bridge's mass, f1 and damping (as from "
                        "drawings and an ambient vibration test) instead of identifying them")
    p.add_argument("--no-paper", action="store_true", help="skip the paper's estimator column")
    p.add_argument("--coverage", type=int, default=0, metavar="N",
                   help="also measure the 95 %% band's coverage on N Monte Carlo cases with model "
                        "mismatches (see the description; about 3 s a case)")
    p.add_argument("--coverage-seed", type=int, default=0, metavar="S",
                   help="seed of the --coverage cases (default 0)")
    p.add_argument("--json", metavar="PATH", help="also write the table as JSON here")


def _sensors(args, sampling_rate_hz):
    from scenarios import sensors

    out = []
    for name in args.sensor:
        out.append((name, sensors.preset(name, sampling_rate_hz)))
    for dens in args.noise_density:
        if not dens >= 0:
            raise ValueError(f"--noise-density must be >= 0; got {dens}")
        out.append((f"{dens:g} ug/rtHz", sensors.Sensor(sampling_rate_hz, noise_density_ug_rthz=dens)))
    for pct in args.noise_percent:
        if not pct >= 0:
            raise ValueError(f"--noise-percent must be >= 0; got {pct}")
        out.append((f"{pct:g} % RMS", sensors.Sensor(sampling_rate_hz, noise_percent_rms=pct)))
    if not out:
        out.append(("mems-adxl355", sensors.preset("mems-adxl355", sampling_rate_hz)))
    return out


def _check(args):
    """The options, checked before any estimate (scenarios.validate: finite, in range)."""
    from scenarios.validate import LIMITS, integer, number, quantity

    integer(args.reps, "--reps", 1, 1000)
    for s in args.seeds:
        quantity(s, "--seeds", "seed")
    for n in args.passes:
        if integer(n, "--passes", 2, 1000) % 2:
            raise ValueError(f"--passes must be even numbers >= 2 (half at each mass); got {n}")
    for lam in args.lambdas:
        number(lam, "--lambdas", lo=1.0, hi=100.0)
    for s in args.speed_spread:
        number(s, "--speed-spread", lo=-50.0, hi=100.0, lo_open=True, hi_open=True, unit="%")
    for v in args.noise_density:
        number(v, "--noise-density", LIMITS["noise_density_ug_rthz"])
    for v in args.noise_percent:
        number(v, "--noise-percent", LIMITS["noise_percent_rms"])
    if args.speed is not None:
        quantity(args.speed, "--speed", "speed_m_s")
    number(args.target, "--target", lo=0.0, hi=100.0, lo_open=True, unit="%")
    for v in args.band:
        number(v, "--band", lo=0.0, hi=1e4, lo_open=True, unit="m")


def evaluate(base_scenarios, sensors, lambdas, passes, spreads, band_m, reps=2, speed=None,
             bridge_model="auto", paper=True, engine="reference", progress=None, known_bridge=False):
    """The table rows of ``vbi design`` (see the module docstring); a library function.

    ``base_scenarios``: scenarios whose bridge, vehicle, roughness and first pass's speed are
    used; ``sensors``: (label, Sensor) pairs; ``known_bridge``: give the robust estimator the
    scenario's bridge mass, analytic f1 and damping ratio. Returns one dict per candidate.
    """
    import numpy as np

    import engines
    import estimator
    from scenarios.model import Pass
    from scenarios.runs import evaluate as evaluate_run
    from scenarios.sensors import apply_to_record, noise_std

    eng = engines.get(engine)
    cache = {}
    on_count = [0, 0]                                  # samples inside the band, samples

    def clean(si, sc, mass_add, v):
        key = (si, round(mass_add, 9), round(v, 9))
        if key not in cache:
            s1 = dataclasses.replace(sc, passes=(Pass(v, mass_add),))
            cache[key] = eng.simulate(s1, 0)
        return cache[key]

    rows = []
    for label, sensor in sensors:
        for lam in lambdas:
            for spread in spreads:
                for n in passes:
                    e_rob, e_pap, rms_list, by_seed = [], [], [], []
                    inside = [0, 0]
                    for si, sc in enumerate(base_scenarios):
                        sc = dataclasses.replace(sc, sensor=dataclasses.replace(
                            sensor, sampling_rate_hz=sc.sensor.sampling_rate_hz))
                        v1 = speed or sc.passes[0].speed_m_s
                        v2 = v1 * (1 + spread / 100.0)
                        m_v = sc.vehicle.mass_kg
                        add = (lam - 1.0) * m_v
                        ra, rb = clean(si, sc, 0.0, v1), clean(si, sc, add, v2)
                        rms_list.append(float(np.sqrt(np.mean(ra.acc ** 2))))
                        group = [ra] * (n // 2) + [rb] * (n // 2)
                        masses = [m_v] * (n // 2) + [m_v + add] * (n // 2)
                        speeds = [v1] * (n // 2) + [v2] * (n // 2)
                        span = sc.bridge.span_m
                        opts = {"bridge_model": bridge_model}
                        if known_bridge:
                            opts.update(bridge_mass_kg=sc.bridge.mass_kg,
                                        bridge_frequency_hz=sc.bridge.natural_frequency_hz(),
                                        bridge_damping_ratio=sc.bridge.damping_ratio)
                        first = len(e_rob)
                        # the experiment as a scenario: its passes in the order of the records
                        sc_n = dataclasses.replace(sc, passes=tuple(
                            Pass(v_, m_ - m_v) for v_, m_ in zip(speeds, masses)))
                        for rep in range(reps):
                            sens = dataclasses.replace(sc.sensor, seed=sc.sensor.seed + 1000 * rep + 17 * si)
                            recs = [apply_to_record(r, sens, i) for i, r in enumerate(group)]
                            # the shared pipeline's second half (scenarios.runs.evaluate)
                            est, true, metrics = evaluate_run(sc_n, recs, "robust", band_m, **opts)
                            e_rob.append(metrics["err2_band"])
                            on = estimator.on_bridge(est.x, span)
                            tb = estimator.band_limit(est.x, true, band_m)[on]
                            inside[0] += int(np.sum((tb >= est.lower_band[on]) & (tb <= est.upper_band[on])))
                            inside[1] += int(on.sum())
                            if paper and spread == 0 and lam > 1:
                                e_pap.append(_paper_pairs(sc, recs, n, m_v, lam, v1, span, band_m))
                            if progress:
                                progress()
                        by_seed.append(100 * statistics.fmean(e_rob[first:]))
                    noise = noise_std(sensor, statistics.fmean(rms_list))
                    row = {"sensor": label, "noise_std_m_s2": noise,
                           "noise_pct_rms": 100 * noise / statistics.fmean(rms_list),
                           "lambda": lam, "passes": n, "speed_spread_pct": spread,
                           "robust_err2_band_mean_pct": 100 * statistics.fmean(e_rob),
                           "robust_err2_band_max_pct": 100 * max(e_rob),
                           "paper_err2_band_mean_pct": 100 * statistics.fmean(e_pap) if e_pap else None,
                           "paper_err2_band_max_pct": 100 * max(e_pap) if e_pap else None,
                           "robust_err2_band_by_scenario_pct": by_seed,
                           "robust_coverage_pct": 100.0 * inside[0] / inside[1] if inside[1] else None,
                           "samples": len(e_rob), "band_m": list(band_m),
                           "bridge": "known" if known_bridge else bridge_model}
                    rows.append(row)
    return rows


def _paper_pairs(sc, recs, n, m_v, lam, v, span, band_m):
    """The paper's estimator (known initial state) on each (light, heavy) pair, averaged."""
    import numpy as np

    import estimator
    from scenarios.runs import band_metrics

    est = estimator.DoublePassEstimator(m_v, sc.vehicle.stiffness_N_m, sc.vehicle.damping_N_s_m, lam)
    profiles = []
    for i in range(n // 2):
        r1, r2 = recs[i], recs[n // 2 + i]
        m = min(r1.acc.size, r2.acc.size)
        e = est.estimate(r1.acc[:m], r2.acc[:m], sc.sensor.sampling_rate_hz, v,
                         start_position_m=float(r1.x[0]),
                         initial_displacement_m=(r1.truth["vehicle_disp"][0], r2.truth["vehicle_disp"][0]),
                         initial_velocity_m_s=(r1.truth["vehicle_vel"][0], r2.truth["vehicle_vel"][0]),
                         span_m=span)
        profiles.append(e.roughness)
        x = e.x
    rough = np.mean(profiles, axis=0)
    return band_metrics(x, rough, sc.roughness.height(x), span, band_m)["err2_band"]


def recommend(rows, target_pct):
    """Per sensor, the cheapest row whose mean band err2 reaches ``target_pct`` (or None)."""
    out = {}
    for row in rows:
        out.setdefault(row["sensor"], None)
    for label in out:
        cands = [r for r in rows if r["sensor"] == label and r["robust_err2_band_mean_pct"] <= target_pct]
        cands.sort(key=lambda r: (r["passes"], r["lambda"], abs(r["speed_spread_pct"])))
        out[label] = cands[0] if cands else None
    return out


def run(args) -> int:
    import scenarios
    from scenarios.report import Progress, format_table, write_json

    _check(args)
    band = tuple(args.band)
    import estimator
    estimator.check_band(band)
    if args.scenario:
        bases = [scenarios.load(args.scenario)]
    else:
        bases = [scenarios.paper(args.roughness_class, seed=s) for s in args.seeds]
    sens = _sensors(args, bases[0].sensor.sampling_rate_hz)
    total = (len(sens) * len(args.lambdas) * len(args.speed_spread) * len(args.passes)
             * len(bases) * args.reps)
    prog = Progress(total)
    rows = evaluate(bases, sens, args.lambdas, args.passes, args.speed_spread, band, args.reps,
                    args.speed, args.bridge_model, not args.no_paper,
                    progress=lambda: prog.step("estimate"), known_bridge=args.known_bridge)
    rec = recommend(rows, args.target)
    for r in rows:
        r["meets_target"] = "yes" if r["robust_err2_band_mean_pct"] <= args.target else "no"
    where = args.scenario or f"paper's case, class {args.roughness_class}, seeds {' '.join(map(str, args.seeds))}"
    bridge = "known bridge" if args.known_bridge else f"bridge term {args.bridge_model}"
    print(f"Predicted band-limited err2 ({band[0]:g}-{band[1]:g} m) on {where}, "
          f"{args.reps} noise realization(s) per seed, {bridge}; target {args.target:g} %")
    cols = [("sensor", "sensor", ""), ("noise_pct_rms", "noise [% RMS]", ".3g"),
            ("lambda", "lambda", ".3g"), ("passes", "passes", "d"),
            ("speed_spread_pct", "speed +[%]", ".3g"),
            ("robust_err2_band_mean_pct", "robust err2 mean [%]", ".3f"),
            ("robust_err2_band_max_pct", "max [%]", ".3f"),
            ("robust_coverage_pct", "95 % band covers [%]", ".1f")]
    if not args.no_paper:
        cols += [("paper_err2_band_mean_pct", "paper err2 mean [%]", ".3f"),
                 ("paper_err2_band_max_pct", "max [%]", ".3f")]
    cols.append(("meets_target", "meets", ""))
    print(format_table(rows, cols))
    print()
    for label, r in rec.items():
        if r is None:
            print(f"{label}: no candidate reaches {args.target:g} % (add passes, a larger lambda or a "
                  f"speed spread between the passes)")
        else:
            print(f"{label}: cheapest = {r['passes']} passes, lambda {r['lambda']:g}, speed spread "
                  f"{r['speed_spread_pct']:g} % -> {r['robust_err2_band_mean_pct']:.3f} % "
                  f"(worst {r['robust_err2_band_max_pct']:.3f} %)")
    calibration = None
    if args.coverage:
        calibration = coverage_calibration(args.coverage, args.coverage_seed, band)
        print()
        print(f"Coverage of the robust estimator's 95 % band on {args.coverage} Monte Carlo cases "
              f"with model mismatches (scenarios.mismatch, seed {args.coverage_seed}): "
              f"{100 * calibration['coverage']:.1f} % of {calibration['samples']} span samples")
        print(format_table(calibration["by_noise"], [("noise", "noise [% RMS]", ""),
                                                      ("cases", "cases", "d"),
                                                      ("coverage_pct", "covers [%]", ".1f"),
                                                      ("err2_band_mean_pct", "band err2 mean [%]", ".3f")]))
    if args.json:
        write_json(args.json, {"rows": rows, "target_pct": args.target, "band_m": list(band),
                               "recommendation": rec, "scenario": where,
                               "coverage_calibration": calibration})
    return 0


def coverage_calibration(n_cases: int, seed: int = 0, band_m=(0.5, 10.0)) -> dict:
    """The band's coverage on ``n_cases`` cases of :func:`scenarios.mismatch.monte_carlo_cases`
    (pooled over every case's span samples), and by noise level."""
    from scenarios import mismatch
    from scenarios.report import Progress

    if not (isinstance(n_cases, int) and n_cases >= 1):
        raise ValueError(f"--coverage must be an integer >= 1; got {n_cases!r}")
    cases = mismatch.monte_carlo_cases(n_cases, seed)
    prog = Progress(n_cases)
    res = mismatch.coverage_study(cases, progress=lambda: prog.step("coverage"), band_m=band_m)
    by = []
    for lo, hi, label in ((0.0, 1e-12, "0"), (1e-12, 1.0, "0-1"), (1.0, 5.0 + 1e-9, "1-5")):
        sel = [(c, r) for c, r in zip(cases, res["cases"])
               if lo <= c["mismatch"].noise_percent_rms < hi or (label == "0" and c["mismatch"].noise_percent_rms == 0)]
        if sel:
            by.append({"noise": label, "cases": len(sel),
                       "coverage_pct": 100 * statistics.fmean(r["coverage"] for _, r in sel),
                       "err2_band_mean_pct": 100 * statistics.fmean(r["err2_band"] for _, r in sel)})
    res["by_noise"] = by
    return res
