"""Sweeps and studies: executors agree, results are durable and resumable, failures are
recorded, and the ablation is consistent with the theory (issue 6)."""

import csv
import dataclasses
import math
import os
import platform
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

import engines
import scenarios
from scenarios import studies, sweeps

REPO = Path(__file__).resolve().parents[1]


def _short_base(**physics) -> dict:
    """The paper's case on a short approach and departure (0.08 s a run instead of 0.15 s)."""
    sc = scenarios.paper("C", seed=1, approach_length_m=2.0, departure_length_m=1.0,
                         physics=scenarios.Physics(**physics))
    return sc.to_dict()


def _rows_by_id(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


_DETERMINISTIC = ("run_id", "status", "error", "engine", "seed", "err1", "err2", "lift_off_fraction",
                  "lift_off_fraction_bridge", "n_samples")


def _comparable(rows):
    return sorted(tuple(r[k] for k in _DETERMINISTIC) for r in rows)


def test_dask_local_cluster_gives_exactly_the_rows_of_the_process_pool(tmp_path):
    sweep = sweeps.Sweep.from_spec({
        "name": "executors", "seed": 11, "base": _short_base(contact="unilateral"),
        "axes": {"roughness_class": ["A", "F"], "replicate": [0, 1, 2]}})
    pool = sweeps.run_sweep(sweep, tmp_path / "pool", sweeps.ProcessExecutor(2), progress=False)
    dask_ex = sweeps.DaskExecutor(n_workers=2)
    dask = sweeps.run_sweep(sweep, tmp_path / "dask", dask_ex, progress=False)
    assert dask_ex.scheduler_address.startswith("tcp://127.0.0.1:")
    assert len(dask_ex.worker_addresses) == 2
    assert all(a.startswith("tcp://127.0.0.1:") for a in dask_ex.worker_addresses)
    assert pool.ran == dask.ran == len(sweep) == 6 and pool.failed == dask.failed == 0
    # the CSV text of every deterministic column is identical (floats are written with repr)
    a, b = _rows_by_id(pool.path), _rows_by_id(dask.path)
    assert _comparable(a) == _comparable(b)
    # both executors really used two worker processes
    assert len({r["worker"] for r in a}) == 2 and len({r["worker"] for r in b}) == 2
    # class F at 10 m/s bounces: the lift-off column is exercised, not just zeros
    assert any(float(r["lift_off_fraction"]) > 0 for r in a)


def _sweep_file(tmp_path, n=12) -> Path:
    path = tmp_path / "resume.toml"
    path.write_text(
        'name = "resume"\nseed = 5\n'
        "[base]\npreset = \"paper\"\napproach_length_m = 2.0\ndeparture_length_m = 1.0\n"
        "[axes]\n"
        f'roughness_class = ["A", "C"]\nreplicate = {{ range = [0, {n // 2}] }}\n')
    return path


def test_interrupted_sweep_resumed_has_every_run_exactly_once(tmp_path):
    spec = _sweep_file(tmp_path)
    out = tmp_path / "out"
    sweep = sweeps.load_spec(spec)
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "scenarios.cli", "sweep", str(spec), "--out", str(out),
                             "--workers", "1", "--quiet", "--no-figures"], cwd=REPO, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    csv_path = out / "runs.csv"
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if csv_path.exists() and csv_path.read_text().count("\n") >= 1 + 3:
                break
            if proc.poll() is not None:
                pytest.fail("the sweep finished before it could be interrupted")
            time.sleep(0.05)
        else:
            pytest.fail("the sweep wrote no rows within 60 s")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)     # the whole group we started: CLI, pool workers
        proc.wait(timeout=30)
    done_before = {r["run_id"] for r in _rows_by_id(csv_path)}
    assert 3 <= len(done_before) < len(sweep)
    with open(csv_path, "a") as fh:                 # a crash in the middle of writing a row
        fh.write("deadbeef,ok,,refer")
    result = sweeps.run_sweep(sweep, out, sweeps.SerialExecutor(), progress=False)
    ids = [r["run_id"] for r in _rows_by_id(csv_path)]
    assert Counter(ids) == Counter({t["run_id"]: 1 for t in sweep.tasks()})
    assert result.ran == len(sweep) - len(done_before)
    assert result.failed == 0 and len(result.rows) == len(sweep)
    # a third run finds nothing left to do
    again = sweeps.run_sweep(sweep, out, sweeps.SerialExecutor(), progress=False)
    assert again.ran == 0 and len(_rows_by_id(csv_path)) == len(sweep)


