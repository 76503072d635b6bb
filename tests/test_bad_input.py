"""Issue 13's reproductions on the command line: each ends in a clear error (exit 2, a message
naming the file, key or option and the allowed range, no traceback) or a correct result with a
warning; nothing is written on an error."""

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

import scenarios
from scenarios import fielddata
from scenarios.cli import main

BIG = "1" + "0" * 400                       # a 400-digit TOML integer
SCENARIO = ('name = "small"\napproach_length_m = 10.0\ndeparture_length_m = 2.0\n'
            '[roughness]\nkind = "iso8608"\nroughness_class = "C"\nseed = 1\n')
SWEEP = ('name = "s"\nseed = 5\n[base]\npreset = "paper"\napproach_length_m = 2.0\n'
         'departure_length_m = 1.0\n')
VEHICLE = ("[vehicle]\nmass_kg = {m}\nstiffness_N_m = {k}\ndamping_N_s_m = {c}\n"
           "[bridge]\nspan_m = {L}\nstart_m = 0.0\n")


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    """`vbi simulate` of the paper's case on a 10 m approach: J/job.toml, J/pass_*.csv."""
    root = tmp_path_factory.mktemp("bad")
    (root / "sc.toml").write_text(SCENARIO)
    assert main(["simulate", str(root / "sc.toml"), "--out", str(root / "J")]) == 0
    return root


def _copy_job(sim, tmp_path, vehicle=None, job=None) -> Path:
    d = tmp_path / "J"
    shutil.copytree(sim / "J", d)
    if vehicle is not None:
        (d / "vehicle.toml").write_text(vehicle)
    if job is not None:
        (d / "job.toml").write_text(job)
    return d


def _refused(capsys, argv, *pieces):
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for piece in pieces:
        assert piece in err, f"{piece!r} not in {err!r}"
    return err


def _estimate(d, *extra):
    return ["estimate", "--job", d / "job.toml", "--out", d / "e", "--no-figure", "--no-rerun",
            "--serial", *extra]


# ------------------------------------------------------------------ defect 6: extreme numbers
@pytest.mark.parametrize("extra, pieces", [
    (("--bridge-mass", "1e-300"), ("--bridge-mass: mass_kg must be a finite number in [1, 1e+10] kg",)),
    (("--bridge-frequency", "1e-300"), ("--bridge-frequency: frequency_hz", "[0.01, 1000] Hz")),
    # a damping ratio of 1e-300 rounded the bridge's filter pole to 1 ("unstable or marginal
    # pole", naming neither the option nor the range)
    (("--bridge-damping", "1e-300"), ("--bridge-damping: damping_ratio must be a finite number in "
                                      "[0.0001, 0.5]; got 1e-300",)),
    (("--bridge-damping", "0.9"), ("--bridge-damping: damping_ratio", "[0.0001, 0.5]")),
    # the paper estimator's initial state: 1e300 overflowed into Gd = inf, class H and a profile
    # of 2e291 m, exit 0 (the displacement and the velocity into an unnamed "finite heights")
    (("--estimator", "paper", "--initial-roughness", "1e300"),
     ("--initial-roughness must be a finite number in [-1, 1] m; got 1e+300",)),
    (("--estimator", "paper", "--initial-displacement", "0", "1e300"),
     ("--initial-displacement: each value must be a finite number in [-1, 1] m; got 1e+300",)),
    (("--estimator", "paper", "--initial-velocity", "1e300", "0"),
     ("--initial-velocity: each value must be a finite number in [-10, 10] m/s",)),
])
def test_extreme_options_are_refused(sim, tmp_path, capsys, extra, pieces):
    d = _copy_job(sim, tmp_path)
    _refused(capsys, _estimate(d, *extra), *pieces)
    assert not (d / "e").exists()


