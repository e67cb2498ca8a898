"""Convergence of the RFPT deformation (eq. 15-21): along a run, basins, chaos, tuning, loop.

The *simple map* is the paper's eq. 17: ``x[k+1] = G(x[k], F(x[k]), q_des)`` with a static
response ``F`` (here affine, ``F(x) = slope x + offset``, ``slope = F'`` of eq. 16) and ``G`` of
eq. 15 (:func:`rfpt.blocks.deformation`).  Near its fixed point it contracts iff
``|G'| < 1`` (eq. 19-21), ``G' = 1 + B_c A_c (x* + K_c) F'``.

The *filtered loop* is what the controller actually iterates (docs/conventions.md §3.3, §4):
the pair
(previous deformed acceleration, realized acceleration answering it) reaches ``G`` through the
compartments, and the realized acceleration is estimated from sampled positions by eq. 32b::

    x[k] = G(H[x[k-1]], H[M[a]][k], q_des),   a[j] = F(x[j])  held over [t_j, t_{j+1})

``H`` is the compartment chain as the controller runs it and ``M`` the measurement (exact
kinematics of the held acceleration + eq. 32b).  :func:`filtered_loop_poles` linearizes it;
:func:`iterate_filtered` runs it without linearizing.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Literal

import control
import numpy as np
from numba import njit

from ..blocks import (
    backward_acceleration,
    compartment_chain_step,
    contraction_factor_at_fixed_point,
    deformation,
    deformation_slope,
    discretize_compartments,
    false_fixed_point,
    linear_response_fixed_point,
)
from ._filters import compartment_discrete_state_space

Measurement = Literal["backward_difference", "ideal"]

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


# --------------------------------------------------------------------------------------------
# G' along a simulated run
# --------------------------------------------------------------------------------------------

def response_slope_along_run(result, plant, controller, actuator=None,
                             step: float | None = None) -> np.ndarray:
    """``F' = d ddq / d q_def`` at every cycle of a run, from the plant and the model (eq. 16).

    The control input is the controller's approximate model (``Psi~``, eq. 3b) of the deformed
    acceleration, evaluated with the position and velocity the controller used; the plant's
    acceleration answers it at the recorded true state.  Central differences of width ``step``
    (default ``1e-6 K_c``) through :func:`rfpt.plants.inverse_model` and
    :func:`rfpt.plants.plant_derivative`; a saturated actuator (``actuator``) gives ``F' = 0``.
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
    from ..controllers._rfpt_config import MAX_MODEL_PARAMS, P_JOINTS, PJ_MODEL, PJ_MODEL_KIND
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
    u_min = -math.inf if actuator is None else actuator.u_min
    u_max = math.inf if actuator is None else actuator.u_max
    out = np.empty(len(result.t))
    for k, (t, q, dq, x, q_used, dq_used) in enumerate(zip(
            result.t, result.q, result.dq, result.ddq_def, result.q_used, result.dq_used,
            strict=True)):
        acc = []
        for sgn in (1.0, -1.0):
            u = user_inverse(x + sgn * h, dq_used, q_used, user.params) \
                if user_inverse is not None else inverse_model(kind, mp, x + sgn * h, dq_used,
                                                               q_used)
            u = min(max(u, u_min), u_max)
            acc.append(plant.derivative(t, np.array([q, dq]), u)[1])
        out[k] = (acc[0] - acc[1]) / (2 * h)
    return out


def g_prime_along_run(result, controller, response_slope) -> np.ndarray:
    """``G'`` of eq. 21 at every cycle of a run (NaN at the first cycle, which does not deform).

    Evaluated with the pair the deformation actually used (``ddq_def_used``,
    ``ddq_real_used``), the desired acceleration and ``response_slope`` (scalar or per cycle,
    e.g. from :func:`response_slope_along_run`).
    """
    slope = np.broadcast_to(np.asarray(response_slope, dtype=float), result.t.shape)
    g = np.full(result.t.shape, np.nan)
    for k in range(1, len(g)):
        g[k] = deformation_slope(result.ddq_def_used[k], result.ddq_real_used[k],
                                 result.ddq_des[k], slope[k], controller.k_c, controller.b_c,
                                 controller.a_c)
    return g