def test_a_failing_run_is_recorded_with_its_message_and_the_others_complete(tmp_path):
    sweep = sweeps.Sweep.from_spec({
        "name": "failing", "seed": 3, "base": _short_base(),
        "runs": [{"bridge.damping_ratio": 0.02}, {"bridge.damping_ratio": 1.5},
                 {"bridge.damping_ratio": 0.01}, {"added_mass_ratio": 0.9}]})
    result = sweeps.run_sweep(sweep, tmp_path, sweeps.ProcessExecutor(2), progress=False)
    rows = {(r.get("bridge.damping_ratio"), r.get("added_mass_ratio")): r for r in result.rows}
    assert len(result.rows) == 4 and result.failed == 2
    bad = rows[(1.5, None)]
    assert bad["status"] == "failed"
    assert "Bridge.damping_ratio must be a finite number in [0, 1); got 1.5" in bad["error"]
    assert math.isnan(bad["err2"])
    assert "added_mass_ratio must be a finite number in (1, 1000]; got 0.9" in rows[(None, 0.9)]["error"]
    for key in ((0.02, None), (0.01, None)):
        assert rows[key]["status"] == "ok" and rows[key]["error"] == ""
        assert 0 < rows[key]["err2"] < 0.05
    # a rerun skips every finished row, failed ones too; --retry-failed runs just those again
    assert sweeps.run_sweep(sweep, tmp_path, sweeps.SerialExecutor(), progress=False).ran == 0
    retry = sweeps.run_sweep(sweep, tmp_path, sweeps.SerialExecutor(), progress=False, retry_failed=True)
    assert retry.ran == 2 and retry.failed == 2 and len(_rows_by_id(result.path)) == 4


def test_moving_force_bridge_is_proportional_to_the_mass_and_the_error_falls_to_the_floor(tmp_path):
    """Paper eqs. 14-22: with the interaction off the bridge feels -m g only, so its response
    (and the contact-point motion the estimator differences away) is exactly proportional to
    the vehicle mass; eq. 28 then holds exactly and what is left is the estimator's numerics."""
    sc = scenarios.paper("C", seed=1, physics=scenarios.Physics(interaction=False, contact="unilateral"))
    eng = engines.get("reference")
    r1, r2 = eng.simulate(sc, 0), eng.simulate(sc, 1)
    lam = sc.added_mass_ratio(1)
    for key in ("bridge_disp", "midspan_disp", "beam_disp"):     # the bridge's response
        a, b = r1.truth[key], r2.truth[key]
        assert np.max(np.abs(b - lam * a)) <= 1e-9 * np.max(np.abs(b)), key

    # the ablation's exact and moving-force variants on the paper's case, class C seed 1
    sweep = dataclasses.replace(studies.ablation_sweep("C", seeds=1), runs=tuple(
        {"variant": key, "roughness_class": "C", "replicate": 0, "roughness_seed": 1, **params}
        for key, _, params, _ in studies.ABLATION_VARIANTS if key in ("exact", "moving_force")))
    result = sweeps.run_sweep(sweep, tmp_path, sweeps.SerialExecutor(), progress=False)
    table = {r["variant"]: r for r in studies.ablation_summary(result.rows)["table"]}
    exact, moving = table["exact"], table["moving_force"]
    # the sweep's estimate is scenarios.run's (no lift-off in class C at 10 m/s: unilateral =
    # bilateral here): err2 = 0.93 %
    reference = scenarios.run(scenarios.paper("C", seed=1))
    assert exact["lift_off_bridge"] == 0
    assert exact["err2_mean_pct"] == pytest.approx(100 * reference.metrics["err2"], rel=1e-9)
    assert 0.8 < exact["err2_mean_pct"] < 1.1
    # the moving force removes the interaction error down to the estimator's floor (0.01-0.05 %)
    assert moving["err2_mean_pct"] < 0.06
    assert moving["err2_mean_pct"] < exact["err2_mean_pct"] / 10
    assert moving["delta_err2_pp"] == pytest.approx(moving["err2_mean_pct"] - exact["err2_mean_pct"])


def test_sweep_and_study_commands_write_tables_and_figures(tmp_path, capsys):
    from scenarios import cli
    spec = tmp_path / "tiny.toml"
    spec.write_text('name = "tiny"\n[base]\npreset = "paper"\napproach_length_m = 2.0\ndeparture_length_m = 1.0\n'
                    '[axes]\n"bridge.damping_ratio" = [0.0, 0.05]\n')
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "sw"), "--workers", "0", "--quiet",
                     "--json", str(tmp_path / "sw.json")]) == 0
    assert (tmp_path / "sw" / "sweep_err2.png").stat().st_size > 1000
    assert (tmp_path / "sw.json").exists()
    assert cli.main(["study", "atlas", "--panels", "damping", "--out", str(tmp_path / "atlas"),
                     "--workers", "0", "--quiet"]) == 0
    assert (tmp_path / "atlas" / "atlas_curves.png").stat().st_size > 1000
    text = capsys.readouterr().out
    assert "[damping]" in text and "err2 [%]" in text
    # a typo in a parameter name fails before any run, with the allowed names
    spec.write_text('[axes]\n"bridge.dampingratio" = [0.0]\n')
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "bad"), "--workers", "0"]) == 2
    assert "unknown sweep parameters ['bridge.dampingratio']" in capsys.readouterr().err


