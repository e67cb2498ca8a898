"""Export a scenario for the firmware: its configuration header and its golden vectors, for one
axis and for a robot (a scenario whose controller drives n joints: one ``rfpt_config.h`` of
the one C core, the arm's golden vectors of ``rfpt.export._robot_golden``)."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from .. import _validate as check
from .._output import write_bytes
from ..controllers import CTCConfig, RFPTConfig
from ._entry import entry_config, record_entry_points
from ._golden import GoldenVectors, record_golden, save_golden
from ._header import DriveSettings, config_table, export_c_header
from ._user_model import USER_MODEL_FN, user_model_of

HEADER_NAME = "rfpt_config.h"


def drive_of(scenario: Any, pwm_max: int | None = None,
             polarity: int | None = None) -> DriveSettings | None:
    """PWM drive (eq. 34) of a scenario, or ``None`` for a force/torque output.

    ``pwm_max`` and ``polarity`` are taken from the arguments, else from the scenario's
    actuator (attributes, or its ``[actuator]`` table), else from ``[plant.drive]`` or any
    top-level table; a quasi model-free controller (``model = "affine"``, eq. 33) without any
    of them drives an 8-bit PWM of polarity +1.
    """
    found: dict[str, Any] = {}
    actuator = getattr(scenario, "actuator", None)
    if (getattr(actuator, "pwm_max", None) or 0) > 0:  # the simulated drive (0: none)
        found["pwm_max"] = actuator.pwm_max
        found["polarity"] = getattr(actuator, "polarity", 1)
    doc = getattr(scenario, "source", {}) or {}
    tables = [doc.get("actuator"), (doc.get("plant") or {}).get("drive")] + list(doc.values())
    for t in tables:
        if not isinstance(t, dict):
            continue
        for key in ("pwm_max", "polarity"):
            v = t.get(key)
            if key in found or isinstance(v, bool) or not isinstance(v, int | float):
                continue
            if key == "polarity" or v > 0:
                found[key] = v
    if pwm_max is not None:
        found["pwm_max"] = pwm_max
    if polarity is not None:
        found["polarity"] = polarity
    affine = getattr(scenario.controller, "model", None) == "affine"
    if "pwm_max" not in found and not affine:
        return None
    pm = found.get("pwm_max", 255)
    if isinstance(pm, float) and pm.is_integer():
        pm = int(pm)
    pol = found.get("polarity", 1)
    if isinstance(pol, float) and pol.is_integer():
        pol = int(pol)
    return DriveSettings(pwm_max=pm, polarity=pol)


VECTORS_NAME = "vectors.bin"
"""File name of the golden vectors the emulated target replays."""


def is_robot(scenario: Any) -> bool:
    """Whether a loaded scenario drives more than one joint."""
    return int(getattr(scenario, "n_joints", 1)) > 1


def controller_of(scenario: Any) -> RFPTConfig | CTCConfig:
    """The controller config the firmware runs for a loaded scenario; a one-line error for a
    robot controller the C core does not implement."""
    cfg = scenario.controller
    if is_robot(scenario) and not isinstance(cfg, RFPTConfig | CTCConfig):
        raise check.ConfigError("controller.kind", "'rfpt' or 'ctc' (the firmware runs the "
                                "RFPT step and its CTC mode)", type(cfg).__name__)
    return cfg


def firmware_config(config: Any) -> Any:
    """The controller the firmware runs for a scenario's controller config: a URDF robot's
    model (``[controller.model] kind = "pinocchio"``) as its rigid-body table
    (``RigidBodyModel``; in C ``rfpt_rnea_model``), bit for bit the C controller's; any other
    config as it is."""
    table = config_table(config)
    if table is None:
        return config
    from ..plants._rigid_body_model import RigidBodyModel

    return dataclasses.replace(config, model=RigidBodyModel(table))


def export_scenario(scenario: Any, out: str | Path, *, golden: bool = False,
                    cycles: int | None = None, pwm_max: int | None = None,
                    polarity: int | None = None, source: str = "",
                    entry_points: bool = False) -> dict[str, Path]:
    """Write ``rfpt_config.h`` (and with ``golden``, the golden vectors) of a scenario, one
    axis or a robot.

    Parameters
    ----------
    scenario : rfpt.experiments.Scenario or rfpt.robots.RobotScenario
        A loaded scenario.
    out : str or Path
        Output folder.
    golden : bool
        Also run the scenario in Python and write its golden vectors: ``golden.npz`` and
        ``vectors.bin`` for one axis; for a robot whose model is a rigid-body table (a URDF:
        ``[controller.model] kind = "pinocchio"``), ``vectors.bin`` of the scenario's own loop
        with the table model the firmware carries
        (``rfpt.export._robot_golden.scenario_golden_run``);
        for another 2-joint robot, of its controller on the closed-form benchmark arm
        (``rfpt.export._robot_golden.golden_run``: seeded noise, NaN samples).
    cycles : int, optional
        Keep only the first ``cycles`` control cycles of the golden run (entry-point
        vectors: ``cycles`` per segment, at least 40; a robot's run: 400 by default).
    pwm_max, polarity : int, optional
        Override the PWM drive of eq. 34 (see ``drive_of``; one axis only).
    source : str
        Provenance written into the header (the scenario file).
    entry_points : bool
        The golden vectors exercise every C entry point (``rfpt_step``, ``rfpt_step_timed``,
        ``rfpt_applied``, ``rfpt_start_from``; ``record_entry_points``) instead of the
        scenario's own run of ``rfpt_step`` (one axis).
    """
    if cycles is not None:
        check.integer("cycles", cycles, ge=1)
    out = Path(out)
    if is_robot(scenario):
        return _export_robot(scenario, out, golden=golden, cycles=cycles, pwm_max=pwm_max,
                             polarity=polarity, source=source, entry_points=entry_points)
    drive = drive_of(scenario, pwm_max, polarity)
    quantum = float(getattr(scenario.sensor, "quantum", 0.0) or 0.0)
    # entry-point vectors run the config of entry_config (anti-windup on): the header too
    config = entry_config(scenario) if golden and entry_points else scenario.controller
    written = {"header": export_c_header(
        config, out / HEADER_NAME, source=source or scenario.name, drive=drive,
        quantum=quantum if math.isfinite(quantum) else 0.0)}
    if user_model_of(scenario.controller) is not None:
        written["user_model"] = out / f"{USER_MODEL_FN}.h"
    if golden:
        if entry_points:  # cycles: per segment
            g = record_entry_points(scenario, name=_folder_name(scenario), drive=drive,
                                    cycles=cycles)
        else:
            g = golden_of(scenario, drive)
            if cycles is not None:
                g = g.head(min(cycles, g.n))
        written.update(save_golden(g, out))
    return written


def _export_robot(scenario: Any, out: Path, *, golden: bool, cycles: int | None,
                  pwm_max: int | None, polarity: int | None, source: str,
                  entry_points: bool) -> dict[str, Path]:
    """``export_scenario`` of a robot scenario."""
    from ._robot_golden import golden_run, scenario_golden_run

    for name, value in (("pwm_max", pwm_max), ("polarity", polarity)):
        if value is not None:
            raise check.ConfigError(name, "left out for a robot scenario (PWM drive of eq. 34: "
                                    "one-axis motor scenarios only)", value)
    if entry_points:
        raise check.ConfigError("entry_points", "left out for a robot scenario (entry-point "
                                "vectors: one-axis scenarios)", entry_points)
    if cycles is not None and golden:
        check.integer("cycles", cycles, ge=4)
    cfg = controller_of(scenario)
    model = user_model_of(cfg)
    table = config_table(cfg)
    if golden and table is None and cfg.n_joints != 2:
        raise check.ConfigError("model", "a 2-joint robot or a rigid-body table model "
                                "([controller.model] kind = 'pinocchio') for --golden (the "
                                "golden run drives the closed-form benchmark arm, or the "
                                "scenario's plant with the model the firmware carries)",
                                f"{cfg.n_joints} joints")
    written = {"header": export_c_header(cfg, out / HEADER_NAME,
                                         source=source or scenario.name)}
    if table is None and model is not None:
        written["user_model"] = out / f"{USER_MODEL_FN}.h"
    if golden:
        if table is not None:  # the scenario's loop with the table model, as the firmware
            run = scenario_golden_run(scenario, firmware_config(cfg),
                                      400 if cycles is None else cycles)
        else:
            run = golden_run(cfg, 400 if cycles is None else cycles)
        v = np.concatenate([run, np.zeros(1)])
        written["vectors"] = write_bytes(out / VECTORS_NAME, v.astype("<f8").tobytes())
    return written


def golden_of(scenario: Any, drive: DriveSettings | None = None) -> GoldenVectors:
    """Golden vectors of a scenario's own Python run (its seed)."""
    result = scenario.simulate()
    return record_golden(scenario.controller, result, name=_folder_name(scenario), drive=drive)


def _folder_name(scenario: Any) -> str:
    return re.sub(r"[^A-Za-z0-9_]+", "_", scenario.name)


VDP_SCENARIO = "vdp_double_compartment_noisy"
"""The shipped van der Pol scenario of the firmware replay (paper §4.1, noisy)."""

MOTOR_STAND_IN = "motor_controller_on_vdp.toml"
"""``firmware/scenarios/`` file used while no DC motor scenario is shipped."""

FAULT_SCENARIOS = ("faults_vdp_guarded.toml", "faults_vdp_bc_sign_error.toml")
"""``firmware/scenarios/`` files whose golden vectors hold fault sequences with the guards on
(dropout, stuck, spike, NaN, actuator saturation; the wrong sign of B_c)."""

ENTRY_POINT_SCENARIOS = ("entry_points_vdp.toml", "entry_points_motor.toml")
"""``firmware/scenarios/`` files whose golden vectors exercise the C entry points beyond
``rfpt_step`` (``record_entry_points``: ``rfpt_step_timed`` on jittered and missed
cycles, ``rfpt_applied`` under a saturating actuator, ``rfpt_start_from`` from a PID): the
van der Pol force output (eq. 31 model) and the motor's PWM output (eq. 33-34)."""


def firmware_scenarios() -> list[str]:
    """Scenarios of the firmware replay: the van der Pol one, a motor one, the guarded
    fault sequences (``FAULT_SCENARIOS``) and the entry-point vectors
    (``ENTRY_POINT_SCENARIOS``).

    The motor one is the first shipped scenario whose name starts with ``motor`` or
    ``dc_motor`` and whose controller is the quasi model-free one (``model = "affine"``);
    while none is shipped, ``firmware/scenarios/motor_controller_on_vdp.toml`` stands in.
    """
    from ..experiments import load_scenario, shipped_scenarios
    from ._host import firmware_dir

    out = [VDP_SCENARIO]
    for name in shipped_scenarios():
        if name.startswith(("motor", "dc_motor")) and \
                getattr(load_scenario(name).controller, "model", None) == "affine":
            out.append(name)
            break
    else:
        out.append(str(firmware_dir() / "scenarios" / MOTOR_STAND_IN))
    out += [str(firmware_dir() / "scenarios" / name)
            for name in FAULT_SCENARIOS + ENTRY_POINT_SCENARIOS]
    return out


def export_golden_set(out: str | Path, scenarios: list[str] | None = None,
                      cycles: int | None = None) -> list[Path]:
    """Export header and golden vectors of each scenario into ``out/NAME`` (default set:
    ``firmware_scenarios``); returns the folders.  The files of
    ``ENTRY_POINT_SCENARIOS`` get entry-point vectors (``export_scenario(...,
    entry_points=True)``)."""
    from ..experiments import load_scenario

    folders = []
    refs = list(scenarios or firmware_scenarios())
    loaded = [load_scenario(ref) for ref in refs]  # all of them checked before any is written
    for ref, sc in zip(refs, loaded, strict=True):
        folder = Path(out) / re.sub(r"[^A-Za-z0-9_]+", "_", sc.name)
        export_scenario(sc, folder, golden=True, cycles=cycles, source=str(ref),
                        entry_points=Path(str(ref)).name in ENTRY_POINT_SCENARIOS)
        folders.append(folder)
    return folders
