"""Plausibility of the controller's other inputs (issue 21 item 8): a timed step's measured
spacing outside its band, a non-finite nominal, a nominal jump beyond ``guards.max_jump`` --
flagged and bridged like a bad sample, in Python and, bit for bit, in C."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

import rfpt
from rfpt import Controller, RFPTConfig
from rfpt.controllers import (
    FAULT_IMPLAUSIBLE_NOMINAL,
    FAULT_IMPLAUSIBLE_SPACING,
    FAULT_MEASUREMENT_LOST,
    FAULT_NONE,
    FAULT_NONFINITE_MEASUREMENT,
    FAULT_NONFINITE_NOMINAL,
    FAULT_REASONS,
    MAX_SUBSTITUTED,
    SPACING_RATIO,
    Guards,
    JointRFPTConfig,
    _common,
)
from rfpt.controllers._guards import is_substitution, plausible_spacing

DT = 1e-3
HAVE_GCC = shutil.which("gcc") is not None
FW = Path(__file__).resolve().parents[1] / "firmware"


def _nominal(k: int, n: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = k * DT
    w = 3.0 + np.arange(n)
    return 0.5 * np.sin(w * t), 0.5 * w * np.cos(w * t), -0.5 * w * w * np.sin(w * t)


def _drive(ctrl: Controller, n_cycles: int, *, n: int = 1, spacing=None, q=None, nominal=None):
    """Open-loop cycles on a smooth motion (the sample a little behind the nominal); the
    ``spacing``, ``q``, ``nominal`` callables may replace a cycle's values.  Returns
    ``(u, fault, ddq_def)`` per cycle."""
    us, faults, defs = [], [], []
    for k in range(n_cycles):
        qn, dqn, ddqn = _nominal(k, n)
        y = qn - 1e-3 * np.sin(7.0 * k * DT)
        if q is not None:
            y = q(k, y)
        if nominal is not None:
            qn, dqn, ddqn = nominal(k, qn.copy(), dqn.copy(), ddqn.copy())
        h = None if spacing is None else spacing(k)
        args = (y[0], qn[0], dqn[0], ddqn[0]) if n == 1 else (y, qn, dqn, ddqn)
        us.append(np.atleast_1d(ctrl.step(*args, spacing=h)).copy())
        faults.append(ctrl.diagnostics["fault"] if n == 1 else ctrl.joint_diagnostics["fault"])
        defs.append(np.atleast_1d(ctrl.diagnostics["ddq_def"] if n == 1
                                  else ctrl.joint_diagnostics["ddq_def"]).copy())
    return np.array(us), np.array(faults), np.array(defs)


def test_fault_codes_are_defined_once():
    codes = {FAULT_IMPLAUSIBLE_SPACING, FAULT_NONFINITE_NOMINAL, FAULT_IMPLAUSIBLE_NOMINAL}
    assert len(codes) == 3 and codes <= set(FAULT_REASONS)
    for code in FAULT_REASONS:  # the compiled rule and the tuple agree
        assert is_substitution(code) == (code in _common.SUBSTITUTION_FAULTS)
    text = (FW / "include" / "rfpt.h").read_text()
    assert f"#define RFPT_SPACING_RATIO {SPACING_RATIO:g} " in text
    assert f"[dt / {SPACING_RATIO:g}, {SPACING_RATIO:g} dt]" in FAULT_REASONS[
        FAULT_IMPLAUSIBLE_SPACING]
    docs = (Path(__file__).resolve().parents[1] / "docs" / "guards.md").read_text()
    for name in ("FAULT_IMPLAUSIBLE_SPACING", "FAULT_NONFINITE_NOMINAL",
                 "FAULT_IMPLAUSIBLE_NOMINAL"):
        code = getattr(_common, name)
        assert f"`{name}` ({code})" in docs


def test_the_spacing_band_is_inclusive_and_exact():
    lo, hi = DT / SPACING_RATIO, DT * SPACING_RATIO
    assert plausible_spacing(lo, DT) and plausible_spacing(hi, DT) and plausible_spacing(DT, DT)
    for bad in (np.nextafter(lo, 0.0), np.nextafter(hi, np.inf), 0.0, -DT, math.nan, math.inf,
                1e-300):
        assert not plausible_spacing(bad, DT), bad
    assert 0.1 * DT > lo  # the simulator's own jitter keeps every spacing >= 0.1 dt


@pytest.mark.parametrize("bad", [1e-300, 1.0, 0.0, -1e-3, math.nan, math.inf,
                                 DT / SPACING_RATIO * 0.99])
def test_a_spacing_out_of_band_is_bridged_like_a_nan_sample(bad):
    """The cycle's output is exactly that of a NaN sample with the nominal spacing (the
    substitute sits on the nominal grid), flagged FAULT_IMPLAUSIBLE_SPACING; 1e-300 used to
    give -4.9e299 N."""
    k0 = 60
    cfg = RFPTConfig()
    spaced = _drive(Controller(cfg), 120,
                    spacing=lambda k: bad if k == k0 else DT * (1.0 + 0.1 * math.sin(k)))
    nan = _drive(Controller(cfg), 120, spacing=lambda k: DT * (1.0 + 0.1 * math.sin(k))
                 if k != k0 else DT,
                 q=lambda k, y: np.full_like(y, math.nan) if k == k0 else y)
    np.testing.assert_array_equal(spaced[0], nan[0])
    assert spaced[1][k0] == FAULT_IMPLAUSIBLE_SPACING and nan[1][k0] == FAULT_NONFINITE_MEASUREMENT
    assert set(np.delete(spaced[1], k0)) == {FAULT_NONE}
    assert np.all(np.abs(spaced[0]) < 1e4)


def test_spacings_in_band_are_untouched():
    """Spacings anywhere in the band are used (eq. 32a on them), never flagged."""
    u, faults, _ = _drive(Controller(RFPTConfig()), 200,
                          spacing=lambda k: DT * (0.1 + 1.8 * ((k * 7) % 10) / 9.0))
    assert set(faults) == {FAULT_NONE} and np.all(np.isfinite(u))


@pytest.mark.parametrize("which", [0, 1, 2])
@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_a_nonfinite_nominal_is_bridged_and_its_deformation_held(which, value):
    k0 = 80

    def bad(k, qn, dqn, ddqn):
        if k in (k0, k0 + 1):
            (qn, dqn, ddqn)[which][:] = value
        return qn, dqn, ddqn

    u, faults, ddq_def = _drive(Controller(RFPTConfig()), 150, nominal=bad)
    assert list(faults[k0:k0 + 2]) == [FAULT_NONFINITE_NOMINAL] * 2
    assert set(np.delete(faults, [k0, k0 + 1])) == {FAULT_NONE}
    assert ddq_def[k0] == ddq_def[k0 - 1] and ddq_def[k0 + 1] == ddq_def[k0]  # held
    assert np.all(np.isfinite(u))
    healthy = _drive(Controller(RFPTConfig()), 150)[0]
    assert np.max(np.abs(u - healthy)) < 0.05 * np.max(np.abs(healthy))


def test_a_nominal_lost_for_longer_than_max_substituted_holds_and_restarts():
    k0, n_bad = 80, MAX_SUBSTITUTED + 3
    u, faults, _ = _drive(Controller(RFPTConfig()), 150, nominal=lambda k, qn, dqn, ddqn: (
        qn * math.nan if k0 <= k < k0 + n_bad else qn, dqn, ddqn))
    assert list(faults[k0:k0 + MAX_SUBSTITUTED]) == [FAULT_NONFINITE_NOMINAL] * MAX_SUBSTITUTED
    assert list(faults[k0 + MAX_SUBSTITUTED:k0 + n_bad]) == [FAULT_MEASUREMENT_LOST] * 3
    held = u[k0 + MAX_SUBSTITUTED - 1]
    assert np.all(u[k0 + MAX_SUBSTITUTED:k0 + n_bad] == held)  # the last valid output
    assert set(faults[k0 + n_bad:]) == {FAULT_NONE} and np.all(np.isfinite(u))


def test_a_nominal_jump_beyond_max_jump_is_bridged():
    k0 = 90
    cfg = RFPTConfig(guards=Guards(max_jump=0.05))
    jump = _drive(Controller(cfg), 150, nominal=lambda k, qn, dqn, ddqn: (
        qn + 1e12 if k == k0 else qn, dqn, ddqn))
    assert jump[1][k0] == FAULT_IMPLAUSIBLE_NOMINAL
    assert set(np.delete(jump[1], k0)) == {FAULT_NONE}
    healthy = _drive(Controller(cfg), 150)
    assert set(healthy[1]) == {FAULT_NONE}
    assert np.max(np.abs(jump[0] - healthy[0])) < 0.05 * np.max(np.abs(healthy[0]))
    # without the guard's bound the jump is taken as the reference (no rule to judge it)
    free = _drive(Controller(RFPTConfig()), 150, nominal=lambda k, qn, dqn, ddqn: (
        qn + 1e12 if k == k0 else qn, dqn, ddqn))
    assert free[1][k0] == FAULT_NONE


def test_a_bumpless_start_seeds_the_nominal_history():
    """After start_from the next nominal is judged against the motion at its velocity: no
    false jump."""
    ctrl = Controller(RFPTConfig(guards=Guards(max_jump=1e-4)))
    qn, dqn, ddqn = _nominal(50)
    ctrl.start_from(3.0, qn[0], dqn[0], qn[0], dqn[0], ddqn[0])
    for k in range(51, 60):
        qn, dqn, ddqn = _nominal(k)
        ctrl.step(qn[0], qn[0], dqn[0], ddqn[0])
        assert ctrl.fault is None, k


def test_robot_nominal_of_one_joint_is_bridged_alone():
    """n joints: joint 1's NaN nominal flags joint 1 only and holds its deformation."""
    k0 = 70
    u, faults, ddq_def = _drive(Controller(JointRFPTConfig(deformation="componentwise")), 120,
                                n=2, nominal=lambda k, qn, dqn, ddqn: (
                                    qn, np.where([False, k == k0], math.nan, dqn), ddqn))
    assert list(faults[k0]) == [FAULT_NONE, FAULT_NONFINITE_NOMINAL]
    assert ddq_def[k0, 1] == ddq_def[k0 - 1, 1] and ddq_def[k0, 0] != ddq_def[k0 - 1, 0]
    assert np.all(np.isfinite(u))


