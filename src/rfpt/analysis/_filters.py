"""Frequency response, delay and noise gain of the compartment filters (paper §3, Figs. 2-3).

Everything here is built from ``rfpt.blocks.compartment_chain_matrices`` and
``rfpt.blocks.discretize_compartments`` (eq. 22, 29, 30) and from the difference formulas
``rfpt.blocks.backward_velocity`` / ``rfpt.blocks.backward_acceleration`` (eq. 32);
no equation is typed again.  The systems are ``control`` (python-control) objects.

Two discrete-time conventions exist for the same coefficients ``(Phi, Gamma)``:

``"zoh"``
    the textbook zero-order-hold equivalent, ``x[k+1] = Phi x[k] + Gamma u[k]``,
    ``y[k] = C x[k]``: input ``u[k]`` is held over ``[t_k, t_{k+1})``; at the sample instants
    it reproduces the continuous response exactly.
``"controller"``
    what the controller does (docs/conventions.md §3.3): the newest input ``u[k]`` is taken as held
    over ``[t_{k-1}, t_k]`` and the output read at ``t_k``, ``y[k] = C (Phi x[k-1] + Gamma u[k])``.
    It is the ``"zoh"`` system times ``z`` (one sample earlier): its low-frequency delay is
    one ``dt`` less, about ``n tau - dt/2`` against about ``n tau + dt/2`` for ``"zoh"``
    (2.5026 ms and 1.5026 ms for the paper's ``tau = dt = 1 ms``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import control
import numpy as np
from scipy.linalg import solve_discrete_lyapunov
from scipy.optimize import brentq
from scipy.signal import butter

from .. import _validate as check
from ..blocks import (
    backward_acceleration,
    backward_velocity,
    compartment_chain_matrices,
    discretize_compartments,
    filter_signal,
)

Convention = Literal["zoh", "controller"]
NoiseSource = Literal["white", "velocity", "acceleration"]
Discretization = Literal["exact", "euler"]

PAPER_TAU = 1.0e-3
"""The paper's compartment time constant for the van der Pol case, tau = 1 ms (§3, §4.1)."""
PAPER_OMEGA = 12.0
"""The paper's upper frequency of fast mechanical motion, Omega = 12 1/s (§3, Fig. 2)."""
PAPER_DT = 1.0e-3
"""The paper's control period, 1 ms (§4)."""


def _quiet(convert, sys):
    """A python-control conversion without scipy's warning about exact leading zeros."""
    import warnings

    from scipy.signal import BadCoefficients

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BadCoefficients)
        return convert(sys)


def _to_tf(sys: control.StateSpace) -> control.TransferFunction:
    return _quiet(control.ss2tf, sys)


def compartment_state_space(tau: float, n: int = 2, *, normalized: bool = True
                            ) -> control.StateSpace:
    """Continuous-time state space of a chain of ``n`` compartments (eq. 22).

    Parameters
    ----------
    tau : float
        Compartment time constant [s].
    n : int, default 2
        Number of compartments (2: the paper's double compartment).
    normalized : bool, default True
        Output ``S_n / tau`` (eq. 29, unit DC gain); ``False``: output ``S_n`` itself, whose
        transfer function is the paper's ``T(s)`` of eq. 24 with ``T(0) = tau``.
    """
    a, b, c = compartment_chain_matrices(tau, n)
    if not normalized:
        c = c * tau
    return control.ss(a, b, c, np.zeros((1, 1)))


def compartment_transfer_function(tau: float, n: int = 2, *, normalized: bool = True
                                  ) -> control.TransferFunction:
    """Transfer function of a chain of ``n`` compartments, from eq. 22 (eq. 24 for n = 2).

    ``1 / (tau s + 1)**n`` when ``normalized`` (eq. 29), ``tau**(1-n)...``: for ``n = 2``
    unnormalized it is ``(1/tau) / (s**2 + 2 s / tau + 1 / tau**2)`` (eq. 24); ``tau`` in s.
    """
    return _to_tf(compartment_state_space(tau, n, normalized=normalized))


