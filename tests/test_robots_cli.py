"""``rfpt run`` / ``analyze convergence`` / ``reproduce arm`` on robot scenarios, and the
n-joint convergence condition (docs/robots.md §2)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rfpt.cli import main
from rfpt.controllers._common import D_DDQ_DEF, D_DDQ_DEF_USED, D_DDQ_DES, D_DDQ_REAL_USED
from rfpt.controllers._rfpt import projection_deformation
from rfpt.controllers._rfpt_config import SJ_SIZE, n_state
from rfpt.experiments import SCENARIO_DIR
from rfpt.robots import (
    JointRFPTConfig,
    contracting_gain_limit,
    contraction_matrix,
    model_error_gain_limit,
    spectral_radius,
)


def _iterate(jac, b, x_des, cfg, n_iter):
    """The compiled projection deformation on the static response f(x) = J x + b."""
    p = cfg.pack()
    s = np.zeros(n_state(2))
    idx = np.arange(2) * SJ_SIZE
    x = x_des.copy()
    dist = []
    x_star = np.linalg.solve(jac, x_des - b)
    for _ in range(n_iter):
        s[idx + D_DDQ_DEF_USED] = x
        s[idx + D_DDQ_REAL_USED] = jac @ x + b
        s[idx + D_DDQ_DES] = x_des
        projection_deformation(p, s, 2)
        x = s[idx + D_DDQ_DEF].copy()
        dist.append(np.linalg.norm(x - x_star))
    return np.array(dist)


def test_rho_predicts_the_contraction_of_the_projection_form():
    jac = np.array([[0.7, 0.2], [0.1, 0.5]])  # real eigenvalues: a monotone rate
    b = np.array([1.0, -2.0])
    x_des = np.array([3.0, 1.0])
    good = JointRFPTConfig(k_c=1e5, a_c=0.9e-5)
    rho = spectral_radius(contraction_matrix(jac, good.k_c, good.b_c, good.a_c))
    d = _iterate(jac, b, x_des, good, 40)
    assert rho < 1 and d[30] < 1e-5 * d[0]
    assert d[20] / d[10] == pytest.approx(rho ** 10, rel=0.05)  # the linearized rate
    c_max = contracting_gain_limit(np.linalg.eigvals(jac))
    bad = JointRFPTConfig(k_c=1e5, a_c=1.2 * c_max / 1e5)
    assert spectral_radius(contraction_matrix(jac, bad.k_c, bad.b_c, bad.a_c)) > 1
    d_bad = _iterate(jac, b, x_des, bad, 40)
    assert d_bad[-1] > d_bad[0]
    assert model_error_gain_limit(0.5) == pytest.approx(2 / 1.5, rel=1e-6)


def test_run_and_convergence_on_robot_scenarios(tmp_path, capsys):
    assert main(["run", "arm2_mujoco_pinocchio", "--out", str(tmp_path / "run")]) == 0
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert m["n_joints"] == 2 and len(m["joints"]) == 2 and not m["diverged"]
    worst = max(j["steady_state_max_error"] for j in m["joints"])
    assert m["steady_state_max_error"] == worst < 0.02
    assert main(["analyze", "convergence", "--scenario", "arm2_benchmark", "--out",
                 str(tmp_path / "conv")]) == 0
    c = json.loads((tmp_path / "conv" / "convergence.json").read_text())
    assert {"rho_min", "rho_max", "share_rho_ge_1", "a_c_range"} <= set(c)
    assert 0 < c["rho_min"] <= c["rho_max"] < 1 and c["share_rho_ge_1"] == 0.0
    assert c["a_c_range"][1] > c["a_c"]


def test_reproduce_arm_shape(tmp_path):
    assert main(["reproduce", "arm", "--out", str(tmp_path), "--duration", "2",
                 "--seeds", "1"]) == 0
    doc = json.loads((tmp_path / "metrics.json").read_text())
    kinds = {(c["controller"], c.get("variant"), c.get("deformation")) for c in doc["cases"]}
    assert len(kinds) == 9 and {k[0] for k in kinds} == {"rfpt", "ctc", "pid", "slotine_li"}
    for c in doc["cases"]:
        keys = {"controller", "noise_sigma", "seed", "max_error", "steady_state_max_error"}
        if c["controller"] == "rfpt":
            keys |= {"variant", "deformation"}
        assert set(c) == keys
        assert len(c["max_error"]) == 2
    assert {c["noise_sigma"] for c in doc["cases"]} == {0.0, 1e-4, 5e-4}
    for f in ("report.md", "tracking.png", "torques.png", "deformation.png", "rho.png"):
        assert (tmp_path / f).stat().st_size > 0


@pytest.mark.parametrize("edit, message", [
    ('urdf = "arm2.urdf"', 'urdf = "nope.urdf"'),
    ('{ link = "link1", inertia_scale', '{ link = "link7", inertia_scale'),
    ('kind = "pinocchio"\nurdf = "arm2.urdf"', 'kind = "pinocchio"\nurdf = "arm6.urdf"'),
])
def test_bad_robot_scenarios_exit_2(tmp_path, capsys, edit, message):
    text = (SCENARIO_DIR / "arm2_mujoco_pinocchio.toml").read_text()
    assert edit in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(edit, message))
    assert main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rfpt: error: controller.model")
