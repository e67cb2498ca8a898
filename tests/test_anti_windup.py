"""Saturation-aware deformation (RFPT anti-windup, issue 13 item 5), Python and C."""

from __future__ import annotations

import dataclasses
import math
import shutil

import numpy as np
import pytest

from rfpt import Controller, RFPTConfig
from rfpt.controllers._common import D_DQ_USED, D_Q_USED
from rfpt.controllers._rfpt_config import P_ANTI_WINDUP, P_JOINTS, PJ_MODEL
from rfpt.controllers._rfpt_config import SJ_DEF_PREV as S_DEF_PREV
from rfpt.export import HEADER_NAME, HostController, build_host_library, export_c_header
from rfpt.plants import (
    MODEL_VAN_DER_POL,
    PLANT_STATE_SIZE,
    inverse_model,
    plant_derivative,
    rk4_step,
)
from rfpt.sim import Actuator, Sensor, Trajectory, measure, nominal, simulate, van_der_pol_plant
from rfpt.sim._faults import Faults, InjectedFault

LIMIT = 3000.0  # N: above every healthy |Q| of the paper's van der Pol run (912 N)


def test_applied_input_sets_the_models_acceleration():
    cfg = RFPTConfig(anti_windup=True)
    ctrl = Controller(cfg)
    for k in range(5):
        u = ctrl.step(1e-3 * k, 0.01 * k, 0.1, 1.0)
    s = ctrl.state
    before = s[S_DEF_PREV]
    ctrl.applied(u)  # what the controller output: nothing to tell
    assert ctrl.state[S_DEF_PREV] == before
    ctrl.applied(u - 50.0)
    s = ctrl.state
    p = cfg.pack()
    # the model maps the new previous q_def back to the applied input
    model_p = p[P_JOINTS + PJ_MODEL:P_JOINTS + PJ_MODEL + 5]
    back = inverse_model(MODEL_VAN_DER_POL, model_p, s[S_DEF_PREV], s[D_DQ_USED], s[D_Q_USED])
    assert back == pytest.approx(u - 50.0, rel=1e-12)
    assert s[S_DEF_PREV] == pytest.approx(before - 50.0 / cfg.model_params["m"], rel=1e-9)
    off = Controller(RFPTConfig())
    for k in range(5):
        off.step(1e-3 * k, 0.01 * k, 0.1, 1.0)
    ref = off.state[S_DEF_PREV]
    off.applied(u - 50.0)  # anti_windup off: the paper's controller ignores it
    assert off.state[S_DEF_PREV] == ref


def _run(anti_windup: bool, faults: Faults | None, duration: float = 2.6):
    cfg = RFPTConfig(anti_windup=anti_windup)
    return simulate(van_der_pol_plant(), cfg, Trajectory(), duration, sensor=Sensor(5e-4),
                    actuator=Actuator(u_min=-LIMIT, u_max=LIMIT), seed=3, faults=faults)


def test_unsaturated_run_is_bit_identical_with_anti_windup():
    a, b = _run(False, None, 1.0), _run(True, None, 1.0)
    np.testing.assert_array_equal(a.data, b.data)


def test_long_saturation_recovers_with_anti_windup():
    """200 cycles at the upper limit: q_def parks at -K_c on main and never comes back."""
    sat = Faults(events=(InjectedFault("actuator_saturated", start=1.0, duration=0.2,
                                       value=1.0),))
    main, aw = _run(False, sat), _run(True, sat)
    t = main.t
    late = t >= 2.1  # 0.9 s after the fault ended
    e_main = np.abs(main.q_nominal - main.q)[late]
    e_aw = np.abs(aw.q_nominal - aw.q)[late]
    assert e_main.max() > 1.0  # lost: metres of error
    assert e_aw.max() < 0.05  # back on the trajectory
    k_def = main.ddq_def[(t >= 1.05) & (t < 1.2)]
    assert np.min(k_def) < -0.5e5  # main's q_def runs towards -K_c = -1e5 during the fault
    assert np.min(aw.ddq_def[(t >= 1.05) & (t < 1.2)]) > -2e4


@pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")
def test_c_anti_windup_is_bit_equal_in_closed_loop(tmp_path):
    """rfpt_applied in C, called with the clipped command, reproduces Python bit for bit."""
    cfg = RFPTConfig(anti_windup=True)
    lib = HostController(build_host_library(export_c_header(cfg, tmp_path / HEADER_NAME),
                                            "double", tmp_path))
    plant = van_der_pol_plant()
    traj = Trajectory().pack()
    sensor = Sensor(5e-4).pack()
    limit = 600.0  # the healthy run needs up to 912 N: it saturates repeatedly
    dt, n_sub = cfg.dt, 4
    noise = np.random.default_rng(5).standard_normal(1500)
    outs = []
    for host in (None, lib):
        ctrl = Controller(cfg) if host is None else None
        state = lib.new_state() if host is not None else None
        x = np.array(plant.x0, dtype=float)
        dx = np.empty(PLANT_STATE_SIZE[plant.kind])
        u_applied, us = 0.0, []
        for k in range(noise.size):
            t = k * dt
            plant_derivative(plant.kind, plant.params, x, u_applied, t, dx)
            y = measure(sensor, x[0], noise[k])
            qn, dqn, ddqn = nominal(traj, t)
            if host is None:
                u = ctrl.step(y, qn, dqn, ddqn)
            else:
                u = host.step(state, y, qn, dqn, ddqn)
            u_applied = min(max(u, -limit), limit)
            if host is None:
                ctrl.applied(u_applied)
            else:
                host.applied(state, u_applied)
            us.append(u)
            for j in range(n_sub):
                rk4_step(plant.kind, plant.params, x, u_applied, t + j * (dt / n_sub),
                         dt / n_sub)
        outs.append(np.array(us))
    assert np.sum(np.abs(outs[0]) > limit) > 10  # it did saturate
    np.testing.assert_array_equal(outs[1], outs[0])
    assert all(math.isfinite(v) for v in outs[0])


def test_anti_windup_must_be_a_boolean():
    with pytest.raises(ValueError, match="anti_windup"):
        RFPTConfig(anti_windup=1)
    assert dataclasses.replace(RFPTConfig(), anti_windup=True).pack()[P_ANTI_WINDUP] == 1.0
