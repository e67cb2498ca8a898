"""Convergence of the RFPT deformation (eq. 15-21) along a simulated run (``G'`` per cycle)
and the tuning helper that recommends the deformation's parameters.

The simple map (eq. 17) and its basins and chaotic regime are in
``rfpt.analysis._convergence_maps``; the filtered loop the controller really iterates, in
``rfpt.analysis._filtered_loop``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..blocks import deformation_slope
from ..plants._dispatch import PLANT_DC_MOTOR_INDUCTIVE, inverse_model, plant_derivative
from ._filtered_loop import filtered_loop_spectral_radius

# --------------------------------------------------------------------------------------------
# G' along a simulated run
# --------------------------------------------------------------------------------------------

def response_slope_along_run(result, plant, controller, actuator=None,
                             step: float | None = None) -> np.ndarray:
    """``F' = d ddq / d q_def`` at every cycle of a run, from the plant and the model (eq. 16).

    The control input is the controller's approximate model (``Psi~``, eq. 3b) of the deformed
    acceleration, evaluated with the position and velocity the controller used; the plant's
    acceleration answers it at the recorded true state.  Central differences of width ``step``
    (default ``1e-6 K_c``) through ``rfpt.plants.inverse_model`` and
    ``rfpt.plants.plant_derivative``; a saturated actuator (``actuator``) gives ``F' = 0``.
    For the van der Pol plant with its approximate model this is ``m~ / m`` [dimensionless].

    Parameters
    ----------
    result : SimulationResult
    plant : Plant
        The plant that produced the run (its state must be ``[q, dq]``).
    controller : RFPTConfig
    actuator : Actuator, optional
    step : float, optional
        Difference step [acceleration units].
    """
    from ..controllers._rfpt_layout import MAX_MODEL_PARAMS, P_JOINTS, PJ_MODEL, PJ_MODEL_KIND
    from ..plants import inverse_model

    if np.asarray(plant.x0).shape != (2,):
        raise ValueError("response_slope_along_run: the plant state must be [q, dq] (a "
                         f"second-order plant), got {np.asarray(plant.x0).shape[0]} states; "
                         "give the response slope explicitly")
    p = controller.pack()
    kind = int(p[P_JOINTS + PJ_MODEL_KIND])  # the one axis: joint 0's built-in model
    mp = p[P_JOINTS + PJ_MODEL:P_JOINTS + PJ_MODEL + MAX_MODEL_PARAMS]
    user = getattr(controller, "model", None)  # a user's rfpt.Model: its function, in Python
    user_inverse = None if isinstance(user, str) else getattr(user, "impl", None)
    h = 1e-6 * float(controller.k_c) if step is None else float(step)
    u_min = -math.inf if actuator is None else float(actuator.u_min)
    u_max = math.inf if actuator is None else float(actuator.u_max)
    columns = [np.ascontiguousarray(c, dtype=float) for c in (
        result.t, result.q, result.dq, result.ddq_def, result.q_used, result.dq_used)]
    out = np.empty(len(columns[0]))
    if user_inverse is None and plant.impl is None and plant.kind <= PLANT_DC_MOTOR_INDUCTIVE:
        # a built-in plant and model: the whole run in one compiled call, the same arithmetic
        _response_slopes(int(plant.kind), np.ascontiguousarray(plant.params, dtype=float),
                         kind, np.ascontiguousarray(mp), *columns, h, u_min, u_max, out)
        return out
    for k, (t, q, dq, x, q_used, dq_used) in enumerate(zip(*columns, strict=True)):
        acc = []
        for sgn in (1.0, -1.0):
            u = user_inverse(x + sgn * h, dq_used, q_used, user.params) \
                if user_inverse is not None else inverse_model(kind, mp, x + sgn * h, dq_used,
                                                               q_used)
            u = min(max(u, u_min), u_max)
            acc.append(plant.derivative(t, np.array([q, dq]), u)[1])
        out[k] = (acc[0] - acc[1]) / (2 * h)
    return out


@njit(cache=True, error_model="numpy")
def _response_slopes(plant_kind: int, plant_p: np.ndarray, model_kind: int, mp: np.ndarray,
                     t: np.ndarray, q: np.ndarray, dq: np.ndarray, ddq_def: np.ndarray,
                     q_used: np.ndarray, dq_used: np.ndarray, h: float, u_min: float,
                     u_max: float, out: np.ndarray) -> None:
    """``response_slope_along_run`` of a built-in one-axis plant and model into ``out``: per
    cycle the central difference of the plant's acceleration (``plant_derivative``) at the
    true state under the model's input (``inverse_model``) for ``ddq_def +- h``, saturated
    at ``[u_min, u_max]`` as Python's ``min(max(u, u_min), u_max)`` does."""
    x = np.empty(2)
    dx = np.zeros(2)
    for k in range(t.shape[0]):
        x[0] = q[k]
        x[1] = dq[k]
        acc_plus = 0.0
        for i in range(2):
            sgn = 1.0 if i == 0 else -1.0
            u = inverse_model(model_kind, mp, ddq_def[k] + sgn * h, dq_used[k], q_used[k])
            u = u_min if u_min > u else u
            u = u_max if u_max < u else u
            dx[0] = 0.0
            dx[1] = 0.0
            plant_derivative(plant_kind, plant_p, x, u, t[k], dx)
            if i == 0:
                acc_plus = dx[1]
            else:
                out[k] = (acc_plus - dx[1]) / (2 * h)


