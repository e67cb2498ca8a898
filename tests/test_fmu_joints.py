"""The controller FMU of an n-joint scenario (``rfpt export fmu arm2_benchmark``), FMI 2 and 3,
run by fmpy: per-joint variables ``name[j]``, the n-joint golden run (noise, a bridged NaN, a
lost joint, a spike) replayed bit for bit in double, a per-joint retune equal to
``Controller.update``, and an FMU state restored into a fresh instance."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, instantiate_fmu, read_model_description  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from rfpt.controllers import Controller  # noqa: E402
from rfpt.experiments import load_scenario  # noqa: E402
from rfpt.export import export_fmu  # noqa: E402
from rfpt.export._fmu_parameters import JOINT_STRIDE  # noqa: E402
from rfpt.export._robot_golden import HEADER, golden_run  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")

CYCLES = 600
INPUTS = ("q_measured", "q_nominal", "dq_nominal", "ddq_nominal")
"""The golden rows' input blocks (each n joints wide), in their order."""


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("arm2_benchmark")


@pytest.fixture(scope="module")
def golden(scenario):
    """The n-joint golden run of the scenario's controller: rows of q[n], q_nom[n],
    dq_nom[n], ddq_nom[n], tau[n], fault."""
    cfg = scenario.controller
    block = golden_run(cfg, CYCLES)
    n = cfg.n_joints
    rows = block[HEADER + int(block[4]):].reshape(CYCLES, 5 * n + 1)
    return rows


@pytest.fixture(scope="module")
def fmus(scenario, tmp_path_factory):
    out = tmp_path_factory.mktemp("fmu-joints")
    return {v: export_fmu(scenario, out / f"fmi{v}", fmi=v) for v in ("2", "3")}


class Master:
    """A fixed-step master over one instance (t = k dt)."""

    def __init__(self, fmu: Path, n: int) -> None:
        self.md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.fmi3 = self.md.fmiVersion.startswith("3")
        self.n = n
        self.inst = instantiate_fmu(extract(str(fmu)), self.md, fmi_type="CoSimulation")
        if self.fmi3:
            self.inst.enterInitializationMode(startTime=0.0)
        else:
            self.inst.setupExperiment(startTime=0.0)
            self.inst.enterInitializationMode()
        self.inst.exitInitializationMode()
        self.set_real = self.inst.setFloat64 if self.fmi3 else self.inst.setReal
        self.get_real = self.inst.getFloat64 if self.fmi3 else self.inst.getReal
        self.get_int = self.inst.getInt32 if self.fmi3 else self.inst.getInteger

    def names(self, name: str) -> list[int]:
        return [self.vr[f"{name}[{j + 1}]"] for j in range(self.n)]

    def step(self, k: int, row: np.ndarray, dt: float) -> tuple[list[float], list[int]]:
        n = self.n
        vrs = [v for name in INPUTS for v in self.names(name)]
        self.set_real(vrs, list(row[:4 * n]))
        self.inst.doStep(k * dt, dt)
        return self.get_real(self.names("u")), self.get_int(self.names("fault"))

    def close(self) -> None:
        self.inst.freeInstance()


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_n_joint_fmu_validates_with_per_joint_variables(fmus, scenario, fmi):
    fmu = fmus[fmi]
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    assert md.variableNamingConvention == "structured"
    vr = {v.name: v.valueReference for v in md.modelVariables}
    n = scenario.controller.n_joints
    for j in range(n):
        for name in ("q_measured", "q_nominal", "dq_nominal", "ddq_nominal", "u", "fault",
                     "ddq_def", "lambda", "tau"):
            assert f"{name}[{j + 1}]" in vr
        assert vr[f"u[{j + 1}]"] == vr["u[1]"] + j * JOINT_STRIDE
    assert "u" not in vr and "n_joints" in vr


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_n_joint_fmu_replays_the_golden_run_bit_for_bit(fmus, scenario, golden, fmi):
    """Every joint's torque and fault of every cycle, exactly (double), through a run with
    sensor noise, a NaN bridged on joint 1, joint 2 lost for 7 cycles and a spike."""
    cfg = scenario.controller
    n = cfg.n_joints
    m = Master(fmus[fmi], n)
    try:
        out = [m.step(k, golden[k], cfg.dt) for k in range(CYCLES)]
    finally:
        m.close()
    u = np.array([o[0] for o in out])
    assert np.array_equal(u, golden[:, 4 * n:5 * n])
    fault = np.array([max(o[1]) for o in out])
    assert np.array_equal(fault, golden[:, -1])
    assert (fault != 0).any()  # the injected samples were flagged


