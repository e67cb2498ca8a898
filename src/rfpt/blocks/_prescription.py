"""Kinematic prescription (eq. 4-14): ``(Lambda + d/dt)^n e_int = 0`` expanded binomially.

With ``e = q_N - q_R`` and the tracking-error signals ``s_1 = de/dt``, ``s_2 = e``,
``s_3 = int e dt``, ``s_4 = int int e``, ... the prescription of order ``n`` asks for::

    q_des = q_N'' + sum_{l=1..n} C(n, l) Lambda^l s_l                       (eq. 7, 14)

For ``n = 3`` (the paper's) this is ``q_N'' + Lambda^3 e_int + 3 Lambda^2 e + 3 Lambda de``,
equivalent to PID gains ``K_i = Lambda^3``, ``K_p = 3 Lambda^2``, ``K_d = 3 Lambda``.
``n = 2`` is a PD rule, ``n = 1`` damps the velocity error only.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

MAX_ORDER = 5
"""Largest supported prescription order (three error integrals)."""


def _check(lambda_: float, order: int) -> None:
    if not (isinstance(lambda_, int | float) and math.isfinite(lambda_) and lambda_ > 0):
        raise ValueError(f"lambda_ must be a finite number > 0 [1/s], got {lambda_!r}")
    if not (isinstance(order, int | np.integer) and 1 <= order <= MAX_ORDER):
        raise ValueError(f"order must be an integer in 1..{MAX_ORDER}, got {order!r}")


def prescription_gains(lambda_: float, order: int = 3) -> np.ndarray:
    """Binomial gains ``C(n, l) Lambda^l`` for ``l = 1..n`` (eq. 7).

    Element ``l - 1`` multiplies ``s_l`` (``de/dt``, ``e``, ``int e``, ...).
    For ``n = 3``: ``[3 Lambda, 3 Lambda^2, Lambda^3]``.
    """
    _check(lambda_, order)
    try:
        gains = [math.comb(order, l) * float(lambda_)**l for l in range(1, order + 1)]
    except OverflowError:
        gains = [math.inf]
    if not all(math.isfinite(g) for g in gains):  # e.g. lambda_ = 1e300 at order 3
        raise ValueError(f"lambda_ must be small enough that the prescription gains "
                         f"C(n, l) lambda_^l (eq. 7, n = {order}) are finite, got {lambda_!r}")
    if not all(g > 0.0 for g in gains):  # e.g. lambda_ = 1e-70 at order 5: lambda_^5 is 0
        raise ValueError(f"lambda_ must be large enough that the prescription gains "
                         f"C(n, l) lambda_^l (eq. 7, n = {order}) are > 0 (no underflow; the "
                         f"firmware's rfpt_params_check rule), got {lambda_!r}")
    return np.array(gains, dtype=float)


class PIDGains(NamedTuple):
    """PID gains equivalent to a third-order prescription (eq. 14)."""

    k_p: float
    k_i: float
    k_d: float


def equivalent_pid_gains(lambda_: float) -> PIDGains:
    """``K_p = 3 Lambda^2``, ``K_i = Lambda^3``, ``K_d = 3 Lambda`` (text after eq. 14)."""
    g = prescription_gains(lambda_, 3)
    return PIDGains(k_p=float(g[1]), k_i=float(g[2]), k_d=float(g[0]))


@njit(cache=True, error_model="numpy", inline="always")
def desired_acceleration_at(nominal_acc: float, de: float, e: float, s: np.ndarray,
                            i_integrals: int, p: np.ndarray, i_gains: int, order: int) -> float:
    """Desired acceleration of the kinematic prescription, eq. 14 (any order, eq. 7).

    Offset form: the gains of ``prescription_gains`` are ``p[i_gains:i_gains + order]``
    and the error integrals ``int e, int int e, ...`` are ``s[i_integrals:]``.
    """
    acc = nominal_acc + p[i_gains] * de
    if order >= 2:
        acc += p[i_gains + 1] * e
    for l in range(2, order):
        acc += p[i_gains + l] * s[i_integrals + l - 2]
    return acc


@njit(cache=True, error_model="numpy")
def desired_acceleration(nominal_acc: float, de: float, e: float, integrals: np.ndarray,
                         gains: np.ndarray) -> float:
    """Desired acceleration of the kinematic prescription, eq. 14 (any order, eq. 7).

    ``gains`` from ``prescription_gains`` (length ``n``); ``integrals`` holds
    ``int e, int int e, ...`` (at least ``n - 2`` entries).
    """
    return desired_acceleration_at(nominal_acc, de, e, integrals, 0, gains, 0, gains.shape[0])


@njit(cache=True, error_model="numpy", inline="always")
def integrate_error_at(s: np.ndarray, i0: int, e: float, dt: float, n_integrals: int) -> None:
    """Advance the error integrals ``s[i0], s[i0 + 1], ...`` by one period (rectangle rule).

    Newest sample included: ``I_1 += e dt``, ``I_2 += I_1 dt``, ...
    """
    prev = e
    for i in range(n_integrals):
        s[i0 + i] += prev * dt
        prev = s[i0 + i]


@njit(cache=True, error_model="numpy")
def integrate_error(integrals: np.ndarray, e: float, dt: float, n_integrals: int) -> None:
    """``integrate_error_at`` on an array of its own."""
    integrate_error_at(integrals, 0, e, dt, n_integrals)