@pytest.mark.parametrize("masses, option, piece", [
    (("1000", "1e300"), "--mass", "--mass: each mass must be a finite number in [1, 1e+07] kg; got 1e+300"),
    (("0", "1e300"), "--added-mass", "--added-mass: each mass must be a finite number in [0, 1e+07] kg"),
])
def test_extreme_masses_are_refused(sim, capsys, masses, option, piece):
    j = sim / "J"
    _refused(capsys, ["estimate", j / "pass_1.csv", j / "pass_2.csv", "--vehicle", j / "vehicle.toml",
                      option, *masses, "--out", sim / "never", "--serial"], piece)
    assert not (sim / "never").exists()


@pytest.mark.parametrize("vehicle, pieces", [
    (VEHICLE.format(m=BIG, k=5e4, c=5e3, L=25.0),
     ("vehicle.toml: [vehicle] mass_kg must be a finite number in [1, 1e+07] kg", "401 digits")),
    (VEHICLE.format(m=1000.0, k=1e-300, c=5e3, L=25.0), ("the vehicle frequency sqrt(k_v / m) / 2 pi",
                                                          "must be in [0.01, 200] Hz")),
    (VEHICLE.format(m=1000.0, k=1e300, c=5e3, L=25.0), ("[vehicle] stiffness_N_m", "(0, 1e+12] N/m")),
    (VEHICLE.format(m=1000.0, k=5e4, c=1e300, L=25.0), ("[vehicle] damping_N_s_m", "(0, 1e+09] N s/m")),
    (VEHICLE.format(m=1000.0, k=5e4, c=1e-300, L=25.0), ("the vehicle damping ratio", "must be in [0.0001, 100]")),
    (VEHICLE.format(m=1000.0, k=5e4, c=5e3, L=1e-300), ("[bridge] span_m must be a finite number in [1, 10000] m",)),
    (VEHICLE.format(m=1e-300, k=5e4, c=5e3, L=25.0), ("[vehicle] mass_kg", "got 1e-300")),
    (VEHICLE.format(m=1000.0, k=5e4, c=5e3, L=25.0) + "damping_ratio = 1e-300\n",
     ("vehicle.toml: [bridge]: damping_ratio must be a finite number in [0.0001, 0.5]",)),
    ("[vehicle]\nmass_kg = 1000.0 # \xe9\n".encode("latin-1"), ("vehicle.toml: line 3: not UTF-8 text (byte 0xe9)",)),
])
def test_bad_vehicle_files_name_the_key_and_the_range(sim, tmp_path, capsys, vehicle, pieces):
    d = _copy_job(sim, tmp_path)
    if isinstance(vehicle, bytes):
        (d / "vehicle.toml").write_bytes(vehicle.replace(b"\xe9\n", b"\n\xe9\n"))
    else:
        (d / "vehicle.toml").write_text(vehicle)
    _refused(capsys, _estimate(d), *pieces)


def test_a_job_mass_of_400_digits_is_refused(sim, tmp_path, capsys):
    d = _copy_job(sim, tmp_path, job=('vehicle = "vehicle.toml"\n[[passes]]\nfile = "pass_1.csv"\n'
                                      f'mass_kg = 1000.0\n[[passes]]\nfile = "pass_2.csv"\nmass_kg = {BIG}\n'))
    _refused(capsys, _estimate(d), "job.toml: passes[2].mass_kg must be a finite number in [1, 1e+07] kg")


