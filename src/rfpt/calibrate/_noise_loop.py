"""The noise-propagation equation of the setup rule (docs/robots.md §5, "The
noise-propagation equation"): one joint's closed loop linearized -- the plant a double
integrator answering the deformed acceleration (``J = H^-1 H~ = 1``), eq. 32 on the noisy
samples, the variant's filters, eq. 14 and the linear part of eq. 15 -- as a discrete
state-space system (``loop_matrices``).  Its steady-state covariance ``P = A P A^T + B B^T
sigma^2`` (a discrete Lyapunov equation) gives each joint's deformed-acceleration variance
``s_x,k^2`` (``noise_gains``), and the torque ``tau = H~(q) x`` maps them through the model's
mass matrix: ``sigma_tau,j^2 = sum_k mean_q(H~_jk(q)^2) s_x,k^2`` (``noise_torque``).  The
same loop's response to the reference gives the predicted tracking error
(``reference_error``)."""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

INPUTS = ("noise", "q_nominal", "dq_nominal", "ddq_nominal", "disturbance")
"""Inputs of the linearized joint loop: position noise [rad], reference, an acceleration
disturbance [rad/s^2] (the model error's bias)."""
OUTPUTS = ("x", "error", "q")
"""Outputs: the deformed acceleration (the torque's source), e = q_N - q (true), q."""


@dataclass(frozen=True)
class JointLoop:
    """One joint's controller for the linearized loop (docs/robots.md §5, "The
    noise-propagation equation")."""

    variant: str
    lambda_: float
    tau: float
    tau_acc: float
    dt: float = 1e-3
    order: int = 3
    gain: float = 0.9
    """``-B_c A_c K_c`` (> 0 for a contracting iteration)."""
    adaptive: bool = True
    delay_samples: int = 1
    filter_position: bool = True
    filter_velocity: bool = True


class _Filter:
    """A linear filter of the variant as (state size, update): ``y, s' = f(s, u)``."""

    def __init__(self, variant: str, tau: float, dt: float, delay: int) -> None:
        from ..blocks import discretize_compartments  # (numba: not at import, for the CLI)

        self.variant = variant
        self.delay = delay
        if variant == "lowpass_delay":
            c = discretize_compartments(tau, dt, 1)
            self.phi, self.gamma, self.inv_tau = c.phi, c.gamma, 1.0 / tau
            self.size = 1 + delay
        elif variant == "exact_delay":
            self.size = 0
        else:
            c = discretize_compartments(tau, dt, 2)
            self.phi, self.gamma, self.inv_tau = c.phi, c.gamma, 1.0 / tau
            self.size = 2

    def __call__(self, s: np.ndarray, u: float) -> tuple[float, np.ndarray]:
        if self.size == 0:
            return u, s
        if self.variant == "lowpass_delay":  # eq. 22a alone, then an exact delay line
            s1 = self.phi[0, 0] * s[0] + self.gamma[0] * u
            y = s1 * self.inv_tau
            if self.delay == 0:
                return y, np.array([s1])
            line = s[1:]
            return line[-1], np.concatenate([[s1, y], line[:-1]])
        s_new = self.phi @ s + self.gamma * u  # eq. 22, exact ZOH (eq. 30)
        return s_new[1] * self.inv_tau, s_new


