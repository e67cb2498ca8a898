"""``rfpt faults``: faults.json with the documented row keys, report.md, figures, bad input."""

from __future__ import annotations

import json

from rfpt.cli import main
from rfpt.faults._report import JSON_KEYS
from rfpt.faults._table import FLAG_WINDOW


def test_cli_writes_json_report_and_figures(tmp_path, capsys):
    out = tmp_path / "f"
    assert main(["faults", "motor_double_compartment", "--out", str(out), "--duration", "3.5",
                 "--start", "1.5", "--kinds", "nonfinite", "overrun",
                 "--variants", "double_compartment", "exact_delay"]) == 0
    assert "12 fault runs" in capsys.readouterr().out
    doc = json.loads((out / "faults.json").read_text())
    rows = doc["rows"]
    assert len(rows) == 12 and doc["definitions"]["flag_window_cycles"] == FLAG_WINDOW
    for r in rows:
        assert set(JSON_KEYS) <= set(r)
        assert isinstance(r["fault"], str) and isinstance(r["severity"], float)
        assert isinstance(r["output_finite"], bool) and isinstance(r["recovered"], bool)
        assert r["recovery_time_s"] is None or r["recovery_time_s"] >= 0.0
    assert all(r["fault_flagged"] for r in rows if r["fault"] == "nonfinite")
    md = (out / "report.md").read_text()
    assert "| fault | severity | variant |" in md and "Faults never flagged" in md
    for name in ("faults_error.png", "faults_recovery.png"):
        assert (out / name).stat().st_size > 0


def test_cli_bad_input_is_one_line(tmp_path, capsys):
    for args, needle in ((["--kinds", "smoke"], "--kinds"), (["--variants", "x"], "--variants"),
                         (["--start", "5.9"], "--start"),
                         (["--actuator-limit", "-1"], "--actuator-limit")):
        assert main(["faults", "vdp_double_compartment_noisy", "--out", str(tmp_path / "o"),
                     *args]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("rfpt: error: ") and needle in err and "\n" not in err