@pytest.mark.parametrize("text, pieces", [
    (SCENARIO + f"[bridge]\nspan_m = {BIG}\n", ("Bridge.span_m must be a finite number in [1, 10000] m",
                                                "an integer of about 401 digits")),
    (SCENARIO.replace("approach_length_m = 10.0", f"approach_length_m = {BIG}"),
     ("Scenario.approach_length_m", "[0, 10000] m")),
    (SCENARIO.replace("seed = 1", f"seed = {BIG}"), ("[roughness]: seed must be an integer in [0, 2^63 - 1]",)),
    ('name = "r"\n[roughness]\nkind = "iso8608"\n', ("[roughness]: kind = 'iso8608': missing roughness_class",)),
    ('name = "r"\n[roughness]\nkind = "iso8608"\nroughness_class = "C"\nwavyness = 2.0\n',
     ("[roughness]: kind = 'iso8608': unknown keys ['wavyness']",)),
    ('name = "r"\n[roughness]\nkind = "harmonics"\nn = [0.1]\namplitude = [0.001]\n', ("missing phase",)),
    ('name = "r"\n[roughness]\nkind = "harmonics"\nn = [0.1]\namplitude = [{a = 1}]\nphase = [0.0]\n',
     ("amplitude must be a list of numbers",)),
    (b'name = "\xff"\n', ("sc.toml: line 1: not UTF-8 text (byte 0xff)",)),
    ("", ("sc.toml: the scenario file is empty",)),
    ("name = 3\n", ("name must be a string",)),
    ("bridge = 3\n", ("[bridge] must be a table",)),
    # the scenario's vehicle: a 400-digit integer was an OverflowError traceback in
    # scenarios/vehicles.py, k or c = 1e300 a non-finite engine state, m = 1e-300 accelerations
    # of 3e303 m/s^2; now the vehicle file's ranges (and its frequency and damping checks)
    (SCENARIO + f"[vehicle]\nmass_kg = {BIG}\n",
     ("Vehicle.mass_kg must be a finite number in [1, 1e+07] kg", "401 digits")),
    (SCENARIO + f"[vehicle]\nstiffness_N_m = {BIG}\n", ("Vehicle.stiffness_N_m", "(0, 1e+12] N/m")),
    (SCENARIO + f"[vehicle]\ndamping_N_s_m = {BIG}\n", ("Vehicle.damping_N_s_m", "(0, 1e+09] N s/m")),
    (SCENARIO + "[vehicle]\nstiffness_N_m = 1e300\n",
     ("Vehicle.stiffness_N_m must be a finite number in (0, 1e+12] N/m; got 1e+300",)),
    (SCENARIO + "[vehicle]\ndamping_N_s_m = 1e300\n",
     ("Vehicle.damping_N_s_m must be a finite number in (0, 1e+09] N s/m; got 1e+300",)),
    (SCENARIO + "[vehicle]\nmass_kg = 1e-300\n", ("Vehicle.mass_kg", "[1, 1e+07] kg; got 1e-300")),
    (SCENARIO + "[vehicle]\nmass_kg = 1e300\n", ("Vehicle.mass_kg", "[1, 1e+07] kg; got 1e+300")),
    (SCENARIO + "[vehicle]\nstiffness_N_m = 1e-9\n",
     ("[vehicle] (sprung_mass) in pass 1", "the vehicle frequency", "must be in [0.01, 200] Hz")),
    (SCENARIO + "[vehicle]\ndamping_N_s_m = 1e9\n",
     ("[vehicle] (sprung_mass) in pass 1", "the vehicle damping ratio", "must be in [0.0001, 100]")),
    (SCENARIO + f'[vehicle]\nmodel = "quarter_car"\naxle_mass_kg = {BIG}\n',
     ("QuarterCar.axle_mass_kg must be a finite number in [0.1, 1e+07] kg", "401 digits")),
    (SCENARIO + '[vehicle]\npreset = "vbi2d-two-axle"\nrear_tyre_stiffness_N_m = 1e300\n',
     ("TwoAxle.rear_tyre_stiffness_N_m must be a finite number in (0, 1e+12] N/m",)),
    (SCENARIO + '[vehicle]\nmodel = "two_axle"\nsensor_offset_m = 1e300\n',
     ("TwoAxle.sensor_offset_m", "in [-2, 2] m")),
    (SCENARIO + f'[vehicle]\nmodel = "linear"\ndof_names = ["body"]\nmass = [[{BIG}]]\n'
     'stiffness = [[0.0]]\ndamping = [[0.0]]\n[[vehicle.contacts]]\nname = "wheel"\ndof = "body"\n'
     'offset_m = 0.0\nstiffness_N_m = 5e4\n', ("LinearVehicle.mass[0][0] must be a finite number", "401 digits")),
    (SCENARIO + '[vehicle]\nmodel = "linear"\ndof_names = ["body"]\nmass = [[1000.0]]\n'
     'stiffness = [[0.0]]\ndamping = [[0.0]]\n[[vehicle.contacts]]\nname = "wheel"\ndof = "body"\n'
     'offset_m = 0.0\nstiffness_N_m = 1e300\n',
     ("LinearVehicle.contacts[0].stiffness_N_m must be a finite number in (0, 1e+12] N/m",)),
])
def test_bad_scenario_files_are_refused_by_name(tmp_path, capsys, text, pieces):
    path = tmp_path / "sc.toml"
    path.write_bytes(text) if isinstance(text, bytes) else path.write_text(text)
    _refused(capsys, ["simulate", path, "--out", tmp_path / "out"], str(path), *pieces)
    assert not (tmp_path / "out").exists()


