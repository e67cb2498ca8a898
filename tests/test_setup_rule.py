"""Realistic defaults (docs/robots.md §5): the
noise-propagation equation against the linear loop's impulse response and against the compiled
closed loop on the UR5 of example-robot-data (MuJoCo plant, perturbed Pinocchio model), the
shipped UR5 and Panda scenarios hold the rule's picks and their must-show numbers on a shortened
run, `rfpt setup` writes a scenario that reads, `rfpt run` warns when a run saturates."""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

from rfpt.calibrate import _noise_loop as N  # noqa: E402
from rfpt.calibrate import _setup as S  # noqa: E402
from rfpt.experiments import load_scenario, scenario_from_dict  # noqa: E402
from rfpt.experiments._scenario import SCENARIO_DIR  # noqa: E402

SHORT = 4.0
"""Simulated seconds of the shortened runs (the full numbers: docs/robots.md)."""


def _ctc_of(sc, lambda_):
    """The scenario with CTC: the same model, the rule's Lambda, no adaptation."""
    doc = dict(sc.source)
    c = doc["controller"]
    doc["controller"] = {"kind": "ctc", "lambda": list(lambda_),
                         **{k: c[k] for k in ("order", "dt", "model") if k in c}}
    return scenario_from_dict(doc, sc.base_dir)


# --- the equation --------------------------------------------------------------------------
@pytest.mark.parametrize("loop", [
    S.JointLoop("double_compartment_aligned", 16.0, 1e-3, 5e-3),
    S.JointLoop("double_compartment", 24.0, 3e-3, 2e-3),
    S.JointLoop("lowpass_delay", 10.0, 1e-3, 12e-3),
    S.JointLoop("exact_delay", 16.0, 1e-3, 1e-3, adaptive=False),
])
def test_lyapunov_equals_the_impulse_response_energy(loop):
    s_x, s_q = S.noise_gains(loop)
    h = N.impulse_response(loop)
    assert math.isclose(s_x, math.sqrt(np.sum(h[:, 0, 0] ** 2)), rel_tol=1e-6)
    assert math.isclose(s_q, math.sqrt(np.sum(h[:, 2, 0] ** 2)), rel_tol=1e-6)


def test_filters_trade_noise_for_lag():
    """tau_acc quiets the deformed acceleration by orders of magnitude (what the UR5 needs);
    the paper's variant and the aligned one filter noise alike (their difference is the
    reference's lag); the unfiltered exact delay fails the rule's stability test."""
    dc1 = S.noise_gains(S.JointLoop("double_compartment_aligned", 16.0, 1e-3, 1e-3))[0]
    dc5 = S.noise_gains(S.JointLoop("double_compartment_aligned", 16.0, 1e-3, 5e-3))[0]
    paper = S.noise_gains(S.JointLoop("double_compartment", 16.0, 1e-3, 5e-3))[0]
    assert dc1 > 10 * dc5 and math.isclose(paper, dc5, rel_tol=1e-6)
    assert S.spectral_radius(S.JointLoop("exact_delay", 16.0, 1e-3, 1e-3),
                             1.0 / (1.0 - S.MODEL_ERROR)) > 1.0


def test_unmodelled_friction_enters_the_predicted_error():
    """A friction that flips with the reference's velocity is an acceleration disturbance of
    the linear loop: more predicted error than without, none when it is zero."""
    t = np.arange(6000) * 1e-3
    q = 0.3 * np.sin(2.0 * t)
    dq, ddq = 0.6 * np.cos(2.0 * t), -1.2 * np.sin(2.0 * t)
    zero = np.zeros_like(t)
    friction = -20.0 * np.sign(dq)  # rad/s^2
    for loop in (S.JointLoop("double_compartment_aligned", 24.0, 3e-3, 3e-3),
                 S.JointLoop("exact_delay", 24.0, 1e-3, 1e-3, 1e-3, 3, 0.0, adaptive=False)):
        plain = N.reference_error(loop, N.ReferenceInputs(q, dq, ddq, zero), 0.3)
        assert N.reference_error(loop, N.ReferenceInputs(q, dq, ddq, zero, zero), 0.3) == plain
        with_f = N.reference_error(loop, N.ReferenceInputs(q, dq, ddq, zero, friction), 0.3)
        assert with_f > 1.5 * plain


