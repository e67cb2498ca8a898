"""``rfpt tune``, ``compare``, ``calibrate`` and ``faults`` on robot scenarios of the one schema:
the compiled closed-form arm (arm2_benchmark) and the Python-stepped MuJoCo arm with its
Pinocchio model (arm6_mujoco_pinocchio, shortened here to keep the tests fast)."""

from __future__ import annotations

import dataclasses
import json
import re
import tomllib

import numpy as np
import pytest

from rfpt.analysis._robot_convergence import rho_along_run
from rfpt.cli import main
from rfpt.controllers import Guards
from rfpt.experiments import load_scenario, scenario_from_dict
from rfpt.experiments._scenario import SCENARIO_DIR
from rfpt.faults._table import SEVERITIES
from rfpt.sim._batch import run_spec, simulate_batch
from rfpt.sim._loop import M_DIVERGED, M_N_FAULTS
from rfpt.tune import make_problem, search_space
from rfpt.tune._robots import draw_robot_plants

pytest.importorskip("mujoco")
pytest.importorskip("pinocchio")

FALSE_ALARM_SEEDS = list(range(1000, 1100))
"""100 healthy seeds, none of them a calibration seed (1..20)."""


def _copy(tmp_path, name: str, **replace: str):
    """A shipped scenario's text with top-level/table lines replaced (``key = value``)."""
    text = (SCENARIO_DIR / f"{name}.toml").read_text()
    for key, value in replace.items():
        text, n = re.subn(rf"(?m)^{key} = [^\n]*$", f"{key} = {value}", text, count=1)
        assert n == 1, key
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def arm6_short(tmp_path_factory):
    """arm6_mujoco_pinocchio, 2.5 s long."""
    return _copy(tmp_path_factory.mktemp("arm6"), "arm6_mujoco_pinocchio", duration="2.5")


def test_tune_arm2_single_objective_shared_parameters_and_rho_constraint(tmp_path):
    out = tmp_path / "tune"
    assert main(["tune", "arm2_benchmark", "--out", str(out), "--trials", "5",
                 "--storage", "memory", "--objective", "ss_max_error"]) == 0
    doc = json.loads((out / "result" / "tune.json").read_text())
    best = doc["best"]
    assert best is not None and doc["b_c"] == -1.0 and not doc["convergence"]["note"]
    # the worst joint's metric is the objective; each joint's held-out error is reported
    joints = doc["held_out"]["best"]["joints"]["steady_state_max_error"]["mean"]
    assert len(joints) == 2
    assert doc["held_out"]["best"]["steady_state_max_error"]["mean"] == pytest.approx(
        max(joints), rel=1e-12)
    # the tuned scenario is of the one schema: shared values broadcast to both joints
    tuned = load_scenario(out / "result" / "arm2_benchmark_tuned.toml")
    assert tuned.n_joints == 2
    p = best["params"]
    assert tuned.controller.lambda_ == pytest.approx(p["lambda"])
    assert tuned.controller.a_c * tuned.controller.k_c == pytest.approx(p["kc_ac"])
    # the constraint is rho(I + B_c K_c A_c H^-1 H~) along the run (docs/robots.md §2)
    sc = load_scenario("arm2_benchmark")
    res = sc.simulate(duration=1.0)
    h, hm = sc.mass_matrices()
    rho, _ = rho_along_run(res.q[::10], h, hm, 1.0, -1.0, p["kc_ac"])
    assert best["max_abs_g_prime"] == pytest.approx(float(rho.max()), rel=1e-9)
    assert best["max_abs_g_prime"] < 1.0


def test_tune_arm2_pareto_front_and_robust_draws(tmp_path):
    sc = load_scenario("arm2_benchmark")
    out = tmp_path / "tune"
    assert main(["tune", "arm2_benchmark", "--out", str(out), "--trials", "6", "--robust", "3",
                 "--objective", "ss_max_error,control_total_variation"]) == 0
    doc = json.loads((out / "result" / "tune.json").read_text())
    assert doc["training"]["robust"] == 3 and "pareto_front" in doc["files"]
    assert (out / "result" / "pareto_front.png").stat().st_size > 0
    assert len(doc["held_out"]["start"]["draws"]["joints"]["steady_state_max_error"]["max"]) == 2
    # the draws: seeded physical arms (every nonzero parameter within the spread)
    a = draw_robot_plants(sc, 3, 0, 0.3)
    b = draw_robot_plants(sc, 3, 0, 0.3)
    nominal = sc.plant.info["arm"].__dict__
    for (pa, _), (pb, _) in zip(a, b, strict=True):
        np.testing.assert_array_equal(pa.params, pb.params)
        drawn = pa.info["arm"].__dict__
        ratios = [drawn[k] / v for k, v in nominal.items() if v != 0]
        assert all(0.7 <= r <= 1.3 for r in ratios) and len(set(ratios)) > 1
    problem = make_problem(sc, search_space(sc.controller), ("ss_max_error",), robust=3)
    assert len(problem.plants) == 3 and problem.eigenvalues is not None