@functools.lru_cache(maxsize=4096)
def _loop_at(loop: JointLoop, response: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    from ..blocks import prescription_gains

    dt = loop.dt
    filt = loop.variant != "exact_delay"
    fqv = _Filter(loop.variant, loop.tau, dt, loop.delay_samples)
    facc = _Filter(loop.variant, loop.tau_acc, dt, loop.delay_samples)
    aligned = loop.variant == "double_compartment_aligned"
    fq = fqv if filt and loop.filter_position else _Filter("exact_delay", 1.0, dt, 0)
    fdq = fqv if filt and loop.filter_velocity else _Filter("exact_delay", 1.0, dt, 0)
    fqn = fq if aligned else _Filter("exact_delay", 1.0, dt, 0)
    fdqn = fdq if aligned else _Filter("exact_delay", 1.0, dt, 0)
    pair = facc if loop.adaptive else _Filter("exact_delay", 1.0, dt, 0)
    n_int = max(loop.order - 2, 0)
    gains = prescription_gains(loop.lambda_, loop.order)
    sizes = [("q", 1), ("v", 1), ("hist", 3), ("fq", fq.size), ("fdq", fdq.size),
             ("fqn", fqn.size), ("fdqn", fdqn.size), ("int", n_int), ("xprev", 1),
             ("fa", pair.size), ("fr", pair.size)]
    off, pos = {}, 0
    for name, k in sizes:
        off[name] = slice(pos, pos + k)
        pos += k
    nz = pos

    def step(z: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        noise, qn, dqn, ddqn, w = u
        z2 = z.copy()
        q, v = z[off["q"]][0], z[off["v"]][0]
        h1, h2, h3 = z[off["hist"]]
        y = q + noise  # the sample
        dq_raw = (3.0 * y - 4.0 * h1 + h2) / (2.0 * dt)  # eq. 32a
        ddq_raw = (2.0 * y - 5.0 * h1 + 4.0 * h2 - h3) / (dt * dt)  # eq. 32b
        q_used, z2[off["fq"]] = fq(z[off["fq"]], y)
        dq_used, z2[off["fdq"]] = fdq(z[off["fdq"]], dq_raw)
        q_ref, z2[off["fqn"]] = fqn(z[off["fqn"]], qn)
        dq_ref, z2[off["fdqn"]] = fdqn(z[off["fdqn"]], dqn)
        e, de = q_ref - q_used, dq_ref - dq_used
        integrals = z[off["int"]].copy()
        prev = e
        for i in range(n_int):  # rectangle rule, newest sample included
            integrals[i] += prev * dt
            prev = integrals[i]
        z2[off["int"]] = integrals
        d = ddqn + gains[0] * de + (gains[1] * e if loop.order >= 2 else 0.0)
        for ell in range(2, loop.order):
            d += gains[ell] * integrals[ell - 2]  # eq. 14 (eq. 7)
        if loop.adaptive:  # eq. 15 to first order: x = a + B_c A_c K_c (r - d)
            a, z2[off["fa"]] = pair(z[off["fa"]], z[off["xprev"]][0])
            r, z2[off["fr"]] = pair(z[off["fr"]], ddq_raw)
            x = a - loop.gain * (r - d)
        else:
            x = d
        acc = response * x + w  # the plant: a double integrator, torque held (ZOH)
        z2[off["q"]] = q + dt * v + 0.5 * dt * dt * acc
        z2[off["v"]] = v + dt * acc
        z2[off["hist"]] = (y, h1, h2)
        z2[off["xprev"]] = x
        return z2, np.array([x, qn - q, q])

    zero_z, zero_u = np.zeros(nz), np.zeros(len(INPUTS))
    a_mat = np.empty((nz, nz))
    c_mat = np.empty((len(OUTPUTS), nz))
    for i in range(nz):
        zi = np.zeros(nz)
        zi[i] = 1.0
        a_mat[:, i], c_mat[:, i] = step(zi, zero_u)
    b_mat = np.empty((nz, len(INPUTS)))
    d_mat = np.empty((len(OUTPUTS), len(INPUTS)))
    for i in range(len(INPUTS)):
        ui = np.zeros(len(INPUTS))
        ui[i] = 1.0
        b_mat[:, i], d_mat[:, i] = step(zero_z, ui)
    return a_mat, b_mat, c_mat, d_mat


def loop_matrices(loop: JointLoop, response: float = 1.0
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C, D)`` of one joint's linearized closed loop, ``z' = A z + B u``,
    ``y = C z + D u`` (inputs ``INPUTS``, outputs ``OUTPUTS``); ``response`` is J, the
    plant's acceleration per unit deformed acceleration (1: the model right).  The loop is
    affine in J (only the plant's rows hold it): built at J = 0 and 1, combined."""
    m0 = _loop_at(loop, 0.0)
    m1 = _loop_at(loop, 1.0)
    return tuple(a + response * (b - a) for a, b in zip(m0, m1, strict=True))


def spectral_radius(loop: JointLoop, response: float = 1.0) -> float:
    """The linearized loop's spectral radius (< 1: stable)."""
    return float(np.max(np.abs(np.linalg.eigvals(loop_matrices(loop, response)[0]))))


@functools.lru_cache(maxsize=4096)
def _noise_covariance(loop: JointLoop) -> tuple[np.ndarray, ...] | None:
    """``(A, b, C, d, P)``: the loop, its noise column and the steady-state covariance ``P = A P
    A^T + b b^T`` (per unit sigma); None when the loop is unstable."""
    from scipy.linalg import solve_discrete_lyapunov

    a, b, c, d = loop_matrices(loop)
    if np.max(np.abs(np.linalg.eigvals(a))) >= 1.0:
        return None
    bn = b[:, :1]
    with warnings.catch_warnings():  # states of very different scales (eq. 32b: 1/dt^2)
        warnings.simplefilter("ignore")
        p = solve_discrete_lyapunov(a, bn @ bn.T, method="bilinear")
    return a, bn[:, 0], c, d[:, 0], p


def noise_statistics(loop: JointLoop) -> tuple[float, float, float, float]:
    """``(s_x, s_q, rho_x, rho_q)``: the standard deviations of the deformed acceleration
    [rad/s^2] and of the true position [rad] per unit white position noise (the
    noise-propagation equation), and their correlations between consecutive samples
    (``rho = (c A P c^T + c b d) / (c P c^T + d^2)``, what ``peak_level`` needs); ``inf, inf,
    0, 0`` when the loop is unstable."""
    cov = _noise_covariance(loop)
    if cov is None:
        return math.inf, math.inf, 0.0, 0.0
    a, b, c, d, p = cov
    var = np.einsum("oi,ij,oj->o", c, p, c) + d ** 2
    lag = np.einsum("oi,ij,oj->o", c, a @ p, c) + (c @ b) * d
    s = np.sqrt(np.maximum(var, 0.0))
    rho = np.clip(lag / np.maximum(var, 1e-300), -1.0, 1.0)
    x, q = OUTPUTS.index("x"), OUTPUTS.index("q")
    return float(s[x]), float(s[q]), float(rho[x]), float(rho[q])


def noise_gains(loop: JointLoop) -> tuple[float, float]:
    """``(s_x, s_q)``: the standard deviations of the deformed acceleration [rad/s^2] and of
    the true position [rad] per unit white position noise (sigma = 1), from the steady-state
    covariance ``P = A P A^T + b b^T`` (the noise-propagation equation); ``inf`` when the loop
    is unstable."""
    s_x, s_q, _, _ = noise_statistics(loop)
    return s_x, s_q


def crossing_rate(rho: float) -> float:
    """Expected crossings of one level per sample, in one direction, by a sampled Gaussian
    sequence with lag-one correlation ``rho`` at its mean: ``arccos(rho) / 2 pi`` (Rice's
    formula, sampled); at a level ``u`` standard deviations away it is this times
    ``exp(-u^2 / 2)``."""
    return math.acos(min(max(rho, -1.0), 1.0)) / (2.0 * math.pi)


def peak_factor(rho: float, samples: int) -> float:
    """The expected peak of ``|w|`` over ``samples`` samples of a stationary Gaussian sequence
    ``w`` (lag-one correlation ``rho``), in standard deviations: the level crossed once on
    average (Rice's formula, ``2 N crossing_rate(rho) exp(-k^2 / 2) = 1``), at least 1."""
    n = 2.0 * samples * crossing_rate(rho)
    return math.sqrt(2.0 * math.log(n)) if n > math.exp(0.5) else 1.0


def peak_level(mean: np.ndarray, s: float, rho: float, tol: float | None = None) -> float:
    """The expected peak of ``|m_k + w_k|`` over the samples of ``mean`` (``m``), ``w`` a
    Gaussian sequence of standard deviation ``s`` and lag-one correlation ``rho``: the level
    ``u`` whose expected number of crossings is one, ``sum_k r (exp(-(u - m_k)^2 / 2 s^2) +
    exp(-(u + m_k)^2 / 2 s^2)) = 1`` (``r = crossing_rate(rho)``; Rice's formula with the mean
    moving), found by bisection (to ``tol`` times ``s`` when given); at least ``max |m|``
    (``peak_factor`` for ``m = 0``)."""
    m = np.abs(np.asarray(mean, dtype=float).ravel())
    top = float(np.max(m)) if m.size else 0.0
    if not s > 0.0 or not m.size:
        return top
    r = crossing_rate(rho)

    def crossings(u: float) -> float:
        return float(r * np.sum(np.exp(-0.5 * ((u - m) / s) ** 2)
                                + np.exp(-0.5 * ((u + m) / s) ** 2)))

    lo, hi = top, top + 12.0 * s
    if crossings(lo) <= 1.0:
        return lo
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if crossings(mid) > 1.0 else (lo, mid)
        if tol is not None and hi - lo <= tol * s:
            break
    return 0.5 * (lo + hi)


def noise_torque(coupling: np.ndarray, s_x: Sequence[float], sigma: float) -> np.ndarray:
    """The predicted noise-driven RMS torque per joint [N m]:
    ``sigma_tau,j = sigma sqrt(sum_k M_jk s_x,k^2)``, ``M_jk = mean_q H~_jk(q)^2`` along the
    reference (``coupling``), ``s_x`` per joint from ``noise_gains``."""
    sx = np.asarray(s_x, dtype=float)
    return sigma * np.sqrt(np.asarray(coupling, dtype=float) @ (sx * sx))


def noise_torque_correlation(coupling: np.ndarray, s_x: Sequence[float],
                             rho_x: Sequence[float]) -> np.ndarray:
    """The lag-one correlation of each joint's noise-driven torque ``sum_k H~_jk x_k`` (the
    joints' ``x`` independent): ``sum_k M_jk s_x,k^2 rho_x,k / sum_k M_jk s_x,k^2``."""
    m = np.asarray(coupling, dtype=float)
    w = np.asarray(s_x, dtype=float) ** 2
    return (m @ (w * np.asarray(rho_x, dtype=float))) / np.maximum(m @ w, 1e-300)


IMPULSE_TOLERANCE = 1e-7
"""The impulse response is cut where the loop's state has decayed below this share of its
start."""
MAX_IMPULSE = 8192
"""At most this many samples of an impulse response (8.2 s at 1 kHz)."""


def _impulse(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, max_len: int,
             tol: float) -> np.ndarray:
    """``D, C B, C A B, ...`` until every column of ``A^k B`` decays below ``tol`` of its
    start (checked every 256 steps)."""
    zs = np.empty((max_len,) + b.shape)
    z = b.copy()
    z0 = np.maximum(np.max(np.abs(z), axis=0), 1e-300)  # per input: their scales differ
    k = 0
    while k < max_len - 1:
        zs[k] = z
        z = a @ z
        k += 1
        if k % 256 == 0 and np.all(np.max(np.abs(z), axis=0) <= tol * z0):
            break
    return np.concatenate([d[None], np.einsum("or,kri->koi", c, zs[:k])])


@functools.lru_cache(maxsize=4096)
def impulse_response(loop: JointLoop, response: float = 1.0) -> np.ndarray:
    """``h[k] = C A^(k-1) B`` (``h[0] = D``), shape ``(K, outputs, inputs)``: the loop's
    impulse response, cut where the state has decayed (``IMPULSE_TOLERANCE``, at most
    ``MAX_IMPULSE`` samples); empty when the loop is unstable."""
    a, b, c, d = loop_matrices(loop, response)
    if np.max(np.abs(np.linalg.eigvals(a))) >= 1.0:
        return np.zeros((0,) + d.shape)
    return _impulse(a, b, c, d, MAX_IMPULSE, IMPULSE_TOLERANCE)


class ReferenceInputs:
    """One joint's reference as the loop's inputs, transformed once (FFT of length ``nfft``)
    for the convolutions of ``reference_error``: ``q - q[0]``, ``dq``, ``ddq``, the
    model's bias acceleration ``bias`` and (optional) ``friction``, the acceleration
    disturbance of the plant's joint friction that the model leaves out [rad/s^2]."""

    def __init__(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray,
                 bias: np.ndarray, friction: np.ndarray | None = None) -> None:
        from scipy.fft import next_fast_len, rfft

        self.n = q.shape[0]
        self.nfft = next_fast_len(self.n + MAX_IMPULSE, real=True)
        self.spectra = {i: rfft(u, self.nfft) for i, u in
                        ((1, q - q[0]), (2, dq), (3, ddq), (4, bias))}
        self.friction = None if friction is None or not np.any(friction) else rfft(
            friction, self.nfft)


@functools.lru_cache(maxsize=4096)
def _error_spectra(loop: JointLoop, response: float, nfft: int) -> tuple[np.ndarray, ...] | None:
    from scipy.fft import rfft

    h = impulse_response(loop, response)
    if h.shape[0] == 0:
        return None
    e_out = OUTPUTS.index("error")
    return tuple(rfft(h[:, e_out, i], nfft) for i in range(len(INPUTS)))


def reference_error(loop: JointLoop, ref: ReferenceInputs, delta: float,
                    bias_delta: float | None = None) -> float:
    """Steady-state max |e| (second half) of ``reference_error_tail``."""
    tail = reference_error_tail(loop, ref, delta, bias_delta)
    return float(np.max(np.abs(tail))) if np.all(np.isfinite(tail)) else math.inf


def reference_error_tail(loop: JointLoop, ref: ReferenceInputs, delta: float,
                         bias_delta: float | None = None) -> np.ndarray:
    """The error ``e`` over the second half of the linearized loop following one joint's
    reference when the plant needs ``1 + delta`` times the model's inertia torque and ``1 +
    gamma`` times its bias torque (``gamma = bias_delta``, default ``delta``: the whole torque
    scaled): ``J = 1/(1 + delta)`` and the disturbance ``-gamma/(1 + delta)`` times the
    model's bias acceleration (``rfpt.identify._model_error``), plus the unmodelled friction's
    acceleration ``ref.friction`` when given; the loop starts on the reference at rest
    (deviations from ``q[0]``), the response is the convolution of the inputs with the impulse
    response (``[inf]`` when the loop is unstable)."""
    from scipy.fft import irfft

    hs = _error_spectra(loop, 1.0 / (1.0 + delta), ref.nfft)
    if hs is None:
        return np.array([math.inf])
    gamma = delta if bias_delta is None else bias_delta
    total = (hs[1] * ref.spectra[1] + hs[2] * ref.spectra[2] + hs[3] * ref.spectra[3]
             - gamma / (1.0 + delta) * hs[4] * ref.spectra[4])
    if ref.friction is not None:
        total = total + hs[4] * ref.friction
    e = irfft(total, ref.nfft)[:ref.n]
    return e[ref.n // 2:]
