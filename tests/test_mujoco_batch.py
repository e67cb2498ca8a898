"""MuJoCo plants in batch (rfpt.sim._mujoco_batch): many runs stepped by mujoco.batch on a
thread pool with the compiled controller cycle over a leading run axis equal the one loop's
runs (rfpt.simulate) bit for bit -- varied seeds, perturbed plant models (each simulation on
its own MjModel), run lengths, faults, divergence, a MuJoCo blow-up -- and a sweep over a
MuJoCo scenario uses it."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("mujoco.batch")
pytest.importorskip("pinocchio")

from rfpt.experiments import load_scenario  # noqa: E402
from rfpt.plants._mujoco import MujocoWarning  # noqa: E402
from rfpt.sim import Faults, InjectedFault  # noqa: E402
from rfpt.sim._batch import run_spec  # noqa: E402
from rfpt.sim._loop import M_DIVERGED, M_MISSED_CYCLES, M_N_FAULTS, M_STEPS  # noqa: E402
from rfpt.sim._mujoco_batch import batchable, run_mujoco_batch  # noqa: E402
from rfpt.sim._timing import Timing  # noqa: E402
from rfpt.sweep._runner import batch_robot_runs  # noqa: E402


def _runs(name: str, overrides: list[dict]) -> list[tuple]:
    base = load_scenario(name)
    return [(base.with_overrides({"duration": 0.3, "sensor.noise_sigma": 1.0e-4, **o}), i + 3)
            for i, o in enumerate(overrides)]


def _serial(runs, **kw):
    return [sc.simulate(seed=seed, **kw) for sc, seed in runs]


def _assert_equal(serial, batch):
    for i, r in enumerate(serial):
        want = np.asarray(r.metrics_array)
        got = batch.metrics_array[i, :want.size]
        assert np.array_equal(got, want, equal_nan=True), (i, got[:6], want[:6])


ARM2 = [{}, {"plant.damping": 0.8}, {"controller.lambda": 12.0}, {"duration": 0.2},
        {"plant.damping": [0.3, 0.6]}, {}, {"controller.tau": 2.0e-3},
        {"plant.armature": 0.01, "plant.torque_limit": [20.0, 3.0]}]


@pytest.fixture(scope="module")
def arm2():
    runs = _runs("arm2_mujoco_pinocchio", ARM2)
    return runs, _serial(runs)


def test_arm2_batch_is_the_serial_loop_bit_for_bit(arm2):
    runs, serial = arm2
    specs = [run_spec(sc, seed, sc.error_bound) for sc, seed in runs]
    for threads in (2, 1):
        res = run_mujoco_batch(specs, threads=threads)
        assert not res.errors
        _assert_equal(serial, res)
    assert res.metrics_array[3, M_STEPS] == 200 and res.metrics_array[0, M_STEPS] == 300
    # the runs differ (seeds, models): the equality is not of copies
    assert np.unique(res.metrics_array[:, 0]).size == len(runs)
    # each run's plant is its own MjModel, perturbed as its scenario says
    assert runs[1][0].plant.impl.stepper.plant.model.dof_damping[0] == 0.8


def test_arm6_batch_with_perturbed_bodies_is_the_serial_loop():
    runs = _runs("arm6_mujoco_pinocchio", [{}, {"plant.damping": 0.2}, {"plant.armature": 0.02},
                                           {"controller.lambda": 20.0}])
    serial = _serial(runs)
    res = run_mujoco_batch([run_spec(sc, s, sc.error_bound) for sc, s in runs], threads=2)
    _assert_equal(serial, res)
    assert np.all(res.metrics_array[:, M_DIVERGED] == 0)


def test_faults_and_divergence_in_batch_are_the_serial_loop(arm2):
    runs, _ = arm2
    sc, seed = runs[0]
    faulty = dataclasses.replace(sc, faults=Faults((
        InjectedFault("spike", 0.05, 0.05, value=0.01, count=2),
        InjectedFault("overrun", 0.1, 0.01),
        InjectedFault("nonfinite", 0.15, value=float("nan")))))
    tight = dataclasses.replace(sc, error_bound=2.0e-3)  # leaves it: diverged, stopped
    pairs = [(faulty, seed), (tight, seed), runs[1]]
    serial = [s.simulate(seed=k) for s, k in pairs]
    res = run_mujoco_batch([run_spec(s, k, s.error_bound) for s, k in pairs], threads=2)
    _assert_equal(serial, res)
    assert res.metrics_array[0, M_MISSED_CYCLES] > 0 and res.metrics_array[0, M_N_FAULTS] > 0
    assert res.metrics_array[1, M_DIVERGED] == 1 and res.metrics_array[1, M_STEPS] < 300


def test_a_blown_up_simulation_diverges_as_in_the_serial_loop(arm2):
    runs, _ = arm2
    sc = runs[0][0].with_overrides({"plant.initial": {"q": [0.0, 0.0], "dq": [1.0e300, 0.0]}})
    pair = [(sc, 1), runs[2]]
    with pytest.warns(MujocoWarning, match="Nan, Inf or huge value in QVEL"):
        serial = _serial(pair)
    with pytest.warns(MujocoWarning, match="Nan, Inf or huge value in QVEL"):
        res = run_mujoco_batch([run_spec(s, k, s.error_bound) for s, k in pair], threads=2)
    _assert_equal(serial, res)
    assert res.metrics_array[0, M_DIVERGED] == 1 and res.metrics_array[1, M_DIVERGED] == 0


def test_which_runs_are_batched_and_the_sweep_rows(arm2):
    runs, serial = arm2
    jitter = dataclasses.replace(runs[0][0], timing=Timing(jitter="uniform",
                                                           jitter_scale=1.0e-5))
    assert batchable(runs[0][0]) and not batchable(jitter)
    assert not batchable(load_scenario("arm2_benchmark"))  # a compiled plant: the batch engine
    mixed = [runs[0], (jitter, 1), runs[5]]
    metrics = np.full((3, serial[0].metrics_array.size), np.nan)
    errors: dict[int, str] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        done = batch_robot_runs(mixed, None, 2, metrics, errors)
    assert done == {0, 2} and not errors and np.all(np.isnan(metrics[1]))
    assert np.array_equal(metrics[0], serial[0].metrics_array)
    assert np.array_equal(metrics[2], serial[5].metrics_array)


def test_a_compiled_model_and_a_python_model_in_one_call_are_the_serial_loop(arm2):
    """The closed-form arm model (compiled, MODEL_ARM2) beside the Pinocchio model (Python,
    object mode): two groups of one call each, both the serial loop."""
    runs, serial = arm2
    compiled = [(sc.with_overrides({"controller.model": {"kind": "arm2"}}), seed)
                for sc, seed in runs[:2]]
    mixed = [compiled[0], runs[0], compiled[1]]
    res = run_mujoco_batch([run_spec(s, k, s.error_bound) for s, k in mixed], threads=2)
    _assert_equal([compiled[0][0].simulate(seed=compiled[0][1]), serial[0],
                   compiled[1][0].simulate(seed=compiled[1][1])], res)
    assert res.metrics_array[0, 0] != res.metrics_array[1, 0]  # another model, another run