def test_a_folder_given_as_a_file_is_said_to_be_one(sim, tmp_path, capsys):
    j = sim / "J"
    _refused(capsys, ["estimate", tmp_path, j / "pass_2.csv", "--vehicle", j / "vehicle.toml",
                      "--mass", "1000", "1100"], f"{tmp_path}: is a folder, not a pass file")
    _refused(capsys, ["estimate", j / "pass_1.csv", j / "pass_2.csv", "--vehicle", tmp_path,
                      "--mass", "1000", "1100"], f"{tmp_path}: is a folder, not a vehicle file")
    _refused(capsys, ["estimate", "--job", tmp_path], f"{tmp_path}: is a folder, not a job file")
    _refused(capsys, ["simulate", tmp_path, "--out", tmp_path / "o"], "is a folder, not a scenario file")
    _refused(capsys, ["sweep", tmp_path, "--out", tmp_path / "o"], "is a folder, not a sweep file")


def test_a_pass_file_that_is_not_utf8_names_the_file_and_line(sim, tmp_path, capsys):
    j = sim / "J"
    bad = tmp_path / "p1.csv"
    bad.write_bytes(b"t [s],acc [m/s^2]\n0,\xff\xfe\n")
    _refused(capsys, ["estimate", bad, j / "pass_2.csv", "--vehicle", j / "vehicle.toml",
                      "--mass", "1000", "1100"], f"{bad}: line 2: not UTF-8 text (byte 0xff)")


# ------------------------------------------------------------------ defects 7, 8: bounds, finite output
def test_a_scenario_too_large_for_memory_is_refused_with_the_estimate(tmp_path, capsys):
    path = tmp_path / "fs.toml"
    path.write_text(SCENARIO + "[sensor]\nsampling_rate_hz = 1e6\n")
    err = _refused(capsys, ["simulate", path, "--out", tmp_path / "out"], str(path),
                   "a run needs about", "GiB (3,700,001 samples per pass at 1e+06 Hz",
                   "above the limit of 4 GiB", "--memory-limit")
    assert "21.6 GiB" in err
    # the limit is stated and can be moved: a larger one lets the estimate through to the
    # next check (here a tiny limit refuses even the paper's case)
    _refused(capsys, ["simulate", tmp_path / "fs.toml", "--out", tmp_path / "out", "--memory-limit", "0.05"],
             "above the limit of 0.05 GiB")