def compartment_discrete_state_space(tau: float, dt: float, n: int = 2,
                                     method: Discretization = "exact",
                                     convention: Convention = "zoh") -> control.StateSpace:
    """Discrete-time state space of the chain for a control period ``dt`` [s].

    Parameters
    ----------
    tau, dt : float
        Time constant and control period [s].
    n : int
        Number of compartments.
    method : {"exact", "euler"}
        Coefficients of ``rfpt.blocks.discretize_compartments``.
    convention : {"zoh", "controller"}
        Sample alignment (module docstring).
    """
    check.choice("convention", convention, ("zoh", "controller"))
    coeffs = discretize_compartments(tau, dt, n, method)
    _, _, c = compartment_chain_matrices(tau, n)
    phi = coeffs.phi
    gamma = coeffs.gamma.reshape(-1, 1)
    if convention == "zoh":
        return control.ss(phi, gamma, c, np.zeros((1, 1)), dt)
    return control.ss(phi, gamma, c @ phi, c @ gamma, dt)


def compartment_discrete_transfer_function(tau: float, dt: float, n: int = 2,
                                           method: Discretization = "exact",
                                           convention: Convention = "zoh"
                                           ) -> control.TransferFunction:
    """Discrete transfer function of the chain; see ``compartment_discrete_state_space``."""
    return _to_tf(compartment_discrete_state_space(tau, dt, n, method, convention))


def difference_filter(dt: float, which: Literal["velocity", "acceleration"]
                      ) -> control.TransferFunction:
    """The backward difference of eq. 32a (``"velocity"``) or 32b (``"acceleration"``) as a FIR.

    The taps are read off the block functions by feeding them unit impulses, so the formula
    lives only in ``rfpt.blocks._differences``.  ``dt`` [s].
    """
    dt = check.number("dt", dt, gt=0.0)
    check.choice("which", which, ("velocity", "acceleration"))
    n_taps = 3 if which == "velocity" else 4
    taps = np.empty(n_taps)
    for i in range(n_taps):
        e = [0.0] * n_taps
        e[i] = 1.0
        taps[i] = backward_velocity(*e, dt) if which == "velocity" else \
            backward_acceleration(*e, dt)
    den = np.zeros(n_taps)
    den[0] = 1.0
    return control.tf(taps, den, dt)


