"""URDF robots at compiled speed (issue 23, items 2-3): the rigid-body table as a plant kind of
the one compiled loop and as the controller's model kind, equal to the Pinocchio-stepped loop;
its batch bit-equal to the single runs; the RK4 sub-step rule on the xArm7; the per-step
controller with a table model; bad input."""

from __future__ import annotations

import copy

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from rfpt import Controller, RFPTConfig, cli  # noqa: E402
from rfpt._validate import ConfigError  # noqa: E402
from rfpt.experiments._scenario import scenario_from_dict  # noqa: E402
from rfpt.plants._dispatch import PLANT_TABLE  # noqa: E402
from rfpt.plants._pinocchio import PinocchioModel  # noqa: E402
from rfpt.plants._rigid_body import RigidBodyModel, table_of_model  # noqa: E402
from rfpt.plants._robot_files import asset_path  # noqa: E402
from rfpt.plants._robot_plants import PinocchioPlant  # noqa: E402
from rfpt.plants._urdf import example_robot_data_path  # noqa: E402
from rfpt.plants._user import PLANT_STEPPER  # noqa: E402
from rfpt.sim import simulate_batch, table_plant  # noqa: E402

try:
    UR5 = str(example_robot_data_path("ur_description/urdf/ur5_robot.urdf"))
    XARM7 = str(example_robot_data_path("xarm_description/urdf/xarm7.urdf"))
except ConfigError:  # pragma: no cover - the robots extra
    pytest.skip("example-robot-data is not installed", allow_module_level=True)

MODEL_ERRORS = [
    {"link": "wrist_3_link", "payload": {"mass": 0.5, "com": [0.0, 0.0, 0.05],
                                         "inertia": [4e-4, 4e-4, 2e-4]}},
    {"link": "forearm_link", "mass_scale": 0.8},
    {"link": "upper_arm_link", "com_shift": [0.01, 0.0, -0.02]},
]


def ur5_doc(duration: float = 0.3, engine: str = "compiled") -> dict:
    """A UR5 scenario (test-local): Pinocchio plant, RFPT with a perturbed Pinocchio model."""
    return {
        "name": "ur5_table", "duration": duration, "seed": 3,
        "plant": {"kind": "pinocchio", "urdf": UR5, "engine": engine},
        "controller": {
            "kind": "rfpt", "variant": "double_compartment_aligned",
            "deformation": "projection", "lambda": 16.0, "order": 3, "k_c": 1.0e5, "b_c": -1,
            "a_c": 9.0e-6, "dt": 0.001, "tau": 0.001,
            "model": {"kind": "pinocchio", "urdf": UR5, "engine": engine,
                      "perturbations": copy.deepcopy(MODEL_ERRORS)}},
        "trajectory": {"kind": "cosine", "amplitude": [30.0, 20.0, 25.0, 30.0, 30.0, 45.0],
                       "offset": [0.0, -60.0, 60.0, 0.0, 30.0, 0.0], "frequency": 0.5},
        "sensor": {"noise_sigma": 1.0e-4},
        "simulation": {"substeps": 4},
    }


@pytest.fixture(scope="module")
def ur5_runs():
    compiled = scenario_from_dict(ur5_doc(), None)
    stepped = scenario_from_dict(ur5_doc(engine="pinocchio"), None)
    return compiled, stepped, compiled.simulate(), stepped.simulate()


def test_ur5_compiled_loop_equals_the_pinocchio_stepped_loop(ur5_runs):
    compiled, stepped, rc, rs = ur5_runs
    assert compiled.plant.kind == PLANT_TABLE and stepped.plant.kind == PLANT_STEPPER
    assert isinstance(compiled.controller.model, RigidBodyModel)
    assert isinstance(stepped.controller.model, PinocchioModel)
    q_c, q_s = np.asarray(rc.q), np.asarray(rs.q)
    assert q_c.shape == (300, 6) and np.all(np.isfinite(q_c))
    assert np.max(np.abs(q_c - q_s)) <= 1e-9
    u_c, u_s = np.asarray(rc.u_command), np.asarray(rs.u_command)
    assert np.max(np.abs(u_c - u_s)) <= 1e-6 * np.max(np.abs(u_s))
    assert not rc.metrics().diverged and rc.metrics().max_error < 0.05


