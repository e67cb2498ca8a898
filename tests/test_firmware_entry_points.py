"""Golden vectors of the C entry points beyond rfpt_step (issue 13 items 5-7, C side):
rfpt_step_timed on jittered and missed cycles, rfpt_applied under a saturating actuator and
rfpt_start_from from a PID, recorded per step from the Python controller and replayed by the
host build (here) and by the emulated Cortex-M7 (tests/test_firmware.py
test_cortex_m7_replay_matches, the same vectors in the same QEMU run)."""

from __future__ import annotations

import dataclasses
import math
import re
import shutil
import struct

import numpy as np
import pytest

from rfpt.controllers import PIDConfig
from rfpt.controllers._rfpt_config import P_JOINTS, P_K_C, PJ_FILTER_ACC
from rfpt.experiments import load_scenario
from rfpt.export import (
    CALL_COLUMNS,
    CALL_START_FROM,
    CALL_START_FROM_PREV,
    CALL_STEP,
    CALL_TIMED,
    ENTRY_POINT_SCENARIOS,
    HEADER_NAME,
    PWM_TOLERANCE_FLOAT,
    TOLERANCE_DOUBLE,
    TOLERANCE_FLOAT,
    HostController,
    build_host_library,
    export_scenario,
    firmware_dir,
    load_golden,
    record_entry_points,
    relative_errors,
    render_c_header,
    replay_calls,
    save_golden,
)

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="host C compiler absent")

SCENARIO = firmware_dir() / "scenarios" / ENTRY_POINT_SCENARIOS[0]  # van der Pol
CALL, SPACING, U_NOW, U_APPLIED, INIT, U_PREV = range(len(CALL_COLUMNS))
STARTS = (CALL_START_FROM, CALL_START_FROM_PREV)


@pytest.fixture(scope="module", params=ENTRY_POINT_SCENARIOS)
def entry(request, tmp_path_factory):
    """(scenario, folder, vectors) of a shipped entry-point scenario (van der Pol force
    output, motor PWM output)."""
    path = firmware_dir() / "scenarios" / request.param
    sc = load_scenario(str(path))
    folder = tmp_path_factory.mktemp("entry") / sc.name
    export_scenario(sc, folder, golden=True, entry_points=True, source=str(path))
    return sc, folder, load_golden(folder / "golden.npz")


@pytest.fixture(scope="module")
def libs(entry, tmp_path_factory):
    _, folder, _ = entry
    build = tmp_path_factory.mktemp("entry-build")
    return {p: HostController(build_host_library(folder / HEADER_NAME, p, build))
            for p in ("double", "float")}


def _kinds(g) -> dict[str, np.ndarray]:
    """Rows whose output depends on each entry point (after a start_from: the rest of its
    segment)."""
    call = g.calls[:, CALL]
    ends = np.append(np.flatnonzero(g.calls[:, INIT])[1:], g.n)

    def after(kind: int) -> np.ndarray:
        return np.concatenate([np.arange(k + 1, ends[ends > k][0])
                               for k in np.flatnonzero(call == kind)])

    changed = np.flatnonzero(g.calls[:, U_APPLIED] != g.u)  # the actuator clipped
    mask = {name: np.zeros(g.n, dtype=bool) for name in ("rfpt_step", "rfpt_step_timed",
                                                         "rfpt_start_from",
                                                         "rfpt_start_from_prev",
                                                         "rfpt_applied")}
    mask["rfpt_step"][call == CALL_STEP] = True
    mask["rfpt_step_timed"][call == CALL_TIMED] = True
    mask["rfpt_start_from"][after(CALL_START_FROM)] = True
    mask["rfpt_start_from_prev"][after(CALL_START_FROM_PREV)] = True
    mask["rfpt_applied"][changed[changed + 1 < g.n] + 1] = True
    return mask


