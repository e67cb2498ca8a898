"""Anti-windup and bumpless start with a user approximate model (rfpt.Model.from_function):
the model's inverse solved for the acceleration (invert_model), Python and C."""

from __future__ import annotations

import math
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

import rfpt
from rfpt import Controller, RFPTConfig
from rfpt.controllers import PIDConfig
from rfpt.controllers._common import D_DQ_USED, D_Q_USED
from rfpt.controllers._rfpt_config import MODEL_INVERSION_TOLERANCE
from rfpt.controllers._rfpt_config import SJ_DEF_PREV as S_DEF_PREV
from rfpt.export import HEADER_NAME, HostController, build_host_library, export_c_header
from rfpt.plants._load import load_object

sys.path.insert(0, str(Path(__file__).parent))
from test_bumpless import DT, SWITCH, _Loop  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "user_plant"
# loaded as the scenario vdp_model.toml loads it (one function: one compiled copy)
vdp_inverse = load_object("controller.model.function", f"{EXAMPLE / 'vdp_model.py'}:vdp_inverse")
TABLE1 = {"k": 100.0, "a": 1.0, "b1": 1.0, "b2": 2.0, "m": 1.0}
LIMIT = 600.0  # N: the healthy van der Pol run needs up to 912 N, so it saturates


def stiffening_inverse(ddq, dq, q, p):
    """A model not affine in the acceleration: eq. 31 plus a stiffening inertia term
    ``1e-4 m ddq^3`` (p = [k, a, b1, b2, m])."""
    k, a, b1, b2, m = p[0], p[1], p[2], p[3], p[4]
    return m * ddq + 1.0e-4 * m * ddq ** 3 + k * q - b1 * (a * a - q * q) * dq + b2 * dq


def flat_inverse(ddq, dq, q, p):
    """A model that ignores the acceleration: no input reaches any other acceleration."""
    return p[0] * q


def _switch_and_saturate(cfg: RFPTConfig, n: int = SWITCH + 400, host=None, state=None):
    """PID for 1.5 s, start_from (with u_prev), then RFPT whose output the actuator clips at
    +-LIMIT and reports back (applied)."""
    loop = _Loop(sigma=5e-4, seed=7)
    pid = Controller(PIDConfig(dt=DT))
    ctrl = Controller(cfg) if host is None else None
    us = []
    for k in range(n):
        y, qn, dqn, ddqn = loop.sample(k)
        if k < SWITCH:
            u = pid.step(y, qn, dqn, ddqn)
        elif k == SWITCH:
            u0 = pid.step(y, qn, dqn, ddqn)
            v, a = loop.velocity_estimate(), loop.acceleration_estimate()
            u = (ctrl.start_from(u0, y, v, qn, dqn, ddqn, ddq=a, u_prev=us[-1]) if host is None
                 else host.start_from(state, u0, y, v, a, qn, dqn, ddqn, u_prev=us[-1]))
        else:
            u = ctrl.step(y, qn, dqn, ddqn) if host is None else host.step(state, y, qn, dqn,
                                                                            ddqn)
        applied = min(max(u, -LIMIT), LIMIT)
        if k >= SWITCH:
            if host is None:
                ctrl.applied(applied)
            else:
                host.applied(state, applied)
        us.append(u)
        loop.apply(k, applied)
    return np.array(us)


def test_user_model_switch_and_anti_windup_are_the_builtin():
    """The paper's model as a user function: start_from and the saturation-aware deformation
    give the built-in model's run (its closed-form eq. 31) to rounding."""
    model = rfpt.Model.from_function(vdp_inverse, params=TABLE1)
    ref = _switch_and_saturate(RFPTConfig(anti_windup=True))
    got = _switch_and_saturate(RFPTConfig(anti_windup=True, model=model))
    assert np.sum(np.abs(ref[SWITCH:]) > LIMIT) > 10  # it did saturate after the switch
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9)


def test_nonlinear_user_model_inverse_is_solved():
    """A model not affine in the acceleration: the applied input and the start are solved to
    the stated tolerance (secant steps on the user's inverse)."""
    params = TABLE1
    model = rfpt.Model.from_function(stiffening_inverse, params=params, compiled=False)
    ctrl = Controller(RFPTConfig(anti_windup=True, model=model))
    p = np.array(list(params.values()))
    for k in range(5):
        u = ctrl.step(1e-3 * k, 0.01 * k, 0.1, 1.0)
    s = ctrl.state
    x0, dq, q = s[S_DEF_PREV], s[D_DQ_USED], s[D_Q_USED]
    u0 = stiffening_inverse(x0, dq, q, p)
    one_secant = x0 + (u - 50.0 - u0) / (stiffening_inverse(x0 + 1.0, dq, q, p) - u0)
    ctrl.applied(u - 50.0)
    s = ctrl.state
    # one secant step (the firmware's former rule) misses; the iteration does not
    assert abs(stiffening_inverse(one_secant, dq, q, p) - (u - 50.0)) > 1e3 * \
        MODEL_INVERSION_TOLERANCE * (1.0 + abs(u - 50.0))
    back = stiffening_inverse(s[S_DEF_PREV], s[D_DQ_USED], s[D_Q_USED], p)
    assert abs(back - (u - 50.0)) <= MODEL_INVERSION_TOLERANCE * (1.0 + abs(u - 50.0))
    # the start: q_def is the acceleration whose model input is u_now
    assert ctrl.start_from(-26.0, 0.99, -10.99, 1.0, -11.0, -97.5, ddq=-103.7,
                           u_prev=-25.9) == -26.0
    s = ctrl.state
    back = stiffening_inverse(s[S_DEF_PREV], s[D_DQ_USED], s[D_Q_USED], p)
    assert abs(back + 26.0) <= MODEL_INVERSION_TOLERANCE * 27.0


def test_user_model_that_cannot_reach_u_now_is_refused():
    model = rfpt.Model.from_function(flat_inverse, params=[100.0], compiled=False)
    ctrl = Controller(RFPTConfig(model=model))
    with pytest.raises(ValueError, match="u_now must be an input the approximate model"):
        ctrl.start_from(5.0, 0.1, 0.0, 0.1)
    assert not ctrl.state.any()  # not started: the next step starts like the first one
    ctrl.applied(3.0)  # ignored, not started
    assert math.isfinite(ctrl.step(0.1, 0.1, 0.0, 0.0))


@pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")
def test_c_user_model_switch_and_anti_windup_are_python(tmp_path):
    """The firmware with the user's C model (vdp_model.c, through the model_fn hook): the
    switch (rfpt_start_from_prev) and rfpt_applied under saturation, bit for bit."""
    cfg = RFPTConfig(anti_windup=True, model=rfpt.Model.from_function(vdp_inverse,
                                                                       params=TABLE1))
    lib = HostController(build_host_library(export_c_header(cfg, tmp_path / HEADER_NAME),
                                            "double", tmp_path / "build",
                                            extra_sources=(EXAMPLE / "vdp_model.c",)))
    ref = _switch_and_saturate(cfg)
    got = _switch_and_saturate(cfg, host=lib, state=lib.new_state())
    assert np.sum(np.abs(ref[SWITCH:]) > LIMIT) > 10
    np.testing.assert_array_equal(got, ref)