def test_arm6_pinocchio_plant_compiled_equals_stepped():
    from rfpt._validate import read_toml
    from rfpt.experiments import SCENARIO_DIR

    doc = dict(read_toml(SCENARIO_DIR / "arm6_mujoco_pinocchio.toml", "scenario", ConfigError))
    doc["duration"] = 0.3
    doc["plant"] = {"kind": "pinocchio", "urdf": "arm6.urdf"}
    both = []
    for engine in ("compiled", "pinocchio"):
        d = copy.deepcopy(doc)
        d["plant"]["engine"] = engine
        d["controller"]["model"]["engine"] = engine
        both.append(scenario_from_dict(d, SCENARIO_DIR).simulate())
    q_c, q_s = (np.asarray(r.q) for r in both)
    assert np.all(np.isfinite(q_c)) and np.max(np.abs(q_c - q_s)) <= 1e-9


def test_table_plant_advance_equals_pinocchio_plant_step():
    model = PinocchioModel(asset_path("arm6.urdf"))
    plant = table_plant(table_of_model(model), q0=np.full(6, 0.3))
    stepper = PinocchioPlant(model, dt=1e-3, n_sub=4)
    stepper.reset(np.full(6, 0.3), np.zeros(6))
    x = plant.reset()
    tau = np.array([1.0, -2.0, 0.5, 0.1, -0.2, 0.05])
    for k in range(20):
        x = plant.advance(x, tau, k * 1e-3, 1e-3, substeps=4)
        stepper.step(tau)
    assert np.max(np.abs(x - np.concatenate([stepper.q, stepper.dq]))) <= 1e-12
    dx = plant.derivative(0.0, x, tau)
    assert np.allclose(dx[6:], model.forward_dynamics(x[:6], x[6:], tau), rtol=1e-10,
                       atol=1e-10)


def test_batch_of_table_plants_on_2_threads_is_bit_equal_to_single_runs(ur5_runs):
    base = ur5_doc(duration=0.2)
    scenarios = []
    for mass in (0.0, 0.5, 1.0, 2.0):
        d = copy.deepcopy(base)
        d["plant"]["perturbations"] = [{"link": "tool0", "payload": {"mass": mass + 0.1}}]
        scenarios.append(scenario_from_dict(d, None))
    batch = simulate_batch(scenarios, threads=2)
    for i, sc in enumerate(scenarios):
        single = sc.simulate()
        assert np.array_equal(batch.metrics_array[i], single.metrics_array)
    assert len({float(m) for m in batch.metrics_array[:, 0]}) == 4  # the payloads differ


