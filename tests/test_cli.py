"""The ``vbi`` command line: outputs, JSON beside the tables, clear errors."""

import json

import pytest

from scenarios.cli import main


def test_reproduce_writes_table_json_csv_and_figures(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["reproduce", "--engine", "reference", "--classes", "A", "--out", str(out),
                 "--json", str(tmp_path / "t.json")]) == 0
    text = capsys.readouterr().out
    assert "paper err2 [%]" in text and "0.49" in text            # the paper's own column
    data = json.loads((out / "table4.json").read_text())
    row = data["table4"][0]
    assert row["class"] == "A" and row["engine"] == "reference"
    assert row["paper_err2_pct"] == 0.49
    assert 0 < row["err2_pct"] < 2.0
    assert json.loads((tmp_path / "t.json").read_text()) == data
    assert (out / "table4.csv").read_text().startswith("class,engine")
    for name in ("fig4-6_generated_profiles.png", "fig8-10_detected_reference.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_reproduce_seed_spread(tmp_path, capsys):
    assert main(["reproduce", "--engine", "reference", "--classes", "C", "--seeds", "3",
                 "--out", str(tmp_path), "--no-figures"]) == 0
    spread = json.loads((tmp_path / "table4.json").read_text())["spread"][0]
    assert spread["err2_min_pct"] <= spread["err2_mean_pct"] <= spread["err2_max_pct"]
    assert spread["seeds"] == "1-3"


@pytest.mark.parametrize("argv, message", [
    (["reproduce", "--classes", "AZ"], "--classes must be letters"),
    (["reproduce", "--engine", "warp-drive"], "engine must be one of"),
    (["crosscheck", "--scenario", "moon"], "--scenario must be among"),
    (["bench", "--repeats", "0"], "--repeats must be >= 1"),
])
def test_bad_arguments_give_clear_errors(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_unknown_command(capsys):
    assert main(["frobnicate"]) == 2
    assert "unknown command" in capsys.readouterr().err


def test_crosscheck_reference_only_json(tmp_path, capsys):
    path = tmp_path / "cc.json"
    assert main(["crosscheck", "--engine", "reference", "--scenario", "paper-C", "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    row = data["engines"][0]
    assert abs(row["f1_rel_err"]) < 1e-4 and abs(row["f2_rel_err"]) < 1e-4