def _poly_eval_log_derivative(num: np.ndarray, den: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.polyval(np.polyder(num), x) / np.polyval(num, x) - \
        np.polyval(np.polyder(den), x) / np.polyval(den, x)


def _num_den(sys: control.LTI) -> tuple[np.ndarray, np.ndarray]:
    tf = control.tf(sys) if not isinstance(sys, control.TransferFunction) else sys
    num = np.trim_zeros(np.atleast_1d(np.squeeze(tf.num[0][0])), "f")
    den = np.trim_zeros(np.atleast_1d(np.squeeze(tf.den[0][0])), "f")
    return num, den


def _evaluate(sys: control.LTI, omega: np.ndarray) -> np.ndarray:
    num, den = _num_den(sys)
    x = np.exp(1j * omega * sys.dt) if sys.isdtime(strict=True) else 1j * omega
    return np.polyval(num, x) / np.polyval(den, x)


def group_delay(sys: control.LTI, omega: np.ndarray) -> np.ndarray:
    """Group delay ``-dPhi/domega`` [s] of a SISO system at angular frequencies ``omega`` [1/s].

    Exact (from the polynomial log-derivative): ``-Re(H'(s)/H(s))`` at ``s = i omega`` in
    continuous time, ``-Re(dt z H'(z)/H(z))`` at ``z = exp(i omega dt)`` in discrete time.
    """
    omega = np.asarray(omega, dtype=float)
    num, den = _num_den(sys)
    if sys.isdtime(strict=True):
        z = np.exp(1j * omega * sys.dt)
        return -np.real(sys.dt * z * _poly_eval_log_derivative(num, den, z))
    return -np.real(_poly_eval_log_derivative(num, den, 1j * omega))


def unwrapped_phase(sys: control.LTI, omega: np.ndarray) -> np.ndarray:
    """Phase ``Phi(omega)`` [rad] of a SISO system with a positive DC gain, continuous in omega.

    The phase is the integral of minus the group delay from 0 (where it is 0), so there is no
    2 pi ambiguity at any frequency.
    """
    omega = np.asarray(omega, dtype=float)
    if np.any(omega < 0):
        raise check.ConfigError("omega", "frequencies >= 0 [1/s]", omega)
    top = float(omega.max()) if omega.size else 0.0
    grid = np.union1d(np.linspace(0.0, top, 4097), omega)
    tg = group_delay(sys, grid)
    phase = -np.concatenate([[0.0], np.cumsum(0.5 * (tg[1:] + tg[:-1]) * np.diff(grid))])
    # anchor on the principal value to remove the trapezoid error
    principal = np.angle(_evaluate(sys, grid))
    phase = principal + 2 * np.pi * np.round((phase - principal) / (2 * np.pi))
    return np.interp(omega, grid, phase)


def phase_delay(sys: control.LTI, omega: np.ndarray) -> np.ndarray:
    """Phase delay ``-Phi(omega) / omega`` [s], the delay of eq. 28, at ``omega`` > 0 [1/s]."""
    omega = np.asarray(omega, dtype=float)
    if np.any(omega <= 0):
        raise check.ConfigError("omega", "frequencies > 0 [1/s] for the phase delay -Phi/omega",
                                omega)
    return -unwrapped_phase(sys, omega) / omega


@dataclass(frozen=True)
class FrequencyResponse:
    """Magnitude, phase and delays of a SISO system over angular frequency.

    Attributes
    ----------
    omega : ndarray
        Angular frequency [1/s].
    magnitude : ndarray
        ``|H(i omega)|`` [output units per input unit].
    phase : ndarray
        Unwrapped phase [rad].
    phase_delay : ndarray
        ``-phase / omega`` [s] (eq. 28).
    group_delay : ndarray
        ``-d phase / d omega`` [s].
    """

    omega: np.ndarray
    magnitude: np.ndarray
    phase: np.ndarray
    phase_delay: np.ndarray
    group_delay: np.ndarray


def frequency_response(sys: control.LTI, omega: np.ndarray) -> FrequencyResponse:
    """Magnitude, phase, phase delay and group delay of ``sys`` at ``omega`` > 0 [1/s]."""
    omega = np.asarray(omega, dtype=float)
    phase = unwrapped_phase(sys, omega)
    with np.errstate(divide="ignore", invalid="ignore"):
        pd = np.where(omega > 0, -phase / np.where(omega > 0, omega, 1.0), np.nan)
    return FrequencyResponse(omega, np.abs(_evaluate(sys, omega)), phase, pd,
                             group_delay(sys, omega))


def low_frequency_delay(sys: control.LTI) -> float:
    """Limit of the phase (= group) delay as omega -> 0 [s]: ``-d Phi / d omega`` at 0."""
    return float(group_delay(sys, np.array([0.0]))[0])


def white_noise_gain(sys: control.LTI) -> float:
    """Output standard deviation of a stable discrete system per unit white input noise.

    It is the H2 norm ``sqrt(sum_k h[k]**2)``, computed from a state-space realization by the
    discrete Lyapunov equation ``P = A P A^T + B B^T``, ``var = C P C^T + D D^T``.
    """
    if not sys.isdtime(strict=True):
        raise ValueError("white_noise_gain needs a discrete-time system (give dt)")
    ss = _quiet(control.ss, sys)
    a, b, c, d = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    if a.size == 0:
        return float(np.sqrt(np.sum(d * d)))
    if np.max(np.abs(np.linalg.eigvals(a))) >= 1.0:
        raise ValueError("white_noise_gain: the system is not stable")
    p = solve_discrete_lyapunov(a, b @ b.T)
    return float(np.sqrt((c @ p @ c.T + d @ d.T)[0, 0]))


def _source_system(dt: float, source: NoiseSource) -> control.TransferFunction | None:
    check.choice("source", source, ("white", "velocity", "acceleration"))
    return None if source == "white" else difference_filter(dt, source)


def noise_gain(tau: float, dt: float, n: int = 2, method: Discretization = "exact",
               source: NoiseSource = "white") -> float:
    """Output standard deviation of the compartment chain per unit input noise, analytically.

    Parameters
    ----------
    tau, dt, n, method
        The chain and its discretization, as for ``compartment_discrete_state_space``.
    source : {"white", "velocity", "acceleration"}
        ``"white"``: unit-variance white noise at the filter's input (result dimensionless).
        ``"velocity"`` / ``"acceleration"``: unit white *position* noise passed through eq. 32a /
        32b first; the result is [1/s] resp. [1/s**2] per unit position noise.
    """
    sys = compartment_discrete_transfer_function(tau, dt, n, method)
    pre = _source_system(dt, source)
    return white_noise_gain(sys if pre is None else control.series(pre, sys))


def simulated_noise_gain(tau: float, dt: float, n: int = 2, method: Discretization = "exact",
                         source: NoiseSource = "white", n_samples: int = 200_000,
                         seed: int = 0) -> float:
    """The noise gain of ``noise_gain`` measured on a seeded simulation.

    Unit Gaussian noise (``numpy.random.default_rng(seed)``) goes through eq. 32 (for
    ``source`` other than ``"white"``, using the block functions) and through
    ``rfpt.blocks.filter_signal``; the sample standard deviation of the output after a
    start-up of ``50 n tau / dt`` samples is returned.
    """
    check.integer("n_samples", n_samples, ge=1000)
    rng = np.random.default_rng(seed)
    w = rng.standard_normal(n_samples)
    pre = _source_system(dt, source)
    if pre is None:
        u = w
    else:
        taps = np.squeeze(pre.num[0][0])
        u = np.convolve(w, taps)[:n_samples]
    y = filter_signal(u, tau, dt, n, method)
    skip = min(n_samples // 2, 10 + int(50 * n * tau / dt))
    return float(np.std(y[skip:]))


def unfiltered_noise_gain(dt: float, source: NoiseSource) -> float:
    """Noise gain of the source alone (no compartments): 1, or eq. 32a/32b's amplification."""
    pre = _source_system(dt, source)
    return 1.0 if pre is None else white_noise_gain(pre)


@dataclass(frozen=True)
class FormerTreatment:
    """The "formerly used" treatment of §3: a separate low-pass filter, then an exact delay.

    Attributes
    ----------
    lowpass : control.TransferFunction
        Discrete Butterworth low-pass whose noise gain equals the compartments'.
    cutoff_hz : float
        Its cutoff frequency [Hz].
    lowpass_delay_s : float
        Its own low-frequency delay [s].
    exact_delay_s : float
        The exact delay that follows it [s] (by default the compartments' ``n tau``).
    total_delay_s : float
        Accumulated low-frequency delay [s]: ``lowpass_delay_s + exact_delay_s``.
    compartment_delay_s : float
        Low-frequency delay of the compartments at the same noise gain [s], as the controller
        runs them (``"controller"`` convention, which like the low-pass has a direct term).
    noise_gain : float
        The common noise gain.
    system : control.TransferFunction
        Low-pass in series with the exact delay (``z**-d``).
    """

    lowpass: control.TransferFunction
    cutoff_hz: float
    lowpass_delay_s: float
    exact_delay_s: float
    total_delay_s: float
    compartment_delay_s: float
    noise_gain: float
    system: control.TransferFunction


def former_treatment(tau: float, dt: float, n: int = 2, source: NoiseSource = "acceleration",
                     order: int = 1, exact_delay_s: float | None = None) -> FormerTreatment:
    """Separate low-pass filter + exact delay at the compartments' noise gain (§3, eq. 29).

    The Butterworth low-pass of the given ``order`` (``scipy.signal.butter``) gets the cutoff at
    which its noise gain for ``source`` equals that of the ``n``-compartment chain; it is then
    followed by an exact delay of ``exact_delay_s`` [s] (a whole number of samples; default
    ``n tau``, the delay the compartments model), so its delays accumulate.
    """
    tau = check.number("tau", tau, gt=0.0)
    dt = check.number("dt", dt, gt=0.0)
    check.integer("order", order, ge=1)
    exact = n * tau if exact_delay_s is None else check.number("exact_delay_s", exact_delay_s,
                                                                ge=0.0, unit="s")
    target = noise_gain(tau, dt, n, "exact", source)
    pre = _source_system(dt, source)
    nyquist = 0.5 / dt

    def lowpass(fc: float) -> control.TransferFunction:
        b, a = butter(order, fc, fs=1.0 / dt)
        return control.tf(b, a, dt)

    def mismatch(fc: float) -> float:
        lp = lowpass(fc)
        return white_noise_gain(lp if pre is None else control.series(pre, lp)) - target

    lo, hi = 1e-6 * nyquist, (1 - 1e-6) * nyquist
    if mismatch(lo) * mismatch(hi) > 0:
        raise ValueError("no Butterworth cutoff below the Nyquist frequency matches the "
                         f"compartments' noise gain {target:g}")
    fc = brentq(mismatch, lo, hi, xtol=1e-9 * nyquist)
    lp = lowpass(fc)
    d = int(round(exact / dt))
    delay = control.tf([1.0], np.r_[1.0, np.zeros(d)], dt) if d > 0 else control.tf([1.0], [1.0],
                                                                                   dt)
    lp_delay = low_frequency_delay(lp)
    comp = compartment_discrete_transfer_function(tau, dt, n, "exact", "controller")
    return FormerTreatment(lp, float(fc), lp_delay, d * dt, lp_delay + d * dt,
                           low_frequency_delay(comp), target, control.series(lp, delay))


def filter_summary(tau: float = PAPER_TAU, n: int = 2, dt: float = PAPER_DT,
                   omegas: np.ndarray | None = None) -> dict:
    """Numbers that characterize the chain, for ``DIR/filter.json`` (all delays in s).

    Keys: ``tau``, ``dt``, ``n_compartments``, ``dc_gain`` (normalized, eq. 29),
    ``t0_unnormalized`` (eq. 24's ``T(0) = tau``), ``low_frequency_delay_s`` (continuous,
    ``n tau``), ``discrete_low_frequency_delay_s`` per convention, ``noise_gain`` (white input,
    exact ZOH), ``noise_gain_by_source``, ``unfiltered_noise_gain_by_source``,
    ``noise_gain_euler``, ``delay_at_omega`` ([[omega 1/s, phase delay s], ...], continuous),
    ``group_delay_at_omega``, ``former_treatment``.
    """
    tau = check.number("tau", tau, gt=0.0)
    dt = check.number("dt", dt, gt=0.0)
    if omegas is None:
        omegas = np.array([1.0, PAPER_OMEGA, 100.0, 1.0 / tau, 0.5 * np.pi / dt])
    cont = compartment_transfer_function(tau, n)
    resp = frequency_response(cont, omegas)
    sources = ("white", "velocity", "acceleration")
    former = former_treatment(tau, dt, n, "acceleration")
    return {
        "tau": tau,
        "dt": dt,
        "n_compartments": int(n),
        "dc_gain": float(np.real(cont.dcgain())),
        "t0_unnormalized": float(np.real(compartment_transfer_function(
            tau, n, normalized=False).dcgain())),
        "low_frequency_delay_s": low_frequency_delay(cont),
        "exact_delay_s": n * tau,
        "discrete_low_frequency_delay_s": {
            conv: low_frequency_delay(compartment_discrete_transfer_function(tau, dt, n, "exact",
                                                                             conv))
            for conv in ("zoh", "controller")},
        "noise_gain": noise_gain(tau, dt, n, "exact", "white"),
        "noise_gain_by_source": {s: noise_gain(tau, dt, n, "exact", s) for s in sources},
        "unfiltered_noise_gain_by_source": {s: unfiltered_noise_gain(dt, s) for s in sources},
        "noise_gain_euler": noise_gain(tau, dt, n, "euler", "white"),
        "delay_at_omega": [[float(w), float(d)] for w, d in zip(omegas, resp.phase_delay,
                                                                 strict=True)],
        "group_delay_at_omega": [[float(w), float(d)] for w, d in zip(omegas, resp.group_delay,
                                                                       strict=True)],
        "former_treatment": {
            "source": "acceleration",
            "lowpass": "Butterworth order 1",
            "cutoff_hz": former.cutoff_hz,
            "noise_gain": former.noise_gain,
            "lowpass_delay_s": former.lowpass_delay_s,
            "exact_delay_s": former.exact_delay_s,
            "total_delay_s": former.total_delay_s,
            "compartment_delay_s": former.compartment_delay_s,
        },
    }
