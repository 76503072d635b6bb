"""``vbi sweep FILE.toml``: a custom parameter sweep (a base scenario plus axes or a run list).

Results go to ``OUT/runs.csv`` (one row per run, appended as runs finish; rerun to resume),
``OUT/sweep.json`` (the definition), ``OUT/summary.json``/``summary.csv`` (err statistics per
parameter combination, replicates pooled) and a PNG when one or two parameters vary.
``--example`` prints a sweep file (the paper's case, 8 classes x 125 seeds = 1000 runs).
``--compare-executors`` runs the sweep on the process pool and on a Dask LocalCluster, each
from scratch in its own folder, and reports both throughputs and whether the rows agree.
"""

from __future__ import annotations

import sys
from pathlib import Path


def add_executor_arguments(p) -> None:
    """The options shared by ``vbi sweep`` and ``vbi study``."""
    g = p.add_argument_group("execution")
    g.add_argument("--workers", type=int, metavar="N",
                   help="local process pool size (default: every core; 0 = serial in this process)")
    g.add_argument("--dask-local", type=int, metavar="N",
                   help="start a Dask LocalCluster of N worker processes on 127.0.0.1")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="use an existing Dask scheduler, e.g. tcp://HOST:8786 (its workers need "
                        "this suite installed)")
    g.add_argument("--retry-failed", action="store_true", help="run the failed runs again")
    g.add_argument("--fresh", action="store_true", help="discard the output folder's previous results")
    g.add_argument("--max-runs", type=int, metavar="N",
                   help="stop after N new runs (resume later by running the same command)")
    g.add_argument("--memory-limit", type=float, metavar="GB",
                   help="refuse a run whose estimated memory exceeds this (default 4 GiB, or "
                        "VBI_MEMORY_LIMIT_GB); the run's row says how much it needed")
    g.add_argument("--batch-size", type=int, metavar="N",
                   help="runs per submission to a worker (default: sized to about 0.5 s of work "
                        "from the runs' measured time, at most 64)")
    g.add_argument("--quiet", action="store_true", help="no progress bar")


def executor_from_args(args):
    from scenarios.sweeps import make_executor
    from scenarios.validate import integer
    if args.workers is not None:
        integer(args.workers, "--workers", 0, 4096)
    if args.dask_local is not None:
        integer(args.dask_local, "--dask-local", 1, 4096)
    if (args.dask_local or args.scheduler) and args.workers is not None:
        raise ValueError("--workers is for the local process pool; with Dask, size the cluster instead")
    return make_executor(args.workers, args.scheduler, args.dask_local)


def sweep_options(args) -> dict:
    """The keyword arguments of ``run_sweep`` the shared options give (checked before any run)."""
    from scenarios.resources import memory_limit_bytes
    from scenarios.validate import integer
    if args.max_runs is not None:
        integer(args.max_runs, "--max-runs", 0)
    if args.batch_size is not None:
        integer(args.batch_size, "--batch-size", 1, 100_000)
    return {"progress": not args.quiet, "retry_failed": args.retry_failed, "fresh": args.fresh,
            "max_runs": args.max_runs, "memory_limit_bytes": memory_limit_bytes(args.memory_limit),
            "batch_size": args.batch_size}


def run_report(result) -> dict:
    """The execution facts of a :class:`SweepResult` (for the JSON and the closing lines)."""
    return {"results_file": str(result.path), "runs_total": result.total, "runs_now": result.ran,
            "runs_skipped": result.skipped, "runs_failed": result.failed, "wall_s": result.wall_s,
            "throughput_runs_per_s": result.throughput, "executor": result.executor,
            "executor_start_s": result.executor_start_s,
            "parent_rss_mb_before": result.parent_rss_mb[0],
            "parent_rss_mb_after": result.parent_rss_mb[1], "interrupted": result.interrupted,
            "machine": result.machine}


def exit_status(result) -> int:
    """128 + the signal's number when interrupted (130 for Ctrl-C, 143 for SIGTERM), 1 when a
    run failed (the report says how many), else 0."""
    if result.interrupted:
        import signal
        return 128 + int(getattr(signal, result.stopped_by or "SIGINT", signal.SIGINT))
    return 1 if result.failed else 0


