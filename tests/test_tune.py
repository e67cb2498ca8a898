"""``rfpt tune``: optuna on a real SQLite study, resumed, shared by worker processes."""

from __future__ import annotations

import json
import math
import sqlite3

import numpy as np
import optuna
import pytest

from rfpt.cli import main
from rfpt.experiments import load_scenario
from rfpt.tune import (
    HELD_OUT_SEEDS,
    TRAINING_SEEDS,
    draw_mismatch,
    g_prime_margin,
    make_problem,
    pareto_mask,
    search_space,
    tune_scenario,
)

SCENARIO = "vdp_double_compartment_noisy"


def _trials(db, name=SCENARIO):
    study = optuna.load_study(study_name=name, storage=f"sqlite:///{db}")
    return study.get_trials()


def test_tune_60_trials_beats_paper_settings_on_held_out_seeds_and_resumes(tmp_path, capsys):
    out = tmp_path / "tuned"
    assert main(["tune", SCENARIO, "--out", str(out), "--trials", "60", "--seed", "0"]) == 0
    doc = json.loads((out / "result" / "tune.json").read_text())
    assert doc["n_trials"] == 60
    assert set(doc) >= {"n_trials", "best", "pareto"}
    assert set(doc["best"]) >= {"params", "values"}
    assert set(doc["best"]["params"]) == {"lambda", "kc_ac", "tau", "tau_acc"}
    # held-out seeds: none of them trained on
    assert not set(doc["held_out"]["seeds"]) & set(doc["training"]["seeds"])
    start = doc["held_out"]["start"]["steady_state_max_error"]
    best = doc["held_out"]["best"]["steady_state_max_error"]
    assert doc["start"]["params"] == {"lambda": 16.0, "kc_ac": pytest.approx(0.9),
                                      "tau": 1e-3, "tau_acc": 1e-3}  # the paper's settings
    assert best["max"] < min(start["per_seed"])  # every held-out seed better than any start
    assert doc["best"]["max_abs_g_prime"] < 1.0
    # the Pareto front: mutually non-dominated, sorted by the first objective
    front = np.array([p["values"] for p in doc["pareto"]])
    assert len(front) >= 2 and pareto_mask(front).all()
    assert np.all(np.diff(front[:, 0]) >= 0) and np.all(np.diff(front[:, 1]) <= 0)
    for f in ("pareto_front.png", "history.png", "importances.png"):
        assert (out / "result" / f).stat().st_size > 5000
    # the tuned scenario is a TOML `rfpt run` accepts, with the tuned values
    toml = out / "result" / f"{SCENARIO}_tuned.toml"
    sc = load_scenario(toml)
    p = doc["best"]["params"]
    assert sc.controller.lambda_ == pytest.approx(p["lambda"])
    assert sc.controller.k_c * sc.controller.a_c == pytest.approx(p["kc_ac"])
    assert sc.controller.tau_acc == pytest.approx(p["tau_acc"])
    assert main(["run", str(toml), "--out", str(tmp_path / "run"), "--format", "csv"]) == 0
    ran = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert ran["steady_state_max_error"] == pytest.approx(
        doc["held_out"]["best"]["steady_state_max_error"]["per_seed"][
            HELD_OUT_SEEDS.index(sc.seed)])

    # second invocation, same storage: resumes (the 60 trials are kept, not recomputed)
    before = {t.number: (t.datetime_complete, t.values, t.params) for t in _trials(
        out / "study.db")}
    assert main(["tune", SCENARIO, "--out", str(out), "--trials", "4", "--quiet"]) == 0
    after = _trials(out / "study.db")
    assert len(after) == 64
    assert {t.number: (t.datetime_complete, t.values, t.params) for t in after
            if t.number < 60} == before
    assert min(t.datetime_start for t in after if t.number >= 60) > max(
        v[0] for v in before.values())
    assert json.loads((out / "result" / "tune.json").read_text())["n_trials"] == 64
    with sqlite3.connect(out / "study.db") as db:  # a real database on disk
        assert db.execute("select count(*) from trials").fetchone()[0] == 64


def test_two_worker_processes_share_the_study(tmp_path):
    out = tmp_path / "w"
    assert main(["tune", SCENARIO, "--out", str(out), "--trials", "3", "--quiet"]) == 0
    assert main(["tune", SCENARIO, "--out", str(out), "--trials", "6", "--workers", "2",
                 "--quiet"]) == 0
    trials = _trials(out / "study.db")
    assert len(trials) == 9
    assert all(t.state == optuna.trial.TrialState.COMPLETE for t in trials)
    assert len({tuple(sorted(t.params.items())) for t in trials}) == 9  # no repeats


def test_seeded_and_reproducible(tmp_path):
    def run(seed, name):
        d = tune_scenario(SCENARIO, tmp_path / name, trials=12, storage=None, seed=seed,
                          log=lambda s: None)
        return [p["params"] for p in d["pareto"]], d["best"]

    a, b, c = run(3, "a"), run(3, "b"), run(4, "c")
    assert a == b
    assert a != c
    n = tune_scenario(SCENARIO, tmp_path / "n", trials=5, storage=None, sampler="nsga2",
                      log=lambda s: None)
    assert n["sampler"] == "nsga2" and n["n_trials"] == 5 and n["best"] is not None


