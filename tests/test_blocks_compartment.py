"""Compartment chain (eq. 22, 24, 28-30) against closed forms."""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from rfpt.blocks import (
    compartment_chain_matrices,
    compartment_chain_step,
    discretize_compartments,
    double_compartment_matrices,
    double_compartment_step,
    filter_signal,
)


def test_double_compartment_matrices_are_eq22():
    tau = 2e-3
    a, b = double_compartment_matrices(tau)
    np.testing.assert_allclose(a, [[-1 / tau, 0], [1 / tau, -1 / tau]])
    np.testing.assert_allclose(b, [[1.0], [0.0]])


@pytest.mark.parametrize("n", [1, 2, 3, 5])
@pytest.mark.parametrize("ratio", [0.2, 1.0, 5.0])
def test_exact_discretization_matches_van_loan_expm(n, ratio):
    tau, dt = 1e-3, ratio * 1e-3
    a, b, _ = compartment_chain_matrices(tau, n)
    m = np.zeros((n + 1, n + 1))
    m[:n, :n] = a
    m[:n, n:] = b
    e = expm(m * dt)
    c = discretize_compartments(tau, dt, n, "exact")
    np.testing.assert_allclose(c.phi, e[:n, :n], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(c.gamma, e[:n, n], rtol=1e-12, atol=1e-18)


def test_double_compartment_closed_form_phi():
    tau, dt = 1e-3, 1e-3
    c = discretize_compartments(tau, dt)
    a = dt / tau
    np.testing.assert_allclose(c.phi, math.exp(-a) * np.array([[1, 0], [a, 1]]), rtol=1e-14)


@pytest.mark.parametrize("n", [1, 2, 4])
def test_unit_dc_gain_after_division_by_tau(n):
    """S_n(0) = tau U(0) (text after eq. 24): the output S_n/tau settles at the input."""
    y = filter_signal(np.full(2000, 3.7), tau=1e-3, dt=1e-3, n=n)
    assert y[-1] == pytest.approx(3.7, rel=1e-12)


def test_step_response_matches_closed_form_at_samples():
    """Unit step on the double compartment: y(t) = 1 - (1 + t/tau) exp(-t/tau)."""
    tau, dt = 1e-3, 0.25e-3
    y = filter_signal(np.ones(80), tau, dt)
    t = dt * np.arange(1, 81)
    np.testing.assert_allclose(y, 1 - (1 + t / tau) * np.exp(-t / tau), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_low_frequency_delay_is_n_tau(n):
    """A slow sine comes out delayed by about n*tau (eq. 28-29)."""
    tau, dt, w = 1e-3, 1e-4, 12.0
    t = dt * np.arange(1, 200001)
    y = filter_signal(np.sin(w * t), tau, dt, n)
    tail = slice(len(t) // 2, None)
    # least-squares phase of the output at the input frequency
    c = np.column_stack([np.sin(w * t[tail]), np.cos(w * t[tail])])
    coef = np.linalg.lstsq(c, y[tail], rcond=None)[0]
    # with input held over the preceding period, the discrete output leads by dt/2 at most
    delay = -math.atan2(coef[1], coef[0]) / w + dt / 2
    assert delay == pytest.approx(n * tau, rel=0.01)
    assert math.hypot(*coef) == pytest.approx(1.0, abs=1e-3)


def test_euler_at_h_equal_tau_is_a_pure_delay():
    """docs/conventions.md §3.6: explicit Euler with h = tau turns S2/tau into a pure delay.

    With the newest sample held over the preceding period (the loop's convention), y[k] is
    u[k-1]: n - 1 = 1 sample here (n = 2 samples with the input held over the next period).
    """
    rng = np.random.default_rng(3)
    u = rng.standard_normal(50)
    y = filter_signal(u, tau=1e-3, dt=1e-3, n=2, method="euler")
    np.testing.assert_allclose(y[1:], u[:-1], rtol=1e-12)
    y_exact = filter_signal(u, tau=1e-3, dt=1e-3, n=2, method="exact")
    assert np.std(y_exact[10:]) < 0.7 * np.std(u)


def test_euler_and_exact_agree_for_small_steps():
    tau, dt = 1e-3, 1e-6
    t = dt * np.arange(1, 5001)
    u = np.sin(200 * t)
    ye = filter_signal(u, tau, dt, method="euler")
    yx = filter_signal(u, tau, dt, method="exact")
    assert np.max(np.abs(ye - yx)) < 2e-3


def test_double_step_equals_chain_step():
    c = discretize_compartments(1e-3, 1e-3)
    x1 = np.array([0.3, -0.2])
    x2 = x1.copy()
    for u in (1.0, -2.0, 0.5):
        y1 = double_compartment_step(c.phi[0, 0], c.phi[1, 0], c.phi[1, 1], c.gamma[0],
                                     c.gamma[1], 1 / c.tau, x1, u)
        y2 = compartment_chain_step(c.phi, c.gamma, 1 / c.tau, x2, u)
        assert y1 == pytest.approx(y2, rel=1e-15)


@pytest.mark.parametrize("bad", [0.0, -1e-3, float("nan"), float("inf")])
def test_bad_tau_is_rejected_naming_it(bad):
    with pytest.raises(ValueError, match="tau"):
        discretize_compartments(bad, 1e-3)
