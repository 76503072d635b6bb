"""Field data from vehicles with axles: vehicle files that describe any model, pass files with
one column per accelerometer, and `vbi estimate` reading the whole vehicle."""

import dataclasses
import json

import numpy as np
import pytest

import scenarios
from scenarios import fielddata
from scenarios.cli import main
from scenarios.vehicles import preset


@pytest.fixture(scope="module")
def golden(tmp_path_factory):
    """The golden car (body and axle accelerometers) on the paper's case, noise-free, written
    by `vbi simulate` as CSV and as .mat."""
    root = tmp_path_factory.mktemp("golden")
    sc = dataclasses.replace(scenarios.paper("C", seed=1), vehicle=preset("golden-car"),
                             name="golden")
    scenarios.save(sc, root / "golden.toml")
    for fmt in ("csv", "mat"):
        assert main(["simulate", str(root / "golden.toml"), "--out", str(root / fmt),
                     "--format", fmt]) == 0
    return sc, root




@pytest.mark.parametrize("fmt", ["csv", "mat"])
def test_simulate_writes_every_channel_and_the_model(golden, fmt):
    sc, root = golden
    veh = fielddata.read_vehicle(root / fmt / "vehicle.toml")
    assert veh.model == sc.vehicle                           # the model round-trips
    assert veh.mass_kg == pytest.approx(1150.0)              # the total, body and axle
    assert (veh.stiffness_N_m, veh.damping_N_s_m) == (63300.0, 6000.0)   # the sprung reading
    assert veh.channel_names == ("body", "axle")
    p = fielddata.read_pass(root / fmt / f"pass_1.{fmt}", channels=veh.channel_names)
    assert set(p.channels) == {"axle"}
    import engines
    rec = engines.get("reference").simulate(sc, 0)
    np.testing.assert_array_equal(p.readings(veh.channel_names)["axle"], rec.channels["axle"])
    np.testing.assert_array_equal(p.acc, rec.channels["body"])


def test_estimate_reads_the_whole_vehicle(golden, capsys):
    # issue 14's target through files: band err2 <= 0.5 % noise-free with body and axle channels
    sc, root = golden
    out = root / "est"
    assert main(["estimate", "--job", str(root / "csv" / "job.toml"), "--out", str(out),
                 "--no-figure", "--no-rerun"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["estimator"]["vehicle_reading"] == "linear"
    assert summary["estimator"]["vehicle"]["entries"] == [[0, 0], [1, 0]]
    assert main(["score", str(out), str(root / "golden.toml"), "--json", str(root / "score.json")]) == 0
    score = json.loads((root / "score.json").read_text())
    assert score["span"]["err2"] < 0.005, score["span"]


def test_body_channel_alone_is_the_sprung_mass_reading_and_said(golden, capsys, tmp_path):
    sc, root = golden
    files = []
    for k in (1, 2):
        lines = (root / "csv" / f"pass_{k}.csv").read_text().splitlines()
        body_only = [ln if ln.startswith("#") else ",".join(ln.split(",")[:3]) for ln in lines]
        path = tmp_path / f"body_{k}.csv"
        path.write_text("\n".join(body_only) + "\n")
        files.append(str(path))
    assert main(["estimate", *files, "--vehicle", str(root / "csv" / "vehicle.toml"),
                 "--mass", "1150", "1250", "--out", str(tmp_path / "o"), "--no-figure",
                 "--no-rerun"]) == 0
    said = capsys.readouterr()
    assert "lack the quarter_car vehicle's channels ['axle']" in said.out + said.err
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["estimator"]["vehicle_reading"] == "sprung_mass"


def test_channel_columns_by_name_any_case_and_unit(tmp_path):
    # the body's channel named instead of acc, the axle's in g, header names in any case
    t = np.arange(200) / 1000.0
    body, axle = 0.1 * np.sin(20 * t), 2.0 * np.cos(90 * t)
    text = "t [s],x [m],Body [m/s^2],AXLE [g]\n" + "".join(
        f"{a!r},{10 * a - 1!r},{b!r},{c / fielddata.STANDARD_GRAVITY!r}\n"
        for a, b, c in zip(t.tolist(), body.tolist(), axle.tolist()))
    path = tmp_path / "p.csv"
    path.write_text(text)
    p = fielddata.read_pass(path, channels=("body", "axle"))
    np.testing.assert_allclose(p.acc, body, rtol=0, atol=1e-15)
    np.testing.assert_allclose(p.channels["axle"], axle, rtol=1e-14, atol=1e-15)
    # without the vehicle's channel names the extra columns are ignored, and acc is required
    with pytest.raises(ValueError, match="no 'acc' column"):
        fielddata.read_pass(path)


def test_channel_errors_name_the_file_and_column(tmp_path):
    t = np.arange(100) / 1000.0
    rows = "".join(f"{a!r},0.0,{'nan' if i == 7 else '0.5'}\n" for i, a in enumerate(t.tolist()))
    path = tmp_path / "bad.csv"
    path.write_text("t [s],acc [m/s^2],axle [furlong]\n" + rows)
    with pytest.raises(ValueError, match=r"bad.csv: column 'axle': unknown unit 'furlong'"):
        fielddata.read_pass(path, channels=("body", "axle"))
    path.write_text("t [s],acc [m/s^2],axle [m/s^2]\n" + rows)
    with pytest.raises(ValueError, match=r"bad.csv: column 'axle': line 9: the sample is nan"):
        fielddata.read_pass(path, channels=("body", "axle"))
    path.write_text("t [s],acc [m/s^2],axle [m/s^2]\n" + "".join(f"{a!r},0.0,9.81\n" for a in t.tolist()))
    with pytest.raises(ValueError, match=r"column 'axle': the mean acceleration is 9.81"):
        fielddata.read_pass(path, channels=("body", "axle"))
    p = fielddata.read_pass(path, fielddata.ReadOptions(remove_gravity=True), channels=("body", "axle"))
    np.testing.assert_allclose(p.channels["axle"], 0.0, atol=1e-12)


def test_vehicle_file_models_are_checked(tmp_path):
    path = tmp_path / "v.toml"
    path.write_text('[vehicle]\nmodel = "quarter_car"\nbody_mass_kg = 1000.0\nwheels = 4\n'
                    '[bridge]\nspan_m = 25.0\nstart_m = 0.0\n')
    with pytest.raises(ValueError, match=r"v.toml: \[vehicle\] \(quarter_car\): unknown keys \['wheels'\]"):
        fielddata.read_vehicle(path)
    path.write_text('[vehicle]\npreset = "golden-car"\n[bridge]\nspan_m = 25.0\nstart_m = 0.0\n')
    veh = fielddata.read_vehicle(path)
    assert veh.model == preset("golden-car") and veh.unsprung_mass_kg == pytest.approx(150.0)
    path.write_text('[vehicle]\npreset = "no-such-car"\n[bridge]\nspan_m = 25.0\nstart_m = 0.0\n')
    with pytest.raises(ValueError, match="v.toml: vehicle preset must be one of"):
        fielddata.read_vehicle(path)
