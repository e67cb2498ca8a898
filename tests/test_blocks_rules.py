"""Prescription (eq. 7, 14), deformation (eq. 15, 21), differences (eq. 32), delay line."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rfpt.blocks import (
    backward_acceleration,
    backward_velocity,
    contraction_factor_at_fixed_point,
    deformation,
    deformation_slope,
    delay_line_state,
    delay_line_step,
    desired_acceleration,
    equivalent_pid_gains,
    false_fixed_point,
    iterate_deformation,
    linear_response_fixed_point,
    prescription_gains,
)


def test_third_order_gains_are_lambda3_3lambda2_3lambda():
    lam = 16.0
    np.testing.assert_allclose(prescription_gains(lam, 3), [3 * lam, 3 * lam**2, lam**3])
    g = equivalent_pid_gains(lam)
    assert (g.k_p, g.k_i, g.k_d) == (3 * lam**2, lam**3, 3 * lam)


@pytest.mark.parametrize("order", [1, 2, 3, 4, 5])
def test_gains_are_binomial_expansion(order):
    """(Lambda + s)^n = sum C(n,l) Lambda^l s^(n-l): compare polynomial coefficients."""
    lam = 2.5
    g = prescription_gains(lam, order)
    poly = np.poly1d([1.0, lam]) ** order  # coefficients of s^n ... s^0
    np.testing.assert_allclose(g, poly.coeffs[1:], rtol=1e-12)


def test_desired_acceleration_eq14():
    lam = 16.0
    g = prescription_gains(lam, 3)
    v = desired_acceleration(2.0, 0.3, -0.1, np.array([0.05, 0.0, 0.0]), g)
    assert v == pytest.approx(2.0 + lam**3 * 0.05 + 3 * lam**2 * -0.1 + 3 * lam * 0.3)


def test_bad_lambda_rejected():
    with pytest.raises(ValueError, match="lambda_"):
        prescription_gains(0.0, 3)
    with pytest.raises(ValueError, match="order"):
        prescription_gains(1.0, 0)


K_C, B_C, A_C = 1e5, -1.0, 0.9e-5


def test_false_fixed_point_is_minus_kc():
    x = false_fixed_point(K_C)
    for real, des in ((0.0, 5.0), (1e3, -7.0)):
        assert deformation(x, real, des, K_C, B_C, A_C) == pytest.approx(x, rel=1e-15)


def test_dynamic_fixed_point_when_realized_equals_desired():
    assert deformation(12.0, 7.0, 7.0, K_C, B_C, A_C) == pytest.approx(12.0, rel=1e-14)


@given(x=st.floats(-1e3, 1e3), real=st.floats(-1e3, 1e3), des=st.floats(-1e3, 1e3),
       slope=st.floats(0.1, 3.0))
def test_slope_eq21_matches_numerical_derivative(x, real, des, slope):
    """G'(x) for the map x -> G(x, F(x), des) with F(x) = slope x + (real - slope x0)."""
    offset = real - slope * x

    def g(z):
        return deformation(z, slope * z + offset, des, K_C, B_C, A_C)

    h = 1e-3
    num = (g(x + h) - g(x - h)) / (2 * h)
    ana = deformation_slope(x, real, des, slope, K_C, B_C, A_C)
    assert ana == pytest.approx(num, rel=1e-5, abs=1e-6)


@pytest.mark.parametrize("slope,expect_converge", [(1.0 / 1.5, True), (3.0, False)])
def test_iteration_converges_iff_contraction(slope, expect_converge):
    """Static affine response: contraction factor predicts convergence (eq. 19)."""
    des, offset = 40.0, 5.0
    star = linear_response_fixed_point(des, slope, offset)
    gp = contraction_factor_at_fixed_point(star, slope, K_C, B_C, A_C)
    seq = iterate_deformation(lambda z: slope * z + offset, des, des, 300, K_C, B_C, A_C)
    assert (abs(gp) < 1) == expect_converge
    if expect_converge:
        assert seq[-1] == pytest.approx(star, rel=1e-9)
    else:
        assert abs(seq[-1] - star) > 1.0


