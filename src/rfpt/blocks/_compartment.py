"""Compartment models: the paper's double compartment (eq. 22) and its N-chain generalization.

A chain of ``n`` compartments with time constant ``tau`` [s] driven by ``u``::

    dS_1/dt = -S_1/tau + u                  (eq. 22a)
    dS_i/dt = -S_i/tau + S_{i-1}/tau        (eq. 22b for i = 2)

with output ``y = S_n / tau`` (eq. 29).  Its transfer function is
``Y(s)/U(s) = 1 / (tau s + 1)^n``: unit DC gain and a low-frequency delay of ``n tau``
(``2 tau`` for the paper's double compartment, eq. 28-29).

The chain is discretized for a control period ``dt`` [s] with a zero-order hold on ``u``,
exactly::

    Phi = exp(A dt),   Phi[i, j] = exp(-a) a**(i-j) / (i-j)!   (i >= j),  a = dt / tau
    Gamma = int_0^dt exp(A s) B ds,   Gamma[i] = tau * P(i + 1, a)

with ``P`` the regularized lower incomplete gamma function (for n = 2 this is eq. 30 over one
sample: ``Phi = e^{-a} [[1, 0], [a, 1]]``).  Explicit Euler (``Phi = I + A dt``,
``Gamma = B dt``) is offered for contrast only: at ``dt = tau`` it degenerates into a pure
delay of whole samples with no filtering at all (``n`` samples with the input held over the
next period; ``n - 1`` with the convention used here, the newest sample held over the
preceding period, which is how the controller feeds its compartments).
"""

from __future__ import annotations

import math
from typing import Literal, NamedTuple

import numpy as np
from numba import njit

Discretization = Literal["exact", "euler"]


def _check_tau_n(tau: float, n: int) -> None:
    if not (isinstance(tau, int | float) and math.isfinite(tau) and tau > 0):
        raise ValueError(f"tau must be a finite number > 0 [s], got {tau!r}")
    if not (isinstance(n, int | np.integer) and n >= 1):
        raise ValueError(f"n_compartments must be an integer >= 1, got {n!r}")