def g_prime_along_run(result, controller, response_slope) -> np.ndarray:
    """``G'`` of eq. 21 at every cycle of a run (NaN at the first cycle, which does not deform).

    Evaluated with the pair the deformation actually used (``ddq_def_used``,
    ``ddq_real_used``), the desired acceleration and ``response_slope`` (scalar or per cycle,
    e.g. from ``response_slope_along_run``).
    """
    t = result.t
    slope = np.ascontiguousarray(np.broadcast_to(np.asarray(response_slope, dtype=float),
                                                 t.shape))
    g = np.full(t.shape, np.nan)
    _g_primes(*(np.ascontiguousarray(c, dtype=float) for c in (
        result.ddq_def_used, result.ddq_real_used, result.ddq_des)), slope,
        float(controller.k_c), float(controller.b_c), float(controller.a_c), g)
    return g


@njit(cache=True, error_model="numpy")
def _g_primes(ddq_def_used: np.ndarray, ddq_real_used: np.ndarray, ddq_des: np.ndarray,
              slope: np.ndarray, k_c: float, b_c: float, a_c: float, g: np.ndarray) -> None:
    """``g_prime_along_run`` into ``g`` from cycle 1 on: ``deformation_slope`` (eq. 21) of
    every cycle, in one compiled call."""
    for k in range(1, g.shape[0]):
        g[k] = deformation_slope(ddq_def_used[k], ddq_real_used[k], ddq_des[k], slope[k], k_c,
                                 b_c, a_c)


def share_abs_ge_1(g_prime: np.ndarray) -> float:
    """Share of the (finite) cycles with ``|G'| >= 1``, where eq. 19 does not contract."""
    g = np.asarray(g_prime, dtype=float)
    g = g[np.isfinite(g)]
    if g.size == 0:
        raise ValueError("share_abs_ge_1: no finite G' values")
    return float(np.mean(np.abs(g) >= 1.0))


# --------------------------------------------------------------------------------------------
# Tuning helper
# --------------------------------------------------------------------------------------------

def slope_range_from_mass_error(relative_error: float) -> tuple[float, float]:
    """``F' = m~ / m`` range when the true mass is within ``m~ (1 +- relative_error)``."""
    e = float(relative_error)
    if not (0 <= e < 1):
        raise ValueError(f"mass relative_error must be in [0, 1), got {relative_error!r}")
    return 1.0 / (1.0 + e), 1.0 / (1.0 - e)


@dataclass(frozen=True)
class DeformationRecommendation:
    """Sign of ``B_c`` and a safe range of ``A_c`` from a bounded model error.

    Attributes
    ----------
    b_c : float
        ``-sign(F')``.
    a_c_range : tuple of float
        ``A_c`` [1/acceleration units] with ``|G'| <= contraction`` for every ``F'`` and fixed
        point in range (NaN, NaN if none; then see ``a_c_range_abs_lt_1``).
    a_c_range_abs_lt_1 : tuple of float
        ``A_c`` with ``|G'| < 1`` over the ranges (the simple map's condition).
    a_c_suggested : float
        The ``A_c`` that minimizes the worst ``|G'|``.
    worst_abs_g_prime_at_suggested : float
    a_c_range_filtered : tuple of float or None
        The range where the *filtered loop* contracts with spectral radius ``<= contraction``
        for every ``F'`` and fixed point in range (``None`` without ``loop``).
    g_prime_range_at_a_c : tuple of float or None
        ``G'`` range at the given ``a_c`` (``None`` if none given).
    warnings : list of str
    """

    b_c: float
    a_c_range: tuple[float, float]
    a_c_range_abs_lt_1: tuple[float, float]
    a_c_suggested: float
    worst_abs_g_prime_at_suggested: float
    a_c_range_filtered: tuple[float, float] | None
    g_prime_range_at_a_c: tuple[float, float] | None
    warnings: list[str]

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def _filtered_kappa_interval(contraction: float, loop: dict) -> tuple[float, float]:
    kappa = np.linspace(1e-3, 2.5, 501)
    rho = filtered_loop_spectral_radius(1.0 - kappa, **loop)
    ok = rho <= contraction
    if not ok.any():
        return math.nan, math.nan
    i = int(np.argmin(rho))
    lo = i
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    hi = i
    while hi < kappa.size - 1 and ok[hi + 1]:
        hi += 1
    return float(kappa[lo]), float(kappa[hi])