def test_convergence_constraint_is_eq_21_and_infeasible_trials_are_not_run(tmp_path):
    # G' = 1 + B_c A_c (x* + K_c) F', B_c = -1, F' = m~/m = 1/1.5 (plant 1.5 kg, model 1 kg)
    k_c, slope, x = 1e5, 1 / 1.5, 150.0
    for kc_ac in (0.9, 2.9, 3.2):
        g = [1 - kc_ac / k_c * (k_c + s * x) * slope for s in (-1, 1)]
        assert g_prime_margin((slope, slope), k_c, (-x, x), kc_ac / k_c) == pytest.approx(
            max(abs(v) for v in g) - 1, abs=1e-12)
    sc = load_scenario(SCENARIO)
    pr = make_problem(sc, search_space(sc.controller), ("ss_max_error",))
    assert pr.b_c == -1.0 and pr.slope_range == pytest.approx((slope, slope), rel=1e-9)
    assert pr.seeds == list(TRAINING_SEEDS)
    d = tune_scenario(SCENARIO, tmp_path / "c", trials=14, storage=None, seed=1,
                      objectives="ss_max_error", ranges={"kc_ac": (2.0, 4.5)},
                      log=lambda s: None)
    assert d["objectives"] == ["ss_max_error"] and "pareto_front" not in d["files"]
    assert 0 < d["n_feasible"] < d["n_trials"]
    assert d["best"]["params"]["kc_ac"] < 3.0  # 1 - 1.5 * 2/3 * ... : |G'| < 1 needs < 3
    assert d["best"]["max_abs_g_prime"] < 1


def test_robust_draws_of_model_mismatch():
    sc = load_scenario(SCENARIO)
    pr = make_problem(sc, search_space(sc.controller), ("ss_max_error",), robust=4,
                      spread=0.3, seed=7)
    masses = [p.params[4] for p in pr.plants]  # van der Pol: k, a, b1, b2, m
    assert len(set(masses)) == 4 and all(1.05 <= m <= 1.95 for m in masses)
    assert pr.seeds == [1001, 1002, 1003, 1004]
    lo, hi = pr.slope_range  # F' = m~ / m over the nominal plant and the draws
    assert lo == pytest.approx(1 / max(masses + [1.5]), rel=1e-6)
    assert hi == pytest.approx(1 / min(masses + [1.5]), rel=1e-6)
    start = {r.name: r.start for r in pr.space}
    values, diverged = pr.evaluate(start)
    assert diverged == 0 and math.isfinite(values[0])
    held = pr.held_out(start)  # fresh draws, none of the training plants or seeds
    assert len(held["draws"]["steady_state_max_error"]["per_seed"]) == 4
    fresh = [p.params[4] for p in draw_mismatch(sc.plant, 4, 8, 0.3)]
    assert not set(fresh) & set(masses)


def test_pareto_mask():
    v = np.array([[1, 5], [2, 2], [3, 3], [5, 1], [1, 6], [2, 2]])
    assert pareto_mask(v).tolist() == [True, True, False, True, False, True]


@pytest.mark.parametrize("argv, fragment", [
    (["--objective", "settling_time"], "--objective must be one of"),
    (["--objective", "ss_max_error,ss_max_error"], "--objective must be names without"),
    (["--storage", "sqlite:////nonexistent-dir/sub/study.db"], "--storage: cannot open"),
    (["--storage", "notaurl"], "--storage must be a database URL"),
    (["--range", "tau=0.01:0.001"], "--range tau must be LOW <= HIGH"),
    (["--range", "gain=1:2"], "--range must be one of"),
    (["--trials", "-1"], "--trials must be an integer"),
    (["--workers", "2", "--storage", "memory"], "--workers must be 1 without"),
    (["--sampler", "grid"], "--sampler must be one of"),
    (["--spread", "1.5"], "--spread must be a finite number >= 0 and < 1"),
    (["--robust", "-1"], "--robust must be an integer in 0..10000"),
])
def test_bad_input_one_line_exit_2(tmp_path, capsys, argv, fragment):
    code = main(["tune", SCENARIO, "--out", str(tmp_path / "o"), "--trials", "2", *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("rfpt: error: ") and fragment in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()  # refused before anything was created


def test_resuming_another_problem_is_refused(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["tune", SCENARIO, "--out", str(out), "--trials", "1", "--quiet"]) == 0
    code = main(["tune", SCENARIO, "--out", str(out), "--trials", "1", "--objective",
                 "rms_error"])
    err = capsys.readouterr().err
    assert code == 2 and "--study-name" in err and len(err.strip().splitlines()) == 1


def test_a_plant_without_a_response_slope_is_tuned_without_the_constraint(tmp_path):
    # the DC motor with inductance has three states: no F' to measure, no constraint
    d = tune_scenario("motor_double_compartment", tmp_path / "m", trials=4, storage=None,
                      log=lambda s: None)
    assert d["convergence"]["slope_range"] is None
    assert "no convergence constraint" in d["convergence"]["note"]
    assert d["best"]["max_abs_g_prime"] is None and d["n_feasible"] == 4
    assert d["best"]["values"][0] <= d["start_values"][0]
    json.loads((tmp_path / "m" / "result" / "tune.json").read_text())  # strict JSON


def test_only_rfpt_scenarios(tmp_path, capsys):
    assert main(["tune", "vdp_ctc_noisy", "--out", str(tmp_path), "--trials", "1"]) == 2
    assert "controller.kind must be 'rfpt'" in capsys.readouterr().err