@pytest.mark.parametrize("extra, piece", [
    ("[sensor]\nnoise_percent_rms = 1e300\n", "Sensor.noise_percent_rms must be a finite number in [0, 1000] %"),
    ("[[passes]]\nspeed_m_s = 1e300\n[[passes]]\nspeed_m_s = 1e300\nadded_mass_kg = 100.0\n",
     "Pass.speed_m_s must be a finite number in (0, 150] m/s"),
    ("[sensor]\nsampling_rate_hz = 2.0\n", "pass 1 would have 8 samples (3.7 s at 2 Hz"),
])
def test_no_simulated_pass_is_written_non_finite_or_unreadable(tmp_path, capsys, extra, piece):
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO + extra)
    _refused(capsys, ["simulate", path, "--out", tmp_path / "out"], piece)
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------ defect 5: what contradicts itself
def test_misaligned_passes_are_flagged_with_the_shift(sim, tmp_path, capsys):
    job = ('vehicle = "vehicle.toml"\n[[passes]]\nfile = "pass_1.csv"\nmass_kg = 1000.0\n'
           '[[passes]]\nfile = "pass_2.csv"\nmass_kg = 1100.0\nbridge_start_m = 0.3\n')
    d = _copy_job(sim, tmp_path, job=job)
    assert main([str(a) for a in _estimate(d)]) == 0
    out = capsys.readouterr().out
    assert "pass 2 lines up with pass 1 only when its positions are shifted by +0.300 m" in out
    assert "bridge_start_m" in out
    summary = json.loads((d / "e" / "summary.json").read_text())
    assert any("+0.300 m" in w for w in summary["warnings"])
    # aligned passes: no such warning
    assert main([str(a) for a in _estimate(sim / "J", "--out", tmp_path / "ok")]) == 0
    assert "lines up with" not in capsys.readouterr().out


def test_masses_that_contradict_the_vehicle_file_are_said(sim, tmp_path, capsys):
    j = sim / "J"
    assert main(["estimate", str(j / "pass_1.csv"), str(j / "pass_2.csv"), "--vehicle",
                 str(j / "vehicle.toml"), "--mass", "10000", "11000", "--out", str(tmp_path / "e"),
                 "--no-figure", "--no-rerun", "--serial"]) == 0
    out = capsys.readouterr().out
    assert "has 10000 kg, 10 times the vehicle file's m_v = 1000 kg" in out


