"""Bumpless start and run-time updates (issue 13 item 6), Python and C."""

from __future__ import annotations

import copy
import shutil

import numpy as np
import pytest

from rfpt import Controller, RFPTConfig
from rfpt.blocks import deformation, deformation_mismatch
from rfpt.controllers import PIDConfig
from rfpt.export import HEADER_NAME, HostController, build_host_library, export_c_header
from rfpt.plants import PLANT_STATE_SIZE, plant_derivative, rk4_step
from rfpt.sim import Sensor, Trajectory, measure, nominal, van_der_pol_plant

DT = 1.0e-3
N_SUB = 4
SWITCH = 1500  # cycle of the switch PID -> RFPT, mid-trajectory (1.5 s of the 10 rad/s sine)


class _Loop:
    """The van der Pol (Table 1 exact values) under the paper's sine, sampled every DT."""

    def __init__(self, sigma: float = 0.0, seed: int = 1) -> None:
        self.plant = van_der_pol_plant()
        self.x = np.array(self.plant.x0, dtype=float)
        self.dx = np.empty(PLANT_STATE_SIZE[self.plant.kind])
        self.traj = Trajectory().pack()
        self.sensor = Sensor(sigma).pack()
        self.rng = np.random.default_rng(seed)
        self.samples: list[float] = []

    def sample(self, k: int) -> tuple[float, float, float, float]:
        plant_derivative(self.plant.kind, self.plant.params, self.x, 0.0, k * DT, self.dx)
        y = measure(self.sensor, self.x[0], self.rng.standard_normal())
        self.samples.append(y)
        return (y, *nominal(self.traj, k * DT))

    def velocity_estimate(self) -> float:
        """Eq. 32a on the last three samples (what the switching system knows)."""
        q0, q1, q2 = self.samples[-1], self.samples[-2], self.samples[-3]
        return (3.0 * q0 - 4.0 * q1 + q2) / (2.0 * DT)

    def acceleration_estimate(self) -> float:
        """Eq. 32b on the last four samples."""
        q0, q1, q2, q3 = self.samples[-1], self.samples[-2], self.samples[-3], self.samples[-4]
        return (2.0 * q0 - 5.0 * q1 + 4.0 * q2 - q3) / (DT * DT)

    def apply(self, k: int, u: float) -> None:
        h = DT / N_SUB
        for j in range(N_SUB):
            rk4_step(self.plant.kind, self.plant.params, self.x, u, k * DT + j * h, h)


def _pid_then_rfpt(cfg: RFPTConfig, n: int = 2300, switch: int = SWITCH, sigma: float = 0.0,
                   seed: int = 1):
    loop = _Loop(sigma, seed)
    pid = Controller(PIDConfig(dt=DT))
    rfpt = Controller(cfg)
    u = np.empty(n)
    err = np.empty(n)
    for k in range(n):
        y, qn, dqn, ddqn = loop.sample(k)
        if k < switch:
            u[k] = pid.step(y, qn, dqn, ddqn)
        elif k == switch:
            u_pid = pid.step(y, qn, dqn, ddqn)  # the other controller's output now
            u[k] = rfpt.start_from(u_pid, y, loop.velocity_estimate(), qn, dqn, ddqn,
                                   ddq=loop.acceleration_estimate(), u_prev=u[k - 1])
            assert u[k] == u_pid
        else:
            u[k] = rfpt.step(y, qn, dqn, ddqn)
        err[k] = qn - loop.x[0]
        loop.apply(k, u[k])
    return u, err


# first RFPT cycles / the PID's max one-cycle change over the 100 cycles before the switch,
# measured 0.22 (exact_delay), 0.17 (double_compartment), 0.16 (aligned), 0.21 (lowpass_delay);
# before the compartments started in their discrete ramp state and the deformation at the
# outputs' rate (u_prev) it was 1.8, 2.9, 0.98, 20; a cold start mid-motion jumps 980x
RATIO = dict.fromkeys(("exact_delay", "double_compartment", "double_compartment_aligned",
                       "lowpass_delay"), 1.0)