def _closed_loop(cfg, spike: float, k0: int = 1500, n_cycles: int = 3000):
    """The paper's van der Pol per step (Plant.advance), sigma = 1e-4 noise; the nominal of
    cycle ``k0`` offset by ``spike``.  Returns the tracking errors and the fault codes."""
    sc = rfpt.load_scenario("vdp_double_compartment_noisy")
    ctrl = Controller(cfg)
    x = sc.plant.reset()
    rng = np.random.default_rng(1)
    t = np.arange(n_cycles) * cfg.dt
    qn, dqn, ddqn = (np.asarray(a, dtype=float).reshape(n_cycles) for a in
                     sc.trajectory.sample(t))
    errors, faults = [], []
    for k in range(n_cycles):
        q_nom = qn[k] + (spike if k == k0 else 0.0)
        u = ctrl.step(x[0] + 1e-4 * rng.standard_normal(), q_nom, dqn[k], ddqn[k])
        faults.append(int(ctrl.diagnostics["fault"]))
        x = sc.plant.advance(x, u, t[k], cfg.dt)
        errors.append(abs(qn[k] - x[0]))
    return np.array(errors), np.array(faults)


def test_a_nominal_spike_in_a_closed_loop_is_bridged():
    """The issue's case: a one-cycle nominal of 1e12 diverged the plant even with guards on;
    now the guarded loop stays with the healthy one and flags that cycle alone."""
    import dataclasses

    sc = rfpt.load_scenario("vdp_double_compartment_noisy")
    cfg = dataclasses.replace(sc.controller, guards=Guards(max_jump=0.04))
    healthy, healthy_faults = _closed_loop(cfg, 0.0)
    errors, faults = _closed_loop(cfg, 1e12)
    assert set(healthy_faults) == {FAULT_NONE}
    assert faults[1500] == FAULT_IMPLAUSIBLE_NOMINAL
    assert set(np.delete(faults, 1500)) == {FAULT_NONE}
    assert np.all(np.isfinite(errors)) and errors.max() < 2.0 * healthy.max()


