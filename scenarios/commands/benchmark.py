"""``vbi benchmark``: every registered estimator on the same simulated cases (engines x classes x
sensor noise x vehicles x mismatches x seeds), each case simulated once, each estimate scored by
the suite's scorer in one band (``scenarios.benchmark``).

It is a sweep (see ``vbi sweep``): one row per case in ``OUT/runs.csv`` as cases finish, a rerun
resumes, ``--workers``/``--dask-local``/``--scheduler`` choose where it runs. The table goes to
stdout, ``OUT/summary.json`` (and ``--json``), ``OUT/benchmark.csv`` (one row per cell and
estimator) and the figure to ``OUT/benchmark_err2.png``.
"""

from __future__ import annotations

from pathlib import Path

from .sweep import (add_executor_arguments, executor_from_args, exit_status, print_run_report,
                    run_report, sweep_options)


def _list(text):
    return [t.strip() for t in str(text).split(",") if t.strip()]


def add_arguments(p):
    from scenarios.benchmark import (DEFAULT_MISMATCHES, DEFAULT_NOISE_PERCENT, DEFAULT_SEEDS,
                                     DEFAULT_VEHICLES, MISMATCHES)
    p.add_argument("--list", action="store_true",
                   help="list the registered estimators (with what each needs) and the mismatch cases, and exit")
    p.add_argument("--estimators", help="comma-separated estimators (default: every registered one)")
    p.add_argument("--engines", default="reference",
                   help="comma-separated engines (default reference; e.g. reference,exudyn,mujoco)")
    p.add_argument("--classes", default="ACE", help="ISO 8608 classes (default ACE)")
    p.add_argument("--noise", default=",".join(f"{n:g}" for n in DEFAULT_NOISE_PERCENT),
                   help="comma-separated sensor noise levels [%% of RMS] (default 0,1,5)")
    p.add_argument("--vehicles", default=",".join(DEFAULT_VEHICLES),
                   help=f"comma-separated vehicle presets (default {','.join(DEFAULT_VEHICLES)}; any "
                        f"of scenarios.vehicles.PRESETS)")
    p.add_argument("--mismatch", default=",".join(DEFAULT_MISMATCHES),
                   help=f"comma-separated mismatch cases (default {','.join(DEFAULT_MISMATCHES)}; "
                        f"from {', '.join(MISMATCHES)})")
    p.add_argument("--seeds", type=int, default=DEFAULT_SEEDS,
                   help=f"roughness profiles (and noise draws) per cell (default {DEFAULT_SEEDS})")
    p.add_argument("--seed", type=int, default=0, help="the sweep seed (default 0)")
    p.add_argument("--out", help="output folder (default results/benchmark)")
    p.add_argument("--json", metavar="PATH", help="also write the summary as JSON here")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figure")
    add_executor_arguments(p)


def _print_list() -> int:
    from estimator import registry

    from scenarios.benchmark import MISMATCHES
    print("Estimators (estimator.registry; 'paper' and 'robust' run from the scenario's inputs):")
    for row in registry.describe():
        needs = row["needs"]
        print(f"  {row['name']:<14} passes {needs['passes']}, channels {needs['channels']}, "
              f"vehicle {needs['vehicle']}, bridge {needs['bridge']}, min contacts "
              f"{needs['min_contacts']}{', constant speed' if needs['constant_speed'] else ''}")
        print(f"  {'':<14} {row['reference']}")
    print("Mismatch cases:")
    for key, (text, _) in MISMATCHES.items():
        print(f"  {key:<14} {text}")
    return 0


def run(args) -> int:
    from scenarios import benchmark
    from scenarios.folderlock import folder_lock

    if args.list:
        return _print_list()
    sweep = benchmark.benchmark_sweep(
        estimators=_list(args.estimators) if args.estimators else None,
        engines=_list(args.engines), classes=args.classes,
        noise_percent=[_number(t) for t in _list(args.noise)], vehicles=_list(args.vehicles),
        mismatches=_list(args.mismatch), seeds=args.seeds, seed=args.seed)
    out = Path(args.out or "results/benchmark")
    options, executor = sweep_options(args), executor_from_args(args)   # checked before the lock
    with folder_lock(out, "vbi benchmark"):      # the summary files too (run_sweep shares it)
        return _run(sweep, out, args, options, executor)


def _number(text):
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"--noise must be comma-separated numbers (% of RMS); got {text!r}") from None


def _run(sweep, out, args, options, executor) -> int:
    from scenarios import benchmark, sweeps
    from scenarios.report import write_csv, write_json

    result = sweeps.run_sweep(sweep, out, executor, **options)
    summary = benchmark.summarize(result.rows)
    benchmark.print_summary(summary)
    print_run_report(result)
    payload = {"benchmark": sweep.name, "seed": sweep.seed, "cases": len(sweep), **summary,
               "run": run_report(result)}
    write_json(out / "summary.json", payload)
    write_csv(out / "benchmark.csv", [{k: ("; ".join(v) if isinstance(v, list) else v)
                                       for k, v in c.items()} for c in summary["cells"]])
    if args.json:
        write_json(args.json, payload)
    if not args.no_figures:
        paths = benchmark.figures(summary, out)
        print("wrote " + ", ".join(str(p) for p in paths) if paths else "(no figure: nothing scored)")
    print(f"wrote {result.path}, {out / 'summary.json'}, {out / 'benchmark.csv'}")
    return exit_status(result)
