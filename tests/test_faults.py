"""Fault injection in the closed loop: each kind does exactly what it says, seeded, switchable;
no faults (or faults switched off) is the healthy run bit for bit; [faults] scenario table."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rfpt.controllers import FAULT_MEASUREMENT_LOST, FAULT_NONFINITE_MEASUREMENT
from rfpt.experiments import ScenarioError, load_scenario
from rfpt.sim import Faults, InjectedFault
from rfpt.sim._batch import run_spec, simulate_batch
from rfpt.sim._faults import FaultError
from rfpt.sim._loop import M_MISSED_CYCLES

K0 = 300  # fault start cycle (dt = 1 ms)


@pytest.fixture(scope="module")
def vdp():
    return load_scenario("vdp_double_compartment_noisy").with_overrides({"duration": 0.6})


@pytest.fixture(scope="module")
def motor():
    return load_scenario("motor_double_compartment").with_overrides({"duration": 0.6})


def run(sc, *events, **kw):
    """``sc`` with the fault ``events`` (``kw``: Faults' seed / enabled), at its own seed."""
    return dataclasses.replace(sc, faults=Faults(tuple(events), **kw)).simulate()


def test_no_faults_and_switched_off_faults_are_the_healthy_run_bit_for_bit(vdp, motor):
    for sc in (vdp, motor):
        healthy = sc.simulate()
        events = (InjectedFault("spike", 0.3, value=0.5), InjectedFault("overrun", 0.2, 0.01))
        off = run(sc, *events, enabled=False)
        later = run(sc, InjectedFault("dropout", 5.0, 0.1))  # starts after the run's end
        for other in (off, later):
            np.testing.assert_array_equal(other.data, healthy.data)
            np.testing.assert_array_equal(other.metrics_array, healthy.metrics_array)


def test_batch_engine_runs_the_same_faults_bit_for_bit(vdp, motor):
    cases = [(vdp, InjectedFault("spike", 0.3, 0.05, value=0.1, count=3)),
             (vdp, InjectedFault("dropout", 0.3, 0.02)),
             (motor, InjectedFault("encoder_counts", 0.3, value=-7)),
             (motor, InjectedFault("actuator_saturated", 0.3, 0.02, value=-1.0)),
             (motor, InjectedFault("overrun", 0.3, 0.01)), (vdp, None)]
    scs = [dataclasses.replace(sc, faults=Faults((ev,) if ev else ())) for sc, ev in cases]
    res = simulate_batch([run_spec(s) for s in scs], log_every=1)
    for i, s in enumerate(scs):
        single = s.simulate()
        np.testing.assert_array_equal(res.metrics_array[i], single.metrics_array)
        np.testing.assert_array_equal(res.log[i, :single.data.shape[0]], single.data)


def test_dropout_repeats_the_previous_sample(vdp):
    r = run(vdp, InjectedFault("dropout", K0 * 1e-3, 0.02))
    y = r.q_measured
    assert np.all(y[K0:K0 + 20] == y[K0 - 1])
    assert y[K0 + 20] != y[K0 - 1]


def test_stuck_and_nonfinite_replace_the_sample(vdp):
    r = run(vdp, InjectedFault("stuck", K0 * 1e-3, 0.01, value=0.25))
    assert np.all(r.q_measured[K0:K0 + 10] == 0.25) and r.q_measured[K0 + 10] != 0.25
    r = run(vdp, InjectedFault("nonfinite", K0 * 1e-3, 0.008, value=math.inf))
    assert np.all(np.isinf(r.q_measured[K0:K0 + 8]))
    codes = r.fault.astype(int)
    assert list(codes[K0:K0 + 5]) == [FAULT_NONFINITE_MEASUREMENT] * 5
    assert list(codes[K0 + 5:K0 + 8]) == [FAULT_MEASUREMENT_LOST] * 3
    assert np.all(np.isfinite(r.u_applied))


def test_spikes_add_their_magnitude_at_seeded_cycles(vdp):
    healthy = vdp.simulate()
    r = run(vdp, InjectedFault("spike", K0 * 1e-3, value=0.3))
    assert r.q_measured[K0] - healthy.q_measured[K0] == pytest.approx(0.3, abs=1e-12)
    assert r.q_measured[K0 - 1] == healthy.q_measured[K0 - 1]
    ev = InjectedFault("spike", K0 * 1e-3, 0.1, value=-0.2, count=4)
    sched = [Faults((ev,), seed=s).schedule(1e-3, 600) for s in (5, 5, 6)]
    np.testing.assert_array_equal(sched[0], sched[1])
    assert not np.array_equal(sched[0][:, 1], sched[2][:, 1])
    ks = sched[0][:, 1].astype(int)
    assert len(set(ks)) == 4 and np.all((ks >= K0) & (ks < K0 + 100))
    r = run(vdp, ev, seed=5)
    first = ks[0]
    assert r.q_measured[first] - healthy.q_measured[first] == pytest.approx(-0.2, abs=1e-12)


def test_encoder_counts_offset_persists(motor):
    quantum = motor.sensor.quantum
    r = run(motor, InjectedFault("encoder_counts", K0 * 1e-3, value=-12))
    true_counts = np.floor(r.q / quantum) * quantum  # the encoder floors the true angle
    offset = r.q_measured - true_counts
    np.testing.assert_allclose(offset[:K0], 0.0, atol=1e-12)
    np.testing.assert_allclose(offset[K0:], -12 * quantum, atol=1e-9)


def test_actuator_stuck_and_saturated_force_the_plant_input(motor):
    r = run(motor, InjectedFault("actuator_stuck", K0 * 1e-3, 0.02, value=40.0))
    assert np.all(r.u_applied[K0:K0 + 20] == 40.0) and r.u_applied[K0 + 20] != 40.0
    assert not np.all(r.u_command[K0:K0 + 20] == 40.0)  # the controller still computes
    r = run(motor, InjectedFault("actuator_saturated", K0 * 1e-3, 0.02, value=-1.0))
    assert np.all(r.u_applied[K0:K0 + 20] == -255.0)


def test_overrun_misses_cycles_and_holds_the_output(motor):
    r = run(motor, InjectedFault("overrun", K0 * 1e-3, 0.015))
    assert r.metrics_array[M_MISSED_CYCLES] == 15
    assert np.all(r.u_applied[K0:K0 + 15] == r.u_applied[K0 - 1])
    # the timing effects' random misses and a burst add up
    sc = motor.with_overrides({"timing.miss_probability": 0.01})
    base = sc.simulate().metrics_array[M_MISSED_CYCLES]
    both = dataclasses.replace(sc, faults=Faults((InjectedFault("overrun", 0.3, 0.015),)))
    assert base > 0 and both.simulate().metrics_array[M_MISSED_CYCLES] >= base + 10


def test_faults_table_in_a_scenario_file():
    doc = load_scenario("motor_double_compartment").source
    doc = {**doc, "duration": 0.5, "faults": {"seed": 3, "events": [
        {"kind": "dropout", "start": 0.2, "duration": 0.01},
        {"kind": "spike", "start": 0.1, "duration": 0.1, "value": 0.05, "count": 3},
        {"kind": "nonfinite", "start": 0.3, "value": math.nan},
        {"kind": "encoder_counts", "start": 0.4, "value": 2},
        {"kind": "actuator_saturated", "start": 0.25, "duration": 0.01},
    ]}}
    from rfpt.experiments import scenario_from_dict

    sc = scenario_from_dict(doc)
    assert [e.kind for e in sc.faults.events][:2] == ["dropout", "spike"]
    assert sc.faults.seed == 3
    r = sc.simulate()
    assert np.isnan(r.q_measured[300]) and r.u_applied[250] == 255.0
    off = scenario_from_dict({**doc, "faults": {**doc["faults"], "enabled": False}})
    np.testing.assert_array_equal(off.simulate().data,
                                  scenario_from_dict({**doc, "faults": {}}).simulate().data)


@pytest.mark.parametrize("event, match", [
    ({"kind": "smoke", "start": 1.0}, r"faults\.events\[0\]\.kind: must be one of.*'smoke'"),
    ({"kind": "stuck", "start": 1.0}, r"faults\.events\[0\]\.value: .*finite value, got nan"),
    ({"kind": "dropout", "start": -1.0},
     r"faults\.events\[0\]\.start: must be a finite number >= 0, got -1\.0"),
    ({"kind": "dropout", "start": 1.0, "duration": 0}, r"faults\.events\[0\]\.duration"),
    ({"kind": "nonfinite", "start": 1.0, "value": 2.0}, r"faults\.events\[0\]\.value.*2\.0"),
    ({"kind": "encoder_counts", "start": 1.0, "value": 1.5}, r"\.value.*1\.5"),
    ({"kind": "encoder_counts", "start": 1.0, "value": 1}, r"\.kind: encoder_counts needs"),
    ({"kind": "actuator_saturated", "start": 1.0}, r"\.kind: actuator_saturated needs a finite"),
    ({"kind": "spike", "start": 1.0, "duration": 0.002, "value": 1.0, "count": 5},
     r"\.count: 5 spikes do not fit"),
    ({"kind": "dropout", "start": 1.0, "colour": "red"}, r"faults\.events\[0\]\.colour: unknown"),
    ({"kind": "dropout", "start": 1.0, "count": 2}, r"\.count: only for kind = 'spike'"),
])
def test_bad_fault_events_name_the_field_and_value(event, match):
    doc = load_scenario("vdp_double_compartment_noisy").source
    with pytest.raises(ScenarioError, match=match):
        from rfpt.experiments import scenario_from_dict

        scenario_from_dict({**doc, "faults": {"events": [event]}})


def test_fault_event_dataclass_validates():
    with pytest.raises(FaultError, match="kind"):
        InjectedFault("nope", 0.0)
    with pytest.raises(FaultError, match="seed"):
        Faults(seed=-1)
