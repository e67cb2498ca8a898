"""The controller FMU of ``rfpt export fmu`` (FMI 2 and FMI 3 co-simulation), loaded by fmpy.

Every FMU here is built by the real exporter with the host gcc and run by fmpy: validation of
the model description, the replay of the scenario's golden vectors through
``fmpy.simulate_fmu`` (double: bit-equal; float: the firmware's stated tolerance), the closed
loop with a van der Pol plant FMU built with pythonfmu3 (a co-simulation master written with
fmpy) against ``Scenario.simulate``, a rebuild from the FMU's own ``sources/``, and the
one-line errors of the command line.
"""

from __future__ import annotations

import dataclasses
import shutil
import struct
import subprocess
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, instantiate_fmu, read_model_description, simulate_fmu  # noqa: E402
from fmpy.model_description import read_build_description  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from rfpt.cli import main as cli_main  # noqa: E402
from rfpt.controllers import Controller  # noqa: E402
from rfpt.experiments import load_scenario  # noqa: E402
from rfpt.export import (  # noqa: E402
    TOLERANCE_FLOAT,
    HostController,
    build_host_library,
    drive_of,
    export_c_header,
    export_fmu,
    firmware_dir,
    golden_of,
    record_golden,
    relative_errors,
)
from rfpt.export._fmu import FMU_CFLAGS, PLATFORM_DIR  # noqa: E402
from rfpt.sim import nominal, saturate  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")

SCENARIO = "vdp_double_compartment"
FIRMWARE_VDP = "vdp_double_compartment_noisy"
INPUTS = ("q_measured", "dq_measured", "ddq_measured", "q_nominal", "dq_nominal",
          "ddq_nominal")
"""FMU input names, in the order of the golden vectors' ``INPUT_COLUMNS``."""
PLANT_SCRIPT = Path(__file__).parent / "fmu_plant" / "vdp_plant.py"


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SCENARIO)


@pytest.fixture(scope="module")
def reference(scenario):
    """rfpt's own closed loop of the scenario (every cycle logged)."""
    return scenario.simulate()


@pytest.fixture(scope="module")
def golden(scenario, reference):
    return record_golden(scenario.controller, reference, name=SCENARIO)


@pytest.fixture(scope="module")
def fmus(scenario, tmp_path_factory):
    """One FMU per (FMI version, precision), built on first use."""
    out = tmp_path_factory.mktemp("fmu")
    cache: dict[tuple[str, str], Path] = {}

    def get(fmi: str, precision: str = "double") -> Path:
        key = (fmi, precision)
        if key not in cache:
            cache[key] = export_fmu(scenario, out / f"fmi{fmi}-{precision}", fmi=fmi,
                                    precision=precision)
        return cache[key]

    return get


def _signals(inputs: np.ndarray, dt: float) -> np.ndarray:
    """fmpy input signal: one row per control instant t_k = k dt."""
    sig = np.zeros(inputs.shape[0], dtype=[("time", float)] + [(n, float) for n in INPUTS])
    sig["time"] = np.arange(inputs.shape[0]) * dt
    for i, name in enumerate(INPUTS):
        sig[name] = inputs[:, i]
    return sig


def _source_files(fmu: Path) -> list[str]:
    """The source list an importer reads: FMI 2 ``<SourceFiles>``, FMI 3
    ``sources/buildDescription.xml`` (validated against its schema by fmpy)."""
    md = read_model_description(str(fmu))
    build = md.buildConfigurations if md.fmiVersion.startswith("2") else \
        read_build_description(str(fmu))
    assert len(build) == 1 and len(build[0].sourceFileSets) == 1
    return build[0].sourceFileSets[0].sourceFiles


def _replay(fmu: Path, inputs: np.ndarray, dt: float, outputs=("u", "fault")) -> np.ndarray:
    """``fmpy.simulate_fmu`` with communication step dt over the recorded inputs.

    The controller runs cycle k in ``doStep(t_k, dt)``, so the result row at t_(k+1) holds the
    output of cycle k (row 0 is the state after initialization, before any cycle).
    """
    n = inputs.shape[0]
    res = simulate_fmu(str(fmu), start_time=0.0, stop_time=n * dt, step_size=dt,
                       output_interval=dt, input=_signals(inputs, dt), output=list(outputs))
    assert res.shape[0] == n + 1
    np.testing.assert_allclose(res["time"][1:], np.arange(1, n + 1) * dt, rtol=0, atol=1e-12)
    return res[1:]


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_fmu_validates_and_carries_its_sources(fmus, scenario, fmi):
    fmu = fmus(fmi)
    assert fmu.name == f"{SCENARIO}.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    assert md.fmiVersion == ("2.0" if fmi == "2" else "3.0")
    assert md.coSimulation is not None and md.modelExchange is None
    var = {v.name: v for v in md.modelVariables}
    for name in INPUTS:
        assert var[name].causality == "input"
    assert var["u"].causality == "output" and var["fault"].causality == "output"
    assert "pwm" not in var  # a force output: no PWM drive in this scenario
    for name in ("lambda", "k_c", "a_c", "tau", "tau_acc", "model_k", "model_m"):
        assert (var[name].causality, var[name].variability) == ("parameter", "tunable")
    for name in ("dt", "b_c", "order", "variant"):
        assert (var[name].causality, var[name].variability) == ("calculatedParameter", "fixed")
    assert float(md.defaultExperiment.stepSize) == scenario.controller.dt
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
    ident = SCENARIO
    assert f"binaries/{PLATFORM_DIR[fmi]}/{ident}.so" in names
    for f in ("rfpt.c", "rfpt.h", "rfpt_config.h", "rfpt_fmu_core.c", "rfpt_fmu_model.h",
              f"rfpt_fmi{fmi}.c", f"fmi{fmi}Functions.h"):
        assert f"sources/{f}" in names
    assert "documentation/LICENSE-FMI.txt" in names
    assert ("sources/buildDescription.xml" in names) == (fmi == "3")
    assert _source_files(fmu) == [f"rfpt_fmi{fmi}.c"]


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_fmu_reports_the_compiled_parameters(fmus, scenario, fmi):
    fmu = fmus(fmi)
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inst = instantiate_fmu(extract(str(fmu)), md, fmi_type="CoSimulation")
    try:
        get_real = inst.getReal if fmi == "2" else inst.getFloat64
        get_int = inst.getInteger if fmi == "2" else inst.getInt32
        cfg = scenario.controller
        names = ["dt", "lambda", "k_c", "b_c", "a_c", "tau", "model_k", "model_m"]
        assert get_real([vr[n] for n in names]) == [
            cfg.dt, cfg.lambda_, cfg.k_c, cfg.b_c, cfg.a_c, cfg.tau, cfg.model_params["k"],
            cfg.model_params["m"]]
        assert get_int([vr["order"], vr["variant"], vr["adaptive"]]) == [cfg.order, 1, 1]
    finally:
        inst.freeInstance()


