"""simulate_batch -- the engine of rfpt tune --robust, faults, calibrate and compare -- runs
MuJoCo plants through the MuJoCo batch (rfpt.sim._mujoco_batch.simulate_mujoco), and its
rows are the run-by-run loop's bit for bit: metrics, final states and the time series."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("mujoco.batch")
pytest.importorskip("pinocchio")

import rfpt.sim._mujoco_batch as mjb  # noqa: E402
from rfpt.experiments import load_scenario  # noqa: E402
from rfpt.sim import Faults, InjectedFault, simulate_batch  # noqa: E402
from rfpt.sim._batch import pack_runs, run_packed, run_spec  # noqa: E402
from rfpt.sim._loop import L_Q, L_U, L_UA, L_Y, log_column  # noqa: E402


@pytest.fixture(scope="module")
def specs():
    base = load_scenario("arm6_mujoco_pinocchio").with_overrides({"duration": 0.12})
    spike = dataclasses.replace(base, faults=Faults((
        InjectedFault("spike", 0.03, 0.02, value=0.01, joint=1, count=2),)))
    return [run_spec(base, 3), run_spec(base.with_overrides({"plant.damping": 0.2}), 4),
            run_spec(spike, 5)]


@pytest.fixture(scope="module")
def serial(specs):
    """The run-by-run loop (the batch engine's path for plants stepped in Python)."""
    rows = [run_packed(pack_runs([s]), log_every=1) for s in specs]
    return SimpleNamespace(**{k: np.concatenate([getattr(r, k) for r in rows])
                              for k in ("metrics_array", "final_state", "log")})


def _through_mujoco_batch(monkeypatch) -> list[int]:
    calls: list[int] = []
    real = mjb.run_mujoco_batch

    def counted(specs, *args, **kw):
        calls.append(len(specs))
        return real(specs, *args, **kw)

    monkeypatch.setattr(mjb, "run_mujoco_batch", counted)
    return calls


def test_simulate_batch_runs_mujoco_in_the_batch_bit_for_bit(specs, serial, monkeypatch):
    calls = _through_mujoco_batch(monkeypatch)
    res = simulate_batch(specs, log_every=1, threads=2)
    assert calls == [3]  # one MuJoCo batch of the three runs
    assert np.array_equal(res.metrics_array, serial.metrics_array, equal_nan=True)
    assert np.array_equal(res.final_state, serial.final_state)
    assert np.array_equal(res.log, serial.log, equal_nan=True)
    assert res.log.shape[1] == 120 and np.isfinite(res.log[:, :, log_column(L_Q, 5)]).all()
    sample_error = np.abs(res.log[:, :, log_column(L_Y, 1)] - res.log[:, :, log_column(L_Q, 1)])
    assert sample_error[2].max() > 5e-3 > sample_error[0].max()  # the spikes are in run 2
    # the runs differ (seeds, damping): the equality is not of copies
    assert np.unique(res.final_state[:, 0]).size == 3


def test_decimated_and_summary_batches_are_the_serial_rows(specs, serial, monkeypatch):
    calls = _through_mujoco_batch(monkeypatch)
    every3 = simulate_batch(specs[:2], log_every=3, threads=1)
    assert np.array_equal(every3.log, serial.log[:2, ::3], equal_nan=True)
    summary = simulate_batch(specs[1:], seeds=[4, 5], threads=2)
    assert summary.log is None and calls == [2, 2]
    assert np.array_equal(summary.metrics_array, serial.metrics_array[1:], equal_nan=True)


def test_applied_torque_is_what_the_plant_received(monkeypatch):
    """A MuJoCo plant saturates the held torque at its own torque_limit: the log's u_applied
    is the command clipped there -- run by run, in the MuJoCo batch and from
    Scenario.simulate -- while u_command keeps the controller's value."""
    limit = 2.0
    sc = load_scenario("arm6_mujoco_pinocchio").with_overrides(
        {"duration": 0.12, "plant.torque_limit": limit})
    specs = [run_spec(sc, 3), run_spec(sc, 4)]
    serial = np.concatenate([run_packed(pack_runs([s]), log_every=1).log for s in specs])
    calls = _through_mujoco_batch(monkeypatch)
    batch = simulate_batch(specs, log_every=1, threads=2)
    assert calls == [2]
    n = sc.n_joints
    u = serial[:, :, [log_column(L_U, j) for j in range(n)]]
    applied = serial[:, :, [log_column(L_UA, j) for j in range(n)]]
    assert np.nanmax(np.abs(u)) > 2 * limit  # the runs saturate
    assert np.array_equal(applied, np.clip(u, -limit, limit), equal_nan=True)
    assert np.array_equal(batch.log, serial, equal_nan=True)
    run = sc.simulate(seed=3)
    assert np.nanmax(np.abs(run.u_applied)) <= limit < np.nanmax(np.abs(run.u_command))
    # the effort metrics are of the applied torque too (the loop saturates at the plant's
    # limit), run by run and in the batch alike
    assert np.array_equal(batch.metrics_array, np.concatenate(
        [run_packed(pack_runs([s])).metrics_array for s in specs]), equal_nan=True)
    for j in range(n):
        effort = run.metrics(joint=j).control_effort
        assert effort == pytest.approx(np.sqrt(np.mean(run.u_applied[:, j] ** 2)), rel=1e-9)
        assert effort <= limit
