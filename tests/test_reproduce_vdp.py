"""``rfpt reproduce vdp`` end to end: files, shape of metrics.json, report contents."""

import json
import math

from rfpt.cli import main


def test_reproduce_vdp_writes_everything(tmp_path):
    out = tmp_path / "vdp"
    assert main(["reproduce", "vdp", "--out", str(out), "--seeds", "2"]) == 0
    for name in ("fig4_states.png", "fig5_force_error.png", "fig6_noisy.png",
                 "summary_steady_state.png", "report.md", "metrics.json"):
        assert (out / name).stat().st_size > 0, name
    m = json.loads((out / "metrics.json").read_text())
    assert m["paper"]["exact_delay"] == {"max_error": 0.274, "steady_state_max_error": 0.082}
    assert m["paper"]["double_compartment"]["steady_state_max_error"] == 0.025
    variants = {c["variant"] for c in m["cases"]}
    assert variants == {"exact_delay", "double_compartment", "double_compartment_aligned",
                        "ctc"}
    noisy = [c for c in m["cases"] if c["noise_sigma"] > 0]
    assert {c["seed"] for c in noisy} == {1, 2}
    assert all(c["seed"] is None for c in m["cases"] if c["noise_sigma"] == 0)
    for c in m["cases"]:
        assert math.isfinite(c["max_error"]) and c["steady_state_max_error"] <= c["max_error"]
    # the paper's qualitative noisy-case claim holds in the reproduction
    def med(v):
        vals = sorted(c["steady_state_max_error"] for c in noisy if c["variant"] == v)
        return vals[len(vals) // 2]
    assert med("double_compartment") < med("exact_delay")
    report = (out / "report.md").read_text()
    assert "| RFPT, double compartment (paper) | 0 |" in report and "0.082" in report


def test_reproduce_rejects_bad_seed_count(tmp_path, capsys):
    assert main(["reproduce", "vdp", "--out", str(tmp_path), "--seeds", "0"]) == 2
    assert "--seeds" in capsys.readouterr().err
