"""The tuning page without a browser: settings -> scenario -> run -> plot data, the saved TOML,
the Panel page's redraw, and the CLI's bad input (one line, exit 2)."""

from __future__ import annotations

import json
import math
import socket

import numpy as np
import pytest

import rfpt
from rfpt import analysis as an
from rfpt.app import Settings, TuningPage, TuningSession
from rfpt.cli import main

SCENARIO = "vdp_double_compartment_noisy"


@pytest.fixture(scope="module")
def session() -> TuningSession:
    return TuningSession(rfpt.load_scenario(SCENARIO).with_overrides({"duration": 4.0}))


def test_defaults_are_the_scenario(session):
    d = session.defaults
    c = session.base.controller
    assert (d.lambda_, d.variant, d.tau, d.mismatch) == (16.0, "double_compartment", 1e-3, 1.0)
    assert 10.0 ** d.log10_k_c == pytest.approx(c.k_c)
    assert d.a_c_k_c == pytest.approx(0.9)
    assert d.noise_sigma == 5e-4
    assert session.overrides(d)["controller.a_c"] == pytest.approx(c.a_c)


def test_settings_applied_and_saved_toml_loads(session, tmp_path):
    s = session.with_settings(session.defaults, lambda_=11.0, log10_k_c=4.0, a_c_k_c=0.5,
                              tau=2e-3, noise_sigma=1e-4, mismatch=1.2, variant="exact_delay")
    path = tmp_path / "tuned.toml"
    path.write_text(session.toml(s))
    sc = rfpt.load_scenario(path)
    c = sc.controller
    assert (c.lambda_, c.variant, c.tau) == (11.0, "exact_delay", 2e-3)
    assert c.k_c == pytest.approx(1e4) and c.a_c * c.k_c == pytest.approx(0.5)
    assert sc.sensor.noise_sigma == 1e-4
    assert sc.source["controller"]["model"]["m"] == pytest.approx(1.2)  # scenario's m~ = 1
    assert sc.plant.params.tolist() == session.base.plant.params.tolist()  # true plant kept
    # the saved scenario runs to the metrics the page shows
    assert sc.simulate().metrics().max_error == session.run(s).metrics["max_error"]
    assert main(["run", str(path), "--out", str(tmp_path / "run")]) == 0  # `rfpt run` takes it
    saved = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert saved["max_error"] == session.run(s).metrics["max_error"]


def test_run_is_the_full_simulation_decimated(session):
    s = session.with_settings(session.defaults, lambda_=12.0)
    d = session.run(s)
    full = session.scenario(s).simulate()
    assert d.metrics == full.metrics().to_dict()  # metrics use every cycle
    every = math.ceil(len(full.t) / session.max_points)
    assert len(d.t) <= session.max_points
    np.testing.assert_array_equal(d.t, full.t[::every])
    np.testing.assert_array_equal(d.error, full.error[::every])
    np.testing.assert_array_equal(d.u, full.u_applied[::every])
    sc = session.scenario(s)
    slope = an.response_slope_along_run(full, sc.plant, sc.controller, sc.actuator)
    g = an.g_prime_along_run(full, sc.controller, slope)
    np.testing.assert_allclose(d.g_prime[1:], g[::every][1:], rtol=1e-12)
    assert d.share_g_ge_1 == an.share_abs_ge_1(d.g_prime)
    # the Bode plot: the two-compartment chain at tau, 0 dB at low frequency, falling
    assert d.magnitude_db[0] == pytest.approx(0.0, abs=1e-3) and d.magnitude_db[-1] < -15.0
    other = session.run(session.with_settings(s, lambda_=20.0))
    assert other.metrics["max_error"] != d.metrics["max_error"]


def test_bad_settings_and_scenarios():
    with pytest.raises(ValueError, match=r"^settings\.variant must be .*'nope'"):
        Settings(16.0, 5.0, 0.9, 1e-3, 0.0, 1.0, "nope")
    with pytest.raises(ValueError, match=r"^settings\.tau must be .*> 0, got 0.0"):
        Settings(16.0, 5.0, 0.9, 0.0, 0.0, 1.0, "exact_delay")
    with pytest.raises(ValueError, match=r"^controller\.kind must be 'rfpt'.*'ctc'"):
        TuningSession(rfpt.load_scenario("vdp_ctc_noisy"))


def test_page_redraws_on_a_change(session):
    page = TuningPage(session)
    before = np.array(page.src_time.data["error"])
    status = page.status.object
    page.set("lambda", 25.0)
    after = np.array(page.src_time.data["error"])
    assert page.settings().lambda_ == 25.0
    assert not np.array_equal(before, after, equal_nan=True)
    assert page.status.object != status
    assert f'{page.data.metrics["max_error"]:.6g}' in page.status.object
    assert 0.0 < page.redraw_ms < 5000.0
    page.set("variant", "exact_delay")
    assert page.data is not None and page.settings().variant == "exact_delay"
    assert b"variant = \"exact_delay\"" in page._toml_file().getvalue()