def share_abs_ge_1(g_prime: np.ndarray) -> float:
    """Share of the (finite) cycles with ``|G'| >= 1``, where eq. 19 does not contract."""
    g = np.asarray(g_prime, dtype=float)
    g = g[np.isfinite(g)]
    if g.size == 0:
        raise ValueError("share_abs_ge_1: no finite G' values")
    return float(np.mean(np.abs(g) >= 1.0))


# --------------------------------------------------------------------------------------------
# The simple map (eq. 17) on an affine response
# --------------------------------------------------------------------------------------------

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
    """Classify an orbit: :data:`CONVERGED`, :data:`FALSE_FIXED_POINT`, :data:`OSCILLATING` or
    :data:`DIVERGED`.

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
        Orbit codes (:data:`ORBIT_CODE_NAMES`) from direct iteration.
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


def _basin(points, q_des, offset, k_c, n_iter):
    """points: iterable of (i, j, slope, b_c, a_c)."""
    codes = {}
    gp = {}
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

    Zero slopes are skipped (code :data:`DIVERGED`, ``G' = 1``): the system is not controllable.
    Orbits start at :func:`basin_start`.
    """
    ak = _check_grid("a_k_values", a_k_values)
    sl = _check_grid("slope_values", slope_values)
    codes = np.full((sl.size, ak.size), DIVERGED)
    gp = np.ones((sl.size, ak.size))
    pts = [(i, j, s, b_c, a / k_c) for i, s in enumerate(sl) for j, a in enumerate(ak) if s != 0]
    c, g = _basin(pts, q_des, offset, k_c, n_iter)
    for key in c:
        codes[key] = c[key]
        gp[key] = g[key]
    return BasinMap("A_c K_c [-]", ak, "F' [-]", sl, codes, gp,
                    {"q_des": q_des, "offset": offset, "k_c": k_c, "b_c": b_c,
                     "n_iter": n_iter})


def basin_map_bc_ac(b_c_values, a_c_values, *, slope: float = 1.0 / 1.5, q_des: float = 150.0,
                    offset: float = 0.0, k_c: float = 1e5, n_iter: int = 400) -> BasinMap:
    """Basin map of the simple map over ``(B_c, A_c)`` (``A_c`` in [s**2/m]).

    ``B_c`` is +-1 in the paper; intermediate values show how the sign decides.  Orbits start at
    :func:`basin_start`.
    """
    bc = _check_grid("b_c_values", b_c_values)
    ac = _check_grid("a_c_values", a_c_values)
    if slope == 0:
        raise ValueError("slope (F') must be nonzero: the system is not controllable")
    pts = [(i, j, slope, b, a) for i, a in enumerate(ac) for j, b in enumerate(bc)]
    c, g = _basin(pts, q_des, offset, k_c, n_iter)
    codes = np.empty((ac.size, bc.size), dtype=int)
    gp = np.empty((ac.size, bc.size))
    for key in c:
        codes[key] = c[key]
        gp[key] = g[key]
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


# --------------------------------------------------------------------------------------------
# The filtered loop: compartments on the deformation's inputs, eq. 32b on the positions
# --------------------------------------------------------------------------------------------

def measurement_response(dt: float, measurement: Measurement = "backward_difference",
                         length: int = 8) -> np.ndarray:
    """Impulse response from the held acceleration sequence ``a[j]`` to the estimate at ``t_k``.

    ``"backward_difference"``: a unit acceleration held over ``[t_0, t_1)`` moves the position
    (exact kinematics), which is sampled and put through eq. 32b
    (:func:`rfpt.blocks.backward_acceleration`); this gives ``[0, 1, 1/2, -1/2, 0, ...]``.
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
        How the realized acceleration is obtained (:func:`measurement_response`).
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
    """Largest pole modulus of :func:`filtered_loop_poles` (vectorized over ``g_prime``)."""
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
        Bounds of the response slope ``F'`` (e.g. :func:`slope_range_from_mass_error`); they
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
        Keyword arguments of :func:`filtered_loop_poles` (``tau_acc``, ``dt``, ``n``,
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