# --- C mirrors Python, bit for bit ------------------------------------------------------------

def _bits(a) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=float)).view(np.uint64)


@pytest.fixture(scope="module")
def libs(tmp_path_factory):
    if not HAVE_GCC:
        pytest.skip("host C compiler absent")
    from rfpt.export import HEADER_NAME, HostController, build_host_library, export_c_header

    out = {}
    for key, cfg in (("axis", RFPTConfig(guards=Guards(max_jump=0.05))),
                     ("arm", JointRFPTConfig(deformation="componentwise",
                                             guards=Guards(max_jump=0.05)))):
        d = tmp_path_factory.mktemp(key)
        out[key] = (cfg, HostController(build_host_library(export_c_header(cfg, d / HEADER_NAME),
                                                           "double", d)))
    return out


def _schedule(k: int, n: int, rng: np.random.Generator):
    """One cycle's inputs with every new flag somewhere: spacing out of band (both sides, 0,
    NaN), non-finite q_N / dq_N / ddq_N (once beyond MAX_SUBSTITUTED: lost), nominal jumps,
    and a NaN sample on top of a bad nominal."""
    qn, dqn, ddqn = _nominal(k, n)
    y = qn - 2e-3 * np.sin(5.0 * k * DT) + 1e-5 * rng.standard_normal(n)
    h = DT * (1.0 + 0.2 * rng.uniform(-1.0, 1.0))
    j = k % n
    if k in (40, 41, 130):
        h = {40: 1e-300, 41: 1.0, 130: 0.0}[k]
    if k == 131:
        h = math.nan
    if k in (60, 61):
        qn[j] = math.nan
    if k == 70:
        dqn[j] = math.inf
    if k == 75:
        ddqn[j] = -math.inf
    if k in (90, 200):
        qn[j] += 1e12 if k == 90 else 0.3
    if k == 95:
        qn[j] = math.nan
        y[j] = math.nan
    if 150 <= k < 150 + MAX_SUBSTITUTED + 2:
        dqn[0] = math.nan
    return y, qn, dqn, ddqn, h


