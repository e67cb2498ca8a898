"""``Plant.from_fmu`` checks every named variable before anything runs (issue 21): causality,
type and size, one line each; an FMU without co-simulation (e.g. clocks only) or without a
binary for this platform is named as such.

The FMUs are the controller FMU of ``rfpt export fmu`` (FMI 2 and 3: it has inputs, Real and
Int32 outputs, tunable and fixed parameters), and copies of it whose model description was
edited to add a Boolean and an array variable, to offer scheduled execution only, or with the
binaries/ folder removed.
"""

from __future__ import annotations

import re
import shutil
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("fmpy")

import rfpt  # noqa: E402
from rfpt.experiments import load_scenario  # noqa: E402
from rfpt.export import export_fmu  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    sc = load_scenario("vdp_double_compartment")
    out = tmp_path_factory.mktemp("ctrl")
    return {fmi: export_fmu(sc, out / fmi, fmi=fmi) for fmi in ("2", "3")}


def _edited(fmu: Path, out: Path, edit=None, drop: str | None = None) -> Path:
    """A copy of ``fmu`` with its model description passed through ``edit`` and the entries
    under ``drop`` left out."""
    out.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            if drop and item.filename.startswith(drop):
                continue
            data = src.read(item)
            if item.filename == "modelDescription.xml" and edit is not None:
                data = edit(data.decode()).encode()
            dst.writestr(item, data)
    return out


def _add_variables(fmi: str):
    """Add a Boolean output ``flag`` and (FMI 3) a 3-element Float64 output ``arr``."""
    def edit(text: str) -> str:
        if fmi == "2":
            n = text.count("<ScalarVariable")
            var = ('    <ScalarVariable name="flag" valueReference="300" causality="output" '
                   'variability="discrete" initial="exact">\n      <Boolean start="false"/>\n'
                   '    </ScalarVariable>\n')
            text = text.replace("  </ModelVariables>", var + "  </ModelVariables>")
            return text.replace("    </Outputs>",
                                f'      <Unknown index="{n + 1}" dependencies=""/>\n'
                                "    </Outputs>")
        var = ('    <Boolean name="flag" valueReference="300" causality="output" '
               'variability="discrete" initial="exact" start="false"/>\n'
               '    <Float64 name="arr" valueReference="301" causality="output" '
               'variability="discrete" initial="exact" start="0 0 0">\n'
               '      <Dimension start="3"/>\n    </Float64>\n')
        text = text.replace("  </ModelVariables>", var + "  </ModelVariables>")
        return text.replace("  <ModelStructure>",
                            '  <ModelStructure>\n    <Output valueReference="300"/>\n'
                            '    <Output valueReference="301"/>')
    return edit


def _from_fmu(path, **kw):
    kw.setdefault("inputs", "q_measured")
    kw.setdefault("outputs", ["u", "q_used"])
    return rfpt.Plant.from_fmu(path, **kw)


def _one_line(err: pytest.ExceptionInfo, field: str) -> str:
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(f"{field} must be "), msg
    return msg


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_well_wired_variables_pass(fmus, fmi):
    """The checks refuse nothing valid: an input, an output and a local, a tunable parameter
    (the controller FMU stepped as if it were a plant)."""
    plant = _from_fmu(fmus[fmi], parameters={"lambda": 16.0})
    assert plant.x0.shape == (2,)


@pytest.mark.parametrize("fmi", ["2", "3"])
@pytest.mark.parametrize("kw, field, says", [
    ({"inputs": "dt"}, "plant.inputs", "'dt' is a calculatedParameter of variability fixed"),
    ({"inputs": "lambda"}, "plant.inputs", "'lambda' is a parameter of variability tunable"),
    ({"inputs": "u"}, "plant.inputs", "'u' is an output"),
    ({"outputs": ["q_measured", "u"]}, "plant.outputs", "'q_measured' is an input"),
    ({"outputs": ["u", "fault"]}, "plant.outputs", "Float64 (FMI 3) variables ('fault' is "),
    ({"parameters": {"q_nominal": 1.0}}, "plant.params", "'q_nominal' is an input"),
    ({"parameters": {"dt": 1e-3}}, "plant.params", "'dt' is a calculatedParameter"),
], ids=["fixed-parameter-input", "tunable-parameter-input", "output-as-input",
        "input-as-output", "int32-output", "input-as-parameter", "calculated-parameter"])
def test_a_variable_of_the_wrong_role_or_type_is_one_line(fmus, fmi, kw, field, says):
    with pytest.raises(ValueError) as err:
        _from_fmu(fmus[fmi], **kw)
    msg = _one_line(err, field)
    assert says in msg


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_boolean_and_array_variables_are_one_line(fmus, tmp_path, fmi):
    path = _edited(fmus[fmi], tmp_path / "extra.fmu", _add_variables(fmi))
    with pytest.raises(ValueError) as err:
        _from_fmu(path, outputs=["u", "flag"])
    assert "('flag' is Boolean)" in _one_line(err, "plant.outputs")
    if fmi == "3":
        with pytest.raises(ValueError) as err:
            _from_fmu(path, outputs=["arr", "u"])
        assert "scalar variables ('arr' is an array of 1 dimension)" in \
            _one_line(err, "plant.outputs")


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_missing_binaries_folder_is_one_line(fmus, tmp_path, fmi):
    path = _edited(fmus[fmi], tmp_path / "nobin.fmu", drop="binaries/")
    with pytest.raises(ValueError) as err:
        _from_fmu(path)
    msg = _one_line(err, "plant.path")
    assert re.search(r"a binary for this platform \(binaries/(linux64|x86_64-linux)/"
                     r"vdp_double_compartment\.so is missing", msg), msg


def test_clocks_only_fmu_is_named_as_such(fmus, tmp_path):
    """An FMI 3 FMU that offers scheduled execution (clocks) only, no co-simulation: named so,
    not "model exchange only"."""
    def edit(text: str) -> str:
        text, n = re.subn(r"<CoSimulation [^>]*/>",
                          '<ScheduledExecution modelIdentifier="vdp_double_compartment"/>', text)
        assert n == 1
        return text

    path = _edited(fmus["3"], tmp_path / "clocks.fmu", edit)
    with pytest.raises(ValueError) as err:
        _from_fmu(path)
    msg = _one_line(err, "plant.path")
    assert "offers scheduled execution (clocks) only" in msg and "model exchange" not in msg
