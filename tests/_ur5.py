"""The UR5 scenario of the URDF-robot firmware tests (example-robot-data; a test-local scenario
shared by tests/test_export_urdf_robot.py, tests/test_fmu_urdf_robot.py and
tests/test_pil_urdf_robot.py): a Pinocchio plant, RFPT with a perturbed URDF model (the
rigid-body table the firmware carries)."""

from __future__ import annotations

from pathlib import Path

from rfpt.plants._urdf import example_robot_data_path

UR5 = example_robot_data_path("ur_description/urdf/ur5_robot.urdf")

SCENARIO = """
name = "ur5_table_firmware"
description = "test-local: the UR5 (Pinocchio plant), RFPT with a perturbed URDF model"
duration = 0.4
seed = 3
[plant]
kind = "pinocchio"
urdf = "{urdf}"
[controller]
kind = "rfpt"
variant = "double_compartment_aligned"
deformation = "projection"
lambda = 12.0
order = 3
k_c = 1.0e4
b_c = -1
a_c = 2.0e-5
dt = 0.001
tau = 0.002
[controller.model]
kind = "pinocchio"
urdf = "{model_urdf}"
[[controller.model.perturbations]]
link = "forearm_link"
mass_scale = 0.85
[[controller.model.perturbations]]
link = "upper_arm_link"
com_shift = [0.0, 0.01, 0.02]
[[controller.model.perturbations]]
link = "wrist_3_link"
payload = {{ mass = 0.8, com = [0.0, 0.05, 0.0], inertia = [5e-4, 5e-4, 3e-4] }}
[trajectory]
kind = "cosine"
amplitude = [20.0, 15.0, 20.0, 25.0, 25.0, 30.0]
offset = [0.0, -60.0, 60.0, 0.0, 30.0, 0.0]
frequency = 0.5
[sensor]
noise_sigma = 1.0e-4
[simulation]
substeps = 4
"""


def write_ur5_scenario(folder: Path, model_urdf: Path = UR5, duration: float | None = None
                       ) -> Path:
    """``folder/ur5_table_firmware.toml``: ``SCENARIO`` on the UR5 (``model_urdf``: the model's
    URDF), optionally with another duration [s]."""
    text = SCENARIO.format(urdf=UR5, model_urdf=model_urdf)
    if duration is not None:
        text = text.replace("duration = 0.4\n", f"duration = {duration!r}\n")
        assert f"duration = {duration!r}" in text
    path = Path(folder) / "ur5_table_firmware.toml"
    path.write_text(text)
    return path
