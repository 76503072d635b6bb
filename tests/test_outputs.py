"""The output rules (issue 13, defect 2): no output replaces an input of the same command, no
command replaces a file vbi did not write without --force, stale files are named, and --json is
checked before the work."""

import json
import os
from pathlib import Path

import pytest

import scenarios
from scenarios.cli import main
from scenarios.outputs import MANIFEST


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    """`vbi simulate` of a short scenario: J/job.toml, vehicle.toml, pass_1.csv, pass_2.csv."""
    root = tmp_path_factory.mktemp("outputs")
    sc = scenarios.paper("C", seed=1, approach_length_m=10.0, departure_length_m=2.0)
    scenarios.save(sc, root / "sc.toml")
    assert main(["simulate", str(root / "sc.toml"), "--out", str(root / "J")]) == 0
    return root


def _estimate(job_dir, *extra):
    return main(["estimate", "--job", str(job_dir / "job.toml"), "--out", str(job_dir / "e"),
                 "--estimator", "paper", "--no-figure", "--no-rerun", *extra])


def test_json_naming_an_input_is_refused_even_with_force(job, capsys):
    j = job / "J"
    before = (j / "pass_2.csv").read_bytes()
    for extra in ([], ["--force"]):
        assert _estimate(j, "--json", str(j / "pass_2.csv"), *extra) == 2
        err = capsys.readouterr().err
        assert f"{j / 'pass_2.csv'}: is an input of this command" in err, err
        assert (j / "pass_2.csv").read_bytes() == before
    assert not (j / "e").exists()                        # nothing written: all or nothing
    # a hard link (or another spelling) of an input is the same file
    os.link(j / "pass_1.csv", job / "alias.csv")
    try:
        assert _estimate(j, "--json", str(job / "alias.csv"), "--force") == 2
        assert f"{job / 'alias.csv'}: is an input of this command ({j / 'pass_1.csv'})" in \
            capsys.readouterr().err
        assert (job / "alias.csv").read_bytes() == (j / "pass_1.csv").read_bytes()
    finally:
        (job / "alias.csv").unlink()
    # the vehicle and job files are inputs too
    assert _estimate(j, "--json", str(j / "vehicle.toml")) == 2
    assert "is an input of this command" in capsys.readouterr().err


def test_a_file_vbi_did_not_write_is_replaced_only_with_force(job, capsys):
    mine = job / "mine.json"
    mine.write_text('{"my": "notes"}\n')
    assert _estimate(job / "J", "--json", str(mine)) == 2
    err = capsys.readouterr().err
    assert f"--json {mine}: exists and was not written by vbi" in err and "--force" in err
    assert mine.read_text() == '{"my": "notes"}\n'
    assert _estimate(job / "J", "--json", str(mine), "--force") == 0
    assert json.loads(mine.read_text())["command"] == "vbi estimate"
    # now vbi wrote it: a rerun replaces it; once the user edits it, it is theirs again
    assert _estimate(job / "J", "--json", str(mine)) == 0
    mine.write_text('{"edited": true}\n')
    assert _estimate(job / "J", "--json", str(mine)) == 2
    assert mine.read_text() == '{"edited": true}\n'


def test_simulate_into_a_folder_of_measurements_does_not_replace_them(job, capsys):
    meas = job / "measured"
    meas.mkdir()
    (meas / "pass_1.csv").write_text("t [s],acc [m/s^2]\n0,0\n")
    assert main(["simulate", str(job / "sc.toml"), "--out", str(meas)]) == 2
    assert f"{meas / 'pass_1.csv'}: exists and was not written by vbi" in capsys.readouterr().err
    assert (meas / "pass_1.csv").read_text() == "t [s],acc [m/s^2]\n0,0\n"
    assert sorted(p.name for p in meas.iterdir()) == ["pass_1.csv"]
    # its own earlier outputs it replaces (the scenario file is its input, never an output)
    assert main(["simulate", str(job / "sc.toml"), "--out", str(job / "J")]) == 0
    assert main(["simulate", str(job / "J" / "job.toml"), "--out", str(job / "J")]) == 2