def _tuned_run(fmu: Path, scenario, golden, at: int, fmu_changes: dict, py_changes: dict | None,
               n: int = 1500) -> tuple[np.ndarray, np.ndarray, list[float], bool]:
    """The golden inputs through the FMU and through a Python Controller, a retune at cycle
    ``at`` in both (FMU: set the tunable parameters between two doStep; Python:
    ``Controller.update``); returns both outputs, the parameters read back, and whether the
    FMU accepted the change."""
    md = read_model_description(str(fmu))
    vr = _vrs(md)
    fmi3 = md.fmiVersion.startswith("3")
    inst = instantiate_fmu(extract(str(fmu)), md, fmi_type="CoSimulation")
    ctrl = Controller(scenario.controller)
    accepted = True
    u_fmu, u_py = [], []
    try:
        if fmi3:
            inst.enterInitializationMode(startTime=0.0)
        else:
            inst.setupExperiment(startTime=0.0)
            inst.enterInitializationMode()
        inst.exitInitializationMode()
        set_real = inst.setFloat64 if fmi3 else inst.setReal
        get_real = inst.getFloat64 if fmi3 else inst.getReal
        for k in range(n):
            r = golden.inputs[k]
            set_real([vr[x] for x in INPUTS], list(r))
            if k == at:
                try:
                    set_real([vr[x] for x in fmu_changes], list(fmu_changes.values()))
                except Exception:  # noqa: BLE001 - fmpy raises FMICallException on fmiError
                    accepted = False
                if py_changes is not None:
                    ctrl.update(**py_changes)
            inst.doStep(k * golden.dt, golden.dt)
            u_fmu.append(get_real([vr["u"]])[0])
            u_py.append(ctrl.step(r[0], r[3], r[4], r[5], dq=r[1], ddq=r[2]))
        after = get_real([vr[x] for x in fmu_changes])
    finally:
        inst.freeInstance()
    return np.array(u_fmu), np.array(u_py), after, accepted


@pytest.mark.parametrize("fmi", ["2", "3"])
@pytest.mark.parametrize("fmu_changes, py_changes", [
    ({"lambda": 12.0}, {"lambda_": 12.0}),
    ({"k_c": 1.2e5, "a_c": 0.75e-5}, {"k_c": 1.2e5, "a_c": 0.75e-5}),
    ({"model_k": 50.0}, {"model_params": {"k": 50.0}}),  # merged with the other model values
], ids=["lambda", "kc-ac", "model"])
def test_tunable_parameters_retune_like_controller_update(fmus, scenario, golden, fmi,
                                                          fmu_changes, py_changes):
    """A retune set between two communication steps is Controller.update at that cycle, bit
    for bit in double: the C core derives the gains of eq. 7 like Python and arms the block
    bumpless (rfpt_set_params); the output does change from there on."""
    if "model_params" in py_changes:
        py_changes = {"model_params": {**scenario.controller.model_params,
                                       **py_changes["model_params"]}}
    u_fmu, u_py, after, accepted = _tuned_run(fmus(fmi), scenario, golden, 1000, fmu_changes,
                                              py_changes)
    assert accepted and after == list(fmu_changes.values())
    assert np.array_equal(u_fmu, u_py)
    assert np.array_equal(u_fmu[:1000], golden.u[:1000])
    assert not np.array_equal(u_fmu[1000:], golden.u[1000:1500])


def test_fmu_state_carries_the_retuned_parameters(fmus, golden):
    """A saved (and a serialized) FMU state holds the parameters of its time: restoring it
    after another retune brings back both the values and the outputs."""
    fmu = fmus("2")
    md = read_model_description(str(fmu))
    vr = _vrs(md)
    inst = instantiate_fmu(extract(str(fmu)), md, fmi_type="CoSimulation")
    try:
        inst.setupExperiment(startTime=0.0)
        inst.enterInitializationMode()
        inst.exitInitializationMode()
        inputs = [vr[n] for n in INPUTS]

        def run(k0: int, k1: int) -> list[float]:
            out = []
            for k in range(k0, k1):
                inst.setReal(inputs, list(golden.inputs[k]))
                inst.doStep(k * golden.dt, golden.dt)
                out.append(inst.getReal([vr["u"]])[0])
            return out

        run(0, 500)
        inst.setReal([vr["lambda"]], [12.0])
        run(500, 600)
        saved = inst.getFMUstate()
        blob = inst.serializeFMUstate(saved)
        first = run(600, 700)
        inst.setReal([vr["lambda"], vr["tau"]], [20.0, 2.0e-3])
        run(700, 710)
        for state in (saved, inst.deSerializeFMUstate(blob)):
            inst.setFMUstate(state)
            assert inst.getReal([vr["lambda"], vr["tau"]]) == [12.0, 1.0e-3]
            assert run(600, 700) == first
    finally:
        inst.freeInstance()


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_tuned_tau_follows_python_to_rounding(fmus, scenario, golden, fmi):
    """tau (and tau_acc, which follows it while never set itself, like tau_acc = None): the
    compartment coefficients of eq. 22, 30 from C's closed form are within 1e-15 of Python's,
    so the outputs agree to ~1e-12 relative, not bit for bit."""
    u_fmu, u_py, after, accepted = _tuned_run(fmus(fmi), scenario, golden, 1000,
                                              {"tau": 2.0e-3}, {"tau": 2.0e-3})
    assert accepted and after == [2.0e-3]
    np.testing.assert_allclose(u_fmu, u_py, rtol=1e-9, atol=1e-9)
    assert np.array_equal(u_fmu[:1000], u_py[:1000])
    assert np.abs(u_fmu[1000:] - golden.u[1000:1500]).max() > 1e-3


