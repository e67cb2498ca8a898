"""User approximate models (issue 11 item 3): ``rfpt.Model.from_function`` through the
specialized controller step, in simulate, the per-step API, the batch engine, scenarios."""

from __future__ import annotations

import dataclasses
import math
import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

import rfpt
from rfpt.cli import main
from rfpt.controllers import SMCConfig
from rfpt.experiments import load_scenario
from rfpt.export import (
    HEADER_NAME,
    HostController,
    build_host_library,
    export_scenario,
    load_golden,
)
from rfpt.plants._load import load_object

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "user_plant"
VDP_REF = f"{EXAMPLE / 'vdp_model.py'}:vdp_inverse"
# loaded exactly as the scenario vdp_model.toml loads it: one function, one compiled copy
vdp_inverse = load_object("controller.model.function", VDP_REF)
TABLE1 = {"k": 100.0, "a": 1.0, "b1": 1.0, "b2": 2.0, "m": 1.0}


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(EXAMPLE / "vdp_model.toml")


@pytest.fixture(scope="module")
def builtin(scenario):
    """The same scenario with the built-in van_der_pol model."""
    ctrl = dataclasses.replace(scenario.controller, model="van_der_pol", model_params=TABLE1)
    return dataclasses.replace(scenario, controller=ctrl, duration=1.0)


def _run(sc, controller=None):
    return rfpt.simulate(sc.plant, controller or sc.controller, sc.trajectory, sc.duration,
                         sensor=sc.sensor, actuator=sc.actuator, seed=sc.seed,
                         substeps=sc.substeps)


def test_scenario_names_user_model(scenario):
    m = scenario.controller.model
    assert isinstance(m, rfpt.Model) and m.compiled
    assert m.params.tolist() == list(TABLE1.values())
    assert m.param_names == tuple(TABLE1)


def test_compiled_user_model_equals_builtin(scenario, builtin):
    ref = _run(builtin)
    got = _run(dataclasses.replace(scenario, duration=1.0))
    assert np.isfinite(ref.data).all()
    assert np.max(np.abs(got.data - ref.data)) <= 1e-12
    assert np.max(np.abs(got.metrics_array - ref.metrics_array)) <= 1e-12


