"""The 6-joint URDF arm end to end: MuJoCo plant, perturbed Pinocchio model, RFPT
(docs/robots.md §4)."""

from __future__ import annotations

import numpy as np

from rfpt.experiments import scenario_from_dict
from rfpt.robots import MujocoPlant, PinocchioModel, asset_path, load_robot_scenario


def _ctc_of(sc):
    """The scenario with CTC (the same model and prescription, no adaptation)."""
    doc = dict(sc.source)
    c = doc["controller"]
    doc["controller"] = {"kind": "ctc", **{k: c[k] for k in ("lambda", "order", "dt", "model")
                                          if k in c}}
    return scenario_from_dict(doc, sc.base_dir)


def test_arm6_models_agree_with_gravity():
    pin_model = PinocchioModel(asset_path("arm6.urdf"))
    mj = MujocoPlant(asset_path("arm6.urdf"))
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, dq, tau = rng.normal(size=6), rng.normal(size=6), rng.normal(size=6)
        ddq = pin_model.forward_dynamics(q, dq, tau)
        assert np.max(np.abs(mj.acceleration(q, dq, tau) - ddq)) < 1e-9 * np.max(np.abs(ddq))
        assert np.max(np.abs(mj.mass_matrix(q) - pin_model.mass_matrix(q))) < 1e-12
    bent = np.array([0.0, 0.5, -0.5, 0.0, 0.3, 0.0])  # gravity acts once the arm leans
    assert abs(pin_model.inverse_dynamics(bent, np.zeros(6), np.zeros(6))[1]) > 1.0


def test_arm6_scenario_rfpt_beats_ctc_on_every_joint():
    sc = load_robot_scenario("arm6_mujoco_pinocchio")
    rfpt = sc.simulate(duration=2.0)
    ctc = _ctc_of(sc).simulate(duration=2.0)
    assert not rfpt.diverged and not ctc.diverged
    assert rfpt.q.shape == (2000, 6)
    assert np.all(3.0 * rfpt.steady_state_max_error < ctc.steady_state_max_error)
    assert np.max(rfpt.steady_state_max_error[:5]) < 5e-3


def test_arm6_convergence_analysis_predicts_the_exact_delay_failure(tmp_path, monkeypatch):
    from rfpt.cli import main

    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory

    assert main(["analyze", "convergence", "--scenario", "arm6_mujoco_pinocchio", "--out",
                 str(tmp_path / "out")]) == 0  # --out may not hold the working directory
    c = __import__("json").loads((tmp_path / "out" / "convergence.json").read_text())
    assert c["share_rho_ge_1"] == 1.0 and c["a_c_range"][1] < 9e-6  # the scenario's A_c
    sc = load_robot_scenario("arm6_mujoco_pinocchio")
    # the unfiltered iteration the analysis is for
    sc = sc.with_overrides({"controller.variant": "exact_delay", "sensor.noise_sigma": 0.0})
    bad = sc.simulate(duration=2.0)
    assert bad.diverged or np.max(bad.max_error) > 1.0
    # well inside the recommended range
    good = sc.with_overrides({"controller.a_c": 0.4 * c["a_c_range"][1]}).simulate(duration=2.0)
    assert not good.diverged and np.max(good.steady_state_max_error) < 0.02