def recommend_deformation(slope_range: tuple[float, float], k_c: float,
                          fixed_point_range: tuple[float, float] = (0.0, 0.0), *,
                          contraction: float = 0.9, a_c: float | None = None,
                          loop: dict | None = None) -> DeformationRecommendation:
    """Recommend ``B_c`` and a safe ``A_c`` for eq. 15 from a bound on the model error.

    Near the fixed point ``G' = 1 + B_c A_c (x* + K_c) F'`` (eq. 21); with ``B_c = -sign(F')``
    it is ``1 - kappa``, ``kappa = A_c (x* + K_c) |F'|``, and ``|G'| <= contraction`` needs
    ``1 - contraction <= kappa <= 1 + contraction`` for every ``F'`` and ``x*`` in range.

    Parameters
    ----------
    slope_range : (float, float)
        Bounds of the response slope ``F'`` (e.g. ``slope_range_from_mass_error``); they
        must have one sign.
    k_c : float
        ``K_c`` [acceleration units] > 0.
    fixed_point_range : (float, float)
        Bounds of the deformed acceleration at the fixed point [acceleration units].
    contraction : float
        Required contraction factor, in (0, 1).
    a_c : float, optional
        An ``A_c`` to check: warns when ``|G'| >= 1`` is possible with it.
    loop : dict, optional
        Keyword arguments of ``filtered_loop_poles`` (``tau_acc``, ``dt``, ``n``,
        ``method``, ``measurement``, ``filtered``) to give the range where the filtered loop
        contracts too (docs/conventions.md §4).
    """
    s_lo, s_hi = sorted(float(v) for v in slope_range)
    if not (math.isfinite(s_lo) and math.isfinite(s_hi)) or s_lo * s_hi <= 0:
        raise ValueError(f"slope_range must not contain 0 (sign of F' unknown: no sign of B_c "
                         f"makes eq. 15 contract), got {slope_range!r}")
    if not (isinstance(k_c, int | float) and math.isfinite(k_c) and k_c > 0):
        raise ValueError(f"k_c must be a finite number > 0, got {k_c!r}")
    if not (0 < contraction < 1):
        raise ValueError(f"contraction must be in (0, 1), got {contraction!r}")
    f_lo, f_hi = sorted(float(v) for v in fixed_point_range)
    msgs: list[str] = []
    b_c = -1.0 if s_lo > 0 else 1.0
    m_lo, m_hi = abs(s_lo), abs(s_hi)
    if m_lo > m_hi:
        m_lo, m_hi = m_hi, m_lo
    y_lo, y_hi = k_c + f_lo, k_c + f_hi
    if y_lo <= 0:
        msgs.append(f"fixed points down to {f_lo:g} reach the false fixed point -K_c = "
                    f"{-k_c:g}: raise K_c")
        y_lo = max(y_lo, 1e-12 * k_c)
    lo = (1 - contraction) / (y_lo * m_lo)
    hi = (1 + contraction) / (y_hi * m_hi)
    rng = (lo, hi) if lo <= hi else (math.nan, math.nan)
    if lo > hi:
        msgs.append(f"no A_c gives |G'| <= {contraction:g} for F' in [{s_lo:g}, {s_hi:g}]: the "
                    "slope spread is too large; only |G'| < 1 can be had")
    rng1 = (0.0, 2.0 / (y_hi * m_hi))
    a_best = 2.0 / (y_lo * m_lo + y_hi * m_hi)
    worst = max(abs(1 - a_best * y_lo * m_lo), abs(1 - a_best * y_hi * m_hi))
    rng_f = None
    if loop is not None:
        k_lo, k_hi = _filtered_kappa_interval(contraction, loop)
        f_rng = (k_lo / (y_lo * m_lo), k_hi / (y_hi * m_hi))
        rng_f = f_rng if f_rng[0] <= f_rng[1] else (math.nan, math.nan)
        if not (rng_f[0] <= a_best <= rng_f[1]):
            msgs.append(f"the suggested A_c = {a_best:.3g} does not make the filtered loop "
                        f"contract by {contraction:g} for every F' in range (filtered range "
                        f"{rng_f[0]:.3g}..{rng_f[1]:.3g})")
    g_at = None
    if a_c is not None:
        gs = [1 + b_c * a_c * y * s for y in (y_lo, y_hi) for s in (s_lo, s_hi)]
        g_at = (min(gs), max(gs))
        if max(abs(g) for g in gs) >= 1:
            msgs.append(f"with A_c = {a_c:g}, |G'| >= 1 is possible (G' in "
                        f"[{g_at[0]:.3g}, {g_at[1]:.3g}]): the iteration may not converge")
    for m in msgs:
        warnings.warn(m, stacklevel=2)
    return DeformationRecommendation(b_c, rng, rng1, a_best, worst, rng_f, g_at, msgs)
