"""One-axis identification: the linear-in-parameters forms are the project's equations, the
models come back from logs the tests make, bad logs end in one line (exit 2), and the DC
motor of the shipped scenarios -- encoder, 8-bit PWM, jitter -- logged to CSV gives its
inertia, damping and Coulomb friction within 10 % and its jitter within 20 %."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from rfpt.cli import main
from rfpt.identify import (
    MODEL_COLUMNS,
    affine_friction_inverse,
    identify_axis,
    motor_pwm_inverse,
    regressor,
)
from rfpt.logs import Log, LogMapping, Topic, select
from rfpt.plants._vdp import van_der_pol_acceleration, van_der_pol_inverse


def test_the_regressors_are_the_projects_equations():
    rng = np.random.default_rng(0)
    q, dq, ddq = rng.standard_normal((3, 50))
    k, a, b1, b2, m = 150.0, 1.2, 1.5, 2.5, 1.5
    theta = np.array([m, k, b2 - b1 * a * a, b1])  # MODEL_COLUMNS["van_der_pol"]
    y = regressor("van_der_pol", q, dq, ddq) @ theta
    assert np.allclose(y, [van_der_pol_inverse(k, a, b1, b2, m, d2, d1, d0)
                           for d2, d1, d0 in zip(ddq, dq, q, strict=True)], rtol=1e-13)
    p = np.array([2.0, 0.3, 0.5, 0.1, 0.02])
    assert np.allclose(regressor("affine", q, dq, ddq) @ p[:4],
                       [affine_friction_inverse(d2, d1, d0, p) for d2, d1, d0 in
                        zip(ddq, dq, q, strict=True)], rtol=1e-13)
    p5 = np.array([2.9, 28.0, 7.0, 19.0, 0.01])
    assert np.allclose(regressor("dc_motor", q, dq, ddq) @ p5,
                       [motor_pwm_inverse(d2, d1, d0, p5) for d2, d1, d0 in
                        zip(ddq, dq, q, strict=True)], rtol=1e-13)
    # the motor's PWM form is the H-bridge motor of rfpt.plants (L = 0)
    from rfpt.plants._motor import (
        FIT0185,
        MP_BACK_EMF,
        MP_PWM_MAX,
        MP_RESISTANCE,
        MP_SUPPLY,
        MP_TORQUE_CONSTANT,
        derive_motor_parameters,
        motor_rhs,
    )

    mp = derive_motor_parameters(FIT0185, rotor_inertia=3e-6, spring_stiffness=0.3,
                                 spring_rest_angle=0.1).pack()
    g = mp[MP_TORQUE_CONSTANT] * mp[MP_SUPPLY] / (mp[MP_PWM_MAX] * mp[MP_RESISTANCE])
    el = mp[MP_TORQUE_CONSTANT] * mp[MP_BACK_EMF] / mp[MP_RESISTANCE]
    pars = derive_motor_parameters(FIT0185, rotor_inertia=3e-6, spring_stiffness=0.3,
                                   spring_rest_angle=0.1)
    th = np.array([pars.inertia, pars.viscous_friction + el, pars.coulomb_friction,
                   pars.spring_stiffness, -pars.spring_stiffness * 0.1]) / g
    for u, w, qq in ((100.0, 2.0, 0.3), (-40.0, -1.0, -0.2)):
        acc = motor_rhs(mp, False, qq, w, 0.0, u)[1]
        assert motor_pwm_inverse(acc, w, qq, th) == pytest.approx(u, rel=1e-9)


def _open_loop(kind: str, rhs, n: int = 20000, dt: float = 1e-3, seed: int = 0):
    """An open-loop run under a multisine with a zero-order hold (RK4, 4 sub-steps)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    f = np.array([0.3, 0.7, 1.3, 2.1])
    ph = rng.uniform(0, 2 * np.pi, f.size)
    u = np.sum(np.sin(2 * np.pi * f[:, None] * t + ph[:, None]), axis=0)
    x = np.zeros(2)
    q = np.empty(n)
    h = dt / 4
    for k in range(n):
        q[k] = x[0]
        for _ in range(4):
            k1 = rhs(x, u[k])
            k2 = rhs(x + 0.5 * h * k1, u[k])
            k3 = rhs(x + 0.5 * h * k2, u[k])
            k4 = rhs(x + h * k3, u[k])
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return t, q, u


def _log(t, q, u) -> Log:
    return Log({"": Topic("", "", np.arange(t.size, dtype=float), {"t": t, "q": q, "u": u})})


def test_affine_with_friction_and_offset_comes_back():
    m, d, c, o = 2.0, 0.8, 0.6, 0.3
    p = np.array([m, d, c, o, 0.02])
    t, q, u = _open_loop("affine", lambda x, uu: np.array(
        [x[1], (6.0 * uu - d * x[1] - c * math.tanh(x[1] / 0.02) - o - 20.0 * x[0]) / m]))
    # a spring the model does not have would bias it: log the force net of the spring
    sig = select(_log(t, q + 1e-5 * np.random.default_rng(1).standard_normal(t.size),
                      6.0 * u - 20.0 * q), LogMapping(q="q", u="u", stamps="t"))
    ident = identify_axis(sig, "affine")
    for name, true in zip(MODEL_COLUMNS["affine"], p[:4], strict=True):
        assert ident.physical[name]["value"] == pytest.approx(true, rel=0.03), name
    assert ident.holdout_nrmse < 0.02
    assert ident.noise.sigma == pytest.approx(1e-5, rel=0.1)