def _retuned(fmu: Path, cfg, golden: np.ndarray, at: int, changes: dict[str, float],
             lam: tuple[float, ...], tau: tuple[float, ...]) -> tuple[np.ndarray, ...]:
    """The golden inputs through the FMU and a Python Controller, retuned at cycle ``at``
    (FMU: the per-joint parameters set between two steps; Python: ``Controller.update``)."""
    n = cfg.n_joints
    m = Master(fmu, n)
    ctrl = Controller(cfg)
    u_fmu, u_py = [], []
    try:
        for k in range(CYCLES):
            r = golden[k]
            if k == at:
                m.set_real([m.vr[x] for x in changes], list(changes.values()))
                ctrl.update(lambda_=lam, tau=tau)
            u_fmu.append(m.step(k, r, cfg.dt)[0])
            u_py.append(ctrl.step(r[:n], r[n:2 * n], r[2 * n:3 * n], r[3 * n:4 * n]))
        after = m.get_real([m.vr[x] for x in changes])
        follows = m.get_real([m.vr["tau_acc[1]"]])[0]
    finally:
        m.close()
    return np.array(u_fmu), np.array(u_py), after, follows


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_a_per_joint_retune_is_controller_update(fmus, scenario, golden, fmi):
    """``lambda[2]`` set between two steps is ``Controller.update`` at that cycle, bit for bit
    (the C core derives joint 2's gains of eq. 7 like Python and arms the block bumpless);
    ``tau[1]`` follows Python to rounding (the compartment coefficients of eq. 22 come from
    the C library's exp, as in the one-axis FMU), and ``tau_acc[1]``, never set, follows it."""
    cfg = scenario.controller
    n, at = cfg.n_joints, 300
    lam = np.broadcast_to(np.asarray(cfg.lambda_, float), (n,)).copy()
    tau = np.broadcast_to(np.asarray(cfg.tau, float), (n,)).copy()
    lam2 = lam.copy()
    lam2[1] = 12.0
    u_fmu, u_py, after, _ = _retuned(fmus[fmi], cfg, golden, at, {"lambda[2]": 12.0},
                                     tuple(lam2), tuple(tau))
    assert after == [12.0]
    assert np.array_equal(u_fmu, u_py)
    assert np.array_equal(u_fmu[:at], golden[:at, 4 * n:5 * n])
    assert not np.array_equal(u_fmu[at:, 1], golden[at:, 4 * n + 1])
    tau2 = tau.copy()
    tau2[0] = 2.0e-3
    u_fmu, u_py, after, follows = _retuned(fmus[fmi], cfg, golden, at, {"tau[1]": 2.0e-3},
                                           tuple(lam), tuple(tau2))
    assert after == [2.0e-3] and follows == 2.0e-3
    np.testing.assert_allclose(u_fmu, u_py, rtol=1e-9, atol=1e-9)
    assert np.array_equal(u_fmu[:at + 1], u_py[:at + 1])
    assert np.abs(u_fmu[at:] - golden[at:, 4 * n:5 * n]).max() > 1e-3


def test_n_joint_fmu_state_moves_to_a_fresh_instance(fmus, scenario, golden):
    """A serialized state of one instance, restored into another, continues bit for bit."""
    cfg = scenario.controller
    n = cfg.n_joints
    a = Master(fmus["2"], n)
    b = Master(fmus["2"], n)
    try:
        for k in range(200):
            a.step(k, golden[k], cfg.dt)
        blob = a.inst.serializeFMUstate(a.inst.getFMUstate())
        b.inst.setFMUstate(b.inst.deSerializeFMUstate(blob))
        for k in range(200, 400):
            assert a.step(k, golden[k], cfg.dt) == b.step(k, golden[k], cfg.dt)
        assert np.array_equal(a.get_real(a.names("u")), golden[399, 4 * n:5 * n])
    finally:
        a.close()
        b.close()