# ---------------------------------------------------------------------- issue 13: one writer per folder
def _start_sweep(spec, out, *extra):
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen([sys.executable, "-m", "scenarios.cli", "sweep", str(spec), "--out", str(out),
                             "--quiet", "--no-figures", *extra], cwd=REPO, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _wait_for(predicate, proc, what, timeout=60):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"the sweep ended before {what}: {proc.stderr.read()}")
        time.sleep(0.02)
    pytest.fail(f"no {what} within {timeout} s")


def test_a_second_sweep_on_a_busy_folder_is_refused_and_no_row_is_lost(tmp_path, capsys):
    """Issue 13, defect 1: two writers of one runs.csv lost rows (one replaced the file by
    rename while the other appended to the old one: 6 + 20 runs gave 14 rows)."""
    from scenarios import cli
    from scenarios.folderlock import LOCK_NAME
    spec = _sweep_file(tmp_path, n=12)
    out = tmp_path / "out"
    first = _start_sweep(spec, out, "--workers", "0", "--max-runs", "6")
    try:
        csv_path = out / "runs.csv"
        _wait_for(lambda: csv_path.exists() and csv_path.read_text().count("\n") >= 2, first,
                  "a row")
        assert cli.main(["sweep", str(spec), "--out", str(out), "--workers", "0", "--quiet",
                         "--no-figures"]) == 2
        err = capsys.readouterr().err
        assert f"{out}: another process is writing to this folder" in err
        assert f"process {first.pid} on host" in err
        assert first.wait(timeout=120) == 0
    finally:
        if first.poll() is None:
            os.killpg(first.pid, signal.SIGKILL)
            first.wait()
    ids = [r["run_id"] for r in _rows_by_id(out / "runs.csv")]
    assert len(ids) == 6 == len(set(ids))
    assert not (out / LOCK_NAME).exists()            # released: the folder is left as it was
    # the folder is free again: the rest of the runs complete, each exactly once
    assert cli.main(["sweep", str(spec), "--out", str(out), "--workers", "0", "--quiet",
                     "--no-figures"]) == 0
    ids = [r["run_id"] for r in _rows_by_id(out / "runs.csv")]
    sweep = sweeps.load_spec(spec)
    assert Counter(ids) == Counter({t["run_id"]: 1 for t in sweep.tasks()})


def test_a_lock_left_by_a_dead_process_is_taken_over_with_a_message(tmp_path, capsys):
    import json
    import socket
    from scenarios.folderlock import LOCK_NAME, FolderLocked, folder_lock
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": dead.pid, "host": socket.gethostname(),
                                                  "command": "vbi sweep", "since": 0}))
    with folder_lock(tmp_path, "test"):
        err = capsys.readouterr().err
        assert f"taking over the lock left by process {dead.pid}" in err and "no longer runs" in err
        with folder_lock(tmp_path, "nested"):         # the same process: shared, not refused
            pass
        assert (tmp_path / LOCK_NAME).exists()
    assert not (tmp_path / LOCK_NAME).exists()
    # a holder recorded as alive on this host refuses the lock even where flock is ineffective
    alive = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        from scenarios.folderlock import _start_time
        (tmp_path / LOCK_NAME).write_text(json.dumps({
            "pid": alive.pid, "host": socket.gethostname(), "command": "vbi study",
            "since": 0, "start_ticks": _start_time(alive.pid)}))
        with pytest.raises(FolderLocked, match=f"process {alive.pid} on host"):
            with folder_lock(tmp_path, "test"):
                pass
    finally:
        alive.kill()
        alive.wait()


def _descendants(pid) -> list:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            for tid in os.listdir(f"/proc/{p}/task"):
                kids = [int(k) for k in Path(f"/proc/{p}/task/{tid}/children").read_text().split()]
                out += kids
                todo += kids
        except OSError:
            pass
    return out