def test_a_known_frequency_that_contradicts_the_fit_is_said(sim, tmp_path, capsys):
    d = sim / "J"
    assert main([str(a) for a in _estimate(d, "--bridge-frequency", "3.0", "--out", tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    # the paper's bridge: f1 = 2.0839 Hz (eq. 13)
    assert "the known bridge frequency 3 Hz disagrees with the passes' own fit, 2.08" in out
    assert main([str(a) for a in _estimate(d, "--bridge-frequency", "2.08", "--out", tmp_path / "b")]) == 0
    assert "disagrees with the passes' own fit" not in capsys.readouterr().out


def test_time_in_ms_without_a_unit_gets_the_likely_cause(sim, tmp_path, capsys):
    j = sim / "J"
    lines = ["t,x [m],acc [m/s^2]"] + [f"{i},{-10 + i * 0.01!r},0.0{i % 7}" for i in range(3701)]
    (tmp_path / "p1.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "p2.csv").write_text("\n".join(lines).replace(",0.0", ",0.00") + "\n")
    _refused(capsys, ["estimate", tmp_path / "p1.csv", tmp_path / "p2.csv", "--vehicle", j / "vehicle.toml",
                      "--mass", "1000", "1100", "--out", tmp_path / "e"],
             "the sampling rate is 1 Hz, implausibly low", "if the column is in ms, say 't [ms]'")


# ------------------------------------------------------------------ defects 4, 7, 9: sweep files
@pytest.mark.parametrize("text, pieces", [
    ('seed_keys = ["replicat"]\n' + SWEEP + "[axes]\nreplicate = [0, 1, 2]\n",
     ("seed_keys ['replicat'] are not parameters of this sweep's runs", "allowed: ['replicate']")),
    ('seed_keys = "replicate"\n' + SWEEP + "[axes]\nreplicate = [0, 1, 2]\n",
     ("seed_keys must be a list of parameter names", "got 'replicate'")),
    (SWEEP + "[axes]\nreplicate = { range = [0, 100000000] }\n",
     ("100,000,000 runs (replicate 100000000) exceed the limit of 200,000 runs",)),
    # a 400-digit value of a parameter: each run failed with a bare "OverflowError: int too
    # large to convert to float" (no key named); refused before any run, with the key's range
    (SWEEP + f'[axes]\n"vehicle.mass_kg" = [{BIG}]\n',
     ("parameter 'vehicle.mass_kg' must be a finite number in [1, 1e+07] kg", "401 digits")),
    (SWEEP + f'[axes]\nreplicate = [0, {BIG}]\n',
     ("parameter 'replicate' must be a number within the range of a float", "401 digits")),
    (SWEEP + "[axes]\nreplicate = { range = [0, 3000] }\nvariant = { range = [0, 3000] }\n",
     ("9,000,000 runs (replicate 3000 x variant 3000) exceed the limit",)),
    (SWEEP + f"[axes]\nreplicate = {{ range = [0, {BIG}] }}\n", ("runs (replicate", "exceed the limit")),
    (SWEEP + "[axes]\nreplicate = { range = [0, 2.7] }\n", ("axis 'replicate': range [1] must be an integer; got 2.7",)),
    (SWEEP + '[axes]\n"bridge.damping_ratio" = { geomspace = [0.0, 0.05, 3] }\n', ("must be non-zero and of one sign",)),
    (SWEEP.replace("seed = 5", f"seed = {BIG}") + "[axes]\nreplicate = [0]\n", ("sweep seed must be an integer",)),
    ('name = "../../../x"\n' + SWEEP.split("\n", 1)[1] + "[axes]\nreplicate = [0]\n", ("name must be a plain name",)),
    ('engine = "nope"\n' + SWEEP + "[axes]\nreplicate = [0, 1]\n", ("engine 'nope' does not exist; choose from reference",)),
    (SWEEP + '[[runs]]\nengine = "warp"\n', ("engine 'warp' does not exist",)),
    ("# nothing\n", ("the sweep file is empty",)),
])
def test_bad_sweep_files_are_refused_before_any_run(tmp_path, capsys, text, pieces):
    path = tmp_path / "s.toml"
    path.write_text(text)
    _refused(capsys, ["sweep", path, "--out", tmp_path / "out", "--workers", "0", "--quiet"],
             str(path), *pieces)
    assert not (tmp_path / "out").exists()
    assert not (tmp_path / "x").exists() and not (tmp_path.parent / "x").exists()


def test_sweep_options_are_checked_before_any_run(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP + "[axes]\nreplicate = [0, 1]\n")
    for extra, piece in ((("--max-runs", "-1"), "--max-runs must be an integer >= 0; got -1"),
                         (("--memory-limit", "0"), "--memory-limit must be a finite number in [0.01, 1000000] GiB"),
                         (("--workers", "-3"), "--workers must be an integer in [0, 4096]")):
        _refused(capsys, ["sweep", path, "--out", tmp_path / "out", "--quiet", *extra], piece)
        assert not (tmp_path / "out").exists()


def test_a_sweep_whose_runs_failed_exits_non_zero_with_the_count(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP + '[axes]\n"bridge.damping_ratio" = [1.5, 0.02]\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "0", "--quiet",
                 "--no-figures"]) == 1
    out = capsys.readouterr().out
    assert "1 failed in all" in out and "Bridge.damping_ratio must be a finite number in [0, 1)" in out


def test_a_corrupted_number_in_a_finished_row_is_dropped_and_run_again(tmp_path, capsys):
    from scenarios import sweeps
    path = tmp_path / "s.toml"
    path.write_text(SWEEP + "[axes]\nreplicate = [0, 1, 2]\n")
    out = tmp_path / "out"
    sweep = sweeps.load_spec(path)
    sweeps.run_sweep(sweep, out, sweeps.SerialExecutor(), progress=False)
    csv_path = out / "runs.csv"
    rows = list(csv.reader(csv_path.open()))
    col = rows[0].index("err2")
    good = rows[2][col]
    rows[2][col] = good[:3] + "x" + good[3:]
    with csv_path.open("w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(rows)
    result = sweeps.run_sweep(sweep, out, sweeps.SerialExecutor(), progress=False)
    err = capsys.readouterr().err
    assert f"{csv_path}: line 3: run {rows[2][0]}: err2 '{rows[2][col]}' is not a number" in err
    assert result.ran == 1 and len(result.rows) == 3
    again = {r["run_id"]: r for r in csv.DictReader(csv_path.open())}
    assert again[rows[2][0]]["err2"] == good          # the run done again gives the same number


@pytest.fixture(scope="module")
def finished_sweep(tmp_path_factory):
    """A finished 3-run sweep: (the sweep, its folder's runs.csv text)."""
    from scenarios import sweeps
    root = tmp_path_factory.mktemp("finished")
    (root / "s.toml").write_text(SWEEP + "[axes]\nreplicate = [0, 1, 2]\n")
    sweep = sweeps.load_spec(root / "s.toml")
    result = sweeps.run_sweep(sweep, root / "out", sweeps.SerialExecutor(), progress=False)
    assert result.failed == 0
    return sweep, (root / "out" / "runs.csv").read_text()


@pytest.mark.parametrize("column, value, why", [
    ("err2", "", "is missing in a finished run (its err2_band has a value)"),
    ("err2", "nan", "is missing in a finished run (its err2_band has a value)"),
    ("err1", "", "is missing in a finished run (its err1_band has a value)"),
    ("err2", "inf", "is not finite"),
    ("err2", "1e400", "is not finite"),
    ("err2", "-1", "is negative"),
    ("lift_off_fraction_bridge", "1.5", "is above 1"),
    ("wall_s", "-inf", "is not finite"),
])
def test_a_damaged_value_in_a_finished_row_is_dropped_and_run_again(finished_sweep, tmp_path, capsys,
                                                                      column, value, why):
    """An ok row whose err2 was blanked, nan, inf, 1e400 or -1 was kept as finished, and the
    summary averaged it (err2 -1: a mean of -4.25 %, a minimum of -100 %) or left it out while
    counting the run; now it is treated as damaged, as a non-number already was."""
    from scenarios import sweeps
    sweep, text = finished_sweep
    out = tmp_path / "out"
    out.mkdir()
    rows = list(csv.reader(text.splitlines()))
    col = rows[0].index(column)
    good = {r[0]: r[rows[0].index("err2")] for r in rows[1:]}
    rows[2][col] = value
    with (out / "runs.csv").open("w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(rows)
    (out / "sweep.json").write_text(json.dumps({"digest": sweep.digest()}))
    result = sweeps.run_sweep(sweep, out, sweeps.SerialExecutor(), progress=False)
    err = capsys.readouterr().err
    assert f"{out / 'runs.csv'}: line 3: run {rows[2][0]}: {column} {value!r} {why}" in err
    assert result.ran == 1 and len(result.rows) == 3 and result.failed == 0
    again = {r["run_id"]: r for r in csv.DictReader((out / "runs.csv").open())}
    assert {k: r["err2"] for k, r in again.items()} == good   # the run done again: the same err2
    summary = sweeps.group_summary(result.rows, [])[0]
    assert summary["err2_min_pct"] > 0


def test_a_smooth_bridge_s_finished_rows_are_kept(tmp_path, capsys):
    """err2 is NaN on a smooth bridge (no relative error) in a finished row: not damage."""
    from scenarios import sweeps
    path = tmp_path / "s.toml"
    path.write_text('name = "s"\nseed = 5\n[base]\napproach_length_m = 2.0\ndeparture_length_m = 1.0\n'
                    '[axes]\nreplicate = [0, 1]\n')       # a scenario table: smooth by default
    sweep = sweeps.load_spec(path)
    first = sweeps.run_sweep(sweep, tmp_path / "out", sweeps.SerialExecutor(), progress=False)
    assert first.failed == 0 and all(math.isnan(r["err2"]) for r in first.rows)
    again = sweeps.run_sweep(sweep, tmp_path / "out", sweeps.SerialExecutor(), progress=False)
    assert again.ran == 0 and "dropped" not in capsys.readouterr().err


def test_a_sweep_whose_executor_cannot_start_leaves_nothing(tmp_path):
    """(An unreachable --scheduler left sweep.json behind; the Dask client's 30 s timeout is too
    slow for the default run, so an executor that fails to start stands in for it.)"""
    from scenarios import sweeps

    class Unreachable(sweeps.SerialExecutor):
        def _start(self):
            raise ValueError("cannot reach the Dask scheduler at tcp://127.0.0.1:1")

    sweep = sweeps.Sweep.from_spec({"base": {"preset": "paper"}, "axes": {"replicate": [0]}})
    with pytest.raises(ValueError, match="cannot reach"):
        sweeps.run_sweep(sweep, tmp_path / "a" / "out", Unreachable(), progress=False)
    assert not (tmp_path / "a").exists()


def test_scenario_files_keep_loading(tmp_path):
    """The checks refuse what is wrong, not what is right: a saved scenario loads back equal."""
    sc = scenarios.paper("E", seed=3)
    back = scenarios.load(scenarios.save(sc, tmp_path / "p.toml"))
    assert back.to_dict() == sc.to_dict()


def test_every_vehicle_preset_and_example_stays_a_valid_scenario_file(tmp_path):
    """The vehicles' ranges refuse no vehicle the suite ships: each preset in a scenario file
    loads back equal, and the example sweep and every study's sweep build."""
    import dataclasses

    from scenarios import studies, sweeps
    from scenarios.vehicles import PRESETS, preset
    for name in PRESETS:
        sc = dataclasses.replace(scenarios.paper("C", seed=1), vehicle=preset(name))
        back = scenarios.load(scenarios.save(sc, tmp_path / f"{name}.toml"))
        assert back.to_dict() == sc.to_dict()
    import tomllib

    from scenarios.benchmark import benchmark_sweep
    assert len(sweeps.Sweep.from_spec(tomllib.loads(sweeps.EXAMPLE_TOML))) == 1000
    built = [benchmark_sweep()] + [study.build() for study in studies.STUDIES.values() if study.build]
    for sweep in built:
        if sweep.task:                       # the benchmark's cases: its stated scenarios
            continue
        for task in sweep.tasks():           # every run's scenario, as a worker builds it
            sweeps.build_scenario(task["base"], task["params"], task["seed"])


@pytest.mark.parametrize("offset, before, value, piece", [
    (176, 0x09, 0x8E, "has type 142"),         # the data type of 't' damaged: an unknown type
    (145, 0x00, 0x08, "complex values"),       # 't' flagged complex, with no imaginary part
])
def test_a_damaged_mat_file_is_refused_instead_of_crashing_the_reader(tmp_path, offset, before, value,
                                                                      piece):
    """Found by the property tests: scipy's loadmat (1.17) dereferences these in C and the
    process dies of a segmentation fault. Run in a child process, so that a crash is a failure
    of this test and not of the test run."""
    import subprocess
    import sys
    t = np.arange(40) * 1e-3
    data = bytearray(fielddata.pass_mat_bytes(t, np.sin(t), x=10 * t))
    assert data[126:128] == b"IM" and data[offset] == before
    data[offset] = value
    path = tmp_path / "damaged.mat"
    path.write_bytes(bytes(data))
    code = ("import sys\nfrom scenarios import fielddata\ntry:\n    fielddata.read_pass(sys.argv[1])\n"
            "except ValueError as exc:\n    print(exc)\n")
    proc = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True,
                          timeout=60, cwd=str(Path(__file__).resolve().parents[1]))
    assert proc.returncode == 0, f"the reader died: {proc.returncode} {proc.stderr[-300:]}"
    assert f"{path}: not a readable MATLAB .mat file (a damaged file" in proc.stdout and piece in proc.stdout


def test_a_study_with_no_finished_run_yet_draws_no_figure(tmp_path, capsys):
    """`vbi study ablation --max-runs 0` on a fresh folder divided by zero drawing its bars."""
    assert main(["study", "ablation", "--seeds", "1", "--classes", "A", "--out", str(tmp_path / "s"),
                 "--workers", "0", "--max-runs", "0", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "(no figure: no finished runs)" in out and "none (--max-runs 0)" in out