def test_van_der_pol_of_eq_31_comes_back():
    k, a, b1, b2, m = 150.0, 1.2, 1.5, 2.5, 1.5
    t, q, u = _open_loop("van_der_pol", lambda x, uu: np.array(
        [x[1], van_der_pol_acceleration(k, a, b1, b2, m, x[0], x[1], 60.0 * uu)]))
    sig = select(_log(t, q, 60.0 * u), LogMapping(q="q", u="u", stamps="t"))
    ident = identify_axis(sig, "van_der_pol")
    ph = {n: v["value"] for n, v in ident.physical.items()}
    for name, true in (("m", m), ("k", k), ("b1", b1), ("c1", b2 - b1 * a * a)):
        assert ph[name] == pytest.approx(true, rel=0.03), name
    # the scenario's equivalent (a, b2): the same eq. 31
    assert van_der_pol_inverse(ph["k"], ph["a"], ph["b1"], ph["b2"], ph["m"], 1.0, 0.5, 0.2) \
        == pytest.approx(van_der_pol_inverse(k, a, b1, b2, m, 1.0, 0.5, 0.2), rel=0.03)


def test_rank_deficient_log_names_the_parameters_exit_2(tmp_path, capsys):
    t = np.arange(5000) * 1e-3
    pd.DataFrame({"t": t, "q_measured": np.full(t.size, 0.25),
                  "u_applied": np.full(t.size, 3.0)}).to_csv(tmp_path / "still.csv",
                                                             index=False)
    out = tmp_path / "out"
    assert main(["identify", str(tmp_path / "still.csv"), "--model", "affine", "--out",
                 str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert "does not excite the affine model's parameter(s) m, d, c" in err
    assert not out.exists()


@pytest.fixture(scope="module")
def motor_csv(tmp_path_factory):
    """The shipped jittered, spring-loaded motor scenario (encoder, 8-bit PWM, timer jitter,
    latencies, missed cycles) logged to CSV as rfpt run writes it."""
    from rfpt.experiments import load_scenario

    sc = load_scenario("motor_double_compartment_spring_jitter")
    res = sc.simulate()
    path = tmp_path_factory.mktemp("motor") / "motor.csv"
    res.save(path)
    return path, sc


def test_dc_motor_from_its_csv_log(motor_csv, tmp_path, capsys):
    from rfpt.experiments import load_scenario
    from rfpt.plants._motor import MP_COULOMB, MP_INERTIA, MP_SPRING, MP_VISCOUS

    path, sc = motor_csv
    out = tmp_path / "id"
    assert main(["identify", str(path), "--model", "dc_motor", "--scenario",
                 "motor_double_compartment_spring_jitter", "--out", str(out)]) == 0
    doc = json.loads((out / "identification.json").read_text())
    ph = {k: v["value"] for k, v in doc["parameters"].items()}
    true = sc.plant.params
    assert ph["inertia"] == pytest.approx(true[MP_INERTIA], rel=0.10)
    assert ph["viscous_friction"] == pytest.approx(true[MP_VISCOUS], rel=0.10)
    assert ph["coulomb_friction"] == pytest.approx(true[MP_COULOMB], rel=0.10)
    assert ph["spring_stiffness"] == pytest.approx(true[MP_SPRING], rel=0.10)
    sigma_true = sc.timing.jitter_scale / math.sqrt(3.0)  # uniform on +-scale
    assert doc["timing"]["jitter_sigma"] == pytest.approx(sigma_true, rel=0.20)
    assert doc["timing"]["timing"]["jitter"] == "uniform"
    assert doc["noise"]["quantum"] == pytest.approx(2 * math.pi / 8384, rel=1e-9)
    assert doc["holdout"]["nrmse"] < 0.05
    ident = load_scenario(out / "identified.toml")  # the identified scenario validates
    assert ident.sensor.quantum == pytest.approx(2 * math.pi / 8384)
    assert ident.timing.jitter == "uniform"
    assert ident.plant.params[MP_INERTIA] == pytest.approx(ph["inertia"], rel=1e-9)
    assert ident.plant.params[MP_VISCOUS] == pytest.approx(max(ph["viscous_friction"], 0),
                                                           rel=1e-6)
    assert ident.plant.params[MP_COULOMB] == pytest.approx(ph["coulomb_friction"], rel=1e-6)
    assert "report.md" in {p.name for p in out.iterdir()}


def test_nan_rows_are_dropped_and_counted_in_the_report(motor_csv, tmp_path):
    path, _ = motor_csv
    df = pd.read_csv(path).iloc[:10000]  # 10 s are enough here
    df.loc[[500, 501, 7000], "q_measured"] = np.nan
    df.loc[[3000], "u_applied"] = np.nan
    df.to_csv(tmp_path / "gaps.csv", index=False, float_format="%.17g")
    out = tmp_path / "id"
    assert main(["identify", str(tmp_path / "gaps.csv"), "--model", "dc_motor", "--scenario",
                 "motor_double_compartment_spring_jitter", "--out", str(out)]) == 0
    doc = json.loads((out / "identification.json").read_text())
    assert doc["samples"] == {"rows": 10000, "dropped_nan_rows": 4}
    assert "(NaN rows dropped: 4)" in (out / "report.md").read_text()
    assert all(math.isfinite(v["value"]) for v in doc["parameters"].values())
