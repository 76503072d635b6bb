"""Field data: `vbi simulate` -> files -> `vbi estimate`, and every input check from a bad file."""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

import scenarios
from scenarios import fielddata
from scenarios.cli import main
from scenarios.commands import estimate as estimate_cmd
from scenarios.runs import estimate_from_records


# --------------------------------------------------------------------------------------------
# the round trip on simulated passes (paper case, class C)

@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """The paper's case simulated once: the scenario, its records and `vbi simulate`'s folders."""
    import engines

    root = tmp_path_factory.mktemp("sim")
    sc = scenarios.paper("C", seed=1)
    scenarios.save(sc, root / "scenario.toml")
    records = [engines.get("reference").simulate(sc, i) for i in range(len(sc.passes))]
    return sc, records, root


def _simulate(root, fmt):
    out = root / fmt
    if not (out / "job.toml").exists():
        assert main(["simulate", str(root / "scenario.toml"), "--out", str(out), "--format", fmt,
                     "--json", str(root / f"simulate-{fmt}.json")]) == 0
    return out


def _read_profile(path):
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return data[:, 0], data[:, 1], data[:, 2], data[:, 3]


def _outputs(folder) -> list:
    """The files in ``folder`` besides vbi's manifest, which must record exactly those."""
    from scenarios.outputs import MANIFEST
    names = sorted(p.name for p in Path(folder).iterdir() if p.name != MANIFEST)
    assert sorted(json.loads((Path(folder) / MANIFEST).read_text())["files"]) == names
    return names


def _in_process_job(sc, records):
    veh = fielddata.VehicleFile(sc.vehicle.mass_kg, sc.vehicle.stiffness_N_m,
                                sc.vehicle.damping_N_s_m, sc.bridge.span_m, 0.0)
    passes = [{"t": r.t, "acc": r.acc, "x": r.x,
               "mass_kg": sc.vehicle.mass_kg + p.added_mass_kg} for r, p in zip(records, sc.passes)]
    return fielddata.from_arrays(passes, veh)


def test_simulate_writes_the_files_estimate_reads(simulated, capsys):
    sc, records, root = simulated
    out = _simulate(root, "csv")
    assert _outputs(out) == ["job.toml", "pass_1.csv", "pass_2.csv", "truth.csv", "vehicle.toml"]
    job = fielddata.read_job(out / "job.toml")
    assert [p["mass_kg"] for p in job["passes"]] == [1000.0, 1100.0]
    veh = fielddata.read_vehicle(out / "vehicle.toml")
    assert (veh.mass_kg, veh.stiffness_N_m, veh.damping_N_s_m, veh.span_m, veh.start_m) == \
        (1000.0, 5e4, 5000.0, 25.0, 0.0)
    p1 = fielddata.read_pass(out / "pass_1.csv")
    assert np.array_equal(p1.t, records[0].t) and np.array_equal(p1.acc, records[0].acc)
    assert np.array_equal(p1.position, records[0].x)          # repr floats: exact
    table = json.loads((root / "simulate-csv.json").read_text())
    assert [r["samples"] for r in table["passes"]] == [r.t.size for r in records]