@pytest.mark.parametrize("variant", sorted(RATIO))
def test_switch_from_pid_to_rfpt_is_bumpless(variant):
    u, err = _pid_then_rfpt(RFPTConfig(variant=variant))
    du = np.abs(np.diff(u))
    normal = du[SWITCH - 100:SWITCH].max()  # one cycle's change of the PID run around it
    assert du[SWITCH - 1] <= normal  # the switch cycle itself (u = PID's output)
    assert du[SWITCH:SWITCH + 5].max() <= RATIO[variant] * normal  # the first RFPT cycles
    assert du[SWITCH + 100:].max() <= 1.1 * normal  # then RFPT's own normal change
    # and RFPT then tracks (within the PID's error; the aligned variant 4x better)
    assert np.abs(err[-500:]).max() < 1.1 * np.abs(err[SWITCH - 628:SWITCH]).max()


def test_cold_start_mid_motion_jumps():
    """Without start_from the switch is the jump the test above rules out."""
    loop = _Loop()
    pid, rfpt = Controller(PIDConfig(dt=DT)), Controller(RFPTConfig())
    u = []
    for k in range(SWITCH + 2):
        y, qn, dqn, ddqn = loop.sample(k)
        u.append(pid.step(y, qn, dqn, ddqn) if k < SWITCH else rfpt.step(y, qn, dqn, ddqn))
        loop.apply(k, u[-1])
    du = np.abs(np.diff(u))
    assert du[SWITCH - 1] > 500.0 * du[SWITCH - 100:SWITCH - 1].max()


def _retune(changes: dict, at: int = 1000, n: int = 1100) -> tuple[Controller, np.ndarray]:
    loop = _Loop(sigma=0.0)
    ctrl = Controller(RFPTConfig())
    u = []
    for k in range(n):
        y, qn, dqn, ddqn = loop.sample(k)
        if k == at:
            ctrl.update(**changes)
        u.append(ctrl.step(y, qn, dqn, ddqn))
        loop.apply(k, u[-1])
    return ctrl, np.abs(np.diff(u))


# measured first-cycle change / normal (0.305 N): a naive re-pack gives 7x (Lambda 16 -> 12),
# 21x (order 3 -> 4), 1500x (tau 1 -> 2 ms: the compartments' S/tau jumps), 940x (all of them)
@pytest.mark.parametrize("changes, ratio", [
    ({"lambda_": 12.0}, 1.0),
    ({"order": 4}, 1.0),
    ({"k_c": 1.2e5, "a_c": 0.75e-5}, 1.0),
    # a longer compartment lags more: a few cycles of transient, no jump (measured 2.3x)
    ({"lambda_": 12.0, "tau": 2.0e-3, "k_c": 1.2e5, "a_c": 0.75e-5}, 2.5),
])
def test_update_without_a_jump(changes, ratio):
    """A retune mid-run: the next outputs continue from the last one."""
    ctrl, du = _retune(changes)
    normal = du[900:999].max()
    assert du[999:1005].max() <= ratio * normal
    for name, value in changes.items():
        assert getattr(ctrl.config, name) == value


def test_update_is_validated():
    ctrl, _ = _retune({"lambda_": 12.0}, n=1001)
    with pytest.raises(ValueError, match="lambda_"):
        ctrl.update(lambda_=-1.0)
    with pytest.raises(ValueError, match="variant"):
        ctrl.update(variant="exact_delay")
    with pytest.raises(ValueError, match="no_such_field"):
        ctrl.update(no_such_field=1.0)
    assert ctrl.config.lambda_ == 12.0
    with pytest.raises(ValueError, match="lambda_"):
        ctrl.update(lambda_=-1.0)
    with pytest.raises(ValueError, match="variant"):
        ctrl.update(variant="exact_delay")
    with pytest.raises(ValueError, match="no_such_field"):
        ctrl.update(no_such_field=1.0)
    assert ctrl.config.lambda_ == 12.0  # a rejected update changes nothing