def _one_line_exit_2(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rfpt: error: ")
    return err[0]


def test_cli_bad_input(capsys, tmp_path):
    assert "not found" in _one_line_exit_2(capsys, ["app", str(tmp_path / "none.toml")])
    bad = tmp_path / "bad.toml"
    bad.write_text(rfpt.load_scenario(SCENARIO).source["name"].join(['name = "', '"\n'])
                   + "duration = -1.0\n")
    assert "duration" in _one_line_exit_2(capsys, ["app", str(bad), "--no-browser"])
    assert "controller.kind" in _one_line_exit_2(capsys, ["app", "vdp_ctc_noisy"])
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        msg = _one_line_exit_2(capsys, ["app", "--port", str(port), "--no-browser"])
        assert f"--port: 127.0.0.1:{port} is in use" in msg
    assert "--port" in _one_line_exit_2(capsys, ["app", "--port", "70000", "--no-browser"])


def test_motor_scenario_affine_model_and_no_g_prime():
    s = TuningSession(rfpt.load_scenario("motor_double_compartment")
                      .with_overrides({"duration": 2.0}))
    assert s.inertia_key == "a_m"
    d = s.run(s.with_settings(s.defaults, mismatch=1.5))
    assert s.document(s.with_settings(s.defaults, mismatch=1.5))["controller"]["model"][
        "a_m"] == pytest.approx(1.5)
    assert math.isnan(d.share_g_ge_1) and np.isnan(d.g_prime).all()  # three plant states
    assert not d.metrics["diverged"]
    page = TuningPage(s)
    assert "n/a" in page.status.object


def test_page_redraws_the_bode_plot_only_when_the_filter_changes(session):
    page = TuningPage(session)
    bode = page.src_bode.data
    page.set("lambda", 20.0)
    assert page.src_bode.data is bode  # the filter did not change
    page.set("tau_ms", 2.0)
    assert page.src_bode.data is not bode
    assert page.src_bode.data["mag"][-1] < bode["mag"][-1]  # a slower filter attenuates more


@pytest.fixture(scope="module")
def arm_session() -> TuningSession:
    return TuningSession(rfpt.load_scenario("arm2_benchmark").with_overrides({"duration": 2.0}))


def test_robot_scenario_joint_by_joint(arm_session):
    s = arm_session
    assert s.n_joints == 2 and s.joint_names == ["joint 1", "joint 2"]
    d = s.run(s.defaults)
    full = s.scenario(s.defaults).simulate()
    every = math.ceil(len(full.t) / s.max_points)
    assert d.metrics == full.metrics().to_dict()  # the worst joint's, over every cycle
    for j in range(2):  # each joint's curves: the full run's, decimated; its own metrics
        c = d.joint(j)
        np.testing.assert_array_equal(c["error"], full.error[::every, j])
        np.testing.assert_array_equal(c["u"], full.u_applied[::every, j])
        np.testing.assert_array_equal(c["ddq_def"], full.ddq_def[::every, j])
        assert d.joint_metrics[j] == full.metrics(j).to_dict()
    assert d.joint_metrics[0] != d.joint_metrics[1]
    assert np.isnan(d.g_prime).all() and math.isnan(d.share_g_ge_1)

    page = TuningPage(s)
    assert page.joint == 0 and list(page.joint_select.options) == s.joint_names
    np.testing.assert_array_equal(page.src_time.data["error"], page.data.joint(0)["error"])
    shown = page.data
    page.set("joint", "joint 2")  # a new joint: its curves and metrics, no rerun
    assert page.joint == 1 and page.data is shown
    np.testing.assert_array_equal(page.src_time.data["error"], shown.joint(1)["error"])
    np.testing.assert_array_equal(page.src_time.data["u"], shown.joint(1)["u"])
    assert page.figures["error"].title.text.endswith("— joint 2")
    m1 = shown.joint_metrics[1]
    assert f'<span class="rfpt-max-error">{m1["max_error"]:.6g}</span>' in page.status.object
    assert "rfpt-joint-name\">joint 2<" in page.status.object
    for jn, m in zip(s.joint_names, shown.joint_metrics, strict=True):
        assert f"<td>{jn}</td><td>{m['max_error']:.4g}</td>" in page.joint_table.object
    page.set("lambda", 25.0)  # a slider reruns every joint and keeps the selected one
    assert page.joint == 1 and page.data is not shown
    np.testing.assert_array_equal(page.src_time.data["error"], page.data.joint(1)["error"])
    assert page.data.joint_metrics[1] != m1
    with pytest.raises(ValueError, match=r"^joint must be an integer in 0\.\.1, got 2"):
        page.set("joint", 2)


def test_joint_labels_are_the_urdf_joints_and_one_axis_has_no_selector(session):
    import pinocchio as pin

    from rfpt.app._session import joint_labels
    from rfpt.robots import asset_path

    sc = rfpt.load_scenario("arm6_mujoco_pinocchio")
    names = [str(n) for n in pin.buildModelFromUrdf(str(asset_path("arm6.urdf"))).names[1:]]
    assert len(names) == 6 and joint_labels(sc, 6) == names
    arm6 = TuningSession(sc)
    assert arm6.n_joints == 6 and arm6.joint_names == names
    page = TuningPage(session)
    assert page.joint_select is None and page.joint == 0 and page.joint_table.object == ""
    with pytest.raises(ValueError, match="one axis"):
        page.set("joint", 0)