def test_tune_arm6_mujoco(tmp_path, arm6_short):
    out = tmp_path / "tune"
    assert main(["tune", str(arm6_short), "--out", str(out), "--trials", "2", "--robust", "1",
                 "--storage", "memory", "--objective", "ss_max_error",
                 "--range", "kc_ac=0.2:0.7"]) == 0
    doc = json.loads((out / "result" / "tune.json").read_text())
    assert doc["n_trials"] == 2 and doc["b_c"] == -1.0
    assert len(doc["held_out"]["start"]["joints"]["steady_state_max_error"]["mean"]) == 6
    if doc["best"] is not None:
        tuned = load_scenario(out / "result" / "arm6_mujoco_pinocchio_tuned.toml")
        assert tuned.n_joints == 6


@pytest.mark.parametrize("noise", ["0.0", "1.0e-4"])
def test_calibrate_then_faults_on_arm2(tmp_path, capsys, noise):
    """Calibrated on seeds 1..20: per-joint guards; every highest-severity fault on every
    joint flagged; no false alarm on 100 other healthy seeds."""
    src = _copy(tmp_path, "arm2_benchmark", noise_sigma=noise)
    cal = tmp_path / "cal"
    assert main(["calibrate", str(src), "--seeds", "20", "--out", str(cal)]) == 0
    guards = tomllib.loads((cal / "arm2_benchmark.toml").read_text())["controller"]["guards"]
    for name in ("max_jump", "max_deformation", "max_error", "u_limit"):
        assert isinstance(guards[name], list) and len(guards[name]) == 2, name
    js = json.loads((cal / "calibration.json").read_text())
    assert len(js["healthy_extremes"]["jump"]["joint_max"]) == 2
    sc = load_scenario(cal / "arm2_benchmark.toml")
    assert sc.controller.guards.active
    # a guard that never trips changes nothing: bit-identical on calibration seeds
    off = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, guards=Guards()))
    np.testing.assert_array_equal(
        simulate_batch([run_spec(sc, s) for s in (1, 2, 3)]).metrics_array,
        simulate_batch([run_spec(off, s) for s in (1, 2, 3)]).metrics_array)
    res = simulate_batch([run_spec(sc, s) for s in FALSE_ALARM_SEEDS])
    assert np.all(res.metrics_array[:, M_N_FAULTS] == 0)
    assert not np.any(res.metrics_array[:, M_DIVERGED])
    out = tmp_path / "faults"
    assert main(["faults", str(cal / "arm2_benchmark.toml"), "--out", str(out)]) == 0
    rows = json.loads((out / "faults.json").read_text())["rows"]
    top = {k: max(v[0]) for k, v in SEVERITIES.items()}
    worst = [r for r in rows if r["severity"] == top[r["fault"]]]
    assert {r["joint"] for r in worst} == {0, 1}
    assert len({r["fault"] for r in worst}) >= 6  # all kinds but encoder_counts, saturated
    for r in worst:
        assert r["output_finite"] and r["fault_flagged"], r
    report = (out / "report.md").read_text()
    assert "| fault | severity | joint |" in report
    assert f"Highest severities: {len(worst)} of {len(worst)} flagged" in report


def test_calibrate_then_faults_on_arm6_mujoco(tmp_path, arm6_short):
    cal = tmp_path / "cal"
    assert main(["calibrate", str(arm6_short), "--seeds", "1", "--out", str(cal)]) == 0
    sc = load_scenario(cal / "arm6_mujoco_pinocchio.toml")
    assert len(sc.controller.guards.max_jump) == 6
    out = tmp_path / "faults"
    assert main(["faults", str(cal / "arm6_mujoco_pinocchio.toml"), "--out", str(out),
                 "--joints", "5", "--kinds", "spike", "nonfinite", "--duration", "2.5",
                 "--start", "0.5"]) == 0
    rows = json.loads((out / "faults.json").read_text())["rows"]
    assert len(rows) == 6 and {r["joint"] for r in rows} == {5}
    assert all(r["output_finite"] for r in rows)
    assert [r["fault_flagged"] for r in rows if r["fault"] == "nonfinite"] == [True] * 3
    assert main(["faults", str(cal / "arm6_mujoco_pinocchio.toml"), "--out", str(out / "x"),
                 "--joints", "6"]) == 2


