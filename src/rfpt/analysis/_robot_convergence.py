"""Local convergence of the n-joint deformation (docs/robots.md §2).

Linearizing the projection form (eq. 2.10) at its fixed point (``h -> 0``, ``sigma(z) ~ z``)::

    x_k - x* ~ (I + B_c A_c K_c J)(x_{k-1} - x*),    J = H(q)^-1 H~(q)

for a rigid robot ``H q'' + n = tau`` controlled through the model ``tau = H~ x + n~``; the
iteration contracts locally where the spectral radius ``rho(I + B_c A_c K_c J) < 1``.  ``J``
depends on the configuration, so a run gives a range of ``rho``.  With ``c = A_c K_c`` and
``B_c = -1``, an eigenvalue ``lambda`` of ``J`` contracts for ``0 < c < 2 Re(lambda) /
|lambda|^2`` (``B_c = +1`` needs ``Re(lambda) < 0``).
"""

from __future__ import annotations

import math

import numpy as np

from .._validate import number, sign


def response_jacobian(h_true: np.ndarray, h_model: np.ndarray) -> np.ndarray:
    """``J = H^-1 H~`` (docs/robots.md §2), for one (n, n) pair or stacks (N, n, n)."""
    return np.linalg.solve(h_true, h_model)


def contraction_matrix(jacobian: np.ndarray, k_c: float, b_c: float, a_c: float) -> np.ndarray:
    """``I + B_c A_c K_c J`` of the linearized deformation (docs/robots.md §2)."""
    n = jacobian.shape[-1]
    return np.eye(n) + b_c * a_c * k_c * jacobian


def spectral_radius(m: np.ndarray) -> np.ndarray:
    """``rho(M)``: largest eigenvalue modulus (stacks of matrices give one per matrix)."""
    return np.max(np.abs(np.linalg.eigvals(m)), axis=-1)


def contracting_gain_limit(eigenvalues: np.ndarray, b_c: float = -1.0) -> float:
    """Largest ``c = A_c K_c`` with ``rho(I + B_c c J) < 1`` for every eigenvalue given:
    ``min 2 B Re(lambda) / |lambda|^2`` with ``B = -B_c`` (0 if some eigenvalue cannot
    contract)."""
    lam = np.asarray(eigenvalues).ravel()
    limits = -2.0 * b_c * lam.real / np.abs(lam) ** 2
    return float(max(np.min(limits), 0.0))


def model_error_gain_limit(delta: float, b_c: float = -1.0, n_points: int = 721) -> float:
    """Largest ``c = A_c K_c`` that contracts for every ``J`` whose eigenvalues lie within
    ``|lambda - 1| <= delta`` (the relative model-error bound ``delta < 1``; docs/robots.md §2)."""
    delta = number("model_error", delta, ge=0.0, lt=1.0)
    b_c = sign("controller.b_c", b_c)
    phi = np.linspace(0.0, 2.0 * math.pi, n_points)
    boundary = 1.0 + delta * np.exp(1j * phi)
    return contracting_gain_limit(np.concatenate([boundary, [1.0 + 0j]]), b_c)


def rho_along_run(q: np.ndarray, true_mass_matrix, model_mass_matrix, k_c: float, b_c: float,
                  a_c: float) -> tuple[np.ndarray, np.ndarray]:
    """``rho(I + B_c A_c K_c H(q)^-1 H~(q))`` and the eigenvalues of ``J`` at every row of
    ``q`` (N, n); ``*_mass_matrix(q)`` give ``H`` and ``H~``."""
    h = np.array([true_mass_matrix(qk) for qk in q])
    hm = np.array([model_mass_matrix(qk) for qk in q])
    jac = response_jacobian(h, hm)
    return spectral_radius(contraction_matrix(jac, k_c, b_c, a_c)), np.linalg.eigvals(jac)


def convergence_summary(rho: np.ndarray, eigenvalues: np.ndarray, k_c: float, b_c: float,
                        a_c: float, model_error: float | None = None) -> dict:
    """The JSON summary of ``rfpt analyze convergence`` for a robot scenario: ``rho_min``,
    ``rho_max``, ``share_rho_ge_1``, ``a_c_range`` (the ``A_c`` [s^2/rad] that contract on every
    cycle of the run at this ``K_c``) and, for a stated ``model_error`` bound, the ``A_c``
    range that contracts for every model within it."""
    c_run = contracting_gain_limit(eigenvalues, b_c)
    out = {
        "rho_min": float(np.min(rho)),
        "rho_max": float(np.max(rho)),
        "share_rho_ge_1": float(np.mean(rho >= 1.0)),
        "a_c_range": [0.0, c_run / k_c],
        "a_c_kc_range": [0.0, c_run],
        "jacobian_eigenvalue_real_range": [float(np.min(eigenvalues.real)),
                                           float(np.max(eigenvalues.real))],
        "a_c": a_c,
        "k_c": k_c,
        "b_c": b_c,
    }
    if model_error is not None:
        c_bound = model_error_gain_limit(model_error, b_c)
        out["model_error"] = model_error
        out["a_c_range_for_model_error"] = [0.0, c_bound / k_c]
        out["a_c_kc_range_for_model_error"] = [0.0, c_bound]
    return out