def print_run_report(result) -> None:
    rate = f", {result.throughput:.2f} runs/s" if result.ran else ""
    print(f"\n{result.ran} runs now ({result.skipped} already done, {result.failed} failed in all) "
          f"in {result.wall_s:.1f} s{rate} on {result.executor}"
          + (f" (started in {result.executor_start_s:.1f} s)" if result.ran else "")
          + f"; parent memory {result.parent_rss_mb[0]:.0f} -> {result.parent_rss_mb[1]:.0f} MB")
    m = result.machine
    if m.get("busy_cores") is not None:
        print(f"machine during the runs: {m['busy_cores']:.2f} of {m['cores']} cores busy, "
              f"{m['own_cores']:.2f} by this sweep's workers, {m['other_cores']:.2f} by other users")
    failed = [r for r in result.rows if r["status"] != "ok"]
    for r in failed[:5]:
        print(f"  failed {r['run_id']}: {r['error']}")
    if len(failed) > 5:
        print(f"  ... and {len(failed) - 5} more (see {result.path})")


def add_arguments(p):
    p.add_argument("file", nargs="?", help="the sweep file (TOML); see --example")
    p.add_argument("--example", action="store_true", help="print an example sweep file and exit")
    p.add_argument("--out", help="output folder (default results/sweep-NAME)")
    p.add_argument("--json", metavar="PATH", help="also write the summary table as JSON here")
    p.add_argument("--seed", type=int, help="override the file's sweep seed")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figure")
    p.add_argument("--run-limit", type=int, metavar="N",
                   help="refuse a sweep of more than N runs (default 200000), counted before "
                        "the runs are expanded")
    p.add_argument("--compare-executors", action="store_true",
                   help="run the sweep from scratch on the process pool and on a Dask LocalCluster "
                        "(--workers / --dask-local workers each, default 2), taking turns on blocks "
                        "of --max-runs runs (default: a fifth, at most 100), and compare throughput")
    add_executor_arguments(p)


def run(args) -> int:
    import dataclasses

    from scenarios import sweeps
    from scenarios.folderlock import folder_lock

    if args.example:
        sys.stdout.write(sweeps.EXAMPLE_TOML)
        return 0
    if not args.file:
        raise ValueError("give a sweep file (vbi sweep FILE.toml); `vbi sweep --example` prints one")
    sweep = sweeps.load_spec(args.file, run_limit=args.run_limit)
    if args.json:                     # again, now that the sweep file (and its base_file) are
        from scenarios.outputs import check_output   # known inputs: before the runs, not after
        check_output(args.json, "--json")
    if args.seed is not None:
        sweep = dataclasses.replace(sweep, seed=args.seed)
    out = Path(args.out or f"results/sweep-{sweep.name}")
    if args.compare_executors:
        with folder_lock(out, "vbi sweep"):
            return _compare(sweep, out, args)
    options, executor = sweep_options(args), executor_from_args(args)   # checked before the lock
    # the lock covers the summary files too (run_sweep takes it again, sharing this one)
    with folder_lock(out, "vbi sweep"):
        return _run(sweep, out, args, options, executor)


def _run(sweep, out, args, options, executor) -> int:
    from scenarios import sweeps
    from scenarios.report import format_table, write_csv, write_json

    result = sweeps.run_sweep(sweep, out, executor, **options)
    keys = [k for k in sweep.param_names() if k != "replicate"]
    if any("engine" in r for r in sweep.runs):
        keys = ["engine"] + keys
    groups = sweeps.group_summary(result.rows, keys)
    varying = [k for k in keys if len({g[k] for g in groups}) > 1]
    cols = [(k, k, "") for k in keys] + [
        ("runs", "runs", ""), ("failed", "failed", ""), ("err1_mean_m", "err1 mean [m]", ".3e"),
        ("err2_mean_pct", "err2 mean [%]", ".4f"), ("err2_min_pct", "min", ".4f"),
        ("err2_max_pct", "max", ".4f"), ("lift_off_bridge_mean", "lift-off", ".3f")]
    print(f"Sweep {sweep.name!r}: {len(sweep)} runs, seed {sweep.seed}; statistics per parameter "
          f"combination (replicates pooled)")
    print(format_table(groups, cols))
    print_run_report(result)
    payload = {"sweep": sweep.name, "seed": sweep.seed, "digest": sweep.digest(),
               "summary": groups, "run": run_report(result)}
    write_json(out / "summary.json", payload)
    write_csv(out / "summary.csv", groups)
    if args.json:
        write_json(args.json, payload)
    if not args.no_figures and groups:
        from viz.study_figures import sweep_figure
        if sweep_figure(groups, varying, out / "sweep_err2.png"):
            print(f"wrote {out / 'sweep_err2.png'}")
        else:
            print("(no figure: more than two parameters vary)")
    print(f"wrote {result.path}, {out / 'summary.json'}")
    return exit_status(result)


