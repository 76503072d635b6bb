"""The estimator registry in the pipeline and ``vbi benchmark`` (issue 17): every registered
member selectable by name in ``scenarios.run``, sweeps and the benchmark; the benchmark
simulates each case once, scores every estimator with the suite's scorer, records what does
not apply as n/a, resumes; mismatched passes as ``scenarios.mismatch`` describes them."""

import csv
import dataclasses
import json
import math

import numpy as np
import pytest

import scenarios
from estimator.registry import NeedsNotMet
from scenarios import benchmark, sweeps


def _short(cls="C", seed=1, **kw):
    """The paper's case on a short approach and departure (fast runs)."""
    return scenarios.paper(cls, seed=seed, approach_length_m=2.0, departure_length_m=1.0, **kw)


def test_every_registered_member_runs_in_the_pipeline_and_what_does_not_apply_says_so():
    sc = dataclasses.replace(_short(), vehicle=scenarios.vehicle_preset("golden-car"))
    run = scenarios.run(sc, estimator=None)
    r0 = run.records[0]
    c0 = r0.contact_names[0]
    for name in ("tikhonov", "contact_point", "kalman"):
        assert name in scenarios.runs.ESTIMATORS
        est, true, m = scenarios.runs.evaluate(sc, run.records, name)
        assert est.estimator == name and est.band_m == (0.5, 10.0)
        # noise-free: each single-pass member gives the wheel's contact profile R + u_b (checked
        # here against the engine's contact displacement), so its error against R is the deck's
        # deflection under the wheel, a few per cent, not more
        truth = np.interp(est.x, r0.truth[f"contact_x/{c0}"], r0.truth[f"contact_disp/{c0}"])
        contact = scenarios.runs.band_metrics(est.x, est.roughness, truth, sc.bridge.span_m, (0.5, 10.0))
        assert contact["err2_band"] < 2e-3, (name, contact)
        assert 2e-3 < m["err2_band"] < 0.05, (name, m)
    with pytest.raises(NeedsNotMet, match="at least 2 contacts"):
        scenarios.runs.evaluate(sc, run.records, "two_axle")
    with pytest.raises(NeedsNotMet, match="two passes"):
        scenarios.runs.evaluate(sc, run.records[:1], "paper")
    with pytest.raises(ValueError, match="estimator must be one of paper, robust, tikhonov"):
        scenarios.run(sc, estimator="nope")


def test_a_sweep_runs_a_literature_member_and_records_what_fails(tmp_path):
    sweep = sweeps.Sweep.from_spec({"name": "lit", "base": _short().to_dict(),
                                    "axes": {"estimator.name": ["kalman", "two_axle"]}})
    result = sweeps.run_sweep(sweep, tmp_path, sweeps.SerialExecutor(), progress=False)
    rows = {r["estimator.name"]: r for r in result.rows}
    assert result.failed == 1
    assert rows["kalman"]["status"] == "ok" and 0 < rows["kalman"]["err2_band"] < 0.05
    assert rows["two_axle"]["status"] == "failed"
    assert "NeedsNotMet" in rows["two_axle"]["error"] and "2 contacts" in rows["two_axle"]["error"]


def _cases():
    base = _short().to_dict()
    return benchmark.benchmark_sweep(estimators=["paper", "robust", "contact_point", "two_axle"],
                                     classes="C", noise_percent=[0.0], vehicles=["paper", "golden-car"],
                                     mismatches=["none"], seeds=1, base=base)


def test_benchmark_simulates_once_scores_alike_marks_na_and_resumes(tmp_path):
    out = tmp_path / "bm"
    sweep = _cases()
    result = sweeps.run_sweep(sweep, out, sweeps.SerialExecutor(), progress=False)
    assert result.ran == 2 and result.failed == 0
    rows = {r["vehicle_preset"]: r for r in result.rows}
    # the two-axle residual does not apply to one axle: n/a with the reason, not a failure
    for r in rows.values():
        assert r["two_axle/status"] == "n/a" and "2 contacts" in r["two_axle/note"]
        assert r["paper/status"] == r["robust/status"] == r["contact_point/status"] == "ok"
    # the estimators are scored by the suite's scorer on the case's own records: a direct run of
    # the case's scenario (built alike, simulated afresh) gives the same numbers
    task = next(t for t in sweep.tasks() if t["params"]["vehicle_preset"] == "golden-car")
    true_sc, stated, _ = benchmark._case(task)
    direct = scenarios.run(stated, estimator="contact_point").metrics
    assert float(rows["golden-car"]["contact_point/err2_band"]) == pytest.approx(direct["err2_band"], rel=1e-9)
    direct = scenarios.run(stated, estimator="robust").metrics
    assert float(rows["golden-car"]["robust/err2_band"]) == pytest.approx(direct["err2_band"], rel=1e-6)
    # the paper's sprung mass is the paper estimator's own model; a quarter car is not
    assert float(rows["paper"]["paper/err2_band"]) < 0.05 < float(rows["golden-car"]["paper/err2_band"])
    summary = benchmark.summarize(result.rows)
    cell = {(c["vehicle_preset"], c["estimator"]): c for c in summary["cells"]}
    assert cell[("paper", "two_axle")]["n/a"] == 1 and cell[("paper", "two_axle")]["failed"] == 0
    assert cell[("golden-car", "robust")]["err2_band_mean_pct"] == pytest.approx(
        100 * float(rows["golden-car"]["robust/err2_band"]))
    # the same definition on the same folder resumes: nothing is run again
    spec = json.loads((out / "sweep.json").read_text())
    assert spec["task"] == "scenarios.benchmark:execute_case"
    again = sweeps.run_sweep(sweep, out, sweeps.SerialExecutor(), progress=False)
    assert again.ran == 0 and again.skipped == 2


def test_benchmark_command_writes_the_table_json_csv_and_figure(tmp_path, capsys):
    from scenarios import cli

    # the paper's case as the command builds it, on one vehicle and two estimators (5 s)
    out = tmp_path / "bm"
    assert cli.main(["benchmark", "--estimators", "contact_point,two_axle", "--classes", "A",
                     "--noise", "1", "--vehicles", "golden-car", "--mismatch", "kc+10", "--seeds", "1",
                     "--out", str(out), "--workers", "0", "--quiet",
                     "--json", str(tmp_path / "bm.json")]) == 0
    text = capsys.readouterr().out
    assert "[reference, vehicle golden-car, mismatch kc+10]" in text and "n/a" in text
    payload = json.loads((tmp_path / "bm.json").read_text())
    assert payload["estimators"] == ["contact_point", "two_axle"]
    with open(out / "benchmark.csv", newline="") as fh:
        cells = list(csv.DictReader(fh))
    assert {c["estimator"] for c in cells} == {"contact_point", "two_axle"}
    cp = next(c for c in cells if c["estimator"] == "contact_point")
    assert math.isfinite(float(cp["err2_band_mean_pct"])) and float(cp["wall_s_mean"]) > 0
    assert (out / "benchmark_err2.png").stat().st_size > 1000
    # a bad list names the option and the choices
    assert cli.main(["benchmark", "--estimators", "nope", "--out", str(tmp_path / "x")]) == 2
    assert "--estimators must name estimators from paper, robust" in capsys.readouterr().err