def test_smc_and_ctc_use_the_user_model(scenario, builtin):
    """SMC and CTC reach the model through the same specialized step (one compiled loop)."""
    model = scenario.controller.model
    for ref_cfg, usr_cfg in (
            (SMCConfig(lambda_=16.0, k=50.0, phi=0.05), SMCConfig(lambda_=16.0, k=50.0,
                                                                  phi=0.05, model=model)),
            (rfpt.CTCConfig(), rfpt.CTCConfig(model=model))):
        ref = _run(builtin, ref_cfg)
        got = _run(builtin, usr_cfg)
        assert np.isfinite(ref.q).all() and np.abs(ref.q).max() > 0.1
        np.testing.assert_allclose(got.data, ref.data, rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("config", [rfpt.RFPTConfig, rfpt.CTCConfig, SMCConfig])
def test_configs_declare_that_model_takes_a_user_model(config):
    """The annotation and the docstring of ``model`` name rfpt.Model next to the built-ins."""
    import typing

    hint = typing.get_type_hints(config)["model"]
    assert rfpt.Model in typing.get_args(hint)
    if config is SMCConfig:  # one axis only
        assert typing.Literal["van_der_pol", "affine"] in typing.get_args(hint)
        assert re.search(r'model : \{"van_der_pol", "affine"\} or Model\n', config.__doc__)
        return
    assert typing.Literal["van_der_pol", "affine", "arm2", "none"] in typing.get_args(hint)
    assert re.search(r'model : \{"van_der_pol", "affine", "arm2", "none"\}, Arm2Parameters, '
                     r'Model or robot model\n', config.__doc__)


def test_python_user_model_equals_builtin_to_rounding(builtin):
    model = rfpt.Model.from_function(vdp_inverse, params=TABLE1, compiled=False)
    assert not model.compiled
    sc = dataclasses.replace(builtin, duration=0.3)
    ref = _run(sc)
    got = _run(sc, dataclasses.replace(sc.controller, model=model))
    np.testing.assert_allclose(got.data, ref.data, rtol=1e-9, atol=1e-12)


def test_per_step_controller_with_user_model(scenario, builtin):
    ref = rfpt.Controller(builtin.controller)
    usr = rfpt.Controller(scenario.controller)
    for i in range(200):
        t = i * 1e-3
        q = 0.3 * math.sin(7.0 * t)
        a = ref.step(q, math.sin(10 * t), 10 * math.cos(10 * t), -100 * math.sin(10 * t))
        b = usr.step(q, math.sin(10 * t), 10 * math.cos(10 * t), -100 * math.sin(10 * t))
        assert abs(a - b) <= 1e-12 * max(1.0, abs(a))
    # the controller's state (not the scratch of the user model's calls) is the same
    from rfpt.controllers._rfpt_config import scratch_offset

    end = scratch_offset(1)
    assert np.array_equal(ref.state[:end], usr.state[:end], equal_nan=True)


def test_batch_engine_with_user_model(scenario, builtin):
    usr = dataclasses.replace(scenario, duration=1.0)
    seeds = [1, 2, 3]
    res = rfpt.simulate_batch([usr] * 3, seeds=seeds)
    ref = rfpt.simulate_batch([builtin] * 3, seeds=seeds)
    assert np.max(np.abs(res.metrics_array - ref.metrics_array)) <= 1e-12
    one = _run(dataclasses.replace(usr, seed=2))
    assert np.max(np.abs(res.metrics_array[1] - one.metrics_array)) <= 1e-12


def test_pendulum_example_model_loads():
    sc = load_scenario(EXAMPLE / "pendulum_model.toml")
    m = sc.controller.model
    assert m.compiled and m.param_names == ("m", "l", "b", "g")
    sys.path.insert(0, str(EXAMPLE))
    try:
        from pendulum import pendulum_inverse, pendulum_rhs
    finally:
        sys.path.remove(str(EXAMPLE))
    # the inverse of the plant with the plant's own parameters: the acceleration comes back
    p = np.array([1.0, 0.5, 0.1, 9.81])
    dx = np.zeros(2)
    u = pendulum_inverse(2.0, 0.3, 0.4, p)
    pendulum_rhs(0.0, np.array([0.4, 0.3]), u, p, dx)
    assert dx[1] == pytest.approx(2.0, rel=1e-12)


def test_pendulum_example_user_plant_and_user_model_run(capsys, tmp_path):
    """Both hooks specialized at once: the compiled pendulum rhs and its compiled inverse."""
    assert main(["run", str(EXAMPLE / "pendulum_model.toml"), "--out", str(tmp_path)]) == 0
    line = capsys.readouterr().out
    err = float(line.split("steady-state max error ")[1].split(";")[0])
    assert 0.0 < err < 0.01  # rad; the affine model of pendulum_rhs.toml: 0.002369


def _bad_inverse_3(ddq, dq, q):
    return ddq


def _bad_inverse_nan(ddq, dq, q, p):
    return math.nan


def _bad_inverse_array(ddq, dq, q, p):
    return np.array([ddq, dq])


@pytest.mark.parametrize(("func", "params", "pattern"), [
    (_bad_inverse_3, None, r"^model\.function must be .*4 arguments"),
    (_bad_inverse_nan, None, r"^model\.function must be .*finite"),
    (_bad_inverse_array, None, r"^model\.function must be .*one number"),
    (vdp_inverse, [1.0] * 4097, r"^model\.params must be .*at most 4096"),
    (vdp_inverse, {"k": math.inf}, r"^model\.params\.k must be "),
    (42, None, r"^model\.function must be "),
])
def test_bad_models_are_one_line_errors(func, params, pattern):
    with pytest.raises(ValueError, match=pattern) as info:
        rfpt.Model.from_function(func, params=params)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(("function", "pattern"), [
    ("no_such_module_xyz:f", r"controller\.model\.function must be .*no_such_module_xyz"),
    ("vdp_model.py:missing", r"controller\.model\.function must be a name defined in"),
    ("missing_file.py:f", r"controller\.model\.function must be .*existing file"),
])
def test_scenario_bad_model_reference_exits_2(tmp_path, capsys, function, pattern):
    text = (EXAMPLE / "vdp_model.toml").read_text().replace(
        'function = "vdp_model.py:vdp_inverse"', f'function = "{function}"')
    (tmp_path / "vdp_model.py").write_text((EXAMPLE / "vdp_model.py").read_text())
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rfpt: error: ")
    assert re.search(pattern, err[0]), err[0]


@pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")
def test_export_c_writes_the_model_prototype_that_gcc_builds_and_replays(scenario, tmp_path,
                                                                          capsys):
    """`rfpt export c` on a user model: rfpt_user_model.h, the prototype of the firmware hook;
    with the user's C implementation (vdp_model.c) the firmware replays the golden vectors of
    the scenario's Python run bit for bit."""
    out = tmp_path / "c"
    sc = dataclasses.replace(scenario, duration=0.5)
    written = export_scenario(sc, out, golden=True, source="vdp_model.toml")
    proto = written["user_model"].read_text()
    assert ("void rfpt_user_model(const RFPT_REAL *p, int n, const RFPT_REAL *ddq_def,"
            in proto) and "p[4] = m" in proto
    config = (out / HEADER_NAME).read_text()
    assert '#include "rfpt_user_model.h"' in config and ".model_fn = rfpt_user_model" in config
    lib = build_host_library(out / HEADER_NAME, "double", tmp_path / "build",
                             extra_sources=(EXAMPLE / "vdp_model.c",))
    host = HostController(lib)
    assert host.check() == 0
    g = load_golden(out / "golden.npz")
    got = host.replay(g.inputs, g.drive)
    assert np.isfinite(g.u).all() and np.abs(g.u).max() > 0
    np.testing.assert_array_equal(got.u, g.u)
    np.testing.assert_array_equal(got.fault, g.fault)
    # the header only declares it: without the user's implementation the build fails
    with pytest.raises(RuntimeError, match="rfpt_user_model"):
        build_host_library(out / HEADER_NAME, "double", tmp_path / "build2",
                           extra_flags=("-Wl,--no-undefined",))
    # the command line writes the same two headers
    assert main(["export", "c", str(EXAMPLE / "vdp_model.toml"), "--out",
                 str(tmp_path / "cli")]) == 0
    printed = capsys.readouterr().out
    assert "rfpt_user_model.h" in printed and "rfpt_config.h" in printed


def vdp_rhs(t, x, u, p, dx):
    """The built-in van der Pol plant (eq. 31) as a user's right-hand side."""
    k, a, b1, b2, m = p[0], p[1], p[2], p[3], p[4]
    dx[0] = x[1]
    dx[1] = (-k * x[0] + b1 * (a * a - x[0] * x[0]) * x[1] - b2 * x[1] + u) / m


def _user_vdp_plant(builtin_plant):
    return rfpt.Plant.from_function(vdp_rhs, x0=builtin_plant.x0, params=builtin_plant.params)


def test_tune_mismatch_keeps_a_user_plant(builtin):
    from rfpt.tune._problem import draw_mismatch

    user = _user_vdp_plant(builtin.plant)
    drawn = draw_mismatch(user, 3, seed=5, spread=0.2)
    ref = draw_mismatch(builtin.plant, 3, seed=5, spread=0.2)
    for d, r in zip(drawn, ref, strict=True):
        assert d.impl is user.impl and d.kind == user.kind
        np.testing.assert_array_equal(d.params, r.params)
        x = d.advance(d.x0 + [0.1, 0.0], 3.0, 0.0, 1e-3)
        np.testing.assert_allclose(x, r.advance(r.x0 + [0.1, 0.0], 3.0, 0.0, 1e-3),
                                   rtol=1e-12, atol=1e-15)


def test_pil_host_plant_steps_a_user_plant_like_the_builtin(builtin):
    from rfpt.pil import HostPlant

    user_sc = dataclasses.replace(builtin, plant=_user_vdp_plant(builtin.plant))
    a, b = HostPlant(builtin, 300), HostPlant(user_sc, 300)
    for k in range(300):
        t = k * 1e-3
        sa, sb = a.sample(k, t), b.sample(k, t)
        np.testing.assert_allclose(sb, sa, rtol=1e-12, atol=1e-13)
        u = 50.0 * math.sin(20.0 * t)
        a.u_applied = b.u_applied = a.actuate(u)
        if k % 50 == 7:  # a period split by an event
            a.advance(t, t + 4e-4)
            b.advance(t, t + 4e-4)
            a.advance(t + 4e-4, t + 1e-3)
            b.advance(t + 4e-4, t + 1e-3)
        else:
            a.period(t)
            b.period(t)
    assert np.abs(a.x).max() > 1e-3
    np.testing.assert_allclose(b.x, a.x, rtol=1e-11, atol=1e-13)


def test_pil_refuses_a_user_model_in_one_line(scenario, tmp_path):
    from rfpt.pil import run_pil

    with pytest.raises(ValueError, match=r"^controller\.model must be a built-in model for "
                                         r"rfpt pil") as info:
        run_pil(scenario, tmp_path)
    assert "\n" not in str(info.value)


def test_export_fmu_refuses_a_user_model_in_one_line(scenario):
    from rfpt.export._fmu import fmu_parameters

    with pytest.raises(ValueError, match=r"^controller\.model must be a built-in model for "
                                         r"rfpt export fmu"):
        fmu_parameters(scenario.controller)


def test_sweep_axis_over_user_model_params(scenario):
    s2 = scenario.with_overrides({"controller.model.params.k": 120.0})
    assert s2.controller.model.params.tolist() == [120.0, 1.0, 1.0, 2.0, 1.0]
    assert s2.controller.model.identity() == scenario.controller.model.identity()


def test_model_pickles_by_reference_for_workers(scenario):
    """Sweep workers get the model by reference to the user's file: the same compiled copy."""
    import pickle

    m = scenario.controller.model
    back = pickle.loads(pickle.dumps(m))
    assert back.identity() == m.identity() and back.impl.func is m.impl.func
    np.testing.assert_array_equal(back.params, m.params)


def test_response_slope_uses_the_user_model(scenario, builtin):
    """rfpt tune and rfpt analyze convergence evaluate the model along a run (eq. 16)."""
    from rfpt.analysis._convergence import response_slope_along_run

    sc = dataclasses.replace(builtin, duration=0.05)
    res = rfpt.simulate(sc.plant, sc.controller, sc.trajectory, sc.duration, sensor=sc.sensor,
                        seed=1, substeps=sc.substeps, log_every=1)
    ref = response_slope_along_run(res, sc.plant, sc.controller)
    got = response_slope_along_run(res, sc.plant, scenario.controller)
    assert np.isfinite(ref[1:]).all()
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=0.0)


def test_rfpt_tune_runs_on_a_user_plant(tmp_path, capsys):
    """`rfpt tune --robust` draws mismatched copies of the plant: a user plant keeps its
    function (it used to be rebuilt by kind and fail)."""
    out = tmp_path / "tune"
    assert main(["tune", str(EXAMPLE / "pendulum_rhs.toml"), "--out", str(out), "--trials",
                 "1", "--robust", "1", "--quiet", "--storage", "memory"]) == 0
    doc = __import__("json").loads((out / "result" / "tune.json").read_text())
    assert doc["n_trials"] == 1


def test_compare_linearizes_a_user_model():
    """rfpt compare sets its baselines from the model's linearization at rest: for a user's
    model, the central differences of its inverse (it was a KeyError 'a_m')."""
    from rfpt.compare import plant_context

    mass, damping, stiffness = plant_context(str(EXAMPLE / "vdp_model.toml")).linear_model()
    p = TABLE1
    assert mass == pytest.approx(p["m"], rel=1e-6)
    assert damping == pytest.approx(p["b2"] - p["b1"] * p["a"] ** 2, rel=1e-6)
    assert stiffness == pytest.approx(p["k"], rel=1e-6)
