"""Scenario files: shipped ones load and run; bad input fails naming the field and value."""

import subprocess
import sys
import tomllib

import pytest

import rfpt
from rfpt.cli import main
from rfpt.experiments import (
    SCENARIO_DIR,
    ScenarioError,
    load_scenario,
    scenario_from_dict,
    shipped_scenarios,
)


def base_doc():
    return tomllib.loads((SCENARIO_DIR / "vdp_double_compartment_noisy.toml").read_text())


def test_every_shipped_scenario_loads():
    names = shipped_scenarios()
    assert "vdp_double_compartment_noisy" in names and "vdp_exact_delay" in names
    for name in names:
        sc = load_scenario(name)
        assert sc.name == name and sc.duration > 0


def test_paper_values_come_through():
    sc = load_scenario("vdp_double_compartment_noisy")
    c = sc.controller
    assert (c.lambda_, c.k_c, c.b_c, c.a_c, c.dt, c.tau) == (16.0, 1e5, -1.0, 9e-6, 1e-3, 1e-3)
    assert sc.sensor.noise_sigma == 5e-4
    assert sc.plant.info == {"k": 150.0, "a": 1.2, "b1": 1.5, "b2": 2.5, "m": 1.5}


def _set(doc, path, value):
    node = doc
    *head, last = path.split(".")
    for h in head:
        node = node[h]
    if value is KeyError:
        del node[last]
    else:
        node[last] = value
    return doc


@pytest.mark.parametrize("path,value,needle", [
    ("controller.tau", 0.0, "controller.tau: must be a finite number > 0, got 0.0"),
    ("controller.tau", -1e-3, "controller.tau: must be a finite number > 0, got -0.001"),
    ("controller.lambda", 0, "controller.lambda: must be a finite number > 0, got 0"),
    ("controller.lambda", -3.0, "controller.lambda: must be a finite number > 0, got -3.0"),
    ("controller.dt", 0.0, "controller.dt: must be a finite number > 0, got 0.0"),
    ("trajectory.amplitude", "big", "trajectory.amplitude: must be a finite number, got 'big'"),
    ("trajectory.omega", True, "trajectory.omega: must be a finite number, got True"),
    ("controller.b_c", 0.5, "controller.b_c: must be -1 or +1, got 0.5"),
    ("controller.variant", "magic", "controller.variant: must be one of"),
    ("plant.kind", "pendulum", "plant.kind: must be one of"),
    ("plant", KeyError, "plant: missing table [plant]"),
    ("controller.k_c", KeyError, "controller.k_c: missing (required)"),
    ("sensor.noise_sigma", -1.0, "sensor.noise_sigma: must be a finite number >= 0, got -1.0"),
    ("controller.tua", 0.001, "controller.tua: unknown key (value 0.001)"),
    ("colour", "red", "colour: unknown key (value 'red')"),
    ("controller.model.m", 0.0, "controller.model.m: must be a finite number > 0, got 0.0"),
    ("seed", -1, "seed: must be an integer in 0..4294967295, got -1"),
    ("duration", float("nan"), "duration: must be a finite number > 0, got nan"),
    ("duration", 1.797693134862316e305, "duration: must be at most 9.01e+15 control periods "
     "(9.01e+12 s), got 1.797693134862316e+305"),  # found by the scenario fuzzer
])
def test_bad_field_is_named_with_its_value(path, value, needle):
    doc = _set(base_doc(), path, value)
    with pytest.raises(ScenarioError) as exc:
        scenario_from_dict(doc)
    msg = str(exc.value)
    assert needle in msg
    assert "\n" not in msg


def test_overrides_and_validation():
    sc = load_scenario("vdp_exact_delay").with_overrides({"controller.tau": 2e-3,
                                                          "sensor.noise_sigma": 1e-4})
    assert sc.controller.tau == 2e-3 and sc.sensor.noise_sigma == 1e-4
    with pytest.raises(ScenarioError, match="controller.tau"):
        sc.with_overrides({"controller.tau": -1.0})


def _write(tmp_path, doc_text):
    p = tmp_path / "s.toml"
    p.write_text(doc_text)
    return str(p)


def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys):
    text = (SCENARIO_DIR / "vdp_exact_delay.toml").read_text().replace(
        "tau = 0.001 ", "tau = -0.001 ")
    code = main(["run", _write(tmp_path, text), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.count("\n") == 0 and "controller.tau" in err and "-0.001" in err


def test_cli_missing_file_and_invalid_toml(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml"), "--out", str(tmp_path)]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(["run", _write(tmp_path, "x = [1,"), "--out", str(tmp_path)]) == 2
    assert "not valid TOML" in capsys.readouterr().err


def test_cli_run_writes_series_metrics_figure(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "rfpt.cli", "run", "vdp_exact_delay",
                           "--out", str(out), "--format", "csv"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert (out / "vdp_exact_delay.csv").stat().st_size > 1000
    assert (out / "vdp_exact_delay.png").exists()
    import json

    m = json.loads((out / "metrics.json").read_text())
    assert m["steady_state_max_error"] < m["max_error"]


def test_package_exports():
    assert rfpt.load_scenario is load_scenario