@pytest.mark.parametrize(("rho", "tol"), [(0.0, 0.05), (0.5, 0.05), (0.95, 0.05),
                                        (0.996, 0.15)])
def test_rice_peak_is_the_expected_peak_of_a_gaussian_sequence(rho, tol):
    """``peak_factor`` (Rice's formula, sampled) against the mean peak of ``|w|`` over 5000
    samples of seeded AR(1) sequences of that lag-one correlation (within 5 %; 15 % for a slow
    sequence, rho -> 1, where crossings are few and the level crossed once on average sits
    above the mean peak); ``peak_level`` with a moving mean against the same."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(3)
    e = rng.standard_normal((300, 7000))
    w = lfilter([math.sqrt(1.0 - rho * rho)], [1.0, -rho], e, axis=1)[:, 2000:]
    mc = float(np.mean(np.max(np.abs(w), axis=1)))
    k = N.peak_factor(rho, w.shape[1])
    assert abs(k - mc) <= tol * mc
    assert math.isclose(N.peak_level(np.zeros(w.shape[1]), 1.0, rho), k, rel_tol=1e-9)
    m = 3.0 * np.sin(np.linspace(0.0, 6.0, w.shape[1]))
    moving = float(np.mean(np.max(np.abs(m + w), axis=1)))
    assert abs(N.peak_level(m, 1.0, rho) - moving) <= tol * moving


def test_rfpt_position_noise_floor_is_set_by_tau_acc_not_lambda():
    """Why the Kinova's base joint stays short of 3x CTC (docs/robots.md §5, "The Kinova's
    base joint"): RFPT's noise-driven position s_q is set by tau_acc (the acceleration loop
    follows eq. 32b's estimate of the noisy samples), about the same for every Lambda of the
    grid, and stays above CTC's own at Lambda = 24 even at the quietest tau_acc."""
    def s_q(lam, tau_acc):
        return S.noise_gains(S.JointLoop("double_compartment_aligned", lam, 3e-3, tau_acc))[1]

    at_1ms = [s_q(lam, 1e-3) for lam in S.LAMBDAS]
    assert min(at_1ms) > 0.5 and max(at_1ms) < 1.1 * min(at_1ms)
    ctc = S.noise_gains(S.JointLoop("exact_delay", 24.0, 1e-3, 1e-3, adaptive=False,
                                    gain=0.0))[1]
    assert ctc < s_q(24.0, max(S.TAU_ACCS)) < s_q(24.0, 3e-3) < s_q(24.0, 1e-3)
    assert min(at_1ms) > 2.0 * ctc


# --- the shipped arms ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def ur5():
    sc = load_scenario("ur5_waypoints")
    return sc, S.setup_rule(sc)


def test_the_rule_reads_the_plants_friction_the_model_leaves_out(ur5):
    sc, _ = ur5
    plant, model = sc.dynamics
    coulomb, viscous = S.unmodelled_friction(sc)
    assert np.array_equal(coulomb, plant.model.dof_frictionloss)
    assert np.allclose(viscous, plant.model.dof_damping - model.damping)
    assert np.any(coulomb > 0.0) or np.any(viscous != 0.0)  # the UR5 plant has friction


def _shipped_values(name):
    doc = tomllib.loads((SCENARIO_DIR / f"{name}.toml").read_text())
    c = doc["controller"]
    n = len(doc["plant"]["torque_limit"])
    per = {k: (c[k] if isinstance(c[k], list) else [c[k]] * n)
           for k in ("lambda", "tau", "tau_acc")}
    return c["variant"], per, doc["plant"]["torque_limit"]