def test_deformation_mismatch_inverts_eq_15():
    """The mismatch start_from puts between q_des and q_real moves q_def by the asked step."""
    k_c, b_c, a_c = 1.0e5, -1.0, 0.9e-5
    for q_def, step, real in ((-103.9, 1.1, -102.8), (140.0, -0.4, 141.0), (5.0, 0.0, 3.0)):
        m = deformation_mismatch(q_def, q_def + step, k_c, b_c, a_c)
        assert deformation(q_def, real, real + m, k_c, b_c, a_c) == pytest.approx(
            q_def + step, abs=1e-9)
    assert np.isnan(deformation_mismatch(-1.0e5, 1.0, k_c, b_c, a_c))  # the false fixed point
    assert np.isnan(deformation_mismatch(0.0, 3.0e5, k_c, b_c, a_c))  # beyond one cycle


def test_start_from_rejects_bad_input():
    with pytest.raises(ValueError, match="u_prev"):
        Controller(RFPTConfig()).start_from(1.0, 0.0, 0.0, 0.0, u_prev=float("inf"))
    with pytest.raises(ValueError, match="u_now"):
        Controller(RFPTConfig()).start_from(float("nan"), 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="controller"):
        Controller(PIDConfig()).start_from(1.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("variant", sorted(RATIO))
def test_handover_continues_the_uninterrupted_run(variant):
    """RFPT -> a fresh RFPT by start_from: the new controller continues what the running one
    would have output, at every phase of the sine (a test of the reconstructed state alone:
    the error rule sees the same errors, so nothing is left for eq. 14 to correct).

    Measured max |u_new - u_running| over 30 cycles / one cycle's normal change, switches at
    0.7, 1.1, 1.3, 1.7 s: exact_delay <= 0.21, aligned <= 0.69, double_compartment <= 0.94,
    lowpass_delay <= 0.87; without ``u_prev`` (deformation started at rest) up to 5.6-5.9.
    """
    bound = 0.3 if variant == "exact_delay" else 1.0
    for switch in (700, 1100, 1300, 1700):
        loop = _Loop()
        running, fresh = Controller(RFPTConfig(variant=variant)), Controller(RFPTConfig(
            variant=variant))
        ua: list[float] = []
        for k in range(switch + 1):
            y, qn, dqn, ddqn = loop.sample(k)
            ua.append(running.step(y, qn, dqn, ddqn))
            if k < switch:
                loop.apply(k, ua[-1])
        twin = copy.deepcopy(loop)  # the same plant, driven by the fresh controller from here
        ub = [fresh.start_from(ua[-1], y, loop.velocity_estimate(), qn, dqn, ddqn,
                               ddq=loop.acceleration_estimate(), u_prev=ua[-2])]
        loop.apply(switch, ua[-1])
        twin.apply(switch, ub[-1])
        for k in range(switch + 1, switch + 30):
            for plant, ctrl, us in ((loop, running, ua), (twin, fresh, ub)):
                y, qn, dqn, ddqn = plant.sample(k)
                us.append(ctrl.step(y, qn, dqn, ddqn))
                plant.apply(k, us[-1])
        normal = np.abs(np.diff(ua[switch - 100:])).max()
        assert np.abs(np.array(ub) - ua[switch:]).max() <= bound * normal, switch


@pytest.mark.parametrize("variant", ["exact_delay", "double_compartment"])
def test_noisy_switch_adds_nothing_to_rfpt_own_change(variant):
    """With sensor noise (sigma = 10 um) one cycle's change is the noise through eq. 32 and the
    error rule; the switch adds no step on top: the first 5 RFPT cycles change no more than
    1.25x RFPT's own max change over the 500 cycles after.  Measured over seeds 1-5: 0.34-0.57
    (exact_delay), 0.47-1.10 (double_compartment; 1.10 is seed 4, a noise peak among the
    first 5 cycles)."""
    for seed in range(1, 6):
        u, _ = _pid_then_rfpt(RFPTConfig(variant=variant), n=SWITCH + 600, sigma=1.0e-5,
                              seed=seed)
        du = np.abs(np.diff(u))
        assert du[SWITCH:SWITCH + 5].max() <= 1.25 * du[SWITCH + 100:].max(), seed


@pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")
@pytest.mark.parametrize("variant, with_prev", [
    ("double_compartment", False), ("double_compartment", True), ("exact_delay", True),
    ("double_compartment_aligned", True)])
def test_c_start_from_and_set_params_are_python(tmp_path, variant, with_prev):
    """rfpt_start_from (rfpt_start_from_prev with u_prev) and the bumpless rfpt_set_params in
    C: the same outputs, bit for bit, for every variant the firmware has."""
    cfg = RFPTConfig(variant=variant)
    new = RFPTConfig(variant=variant, lambda_=12.0, tau=2.0e-3, k_c=1.2e5, a_c=0.75e-5)
    lib = HostController(build_host_library(export_c_header(cfg, tmp_path / HEADER_NAME),
                                            "double", tmp_path))
    outs = []
    for use_c in (False, True):
        loop = _Loop(sigma=5e-4, seed=7)
        pid = Controller(PIDConfig(dt=DT))
        ctrl = Controller(cfg)
        state = lib.new_state()
        us = []
        for k in range(1200):
            y, qn, dqn, ddqn = loop.sample(k)
            if k < 400:
                u = pid.step(y, qn, dqn, ddqn)
            elif k == 400:
                u0 = pid.step(y, qn, dqn, ddqn)
                v, a = loop.velocity_estimate(), loop.acceleration_estimate()
                u_prev = us[-1] if with_prev else None
                u = (lib.start_from(state, u0, y, v, a, qn, dqn, ddqn, u_prev=u_prev) if use_c
                     else ctrl.start_from(u0, y, v, qn, dqn, ddqn, ddq=a, u_prev=u_prev))
            else:
                if k == 800:
                    if use_c:
                        assert lib.set_params(state, new.pack()) == 0
                    else:
                        ctrl.update(lambda_=12.0, tau=2.0e-3, k_c=1.2e5, a_c=0.75e-5)
                u = lib.step(state, y, qn, dqn, ddqn) if use_c else ctrl.step(y, qn, dqn, ddqn)
            us.append(u)
            loop.apply(k, u)
        outs.append(np.array(us))
    np.testing.assert_array_equal(outs[1], outs[0])


def test_takeover_with_a_large_error_does_not_trip_the_tracking_guard():
    """The other controller's tracking error (the PID's, ~0.03 m) above the guard's bound:
    after start_from the tracking-error guard waits until |e| is back within it, as after a
    re-arm, so RFPT is not thrown into its computed-torque fallback at once."""
    from rfpt.controllers import FAULT_TRACKING_ERROR, Guards

    bound = 0.01
    cfg = RFPTConfig(guards=Guards(max_error=bound))
    faults = []
    loop = _Loop()
    pid, rfpt = Controller(PIDConfig(dt=DT)), Controller(cfg)
    err_at_switch = None
    for k in range(SWITCH + 400):
        y, qn, dqn, ddqn = loop.sample(k)
        if k < SWITCH:
            u = pid.step(y, qn, dqn, ddqn)
        elif k == SWITCH:
            err_at_switch = abs(qn - y)
            u = rfpt.start_from(pid.step(y, qn, dqn, ddqn), y, loop.velocity_estimate(), qn,
                                dqn, ddqn, ddq=loop.acceleration_estimate())
        else:
            u = rfpt.step(y, qn, dqn, ddqn)
            faults.append(rfpt.fault)
        loop.apply(k, u)
    assert err_at_switch > bound  # the PID hands over above the bound
    assert all(f is None or f.code != FAULT_TRACKING_ERROR for f in faults)
    assert all(f is None for f in faults)  # and RFPT tracks on without any fault