def test_vectors_exercise_every_entry_point(entry):
    sc, _, g = entry
    call = g.calls[:, CALL]
    n = int(round(sc.duration / sc.controller.dt))  # cycles per segment
    # two segments, each from rfpt_init: plain steps, then timed steps
    assert np.flatnonzero(g.calls[:, INIT]).tolist() == [0, int(np.argmax(call == CALL_TIMED))]
    assert set(np.unique(call)) == {CALL_STEP, CALL_TIMED, CALL_START_FROM,
                                    CALL_START_FROM_PREV}
    # a start_from in each segment (the timed one: with u_prev), from the PID's output
    starts = np.flatnonzero(np.isin(call, STARTS))
    assert call[starts].tolist() == [CALL_START_FROM, CALL_START_FROM_PREV]
    assert np.array_equal(g.u[starts], g.calls[starts, U_NOW])
    assert np.isnan(g.calls[starts[0], U_PREV]) and np.isfinite(g.calls[starts[1], U_PREV])
    assert g.calls[starts[1], U_PREV] != g.calls[starts[1], U_NOW]
    assert np.all(np.isnan(g.calls[call != CALL_START_FROM_PREV, U_PREV]))
    assert np.all(np.abs(g.u[starts] - g.u[starts - 1]) > 1.0)
    assert np.all(np.isnan(g.inputs[starts, 2]))  # ddq unknown: the model's acceleration
    # jittered spacings (the scenario's +-0.1 ms) and two missed cycles (about 2 dt)
    sp = g.calls[call == CALL_TIMED, SPACING]
    dt = sc.controller.dt
    assert np.all(sp > 0)
    assert np.std(sp[sp < 1.5 * dt]) > 0.3 * sc.timing.jitter_scale
    assert np.sum(sp > 1.5 * dt) == 2 and np.all(np.abs(sp[sp > 1.5 * dt] - 2 * dt) < 3e-4)
    assert np.all(np.isnan(g.calls[call != CALL_TIMED, SPACING]))
    # the actuator saturates, and rfpt_applied follows every call with the clipped input
    assert np.all(np.isfinite(g.calls[:, U_APPLIED]))
    assert np.all(np.abs(g.calls[:, U_APPLIED]) <= sc.actuator.u_max)
    assert np.sum(g.calls[:, U_APPLIED] != g.u) > 200
    assert g.n == 2 * n - 2 * (int(0.5 * n) - int(0.4 * n)) - 2
    assert np.all(np.isfinite(g.u))


def test_recorded_calls_replay_python_from_the_files(entry):
    """The calls alone (golden.npz, and vectors.bin as the target reads it) give the outputs:
    the vectors are self-contained."""
    sc, folder, g = entry
    cfg = sc.controller
    np.testing.assert_array_equal(replay_calls(cfg, g), g.u)
    raw = (folder / "vectors.bin").read_bytes()
    head = struct.unpack("<16d", raw[:128])
    assert head[:4] == (float(0x52465054), 3.0, float(g.n), 15.0)
    rows = np.frombuffer(raw[128:], dtype="<f8").reshape(g.n, 15)
    np.testing.assert_array_equal(rows[:, :6], g.inputs)
    np.testing.assert_array_equal(rows[:, 6], g.u)
    np.testing.assert_array_equal(rows[:, 8], g.fault)
    np.testing.assert_array_equal(rows[:, 9:], g.calls)  # NaN where no argument: equal_nan


def test_anti_windup_is_what_rfpt_applied_does(entry):
    """Without rfpt_applied the Python controller gives other outputs: the notifications
    matter (the saturating actuator), and C honours every one of them."""
    sc, _, g = entry
    plain = dataclasses.replace(sc.controller, anti_windup=False)
    assert not np.array_equal(replay_calls(plain, g), g.u)


