"""MuJoCo's warnings become Python warnings: no MUJOCO_LOG.TXT in the user's folder, nothing
printed by MuJoCo on the console, and the user's own MuJoCo callback is put back."""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from rfpt.robots import (  # noqa: E402
    MujocoPlant,
    MujocoWarning,
    asset_path,  # noqa: E402
)


@pytest.mark.parametrize("what, q0, dq0", [
    ("QVEL", None, np.array([1e300, 0.0])),   # a huge velocity
    ("QPOS", np.array([np.nan, 0.0]), None),  # a NaN position
])
def test_unstable_state_warns_in_python_and_writes_no_log_file(tmp_path, monkeypatch, capfd,
                                                                what, q0, dq0):
    monkeypatch.chdir(tmp_path)
    plant = MujocoPlant(asset_path("arm2.xml"))
    mine = []
    mujoco.set_mju_user_warning(mine.append)  # the user's own callback, outside rfpt's calls
    try:
        with pytest.warns(MujocoWarning, match=rf"MuJoCo: Nan, Inf or huge value in {what}"):
            plant.reset(q0=q0, dq0=dq0)
            plant.step(np.zeros(2))
        assert plant.unstable  # MuJoCo reset the state: the loops report a divergence
        assert mujoco.get_mju_user_warning() is not None
        data = mujoco.MjData(plant.model)  # a MuJoCo call of the user's: their callback
        data.qvel[0] = np.inf
        mujoco.mj_step(plant.model, data)
        assert mine and "QVEL" in mine[0]
    finally:
        mujoco.set_mju_user_warning(None)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert list(tmp_path.iterdir()) == []
    out, err = capfd.readouterr()
    assert "Nan, Inf" not in out + err


def test_healthy_steps_do_not_warn(tmp_path, monkeypatch, recwarn):
    monkeypatch.chdir(tmp_path)
    plant = MujocoPlant(asset_path("arm2.xml"))
    plant.reset(q0=np.array([0.1, -0.2]))
    for _ in range(50):
        plant.step(np.array([1.0, -0.5]))
    assert not plant.unstable and np.all(np.isfinite(plant.q))
    assert not [w for w in recwarn if issubclass(w.category, MujocoWarning)]
    assert mujoco.get_mju_user_warning() is None  # nothing left installed
    assert list(tmp_path.iterdir()) == []
