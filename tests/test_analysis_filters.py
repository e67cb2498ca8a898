"""Filter analysis: closed forms of eq. 22-29, discretization, noise gain, the former treatment."""

import control
import numpy as np
import pytest

from rfpt.analysis import (
    compartment_discrete_transfer_function,
    compartment_state_space,
    compartment_transfer_function,
    filter_summary,
    former_treatment,
    frequency_response,
    group_delay,
    low_frequency_delay,
    noise_gain,
    phase_delay,
    simulated_noise_gain,
    unfiltered_noise_gain,
    unwrapped_phase,
    white_noise_gain,
)
from rfpt.blocks import ACCELERATION_NOISE_GAIN, VELOCITY_NOISE_GAIN, filter_signal


def _pulse_response(disc, k):
    u = np.zeros(k)
    u[0] = 1.0
    return np.squeeze(control.forced_response(disc, np.arange(k) * disc.dt, u).outputs)


@pytest.mark.parametrize("tau", [1e-3, 5e-3, 0.2])
def test_eq24_t_at_zero_is_tau_and_unit_gain_after_division(tau):
    t = compartment_transfer_function(tau, 2, normalized=False)
    assert np.real(t.dcgain()) == pytest.approx(tau, rel=1e-12)
    # eq. 24 itself: (1/tau) / (s^2 + 2 s / tau + 1 / tau^2)
    s = 1j * np.array([0.3, 7.0, 120.0]) / tau
    expected = (1 / tau) / (s**2 + 2 * s / tau + 1 / tau**2)
    assert np.allclose(t(s), expected, rtol=1e-10)
    assert np.real(compartment_transfer_function(tau, 2).dcgain()) == pytest.approx(1.0)


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_phase_delay_tends_to_n_tau_at_low_frequency(n):
    tau = 1e-3
    h = compartment_transfer_function(tau, n)
    w = np.array([1e-3, 1e-1, 1.0]) / tau * 1e-3
    assert np.allclose(phase_delay(h, w), n * tau, rtol=1e-6)
    assert low_frequency_delay(h) == pytest.approx(n * tau, rel=1e-9)
    # at higher frequencies the delay shrinks: it is a low-frequency delay only
    wh = np.array([0.5, 1.0, 3.0]) / tau
    pd = phase_delay(h, wh)
    assert np.all(np.diff(pd) < 0) and pd[0] < n * tau
    # the magnitude of the chain is (1 + (omega tau)^2)^(-n/2)
    r = frequency_response(h, wh)
    assert np.allclose(r.magnitude, (1 + (wh * tau) ** 2) ** (-n / 2), rtol=1e-9)
    # phase is -n atan(omega tau) (continuous branch even beyond -180 deg)
    assert np.allclose(r.phase, -n * np.arctan(wh * tau), rtol=1e-6)


def test_group_delay_is_minus_derivative_of_unwrapped_phase():
    for sys in (compartment_transfer_function(2e-3, 3),
                compartment_discrete_transfer_function(1e-3, 1e-3, 2, "exact", "controller")):
        w = np.linspace(5.0, 2500.0, 4001)
        numeric = -np.gradient(unwrapped_phase(sys, w), w)
        assert np.allclose(group_delay(sys, w)[5:-5], numeric[5:-5], rtol=1e-3, atol=1e-7)


@pytest.mark.parametrize("n, ratio", [(1, 1.0), (2, 1.0), (2, 0.4), (3, 5.0)])
def test_discrete_zoh_matches_continuous_at_sample_instants(n, ratio):
    dt = 1e-3
    tau = ratio * dt
    cont = compartment_state_space(tau, n)
    disc = compartment_discrete_transfer_function(tau, dt, n, "exact", "zoh")
    t = np.arange(61) * dt
    _, yc = control.step_response(cont, t)
    yc = np.squeeze(yc)
    _, yd = control.step_response(disc, t)
    assert np.allclose(np.squeeze(yd), yc, atol=1e-9)
    # the controller's block (input held over the preceding period) is one sample earlier
    t = t[:-1]
    y_block = filter_signal(np.ones(t.size), tau, dt, n)
    assert np.allclose(y_block, yc[1:], atol=1e-9)
    # and the "controller" convention transfer function describes that block
    _, yk = control.step_response(
        compartment_discrete_transfer_function(tau, dt, n, "exact", "controller"), t)
    assert np.allclose(np.squeeze(yk), y_block, atol=1e-12)


@pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")  # 1/z**n has leading zeros
def test_euler_at_dt_equal_tau_is_a_pure_delay_without_filtering():
    dt = tau = 1e-3
    for n in (1, 2, 3):
        disc = compartment_discrete_transfer_function(tau, dt, n, "euler")
        y = _pulse_response(disc, 8)
        expected = np.zeros(8)
        expected[n] = 1.0
        assert np.allclose(np.squeeze(y), expected, atol=1e-12)
        assert noise_gain(tau, dt, n, "euler") == pytest.approx(1.0)
    assert noise_gain(tau, dt, 2, "exact") < 0.6


def test_noise_gain_equals_sum_of_squared_impulse_response():
    disc = compartment_discrete_transfer_function(1e-3, 1e-3, 2)
    h = _pulse_response(disc, 200)
    assert white_noise_gain(disc) == pytest.approx(np.sqrt(np.sum(h**2)), rel=1e-10)


def test_unfiltered_noise_gains_of_eq32():
    dt = 1e-3
    assert unfiltered_noise_gain(dt, "velocity") == pytest.approx(VELOCITY_NOISE_GAIN / dt)
    assert unfiltered_noise_gain(dt, "acceleration") == pytest.approx(
        ACCELERATION_NOISE_GAIN / dt**2)


@pytest.mark.parametrize("source", ["white", "velocity", "acceleration"])
@pytest.mark.parametrize("n, tau", [(2, 1e-3), (3, 2e-3), (2, 5e-3)])
def test_noise_gain_matches_long_seeded_simulation(source, n, tau):
    analytic = noise_gain(tau, 1e-3, n, "exact", source)
    simulated = simulated_noise_gain(tau, 1e-3, n, "exact", source, n_samples=200_000, seed=7)
    assert simulated == pytest.approx(analytic, rel=0.02)
    assert analytic < unfiltered_noise_gain(1e-3, source)


def test_former_treatment_equal_noise_gain_accumulates_delay():
    tau, dt = 1e-3, 1e-3
    f = former_treatment(tau, dt, 2, "acceleration")
    assert f.noise_gain == pytest.approx(noise_gain(tau, dt, 2, "exact", "acceleration"))
    pre = control.tf([2.0, -5.0, 4.0, -1.0], [1.0, 0, 0, 0], dt) * (1 / dt**2)
    assert white_noise_gain(control.series(pre, f.lowpass)) == pytest.approx(f.noise_gain,
                                                                              rel=1e-6)
    assert f.lowpass_delay_s > 0
    assert f.total_delay_s == pytest.approx(f.lowpass_delay_s + 2 * tau)
    assert low_frequency_delay(f.system) == pytest.approx(f.total_delay_s, rel=1e-6)
    assert f.total_delay_s > f.compartment_delay_s + tau


def test_filter_summary_and_bad_input():
    s = filter_summary(1e-3, 2, 1e-3)
    assert s["dc_gain"] == pytest.approx(1.0)
    assert s["low_frequency_delay_s"] == pytest.approx(2e-3)
    omega_12 = dict((w, d) for w, d in s["delay_at_omega"])[12.0]
    assert omega_12 == pytest.approx(2e-3, rel=1e-3)
    with pytest.raises(ValueError, match="tau"):
        compartment_transfer_function(-1.0, 2)
    with pytest.raises(ValueError, match="n_compartments"):
        compartment_transfer_function(1e-3, 0)
    with pytest.raises(ValueError, match="dt"):
        noise_gain(1e-3, 0.0)
    with pytest.raises(ValueError, match="source"):
        noise_gain(1e-3, 1e-3, 2, "exact", "jerk")
