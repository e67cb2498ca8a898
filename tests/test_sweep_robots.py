"""Sweeps over robot scenarios (plants with n joints): every point validated by the one
scenario reader, the runs those of Scenario.simulate, in-process or on a real Dask
LocalCluster."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from rfpt.cli import main as cli_main
from rfpt.experiments import apply_overrides, load_scenario, scenario_from_dict
from rfpt.sweep import SweepError, run_sweep, sweep_from_dict
from rfpt.sweep._runner import robot_metrics

ARM = {
    "name": "arm_lambda_noise",
    "base": "arm2_benchmark",
    "fixed": {"duration": 0.5, "sensor": {"noise_sigma": 1.0e-4}},
    "sweep": {"chunk_size": 3},
    "axes": {"controller.lambda": [12.0, 16.0], "seed": {"range": [1, 4]}},
}


def _single(base: str, over: dict, seed: int):
    import tomllib

    rs = load_scenario(base)
    doc = tomllib.loads(open(rs.base_dir / f"{base}.toml", encoding="utf-8").read())
    return scenario_from_dict(apply_overrides(doc, over), rs.base_dir).simulate(seed=seed)


def test_arm_sweep_is_the_single_runs(tmp_path):
    ds = run_sweep(sweep_from_dict(ARM), tmp_path / "arm", progress=False, report=False)
    assert ds["max_error"].dims == ("controller.lambda", "seed")
    assert ds["joint_max_error"].dims == ("controller.lambda", "seed", "joint")
    assert ds["joint"].values.tolist() == [0, 1]
    assert ds.attrs["complete"] == 1 and int(ds["run_done"].sum()) == 6
    for lam in (12.0, 16.0):
        for seed in (1, 2, 3):
            run = _single("arm2_benchmark", {"duration": 0.5, "sensor.noise_sigma": 1e-4,
                                             "controller.lambda": lam}, seed)
            row = ds.sel({"controller.lambda": lam, "seed": seed})
            want = robot_metrics(run)
            assert float(row["max_error"]) == float(np.max(run.max_error)) == want[0]
            assert float(row["steady_state_max_error"]) == float(
                np.max(run.steady_state_max_error))
            assert float(row["rms_error"]) == run.metrics().rms_error  # one definition
            # every joint's metrics along a joint dimension
            assert np.array_equal(row["joint_max_error"].values, run.max_error)
            assert np.array_equal(row["joint_rms_error"].values,
                                  [m.rms_error for m in run.joint_metrics()])
            assert int(row["steps"]) == run.t.size == 500
            assert int(row["diverged"]) == 0
    # a larger Lambda tracks better on every seed (the sweep's numbers are real runs)
    assert (ds["max_error"].sel({"controller.lambda": 16.0})
            < ds["max_error"].sel({"controller.lambda": 12.0})).all()
    # seeds differ (the noise reaches the runs)
    assert np.unique(ds["rms_error"].values).size == 6


def test_arm_sweep_on_a_local_cluster_is_in_process(tmp_path):
    local = run_sweep(sweep_from_dict(ARM), tmp_path / "local", progress=False, report=False)
    dist = run_sweep(sweep_from_dict(ARM), tmp_path / "dask", workers=2, progress=False,
                     report=False)
    assert dist.attrs["complete"] == 1
    xr.testing.assert_identical(dist, local)


def test_mujoco_pinocchio_sweep(tmp_path):
    pytest.importorskip("mujoco")
    pytest.importorskip("pinocchio")
    doc = {"name": "mj", "base": "arm2_mujoco_pinocchio", "fixed": {"duration": 0.2},
           "axes": {"controller.tau": [1.0e-3, 2.0e-3]}}
    ds = run_sweep(sweep_from_dict(doc), tmp_path / "mj", progress=False, report=False)
    for tau in (1.0e-3, 2.0e-3):
        run = _single("arm2_mujoco_pinocchio", {"duration": 0.2, "controller.tau": tau}, 0)
        assert float(ds["max_error"].sel({"controller.tau": tau})) == robot_metrics(run)[0]
    assert np.all(np.isfinite(ds["max_error"].values))


@pytest.mark.parametrize("axis, values, named", [
    ("controller.variant", ["nope"], "controller.variant"),
    ("plant.m1", [1.0, -2.0], "plant.m1"),
    ("controller.no_such_field", [1.0], "controller"),
])
def test_bad_robot_axis_is_one_line_naming_it(axis, values, named):
    doc = {**ARM, "axes": {axis: values}}
    with pytest.raises(SweepError) as err:
        sweep_from_dict(doc)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("axes.") and named in msg


def test_cli_sweeps_a_robot_scenario(tmp_path, capsys):
    f = tmp_path / "arm.toml"
    f.write_text('name = "cli"\nbase = "arm2_benchmark"\n[fixed]\nduration = 0.2\n'
                 '[axes]\n"controller.k_c" = [1.0e5, 2.0e5]\n', encoding="utf-8")
    assert cli_main(["sweep", str(f), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    ds = xr.open_dataset(tmp_path / "out" / "sweep.nc")
    assert ds["max_error"].shape == (2,) and np.all(np.isfinite(ds["max_error"].values))
    ds.close()
