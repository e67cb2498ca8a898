"""n-joint closed loops on the benchmark arm (docs/robots.md §3)."""

from __future__ import annotations

import numpy as np
import pytest

from rfpt.robots import (
    Arm2Model,
    Arm2Parameters,
    CosineTrajectory,
    JointPIDConfig,
    JointRFPTConfig,
    MujocoPlant,
    PinocchioModel,
    PinocchioPlant,
    SlotineLiConfig,
    asset_path,
    simulate_arm2,
    simulate_robot,
)
from test_robots_models import EXACT_TO_APPROXIMATE

SHORT = 3.0  # s: the steady state (last half) is already periodic after one period


@pytest.mark.parametrize("sigma", [0.0, 1e-4])
def test_every_rfpt_variant_beats_ctc_five_times_on_both_joints(sigma):
    ctc = simulate_arm2(JointRFPTConfig(adaptive=False), SHORT, noise_sigma=sigma, seed=1)
    assert not ctc.diverged
    for variant in ("exact_delay", "double_compartment", "double_compartment_aligned"):
        for form in ("projection", "componentwise"):
            r = simulate_arm2(JointRFPTConfig(variant=variant, deformation=form), SHORT,
                              noise_sigma=sigma, seed=1)
            assert not r.diverged
            assert np.all(5.0 * r.steady_state_max_error < ctc.steady_state_max_error), \
                (variant, form, r.steady_state_max_error, ctc.steady_state_max_error)


def test_noise_is_seeded_and_encoder_quantizes():
    a = simulate_arm2(JointRFPTConfig(), 0.5, noise_sigma=1e-4, seed=3)
    b = simulate_arm2(JointRFPTConfig(), 0.5, noise_sigma=1e-4, seed=3)
    c = simulate_arm2(JointRFPTConfig(), 0.5, noise_sigma=1e-4, seed=4)
    assert np.array_equal(a.q, b.q) and not np.array_equal(a.q, c.q)
    enc = simulate_arm2(JointRFPTConfig(), 0.5, encoder_counts=8384)
    clean = simulate_arm2(JointRFPTConfig(), 0.5)
    assert not np.array_equal(enc.q, clean.q)
    with pytest.raises(ValueError, match=r"^noise\.seed must be an integer"):
        simulate_arm2(JointRFPTConfig(), 0.5, noise_sigma=1e-4)


def test_pid_and_slotine_li_track():
    h = Arm2Model(Arm2Parameters.approximate()).mass_matrix(np.zeros(2))
    pid = simulate_arm2(JointPIDConfig.pole_placement(16.0, np.diag(h)), SHORT)
    sl = simulate_arm2(SlotineLiConfig.same_bandwidth(16.0, 3.0), SHORT)
    ctc = simulate_arm2(JointRFPTConfig(adaptive=False), SHORT)
    assert not pid.diverged and not sl.diverged
    assert np.all(pid.steady_state_max_error < 0.5)
    # adaptation learns the load: better than the fixed wrong model
    assert np.all(sl.steady_state_max_error < ctc.steady_state_max_error)


def test_mujoco_and_pinocchio_loops_match_the_compiled_loop():
    compiled = simulate_arm2(JointRFPTConfig(), 1.0)
    traj = CosineTrajectory()
    mj = simulate_robot(JointRFPTConfig(), MujocoPlant(asset_path("arm2.xml")),
                        trajectory=traj, duration=1.0)
    assert np.max(np.abs(mj.q - compiled.q)) < 1e-9
    approx = PinocchioModel(asset_path("arm2.urdf"), EXACT_TO_APPROXIMATE)
    ext = simulate_robot(JointRFPTConfig(model="external"), MujocoPlant(asset_path("arm2.xml")),
                         model=approx, trajectory=traj, duration=1.0)
    assert np.max(np.abs(ext.q - compiled.q)) < 1e-9
    aba = simulate_robot(JointRFPTConfig(), PinocchioPlant(PinocchioModel(
        asset_path("arm2.urdf"))), trajectory=traj, duration=1.0)
    assert np.max(np.abs(aba.q - compiled.q)) < 1e-9
    assert np.max(np.abs(compiled.q)) > 0.5


def test_joint_count_mismatch_is_one_line_error():
    with pytest.raises(ValueError, match=r"^trajectory\.amplitude must be 2 values"):
        simulate_arm2(JointRFPTConfig(), 0.1, trajectory=CosineTrajectory((0.1, 0.2, 0.3)))
    plant = MujocoPlant(asset_path("arm2.xml"))
    mismatch = r"^n_joints must be 2 \(the joints of model .PinocchioModel.\), got 3$"
    with pytest.raises(ValueError, match=mismatch):
        simulate_robot(JointRFPTConfig(n_joints=3, model="external"), plant,
                       model=PinocchioModel(asset_path("arm2.urdf")),
                       trajectory=CosineTrajectory(), duration=0.1)


def test_batch_engine_equals_single_runs():
    from rfpt.robots import simulate_arm2_batch

    cfgs = [JointRFPTConfig(variant="exact_delay"), JointRFPTConfig(),
            JointRFPTConfig(deformation="componentwise", variant="double_compartment_aligned")]
    metrics, diverged = simulate_arm2_batch(cfgs, 1.0, noise_sigma=1e-4, seeds=[1, 2, 3])
    assert not diverged.any()
    for i, c in enumerate(cfgs):
        r = simulate_arm2(c, 1.0, noise_sigma=1e-4, seed=i + 1)
        assert np.array_equal(metrics[i, 0], r.max_error)
        assert np.array_equal(metrics[i, 1], r.steady_state_max_error)
    with pytest.raises(ValueError, match=r"^seeds must be 3 seeds"):
        simulate_arm2_batch(cfgs, 1.0, seeds=[1])