def _compare(sweep, out, args) -> int:
    """Process pool against Dask LocalCluster on the same sweep, measured in one run.

    Both executors stay up for the whole comparison and take turns on blocks of runs (each
    executor runs every run of the sweep into its own folder), so a change of the machine's
    load from other users falls on both alike.
    """
    from scenarios import sweeps
    from scenarios.report import format_table, write_json

    if args.scheduler:
        raise ValueError("--compare-executors starts its own LocalCluster; drop --scheduler")
    n_pool = args.workers or 2
    n_dask = args.dask_local or n_pool
    block = args.max_runs or max(1, min(100, len(sweep) // 5))
    executors = {"process": sweeps.ProcessExecutor(n_pool), "dask": sweeps.DaskExecutor(n_workers=n_dask)}
    acc = {name: {"ran": 0, "wall": 0.0, "own": 0.0, "other": 0.0, "result": None} for name in executors}
    with executors["process"], executors["dask"]:
        first = True
        while True:
            for name, ex in executors.items():
                res = sweeps.run_sweep(sweep, out / f"compare-{name}", ex, progress=False,
                                       fresh=first and not args.retry_failed, max_runs=block,
                                       label=f"{sweep.name} [{name}]")
                a = acc[name]
                a["ran"] += res.ran
                a["wall"] += res.wall_s
                a["own"] += res.machine.get("own_cores", 0.0) * res.wall_s
                a["other"] += res.machine.get("other_cores", 0.0) * res.wall_s
                a["result"] = res
            first = False
            done = min(len(a["result"].rows) for a in acc.values())
            if not args.quiet:
                print(f"compare: {done}/{len(sweep)} runs on each executor", file=sys.stderr, flush=True)
            if all(len(a["result"].rows) >= len(sweep) for a in acc.values()) or \
                    all(a["result"].ran == 0 for a in acc.values()):
                break
    rows = {name: sorted((r["run_id"], r["status"], r["error"], r["seed"], r["err1"], r["err2"],
                          r["lift_off_fraction"]) for r in a["result"].rows) for name, a in acc.items()}
    same = _same_rows(rows["process"], rows["dask"])
    table = []
    for name, a in acc.items():
        ex, res = executors[name], a["result"]
        table.append({"executor": ex.describe(), "runs": a["ran"], "failed": res.failed,
                      "start_s": ex.start_s, "wall_s": a["wall"],
                      "runs_per_s": a["ran"] / a["wall"] if a["wall"] else float("nan"),
                      "rss_mb": res.parent_rss_mb[1],
                      "own_cores": a["own"] / a["wall"] if a["wall"] else None,
                      "other_cores": a["other"] / a["wall"] if a["wall"] else None})
    ratio = table[1]["runs_per_s"] / table[0]["runs_per_s"]
    print(f"Executors on sweep {sweep.name!r} ({len(sweep)} runs each, alternating blocks of {block}):")
    print(format_table(table, [("executor", "executor", ""), ("runs", "runs", ""),
                               ("failed", "failed", ""), ("start_s", "start [s]", ".1f"),
                               ("wall_s", "wall [s]", ".1f"), ("runs_per_s", "runs/s", ".2f"),
                               ("rss_mb", "parent RSS [MB]", ".0f"),
                               ("own_cores", "cores: workers", ".2f"),
                               ("other_cores", "cores: rest", ".2f")]))
    print("(cores: workers = the run's CPU time in the workers / wall; rest = every other "
          "process, this parent, the Dask scheduler and nannies and other users included)")
    print(f"Dask / process-pool throughput: {ratio:.3f}; rows identical: {same}")
    payload = {"sweep": sweep.name, "block": block, "executors": table, "dask_over_pool": ratio,
               "rows_identical": same}
    write_json(out / "compare_executors.json", payload)
    if args.json:
        write_json(args.json, payload)
    return 0 if same else 1


def _same_rows(a, b) -> bool:
    import math
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        for u, v in zip(x, y):
            if isinstance(u, float) and math.isnan(u) and isinstance(v, float) and math.isnan(v):
                continue
            if u != v:
                return False
    return True
