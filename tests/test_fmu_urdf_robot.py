"""`rfpt export fmu` of a URDF robot: the UR5 (example-robot-data) with a perturbed Pinocchio
model, whose rigid-body table the FMU carries with the firmware's RNEA (firmware/src/rfpt_rnea.c
compiled into the one translation unit).  The real FMU, run in fmpy, gives the torques of the
Python controller with the table model bit for bit in double over the scenario's own closed
loop; a saved FMU state with another table is refused."""

from __future__ import annotations

import shutil
import zipfile

import numpy as np
import pytest

pytest.importorskip("pinocchio")
fmpy = pytest.importorskip("fmpy")
from fmpy import extract, instantiate_fmu, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from _ur5 import write_ur5_scenario  # noqa: E402
from rfpt.cli import main  # noqa: E402
from rfpt.experiments import load_scenario  # noqa: E402
from rfpt.export._header import config_table  # noqa: E402
from rfpt.export._robot_golden import HEADER, scenario_golden_run  # noqa: E402
from rfpt.plants._rigid_body_model import RigidBodyModel  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")
CYCLES = 300
INPUTS = ("q_measured", "q_nominal", "dq_nominal", "ddq_nominal")


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """One `rfpt export fmu` of the UR5 scenario (FMI 2) and the scenario."""
    tmp = tmp_path_factory.mktemp("ur5fmu")
    toml = write_ur5_scenario(tmp)
    assert main(["export", "fmu", str(toml), "--out", str(tmp / "out")]) == 0
    (fmu,) = (tmp / "out").glob("*.fmu")
    return load_scenario(toml), fmu


@pytest.fixture(scope="module")
def golden(exported):
    """The scenario's loop with the table model (the firmware's controller): rows q[n],
    q_nom[n], dq_nom[n], ddq_nom[n], tau[n], fault."""
    scenario, _ = exported
    cfg = scenario.controller
    fw = __import__("dataclasses").replace(cfg, model=RigidBodyModel(config_table(cfg)))
    block = scenario_golden_run(scenario, fw, CYCLES)
    n = cfg.n_joints
    return block[HEADER + int(block[4]):].reshape(CYCLES, 5 * n + 1)


class _Instance:
    def __init__(self, fmu, n: int) -> None:
        self.md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.n = n
        self.inst = instantiate_fmu(extract(str(fmu)), self.md, fmi_type="CoSimulation")
        self.inst.setupExperiment(startTime=0.0)
        self.inst.enterInitializationMode()
        self.inst.exitInitializationMode()

    def names(self, name: str) -> list[int]:
        return [self.vr[f"{name}[{j + 1}]"] for j in range(self.n)]

    def step(self, k: int, row: np.ndarray, dt: float) -> tuple[list[float], list[int]]:
        vrs = [v for name in INPUTS for v in self.names(name)]
        self.inst.setReal(vrs, list(row[:4 * self.n]))
        self.inst.doStep(k * dt, dt)
        return self.inst.getReal(self.names("u")), self.inst.getInteger(self.names("fault"))


def test_fmu_carries_the_table_and_the_c_rnea(exported):
    scenario, fmu = exported
    assert validate_fmu(str(fmu)) == []
    names = set(zipfile.ZipFile(fmu).namelist())
    assert {"sources/rfpt_rnea.c", "sources/rfpt_rnea.h", "sources/rfpt_config.h"} <= names
    model_h = zipfile.ZipFile(fmu).read("sources/rfpt_fmu_model.h").decode()
    assert "#define RFPT_FMU_RNEA 1" in model_h and "#define RFPT_RNEA_MAX_JOINTS 6" in model_h
    md = read_model_description(str(fmu))
    vr = {v.name: v for v in md.modelVariables}
    assert vr["model_table_size"].causality == "calculatedParameter"
    assert not any(name.startswith("model_") and v.variability == "tunable"
                   for name, v in vr.items())  # the table is compiled in, never tuned


def test_fmu_in_fmpy_gives_the_python_controllers_torques_bit_for_bit(exported, golden):
    scenario, fmu = exported
    cfg = scenario.controller
    n = cfg.n_joints
    m = _Instance(fmu, n)
    try:
        size, joints = m.inst.getInteger([m.vr["model_table_size"], m.vr["n_joints"]])
        assert (size, joints) == (config_table(cfg).data.size, 6) == (190, 6)
        out = [m.step(k, golden[k], cfg.dt) for k in range(CYCLES)]
    finally:
        m.inst.freeInstance()
    u = np.array([o[0] for o in out])
    want = golden[:, 4 * n:5 * n]
    assert np.array_equal(u.view(np.uint64), want.view(np.uint64))
    assert np.array_equal(np.array([max(o[1]) for o in out]), golden[:, -1])
    assert np.max(np.abs(want)) > 20.0  # the model's gravity torques [N m]


def test_a_saved_state_with_another_table_is_refused(exported, golden):
    """The table is compiled in: a serialized FMU state whose table differs (one inertia
    entry) is not this FMU's state (fmi2Error), an unmodified one is taken back."""
    scenario, fmu = exported
    cfg = scenario.controller
    n = cfg.n_joints
    table = config_table(cfg).data
    m = _Instance(fmu, n)
    try:
        for k in range(20):
            m.step(k, golden[k], cfg.dt)
        blob = bytes(m.inst.serializeFMUstate(m.inst.getFMUstate()))
        raw = np.frombuffer(table.astype("<f8").tobytes(), np.uint8).tobytes()
        at = blob.find(raw)
        assert at >= 0  # the state carries the block with its table
        ok = m.inst.deSerializeFMUstate(blob)
        m.inst.setFMUstate(ok)
        i = at + 8 * (int(np.flatnonzero(table)[-1]))  # the table's last non-zero entry
        bad = bytearray(blob)
        bad[i:i + 8] = np.float64(table[int(np.flatnonzero(table)[-1])] * 2.0).tobytes()
        with pytest.raises(FMICallException, match="[Dd]e[Ss]erialize"):
            m.inst.deSerializeFMUstate(bytes(bad))
    finally:
        m.inst.freeInstance()