def test_compare_arm2_roster_per_joint(tmp_path):
    out = tmp_path / "cmp"
    names = "pid,ctc,slotine_li,rfpt_double_compartment"
    assert main(["compare", "--plant", "arm2_benchmark", "--quick", "--budget", "2",
                 "--controllers", names, "--out", str(out)]) == 0
    rows = json.loads((out / "comparison.json").read_text())["rows"]
    assert {r["controller"] for r in rows} == set(names.split(","))
    for r in rows:
        assert len(r["joints"]) == 2
        assert r["max_error"] == max(j["max_error"] for j in r["joints"])
    report = (out / "report.md").read_text()
    assert "| controller | joint |" in report and "| slotine_li | 1 |" in report
    by = {r["controller"]: r for r in rows if r["scenario"] == "cosine/noise_free"}
    # RFPT corrects the wrong model: far below computed torque with the same model
    assert by["rfpt_double_compartment"]["steady_state_max_error"] < \
        0.5 * by["ctc"]["steady_state_max_error"]
    assert main(["compare", "--plant", "arm2_benchmark", "--controllers", "smc",
                 "--out", str(tmp_path / "bad")]) == 2


def test_compare_arm6_mujoco(tmp_path, arm6_short):
    out = tmp_path / "cmp"
    assert main(["compare", "--plant", str(arm6_short), "--quick", "--budget", "1",
                 "--controllers", "ctc,rfpt_double_compartment_aligned",
                 "--out", str(out)]) == 0
    rows = json.loads((out / "comparison.json").read_text())["rows"]
    assert all(len(r["joints"]) == 6 for r in rows)
    report = (out / "report.md").read_text()
    assert "| ctc | 5 |" in report
    # slotine_li: in the roster where SlotineLiConfig takes the scenario, else a note
    doc = tomllib.loads(arm6_short.read_text())
    doc["controller"] = {"kind": "slotine_li", "lambda": 16.0, "dt": 0.001,
                         "model": doc["controller"]["model"]}
    try:
        scenario_from_dict(doc, arm6_short.parent)
        accepted = True
    except ValueError:
        accepted = False
    assert ("Note: slotine_li left out" in report) is not accepted


def test_compare_robot_needs_a_cosine_trajectory(tmp_path, capsys):
    text = (SCENARIO_DIR / "arm2_benchmark.toml").read_text()
    text = text[:text.index("[trajectory]")] + (
        '[trajectory]\nkind = "sine"\namplitude = [0.5, 0.5]\nomega = [6.0, 6.0]\n'
        + text[text.index("[sensor]"):])
    path = tmp_path / "arm2_sine.toml"
    path.write_text(text)
    assert main(["compare", "--plant", str(path), "--quick", "--out",
                 str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "compare" in err[0] and "cosine" in err[0]


def test_robust_draws_of_mujoco_and_pinocchio_bodies(tmp_path, arm6_short):
    """MuJoCo: each body's mass and inertia times one seeded factor within the spread;
    Pinocchio: a mass_scale per link; the inertia matrices move with them."""
    sc = load_scenario(arm6_short)
    mj = sc.dynamics[0]
    q = np.full(6, 0.3)
    draws = draw_robot_plants(sc, 2, 7, 0.3)
    again = draw_robot_plants(sc, 2, 7, 0.3)
    for (_, d), (_, e) in zip(draws, again, strict=True):
        f = d.model.body_mass[1:] / mj.model.body_mass[1:]
        assert np.all((f >= 0.7) & (f <= 1.3)) and np.ptp(f) > 0
        np.testing.assert_allclose(d.model.body_inertia[1:],
                                   mj.model.body_inertia[1:] * f[:, None], rtol=1e-14)
        np.testing.assert_array_equal(d.mass_matrix(q), e.mass_matrix(q))
        assert not np.allclose(d.mass_matrix(q), mj.mass_matrix(q))
    text = arm6_short.read_text().replace(
        'kind = "mujoco"\npath = "arm6.urdf"\nintegrator = "RK4"',
        'kind = "pinocchio"\nurdf = "arm6.urdf"')
    pin_path = tmp_path / "arm6_pinocchio.toml"
    pin_path.write_text(text)
    pin = load_scenario(pin_path)
    drawn = draw_robot_plants(pin, 1, 7, 0.3)[0][1]
    assert not np.allclose(drawn.mass_matrix(q), pin.dynamics[0].mass_matrix(q))