def test_host_double_replays_every_entry_point_bit_equal(entry, libs):
    _, _, g = entry
    out = libs["double"].replay(g.inputs, g.drive, g.calls)
    np.testing.assert_array_equal(out.u, g.u)
    np.testing.assert_array_equal(out.fault, g.fault)
    np.testing.assert_array_equal(out.ddq_def, g.ddq_def)
    if g.drive is not None:  # the motor: the PWM duty of eq. 34 too
        assert np.any(g.pwm > 0) and np.any(g.pwm < 0)
        np.testing.assert_array_equal(out.pwm, g.pwm)


def test_host_float_within_tolerance(entry, libs):
    _, _, g = entry
    out = libs["float"].replay(g.inputs, g.drive, g.calls)
    err = relative_errors(g.u, out.u, g.full_scale)
    assert 1e-7 < err.max() <= TOLERANCE_FLOAT
    for rows in _kinds(g).values():
        assert err[rows].max() <= TOLERANCE_FLOAT
    if g.drive is not None:
        assert np.max(np.abs(out.pwm - g.pwm)) <= PWM_TOLERANCE_FLOAT


@pytest.mark.parametrize("drop", ["rfpt_applied", "rfpt_step_timed", "rfpt_start_from",
                                  "rfpt_start_from_prev"])
def test_replay_fails_without_the_entry_point(entry, libs, drop):
    """Replace one entry point by what a caller without it would do: the replay no longer
    matches (the vectors would catch a C entry point that did nothing)."""
    _, _, g = entry
    calls = g.calls.copy()
    if drop == "rfpt_applied":
        calls[:, U_APPLIED] = math.nan  # no notification
    elif drop == "rfpt_step_timed":
        calls[calls[:, CALL] == CALL_TIMED, CALL] = CALL_STEP  # the nominal dt
    elif drop == "rfpt_start_from":
        calls[calls[:, CALL] == CALL_START_FROM, CALL] = CALL_STEP  # a cold step instead
    else:  # rfpt_start_from without the previous output
        calls[calls[:, CALL] == CALL_START_FROM_PREV, CALL] = CALL_START_FROM
    out = libs["double"].replay(g.inputs, g.drive, calls)
    err = relative_errors(g.u, out.u, g.full_scale)
    assert err.max() > TOLERANCE_DOUBLE


@pytest.mark.parametrize("column, factor", [(U_NOW, 1 + 1e-9), (U_APPLIED, 1 + 1e-9),
                                            (SPACING, 1 + 1e-9), (U_PREV, 1 + 1e-9)])
def test_replay_is_bit_sensitive_to_each_argument(entry, libs, column, factor):
    """One argument of rfpt_start_from, rfpt_applied, rfpt_step_timed or rfpt_start_from_prev
    off by 1e-9: the double replay is no longer bit-equal after it."""
    _, _, g = entry
    calls = g.calls.copy()
    calls[:, column] *= factor
    out = libs["double"].replay(g.inputs, g.drive, calls)
    first = int(np.flatnonzero(np.isfinite(g.calls[:, column]))[0])
    assert not np.array_equal(out.u[first + 1:], g.u[first + 1:])


@pytest.mark.parametrize("index, factor", [(P_JOINTS + PJ_FILTER_ACC, 1 + 1e-6),
                                           (P_K_C, 1.001)])
def test_replay_fails_when_c_parameters_differ_for_each_entry_point(entry, tmp_path, index,
                                                                     factor):
    _, _, g = entry
    p = g.params.copy()
    p[index] *= factor
    header = tmp_path / HEADER_NAME
    header.write_text(render_c_header(p, source="tampered"))
    out = HostController(build_host_library(header, "double", tmp_path)).replay(
        g.inputs, g.drive, g.calls)
    err = relative_errors(g.u, out.u, g.full_scale)
    for name, rows in _kinds(g).items():
        assert err[rows].max() > TOLERANCE_DOUBLE, name


