"""A scenario names code that runs (a Python plant or model, an FMU): it is imported or opened
only after every other field validated (rfpt.experiments._scenario.scenario_from_dict)."""

from __future__ import annotations

import sys
import tomllib

import pytest
import tomli_w

from rfpt.cli import main
from rfpt.experiments import load_scenario
from rfpt.experiments._scenario import SCENARIO_DIR

SNEAKY = '''
from pathlib import Path
Path(__file__).with_name("imported.flag").write_text("the module ran")
print("sneaky module imported")


def rhs(t, x, u, p, dx):
    dx[0] = x[1]
    dx[1] = u - x[0]


def inverse(ddq, dq, q, p):
    return ddq + q
'''


def _doc(**fields) -> dict:
    doc = tomllib.loads((SCENARIO_DIR / "vdp_double_compartment.toml").read_text())
    doc["duration"] = 0.1
    doc["controller"].pop("guards")
    for path, value in fields.items():
        node = doc
        *parents, last = path.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    return doc


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "sneaky.py").write_text(SNEAKY)
    (tmp_path / "garbage.fmu").write_bytes(b"not a zip file, and never opened")
    yield tmp_path
    for name in list(sys.modules):
        if name.startswith("_rfpt_user_sneaky"):
            del sys.modules[name]


PLANT = {"plant": {"kind": "python", "function": "sneaky.py:rhs", "compiled": False,
                   "x0": [0.0, 0.0]}}
MODEL = {"controller.model": {"kind": "python", "function": "sneaky.py:inverse",
                              "compiled": False}}
FMU = {"plant": {"kind": "fmu", "path": "garbage.fmu", "inputs": ["u"],
                 "outputs": ["q", "dq"]}}


@pytest.mark.parametrize("code, bad, field", [
    (PLANT, {"trajectory.omega": "fast"}, "trajectory.omega"),
    (PLANT, {"sensor.noise_sigma": -1.0}, "sensor.noise_sigma"),
    (PLANT, {"timing.jitter": "lots"}, "timing.jitter"),
    (MODEL, {"sensor.noise_sigma": -1.0}, "sensor.noise_sigma"),
    (MODEL, {"actuator.u_max": "big"}, "actuator.u_max"),
    (FMU, {"timing.jitter": "lots"}, "timing.jitter"),
    (FMU, {"trajectory.kind": "square"}, "trajectory.kind"),
])
def test_a_scenario_rejected_for_another_field_never_runs_its_code(folder, capsys, code, bad,
                                                                  field):
    doc = _doc(**code, **bad)
    (folder / "s.toml").write_text(tomli_w.dumps(doc))
    assert main(["run", str(folder / "s.toml"), "--out", str(folder / "out")]) == 2
    err = capsys.readouterr()
    assert err.err.startswith(f"rfpt: error: {field}: must be"), err.err
    assert "sneaky module imported" not in err.out
    assert not (folder / "imported.flag").exists()
    assert not any(n.startswith("_rfpt_user_sneaky") for n in sys.modules)
    assert not (folder / "out").exists()


def test_a_valid_scenario_runs_its_code_when_it_is_read(folder, capsys):
    for code in (PLANT, MODEL):
        (folder / "s.toml").write_text(tomli_w.dumps(_doc(**code)))
        sc = load_scenario(folder / "s.toml")
        assert (folder / "imported.flag").read_text() == "the module ran"
        assert sc.name == "vdp_double_compartment"
        (folder / "imported.flag").unlink()
        for name in [n for n in sys.modules if n.startswith("_rfpt_user_sneaky")]:
            del sys.modules[name]
    # the FMU is opened (and refused) only once everything else is valid
    (folder / "s.toml").write_text(tomli_w.dumps(_doc(**FMU)))
    assert main(["run", str(folder / "s.toml"), "--out", str(folder / "out")]) == 2
    assert "plant.path must be a readable FMU" in capsys.readouterr().err
