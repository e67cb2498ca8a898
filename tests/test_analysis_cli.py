"""``rfpt analyze``: JSON keys, PNG figures, bad input exits 2 naming the field."""

import json

import pytest

from rfpt.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _pngs(folder):
    files = sorted(folder.glob("*.png"))
    for f in files:
        assert f.read_bytes()[:8] == PNG_MAGIC and f.stat().st_size > 10_000
    return files


def test_analyze_filter_writes_json_and_figures(tmp_path):
    out = tmp_path / "f"
    assert main(["analyze", "filter", "--out", str(out), "--samples", "20000", "--n", "3",
                 "--tau", "2e-3"]) == 0
    data = json.loads((out / "filter.json").read_text())
    for key, kind in (("tau", float), ("n_compartments", int), ("dc_gain", float),
                      ("low_frequency_delay_s", float), ("noise_gain", float),
                      ("delay_at_omega", list)):
        assert isinstance(data[key], kind), key
    assert data["tau"] == 2e-3 and data["n_compartments"] == 3
    assert data["low_frequency_delay_s"] == pytest.approx(6e-3)
    assert data["dc_gain"] == pytest.approx(1.0)
    assert all(len(pair) == 2 for pair in data["delay_at_omega"])
    assert 12.0 in [w for w, _ in data["delay_at_omega"]]
    for s, g in data["noise_gain_by_source"].items():
        assert data["noise_gain_simulated_by_source"][s] == pytest.approx(g, rel=0.05)
    assert len(_pngs(out)) == len(data["figures"]) >= 5


@pytest.mark.parametrize("argv, field", [
    (["--tau", "-1"], "--tau"),
    (["--dt", "0"], "--dt"),
    (["--n", "0"], "--n"),
])
def test_analyze_filter_bad_input_exits_2(tmp_path, capsys, argv, field):
    assert main(["analyze", "filter", "--out", str(tmp_path), *argv]) == 2
    err = capsys.readouterr().err
    assert field in err and len(err.strip().splitlines()) == 1


def test_analyze_convergence_writes_json_and_figures(tmp_path):
    out = tmp_path / "c"
    assert main(["analyze", "convergence", "--out", str(out), "--grid", "9"]) == 0
    data = json.loads((out / "convergence.json").read_text())
    assert data["recommended_b_c_sign"] in (-1, 1)
    assert data["recommended_b_c_sign"] == -1  # van der Pol: F' = m~/m > 0
    lo, hi = data["a_c_range"]
    assert 0 < lo < hi
    assert lo <= 9e-6 <= hi  # the paper's A_c = 0.9 / K_c is inside the safe range
    assert 0.0 <= data["share_abs_g_prime_ge_1"] <= 1.0
    basin = data["basin"]
    assert len(basin["x"]) == 9 and len(basin["y"]) == 9
    assert len(basin["codes"]) == 9 and len(basin["codes"][0]) == 9
    assert data["g_prime_at_fixed_point"] == pytest.approx(0.4, abs=0.02)
    assert 0 < data["filtered_loop_spectral_radius"] < 1
    assert len(_pngs(out)) == len(data["figures"]) >= 4


def test_analyze_convergence_bad_input_exits_2(tmp_path, capsys):
    assert main(["analyze", "convergence", "--out", str(tmp_path), "--mass-error", "1.5"]) == 2
    assert "--mass-error" in capsys.readouterr().err
    assert main(["analyze", "convergence", "--out", str(tmp_path), "--scenario",
                 str(tmp_path / "missing.toml")]) == 2
    assert "missing.toml" in capsys.readouterr().err
