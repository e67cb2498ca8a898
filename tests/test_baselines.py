"""Each baseline against its defining behaviour (closed forms where they exist)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from rfpt import Actuator, Controller, Sensor, Trajectory, simulate, van_der_pol_plant
from rfpt.controllers import ADRCConfig, PIDConfig, SMCConfig
from rfpt.controllers._adrc import S_Z
from rfpt.controllers._smc import S_SIGMA

DT = 1.0e-3


def double_integrator(m: float = 1.0, q0: float = 0.0):
    """``m q'' = u``: eq. 31 with k = a = b1 = b2 = 0."""
    return van_der_pol_plant(k=0.0, a=0.0, b1=0.0, b2=0.0, m=m, q0=q0)


STEP = Trajectory(kind="sine", amplitude=0.0, omega=1.0, offset=1.0)  # q_N = 1 from t = 0


# --- PID --------------------------------------------------------------------------------------
def test_pid_step_response_matches_closed_form_on_double_integrator():
    omega = 5.0
    cfg = PIDConfig.pole_placement(omega, 1.0, 0.0, 0.0, dt=DT, derivative_on="measurement")
    assert (cfg.k_p, cfg.k_i, cfg.k_d) == pytest.approx((75.0, 125.0, 15.0))
    res = simulate(double_integrator(), cfg, STEP, 3.0)
    # Y/R = (K_p s + K_i) / (s + omega)^3 with derivative on the measurement
    sys = signal.lti([cfg.k_p, cfg.k_i], np.poly([-omega] * 3))
    _, y_ref = signal.step(sys, T=res.t)
    assert np.max(np.abs(res.q - y_ref)) < 0.01  # sampled-data: O(omega dt) of the unit step
    assert res.q.max() > 1.05  # the zero of (K_p s + K_i) gives an overshoot: it is there


def test_pid_filtered_derivative_on_a_ramp_is_first_order():
    k_d, t_f, c = 2.0, 0.01, 3.0
    ctrl = Controller(PIDConfig(k_p=0.0, k_i=0.0, k_d=k_d, dt=DT, derivative_filter_tau=t_f))
    a = t_f / (t_f + DT)
    for k in range(200):
        u = ctrl.step(0.0, c * k * DT)  # e_k = c k h
        assert u == pytest.approx(k_d * c * (1.0 - a**k), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("anti_windup", ["back_calculation", "clamping"])
def test_pid_anti_windup_cuts_the_overshoot_after_saturation(anti_windup):
    limits = {"u_min": -2.0, "u_max": 2.0}
    base = PIDConfig.pole_placement(5.0, 1.0, 0.0, 0.0, dt=DT, derivative_on="measurement",
                                    **limits)
    runs = {}
    for aw in ("none", anti_windup):
        cfg = PIDConfig(**{**base.__dict__, "anti_windup": aw})
        res = simulate(double_integrator(), cfg, STEP, 8.0, actuator=Actuator(**limits))
        assert np.all(np.abs(res.u_command) <= 2.0 + 1e-12)
        runs[aw] = res.q.max() - 1.0
    assert runs["none"] > 0.5  # windup: a large overshoot
    assert runs[anti_windup] < 0.5 * runs["none"]


def test_pid_reset_and_nan_measurement():
    ctrl = Controller(PIDConfig(dt=DT, derivative_filter_tau=0.003))
    ys = np.sin(np.arange(50) * 0.1)
    first = [ctrl.step(y, 0.5) for y in ys]
    held = ctrl.step(math.nan, 0.5)
    assert held == first[-1] and ctrl.fault is not None
    ctrl.reset()
    assert [ctrl.step(y, 0.5) for y in ys] == first


def test_pid_rejects_bad_input_naming_the_field():
    with pytest.raises(ValueError, match="k_p"):
        PIDConfig(k_p=-1.0)
    with pytest.raises(ValueError, match="anti_windup"):
        PIDConfig(anti_windup="magic")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="u_min"):
        PIDConfig(u_min=1.0, u_max=0.0)


# --- ADRC -------------------------------------------------------------------------------------
def test_adrc_observer_converges_to_a_constant_disturbance():
    b, d, h = 2.0, -3.0, DT  # plant q'' = b u + d, exactly discretized (ZOH)
    ctrl = Controller(ADRCConfig(b0=b, omega_c=10.0, omega_o=50.0, dt=h))
    q, v = 0.0, 0.0
    for _ in range(3000):
        u = ctrl.step(q, 0.5)
        acc = b * u + d
        q, v = q + h * v + 0.5 * h * h * acc, v + h * acc
    z = ctrl.state[S_Z:S_Z + 3]
    assert z[2] == pytest.approx(d, abs=1e-6)  # the extended state is the disturbance
    assert z[0] == pytest.approx(q, abs=1e-9) and q == pytest.approx(0.5, abs=1e-6)


def test_adrc_observer_error_decays_at_the_observer_bandwidth():
    """All observer poles at exp(-omega_o h): the estimation error falls as t^2 e^{-omega_o t}."""
    b, d, h, w_o = 1.0, 5.0, DT, 40.0
    ctrl = Controller(ADRCConfig(b0=b, omega_c=1.0, omega_o=w_o, dt=h, u_min=0.0, u_max=1e-9))
    q, v, err = 0.0, 0.0, []
    for _ in range(1000):
        ctrl.step(q, 0.0)  # output pinned at ~0: an open-loop observer test
        err.append(abs(ctrl.state[S_Z + 2] - d))
        q, v = q + h * v + 0.5 * h * h * d, v + h * d
    err = np.array(err)
    t = np.arange(1000) * h
    bound = 5.0 * d * (1.0 + w_o * t + (w_o * t) ** 2) * np.exp(-w_o * t)
    assert np.all(err[100:] <= bound[100:] + 1e-10)
    assert err[-1] < 1e-6


# --- SMC --------------------------------------------------------------------------------------
EXACT = {"k": 150.0, "a": 1.2, "b1": 1.5, "b2": 2.5, "m": 1.5}


def _sliding(res, lam):
    return (res.dq_nominal - res.dq) + lam * (res.q_nominal - res.q)


def test_smc_reaches_the_boundary_layer_in_the_predicted_time():
    cfg = SMCConfig(lambda_=10.0, k=50.0, phi=0.5, dt=DT, derivatives="measured",
                    model_params=EXACT)
    plant = van_der_pol_plant(q0=0.5)
    res = simulate(plant, cfg, Trajectory(amplitude=0.0), 1.0)
    s = _sliding(res, cfg.lambda_)
    t_pred = cfg.reaching_time(s[0])
    assert t_pred == pytest.approx(0.09)
    t_reach = res.t[np.argmax(np.abs(s) <= cfg.phi)]
    assert abs(t_reach - t_pred) <= 2 * DT
    inside = res.t >= t_reach
    assert np.all(np.abs(s[inside]) <= cfg.phi * 1.001)  # it stays in the layer
    # inside the layer s decays as exp(-K t / phi)
    k2 = np.searchsorted(res.t, t_reach + 0.02)
    k1 = np.searchsorted(res.t, t_reach + 0.01)
    rate = -np.log(abs(s[k2] / s[k1])) / (res.t[k2] - res.t[k1])
    assert rate == pytest.approx(cfg.k / cfg.phi, rel=0.05)


def test_smc_super_twisting_drives_s_to_zero_without_a_layer():
    cfg = SMCConfig(lambda_=10.0, switching="super_twisting", k1=8.0, k2=60.0, dt=DT,
                    derivatives="measured", model_params=EXACT)
    res = simulate(van_der_pol_plant(q0=0.5), cfg, Trajectory(amplitude=0.0), 2.0)
    s = _sliding(res, cfg.lambda_)
    assert abs(s[0]) == pytest.approx(5.0)
    assert np.max(np.abs(s[res.t > 1.0])) < 0.02
    ctrl = Controller(cfg)
    ctrl.step(0.1, 0.0, dq=0.0, ddq=0.0)
    assert ctrl.state[S_SIGMA] == pytest.approx(-1.0)


def test_baselines_run_in_the_simulator_on_the_paper_plant_with_noise():
    for cfg in (PIDConfig(dt=DT, derivative_filter_tau=0.003), ADRCConfig(omega_o=200.0),
                SMCConfig()):
        m = simulate(van_der_pol_plant(), cfg, Trajectory(), 5.0, sensor=Sensor(5e-4),
                     seed=3).metrics()
        assert not m.diverged and m.steady_state_max_error < 0.2
