"""Cross-checks of the baselines against peer packages (test-only dependencies).

- ``simple-pid`` (2.x): in the linear range, with no derivative filter, the outputs agree to
  round-off (both integrate with the newest error included and start without a derivative
  kick).  Under saturation the laws differ by design: simple-pid clamps the integral *term*
  to the output limits, rfpt's ``"clamping"`` stops integrating (conditional integration) and
  ``"back_calculation"`` bleeds the integral at ``1 / T_t``.  The test pins that the outputs
  agree exactly up to the first saturated cycle and differ after it.
- ``pyadrc`` (0.6, ``StateSpace(order=2)``): the same discrete current-form ESO and PD law;
  the outputs agree to round-off, with magnitude limits too.  pyadrc's law has no trajectory
  feed-forward; rfpt's adds ``(q_N'' + 2 omega_c q_N') / b0``, and the test checks that this
  is the whole difference.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfpt import Controller
from rfpt.controllers import ADRCConfig, PIDConfig

simple_pid = pytest.importorskip("simple_pid", reason="simple-pid not installed (pip install "
                                 "simple-pid; test extra of pyproject)")
pyadrc = pytest.importorskip("pyadrc", reason="pyadrc not installed (pip install pyadrc; "
                             "test extra of pyproject)")

H = 1.0e-3
RTOL = 1e-9


def _inputs(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    y = np.cumsum(rng.normal(0.0, 0.01, n))
    r = np.sin(np.arange(n) * H * 7.0)
    return y, r


@pytest.mark.parametrize("on", ["measurement", "error"])
def test_pid_agrees_with_simple_pid_in_the_linear_range(on):
    kp, ki, kd = 30.0, 50.0, 0.4
    y, r = _inputs(2000, seed=4)
    peer = simple_pid.PID(kp, ki, kd, setpoint=r[0], sample_time=None,
                          differential_on_measurement=(on == "measurement"))
    ours = Controller(PIDConfig(k_p=kp, k_i=ki, k_d=kd, dt=H, anti_windup="none",
                                derivative_on=on))
    for k in range(y.size):
        rk = r[k] if on == "error" else r[0]  # a moving setpoint only for derivative on e
        peer.setpoint = rk
        u_peer = peer(y[k], dt=H)
        assert ours.step(y[k], rk) == pytest.approx(u_peer, rel=RTOL, abs=1e-9)


def test_pid_and_simple_pid_differ_exactly_from_the_first_saturated_cycle():
    kp, ki, kd, lim = 2.0, 40.0, 0.0, 1.0
    y, r = _inputs(3000, seed=5)
    r = r * 0 + 0.2  # a constant setpoint far enough to saturate
    peer = simple_pid.PID(kp, ki, kd, setpoint=0.2, sample_time=None,
                          output_limits=(-lim, lim))
    ours = Controller(PIDConfig(k_p=kp, k_i=ki, k_d=kd, dt=H, anti_windup="clamping",
                                u_min=-lim, u_max=lim))
    u_p = np.array([peer(yk, dt=H) for yk in y])
    u_o = np.array([ours.step(yk, rk) for yk, rk in zip(y, r, strict=True)])
    assert np.all(np.abs(u_o) <= lim) and np.all(np.abs(u_p) <= lim)
    first_sat = int(np.argmax(np.abs(u_o) >= lim))
    assert first_sat > 0
    np.testing.assert_allclose(u_o[:first_sat + 1], u_p[:first_sat + 1], rtol=RTOL, atol=1e-12)
    # after it: simple-pid's I-term sits at the limit, ours stops integrating -> they differ
    assert np.max(np.abs(u_o - u_p)) > 1e-3


def _peer_adrc(cfg: ADRCConfig, y0: float, m_lim=(None, None)):
    return pyadrc.StateSpace(order=2, delta=cfg.dt, b0=cfg.b0, w_cl=cfg.omega_c,
                             k_eso=cfg.omega_o / cfg.omega_c, eso_init=(y0, 0.0, 0.0),
                             m_lim=m_lim)


@pytest.mark.parametrize("limits", [(-math.inf, math.inf), (-0.5, 0.8)])
def test_adrc_agrees_with_pyadrc(limits):
    cfg = ADRCConfig(b0=2.0, omega_c=12.0, omega_o=60.0, dt=H, u_min=limits[0],
                     u_max=limits[1])
    y, r = _inputs(2000, seed=6)
    m_lim = tuple(None if math.isinf(v) else v for v in limits)
    peer = _peer_adrc(cfg, y[0], m_lim)
    ours = Controller(cfg)
    u_prev = 0.0
    saturated = 0
    for k in range(y.size):
        u_peer = peer(y[k], u_prev, r[k])
        u_ours = ours.step(y[k], r[k], 0.0, 0.0)
        assert u_ours == pytest.approx(u_peer, rel=RTOL, abs=1e-9)
        saturated += u_ours in limits
        u_prev = u_peer
    assert (saturated > 0) == math.isfinite(limits[0])


def test_adrc_differs_from_pyadrc_by_the_feedforward_only():
    cfg = ADRCConfig(b0=2.0, omega_c=12.0, omega_o=60.0, dt=H)
    y, r = _inputs(500, seed=7)
    peer = _peer_adrc(cfg, y[0])
    ours = Controller(cfg)
    rng = np.random.default_rng(8)
    u_prev = 0.0
    for k in range(y.size):
        dr, ddr = rng.normal(size=2)
        u_ours = ours.step(y[k], r[k], dr, ddr)
        # feed pyadrc what our controller applied, so both observers see the same input
        u_peer = peer(y[k], u_prev, r[k])
        assert u_ours - u_peer == pytest.approx((ddr + 2 * cfg.omega_c * dr) / cfg.b0,
                                                rel=1e-7, abs=1e-9)
        u_prev = u_ours