@given(st.lists(st.floats(-10, 10), min_size=4, max_size=4), st.floats(1e-4, 1e-1))
def test_backward_differences_exact_on_cubics(coef, dt):
    """eq. 32a is exact on quadratics, 32b on cubics (derivatives at the newest sample)."""
    c0, c1, c2, c3 = coef
    t0 = 0.7

    def q(t):
        return c0 + c1 * t + c2 * t**2 + c3 * t**3

    qs = [q(t0 - i * dt) for i in range(4)]
    d2 = 2 * c2 + 6 * c3 * t0
    scale = 1 + abs(c0) + abs(c1) + abs(c2) + abs(c3)
    assert backward_acceleration(*qs, dt) == pytest.approx(d2, abs=1e-6 * scale / dt**2 * 1e-6
                                                            + 1e-7 * scale)
    # velocity: exact on quadratics
    qq = [c0 + c1 * (t0 - i * dt) + c2 * (t0 - i * dt) ** 2 for i in range(3)]
    assert backward_velocity(*qq, dt) == pytest.approx(c1 + 2 * c2 * t0,
                                                        abs=1e-9 * scale / dt + 1e-9 * scale)


def test_velocity_difference_has_second_order_error_on_cubic():
    dt, t0 = 1e-2, 0.3
    qs = [(t0 - i * dt) ** 3 for i in range(3)]
    err = backward_velocity(*qs, dt) - 3 * t0**2
    assert err == pytest.approx(-2 * dt**2, rel=1e-6)  # -(1/3) q''' dt^2 with q''' = 6


@pytest.mark.parametrize("n", [0, 1, 3])
def test_delay_line_delays_by_n_samples(n):
    s = delay_line_state(n, initial=-1.0)
    out = [delay_line_step(s, float(k)) for k in range(8)]
    assert out == [-1.0] * n + [float(k) for k in range(8 - n)]


def test_noise_gain_constants():
    from rfpt.blocks import ACCELERATION_NOISE_GAIN, VELOCITY_NOISE_GAIN

    rng = np.random.default_rng(0)
    q = rng.standard_normal(400000)
    v = (3 * q[2:] - 4 * q[1:-1] + q[:-2]) / 2
    a = 2 * q[3:] - 5 * q[2:-1] + 4 * q[1:-2] - q[:-3]
    assert np.std(v) == pytest.approx(VELOCITY_NOISE_GAIN, rel=0.01)
    assert np.std(a) == pytest.approx(ACCELERATION_NOISE_GAIN, rel=0.01)
    assert math.isclose(VELOCITY_NOISE_GAIN, math.sqrt(26) / 2)


def test_prescription_gains_that_overflow_are_a_one_line_error():
    """Found by the scenario fuzzer: lambda_ = 1e300 overflowed lambda_**3 inside pack()."""
    import pytest

    from rfpt import RFPTConfig

    with pytest.raises(ValueError, match=r"lambda_ must be small enough .* got 1e\+300"):
        RFPTConfig(lambda_=1e300)


def test_prescription_gains_that_underflow_are_a_one_line_error():
    """lambda_ = 1e-70 at order 5: lambda_**5 underflows to 0, a gain the firmware's
    rfpt_params_check refuses (every gain of the order > 0); Python refuses it too."""
    import pytest

    from rfpt import RFPTConfig

    with pytest.raises(ValueError, match=r"lambda_ must be large enough .* got 1e-70"):
        RFPTConfig(lambda_=1e-70, order=5)
    from rfpt.controllers._rfpt_config import P_JOINTS, PJ_GAINS

    gains = RFPTConfig(lambda_=1e-70, order=3).pack()[P_JOINTS + PJ_GAINS:][:3]
    assert gains[2] > 0  # 1e-210: still a number
