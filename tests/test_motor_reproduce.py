"""``rfpt reproduce motor`` end to end (short runs): files, metrics.json schema, report."""

import json
import math

from rfpt.cli import main


def test_reproduce_motor_writes_everything(tmp_path):
    out = tmp_path / "motor"
    assert main(["reproduce", "motor", "--out", str(out), "--seeds", "2",
                 "--duration", "3"]) == 0
    for name in ("fig8_unloaded.png", "fig9_unloaded.png", "fig10_spring.png",
                 "fig10_spring_realistic_timing.png", "timing_study.png", "report.md",
                 "metrics.json"):
        assert (out / name).stat().st_size > 0, name
    m = json.loads((out / "metrics.json").read_text())
    assert m["paper"]["unloaded"]["steady_state_max_error"] == 0.002
    assert m["paper"]["spring"]["steady_state_max_error"] == 0.003
    cases = m["cases"]
    assert {c["variant"] for c in cases} == {"exact_delay", "double_compartment",
                                             "double_compartment_aligned"}
    assert {c["load"] for c in cases} == {"none", "spring"}
    for c in cases:
        assert set(c) >= {"variant", "noise_sigma", "seed", "max_error",
                          "steady_state_max_error", "load", "timing"}
        assert c["seed"] is None or isinstance(c["seed"], int)
        assert isinstance(c["timing"], dict)
        if not c["diverged"]:
            assert math.isfinite(c["max_error"]) and c["steady_state_max_error"] <= c[
                "max_error"]
    ideal = [c for c in cases if c["group"] == "ideal"]
    assert all(c["seed"] is None and c["timing"] == {} for c in ideal)
    realistic = [c for c in cases if c["group"] == "realistic"]
    assert {c["seed"] for c in realistic} == {1, 2}
    assert all(c["timing"]["jitter"] == "uniform" for c in realistic)
    report = (out / "report.md").read_text()
    assert "≈ 0.002" in report and "≈ 0.003" in report and "B_c" in report


def test_reproduce_motor_rejects_bad_duration(tmp_path, capsys):
    assert main(["reproduce", "motor", "--out", str(tmp_path), "--duration", "0"]) == 2
    assert "--duration" in capsys.readouterr().err
