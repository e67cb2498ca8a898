"""The filtered loop of the RFPT deformation: compartments on the deformation's inputs, eq. 32b
on the positions; its poles and spectral radius, and its iteration.

The *filtered loop* is what the controller actually iterates (docs/conventions.md §3.3, §4):
the pair
(previous deformed acceleration, realized acceleration answering it) reaches ``G`` through the
compartments, and the realized acceleration is estimated from sampled positions by eq. 32b::

    x[k] = G(H[x[k-1]], H[M[a]][k], q_des),   a[j] = F(x[j])  held over [t_j, t_{j+1})

``H`` is the compartment chain as the controller runs it and ``M`` the measurement (exact
kinematics of the held acceleration + eq. 32b).  ``filtered_loop_poles`` linearizes it;
``iterate_filtered`` runs it without linearizing.
"""

from __future__ import annotations

import math
from typing import Literal

import control
import numpy as np

from ..blocks import (
    backward_acceleration,
    compartment_chain_step,
    deformation,
    discretize_compartments,
)
from ._filters import compartment_discrete_state_space

__all__ = ["Measurement", "filtered_loop_poles", "filtered_loop_spectral_radius",
           "iterate_filtered", "measurement_response"]

Measurement = Literal["backward_difference", "ideal"]


def measurement_response(dt: float, measurement: Measurement = "backward_difference",
                         length: int = 8) -> np.ndarray:
    """Impulse response from the held acceleration sequence ``a[j]`` to the estimate at ``t_k``.

    ``"backward_difference"``: a unit acceleration held over ``[t_0, t_1)`` moves the position
    (exact kinematics), which is sampled and put through eq. 32b
    (``rfpt.blocks.backward_acceleration``); this gives ``[0, 1, 1/2, -1/2, 0, ...]``.
    ``"ideal"``: the true acceleration answering the previous input, ``[0, 1, 0, ...]``.
    """
    if measurement not in ("backward_difference", "ideal"):
        raise ValueError("measurement must be 'backward_difference' or 'ideal', got "
                         f"{measurement!r}")
    h = float(dt)
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"dt must be a finite number > 0 [s], got {dt!r}")
    m = np.zeros(length)
    if measurement == "ideal":
        m[1] = 1.0
        return m
    q = np.zeros(length + 3)  # q[i + 3] is the position at t_i; quiet past
    v = 0.0
    for i in range(length - 1):
        a = 1.0 if i == 0 else 0.0
        q[i + 4] = q[i + 3] + h * v + 0.5 * h * h * a
        v += h * a
    for k in range(length):
        m[k] = backward_acceleration(q[k + 3], q[k + 2], q[k + 1], q[k], h)
    m[np.abs(m) < 1e-9] = 0.0
    return m


def _fir(taps: np.ndarray, dt: float) -> control.StateSpace:
    taps = np.trim_zeros(np.asarray(taps, dtype=float), "b")
    den = np.zeros(taps.size)
    den[0] = 1.0
    return control.ss(control.tf(taps, den, dt))


def _loop_state_space(g_prime: float, tau_acc: float, dt: float, n: int, method: str,
                      measurement: Measurement, filtered: bool) -> np.ndarray:
    if filtered:
        h = compartment_discrete_state_space(tau_acc, dt, n, method, "controller")  # type: ignore[arg-type]
    else:
        h = control.ss([], [], [], [[1.0]], dt)
    zinv = control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], dt)
    m = _fir(measurement_response(dt, measurement), dt)
    loop = control.parallel(control.series(zinv, h), control.series(m, h) * (g_prime - 1.0))
    a, b, c, d = (np.asarray(x, dtype=float) for x in (loop.A, loop.B, loop.C, loop.D))
    if abs(d[0, 0]) > 1e-12:  # pragma: no cover - every path has a one-sample delay
        raise RuntimeError("algebraic loop in the linearized iteration")
    return a + b @ c  # unity positive feedback: delta x = L delta x