def test_rfpt_run_and_sweep_on_a_urdf_robot_go_compiled(tmp_path):
    import tomli_w
    import xarray as xr

    from rfpt.sweep._runner import stepped_in_python

    scenario = tmp_path / "ur5.toml"
    scenario.write_bytes(tomli_w.dumps(ur5_doc(duration=0.2)).encode())
    assert cli.main(["run", str(scenario), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    assert not stepped_in_python(scenario_from_dict(ur5_doc(duration=0.2), None))
    sweep = tmp_path / "sweep.toml"
    sweep.write_bytes(tomli_w.dumps({
        "name": "ur5_payload", "base": str(scenario),
        "sweep": {"mode": "monte_carlo", "samples": 4, "seed": 1},
        "axes": {"plant.perturbations.0.payload.mass": {"uniform": [0.1, 2.0]},
                 "controller.model.perturbations.1.mass_scale": {"uniform": [0.7, 1.3]}},
        "fixed": {"plant.perturbations": [{"link": "tool0", "payload": {"mass": 1.0}}]},
    }).encode())
    out = tmp_path / "sw"
    assert cli.main(["sweep", str(sweep), "--out", str(out), "--threads", "2", "--quiet",
                     "--no-report"]) == 0
    ds = xr.open_dataset(out / "sweep.nc")
    assert ds.sizes["sample"] == 4 and np.all(np.isfinite(ds["max_error"].values))


def test_xarm7_substeps_beyond_the_rk4_bound_are_refused():
    doc = ur5_doc(duration=0.1)
    doc["plant"]["urdf"] = XARM7
    doc["controller"] = {"kind": "ctc", "lambda": 16.0, "dt": 0.001,
                         "model": {"kind": "pinocchio", "urdf": XARM7}}
    doc["trajectory"] = {"kind": "cosine", "amplitude": [10.0] * 7, "offset": [0.0] * 7,
                         "frequency": 0.5}
    for engine in ("compiled", "pinocchio"):
        doc["plant"]["engine"] = engine
        with pytest.raises(ConfigError) as err:
            scenario_from_dict(doc, None)
        text = str(err.value)
        assert "\n" not in text and text.startswith(
            "simulation.substeps: must be at least 7 for this plant"), text
        assert "got 4" in text
    doc["plant"]["engine"] = "compiled"
    doc["simulation"]["substeps"] = 7
    run = scenario_from_dict(doc, None).simulate()
    assert not run.metrics().diverged and np.all(np.isfinite(np.asarray(run.q)))


@pytest.mark.parametrize("pert, message", [
    ({"link": "forearm_link", "mass_scale": -1.0},
     "plant.perturbations[0].mass_scale must be a finite number > 0, got -1.0"),
    ({"link": "no_such_link", "payload": {"mass": 1.0}},
     "plant.perturbations[0].link must be a link of the URDF"),
    ({"link": "tool0", "payload": {"mass": 1.0, "inertia": [0.1, 0.1, 0.5]}},
     "plant.perturbations[0].payload.inertia must be a physically consistent inertia"),
    ({"link": "tool0", "payload": {"mass": 1.0, "inertia": [-0.1, 0.1, 0.1]}},
     "plant.perturbations[0].payload.inertia must be a physically consistent inertia"),
])
def test_bad_perturbations_of_a_scenario_are_one_line_errors(pert, message):
    doc = ur5_doc()
    doc["plant"]["perturbations"] = [pert]
    with pytest.raises(ConfigError) as err:
        scenario_from_dict(doc, None)
    text = str(err.value)
    assert "\n" not in text and text.startswith(message), text


def test_table_inertia_not_positive_definite_after_a_perturbation_is_refused():
    table = table_of_model(PinocchioModel(UR5))
    with pytest.raises(ConfigError) as err:
        table.perturbed([{"link": "forearm_link", "inertia": [0.1, 0.1, 0.5]}])
    assert str(err.value).startswith("model.perturbations[0].inertia must be a change leaving "
                                     "the inertia of link 'forearm_link' positive definite")


def test_per_step_controller_with_a_table_model_equals_the_pinocchio_model():
    pm = PinocchioModel(UR5, MODEL_ERRORS)
    kw = dict(variant="double_compartment_aligned", deformation="projection", lambda_=16.0,
              k_c=1e5, b_c=-1, a_c=9e-6, dt=1e-3, tau=1e-3)
    ctrls = [Controller(RFPTConfig(model=m, **kw)) for m in (
        pm, RigidBodyModel(table_of_model(pm)), table_of_model(pm))]
    rng = np.random.default_rng(0)
    for k in range(50):
        q = 0.2 * np.sin(0.01 * k) + 1e-4 * rng.standard_normal(6)
        qn = np.full(6, 0.2 * np.sin(0.01 * k))
        outs = [c.step(q, qn, 0.002 * np.cos(0.01 * k), 0.0) for c in ctrls]
        for u in outs[1:]:
            assert np.allclose(u, outs[0], rtol=1e-9, atol=1e-9)
    with pytest.raises(ConfigError, match="^q must be a vector of 6 joint values"):
        ctrls[1].step([0.0, 0.0], qn)
    assert isinstance(ctrls[1].step([0.0] * 6, 0.1 * np.ones(6), 0.0, 0.0), np.ndarray)