def test_entry_points_need_an_rfpt_controller_on_a_builtin_plant():
    sc = load_scenario(str(SCENARIO))
    pid = dataclasses.replace(sc, controller=PIDConfig())
    with pytest.raises(ValueError, match="controller.kind must be an RFPT or CTC"):
        record_entry_points(pid)
    measured = sc.with_overrides({"controller.derivatives": "measured"})
    with pytest.raises(ValueError, match="controller.derivatives must be 'backward_difference'"):
        record_entry_points(measured)
    with pytest.raises(ValueError, match="cycles must be an integer >= 40"):
        record_entry_points(sc, cycles=10)


def test_vectors_without_calls_stay_version_2(entry, libs, tmp_path):
    """Vectors without calls are written as before (version 2, 9 columns) and read back
    without calls; the host replays them with rfpt_step every cycle."""
    sc, _, g = entry
    plain = dataclasses.replace(g.head(50), calls=None)
    save_golden(plain, tmp_path)
    raw = (tmp_path / "vectors.bin").read_bytes()
    assert struct.unpack("<4d", raw[:32]) == (float(0x52465054), 2.0, 50.0, 9.0)
    assert len(raw) == 8 * (16 + 50 * 9)
    back = load_golden(tmp_path / "golden.npz")
    assert back.calls is None
    # rfpt_step every cycle, no rfpt_applied: Python's plain steps on the same inputs
    steps = np.full((50, len(CALL_COLUMNS)), math.nan)
    steps[:, CALL], steps[:, INIT] = CALL_STEP, 0.0
    expected = replay_calls(sc.controller, dataclasses.replace(back, calls=steps))
    out = libs["double"].replay(back.inputs, back.drive, back.calls)
    np.testing.assert_array_equal(out.u, expected)
    if np.any(g.calls[:50, U_APPLIED] != g.u[:50]):  # clipped early (van der Pol): it mattered
        assert not np.array_equal(expected, g.u[:50])


def test_cli_export_c_entry_points(tmp_path, capsys):
    from rfpt.cli import main as cli_main

    out = tmp_path / "e"
    assert cli_main(["export", "c", str(SCENARIO), "--out", str(out), "--entry-points",
                     "--cycles", "100"]) == 0
    g = load_golden(out / "golden.npz")
    assert g.n == 2 * (100 - 10) - 2 and np.sum(np.isin(g.calls[:, CALL], STARTS)) == 2
    lib = HostController(build_host_library(out / HEADER_NAME, "double", tmp_path))
    np.testing.assert_array_equal(lib.replay(g.inputs, g.drive, g.calls).u, g.u)
    assert cli_main(["export", "c", str(SCENARIO), "--out", str(tmp_path / "f"),
                     "--entry-points", "--cycles", "10"]) == 2
    assert "cycles must be an integer >= 40, got 10" in capsys.readouterr().err


def test_golden_vectors_of_a_run_the_step_alone_does_not_make_is_one_line(tmp_path, capsys):
    """`rfpt export c --golden` (plain vectors, no --entry-points) of the entry-point scenario:
    its run feeds the saturation back (anti_windup under a +-600 N actuator), which the
    vectors' rows do not carry, so the golden check's replay differs; a one-line error naming
    --golden and the first cycle, exit 2, nothing written."""
    from rfpt.cli import main

    path = firmware_dir() / "scenarios" / "entry_points_vdp.toml"
    out = tmp_path / "out"
    assert main(["export", "c", str(path), "--out", str(out), "--golden"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("rfpt: error: --golden must be a run that the per-step "
                             "controller replays bit for bit"), err
    assert re.search(r"got 'cycle \d+: -?\d+\.\d+(e[+-]\d+)? != -?\d+\.\d+(e[+-]\d+)?'$",
                     err[0]), err
    assert not out.exists()
    # with --entry-points the same scenario records its calls and replays (the header's config)
    assert main(["export", "c", str(path), "--out", str(out), "--entry-points",
                 "--cycles", "400"]) == 0