def test_round_trip_equals_in_process_estimate(simulated, tmp_path, capsys):
    """simulate -> files -> `vbi estimate` gives the in-process estimate bit for bit, and that is
    the paper's known-initial-state estimate (scenarios.run's) up to the constant R(x0)."""
    sc, records, root = simulated
    out = _simulate(root, "csv")
    dest = tmp_path / "est"
    assert main(["estimate", "--job", str(out / "job.toml"), "--out", str(dest),
                 "--estimator", "paper", "--json", str(tmp_path / "copy.json")]) == 0
    x, rough, lower, upper = _read_profile(dest / "profile.csv")
    ref = estimate_cmd.estimate(_in_process_job(sc, records), "paper")
    assert np.array_equal(x, ref.x) and np.array_equal(rough, ref.roughness)
    assert np.isnan(lower).all() and np.isnan(upper).all()
    assert x[0] == 0.0 and x[-1] == 25.0 and x.size == 2501

    known = estimate_from_records(sc, records)
    on = (known.x >= 0) & (known.x <= sc.bridge.span_m)
    diff = known.roughness[on] - rough
    assert np.max(np.abs(known.x[on] - x)) < 1e-12
    assert np.ptp(diff) < 1e-12 * np.std(rough)                  # a constant offset only ...
    assert diff.mean() == pytest.approx(sc.roughness.height(-sc.approach_length_m), abs=1e-12)

    summary = json.loads((dest / "summary.json").read_text())
    assert json.loads((tmp_path / "copy.json").read_text()) == summary
    assert summary["estimator"]["name"] == "paper"
    assert summary["uncertainty"]["available"] is False and "NaN" in summary["uncertainty"]["note"]
    assert summary["iso8608"]["class"] == "C"
    assert summary["iso8608"]["class_limits_m3"] == [128e-6, 512e-6]
    assert 1.5 < summary["iso8608"]["fit"]["waviness"] < 2.5
    assert summary["band_m"] == [0.5, 10.0]
    cons = summary["consistency"]
    assert cons["bridge_term_off_to_on_ratio"] < 1e-2              # the passes agree
    assert cons["pass_pairs"][0]["acc_correlation"] > 0.99
    assert abs(cons["pass_pairs"][0]["best_shift_m"]) < 0.005
    assert (dest / "profile.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert summary["outputs"]["rerun_rrd"] == str(dest / "estimate.rrd")
    _check_recording(dest / "estimate.rrd", dest, summary, records)
    assert "ISO 8608 class" in capsys.readouterr().out


def _check_recording(rrd, dest, summary, records):
    """The estimate's recording read back: the profile, band, passes and PSD equal the files
    and the inputs they come from."""
    from viz import rerun as vr

    data = vr.read_recording(rrd)
    x, rough, lower, upper = _read_profile(dest / "profile.csv")
    prof = data["/profile/roughness"]
    assert prof["rows"] == x.size
    assert np.array_equal(prof["position"], np.rint(x * 1e3) * 1e-3)
    assert np.array_equal(prof["Scalars:scalars"], rough)
    band = np.isfinite(lower).all()
    assert ("/profile/band_lower" in data) == band and ("/profile/band_upper" in data) == band
    if band:
        assert np.array_equal(data["/profile/band_lower"]["Scalars:scalars"], lower)
        assert np.array_equal(data["/profile/band_upper"]["Scalars:scalars"], upper)
    for k, r in enumerate(records):
        acc = data[f"/passes/acceleration/pass_{k + 1}"]
        assert acc["rows"] == r.t.size
        assert np.array_equal(acc["Scalars:scalars"], r.acc)
        assert np.allclose(acc["sim_time"], r.t - r.t[0], atol=1e-9)
    iso = summary["iso8608"]
    scale = float(data["/psd"]["static"]["x_scale"][0])
    pts = np.asarray(data["/psd/estimate"]["static"]["Points2D:positions"], float).reshape(-1, 2)
    n, gd = np.array(iso["psd"]["n_cycles_m"]), np.array(iso["psd"]["gd_m3"])
    keep = (n > 0) & (gd > 0)
    assert np.allclose(10 ** (pts[:, 0] / scale), n[keep], rtol=1e-5)        # float32 points
    assert np.allclose(10 ** -pts[:, 1], gd[keep], rtol=1e-5)
    w2 = np.asarray(data["/psd/iso_w2"]["static"]["LineStrips2D:strips"], float).reshape(-1, 2)
    assert w2.shape == (2, 2)
    # the w = 2 line through Gd(n0) at n0: slope -2 decades per decade
    slope = -(w2[1, 1] - w2[0, 1]) / ((w2[1, 0] - w2[0, 0]) / scale)
    assert slope == pytest.approx(-2.0, rel=1e-5)
    text = data["/summary"]["static"]["TextDocument:text"][0]
    assert f"ISO 8608 class: **{iso['class']}**" in text
    assert data["__store__"]["application_id"] == vr.ESTIMATE_APPLICATION_ID and data["__store__"]["blueprints"] == 1


def test_mat_round_trip_matches_csv(simulated, tmp_path):
    sc, records, root = simulated
    out = _simulate(root, "mat")
    assert main(["estimate", "--job", str(out / "job.toml"), "--out", str(tmp_path / "m"),
                 "--estimator", "paper", "--no-figure", "--no-rerun"]) == 0
    ref = estimate_cmd.estimate(_in_process_job(sc, records), "paper")
    x, rough, _, _ = _read_profile(tmp_path / "m" / "profile.csv")
    assert np.array_equal(rough, ref.roughness)
    assert _outputs(tmp_path / "m") == ["profile.csv", "profile.erd", "summary.json"]


def test_robust_round_trip(simulated, tmp_path):
    sc, records, root = simulated
    out = _simulate(root, "csv")
    assert main(["estimate", "--job", str(out / "job.toml"), "--out", str(tmp_path / "r"),
                 "--no-figure"]) == 0                               # auto -> robust
    ref = estimate_cmd.estimate(_in_process_job(sc, records), "auto")
    x, rough, lower, upper = _read_profile(tmp_path / "r" / "profile.csv")
    assert np.array_equal(rough, ref.roughness) and np.array_equal(lower, ref.lower)
    assert np.all(lower <= rough) and np.all(rough <= upper)
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["estimator"]["name"] == "robust" and summary["uncertainty"]["available"]
    assert summary["estimator"]["band_limited_over_m"] == [records[0].x[0], records[0].x[-1]]
    assert summary["iso8608"]["class"] == "C"
    _check_recording(tmp_path / "r" / "estimate.rrd", tmp_path / "r", summary, records)
    # the recording's curves against the engine's truth: the bridge term the estimator removed is
    # the band-limited deck deflection under the wheel, each pass's wheel profile its contact
    # point's displacement w = u_b + R (band-limited: the unknown initial state drops out)
    from estimator import band_limit
    from viz import rerun as vr

    curves = vr.read_recording(tmp_path / "r" / "estimate.rrd")
    rel = lambda a, b: float(np.sqrt(np.mean((a - b) ** 2) / np.mean(b ** 2)))      # noqa: E731
    for k, r in enumerate(records):                   # band-limited over the whole record
        deflection = np.interp(x, r.x, band_limit(r.x, r.truth["bridge_disp"], (0.5, 10.0)))
        contact = np.interp(x, r.x, band_limit(r.x, r.truth["contact_disp"], (0.5, 10.0)))
        assert rel(curves["/curves/bridge_term"]["Scalars:scalars"], deflection) < 0.08   # 0.03-0.04
        # (1e-5 with the vehicle as stated; fitted from the passes, k_v and c_v move by ~1e-4)
        assert rel(curves[f"/curves/wheel_profile_pass_{k + 1}"]["Scalars:scalars"], contact) < 1.5e-4


def test_command_line_passes_units_and_speed_give_the_same_estimate(simulated, tmp_path):
    """Pass files in g, ms and km with a speed column instead of x, masses by --added-mass."""
    sc, records, root = simulated
    out = _simulate(root, "csv")
    for k, r in enumerate(records, 1):
        lines = ["time (ms);speed [km/h];acceleration [g]"] + [
            f"{t * 1e3!r};{36.0!r};{a / fielddata.STANDARD_GRAVITY!r}" for t, a in zip(r.t.tolist(), r.acc.tolist())]
        (tmp_path / f"p{k}.csv").write_text("\n".join(lines) + "\n")
    veh = tmp_path / "veh.toml"
    veh.write_text((out / "vehicle.toml").read_text().replace("start_m = 0.0", "start_m = 20.0"))
    assert main(["estimate", str(tmp_path / "p1.csv"), str(tmp_path / "p2.csv"), "--vehicle", str(veh),
                 "--added-mass", "0", "100", "--out", str(tmp_path / "u"), "--estimator", "paper",
                 "--no-figure"]) == 0
    ref = estimate_cmd.estimate(_in_process_job(sc, records), "paper")
    x, rough, _, _ = _read_profile(tmp_path / "u" / "profile.csv")
    assert x.size == ref.x.size
    assert np.max(np.abs(x - ref.x)) < 1e-9
    assert np.max(np.abs(rough - ref.roughness)) < 1e-9 * np.std(ref.roughness)
    units = json.loads((tmp_path / "u" / "summary.json").read_text())["passes"][0]["units"]
    assert units == {"t": "ms (header)", "acc": "g (header)", "speed": "km/h (header)"}


# --------------------------------------------------------------------------------------------
# every validation error from a small bad file: message names file, column, problem; no output

FS, V, SPAN, START = 200.0, 10.0, 5.0, 2.0       # 5 cm per sample, bridge from 2 m to 7 m


def _pass_lines(n=181, *, t=None, acc=None, x=None, header="t [s],x [m],acc [m/s^2]"):
    t = np.arange(n) / FS if t is None else np.asarray(t, float)
    x = V * t if x is None else np.asarray(x, float)
    acc = 0.3 * np.sin(2 * np.pi * 3.0 * t) if acc is None else np.asarray(acc, float)
    rows = [header] + [f"{a!r},{b!r},{c!r}" for a, b, c in zip(t.tolist(), x.tolist(), acc.tolist())]
    return "\n".join(rows) + "\n"


@pytest.fixture
def files(tmp_path):
    """A good vehicle file and two good passes; tests overwrite one with a bad file."""
    (tmp_path / "vehicle.toml").write_text(
        "[vehicle]\nmass_kg = 1000.0\nstiffness_N_m = 5.0e4\ndamping_N_s_m = 5000.0\n"
        f"[bridge]\nspan_m = {SPAN}\nstart_m = {START}\n")
    for k in (1, 2):
        (tmp_path / f"pass_{k}.csv").write_text(_pass_lines())
    return tmp_path


def _run(d, *extra, passes=("pass_1.csv", "pass_2.csv"), masses=("1000", "1100")):
    argv = ["estimate", *[str(d / p) for p in passes], "--vehicle", str(d / "vehicle.toml"),
            "--out", str(d / "out"), "--json", str(d / "out.json"), "--estimator", "paper"]
    if masses:
        argv += ["--mass", *masses]
    return main(argv + list(extra))


def _fails(d, capsys, *pieces, **kw):
    args = kw.pop("args", ())
    assert _run(d, *args, **kw) == 2
    err = capsys.readouterr().err
    for piece in pieces:
        assert piece in err, f"{piece!r} not in {err!r}"
    assert not (d / "out").exists() and not (d / "out.json").exists()
    assert not [p for p in d.rglob("*.tmp")]
    return err


def test_good_small_files_run(files, capsys):
    assert _run(files) == 0
    assert _outputs(files / "out") == ["estimate.rrd", "profile.csv", "profile.erd", "profile.png",
                                       "summary.json"]
    x, *_ = _read_profile(files / "out" / "profile.csv")
    assert x[0] == pytest.approx(0.0) and x[-1] == pytest.approx(SPAN)


def test_time_not_increasing(files, capsys):
    t = np.arange(181) / FS
    t[50] = t[49]
    (files / "pass_2.csv").write_text(_pass_lines(t=t))
    _fails(files, capsys, "pass_2.csv: column 't'", "time is not increasing", "line 52",
           f"{float(t[50])!r} s after {float(t[49])!r} s")


def test_sampling_not_uniform_unless_resample(files, capsys):
    t = np.arange(181) / FS
    t[100:] += 0.5 / FS                                # a half-step hiccup
    (files / "pass_1.csv").write_text(_pass_lines(t=t, x=V * t))
    _fails(files, capsys, "pass_1.csv: column 't'", "sampling is not uniform", "--resample")
    assert _run(files, "--resample") == 0
    info = json.loads((files / "out.json").read_text())["passes"][0]
    assert info["resampled"]["sampling_rate_hz"] == pytest.approx(FS)


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_nan_or_infinite_sample(files, capsys, bad):
    acc = 0.3 * np.sin(2 * np.pi * 3.0 * np.arange(181) / FS)
    acc[30] = bad
    (files / "pass_1.csv").write_text(_pass_lines(acc=acc))
    _fails(files, capsys, "pass_1.csv: column 'acc'", "line 32", str(bad), "must be finite")


def test_gravity_said_or_removed(files, capsys):
    acc = 9.81 + 0.3 * np.sin(2 * np.pi * 3.0 * np.arange(181) / FS)
    (files / "pass_2.csv").write_text(_pass_lines(acc=acc))
    _fails(files, capsys, "pass_2.csv: column 'acc'", "still contains gravity", "--remove-gravity")
    assert _run(files, "--remove-gravity") == 0
    info = json.loads((files / "out.json").read_text())["passes"]
    assert info[1]["gravity_removed_m_s2"] == pytest.approx(np.mean(acc))
    assert info[0]["gravity_removed_m_s2"] == 0.0


def test_gravity_is_removed_as_one_constant_for_every_pass(simulated, tmp_path):
    """The paper case's passes with gravity left in: --remove-gravity subtracts one constant (the
    mean of the passes' means), so the passes stay consistent; subtracting each pass's own mean
    (which holds its own dynamic mean) put the band err2 at 0.79 % instead of 0.05 %."""
    sc, records, root = simulated
    out = _simulate(root, "csv")
    for k in (1, 2):
        p = fielddata.read_pass(out / f"pass_{k}.csv")
        rows = ["t [s],x [m],acc [m/s^2]"] + [f"{a!r},{b!r},{c!r}" for a, b, c in zip(
            p.t.tolist(), p.position.tolist(), (p.acc + fielddata.STANDARD_GRAVITY).tolist())]
        (tmp_path / f"g{k}.csv").write_text("\n".join(rows) + "\n")
    dest = tmp_path / "est"
    assert main(["estimate", str(tmp_path / "g1.csv"), str(tmp_path / "g2.csv"), "--vehicle",
                 str(out / "vehicle.toml"), "--mass", "1000", "1100", "--remove-gravity",
                 "--out", str(dest), "--no-figure", "--no-rerun"]) == 0
    passes = json.loads((dest / "summary.json").read_text())["passes"]
    means = [float(np.mean(r.acc)) + fielddata.STANDARD_GRAVITY for r in records]
    for info in passes:
        assert info["gravity_removed_m_s2"] == pytest.approx(np.mean(means), rel=1e-12)
    from estimator import band_limit

    x, rough, _, _ = _read_profile(dest / "profile.csv")
    r0 = records[0]
    truth = np.interp(x, r0.x, band_limit(r0.x, sc.roughness.height(r0.x), (0.5, 10.0)))
    assert np.sqrt(np.mean((rough - truth) ** 2) / np.mean(truth ** 2)) < 0.005


def test_record_does_not_cover_the_bridge(files, capsys):
    t = np.arange(121) / FS                            # 0 .. 6 m: ends before 7 m
    (files / "pass_2.csv").write_text(_pass_lines(t=t))
    _fails(files, capsys, "pass_2.csv: column 'x'", "does not cover the bridge", "0 .. 5 m",
           "vehicle.toml: [bridge] start_m")


def test_passes_do_not_overlap(files, capsys):
    t = np.arange(181) / FS
    (files / "pass_2.csv").write_text(_pass_lines(t=t, x=100.0 + V * t))
    _fails(files, capsys, "do not overlap", "pass_1.csv: column 'x'", "pass_2.csv: column 'x'")


@pytest.mark.parametrize("masses, piece", [(("1100", "1000"), "pass 2"), (("1000", "1000"), "every pass")])
def test_masses_not_increasing(files, capsys, masses, piece):
    _fails(files, capsys, "--mass", "masses are not increasing", piece, masses=masses)


def test_masses_not_increasing_in_a_job_file(files, capsys):
    (files / "job.toml").write_text('vehicle = "vehicle.toml"\n[[passes]]\nfile = "pass_1.csv"\n'
                                    'mass_kg = 1200.0\n[[passes]]\nfile = "pass_2.csv"\nadded_mass_kg = 100.0\n')
    assert main(["estimate", "--job", str(files / "job.toml"), "--out", str(files / "out")]) == 2
    err = capsys.readouterr().err
    assert "job.toml: passes[].mass_kg" in err and "not increasing" in err and "pass_2.csv" in err
    assert not (files / "out").exists()


def test_sampling_rate_too_low_for_the_band(files, capsys):
    _fails(files, capsys, "pass_1.csv: column 't'", "200 Hz", "too low for the roughness band",
           "0.1-10 m", args=("--band", "0.1", "10"))


@pytest.mark.parametrize("text, pieces", [
    ("t [s],acc [m/s^2]\n" + "0.0,1.0\n" * 3, ["pass_1.csv: column 't'", "only 3 samples"]),
    ("time [s],accel [m/s^2]\n0.0,1.0\n", ["pass_1.csv", "no 'acc' column", "'accel [m/s^2]'"]),
    ("t [s],acc [m/s^2]\n0.0,1.0\n0.005,oops\n", ["pass_1.csv: column 'acc'", "line 3", "'oops' is not a number"]),
    ("t [s],acc [m/s^2]\n0.0,1.0\n0.005\n", ["pass_1.csv: line 3", "1 cells"]),
    ("t [s],acc [furlong/fortnight^2]\n0.0,1.0\n", ["pass_1.csv: column 'acc'", "unknown unit 'furlong"]),
    ("# nothing here\n", ["pass_1.csv", "no header"]),
])
def test_malformed_csv(files, capsys, text, pieces):
    (files / "pass_1.csv").write_text(text)
    _fails(files, capsys, *pieces)


def test_position_not_increasing_and_no_speed(files, capsys):
    t = np.arange(181) / FS
    x = V * t
    x[60] = x[59]
    (files / "pass_1.csv").write_text(_pass_lines(x=x))
    _fails(files, capsys, "pass_1.csv: column 'x'", "position is not increasing", "line 62",
           f"({float(x[60])!r} m after {float(x[59])!r} m)")
    (files / "pass_1.csv").write_text("t [s],acc [m/s^2]\n" + "".join(
        f"{a!r},0.0\n" for a in t.tolist()))
    _fails(files, capsys, "pass_1.csv", "no 'x' or 'speed' column", "--speed")
    assert _run(files, "--speed", str(V)) == 0


def test_unit_conflict_between_header_and_option(files, capsys):
    _fails(files, capsys, "pass_1.csv: column 'acc'", "header states unit 'm/s^2'", "--acc-unit says 'g'",
           args=("--acc-unit", "g"))


def test_paper_estimator_needs_equal_speeds(files, capsys):
    t = np.arange(181) / FS
    (files / "pass_2.csv").write_text(_pass_lines(t=t, x=1.05 * V * t))
    _fails(files, capsys, "pass_2.csv: column 'x'", "drift", "same positions")


def test_bad_mat_files(files, capsys):
    t = np.arange(181) / FS
    (files / "pass_1.mat").write_bytes(fielddata.pass_mat_bytes(t, 0.1 * t, x=V * t))
    (files / "pass_2.mat").write_bytes(fielddata.pass_mat_bytes(t, 0.1 * t, x=V * t))
    assert _run(files, passes=("pass_1.mat", "pass_2.mat")) == 0
    shutil.rmtree(files / "out")
    (files / "out.json").unlink()
    _fails(files, capsys, "pass_1.mat", "no variable 'a'", "--mat-acc", "t, x",
           passes=("pass_1.mat", "pass_2.mat"), args=("--mat-acc", "a"))
    acc = 0.1 * t
    acc[7] = np.nan
    (files / "pass_2.mat").write_bytes(fielddata.pass_mat_bytes(t, acc, x=V * t))
    _fails(files, capsys, "pass_2.mat: variable 'acc'", "element 8", "nan",
           passes=("pass_1.mat", "pass_2.mat"))
    (files / "pass_2.mat").write_text("not a mat file")
    _fails(files, capsys, "pass_2.mat", "not a readable MATLAB", passes=("pass_1.mat", "pass_2.mat"))


@pytest.mark.parametrize("text, pieces", [
    ("[vehicle]\nmass_kg = 1000.0\nstiffness_N_m = 5e4\n[bridge]\nspan_m = 5.0\nstart_m = 2.0\n",
     ["vehicle.toml", "[vehicle] damping_N_s_m is missing"]),
    ("[vehicle]\nmass_kg = 1000.0\nstiffness_N_m = -5e4\ndamping_N_s_m = 5e3\n[bridge]\nspan_m = 5.0\nstart_m = 2.0\n",
     ["vehicle.toml", "[vehicle] stiffness_N_m must be a finite number in (0, 1e+12] N/m"]),
    ("[vehicle]\nmass_kg = 1000.0\nstiffness_N_m = 5e4\ndamping_N_s_m = 5e3\nwheels = 4\n[bridge]\nspan_m = 5.0\nstart_m = 2.0\n",
     ["vehicle.toml", "unknown keys ['wheels']"]),
    ("[vehicle\n", ["vehicle.toml", "not valid TOML"]),
])
def test_bad_vehicle_file(files, capsys, text, pieces):
    (files / "vehicle.toml").write_text(text)
    _fails(files, capsys, *pieces)


def test_bad_job_file(files, capsys):
    (files / "job.toml").write_text('vehicle = "vehicle.toml"\n[[passes]]\nfile = "pass_1.csv"\n'
                                    'mass_kg = 1000.0\nlane = 2\n')
    assert main(["estimate", "--job", str(files / "job.toml"), "--out", str(files / "out")]) == 2
    err = capsys.readouterr().err
    assert "job.toml: passes[1]: unknown keys ['lane']" in err
    assert main(["estimate", "--out", str(files / "out")]) == 2
    assert "no pass files" in capsys.readouterr().err
    assert _run(files, masses=()) == 2
    assert "no pass masses" in capsys.readouterr().err
    assert _run(files, masses=("1000",)) == 2
    assert "--mass: 1 values for 2 pass files" in capsys.readouterr().err
    assert not (files / "out").exists()


def test_write_files_is_all_or_nothing(tmp_path):
    def broken(path):
        path.write_text("half")
        raise RuntimeError("disk full")

    target = tmp_path / "new" / "deeper"
    with pytest.raises(RuntimeError, match="disk full"):
        fielddata.write_files({target / "a.csv": "x\n", target / "b.png": b"\x89PNG", target / "c.rrd": broken})
    assert not (tmp_path / "new").exists()                      # the folders it made are gone too
    written = fielddata.write_files({target / "a.csv": "x\n", target / "c.rrd": lambda p: p.write_text("ok")})
    assert [p.name for p in written] == ["a.csv", "c.rrd"]
    assert (target / "c.rrd").read_text() == "ok"
    assert (target / "a.csv").stat().st_mode & 0o777 == 0o666 & ~_umask()


def test_write_files_undoes_its_renames(tmp_path, monkeypatch):
    """A rename that fails part-way (here the third of three) leaves the folder as it was: the
    files replaced before it are back, the new ones gone; a destination that is a folder fails
    before anything is written (`--json` naming a folder wrote every other output)."""
    import os

    (tmp_path / "a.csv").write_text("old a")
    (tmp_path / "b.png").write_text("old b")
    real = os.replace
    calls = []

    def flaky(src, dst):
        calls.append(dst)
        if str(dst).endswith("c.rrd"):
            raise OSError("no space left on device")
        return real(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(OSError, match="no space"):
        fielddata.write_files({tmp_path / "a.csv": "new a", tmp_path / "b.png": "new b",
                               tmp_path / "c.rrd": "new c"})
    monkeypatch.setattr(os, "replace", real)
    assert (tmp_path / "a.csv").read_text() == "old a" and (tmp_path / "b.png").read_text() == "old b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "b.png"]
    (tmp_path / "j").mkdir()
    with pytest.raises(IsADirectoryError, match="is a folder"):
        fielddata.write_files({tmp_path / "a.csv": "new a", tmp_path / "j": "{}"})
    assert (tmp_path / "a.csv").read_text() == "old a"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "b.png", "j"]


def _umask():
    import os
    mask = os.umask(0)
    os.umask(mask)
    return mask


# --------------------------------------------------------------------------------------------
# the figure and the recording from helper processes: the same files as in this process

def test_forked_outputs_equal_the_serial_ones(simulated, tmp_path):
    """`vbi estimate` (a fresh one-thread process, so its helpers fork on Linux) and `vbi
    estimate --serial` write the same profile, figure and summary, and recordings that Rerun's
    own comparison finds equal."""
    import subprocess
    import sys

    from viz import rerun as vr

    sc, records, root = simulated
    out = _simulate(root, "csv")
    dirs = {}
    for mode in ("default", "serial"):
        dest = tmp_path / mode
        cmd = [sys.executable, "-m", "scenarios.cli", "estimate", "--job", str(out / "job.toml"),
               "--out", str(dest), "--estimator", "paper"] + (["--serial"] if mode == "serial" else [])
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
        dirs[mode] = dest
    drawn = json.loads((dirs["default"] / "summary.json").read_text())["outputs"]["drawn_by"]
    if sys.platform.startswith("linux"):
        assert drawn == {"figure_png": "forked", "rerun_rrd": "forked"}
    for name in ("profile.csv", "profile.png"):
        assert (dirs["default"] / name).read_bytes() == (dirs["serial"] / name).read_bytes(), name
    a, b = (json.loads((d / "summary.json").read_text()) for d in dirs.values())
    for d in (a, b):
        d.pop("outputs")
    assert a == b
    cmp = subprocess.run(vr.rerun_executable() + ["rrd", "compare", str(dirs["default"] / "estimate.rrd"),
                                                  str(dirs["serial"] / "estimate.rrd")],
                         capture_output=True, text=True, timeout=120)
    assert cmp.returncode == 0, cmp.stdout + cmp.stderr


def test_a_failing_helper_leaves_no_output(simulated, tmp_path):
    """The figure fails in the (forked) helper: the command fails, names the output and the
    helper's error, and writes nothing."""
    import subprocess
    import sys
    import textwrap

    sc, records, root = simulated
    out = _simulate(root, "csv")
    dest = tmp_path / "fail"
    script = textwrap.dedent(f"""
        import sys
        from scenarios.commands import estimate
        def broken(result, title):
            raise OSError("disk of figures is full")
        estimate.figure_png = broken
        from scenarios.cli import main
        sys.exit(main(["estimate", "--job", {str(out / "job.toml")!r}, "--out", {str(dest)!r},
                       "--estimator", "paper"]))
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0
    assert "profile.png failed (nothing was written)" in proc.stderr
    assert "OSError: disk of figures is full" in proc.stderr
    if sys.platform.startswith("linux"):
        assert "in the helper process" in proc.stderr
    assert not dest.exists()


# --------------------------------------------------------------------------------------------
# a noisy sensor, and a bridge whose properties are known

@pytest.fixture(scope="module")
def noisy(tmp_path_factory):
    """The paper's case read by a sensor with 1 % RMS white noise, through `vbi simulate`."""
    import dataclasses

    root = tmp_path_factory.mktemp("noisy")
    sc = scenarios.paper("C", seed=1)
    sc = dataclasses.replace(sc, sensor=dataclasses.replace(sc.sensor, noise_percent_rms=1.0, seed=3))
    scenarios.save(sc, root / "scenario.toml")
    assert main(["simulate", str(root / "scenario.toml"), "--out", str(root / "passes")]) == 0
    return sc, root


def test_simulate_writes_the_sensors_reading(noisy):
    """`vbi simulate` applies the scenario's sensor model: the pass file differs from the
    engine's clean acceleration by white noise of 1 % of its RMS."""
    import engines

    sc, root = noisy
    for k in range(len(sc.passes)):
        clean = engines.get("reference").simulate(sc, k).acc
        p = fielddata.read_pass(root / "passes" / f"pass_{k + 1}.csv")
        noise = p.acc - clean
        ratio = np.std(noise) / np.sqrt(np.mean(clean ** 2))
        assert ratio == pytest.approx(0.01, rel=0.03)
        assert abs(np.corrcoef(noise[1:], noise[:-1])[0, 1]) < 0.05          # white


def _band_err2(dest, root):
    """Band-limited err2 of an estimate against `vbi simulate`'s truth.csv (over the bridge)."""
    from estimator import band_limit

    x, rough, _, _ = _read_profile(dest / "profile.csv")
    truth = np.loadtxt(root / "passes" / "truth.csv", delimiter=",", skiprows=1)
    ref = np.interp(x, truth[:, 0], band_limit(truth[:, 0], truth[:, 1], (0.5, 10.0)))
    return float(np.sqrt(np.mean((rough - ref) ** 2) / np.mean(ref ** 2)))


def test_known_bridge_properties_improve_a_noisy_estimate(noisy, tmp_path):
    """With 1 % noise the bridge term cannot be identified from two passes (it is shrunk away);
    given the bridge's f1 (eq. 13), damping and mass, by options or in the vehicle file, the
    robust estimator removes it and the estimate is several times closer to the truth."""
    sc, root = noisy
    b = sc.bridge
    f1 = math.pi / (2 * b.span_m ** 2) * math.sqrt(b.flexural_rigidity_N_m2 / b.mass_per_length_kg_m)
    mass = b.mass_per_length_kg_m * b.span_m
    job = str(root / "passes" / "job.toml")
    assert main(["estimate", "--job", job, "--out", str(tmp_path / "unknown"), "--no-figure",
                 "--no-rerun"]) == 0
    assert main(["estimate", "--job", job, "--out", str(tmp_path / "known"), "--no-figure",
                 "--no-rerun", "--bridge-frequency", repr(f1), "--bridge-damping",
                 repr(b.damping_ratio), "--bridge-mass", repr(mass)]) == 0
    unknown, known = (_band_err2(tmp_path / d, root) for d in ("unknown", "known"))
    assert known < 0.5 * unknown and known < 0.01                 # measured 0.25 % vs 2.1 %
    summary = json.loads((tmp_path / "known" / "summary.json").read_text())
    assert summary["vehicle"]["bridge_known"] == {"frequency_hz": f1, "damping_ratio": b.damping_ratio,
                                                  "mass_kg": mass}
    assert summary["estimator"]["bridge"]["searched"] == "none"
    # the same from the vehicle file's [bridge] table
    text = (root / "passes" / "vehicle.toml").read_text()
    veh = tmp_path / "vehicle.toml"
    veh.write_text(text.replace("[bridge]\n", f"[bridge]\nfrequency_hz = {f1!r}\ndamping_ratio = "
                                              f"{b.damping_ratio!r}\nmass_kg = {mass!r}\n"))
    job_text = (root / "passes" / "job.toml").read_text()
    (tmp_path / "job.toml").write_text(job_text.replace('vehicle = "vehicle.toml"',
                                                        f'vehicle = {str(veh)!r}').replace(
        'file = "', f'file = "{root / "passes"}/'))
    assert main(["estimate", "--job", str(tmp_path / "job.toml"), "--out", str(tmp_path / "file"),
                 "--no-figure", "--no-rerun"]) == 0
    assert (tmp_path / "file" / "profile.csv").read_bytes() == \
        (tmp_path / "known" / "profile.csv").read_bytes()


def test_bad_known_bridge_properties(files, capsys):
    for args, pieces in ((("--bridge-damping", "1.5"), ("--bridge-damping", "damping_ratio", "in [0.0001, 0.5]")),
                         (("--bridge-frequency", "-2"), ("--bridge-frequency", "frequency_hz", "in [0.01, 1000] Hz")),
                         (("--bridge-mass", "nan"), ("--bridge-mass", "finite"))):
        _fails(files, capsys, *pieces, args=args)
    text = (files / "vehicle.toml").read_text()
    (files / "vehicle.toml").write_text(text.replace("[bridge]\n", "[bridge]\nfrequency_hz = 0.0\n"))
    _fails(files, capsys, "vehicle.toml", "[bridge]", "frequency_hz", "in [0.01, 1000] Hz")
    (files / "vehicle.toml").write_text(text.replace("[bridge]\n", "[bridge]\nmass = 1.0\n"))
    _fails(files, capsys, "vehicle.toml", "mass")


# --------------------------------------------------------------------------------------------
# what the checks let through is said; misuse of options is refused by name

def test_warnings_for_assumed_units_offsets_and_a_repeated_record(files, capsys):
    (files / "pass_1.csv").write_text(_pass_lines(header="t,x,acc"))
    acc = 0.8 + 0.3 * np.sin(2 * np.pi * 3.0 * np.arange(181) / FS)     # an offset of 0.8 m/s^2
    (files / "pass_2.csv").write_text(_pass_lines(acc=acc))
    assert _run(files) == 0
    out = capsys.readouterr().out
    assert "pass_1.csv: no units stated, so SI assumed: t in s, acc in m/s^2, x in m" in out
    assert "pass_2.csv: column 'acc': the mean acceleration is 0.8" in out
    (files / "pass_2.csv").write_text(_pass_lines(header="t,x,acc"))
    assert _run(files) == 0
    assert "hold the same acceleration record" in capsys.readouterr().out


def test_options_are_refused_by_name(files, capsys):
    _fails(files, capsys, "--added-mass", "in [0, 1e+07] kg", masses=None, args=("--added-mass", "-10", "100"))
    _fails(files, capsys, "--band", "0 < shortest < longest", args=("--band", "10", "0.5"))
    _fails(files, capsys, "--bridge-frequency", "Nyquist", "100 Hz", args=("--bridge-frequency", "150"))
    (files / "out").write_text("a file")
    assert _run(files) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "exists and is not a folder" in err
    assert (files / "out").read_text() == "a file"


def test_robust_warnings_and_simulate_orders_the_job(simulated, tmp_path, capsys):
    """A known mass that contradicts a significant fit is said; a record that starts inside the
    settling length is said; `vbi simulate` of a heaviest-first scenario writes a job that
    `vbi estimate` accepts (lightest first)."""
    import dataclasses

    sc, records, root = simulated
    out = _simulate(root, "csv")
    assert main(["estimate", "--job", str(out / "job.toml"), "--out", str(tmp_path / "m"),
                 "--no-figure", "--no-rerun", "--bridge-mass", "1e9"]) == 0
    assert "disagrees with the passes' fit" in capsys.readouterr().out
    late = dataclasses.replace(sc, approach_length_m=1.0,
                               passes=(scenarios.Pass(10.0, 100.0), scenarios.Pass(10.0, 0.0)))
    scenarios.save(late, tmp_path / "late.toml")
    assert main(["simulate", str(tmp_path / "late.toml"), "--out", str(tmp_path / "late")]) == 0
    job = fielddata.read_job(tmp_path / "late" / "job.toml")
    assert [p["file"].name for p in job["passes"]] == ["pass_2.csv", "pass_1.csv"]
    assert [p["mass_kg"] for p in job["passes"]] == [1000.0, 1100.0]
    capsys.readouterr()
    assert main(["estimate", "--job", str(tmp_path / "late" / "job.toml"), "--out",
                 str(tmp_path / "e"), "--no-figure", "--no-rerun"]) == 0
    assert "less than the estimator's settling length 3 m" in capsys.readouterr().out


def test_decimal_comma_and_an_unused_speed_are_said(files, capsys):
    (files / "pass_1.csv").write_text("t;x;acc\n" + "".join(
        f"{k / FS:.4f};{V * k / FS:.4f};0,1\n".replace(".", ",", 2) for k in range(181)))
    _fails(files, capsys, "pass_1.csv", "line 2", "a decimal comma?")
    (files / "pass_1.csv").write_text(_pass_lines())
    assert _run(files, "--speed", "12") == 0
    assert "the speed 12 m/s given for it (--speed or speed_m_s) is not used" in capsys.readouterr().out
