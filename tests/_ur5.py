"""The UR5 scenario of the URDF-robot firmware tests: ``firmware/scenarios/ur5_table_model.toml``
(the UR5 of example-robot-data on a Pinocchio plant, RFPT with a perturbed URDF model whose
rigid-body table the firmware carries), shared by tests/test_export_urdf_robot.py,
tests/test_fmu_urdf_robot.py and tests/test_pil_urdf_robot.py, optionally with another model
URDF or duration."""

from __future__ import annotations

from pathlib import Path

from rfpt.export import firmware_dir
from rfpt.plants._urdf import example_robot_data_path

UR5 = example_robot_data_path("ur_description/urdf/ur5_robot.urdf")
SCENARIO = firmware_dir() / "scenarios" / "ur5_table_model.toml"
URL = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"


def write_ur5_scenario(folder: Path, model_urdf: Path | None = None,
                       duration: float | None = None) -> Path:
    """``folder/ur5_table_model.toml``: ``SCENARIO`` with the model's URDF ``model_urdf``
    (default: the shipped UR5, as the plant's) and another duration [s]."""
    text = SCENARIO.read_text()
    model = '[controller.model]\nkind = "pinocchio"\nurdf = "' + URL + '"'
    assert text.count(model) == 1
    if model_urdf is not None:
        text = text.replace(model, model.replace(URL, str(model_urdf)))
    if duration is not None:
        assert text.count("duration = 0.4\n") == 1
        text = text.replace("duration = 0.4\n", f"duration = {duration!r}\n")
    path = Path(folder) / "ur5_table_model.toml"
    path.write_text(text)
    return path