@pytest.mark.parametrize("fmi", ["2", "3"])
@pytest.mark.parametrize("change", [{"lambda": -1.0}, {"k_c": 0.0}, {"tau": float("nan")},
                                    {"dt": 2e-3}, {"b_c": 1.0}, {"lambda": 1e6},
                                    {"model_k": 1e308}, {"k_c": 1e-300}, {"a_c": 1.0},
                                    {"tau": 10.0}, {"model_m": -1e9}])
def test_rejected_or_fixed_parameter_changes_nothing(fmus, scenario, golden, fmi, change):
    """A value the check rejects, one outside the min..max of the model description (Λ = 1e6,
    model_k = 1e308, K_c = 1e-300 were accepted before, with outputs up to 1.5e308 N), or a
    fixed parameter: fmiError, and the controller goes on with its block unchanged (the outputs
    are the untuned ones)."""
    u_fmu, _, after, accepted = _tuned_run(fmus(fmi), scenario, golden, 1000, change, None,
                                           n=1100)
    cfg = scenario.controller
    before = {"lambda": cfg.lambda_, "k_c": cfg.k_c, "tau": cfg.tau, "dt": cfg.dt,
              "b_c": cfg.b_c, "a_c": cfg.a_c, "model_k": cfg.model_params["k"],
              "model_m": cfg.model_params["m"]}
    assert not accepted
    assert after == [before[name] for name in change]
    assert np.array_equal(u_fmu, golden.u[:1100])


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_simulate_fmu_replays_the_golden_vectors_bit_for_bit(fmus, golden, fmi):
    res = _replay(fmus(fmi), golden.inputs, golden.dt, outputs=("u", "fault", "ddq_def"))
    assert np.array_equal(res["u"], golden.u)  # every one of the 20000 cycles, exactly
    assert np.array_equal(res["fault"], golden.fault)
    assert np.array_equal(res["ddq_def"], golden.ddq_def)


@pytest.fixture(scope="module")
def noisy(tmp_path_factory):
    """The firmware replay's van der Pol scenario (§4.1, noisy), its golden vectors and its
    float FMUs: the run for which docs/firmware.md states the float tolerance."""
    sc = load_scenario(FIRMWARE_VDP)
    out = tmp_path_factory.mktemp("noisy")
    return sc, golden_of(sc), {fmi: export_fmu(sc, out / fmi, fmi=fmi, precision="float")
                               for fmi in ("2", "3")}


def _host_float(config, folder: Path) -> HostController:
    return HostController(build_host_library(export_c_header(config, folder / "h.h"), "float",
                                             folder / "host"))


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_float_fmu_replays_within_the_firmware_tolerance(noisy, fmi):
    sc, g, fmu = noisy
    res = _replay(fmu[fmi], g.inputs, g.dt)
    err = relative_errors(g.u, res["u"], g.full_scale)
    assert 0.0 < err.max() <= TOLERANCE_FLOAT  # > 0: really the float build
    # the very float controller of the firmware's host replay, cycle for cycle
    assert np.array_equal(_host_float(sc.controller, fmu[fmi].parent).replay(g.inputs).u,
                          res["u"])


def test_float_fmu_is_the_host_float_build_on_the_noise_free_scenario(fmus, scenario, golden):
    """Noise-free §4.1 run: the float FMU equals the host float build bit for bit (its open-loop
    error against Python, 1.18e-2 of full scale over 20 s, is the float firmware's own)."""
    fmu = fmus("2", "float")
    res = _replay(fmu, golden.inputs, golden.dt)
    assert np.array_equal(_host_float(scenario.controller, fmu.parent).replay(golden.inputs).u,
                          res["u"])
    assert relative_errors(golden.u, res["u"], golden.full_scale).max() < 2 * TOLERANCE_FLOAT


def test_pwm_output_of_a_motor_controller_fmu(tmp_path):
    """The quasi model-free controller (eq. 33) with its PWM drive (eq. 34): output ``pwm``."""
    sc = dataclasses.replace(
        load_scenario(str(firmware_dir() / "scenarios" / "motor_controller_on_vdp.toml")),
        duration=3.0)
    drive = drive_of(sc)
    assert drive is not None
    g = golden_of(sc, drive)
    fmu = export_fmu(sc, tmp_path, fmi="2")
    assert validate_fmu(str(fmu)) == []
    res = _replay(fmu, g.inputs, g.dt, outputs=("u", "pwm", "fault"))
    assert np.array_equal(res["u"], g.u)
    assert np.array_equal(res["pwm"], g.pwm)
    assert np.abs(g.pwm).max() > 0


def _vrs(md) -> dict[str, int]:
    return {v.name: v.valueReference for v in md.modelVariables}


@pytest.fixture(scope="module")
def plant_fmu(tmp_path_factory) -> Path:
    """The van der Pol plant as an FMI 3 FMU (pythonfmu3)."""
    pythonfmu3 = pytest.importorskip("pythonfmu3")
    out = tmp_path_factory.mktemp("plant")
    return Path(pythonfmu3.FmuBuilder.build_FMU(PLANT_SCRIPT, dest=out))


