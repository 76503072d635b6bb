"""``vbi bench``'s comparison machinery (not its timings: speed is measured by ``vbi bench``)."""

import json
import shutil
import subprocess

import pytest

import engines
import scenarios
from scenarios.cli import main
from scenarios.commands import bench


def _in_git_tree() -> bool:
    if shutil.which("git") is None or bench._repository() is None:
        return False
    return subprocess.run(["git", "-C", str(bench._repository()), "rev-parse", "--verify",
                           f"{bench.BASELINE}^{{commit}}"], capture_output=True).returncode == 0


@pytest.mark.skipif(not _in_git_tree(), reason="the suite does not run from its git repository")
def test_baseline_commit_is_exported_and_its_reference_record_equals_todays(tmp_path):
    """The baseline (the Python-loop reference engine of d537249) runs from its own exported tree
    in a child process, and its paper pass equals this code's to rounding (issue 18: 1e-12)."""
    import numpy as np
    res = bench._baseline(bench.BASELINE, ["reference"], 1, str(tmp_path))
    assert "error" not in res, res
    assert bench.BASELINE.startswith(res["commit"][:7])
    assert res["engines"]["reference"]["median_s"] > 0
    old = res["acc"]["reference"]
    new = engines.get("reference").simulate(scenarios.paper("C", seed=1), 0).acc
    assert old.shape == new.shape
    assert np.max(np.abs(new - old)) <= 1e-12 * np.max(np.abs(old))


def test_unknown_baseline_commit_is_reported_not_raised(tmp_path):
    res = bench._baseline("0" * 40, ["reference"], 1, str(tmp_path))
    assert "error" in res and "engines" not in res


def test_ratio_rows_state_their_target_and_verdict():
    row = {"seconds": 0.02}
    bench._ratio(row, 0.25, "speed-up", 10.0, above=True)        # 12.5 times faster
    assert row["ratio"] == pytest.approx(12.5) and row["verdict"] == "ok"
    row = {"seconds": 0.02}
    bench._ratio(row, 0.01, "x sprung mass", 1.5)                 # 2 times slower
    assert row["ratio"] == pytest.approx(2.0) and row["verdict"] == "SLOW"
    row = {"seconds": 0.02}
    bench._ratio(row, None, "x nothing", 1.5)                     # no baseline: no ratio
    assert "ratio" not in row and "verdict" not in row


def test_bench_reports_the_vehicle_ratios_in_its_json(tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert main(["bench", "--repeats", "1", "--engine", "reference", "--baseline", "none",
                 "--sweep-runs", "0", "--skip-cold-start", "--skip-reproduce", "--skip-estimate",
                 "--json", str(path)]) == 0
    out = capsys.readouterr().out
    assert "load average" in out
    data = json.loads(path.read_text())
    rows = {r["figure"]: r for r in data["figures"]}
    sprung = rows["one paper pass, reference"]["seconds"]
    for name in ("golden-car", "vbi2d-two-axle"):
        row = rows[f"one {name} pass, reference"]
        assert row["ratio"] == pytest.approx(row["seconds"] / sprung)
        assert row["target_ratio"] == 1.5 and row["verdict"] in ("ok", "SLOW")
    assert len(data["facts"]["load_before"]) == 3


def test_bench_refuses_a_sweep_size_out_of_range(capsys):
    assert main(["bench", "--sweep-runs", "-1"]) == 2
    assert "--sweep-runs must be an integer in [0, 1000000]" in capsys.readouterr().err