def compartment_chain_matrices(tau: float, n: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous-time state-space matrices of a chain of ``n`` compartments (eq. 22).

    Parameters
    ----------
    tau : float
        Compartment time constant [s].
    n : int, default 2
        Number of compartments; 2 is the paper's double compartment.

    Returns
    -------
    A : ndarray, shape (n, n)
        ``-1/tau`` on the diagonal, ``1/tau`` on the first sub-diagonal.
    B : ndarray, shape (n, 1)
        ``[1, 0, ..., 0]^T``: the input drives the first compartment.
    C : ndarray, shape (1, n)
        ``[0, ..., 0, 1/tau]``: the output is ``S_n / tau`` (eq. 29).
    """
    _check_tau_n(tau, n)
    a = -np.eye(n) / tau + np.eye(n, k=-1) / tau
    b = np.zeros((n, 1))
    b[0, 0] = 1.0
    c = np.zeros((1, n))
    c[0, -1] = 1.0 / tau
    return a, b, c


def double_compartment_matrices(tau: float) -> tuple[np.ndarray, np.ndarray]:
    """``A`` and ``B`` of the double compartment model, eq. 22 (text after eq. 29).

    ``A = [[-1/tau, 0], [1/tau, -1/tau]]``, ``B = [1, 0]^T``; ``tau`` in seconds.
    """
    a, b, _ = compartment_chain_matrices(tau, 2)
    return a, b


class CompartmentCoefficients(NamedTuple):
    """Discrete-time coefficients of a compartment chain for one control period.

    Attributes
    ----------
    phi : ndarray, shape (n, n)
        State transition over one period.
    gamma : ndarray, shape (n,)
        Input gain over one period (zero-order hold).
    tau : float
        Time constant [s]; the output is ``x[-1] / tau``.
    dt : float
        Control period [s].
    """

    phi: np.ndarray
    gamma: np.ndarray
    tau: float
    dt: float


def discretize_compartments(
    tau: float, dt: float, n: int = 2, method: Discretization = "exact"
) -> CompartmentCoefficients:
    """Discretize a chain of ``n`` compartments (eq. 22) for a control period ``dt``.

    Parameters
    ----------
    tau : float
        Compartment time constant [s], > 0.
    dt : float
        Control period [s], > 0.
    n : int, default 2
        Number of compartments.
    method : {"exact", "euler"}
        ``"exact"``: zero-order-hold matrix exponential (closed form, see module docstring).
        ``"euler"``: explicit Euler, for contrast; at ``dt == tau`` a pure delay.
    """
    _check_tau_n(tau, n)
    if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a finite number > 0 [s], got {dt!r}")
    if method == "exact":
        a = dt / tau
        phi = np.zeros((n, n))
        for i in range(n):
            for j in range(i + 1):
                phi[i, j] = math.exp(-a) * a ** (i - j) / math.factorial(i - j)
        from scipy.special import gammainc  # here: `import rfpt.controllers` without it

        gamma = tau * gammainc(np.arange(1, n + 1), a)
    elif method == "euler":
        a_mat, b_mat, _ = compartment_chain_matrices(tau, n)
        phi = np.eye(n) + dt * a_mat
        gamma = dt * b_mat[:, 0]
    else:
        raise ValueError(f"method must be 'exact' or 'euler', got {method!r}")
    return CompartmentCoefficients(phi=phi, gamma=np.asarray(gamma, dtype=float), tau=float(tau),
                                   dt=float(dt))


def compartment_steady_state(tau: float, u0: float, n: int = 2) -> np.ndarray:
    """State of the chain at rest under a constant input ``u0``: every ``S_i = tau * u0``."""
    _check_tau_n(tau, n)
    return np.full(n, tau * u0)


@njit(cache=True, error_model="numpy", inline="always")
def double_compartment_update(phi00: float, phi10: float, phi11: float, gamma0: float,
                              gamma1: float, inv_tau: float, x: np.ndarray, i0: int,
                              u: float) -> float:
    """Advance the double compartment (eq. 22) by one period and return ``S_2 / tau`` (eq. 29).

    ``[S_1, S_2]`` are ``x[i0]``, ``x[i0 + 1]`` (updated in place) with the input ``u`` held
    over the period; the coefficients are those of ``discretize_compartments``
    (``phi01 = 0``).  The offset form lets a controller keep its compartments inside one
    state array without slicing on the hot path.
    """
    s1 = phi00 * x[i0] + gamma0 * u
    s2 = phi10 * x[i0] + phi11 * x[i0 + 1] + gamma1 * u
    x[i0] = s1
    x[i0 + 1] = s2
    return s2 * inv_tau


@njit(cache=True, error_model="numpy")
def double_compartment_step(phi00: float, phi10: float, phi11: float, gamma0: float,
                            gamma1: float, inv_tau: float, x: np.ndarray, u: float) -> float:
    """``double_compartment_update`` on ``x = [S_1, S_2]`` (eq. 22, 29)."""
    return double_compartment_update(phi00, phi10, phi11, gamma0, gamma1, inv_tau, x, 0, u)


@njit(cache=True, error_model="numpy")
def compartment_chain_step(phi: np.ndarray, gamma: np.ndarray, inv_tau: float, x: np.ndarray,
                           u: float) -> float:
    """Advance a chain of compartments by one period and return ``S_n / tau`` (eq. 22, 29).

    ``x`` (shape (n,)) is updated in place; ``phi`` is lower triangular.
    """
    n = x.shape[0]
    for i in range(n - 1, -1, -1):  # lower triangular: update from the last row backwards
        acc = gamma[i] * u
        for j in range(i + 1):
            acc += phi[i, j] * x[j]
        x[i] = acc
    return x[n - 1] * inv_tau


def filter_signal(u: np.ndarray, tau: float, dt: float, n: int = 2,
                  method: Discretization = "exact", x0: np.ndarray | None = None) -> np.ndarray:
    """Filter a sampled signal through a compartment chain; convenience for analysis.

    Sample ``k`` of the output is the chain's output after input ``u[k]`` was held over the
    preceding period.  ``x0`` defaults to a quiet past (all zeros).
    """
    coeffs = discretize_compartments(tau, dt, n, method)
    x = np.zeros(n) if x0 is None else np.array(x0, dtype=float)
    return _filter_loop(coeffs.phi, coeffs.gamma, 1.0 / tau, x, np.asarray(u, dtype=float))


@njit(cache=True, error_model="numpy")
def _filter_loop(phi, gamma, inv_tau, x, u):
    y = np.empty_like(u)
    for k in range(u.shape[0]):
        y[k] = compartment_chain_step(phi, gamma, inv_tau, x, u[k])
    return y
