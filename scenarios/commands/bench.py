"""``vbi bench``: the speed figures, each the median of repeats, measured in one run.

Besides the figures of this code it measures, in the same run, the engines of an earlier commit
(``--baseline``, default :data:`BASELINE`: the last commit before the vehicles work, the
implementation issue 18 compares against), exported with ``git archive`` from the repository
this suite runs from and timed in a child process on the same machine, so that every ratio is
between two figures taken minutes apart under the same load. Also: the cold start of the
compiled kernels (an empty numba cache, then the filled one), a sweep of ``--sweep-runs`` runs
on the process pool and on a Dask LocalCluster, and the load average before and after. The
reference engine's sprung-mass, golden-car and two-axle passes are timed in turn, one of each
per round, so that their ratios compare passes timed under the same load.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: The commit whose engines are timed for the comparison (issue 18's "today's implementation").
BASELINE = "d537249"

#: Timing code run in a child process with the baseline tree first on sys.path. It uses only
#: the stable interface (engines.get, scenarios.paper, simulate), so it runs on old trees too.
_BASELINE_CHILD = r"""
import json, statistics, sys, time
import numpy as np
import engines, scenarios
names, reps, out = sys.argv[1].split(","), int(sys.argv[2]), sys.argv[3]
sc = scenarios.paper("C", seed=1)
res, arrays = {}, {}
for name in names:
    try:
        eng = engines.get(name)
    except Exception as exc:
        res[name] = {"error": f"{type(exc).__name__}: {exc}"}
        continue
    rec = eng.simulate(sc, 0)
    times = []
    for _ in range(reps if name == "reference" else max(1, min(reps, 3))):
        start = time.perf_counter()
        eng.simulate(sc, 0)
        times.append(time.perf_counter() - start)
    res[name] = {"median_s": statistics.median(times), "best_s": min(times),
                 "file": engines.__file__}
    arrays[name] = rec.acc