@pytest.mark.parametrize("key", ["axis", "arm"])
@pytest.mark.parametrize("timed", [False, True])
def test_c_flags_and_bridges_bit_for_bit(libs, key, timed):
    cfg, lib = libs[key]
    n = cfg.n_joints if hasattr(cfg, "n_joints") else 1
    ctrl = Controller(cfg)
    state = lib.new_state()
    rng = np.random.default_rng(3)
    seen = set()
    for k in range(260):
        y, qn, dqn, ddqn, h = _schedule(k, n, rng)
        h = h if timed else None
        if n == 1:
            u_py = np.atleast_1d(ctrl.step(y[0], qn[0], dqn[0], ddqn[0], spacing=h))
        else:
            u_py = ctrl.step(y, qn, dqn, ddqn, spacing=h)
        d = ctrl.joint_diagnostics if n > 1 else {k_: np.atleast_1d(v) for k_, v in
                                                    ctrl.diagnostics.items()}
        # the host wrapper calls rfpt_step_timed_n for spacing > 0: give it the Python mapping
        # of an unusable spacing (inf; rfpt_step_timed_n maps 0 and NaN to it too)
        h_c = None if h is None else (h if h > 0.0 else math.inf)
        u_c, fault, diag = lib.step_n(state, y, qn, dqn, ddqn, spacing=h_c)
        assert np.array_equal(_bits(u_c), _bits(u_py)), k
        py_diag = np.column_stack([d[name] for name in _common.DIAGNOSTIC_NAMES])
        assert np.array_equal(_bits(diag), _bits(py_diag)), k
        py_fault = int(ctrl.fault[0]) if ctrl.fault else FAULT_NONE
        assert fault == py_fault, k
        seen |= set(int(f) for f in np.atleast_1d(d["fault"]))
    want = {FAULT_NONFINITE_NOMINAL, FAULT_IMPLAUSIBLE_NOMINAL, FAULT_MEASUREMENT_LOST,
            FAULT_NONFINITE_MEASUREMENT}
    assert want | ({FAULT_IMPLAUSIBLE_SPACING} if timed else set()) <= seen, seen


# --- a user rhs that returns non-finite values ------------------------------------------------

def _nan_after(t, x, u, p, dx):
    dx[0] = x[1]
    dx[1] = (u - 0.1 * x[1] - 4.905 * math.sin(x[0])) / 0.25 if t <= 0.05 else math.nan