def _running(pid) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_no_process_outlives_a_killed_sweep(tmp_path, sig):
    """Issue 13, defect 3: after SIGTERM or SIGKILL of `vbi sweep` (the parent alone, not its
    group) the forkserver, the resource tracker and the pool workers stayed alive, holding the
    parent's stdout (a pipe reading it never ended). Now all are gone within 5 s."""
    import select
    spec = _sweep_file(tmp_path, n=40)
    out = tmp_path / "out"
    proc = _start_sweep(spec, out, "--workers", "2")
    try:
        csv_path = out / "runs.csv"
        _wait_for(lambda: csv_path.exists() and csv_path.read_text().count("\n") >= 2, proc, "a row")
        kids = _descendants(proc.pid)
        assert len(kids) >= 3                      # forkserver, resource tracker, workers
        os.kill(proc.pid, sig)
        t0 = time.monotonic()
        status = proc.wait(timeout=30)
        eof = None
        while eof is None and time.monotonic() - t0 < 5:
            ready, _, _ = select.select([proc.stdout], [], [], 0.05)
            if ready and not os.read(proc.stdout.fileno(), 65536):
                eof = time.monotonic() - t0
        while time.monotonic() - t0 < 5 and any(_running(k) for k in kids):
            time.sleep(0.05)
        left = [k for k in kids if _running(k)]
    finally:
        for k in _descendants(proc.pid) + [proc.pid]:
            with __import__("contextlib").suppress(OSError):
                os.kill(k, signal.SIGKILL)
        proc.wait()
    for k in left:                                  # never leave them for the next test
        os.kill(k, signal.SIGKILL)
    assert left == [], f"{len(left)} of {len(kids)} processes alive 5 s after {sig.name}"
    assert eof is not None, "the parent's stdout was still held open 5 s later"
    if sig == signal.SIGTERM:                       # stopped as on Ctrl-C: rows kept, 128 + 15
        assert status == 143
        assert "interrupted after" in proc.stderr.read()
    rows = _rows_by_id(out / "runs.csv")
    assert len({r["run_id"] for r in rows}) == len(rows) >= 1


def test_vbi_study_is_refused_on_a_folder_another_process_writes(tmp_path, capsys):
    """The same lock guards `vbi study` (issue 13, defect 1: "the same for vbi study")."""
    from scenarios import cli
    out = tmp_path / "study"
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time\nfrom scenarios.folderlock import folder_lock\n"
        "with folder_lock(sys.argv[1], 'vbi sweep'):\n    print('held', flush=True)\n    time.sleep(60)\n"),
        str(out)], cwd=REPO, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert cli.main(["study", "ablation", "--classes", "A", "--seeds", "1", "--out", str(out),
                         "--workers", "0", "--quiet"]) == 2
        err = capsys.readouterr().err
        assert f"{out}: another process is writing to this folder: process {holder.pid}" in err
        assert not (out / "runs.csv").exists()
    finally:
        holder.kill()
        holder.wait()


def test_a_module_in_the_working_folder_does_not_break_the_pool(tmp_path):
    """multiprocessing starts its forkserver with `python -c`, which puts the current folder
    first on sys.path: a `concurrent.py` there replaced the standard library's and the sweep
    died with an EOFError traceback (found measuring issue 13's concurrent sweeps)."""
    vbi = Path(sys.executable).with_name("vbi")
    if not vbi.exists():
        pytest.skip("the vbi console script is not installed beside this interpreter")
    (tmp_path / "concurrent.py").write_text('raise RuntimeError("the shadowing module was imported")\n')
    spec = _sweep_file(tmp_path, n=2)
    proc = subprocess.run([str(vbi), "sweep", spec.name, "--out", "out", "--workers", "1", "--quiet",
                           "--no-figures"], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-500:]
    assert len(_rows_by_id(tmp_path / "out" / "runs.csv")) == 2


def test_batches_hold_a_failing_run_as_its_own_row_and_give_the_rows_of_single_runs(tmp_path):
    """Runs sent to the workers in batches (issue 18): every run still gets its own row, a
    failed run inside a batch does not take its neighbours with it, and the rows equal those of
    one run per submission."""
    sweep = sweeps.Sweep.from_spec({
        "name": "batched", "seed": 5, "base": _short_base(),
        "runs": [{"bridge.damping_ratio": 0.02}, {"bridge.damping_ratio": 1.5},
                 {"bridge.damping_ratio": 0.01}, {"bridge.damping_ratio": 0.03},
                 {"bridge.damping_ratio": 0.04}]})
    single = sweeps.run_sweep(sweep, tmp_path / "one", sweeps.SerialExecutor(), progress=False,
                              batch_size=1)
    batched = sweeps.run_sweep(sweep, tmp_path / "three", sweeps.ProcessExecutor(2),
                               progress=False, batch_size=3)
    assert batched.ran == single.ran == 5 and batched.failed == single.failed == 1
    assert _comparable(_rows_by_id(batched.path)) == _comparable(_rows_by_id(single.path))
    bad = [r for r in batched.rows if r["status"] != "ok"]
    assert len(bad) == 1 and "damping_ratio" in bad[0]["error"]
    with pytest.raises(ValueError, match="batch_size"):
        sweeps.run_sweep(sweep, tmp_path / "x", sweeps.SerialExecutor(), progress=False,
                         batch_size=0)


