"""The per-joint model error from a recorded run (docs/robots.md §5, "The model error from a
recorded run"): ``rfpt.identify.estimate_model_error`` on a log of the UR5 of
example-robot-data whose torques are Pinocchio's inverse dynamics of the true URDF along a
smooth motion (positions with sigma = 1e-4 rad of seeded noise, 1 kHz, viscous friction the
model leaves out), against models whose error is known exactly; the setup rule's ranges from
it; ``rfpt setup --log`` and its bad input (one line naming the field, exit 2, nothing written).
No simulator: the log is what a real robot's would hold."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from rfpt.calibrate import _setup_model_error as ME  # noqa: E402
from rfpt.identify import _model_error as E  # noqa: E402
from rfpt.logs._mapping import mapping_from_dict, select  # noqa: E402
from rfpt.logs._readers import read_log  # noqa: E402

UR5 = "ur_description/urdf/ur5_robot.urdf"
"""Under example-robot-data's robots folder."""
SIGMA = 1e-4
FRICTION = np.array([2.0, 2.0, 1.5, 0.5, 0.5, 0.3])
"""Viscous friction of the logged 'robot' [N m s] (the model has none)."""


def _motion(t: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two sines per joint of incommensurate frequencies (0.3-0.9 Hz, +-0.4 rad)."""
    f1 = 0.3 + 0.07 * np.arange(n)
    f2 = 0.55 + 0.061 * np.arange(n)
    w1, w2 = 2 * np.pi * f1, 2 * np.pi * f2
    q = 0.25 * np.sin(w1 * t[:, None]) + 0.15 * np.sin(w2 * t[:, None] + 1.0)
    q[:, 1] -= 1.2  # the shoulder lifted: gravity on joints 2-4
    dq = 0.25 * w1 * np.cos(w1 * t[:, None]) + 0.15 * w2 * np.cos(w2 * t[:, None] + 1.0)
    ddq = -0.25 * w1**2 * np.sin(w1 * t[:, None]) - 0.15 * w2**2 * np.sin(w2 * t[:, None] + 1.0)
    return q, dq, ddq


@pytest.fixture(scope="module")
def log_csv(tmp_path_factory):
    """A 6 s log as `rfpt run` writes it (t, q_measured[j], u_applied[j])."""
    from rfpt.plants._pinocchio import PinocchioModel
    from rfpt.plants._urdf import example_robot_data_path

    urdf = str(example_robot_data_path(UR5))
    true = PinocchioModel(urdf)
    n = true.n_joints
    t = np.arange(0.0, 6.0, 1e-3)
    q, dq, ddq = _motion(t, n)
    tau = np.array([true.inverse_dynamics(*x) for x in zip(q, dq, ddq, strict=True)])
    tau += FRICTION * dq
    qm = q + np.random.default_rng(3).normal(0.0, SIGMA, q.shape)
    path = tmp_path_factory.mktemp("log") / "run.csv"
    header = ",".join(["t"] + [f"q_measured[{j}]" for j in range(n)]
                      + [f"u_applied[{j}]" for j in range(n)])
    np.savetxt(path, np.column_stack([t, qm, tau]), delimiter=",", header=header,
               comments="", fmt="%.17g")
    return path, urdf, n


def _signals(path):
    return select(read_log(path), mapping_from_dict({"q": "q_measured", "u": "u_applied",
                                                     "stamps": "t"}))


def test_scales_of_a_model_whose_error_is_known(log_csv):
    """A model with every link 25 % heavier: the plant needs exactly 0.8 of its inertia and
    bias torque.  A model with gravity 25 % strong: the same mass matrix, inertia scale 1."""
    from rfpt.plants._pinocchio import PinocchioModel

    path, urdf, n = log_csv
    sig = _signals(path)
    links = ["shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link",
             "wrist_2_link", "wrist_3_link"]
    heavy = PinocchioModel(urdf, [{"link": k, "mass_scale": 1.25} for k in links])
    est = E.estimate_model_error(sig, heavy, 1e-3)
    print("inertia", np.round(est.inertia_scale, 4), "se", np.round(est.inertia_se, 4))
    print("bias", np.round(est.bias_scale, 4), "se", np.round(est.bias_se, 4))
    assert np.allclose(est.inertia_scale, 0.8, atol=0.01)
    assert np.allclose(est.bias_scale[1:4], 0.8, atol=0.01)  # the joints gravity acts on
    for lo, hi in est.delta_range:  # the range holds the truth, at least +-RANGE_FLOOR
        assert lo < -0.2 < hi and hi - lo >= 2 * E.RANGE_FLOOR - 1e-12
    strong = PinocchioModel(urdf, gravity=[0.0, 0.0, -1.25 * 9.81])
    est2 = E.estimate_model_error(sig, strong, 1e-3)
    assert np.allclose(est2.inertia_scale, 1.0, atol=0.01)
    assert est2.bias_scale[1] == pytest.approx(0.8, abs=0.02)  # the shoulder: gravity alone
    ranges = ME.joint_ranges(est, n)
    assert ranges[0].delta[0] <= est.delta_range[0][0] and len(ranges[0].corners) == 4
    assert ME.joint_ranges(None, n) == [ME.DEFAULT_RANGE] * n
    j = ME.stability_responses(ranges)
    assert 1.0 in j and max(j) >= 1.0 / (1.0 + ranges[0].delta[0]) - 1e-12


def test_bad_logs_are_one_line_errors(log_csv, tmp_path):
    from rfpt.logs._log import LogError
    from rfpt.plants._pinocchio import PinocchioModel

    path, urdf, n = log_csv
    model = PinocchioModel(urdf)
    text = path.read_text().splitlines()
    head, rows = text[0], text[1:]
    cases = {
        "short": (head, rows[:1500], r"log: 1\.499 s is too short"),
        "nan": (head, rows[:100] + [rows[100].replace(rows[100].split(",")[3], "nan", 1)]
                + rows[101:], r"log: 1 of 6000 rows hold a NaN"),
    }
    for name, (h, body, msg) in cases.items():
        p = tmp_path / f"{name}.csv"
        p.write_text("\n".join([h] + body) + "\n")
        with pytest.raises(LogError, match=msg):
            E.estimate_model_error(_signals(p), model, 1e-3)
    five = select(read_log(path), mapping_from_dict(
        {"q": [f"q_measured[{j}]" for j in range(5)], "u": [f"u_applied[{j}]" for j in range(5)],
         "stamps": "t"}))
    with pytest.raises(LogError, match=r"log\.q: must have one column per joint of the model "
                                       r"\(6\), got 5"):
        E.estimate_model_error(five, model, 1e-3)
    still = _signals(path)  # a robot that never moved
    still.q[:] = still.q[0]
    with pytest.raises(LogError, match=r"log\.q\[0\]: the log does not excite joint 0's "
                                       r"inertia torque \(its RMS"):
        E.estimate_model_error(still, model, 1e-3)


def test_rfpt_setup_with_a_log(log_csv, tmp_path, capsys):
    """`rfpt setup --log`: the identified ranges in setup.json and printed; bad logs exit 2
    with one line and nothing written."""
    from rfpt.cli import main
    from rfpt.experiments._scenario import SCENARIO_DIR

    path, _, n = log_csv
    src = tmp_path / "ur5.toml"
    src.write_text((SCENARIO_DIR / "ur5_waypoints.toml").read_text()
                   .replace("duration = 10.0", "duration = 1.0"))
    out = tmp_path / "o"
    assert main(["setup", str(src), "--log", str(path), "--measure", "0",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "model error from" in printed and "inertia" in printed
    info = json.loads((out / "setup.json").read_text())
    me = info["model_error"]
    assert len(me["inertia_scale"]) == n and me["source"] == str(path)
    # the UR5 scenario's model carries a payload etc.: the logged robot is the bare URDF
    assert all(lo < s - 1.0 < hi for s, (lo, hi) in zip(me["inertia_scale"],
                                                        me["delta_range"], strict=True))
    short = tmp_path / "short.csv"
    lines = path.read_text().splitlines()
    short.write_text("\n".join(lines[:1001]) + "\n")
    bad = tmp_path / "bad"
    assert main(["setup", str(src), "--log", str(short), "--measure", "0",
                 "--out", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "1000 samples are too few to identify" in err[0]
    assert main(["setup", str(src), "--probe", "-1", "--out", str(bad)]) == 2
    assert "--probe" in capsys.readouterr().err
    assert not bad.exists()


def test_a_range_the_log_does_not_pin_down_stays_the_default():
    """A joint whose scale the log leaves uncertain (wider than +-MODEL_ERROR, or reaching a
    scale of 0) keeps +-MODEL_ERROR; a pinned-down one is rounded outwards to RANGE_STEP."""
    est = E.ModelErrorEstimate(
        inertia_scale=[0.874, 1.07], inertia_se=[0.003, 0.53], bias_scale=[0.89, 0.95],
        bias_se=[0.01, 0.12], delta_range=[[-0.176, -0.076], [-1.52, 1.66]],
        gamma_range=[[-0.16, -0.06], [-0.41, 0.31]], residual_share=[0.01, 0.4],
        joints=["a", "b"], seconds=4.0, rows=56, cutoff=5.0)
    r = ME.joint_ranges(est, 2)
    assert r[0].delta == pytest.approx((-0.18, -0.07)) and r[0].gamma == pytest.approx(
        (-0.16, -0.06))
    assert r[1] == ME.DEFAULT_RANGE and len(r[1].corners) == 2
    assert ME.stability_responses(r)[-1] == pytest.approx(1.0 / (1.0 - 0.3))
