"""The batch engine gives exactly the single-run results, whatever the thread or the order."""

from __future__ import annotations

import numpy as np
import pytest

from rfpt.experiments import load_scenario
from rfpt.sim._batch import pack_runs, run_packed, run_spec, simulate_batch


@pytest.fixture(scope="module")
def scenarios():
    base = load_scenario("vdp_double_compartment_noisy").with_overrides({"duration": 0.3})
    overrides = [
        {}, {"controller.tau": 2.0e-3}, {"plant.m": 1.8, "plant.k": 120.0},
        {"sensor.noise_sigma": 1.0e-3}, {"trajectory.amplitude": 0.7, "trajectory.omega": 6.0},
        {"controller.variant": "exact_delay"}, {"controller.lambda": 10.0},
        {"seed": 12345}, {"duration": 0.25},
    ]
    ctc = load_scenario("vdp_ctc_noisy").with_overrides({"duration": 0.3})
    return [base.with_overrides(o) for o in overrides] + [ctc]


def test_batch_equals_single_runs_exactly(scenarios):
    seeds = list(range(3, 3 + len(scenarios)))
    res = simulate_batch(scenarios, seeds=seeds, log_every=3)
    for i, sc in enumerate(scenarios):
        single = sc.simulate(seed=seeds[i])
        np.testing.assert_array_equal(res.metrics_array[i], single.metrics_array)
        assert res.metrics(i) == single.metrics()
        # the decimated time series are the single run's every third row
        rows = single.data[::3]
        np.testing.assert_array_equal(res.log[i, :rows.shape[0]], rows)
        assert np.isnan(res.log[i, rows.shape[0]:]).all()


def test_result_independent_of_thread_and_order(scenarios):
    specs = [run_spec(sc, seed=s) for sc in scenarios[:4] for s in range(8)]
    batch = pack_runs(specs)
    one = run_packed(batch, threads=1).metrics_array
    two = run_packed(batch, threads=2).metrics_array
    np.testing.assert_array_equal(one, two)
    perm = np.random.default_rng(0).permutation(len(specs))
    shuffled = run_packed(batch.take(perm), threads=2).metrics_array
    np.testing.assert_array_equal(shuffled, one[perm])
    # different seeds give different noise
    assert len({tuple(r) for r in one[:8]}) == 8


def test_summary_only_keeps_no_time_series(scenarios):
    res = simulate_batch(scenarios[:2])
    assert res.log is None
    assert res.metrics_columns()["max_error"].shape == (2,)


def test_bad_batch_input_is_named(scenarios):
    with pytest.raises(ValueError, match="seeds"):
        simulate_batch(scenarios[:2], seeds=[1])
    with pytest.raises(ValueError, match="log_every"):
        simulate_batch(scenarios[:1], log_every=-1)
    with pytest.raises(ValueError, match="seed"):
        simulate_batch(scenarios[:1], seeds=[-1])


def test_packing_shared_objects_once_packs_each_run_as_alone(scenarios):
    """pack_runs packs an object shared by many runs once (a sweep's runs share their
    scenario's controller, trajectory, sensor...): every row equals the run packed alone."""
    mixed = scenarios[:7]  # same plant kind, controllers / trajectories / sensors differ
    specs = [run_spec(mixed[i % len(mixed)], seed=i) for i in range(3 * len(mixed))]
    batch = pack_runs(specs)
    for i, spec in enumerate(specs):
        alone = pack_runs([spec])
        for field in ("plant_p", "x0", "ctrl_p", "traj_p", "sensor", "actuator", "timing",
                      "dt", "n_steps", "n_sub", "seeds", "error_bound"):
            np.testing.assert_array_equal(getattr(batch, field)[i], getattr(alone, field)[0],
                                          err_msg=f"run {i}: {field}")
        rows = alone.faults[0].shape[0]
        np.testing.assert_array_equal(batch.faults[i][:rows], alone.faults[0])


def test_runs_are_claimed_once_each_longest_first():
    """The batch's threads claim runs from one atomic counter (rfpt.sim._batch_kernel): two
    threads racing on it get every value exactly once, and the costliest runs go first."""
    import numba
    from numba import njit, prange

    from rfpt._pointers import fetch_add
    from rfpt.sim._batch_kernel import run_order

    @njit(parallel=True)
    def claim_all(workers, n, taken, counter):
        for w in prange(workers):
            while True:
                c = fetch_add(counter, 0)
                if c >= n:
                    break
                taken[c] += w + 1  # one writer per slot: a lost or doubled claim shows here

    n, workers = 200_000, min(2, numba.config.NUMBA_NUM_THREADS)
    taken, counter = np.zeros(n, dtype=np.int64), np.zeros(1, dtype=np.int64)
    claim_all(workers, n, taken, counter)
    assert counter[0] == n + workers  # each worker's last claim found none
    assert ((taken >= 1) & (taken <= workers)).all()
    order = run_order(np.array([100, 400, 100, 250]), np.array([4, 1, 8, 4]))
    assert order.tolist() == [3, 2, 0, 1]  # costs 400, 400, 800, 1000: costliest first, ties kept