def test_outputs_of_an_earlier_run_that_this_run_did_not_write_are_named(job, capsys):
    j = job / "J"
    out = job / "stale"
    args = ["estimate", "--job", str(j / "job.toml"), "--out", str(out), "--estimator", "paper",
            "--no-rerun"]
    assert main(args) == 0
    assert (out / "profile.png").exists()
    capsys.readouterr()
    assert main(args + ["--no-figure"]) == 0
    err = capsys.readouterr().err
    assert f"note: {out} also holds profile.png from an earlier `vbi estimate`" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outputs"]["figure_png"] is None      # the summary lists this run's files only
    manifest = json.loads((out / MANIFEST).read_text())["files"]
    assert sorted(manifest) == ["profile.csv", "profile.erd", "profile.png", "summary.json"]


def test_json_is_checked_before_a_sweep_runs(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text('[base]\npreset = "paper"\napproach_length_m = 2.0\ndeparture_length_m = 1.0\n'
                    '[axes]\nreplicate = [0, 1]\n')
    (tmp_path / "dir").mkdir()
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "0", "--quiet",
                 "--json", str(tmp_path / "dir")]) == 2
    assert "--json" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_a_sweep_resumed_from_the_command_line_repairs_its_own_results_file(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text('[base]\npreset = "paper"\napproach_length_m = 2.0\ndeparture_length_m = 1.0\n'
                    '[axes]\nreplicate = [0, 1, 2]\n')
    args = ["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "0", "--quiet",
            "--no-figures"]
    assert main(args + ["--max-runs", "2"]) == 0
    with open(tmp_path / "o" / "runs.csv", "a") as fh:      # appended rows, then a torn line
        fh.write("deadbeef,ok,,refer")
    assert main(args) == 0
    capsys.readouterr()
    rows = (tmp_path / "o" / "runs.csv").read_text().splitlines()
    assert len(rows) == 1 + 3 and "deadbeef" not in "".join(rows)


def test_library_writes_outside_the_command_line_are_unchanged(tmp_path):
    from scenarios.files import atomic_write
    target = tmp_path / "x.json"
    target.write_text("user data")
    atomic_write(target, "{}")                  # no guard: the library caller decides
    assert target.read_text() == "{}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.json"]


def test_score_never_writes_over_its_inputs(job, capsys):
    """`vbi score E REF --json E/profile.csv` replaced the estimate's profile with the score (it
    was vbi's own file, so no --force was needed), and `--json REF.csv --force` the reference:
    the files score reads are its inputs, in every format."""
    j = job / "J"
    est = job / "scored"
    assert main(["estimate", "--job", str(j / "job.toml"), "--out", str(est), "--estimator",
                 "paper", "--no-figure", "--no-rerun"]) == 0
    ref = job / "ref.csv"
    ref.write_bytes((j / "truth.csv").read_bytes())
    capsys.readouterr()
    for reference, target, extra in ((job / "sc.toml", est / "profile.csv", []),
                                     (job / "sc.toml", est / "summary.json", []),
                                     (ref, ref, ["--force"]), (ref, est / "profile.csv", ["--force"])):
        before = target.read_bytes()
        assert main(["score", str(est), str(reference), "--json", str(target), *extra]) == 2
        err = capsys.readouterr().err
        assert f"{target}: is an input of this command; vbi score never writes over its inputs" in err
        assert target.read_bytes() == before
    assert main(["score", str(est), str(ref), "--json", str(job / "score.json")]) == 0
    assert json.loads((job / "score.json").read_text())["span"]["err2"] < 0.05


def test_json_naming_the_sweep_file_is_refused_before_any_run(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    text = ('[base]\npreset = "paper"\napproach_length_m = 2.0\ndeparture_length_m = 1.0\n'
            '[axes]\nreplicate = [0, 1]\n')
    spec.write_text(text)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "0", "--quiet",
                 "--json", str(spec), "--force"]) == 2
    assert f"{spec}: is an input of this command" in capsys.readouterr().err
    assert spec.read_text() == text
    assert not (tmp_path / "o").exists()                 # refused before the runs, not after