def _python_case(compiled: bool = False):
    import dataclasses

    sc = rfpt.load_scenario("vdp_double_compartment")
    plant = rfpt.Plant.from_function(_nan_after, x0=[0.0, 0.0], compiled=compiled)
    cfg = dataclasses.replace(sc.controller, model="affine",
                              model_params={"a_m": 0.2, "b_m": 0.0},
                              guards=Guards())
    return dataclasses.replace(sc, plant=plant, controller=cfg, duration=0.1)


NAN_MESSAGE = (r"plant\.function: _nan_after returned a non-finite derivative dx = "
               r"\[\S+, nan\], at t = (\S+) s, x = \[\s*(\S+),\s*(\S+)\]")


def _check_message(exc) -> None:
    import re

    m = re.fullmatch(NAN_MESSAGE, str(exc))
    assert m, str(exc)
    assert 0.05 < float(m[1]) <= 0.051  # the first RK4 stage past 0.05 s
    assert all(math.isfinite(float(v)) for v in m.groups()[1:])  # the state of that stage


def test_a_rhs_returning_nan_is_a_one_line_error_with_name_time_and_state():
    from rfpt.plants._user import UserCodeError

    sc = _python_case()
    with pytest.raises(UserCodeError) as info:
        sc.simulate(seed=1)
    _check_message(info.value)


def test_a_compiled_rhs_returning_nan_is_the_same_error():
    """The rhs compiled into the loop (numba): the loop's non-finite state sends the run back
    through the checked Python derivative, which names the function, the time and the state."""
    from rfpt.plants._user import UserCodeError

    sc = _python_case(compiled=True)
    with pytest.raises(UserCodeError) as info:
        sc.simulate(seed=1)
    _check_message(info.value)


def test_a_rhs_returning_nan_in_the_batch_engine_is_the_same_error():
    """The batch (and so the sweep, which records it as the run's error) names it too."""
    from rfpt.plants._user import UserCodeError
    from rfpt.sim import simulate_batch

    with pytest.raises(UserCodeError) as info:
        simulate_batch([_python_case()], seeds=[1])
    _check_message(info.value)


def test_the_per_step_plant_api_checks_the_derivative():
    from rfpt.plants._user import UserCodeError

    plant = _python_case().plant
    x = plant.advance(plant.reset(), 1.0, 0.0, 0.01)
    assert np.all(np.isfinite(x))
    with pytest.raises(UserCodeError, match="returned a non-finite derivative"):
        plant.advance(x, 1.0, 0.05, 0.01)
    with pytest.raises(UserCodeError, match=r"at t = 0\.06 s"):
        plant.derivative(0.06, x, 1.0)


def test_a_genuine_divergence_is_not_blamed_on_the_rhs():
    """A finite derivative whose state runs away ends as a divergence, not a user error."""
    import dataclasses

    sc = _python_case()
    plant = rfpt.Plant.from_function(
        lambda t, x, u, p, dx: (dx.__setitem__(0, x[1]),
                                dx.__setitem__(1, 1e8 * x[0] + 1e3 + u)),
        x0=[0.0, 0.0], compiled=False)
    res = dataclasses.replace(sc, plant=plant).simulate(seed=1)
    assert res.metrics().diverged


def test_the_cli_reports_a_rhs_returning_nan_in_one_line(tmp_path, capsys):
    import tomllib

    import tomli_w

    from rfpt.cli import main
    from rfpt.experiments._scenario import SCENARIO_DIR

    (tmp_path / "nan_plant.py").write_text(
        "import math\n"
        "def _nan_after(t, x, u, p, dx):\n"
        "    dx[0] = x[1]\n"
        "    dx[1] = (u - 0.1 * x[1] - 4.905 * math.sin(x[0])) / 0.25 if t <= 0.05 "
        "else math.nan\n")
    doc = tomllib.loads((SCENARIO_DIR / "vdp_double_compartment.toml").read_text())
    doc["duration"] = 0.1
    doc["plant"] = {"kind": "python", "function": "nan_plant.py:_nan_after",
                    "compiled": False, "x0": [0.0, 0.0]}
    doc["controller"]["model"] = {"kind": "affine", "a_m": 0.2, "b_m": 0.0}
    doc["controller"].pop("guards", None)
    path = tmp_path / "s.toml"
    path.write_text(tomli_w.dumps(doc))
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("rfpt: error: ") and "\n" not in err, err
    _check_message(err.removeprefix("rfpt: error: "))
    assert not (tmp_path / "out").exists()
