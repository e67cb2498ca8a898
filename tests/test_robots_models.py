"""Closed form, Pinocchio and MuJoCo agree on the benchmark arm (docs/robots.md §3, §4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rfpt.plants._arm2 import arm2_rk4
from rfpt.robots import Arm2Model, Arm2Parameters, MujocoPlant, PinocchioModel, asset_path

MUJOCO_RTOL = 1e-9
"""MuJoCo's modelling tolerance here: with no contacts, no friction loss and armature 0 its
forward dynamics is the same rigid-body model, so it agrees to rounding (measured ~1e-14)."""

EXACT_TO_APPROXIMATE = [  # docs/robots.md §3: the approximate arm as perturbations of the exact
    {"link": "link1", "inertia_scale": 0.10 / 0.12},
    {"link": "link2", "mass_scale": 0.5},  # me 2 -> 1 kg (its inertia 0.25 -> 0.125)
    {"link": "link2", "inertia_scale": 0.15 / 0.125},
    {"link": "link2", "com_shift": [0.5 - 0.6 * math.cos(math.radians(30)),
                                    0.6 * math.sin(math.radians(30)), 0.0]},
    {"joint": "joint1", "damping": 0.0},
    {"joint": "joint2", "damping": 0.0},
]


def _states(n=20, seed=3):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield (rng.uniform(-math.pi, math.pi, 2), rng.normal(0, 3, 2), rng.normal(0, 10, 2))


def _rel(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


def test_closed_form_pinocchio_mujoco_same_accelerations():
    arm = Arm2Model()
    pin_model = PinocchioModel(asset_path("arm2.urdf"))
    mj_xml = MujocoPlant(asset_path("arm2.xml"))
    mj_urdf = MujocoPlant(asset_path("arm2.urdf"))
    for q, dq, tau in _states():
        ddq = arm.forward_dynamics(q, dq, tau)
        assert _rel(pin_model.forward_dynamics(q, dq, tau), ddq) < 1e-9
        assert _rel(pin_model.inverse_dynamics(q, dq, ddq), tau) < 1e-9
        assert _rel(pin_model.mass_matrix(q), arm.mass_matrix(q)) < 1e-9
        assert _rel(mj_xml.acceleration(q, dq, tau), ddq) < MUJOCO_RTOL
        assert _rel(mj_urdf.acceleration(q, dq, tau), ddq) < MUJOCO_RTOL
        assert _rel(arm.inverse_dynamics(q, dq, ddq), tau) < 1e-12


def test_perturbations_give_the_approximate_arm():
    approx = Arm2Model(Arm2Parameters.approximate())
    pin_model = PinocchioModel(asset_path("arm2.urdf"), EXACT_TO_APPROXIMATE)
    exact = Arm2Model()
    for q, dq, ddq in _states():
        tau = approx.inverse_dynamics(q, dq, ddq)
        assert _rel(pin_model.inverse_dynamics(q, dq, ddq), tau) < 1e-9
        assert _rel(exact.inverse_dynamics(q, dq, ddq), tau) > 1e-2  # it is a different arm


def test_payload_adds_a_load():
    # 1 kg with izz 0.1 at link 2's centre of mass: me 2 -> 3 kg, Ie 0.25 -> 0.35
    com = [0.6 * math.cos(math.radians(30)), -0.6 * math.sin(math.radians(30)), 0.0]
    loaded = PinocchioModel(asset_path("arm2.urdf"), [
        {"link": "link2", "payload": {"mass": 1.0, "com": com, "inertia": [0.05, 0.05, 0.1]}}])
    closed = Arm2Model(Arm2Parameters(me=3.0, ie=0.35))
    for q, dq, ddq in _states(5):
        assert _rel(loaded.inverse_dynamics(q, dq, ddq), closed.inverse_dynamics(q, dq, ddq)) \
            < 1e-9


def test_mujoco_stepping_matches_the_compiled_rk4():
    plant = MujocoPlant(asset_path("arm2.xml"), dt=1e-3, n_sub=4, integrator="RK4")
    arm = Arm2Model()
    x = np.zeros(4)
    plant.reset()
    for k in range(300):
        tau = np.array([3.0 * math.sin(7e-3 * k), -1.5 * math.cos(11e-3 * k)])
        plant.step(tau)
        arm2_rk4(arm.p, x, tau[0], tau[1], 0.25e-3, 4)
    assert np.max(np.abs(plant.q - x[:2])) < 1e-10
    assert np.max(np.abs(plant.dq - x[2:])) < 1e-9
    assert np.max(np.abs(x[:2])) > 0.1


def test_mujoco_torque_limit_and_options():
    plant = MujocoPlant(asset_path("arm2.xml"), torque_limit=[1.0, 2.0], armature=0.01,
                        frictionloss=0.0, damping=0.5)
    plant.reset()
    plant.step(np.array([5.0, -1.0]))
    assert plant.saturated.tolist() == [True, False]
    assert np.all(plant.model.dof_armature == 0.01)


def test_bad_robot_files_and_perturbations(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><link name='a'>")
    with pytest.raises(ValueError, match=r"^model\.urdf must be a readable URDF file"):
        PinocchioModel(bad)
    with pytest.raises(ValueError, match=r"^model\.perturbations\[0\]\.link must be a link of "
                                         r"the URDF .*got 'link9'"):
        PinocchioModel(asset_path("arm2.urdf"), [{"link": "link9", "mass_scale": 2.0}])
    with pytest.raises(ValueError, match=r"^model\.perturbations\[0\]\.mass_scale must be"):
        PinocchioModel(asset_path("arm2.urdf"), [{"link": "link1", "mass_scale": -2.0}])
    with pytest.raises(ValueError, match=r"^plant\.path must be an MJCF or URDF file"):
        MujocoPlant(tmp_path / "missing.xml")
    with pytest.raises(ValueError, match=r"^plant\.torque_limit must be"):
        MujocoPlant(asset_path("arm2.xml"), torque_limit=[1.0, 2.0, 3.0])


def test_rotate_is_exact_to_rounding():
    from rfpt.plants._arm2 import rotate

    for q in (0.3, -2.0, 5.5):
        for d in (0.0, 1e-7, -3e-4, 9.9e-4, 0.2, -1.5):
            c, s = rotate(math.cos(q), math.sin(q), q, d)
            assert abs(c - math.cos(q + d)) < 4e-16 and abs(s - math.sin(q + d)) < 4e-16