@pytest.mark.parametrize("name", ["ur5_waypoints", "panda_waypoints"])
def test_shipped_scenarios_hold_the_rules_picks(name, ur5):
    sc, picked = ur5 if name == "ur5_waypoints" else (load_scenario(name), None)
    picked = picked or S.setup_rule(sc)
    variant, per, limit = _shipped_values(name)
    assert variant == picked.variant
    assert per["lambda"] == picked.lambda_ and per["tau"] == picked.tau
    assert per["tau_acc"] == picked.tau_acc
    assert limit == picked.torque_limit  # the URDF's effort limits
    assert max(r / lim for r, lim in zip(picked.predicted_rms, limit, strict=True)) \
        <= S.TORQUE_SHARE * S.DESIGN_MARGIN + 1e-12
    assert all(picked.reference_peak[j] < picked.predicted_peak[j]
               <= S.PEAK_TORQUE_SHARE * limit[j] for j in range(len(limit)))


def test_ur5_prediction_beside_measurement_and_must_show(ur5):
    """The noise-propagation equation against the compiled loop (MuJoCo plant, Pinocchio
    model, the rule's picks), and the shortened run's must-show numbers."""
    sc, picked = ur5
    m = S.measure(sc, SHORT)
    assert not m["diverged"]
    ratio = np.array(m["noise_rms"]) / np.array(picked.predicted_noise_rms)
    assert np.all((ratio > 0.6) & (ratio < 1.5)), ratio
    peak = np.array(m["peak"]) / np.array(picked.predicted_peak)  # 4 s of the 10 s predicted
    print("UR5 peak measured / predicted", np.round(peak, 2))
    assert np.all((peak > 0.6) & (peak < 1.3)), peak
    limit = np.array(picked.torque_limit)
    assert np.all(np.array(m["rms"]) <= S.TORQUE_SHARE * limit)
    assert m["saturated_share"] <= 0.01
    ctc = _ctc_of(sc, picked.lambda_).simulate(duration=SHORT)
    assert not ctc.diverged
    assert np.all(5.0 * np.array(m["steady_state_max_error"]) < ctc.steady_state_max_error)


def test_panda_shortened_must_show():
    sc = load_scenario("panda_waypoints")
    assert sc.n_joints == 7  # the fingers locked
    variant, per, limit = _shipped_values("panda_waypoints")
    m = S.measure(sc, SHORT)
    assert not m["diverged"]
    assert np.all(np.array(m["rms"]) <= S.TORQUE_SHARE * np.array(limit))
    assert m["saturated_share"] <= 0.01
    ctc = _ctc_of(sc, per["lambda"]).simulate(duration=SHORT)
    assert np.all(5.0 * np.array(m["steady_state_max_error"]) < ctc.steady_state_max_error)


def test_ur5_toppra_path_respects_the_torque_limits_in_the_plant(ur5):
    """A toppra path (velocity, acceleration and the model's torque limits) on the UR5 with the
    rule's picks: no saturated cycle in the MuJoCo plant; per-joint error reported."""
    import dataclasses

    from rfpt.trajectories import JointPath

    sc, picked = ur5
    model = sc.dynamics[1]
    limit = np.array(picked.torque_limit)
    points = tomllib.loads((SCENARIO_DIR / "ur5_waypoints.toml").read_text())[
        "trajectory"]["waypoints"][:3]
    path = JointPath(points, [1.5] * 6, [4.0] * 6, max_torque=list(0.5 * limit),
                     inverse_dynamics=model.inverse_dynamics)
    t = np.arange(0.0, path.duration, 1e-3)
    q, dq, ddq = path.sample(t)
    need = np.array([model.inverse_dynamics(*x) for x in zip(q, dq, ddq, strict=True)])
    assert np.all(np.abs(need).max(axis=0) <= 0.5 * limit * 1.02)  # toppra's own limit
    run = dataclasses.replace(sc, trajectory=path).simulate(duration=path.duration + 0.5)
    assert not run.diverged
    assert S.saturated_share(run.u_command, limit) == 0.0
    err = run.max_error
    print("toppra path on the UR5:", f"{path.duration:.2f} s,", "max |e| per joint",
          np.array2string(err, precision=6), "steady state",
          np.array2string(run.steady_state_max_error, precision=6))
    assert np.all(err < 0.01)