def co_simulate(controller_fmu: Path, plant_fmu: Path, scenario) -> tuple[np.ndarray, ...]:
    """A fixed-step co-simulation master (fmpy): controller FMU, then plant FMU, every dt.

    At each control instant t_k: read the plant's position (velocity, acceleration), evaluate
    the nominal trajectory, set the controller's inputs, step the controller over [t_k, t_k+dt]
    (it runs cycle k), saturate its command as the scenario's actuator does, set it as the
    plant's force and step the plant (RK4 sub-steps with the force held).  Returns the true
    position at t_k, the command of cycle k and its fault code.
    """
    cmd = read_model_description(str(controller_fmu))
    pmd = read_model_description(str(plant_fmu))
    cv, pv = _vrs(cmd), _vrs(pmd)
    ctrl = instantiate_fmu(extract(str(controller_fmu)), cmd, fmi_type="CoSimulation")
    plant = instantiate_fmu(extract(str(plant_fmu)), pmd, fmi_type="CoSimulation")
    fmi2 = cmd.fmiVersion.startswith("2")
    try:
        if fmi2:
            ctrl.setupExperiment(startTime=0.0)
            ctrl.enterInitializationMode()
            set_in, get_out, get_int = ctrl.setReal, ctrl.getReal, ctrl.getInteger
        else:
            ctrl.enterInitializationMode(startTime=0.0)
            set_in, get_out, get_int = ctrl.setFloat64, ctrl.getFloat64, ctrl.getInt32
        ctrl.exitInitializationMode()
        pl = scenario.plant
        plant.enterInitializationMode(startTime=0.0)
        plant.setFloat64([pv[n] for n in ("k", "a", "b1", "b2", "m")],
                         [float(x) for x in pl.params[:5]])
        plant.setFloat64([pv["q0"], pv["dq0"]], [float(pl.x0[0]), float(pl.x0[1])])
        plant.setInt32([pv["substeps"]], [int(scenario.substeps)])
        plant.exitInitializationMode()
        dt = float(scenario.controller.dt)
        n = int(round(scenario.duration / dt))
        traj = scenario.trajectory.pack()
        actuator = scenario.actuator.pack()
        inputs = [cv[x] for x in ("q_measured", "q_nominal", "dq_nominal", "ddq_nominal",
                                  "dq_measured", "ddq_measured")]
        q, u, fault = np.empty(n), np.empty(n), np.empty(n, dtype=int)
        for k in range(n):
            t = k * dt
            y, dy, ddy = plant.getFloat64([pv["q"], pv["dq"], pv["ddq"]])
            qn, dqn, ddqn = nominal(traj, t)
            set_in(inputs, [y, qn, dqn, ddqn, dy, ddy])
            ctrl.doStep(t, dt)
            u[k] = get_out([cv["u"]])[0]
            fault[k] = get_int([cv["fault"]])[0]
            plant.setFloat64([pv["force"]], [saturate(actuator, u[k])])
            plant.doStep(t, dt)
            q[k] = y
        return q, u, fault
    finally:
        ctrl.terminate()
        ctrl.freeInstance()
        plant.terminate()
        plant.freeInstance()


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_closed_loop_through_the_fmu_equals_rfpt_run(fmus, plant_fmu, scenario, reference,
                                                     fmi):
    q, u, fault = co_simulate(fmus(fmi), plant_fmu, scenario)
    assert q.shape == reference.q.shape  # the whole 20 s run
    dq = np.max(np.abs(q - reference.q)) / np.max(np.abs(reference.q))
    du = np.max(np.abs(u - reference.u_command)) / np.max(np.abs(reference.u_command))
    assert dq <= 1e-9 and du <= 1e-9
    assert np.array_equal(fault, reference.fault)
    # and it is a closed loop that tracks: the steady-state error of the paper's §4.1 run
    e = np.abs(reference.q_nominal - q)[q.shape[0] // 2:]
    assert e.max() < 0.05


def test_time_grid_and_fmu_state(fmus, scenario, golden):
    """A step of 2 dt runs two cycles on held inputs; a saved FMU state replays exactly."""
    fmu = fmus("2")
    md = read_model_description(str(fmu))
    vr = _vrs(md)
    inputs = [vr[n] for n in INPUTS]
    dt = golden.dt
    inst = instantiate_fmu(extract(str(fmu)), md, fmi_type="CoSimulation")
    host = HostController(build_host_library(
        export_c_header(scenario.controller, fmu.parent / "h.h"), "double",
        fmu.parent / "host"))
    try:
        inst.setupExperiment(startTime=0.0)
        inst.enterInitializationMode()
        inst.exitInitializationMode()
        rows = golden.inputs[:40]
        state = host.new_state()
        for k in range(0, 40, 2):  # communication step 2 dt: cycles k and k+1, inputs of k
            inst.setReal(inputs, list(rows[k]))
            inst.doStep(k * dt, 2 * dt)
            r = rows[k]
            host.step(state, r[0], r[3], r[4], r[5], r[1], r[2])
            expected = host.step(state, r[0], r[3], r[4], r[5], r[1], r[2])
            assert inst.getReal([vr["u"]])[0] == expected
        saved = inst.getFMUstate()
        t = 40 * dt
        inst.setReal(inputs, list(golden.inputs[40]))
        inst.doStep(t, dt)
        first = inst.getReal([vr["u"]])[0]
        inst.setFMUstate(saved)  # the state holds the inputs too: those of cycle 38
        assert inst.getReal(inputs) == list(rows[38])
        inst.setReal(inputs, list(golden.inputs[40]))
        inst.doStep(t, dt)
        assert inst.getReal([vr["u"]])[0] == first
        inst.freeFMUstate(saved)
        for start, step in ((t + 5 * dt, dt), (t + dt, 0.0), (t + dt, float("inf"))):
            # not the current communication point; a step that is not a positive finite size
            with pytest.raises(Exception):  # noqa: B017 - fmpy raises on fmi2Error
                inst.doStep(start, step)
    finally:
        inst.freeInstance()


@pytest.mark.parametrize("builder", ["gcc", "fmpy"])
@pytest.mark.parametrize("fmi", ["2", "3"])
def test_rebuild_from_the_fmu_sources(fmus, golden, tmp_path, fmi, builder):
    """The FMU rebuilt from its own sources/ alone (binary removed): with the documented
    compiler call, or by fmpy's importer build (``fmpy.build.build_platform_binary``: CMake,
    reading the FMI 2 source list or the FMI 3 buildDescription.xml)."""
    fmu = fmus(fmi)
    work = tmp_path / "unzipped"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(work)
    shutil.rmtree(work / "binaries")
    lib = work / "binaries" / PLATFORM_DIR[fmi] / f"{SCENARIO}.so"
    if builder == "gcc":
        (src,) = _source_files(fmu)
        lib.parent.mkdir(parents=True)
        subprocess.run(["gcc", *FMU_CFLAGS, "-I", str(work / "sources"),
                        str(work / "sources" / src), "-o", str(lib), "-lm"], check=True)
    else:
        pytest.importorskip("cmake")
        from fmpy.build import build_platform_binary

        (tmp_path / "build").mkdir()
        build_platform_binary(work, build_dir=tmp_path / "build")
    assert lib.is_file()
    rebuilt = tmp_path / fmu.name
    with zipfile.ZipFile(rebuilt, "w") as z:
        for f in work.rglob("*"):
            if f.is_file():
                z.write(f, f.relative_to(work).as_posix())
    head = golden.head(2000)
    res = _replay(rebuilt, head.inputs, head.dt)
    assert np.array_equal(res["u"], head.u)


def test_a_failed_read_is_bridged_and_reported(fmus, golden):
    """NaN for q_measured (a failed encoder read): the output stays finite, fault code 1
    (bridged) for up to 5 cycles, then 3 (measurement lost); as the C controller does."""
    fmu = fmus("3")
    md = read_model_description(str(fmu))
    vr = _vrs(md)
    inputs = [vr[n] for n in INPUTS]
    inst = instantiate_fmu(extract(str(fmu)), md, fmi_type="CoSimulation")
    try:
        inst.enterInitializationMode(startTime=0.0)
        inst.exitInitializationMode()
        faults, outputs = [], []
        for k in range(20):
            row = list(golden.inputs[k])
            if k >= 10:
                row[0] = float("nan")
            inst.setFloat64(inputs, row)
            inst.doStep(k * golden.dt, golden.dt)
            outputs.append(inst.getFloat64([vr["u"]])[0])
            faults.append(inst.getInt32([vr["fault"]])[0])
        assert faults == [0] * 10 + [1] * 5 + [3] * 5
        assert np.all(np.isfinite(outputs))
        assert outputs[:10] == list(golden.u[:10])
        assert outputs[15:] == [outputs[14]] * 5  # the last valid output is held
    finally:
        inst.freeInstance()


def _lowpass_scenario(tmp_path: Path) -> Path:
    from rfpt.experiments._scenario import __file__ as scen_file

    text = (Path(scen_file).parent / "scenarios" / f"{SCENARIO}.toml").read_text()
    text = text.replace('variant = "double_compartment"', 'variant = "lowpass_delay"')
    assert "lowpass_delay" in text
    path = tmp_path / "lowpass.toml"
    path.write_text(text)
    return path


def test_lowpass_delay_fmu_replays_bit_for_bit(tmp_path):
    """The "formerly used" treatment in C too (low-passes and a delay line: the FMU's one
    translation unit built with the delay lines its rfpt_fmu_model.h names); tau is then a
    fixed parameter (the C retune derives double compartments only)."""
    sc = dataclasses.replace(load_scenario(str(_lowpass_scenario(tmp_path))), duration=1.0)
    g = golden_of(sc, drive_of(sc))
    fmu = export_fmu(sc, tmp_path / "out", fmi="2")
    assert validate_fmu(str(fmu)) == []
    assert "#define RFPT_MAX_DELAY_SAMPLES 1" in zipfile.ZipFile(fmu).read(
        "sources/rfpt_fmu_model.h").decode()
    md = read_model_description(str(fmu))
    tau = next(v for v in md.modelVariables if v.name == "tau")
    assert tau.variability == "fixed"
    res = _replay(fmu, g.inputs, g.dt)
    assert np.array_equal(res["u"], g.u) and np.array_equal(res["fault"], g.fault)


@pytest.mark.parametrize("case", ["robot", "fmi", "precision", "cc", "no_gcc"])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch, case):
    argv = ["export", "fmu", SCENARIO, "--out", str(tmp_path / "out")]
    expect = {"robot": "controller.model.urdf must be a robot of revolute, continuous, "
                       "prismatic and fixed joints (joint 'elbow_joint' is 'planar')",
              "fmi": "fmi must be one of '2', '3', got '1'",
              "precision": "precision must be one of 'double', 'float', got 'half'",
              "cc": "CC: C compiler 'no-such-cc' not found",
              "no_gcc": "CC (unset: gcc): C compiler 'gcc' not found"}[case]
    if case == "robot":  # a URDF robot whose joint the C RNEA does not compute
        pytest.importorskip("pinocchio")
        from _ur5 import UR5, write_ur5_scenario

        bad = tmp_path / "ur5_planar.urdf"
        bad.write_text(UR5.read_text().replace('<joint name="elbow_joint" type="revolute">',
                                               '<joint name="elbow_joint" type="planar">'))
        argv[2] = str(write_ur5_scenario(tmp_path, model_urdf=bad))
    elif case == "fmi":
        argv += ["--fmi", "1"]
    elif case == "precision":
        argv += ["--precision", "half"]
    elif case == "cc":
        monkeypatch.setenv("CC", "no-such-cc")
    else:
        monkeypatch.delenv("CC", raising=False)
        empty = tmp_path / "bin"
        empty.mkdir()
        monkeypatch.setenv("PATH", str(empty))
    assert cli_main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("rfpt: error: ") and "\n" not in err
    assert expect in err
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())