def test_batch_sizes_follow_the_measured_run_time():
    """One run per batch until a run's time is known; then about BATCH_TARGET_S of work, at most
    MAX_BATCH runs and at most a fair share of what is left (the workers finish together)."""
    batches = sweeps._Batches(range(10_000), 10_000, workers=2)
    assert len(next(batches)) == 1
    batches.observe({"wall_s": 0.002})               # 2 ms runs: the cap
    assert len(next(batches)) == sweeps.MAX_BATCH
    for _ in range(30):
        batches.observe({"wall_s": 0.05})             # 50 ms runs: 0.5 s / 0.05 s
    assert len(next(batches)) == round(sweeps.BATCH_TARGET_S / batches.run_s)
    tail = sweeps._Batches(range(12), 12, workers=2)
    tail.observe({"wall_s": 0.001})
    sizes = [len(b) for b in tail]
    assert sum(sizes) == 12 and max(sizes) <= 3 and sizes[-1] == 1


def test_progress_line_reports_runs_per_second():
    import io
    stream = io.StringIO()
    bar = sweeps.SweepProgress(4, stream=stream)
    bar.start -= 2.0                                 # two seconds ago
    for _ in range(4):
        bar.update({"status": "ok"})
    last = stream.getvalue().strip().splitlines()[-1]
    assert "4/4" in last and "runs/s" in last
    rate = float(last.split(" runs/s")[0].split()[-1])
    assert 1.5 < rate < 2.5


def test_worker_warm_up_loads_the_compiled_kernels_before_the_clock():
    """A pool or cluster worker's warm-up (run before a sweep's wall time starts) leaves the
    reference engine's compiled march loaded (from numba's cache, or compiled) and scipy.signal
    imported, so that the first runs do not pay for them. In a fresh process: this one may have
    compiled the kernels already."""
    code = ("import sys; from scenarios import sweeps; from engines import reference_kernel as k; "
            "assert not k.march.signatures; pid = sweeps._warm_up(); "
            "print(len(k.march.signatures), 'scipy.signal' in sys.modules, pid)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    assert out.returncode == 0, out.stderr
    n_signatures, signal_imported, pid = out.stdout.split()
    assert int(n_signatures) >= 1 and signal_imported == "True" and int(pid) > 0



_PAGE_FAULTS = r"""
import resource, sys
import numpy as np
if sys.argv[1] == "tuned":
    from scenarios.resources import reuse_freed_memory
    print(reuse_freed_memory(), reuse_freed_memory())
else:
    print(None, None)

def one_pass():                         # a pass's arrays: a few MB each, written, then freed
    arrays = [np.zeros(300_000) for _ in range(8)]
    for a in arrays:
        a[:] = 1.0
for _ in range(3):                      # warm-up: the heap grows once
    one_pass()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(10):
    one_pass()
print((resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) // 10)
"""


@pytest.mark.skipif(sys.platform != "linux" or platform.libc_ver()[0] != "glibc", reason="glibc only")
def test_the_suites_processes_keep_freed_memory_for_the_next_pass():
    """``reuse_freed_memory`` (called by ``vbi`` and every sweep worker) makes glibc keep a
    pass's freed arrays for the next pass: repeating a pass of 8 arrays of 2.4 MB then costs
    (almost) no page faults, where a process left alone gets fresh pages from the kernel for
    every pass (about 8 x 2.4 MB / 4 kB = 4,700 faults); the call is idempotent, and a process
    started with glibc's own variables keeps them."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}

    def faults(mode, **extra):
        lines = subprocess.run([sys.executable, "-c", _PAGE_FAULTS, mode], capture_output=True,
                               text=True, check=True, env=dict(env, **extra)).stdout.split("\n")
        return lines[0], int(lines[1])

    said, tuned = faults("tuned")
    assert said == "True True"
    _, plain = faults("plain")
    assert tuned < 50 and plain > 2000, (tuned, plain)
    said, kept = faults("tuned", MALLOC_TRIM_THRESHOLD_="65536")
    assert said == "False False" and kept > 2000