# --- the commands --------------------------------------------------------------------------
def test_set_keys_keeps_comments_and_replaces_values():
    text = ('name = "x"\n[plant]\nkind = "mujoco"  # the engine\n[controller]\n'
            'tau = 0.001  # s\nlambda = [1.0,\n  2.0]\n# a comment\n[sensor]\nnoise_sigma = 1e-4\n')
    out = S.set_keys(text, "controller", {"tau": [0.002, 0.003], "lambda": 5.0,
                                          "tau_acc": 0.004}, "note")
    doc = tomllib.loads(out)
    assert doc["controller"] == {"tau": [0.002, 0.003], "lambda": 5.0, "tau_acc": 0.004}
    assert "# the engine" in out and "# a comment" in out and doc["sensor"]["noise_sigma"] == 1e-4
    with pytest.raises(ValueError, match="guards"):
        S.set_keys(text, "guards", {"x": 1.0}, "note")
    picked = S.SetupResult("lowpass_delay", [6.0], [1e-3], [2e-3], [10.0], [1.0], [2.0],
                           [2.2], [1e-4], [1e-3], 1e-4)
    mujoco = tomllib.loads(S.setup_text(picked, text))
    assert mujoco["plant"]["torque_limit"] == [10.0]
    assert mujoco["controller"]["variant"] == "lowpass_delay"
    pin = tomllib.loads(S.setup_text(picked, text.replace('"mujoco"', '"pinocchio"')))
    assert "torque_limit" not in pin["plant"]  # a Pinocchio plant takes none


def test_rfpt_setup_cli_bad_input(tmp_path, capsys):
    from rfpt.cli import main

    assert main(["setup", "vdp_double_compartment", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "controller" in err[0]
    assert main(["setup", "ur5_waypoints", "--measure", "-1", "--out",
                 str(tmp_path / "o")]) == 2
    assert "--measure" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_rfpt_setup_cli_writes_a_scenario(tmp_path, capsys, monkeypatch):
    """`rfpt setup` on a copy of the UR5 scenario with a tighter wrist: the written file reads,
    holds the picks, and the table prints the prediction beside the measured value."""
    from rfpt.cli import main

    text = (SCENARIO_DIR / "ur5_waypoints.toml").read_text()
    src = tmp_path / "ur5.toml"
    src.write_text(text.replace("duration = 10.0", "duration = 1.0"))
    assert main(["setup", str(src), "--measure", "0.5", "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    assert "noise rms pred" in out and "meas" in out and "setup rule" in out
    written = tmp_path / "o" / "ur5.toml"
    doc = tomllib.loads(written.read_text())
    info = json.loads((tmp_path / "o" / "setup.json").read_text())
    assert doc["controller"]["tau_acc"] == info["tau_acc"]
    assert "# rfpt setup" in written.read_text() and "# a 1.5 kg gripper" in written.read_text()
    assert load_scenario(str(written)).n_joints == 6
    assert len(info["measured"]["noise_rms"]) == 6


def test_rfpt_run_warns_when_a_run_saturates(tmp_path, capsys):
    from rfpt.cli import main

    text = (SCENARIO_DIR / "arm2_benchmark.toml").read_text()
    src = tmp_path / "tight.toml"
    src.write_text(text + "\n[actuator]\nu_min = -3.0\nu_max = 3.0\n"
                   if "[actuator]" not in text else text)
    assert main(["run", str(src), "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "saturate" in err
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert metrics["saturated_share"] > S.SATURATION_WARN_SHARE