def test_cli_builds_the_fmu(tmp_path, capsys):
    assert cli_main(["export", "fmu", SCENARIO, "--out", str(tmp_path), "--fmi", "3",
                     "--precision", "float"]) == 0
    path = Path(capsys.readouterr().out.strip())
    assert path == tmp_path / f"{SCENARIO}.fmu" and path.is_file()
    assert validate_fmu(str(path)) == []
    assert "RFPT_USE_FLOAT" in zipfile.ZipFile(path).read("sources/rfpt_fmu_model.h").decode()


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_wrapper_under_address_and_undefined_behaviour_sanitizers(fmus, golden, tmp_path, fmi):
    """The FMU's own sources driven directly from C (tests/fmu_harness/harness.c) under ASan
    and UBSan: instantiate, reject setting an output, step, save/serialize/restore the state
    halfway, free; the outputs are the golden ones bit for bit."""
    fmu = fmus(fmi)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path)
    harness = Path(__file__).parent / "fmu_harness" / "harness.c"
    exe = tmp_path / "harness"
    cmd = ["gcc", "-std=c99", "-O1", "-g", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror",
           "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
           *(["-DHARNESS_FMI3"] if fmi == "3" else []), "-I", str(tmp_path / "sources"),
           "-include", str(tmp_path / "sources" / f"rfpt_fmi{fmi}.c"), str(harness), "-o",
           str(exe), "-lm"]
    build = subprocess.run(cmd, capture_output=True, text=True)
    if build.returncode != 0 and "sanitize" in build.stderr:
        pytest.skip(f"gcc sanitizer runtimes absent: {build.stderr.strip().splitlines()[-1]}")
    assert build.returncode == 0, build.stderr
    head = golden.head(3000)
    head.inputs.astype("<f8").tofile(tmp_path / "in.bin")
    run = subprocess.run([str(exe), str(tmp_path / "in.bin"), repr(head.dt),
                          str(tmp_path / "out.bin")], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "ERROR: AddressSanitizer" not in run.stderr and "runtime error" not in run.stderr
    assert np.array_equal(np.fromfile(tmp_path / "out.bin", dtype="<f8"), head.u)


@pytest.mark.parametrize(("name", "fmi"), [("vdp_ctc_noisy", "3"), ("vdp_exact_delay", "2"),
                                           ("vdp_double_compartment_aligned_noisy", "3"),
                                           ("motor_double_compartment", "3")])
def test_every_c_variant_replays_bit_for_bit(tmp_path, name, fmi):
    """Plain CTC, exact delay, aligned compartments, the shipped DC motor scenario (eq. 33 with
    the PWM of eq. 34): a 1.5 s run of each (1500 cycles), bit-equal."""
    sc = dataclasses.replace(load_scenario(name), duration=1.5)
    g = golden_of(sc, drive_of(sc))
    assert g.n == 1500
    fmu = export_fmu(sc, tmp_path, fmi=fmi)
    assert validate_fmu(str(fmu)) == []
    has_pwm = g.drive is not None
    res = _replay(fmu, g.inputs, g.dt, outputs=("u", "fault") + (("pwm",) if has_pwm else ()))
    assert np.array_equal(res["u"], g.u)
    assert np.array_equal(res["fault"], g.fault)
    if has_pwm:
        assert np.array_equal(res["pwm"], g.pwm)


def test_two_instances_are_independent(fmus, scenario, golden):
    """No global state: two instances of one FMU, stepped in turn on different inputs, each
    give the golden outputs of their own input sequence."""
    fmu = fmus("3")
    md = read_model_description(str(fmu))
    vr = _vrs(md)
    inputs = [vr[n] for n in INPUTS]
    unzipped = extract(str(fmu))
    a = instantiate_fmu(unzipped, md, fmi_type="CoSimulation")
    b = instantiate_fmu(unzipped, md, fmi_type="CoSimulation")
    try:
        for inst in (a, b):
            inst.enterInitializationMode(startTime=0.0)
            inst.exitInitializationMode()
        ua, ub = [], []
        for k in range(500):
            t = k * golden.dt
            a.setFloat64(inputs, list(golden.inputs[k]))
            b.setFloat64(inputs, list(golden.inputs[1000 + k]))  # another stretch of the run
            a.doStep(t, golden.dt)
            b.doStep(t, golden.dt)
            ua.append(a.getFloat64([vr["u"]])[0])
            ub.append(b.getFloat64([vr["u"]])[0])
    finally:
        a.freeInstance()
        b.freeInstance()
    assert ua == list(golden.u[:500])
    ctrl = Controller(scenario.controller)  # the Python controller from a fresh state
    expected = [ctrl.step(r[0], r[3], r[4], r[5], dq=r[1], ddq=r[2])
                for r in golden.inputs[1000:1500]]
    assert ub == expected and ub != ua


# --- under foreign masters (issue 21): FMUComplianceChecker-style checks with fmpy ----------


def _start(inst, fmi3: bool, t0: float = 0.0) -> None:
    if fmi3:
        inst.enterInitializationMode(startTime=t0)
    else:
        inst.setupExperiment(startTime=t0)
        inst.enterInitializationMode()
    inst.exitInitializationMode()


def master(fmu: Path, inputs: np.ndarray, dt: float, *, t0: float = 0.0,
           accumulate: bool = False, inst=None) -> np.ndarray:
    """A fixed-step co-simulation master written with fmpy: at each step set the recorded
    inputs, ``doStep(t, dt)``, read ``u``.  Its time is ``t0 + k dt`` or, with ``accumulate``,
    ``t += dt`` (as FMUComplianceChecker's master keeps it, rounding error and all).  With
    ``inst`` it steps that (already initialized) instance from its current time on."""
    md = read_model_description(str(fmu))
    vr = _vrs(md)
    fmi3 = md.fmiVersion.startswith("3")
    own = inst is None
    if own:
        inst = instantiate_fmu(extract(str(fmu)), md, fmi_type="CoSimulation")
        _start(inst, fmi3, t0)
    set_real = inst.setFloat64 if fmi3 else inst.setReal
    get_real = inst.getFloat64 if fmi3 else inst.getReal
    u = np.empty(inputs.shape[0])
    t = t0
    try:
        for k in range(inputs.shape[0]):
            if not accumulate:
                t = t0 + k * dt
            set_real([vr[x] for x in INPUTS], list(inputs[k]))
            inst.doStep(t, dt)
            u[k] = get_real([vr["u"]])[0]
            if accumulate:
                t += dt
    finally:
        if own:
            inst.freeInstance()
    return u


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_accumulating_master_time_is_the_same_grid(fmus, golden, fmi):
    """``t += h`` for 20,000 steps (the time drifts off k h by rounding; before, cycle 7983
    ran a step late and the output departed by up to 2119 N): bit-equal to ``t = k h`` and to
    the golden vectors."""
    fmu = fmus(fmi)
    t = 0.0
    for _ in range(golden.n):
        t += golden.dt
    assert t != golden.n * golden.dt  # the drift this master really has
    exact = master(fmu, golden.inputs, golden.dt)
    assert np.array_equal(exact, golden.u)
    assert np.array_equal(master(fmu, golden.inputs, golden.dt, accumulate=True), exact)


@pytest.mark.parametrize("fmi", ["2", "3"])
@pytest.mark.parametrize("t0, accumulate", [(1e6, False), (1e6, True), (1e9, False)])
def test_large_start_time_runs_the_same_cycles(fmus, golden, fmi, t0, accumulate):
    """Start time 1e6 s (1e9 s, the largest the grid serves): the same cycles as from 0 s, bit
    for bit (before, 2994 of 3000 steps at 1e6 s ran no cycle)."""
    head = golden.head(3000)
    got = master(fmus(fmi), head.inputs, head.dt, t0=t0, accumulate=accumulate)
    assert np.array_equal(got, head.u)


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_start_time_outside_the_grid_is_refused(fmus, fmi):
    fmu = fmus(fmi)
    md = read_model_description(str(fmu))
    for t0 in (float("nan"), 2e9):
        inst = instantiate_fmu(extract(str(fmu)), md, fmi_type="CoSimulation")
        try:
            with pytest.raises(Exception, match="enterInitializationMode|EnterInitialization"):
                _start(inst, fmi == "3", t0)
        finally:
            inst.freeInstance()


@pytest.fixture(scope="module")
def lambda20_fmus(scenario, tmp_path_factory):
    """The scenario's FMU exported with lambda = 20, per FMI version."""
    sc = dataclasses.replace(scenario, controller=dataclasses.replace(scenario.controller,
                                                                      lambda_=20.0))
    out = tmp_path_factory.mktemp("lambda20")
    return {fmi: export_fmu(sc, out / fmi, fmi=fmi) for fmi in ("2", "3")}


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_start_values_before_initialization_take_effect(fmus, lambda20_fmus, golden, fmi):
    """``simulate_fmu(start_values={"lambda": 20})`` (fmpy sets it in the instantiated mode,
    as ``fmusim --start-value`` does) equals the FMU exported with lambda = 20, bit for bit;
    before, enterInitializationMode discarded it and the outputs were the untuned ones."""
    head = golden.head(3000)
    sig = _signals(head.inputs, head.dt)
    kw = dict(start_time=0.0, stop_time=head.n * head.dt, step_size=head.dt,
              output_interval=head.dt, input=sig, output=["u", "lambda"])
    tuned = simulate_fmu(str(fmus(fmi)), start_values={"lambda": 20.0}, **kw)
    exported = simulate_fmu(str(lambda20_fmus[fmi]), **kw)
    assert np.array_equal(tuned["u"], exported["u"])
    assert np.all(tuned["lambda"] == 20.0)
    assert not np.array_equal(tuned["u"][1:], head.u)
    # a start value outside the model description's range is refused by fmpy's master too
    with pytest.raises(Exception):  # noqa: B017 - fmpy raises on fmiError
        simulate_fmu(str(fmus(fmi)), start_values={"lambda": 1e6}, **kw)


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_every_tunable_parameter_has_min_and_max(fmus, fmi):
    """The range the C core enforces is the one the model description states."""
    from rfpt.export._fmu_parameters import TUNING_RANGE

    md = read_model_description(str(fmus(fmi)))
    tunable = [v for v in md.modelVariables if v.variability == "tunable"]
    assert {v.name for v in tunable} >= {"lambda", "k_c", "a_c", "tau", "tau_acc", "model_k"}
    for v in tunable:
        lo, hi, start = float(v.min), float(v.max), float(v.start)
        assert lo <= start <= hi, v.name
        assert hi - lo >= start * (TUNING_RANGE - 1 / TUNING_RANGE) - 1e-12 or v.name == "lambda"
    lam = next(v for v in tunable if v.name == "lambda")
    assert float(lam.max) == 1000.0  # 1/dt: the prescription's 1/lambda >= one period


def _faults_of(md) -> str:
    return next(v for v in md.modelVariables if v.name == "fault").description


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_every_fault_code_is_documented(fmus, fmi):
    """All fault codes the controller sets (0-10; 4, 5, 8, 9 occurred undocumented before)
    are in the model description and in docs/fmu.md, from one definition."""
    from rfpt.controllers._common import FAULT_REASONS

    md = read_model_description(str(fmus(fmi)))
    text = _faults_of(md)
    docs = (Path(__file__).resolve().parents[1] / "docs" / "fmu.md").read_text()
    fault = next(v for v in md.modelVariables if v.name == "fault")
    assert (int(fault.min), int(fault.max)) == (min(FAULT_REASONS), max(FAULT_REASONS))
    for code, reason in FAULT_REASONS.items():
        assert f"{code} {reason}" in text
        assert f"- {code}: {reason}\n" in docs


@pytest.fixture(scope="module")
def u_limit_case(scenario, tmp_path_factory):
    """The scenario with guards.u_limit = 500 N (its command reaches 912 N), its golden
    vectors and its FMI 3 FMU."""
    cfg = dataclasses.replace(scenario.controller, guards=dataclasses.replace(
        scenario.controller.guards, u_limit=500.0, max_saturated_cycles=1_000_000))
    sc = dataclasses.replace(scenario, controller=cfg, duration=3.0)
    out = tmp_path_factory.mktemp("ulimit")
    return golden_of(sc), export_fmu(sc, out, fmi="3")


def test_u_limit_clamps_the_output(u_limit_case):
    """``u`` is the controller's command clamped to +-guards.u_limit (the controller's own
    state keeps its command, as in Python, where the actuator limits)."""
    g, fmu = u_limit_case
    got = _replay(fmu, g.inputs, g.dt)["u"]
    assert np.abs(g.u).max() > 500.0  # the limit is reached
    assert np.array_equal(got, np.clip(g.u, -500.0, 500.0))


@pytest.fixture(scope="module")
def state_layout(fmus, tmp_path_factory) -> dict[str, dict[str, int]]:
    """Offsets of the fields of the FMU state (tests/fmu_harness/offsets.c), per FMI version."""
    out = {}
    for fmi in ("2", "3"):
        tmp = tmp_path_factory.mktemp(f"offsets{fmi}")
        with zipfile.ZipFile(fmus(fmi)) as z:
            z.extractall(tmp)
        exe = tmp / "offsets"
        subprocess.run(["gcc", "-std=c99", "-I", str(tmp / "sources"), "-include",
                        str(tmp / "sources" / f"rfpt_fmi{fmi}.c"),
                        str(Path(__file__).parent / "fmu_harness" / "offsets.c"), "-o",
                        str(exe), "-lm"], check=True, capture_output=True)
        lines = subprocess.run([str(exe)], check=True, capture_output=True,
                               text=True).stdout.split("\n")
        out[fmi] = {k.replace("[0]", "").replace(".joint", "").replace(".global", ""): int(v)
                    for k, v in (line.split() for line in lines if line)}
    return out


def _instances(fmu: Path, n: int = 2) -> tuple[Any, list]:
    md = read_model_description(str(fmu))
    unzipped = extract(str(fmu))
    return md, [instantiate_fmu(unzipped, md, fmi_type="CoSimulation") for _ in range(n)]


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_state_restored_into_a_fresh_instance_continues_bit_equal(fmus, golden, fmi):
    """A state saved in one instance (mid-run, after a retune) and restored into a fresh one
    that was never initialized: the fresh one continues bit-equal (the mode is part of the
    state; before, its next doStep failed), through the state object and its serialized bytes."""
    fmu = fmus(fmi)
    md, (a, b, c) = _instances(fmu, 3)
    vr = _vrs(md)
    fmi3 = fmi == "3"
    try:
        _start(a, fmi3)
        master(fmu, golden.inputs[:500], golden.dt, inst=a)
        (a.setFloat64 if fmi3 else a.setReal)([vr["lambda"]], [12.0])
        saved = a.getFMUState() if fmi3 else a.getFMUstate()
        blob = a.serializeFMUState(saved) if fmi3 else a.serializeFMUstate(saved)
        want = master(fmu, golden.inputs[500:1500], golden.dt, t0=500 * golden.dt, inst=a)
        assert not np.array_equal(want, golden.u[500:1500])  # the retune is in the state
        (b.setFMUState if fmi3 else b.setFMUstate)(saved)  # the object, across instances
        state_c = c.deserializeFMUState(blob) if fmi3 else c.deSerializeFMUstate(blob)
        (c.setFMUState if fmi3 else c.setFMUstate)(state_c)  # the bytes, in a fresh one
        for inst in (b, c):
            assert (inst.getFloat64 if fmi3 else inst.getReal)([vr["lambda"]]) == [12.0]
            got = master(fmu, golden.inputs[500:1500], golden.dt, t0=500 * golden.dt,
                         inst=inst)
            assert np.array_equal(got, want)
    finally:
        for inst in (a, b, c):
            inst.freeInstance()


def _crafted(blob: bytes, layout: dict[str, int], case: str) -> bytes:
    """The serialized state with one field set to what no run of this FMU leaves."""
    raw = bytearray(blob)
    real = "<d" if layout["real_size"] == 8 else "<f"

    def put(field: str, fmt: str, value, extra: int = 0) -> None:
        struct.pack_into(fmt, raw, layout[field] + extra, value)

    if case == "next_cycle=-1e8":
        put("next_cycle", "<q", -100_000_000)
    elif case == "next_cycle+1":
        put("next_cycle", "<q", struct.unpack_from("<q", raw, layout["next_cycle"])[0] + 1)
    elif case == "t_start=nan":
        put("t_start", "<d", float("nan"))
    elif case == "t=inf":
        put("t", "<d", float("inf"))
    elif case == "mode=7":
        put("mode", "<i", 7)
    elif case == "active=2":
        put("active", "<i", 2)
    elif case == "order=9":
        put("params", "<i", 9, layout["params.order"])
    elif case == "lambda=1e6":
        put("param_real", "<d", 1e6, 8)  # dt, then lambda
    elif case == "hist=nan":
        put("state.core.hist", real, float("nan"))
    elif case == "started=5":
        put("state.core.started", "<i", 5)
    elif case == "missed=-1":
        put("state.core.missed", "<i", -1)
    elif case == "fault=99":
        put("state.core.diag.fault", "<i", 99)
    elif case == "cycle_fault=99":
        put("state.core.fault", "<i", 99)
    elif case == "u=nan":
        put("u", "<d", float("nan"))
    else:
        raise AssertionError(case)
    return bytes(raw)


CRAFTED = ["next_cycle=-1e8", "next_cycle+1", "t_start=nan", "t=inf", "mode=7", "active=2",
           "order=9", "lambda=1e6", "hist=nan", "started=5", "missed=-1", "fault=99",
           "cycle_fault=99", "u=nan"]


@pytest.mark.parametrize("fmi", ["2", "3"])
def test_crafted_states_are_refused(fmus, golden, state_layout, fmi):
    """Serialized states that no run of this FMU can leave (a cycle index off the time grid,
    a NaN start time, an unknown mode, a bad parameter block or controller state) are refused
    with fmiError on deserialization, and the instance goes on unchanged; the untouched bytes
    are accepted (so the offsets are right)."""
    fmu = fmus(fmi)
    layout = state_layout[fmi]
    md, (a,) = _instances(fmu, 1)
    fmi3 = fmi == "3"
    try:
        _start(a, fmi3)
        master(fmu, golden.inputs[:300], golden.dt, inst=a)
        saved = a.getFMUState() if fmi3 else a.getFMUstate()
        blob = a.serializeFMUState(saved) if fmi3 else a.serializeFMUstate(saved)
        assert len(blob) == layout["size"]
        deserialize = a.deserializeFMUState if fmi3 else a.deSerializeFMUstate
        for case in CRAFTED:
            with pytest.raises(Exception, match="[Dd]e[Ss]erialize"):
                deserialize(_crafted(blob, layout, case))
        (a.setFMUState if fmi3 else a.setFMUstate)(deserialize(blob))
        got = master(fmu, golden.inputs[300:600], golden.dt, t0=300 * golden.dt, inst=a)
        assert np.array_equal(got, golden.u[300:600])
    finally:
        a.freeInstance()