def filtered_loop_poles(g_prime: float, *, tau_acc: float = 1e-3, dt: float = 1e-3, n: int = 2,
                        method: Literal["exact", "euler"] = "exact",
                        measurement: Measurement = "backward_difference",
                        filtered: bool = True) -> np.ndarray:
    """Poles of the deformation iteration linearized with its real inputs (module docstring).

    Parameters
    ----------
    g_prime : float
        ``G'`` of the simple map at the fixed point, ``1 + B_c A_c (x* + K_c) F'``: the
        linearized ``G`` has slope 1 in the previous deformed value and ``G' - 1`` in the
        realized acceleration.
    tau_acc, dt : float
        Time constant of the compartments on the pair, control period [s].
    n : int
        Compartments per chain.
    method : {"exact", "euler"}
        Their discretization.
    measurement : {"backward_difference", "ideal"}
        How the realized acceleration is obtained (``measurement_response``).
    filtered : bool
        ``False``: the exact-delay variant (pair unfiltered, one cycle old).

    Returns
    -------
    ndarray of complex
        Eigenvalues of the closed loop; it contracts iff all lie inside the unit circle.
    """
    return np.linalg.eigvals(_loop_state_space(float(g_prime), tau_acc, dt, n, method,
                                               measurement, filtered))


def filtered_loop_spectral_radius(g_prime, **kwargs) -> np.ndarray | float:
    """Largest pole modulus of ``filtered_loop_poles`` (vectorized over ``g_prime``)."""
    g = np.asarray(g_prime, dtype=float)
    r = np.array([np.max(np.abs(filtered_loop_poles(x, **kwargs))) for x in g.ravel()])
    return float(r[0]) if g.ndim == 0 else r.reshape(g.shape)


def iterate_filtered(slope: float, offset: float, q_des: float, k_c: float, b_c: float,
                     a_c: float, *, tau_acc: float = 1e-3, dt: float = 1e-3, n: int = 2,
                     method: Literal["exact", "euler"] = "exact",
                     measurement: Measurement = "backward_difference", filtered: bool = True,
                     n_iter: int = 2000) -> np.ndarray:
    """The deformation iterated as the controller runs it, not linearized (module docstring).

    A static affine response ``a = slope q_def + offset`` is held over each period, the
    position is integrated exactly and sampled, eq. 32b estimates the acceleration, the pair
    passes through two identical compartment chains (``filtered``) or is taken one cycle old,
    and eq. 15 deforms; the first cycle uses ``q_def = q_des``, the filters start at rest at 0.
    Returns the ``n_iter`` deformed accelerations.
    """
    coeffs = discretize_compartments(tau_acc, dt, n, method)
    inv_tau = 1.0 / tau_acc
    xf_def = np.zeros(n)
    xf_real = np.zeros(n)
    h = dt
    q_hist = [0.0, 0.0, 0.0, 0.0]  # newest first, at rest
    v = 0.0
    a_prev = 0.0
    x_prev = q_des
    out = np.empty(n_iter)
    for k in range(n_iter):
        if k > 0:  # the plant moved under a_prev over [t_{k-1}, t_k]
            q_new = q_hist[0] + h * v + 0.5 * h * h * a_prev
            v += h * a_prev
            q_hist = [q_new] + q_hist[:3]
        if measurement == "ideal":
            real = a_prev
        else:
            real = backward_acceleration(q_hist[0], q_hist[1], q_hist[2], q_hist[3], h)
        if k == 0:
            x = q_des
        else:
            if filtered:
                d_used = compartment_chain_step(coeffs.phi, coeffs.gamma, inv_tau, xf_def, x_prev)
                r_used = compartment_chain_step(coeffs.phi, coeffs.gamma, inv_tau, xf_real, real)
            else:
                d_used, r_used = x_prev, real
            x = deformation(d_used, r_used, q_des, k_c, b_c, a_c)
        if not math.isfinite(x) or abs(x) > 1e6 * k_c:
            out[k:] = np.inf
            return out
        out[k] = x
        x_prev = x
        a_prev = slope * x + offset
    return out
