"""The simple map of the RFPT deformation (eq. 17) on an affine response: orbits, their
classification, basin maps, the bifurcation diagram and the Lyapunov exponent (chaotic regime).

The *simple map* is the paper's eq. 17: ``x[k+1] = G(x[k], F(x[k]), q_des)`` with a static
response ``F`` (here affine, ``F(x) = slope x + offset``, ``slope = F'`` of eq. 16) and ``G`` of
eq. 15 (``rfpt.blocks.deformation``).  Near its fixed point it contracts iff
``|G'| < 1`` (eq. 19-21), ``G' = 1 + B_c A_c (x* + K_c) F'``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..blocks import (
    contraction_factor_at_fixed_point,
    deformation,
    deformation_slope,
    false_fixed_point,
    linear_response_fixed_point,
)

__all__ = ["BasinMap", "CONVERGED", "DIVERGED", "FALSE_FIXED_POINT", "ORBIT_CODE_NAMES",
           "OSCILLATING", "basin_map_bc_ac", "basin_map_gain_slope", "basin_start",
           "bifurcation_diagram", "classify_orbit", "iterate_map", "lyapunov_exponent"]

CONVERGED = 0
"""Orbit code: converges to the dynamic fixed point."""
FALSE_FIXED_POINT = 1
"""Orbit code: runs to the false fixed point ``-K_c`` (§2.2)."""
OSCILLATING = 2
"""Orbit code: neither contracts nor grows (periodic, chaotic, or too slow to tell)."""
DIVERGED = 3
"""Orbit code: moves away from the fixed point (grows, escapes, or becomes non-finite)."""
ORBIT_CODE_NAMES = {CONVERGED: "converged", FALSE_FIXED_POINT: "false fixed point -Kc",
                    OSCILLATING: "oscillating / chaotic", DIVERGED: "diverging"}


@njit(cache=True, error_model="numpy")
def _orbit(slope, offset, q_des, k_c, b_c, a_c, x0, out):
    x = x0
    out[0] = x
    for i in range(1, out.shape[0]):
        x = deformation(x, slope * x + offset, q_des, k_c, b_c, a_c)
        if not math.isfinite(x) or abs(x) > 1e6 * k_c:
            for j in range(i, out.shape[0]):
                out[j] = np.inf
            return
        out[i] = x


def iterate_map(slope: float, offset: float, q_des: float, k_c: float, b_c: float, a_c: float,
                n: int = 400, x0: float | None = None) -> np.ndarray:
    """Orbit of the simple map (eq. 15 on ``F(x) = slope x + offset``), ``n + 1`` values.

    ``x0`` defaults to ``q_des`` (the paper's initial condition).  Accelerations in
    [m/s**2] (or [rad/s**2]); an orbit leaving ``1e6 K_c`` is set to ``inf`` from there on.
    """
    out = np.empty(n + 1)
    _orbit(float(slope), float(offset), float(q_des), float(k_c), float(b_c), float(a_c),
           float(q_des if x0 is None else x0), out)
    return out


def classify_orbit(orbit: np.ndarray, x_star: float, k_c: float) -> int:
    """Classify an orbit: ``CONVERGED``, ``FALSE_FIXED_POINT``, ``OSCILLATING`` or
    ``DIVERGED``.

    Converged: the largest distance to ``x_star`` over the last quarter is below half of that
    over the second quarter (still contracting) or below ``1e-9 K_c``.  False fixed point: the
    last quarter stays within ``1e-6 K_c`` of ``-K_c``.  Diverging: the distance over the last
    quarter is more than twice that over the second one, or beyond ``1e3 K_c``.
    """
    orbit = np.asarray(orbit, dtype=float)
    if not np.all(np.isfinite(orbit)):
        return DIVERGED
    n = orbit.size
    late = orbit[3 * n // 4:]
    mid = orbit[n // 4:n // 2]
    tol = 1e-9 * k_c
    e_late = np.max(np.abs(late - x_star))
    e_mid = np.max(np.abs(mid - x_star))
    if e_late < tol or e_late < 0.5 * e_mid:
        return CONVERGED
    if np.max(np.abs(late - false_fixed_point(k_c))) < 1e-6 * k_c:
        return FALSE_FIXED_POINT
    if np.max(np.abs(late)) > 1e3 * k_c or e_late > 2.0 * e_mid:
        return DIVERGED
    return OSCILLATING


@dataclass(frozen=True)
class BasinMap:
    """Where the simple map converges, on a grid of two parameters.

    Attributes
    ----------
    x_name, y_name : str
        Names (with units) of the grid axes.
    x, y : ndarray
        Grid values.
    codes : ndarray of int, shape (len(y), len(x))
        Orbit codes (``ORBIT_CODE_NAMES``) from direct iteration.
    g_prime : ndarray, shape (len(y), len(x))
        Predicted ``G'`` at the dynamic fixed point (eq. 21 with ``tanh = 0``).
    params : dict
        The fixed parameters.
    """

    x_name: str
    x: np.ndarray
    y_name: str
    y: np.ndarray
    codes: np.ndarray
    g_prime: np.ndarray
    params: dict = field(default_factory=dict)

    @property
    def predicted_contracting(self) -> np.ndarray:
        """``|G'| < 1`` at the dynamic fixed point."""
        return np.abs(self.g_prime) < 1.0

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return {"x_name": self.x_name, "x": self.x.tolist(), "y_name": self.y_name,
                "y": self.y.tolist(), "codes": self.codes.tolist(),
                "code_names": {str(k): v for k, v in ORBIT_CODE_NAMES.items()},
                "g_prime_at_fixed_point": self.g_prime.tolist(), "params": self.params}


def basin_start(q_des: float, x_star: float, k_c: float) -> float:
    """Start of the basin orbits: ``q_des`` (the paper's ``q_def(0)``), unless that is already
    the fixed point; then ``x* + 1e-3 K_c``, so that the orbit tests the fixed point's stability.
    """
    return q_des if abs(q_des - x_star) > 1e-6 * k_c else x_star + 1e-3 * k_c


def _basin(points, shape, q_des, offset, k_c, n_iter):
    """``(codes, G'*)`` arrays of ``shape`` with the orbits of ``points``, an iterable of
    ``(i, j, slope, b_c, a_c)``; a point not in it: ``DIVERGED`` and ``G' = 1``."""
    codes = np.full(shape, DIVERGED)
    gp = np.ones(shape)
    buf = np.empty(n_iter + 1)
    for i, j, slope, b_c, a_c in points:
        x_star = linear_response_fixed_point(q_des, slope, offset)
        _orbit(slope, offset, q_des, k_c, b_c, a_c, basin_start(q_des, x_star, k_c), buf)
        codes[i, j] = classify_orbit(buf, x_star, k_c)
        gp[i, j] = contraction_factor_at_fixed_point(x_star, slope, k_c, b_c, a_c)
    return codes, gp


def _check_grid(name: str, values) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if v.ndim != 1 or v.size < 2 or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be a 1-D array of >= 2 finite values")
    return v


def basin_map_gain_slope(a_k_values, slope_values, *, q_des: float = 150.0,
                         offset: float = 0.0, k_c: float = 1e5, b_c: float = -1.0,
                         n_iter: int = 400) -> BasinMap:
    """Basin map of the simple map over ``(A_c K_c, F')`` (``A_c K_c`` dimensionless).

    Zero slopes are skipped (code ``DIVERGED``, ``G' = 1``): the system is not controllable.
    Orbits start at ``basin_start``.
    """
    ak = _check_grid("a_k_values", a_k_values)
    sl = _check_grid("slope_values", slope_values)
    pts = [(i, j, s, b_c, a / k_c) for i, s in enumerate(sl) for j, a in enumerate(ak) if s != 0]
    codes, gp = _basin(pts, (sl.size, ak.size), q_des, offset, k_c, n_iter)
    return BasinMap("A_c K_c [-]", ak, "F' [-]", sl, codes, gp,
                    {"q_des": q_des, "offset": offset, "k_c": k_c, "b_c": b_c,
                     "n_iter": n_iter})


def basin_map_bc_ac(b_c_values, a_c_values, *, slope: float = 1.0 / 1.5, q_des: float = 150.0,
                    offset: float = 0.0, k_c: float = 1e5, n_iter: int = 400) -> BasinMap:
    """Basin map of the simple map over ``(B_c, A_c)`` (``A_c`` in [s**2/m]).

    ``B_c`` is +-1 in the paper; intermediate values show how the sign decides.  Orbits start at
    ``basin_start``.
    """
    bc = _check_grid("b_c_values", b_c_values)
    ac = _check_grid("a_c_values", a_c_values)
    if slope == 0:
        raise ValueError("slope (F') must be nonzero: the system is not controllable")
    pts = [(i, j, slope, b, a) for i, a in enumerate(ac) for j, b in enumerate(bc)]
    codes, gp = _basin(pts, (ac.size, bc.size), q_des, offset, k_c, n_iter)
    return BasinMap("B_c [-]", bc, "A_c [s^2/m]", ac, codes, gp,
                    {"slope": slope, "q_des": q_des, "offset": offset, "k_c": k_c,
                     "n_iter": n_iter})


# --------------------------------------------------------------------------------------------
# Chaotic regime
# --------------------------------------------------------------------------------------------

def bifurcation_diagram(a_k_values, *, slope: float = 1.0 / 1.5, offset: float = 0.0,
                        q_des: float = 150.0, k_c: float = 1e5, b_c: float = -1.0,
                        n_transient: int = 2000, n_keep: int = 200) -> np.ndarray:
    """Late orbit points of the simple map over ``A_c K_c``: shape ``(len(a_k_values), n_keep)``.

    The orbit starts at ``q_des``; after ``n_transient`` iterations ``n_keep`` values of
    ``q_def`` [m/s**2] are kept (``inf`` where the orbit diverged).
    """
    ak = _check_grid("a_k_values", a_k_values)
    out = np.empty((ak.size, n_keep))
    buf = np.empty(n_transient + n_keep)
    for i, a in enumerate(ak):
        _orbit(slope, offset, q_des, k_c, b_c, a / k_c, q_des, buf)
        out[i] = buf[n_transient:]
    return out


@njit(cache=True, error_model="numpy")
def _lyapunov(slope, offset, q_des, k_c, b_c, a_c, x0, n_transient, n):
    x = x0
    for _ in range(n_transient):
        x = deformation(x, slope * x + offset, q_des, k_c, b_c, a_c)
    acc = 0.0
    for _ in range(n):
        g = deformation_slope(x, slope * x + offset, q_des, slope, k_c, b_c, a_c)
        acc += math.log(max(abs(g), 1e-300))
        x = deformation(x, slope * x + offset, q_des, k_c, b_c, a_c)
        if not math.isfinite(x):
            return np.nan
    return acc / n


def lyapunov_exponent(a_c: float, *, slope: float = 1.0 / 1.5, offset: float = 0.0,
                      q_des: float = 150.0, k_c: float = 1e5, b_c: float = -1.0,
                      n_transient: int = 2000, n: int = 20000) -> float:
    """Largest Lyapunov exponent of the simple map, ``mean log|G'(x_k)|`` (eq. 21), per step.

    Negative: the orbit settles (on the fixed point or a stable cycle); positive: chaos; NaN:
    the orbit diverged.
    """
    return float(_lyapunov(float(slope), float(offset), float(q_des), float(k_c), float(b_c),
                           float(a_c), float(q_des), int(n_transient), int(n)))