np.savez(out, **arrays)
print(json.dumps(res))
"""

#: The first pass in a fresh process (import and, with an empty cache, the numba compile).
_COLD_CHILD = r"""
import sys, time
start = time.perf_counter()
import engines, scenarios
sc = scenarios.paper("C", seed=1)
eng = engines.get(sys.argv[1])
eng.simulate(sc, 0)
first = time.perf_counter() - start
start = time.perf_counter()
eng.simulate(sc, 0)
print(first, time.perf_counter() - start)
"""


def add_arguments(p):
    p.add_argument("--repeats", type=int, default=7, help="repeats per figure (default 7)")
    p.add_argument("--engine", action="append", help="engines to time (default: all available)")
    p.add_argument("--baseline", default=BASELINE, metavar="COMMIT",
                   help=f"also time this commit's engines, exported with git archive (default "
                        f"{BASELINE}, the implementation before issue 18's work; 'none' skips it)")
    p.add_argument("--sweep-runs", type=int, default=10_000, metavar="N",
                   help="runs of the sweep timed on the process pool and on a Dask LocalCluster "
                        "(default 10000; 0 skips it)")
    p.add_argument("--workers", type=int, default=2, metavar="N",
                   help="workers of the timed sweep's process pool and LocalCluster (default 2)")
    p.add_argument("--skip-cold-start", action="store_true",
                   help="do not time the first pass in a fresh process (numba compile)")
    p.add_argument("--skip-reproduce", action="store_true", help="do not time `vbi reproduce`")
    p.add_argument("--skip-estimate", action="store_true", help="do not time `vbi estimate`")
    p.add_argument("--json", metavar="PATH", help="also write the figures as JSON here")


def _times(fn, repeats):
    """(median, best) wall time [s] of ``fn`` over ``repeats`` runs after one warm-up."""
    return _interleaved_times({"fn": fn}, repeats)["fn"]


def _interleaved_times(fns: dict, repeats: int) -> dict:
    """{name: (median, best)} wall times [s] of each of ``fns`` over ``repeats`` rounds, one
    call of each per round after one warm-up each: figures whose ratio is quoted see the
    machine in the same state (on a shared VM a process's speed changes by tens of per cent
    from one minute to the next)."""
    for fn in fns.values():
        fn()                               # warm-up (imports, caches)
    times = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    return {name: (statistics.median(t), min(t)) for name, t in times.items()}


def _median_time(fn, repeats):
    return _times(fn, repeats)[0]


def _load() -> list:
    try:
        return [float(v) for v in Path("/proc/loadavg").read_text().split()[:3]]
    except OSError:                         # pragma: no cover - not Linux
        return []


def _repository() -> Path | None:
    """The git work tree this suite runs from (None if it is not one)."""
    here = Path(__file__).resolve().parents[2]
    try:
        out = subprocess.run(["git", "-C", str(here), "rev-parse", "--show-toplevel"],
                             capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    return Path(out.stdout.strip())


def _child_env(**extra) -> dict:
    """A timed child's environment: one thread per library, and the allocator settings of
    ``vbi``'s own process (:func:`scenarios.resources.reuse_freed_memory`), so that the baseline
    and the cold start are timed with the same allocator as this run."""
    from scenarios.resources import ALLOCATOR_ENV
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1",
               MPLBACKEND="Agg")
    for name, value in ALLOCATOR_ENV.items():
        env.setdefault(name, value)
    env.update(extra)
    return env


def _baseline(commit: str, names: list, repeats: int, tmp: str) -> dict:
    """Time ``commit``'s engines on the paper pass in a child process; returns
    {"commit", "engines": {name: {median_s, best_s} or {error}}, "acc": {name: array}} or
    {"commit", "error"}."""
    import numpy as np
    repo = _repository()
    if repo is None:
        return {"commit": commit, "error": "the suite does not run from a git work tree"}
    tree = Path(tmp) / "baseline"
    tree.mkdir()
    try:
        full = subprocess.run(["git", "-C", str(repo), "rev-parse", "--verify", f"{commit}^{{commit}}"],
                              capture_output=True, text=True, check=True).stdout.strip()
        archive = subprocess.run(["git", "-C", str(repo), "archive", full], capture_output=True,
                                 check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        return {"commit": commit, "error": f"git could not export {commit}: {exc}"}
    out = Path(tmp) / "baseline.npz"
    # the baseline tree first on sys.path (its cwd and PYTHONPATH), its own numba cache
    proc = subprocess.run([sys.executable, "-c", _BASELINE_CHILD, ",".join(names), str(repeats),
                           str(out)], cwd=tree, capture_output=True, text=True,
                          env=_child_env(PYTHONPATH=str(tree), NUMBA_CACHE_DIR=str(Path(tmp) / "nb-base")))
    if proc.returncode != 0:
        return {"commit": full[:12], "error": (proc.stderr.strip().splitlines() or ["failed"])[-1]}
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    for name, r in res.items():
        if "file" in r and not r.pop("file").startswith(str(tree)):
            return {"commit": full[:12], "error": "the child imported this tree's engines, not the baseline's"}
    with np.load(out) as arrays:
        acc = {k: arrays[k] for k in arrays.files}
    return {"commit": full[:12], "engines": res, "acc": acc}


def _cold_start(name: str, tmp: str) -> dict:
    """The first paper pass in a fresh process: with an empty numba cache (compile) and again
    with the cache it filled; and a warm pass for comparison [s]."""
    cache = Path(tmp) / f"nb-cold-{name}"
    out = {}
    for label in ("empty_cache_s", "filled_cache_s"):
        proc = subprocess.run([sys.executable, "-c", _COLD_CHILD, name], capture_output=True,
                              text=True, env=_child_env(NUMBA_CACHE_DIR=str(cache)))
        if proc.returncode != 0:
            return {"error": (proc.stderr.strip().splitlines() or ["failed"])[-1]}
        first, warm = (float(v) for v in proc.stdout.split()[-2:])
        out[label] = first
        out["warm_pass_s"] = warm
    return out


def _sweep_rows(n_runs: int, workers: int, tmp: str) -> list:
    """A sweep of the paper's case (8 ISO classes x seeds, the reference engine, the paper's
    estimator) on a process pool and on a Dask LocalCluster of ``workers`` each: both stay up
    and take turns on tenths of the runs (each runs every run into its own folder), so that a
    change of the machine's load falls on both alike (quarters were too coarse on a shared
    machine: one run measured Dask at 0.81 of the pool, the next at 1.31); ``other_cores`` is the
    CPU that other processes used during each executor's turns."""
    from scenarios import sweeps
    per_class = max(1, -(-n_runs // 8))
    spec = {"name": "bench", "seed": 2024, "base": "paper",
            "seed_keys": ["roughness_class", "replicate"],
            "axes": {"roughness_class": list("ABCDEFGH"), "replicate": {"range": [0, per_class]}}}
    sweep = sweeps.Sweep.from_spec(spec)
    block = max(1, -(-len(sweep) // 10))
    executors = {"process": sweeps.ProcessExecutor(workers),
                 "dask": sweeps.DaskExecutor(n_workers=workers)}
    acc = {k: {"ran": 0, "failed": 0, "wall": 0.0, "own": 0.0, "other": 0.0, "start": 0.0}
           for k in executors}
    with executors["process"], executors["dask"]:
        for name, ex in executors.items():
            acc[name]["start"] = ex.start_s
        while True:
            progressed = False
            for name, ex in executors.items():
                res = sweeps.run_sweep(sweep, Path(tmp) / f"sweep-{name}", ex, progress=True,
                                       max_runs=block, label=f"bench sweep [{name}]")
                a = acc[name]
                a["ran"] += res.ran
                a["failed"] = res.failed
                a["wall"] += res.wall_s
                a["own"] += res.machine.get("own_cores", 0.0) * res.wall_s
                a["other"] += res.machine.get("other_cores", 0.0) * res.wall_s
                progressed = progressed or res.ran > 0
            if not progressed:
                break
    rows = []
    for name, a in acc.items():
        wall = a["wall"]
        rows.append({"figure": f"sweep of {a['ran']:,} runs (reference, paper estimator), "
                               f"{'process pool' if name == 'process' else 'Dask LocalCluster'}, "
                               f"{workers} workers",
                     "seconds": wall, "runs_per_s": a["ran"] / wall if wall else float("nan"),
                     "target_s": 60.0 if name == "process" and a["ran"] >= 10_000 else None,
                     "failed": a["failed"], "executor_start_s": a["start"],
                     "own_cores": a["own"] / wall if wall else None,
                     "other_cores": a["other"] / wall if wall else None})
    pool, dask = rows
    if pool["runs_per_s"] and pool["runs_per_s"] == pool["runs_per_s"]:
        dask["ratio"] = dask["runs_per_s"] / pool["runs_per_s"]
        dask["ratio_of"] = "throughput / process pool's"
        dask["target_ratio"] = 0.9
        dask["verdict"] = "ok" if dask["ratio"] >= 0.9 else "SLOW"
    return rows


def _estimate_rows(repeats) -> list[dict]:
    """`vbi estimate` on two 10,001-sample passes (the paper's class C case with a 70 m approach,
    written by `vbi simulate`), start-up included, as a user runs it: the default outputs, then
    in one process (--serial), then the estimate alone; and on passes at 10 and 10.3 m/s (whose
    samples are at different positions, so the estimator re-grids them: the field-data case)."""
    import contextlib
    import dataclasses

    import scenarios
    from scenarios.cli import main

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        paper = dataclasses.replace(scenarios.paper("C", seed=1), approach_length_m=70.0)
        cases = {"equal": paper,
                 "speeds": dataclasses.replace(paper, passes=(scenarios.Pass(10.0, 0.0),
                                                              scenarios.Pass(10.3, 100.0)))}
        jobs = {}
        for key, sc in cases.items():
            scenarios.save(sc, os.path.join(tmp, f"{key}.toml"))
            with open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull):
                main(["simulate", os.path.join(tmp, f"{key}.toml"), "--out", os.path.join(tmp, key)])
            jobs[key] = os.path.join(tmp, key, "job.toml")
        for key, label, extra, target in (
                ("equal", "vbi estimate, two 10,001-sample passes (robust; CSV, PNG, Rerun, JSON)", [], 1.0),
                ("equal", "  the same with --serial (figure and recording in one process)", ["--serial"], None),
                ("equal", "  the same with --no-figure --no-rerun", ["--no-figure", "--no-rerun"], None),
                ("speeds", "  passes at 10 and 10.3 m/s (re-gridded; all outputs)", [], 1.0),
                ("speeds", "  passes at 10 and 10.3 m/s, --no-figure --no-rerun",
                 ["--no-figure", "--no-rerun"], None)):
            cmd = [sys.executable, "-m", "scenarios.cli", "estimate", "--job", jobs[key], "--out",
                   os.path.join(tmp, "out")] + extra

            def once():
                subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            rows.append({"figure": label, "seconds": _median_time(once, repeats), "target_s": target})
    return rows


def _ratio(row, seconds, of, target=None, above=False):
    """Add ``row["seconds"] / seconds`` (or the inverse with ``above``: a speed-up) as the row's
    ratio, with what it is a ratio of and its target."""
    if not seconds:
        return
    row["ratio"] = seconds / row["seconds"] if above else row["seconds"] / seconds
    row["ratio_of"] = of
    if target is not None:
        row["target_ratio"] = target
        row["verdict"] = "ok" if (row["ratio"] >= target if above else row["ratio"] <= target) else "SLOW"


def run(args) -> int:
    import dataclasses

    import numpy as np

    import engines
    import estimator
    import scenarios
    from scenarios.report import format_table, write_json
    from scenarios.validate import integer
    from scenarios.vehicles import preset

    integer(args.repeats, "--repeats", 1, 1000)
    integer(args.sweep_runs, "--sweep-runs", 0, 1_000_000)
    integer(args.workers, "--workers", 1, 64)
    names = list(dict.fromkeys(args.engine)) if args.engine else engines.available()
    if "reference" not in names:
        names.insert(0, "reference")
    load_before = _load()
    sc = scenarios.paper("C", seed=1)
    rows = []
    facts = {"cores": os.cpu_count(), "numpy": np.__version__, "load_before": load_before}
    with tempfile.TemporaryDirectory() as tmp:
        base = None
        if args.baseline and args.baseline.lower() != "none":
            base = _baseline(args.baseline, names, args.repeats, tmp)
            facts["baseline"] = {k: v for k, v in base.items() if k != "acc"}
        base_ref = None
        if base and "engines" in base:
            for name in names:
                r = base["engines"].get(name, {})
                if "median_s" in r:
                    rows.append({"figure": f"one paper pass, {name}, at {base['commit']} (baseline)",
                                 "seconds": r["median_s"], "best_s": r["best_s"]})
                    if name == "reference":
                        base_ref = r["median_s"]
        now = {}
        vehicles = ("golden-car", "vbi2d-two-axle")
        if "reference" in names:          # the sprung-mass pass and the vehicles', interleaved
            ref = engines.get("reference")
            passes = {"reference": sc, **{v: dataclasses.replace(sc, vehicle=preset(v)) for v in vehicles}}
            interleaved = _interleaved_times(
                {k: (lambda s=s: ref.simulate(s, 0)) for k, s in passes.items()}, args.repeats)
        for name in names:
            eng = engines.get(name)
            reps = args.repeats if name == "reference" else max(1, min(args.repeats, 3))
            if name == "reference":
                median, best = interleaved["reference"]
            else:
                median, best = _times(lambda: eng.simulate(sc, 0), reps)
            row = {"figure": f"one paper pass, {name}", "seconds": median, "best_s": best}
            now[name] = row
            rows.append(row)
            if name == "reference":
                _ratio(row, base_ref, f"speed-up over the baseline's reference", 10.0, above=True)
                acc = eng.simulate(sc, 0).acc
                if base and "acc" in base and "reference" in base["acc"]:
                    old = base["acc"]["reference"]
                    facts["reference_vs_baseline_max_rel_diff"] = float(
                        np.max(np.abs(acc - old)) / np.max(np.abs(old)))
            else:
                _ratio(row, base_ref, "x the baseline's reference", 3.0)
                if base and "engines" in base and "median_s" in base["engines"].get(name, {}):
                    row["speed_up_over_baseline"] = base["engines"][name]["median_s"] / median
        if "mujoco" in names:             # half the default step: the cost of more accuracy
            eng = engines.get("mujoco")
            h = eng.default_step_s / 2
            s1 = dataclasses.replace(sc, solver_step_s=h)
            median, best = _times(lambda: eng.simulate(s1, 0), max(1, min(args.repeats, 3)))
            row = {"figure": f"one paper pass, mujoco at solver_step_s = {h * 1e3:g} ms",
                   "seconds": median, "best_s": best}
            _ratio(row, base_ref, "x the baseline's reference")
            rows.append(row)
        for vname in vehicles if "reference" in names else ():
            median, best = interleaved[vname]
            row = {"figure": f"one {vname} pass, reference", "seconds": median, "best_s": best,
                   "timed": "in turn with the sprung-mass pass"}
            _ratio(row, now["reference"]["seconds"], "x the sprung-mass pass", 1.5)
            rows.append(row)
        if not args.skip_cold_start:
            for name in [n for n in ("reference", "mujoco") if n in names]:
                cold = _cold_start(name, tmp)
                facts[f"cold_start_{name}"] = cold
                if "error" not in cold:
                    rows.append({"figure": f"first {name} pass in a new process, empty numba cache "
                                           f"(import + compile)", "seconds": cold["empty_cache_s"]})
                    rows.append({"figure": f"first {name} pass in a new process, numba cache filled",
                                 "seconds": cold["filled_cache_s"]})
        rng = np.random.default_rng(0)
        a1, a2 = rng.normal(size=(2, 5000))
        est = estimator.DoublePassEstimator(1000.0, 5e4, 5000.0, 1.1)
        t_est = _median_time(lambda: est.estimate(a1, a2, 1000.0, 10.0), max(args.repeats, 20))
        rows.append({"figure": "estimator, two 5,000-sample passes", "seconds": t_est, "target_s": 0.005})
        if args.sweep_runs:
            rows += _sweep_rows(args.sweep_runs, args.workers, tmp)
    if not args.skip_reproduce:
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "scenarios.cli", "reproduce", "--engine", "reference",
                   "--out", tmp]

            def once():
                subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               env=dict(os.environ, MPLBACKEND="Agg"))
            t_rep = _median_time(once, max(1, min(args.repeats, 3)))
        rows.append({"figure": "vbi reproduce --engine reference (with figures)", "seconds": t_rep,
                     "target_s": 10.0})
    if not args.skip_estimate:
        rows += _estimate_rows(max(1, min(args.repeats, 5)))
    for row in rows:
        if row.get("target_s") and "verdict" not in row:
            row["verdict"] = "ok" if row["seconds"] <= row["target_s"] else "SLOW"
    facts["load_after"] = _load()
    print(f"Speed (median of repeats; {os.cpu_count()} cores; numpy {np.__version__}; load average "
          f"{' '.join(f'{v:.2f}' for v in load_before)} before, "
          f"{' '.join(f'{v:.2f}' for v in facts['load_after'])} after)")
    if base is not None:
        print(f"baseline: commit {base.get('commit')}"
              + (f" ({base['error']})" if "error" in base else ", exported with git archive and "
                 "timed in a child process in this run"))
    print(format_table(rows, [("figure", "figure", ""), ("seconds", "wall [s]", ".4f"),
                              ("best_s", "best [s]", ".4f"), ("runs_per_s", "runs/s", ".1f"),
                              ("executor_start_s", "start-up [s]", ".1f"),
                              ("other_cores", "others' cores", ".2f"),
                              ("ratio", "ratio", ".2f"), ("ratio_of", "ratio of", ""),
                              ("target_ratio", "target", "g"), ("target_s", "target [s]", "g"),
                              ("verdict", "verdict", "")]))
    if "reference_vs_baseline_max_rel_diff" in facts:
        print(f"reference paper pass against the baseline's: max |acc difference| / max |acc| = "
              f"{facts['reference_vs_baseline_max_rel_diff']:.2e} (target 1e-12)")
    if args.json:
        write_json(args.json, {"figures": rows, "facts": facts})
    return 0
