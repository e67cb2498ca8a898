"""``rfpt pil`` and ``rfpt hil``: build, connect, run, write the results."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .. import _validate as v
from .._output import check_out, inside, output_folder, save_figure, write_json
from ..export import export_scenario, fingerprint, packed_parameters
from ..sim._simulate import log_bytes
from ._build import build_target, need_tool
from ._loop import PilRun, run_loop
from ._session import LOCKSTEP_TIMEOUT_S, SILENT_AFTER_S, HostLink, LinkError, LinkFaults
from ._transport import QemuTarget, SerialPort, Transport
from ._updates import ParamUpdate, check_updates


def _check_target(scenario, info, precision: str | None) -> None:
    fp = fingerprint(packed_parameters(scenario.controller))[:16]
    if info.fingerprint and info.fingerprint != fp:
        raise LinkError(f"the target runs configuration {info.fingerprint}, the scenario's is "
                        f"{fp} (rebuild the target from this scenario: rfpt export c)")
    if precision is not None and info.precision != precision:
        raise LinkError(f"the target is a {info.precision} build, {precision} was asked for")


def check_builtin_model(scenario) -> None:
    """``rfpt pil`` builds the target from the scenario alone: the controller must be one the
    C core runs (RFPT or its CTC mode) on at most ``MAX_JOINTS`` joints (the link's frame),
    with a built-in model (one axis: van der Pol, affine; a robot: the closed-form arm, none)
    or a URDF robot's (its rigid-body table and the firmware's RNEA, ``rfpt export c``); a
    user approximate model (``rfpt.Model``, a model object without a table) has no C code
    there.  Each refused in one line."""
    from ..export._header import config_table
    from ..export._scenario import controller_of
    from ..export._user_model import user_model_of
    from . import _protocol as proto

    config = controller_of(scenario)
    model = user_model_of(config)
    if model is not None and config_table(config) is None:  # a table: the C RNEA carries it
        raise v.ConfigError("controller.model", "a built-in model for rfpt pil (one axis: "
                            "van_der_pol, affine; a robot: the closed-form arm, arm2, or a URDF "
                            "robot's rigid-body table; the target image has no C code for a "
                            "user model; build "
                            "your firmware with rfpt_user_model.h of rfpt export c and run "
                            "rfpt hil)",
                            getattr(model, "name", type(model).__name__))
    n = int(getattr(config, "n_joints", 1))
    if n > proto.MAX_JOINTS:
        raise v.ConfigError("controller.n_joints", f"at most {proto.MAX_JOINTS} joints for "
                            "rfpt pil (the link's frame)", n)


def firmware_scenario(scenario):
    """The scenario with the controller the firmware runs (``rfpt.export._scenario.
    firmware_config``: a URDF robot's model as its rigid-body table), so that the loop's
    reference (``rfpt.simulate``) and parameter updates are the target's controller bit for
    bit."""
    import dataclasses

    from ..export._scenario import firmware_config

    config = firmware_config(scenario.controller)
    return scenario if config is scenario.controller else dataclasses.replace(
        scenario, controller=config)


def check_options(cycles: int | None, timeout: float, silent_after: float,
                  n_joints: int = 1) -> None:
    """Validate the run options before anything is built or opened."""
    if cycles is not None:
        v.integer("pil.cycles", cycles, ge=1)
        v.fits_in_memory("pil.cycles", cycles, 3 * log_bytes(cycles, 1, n_joints),
                         f"the time series of {cycles} cycles (the run and its simulation)")
    v.number("pil.timeout", timeout, gt=0.0)
    v.number("pil.silent_after", silent_after, gt=0.0)


def run_on(transport: Transport, scenario, *, mode: str, cycles: int | None = None,
           realtime: bool = False, timeout: float = LOCKSTEP_TIMEOUT_S,
           silent_after: float = SILENT_AFTER_S, faults: LinkFaults | None = None,
           precision: str | None = None, updates: list[ParamUpdate] | None = None) -> PilRun:
    """Close the loop of ``scenario`` with the target behind ``transport``; ``updates``: the
    parameter updates of ``--set`` (``rfpt.pil._updates.ParamUpdate``)."""
    link = HostLink(transport, silent_after=v.number("pil.silent_after", silent_after, gt=0.0))
    info = link.hello()
    _check_target(scenario, info, precision)
    return run_loop(scenario, link, info, cycles=cycles, realtime=realtime, timeout=timeout,
                    faults=faults, mode=mode, updates=updates)


def run_pil(scenario, out: str | Path, *, cycles: int | None = None, realtime: bool = False,
            precision: str = "double", timeout: float = LOCKSTEP_TIMEOUT_S,
            silent_after: float = SILENT_AFTER_S, faults: LinkFaults | None = None,
            qemu: str = "qemu-system-arm", updates: list[ParamUpdate] | None = None) -> PilRun:
    """Processor in the loop on QEMU ``mps2-an500``: export the scenario's ``rfpt_config.h``,
    build the target image (arm-none-eabi-gcc), start QEMU with UART0 on a loopback TCP socket
    and run the loop; writes the results into ``out`` (``write_outputs``).  ``updates``:
    parameter updates sent at their cycles (``--set``, ``rfpt.pil._updates``)."""
    v.choice("pil.precision", precision, ("double", "float"))
    check_options(cycles, timeout, silent_after, scenario.n_joints)
    check_builtin_model(scenario)
    scenario = firmware_scenario(scenario)
    check_updates(scenario.controller, updates or [])
    need_tool(qemu, "qemu-system-arm")  # before building: fail fast
    check_out(out)
    with output_folder(out, command="rfpt pil") as folder:  # replaces out when complete
        header = export_scenario(scenario, folder / "target", source=scenario.name)["header"]
        elf = build_target(header, precision, folder / "build")
        with QemuTarget(elf, qemu=qemu) as target:
            run = run_on(target, scenario, mode="pil-realtime" if realtime else
                         "pil-lockstep", cycles=cycles, realtime=realtime, timeout=timeout,
                         silent_after=silent_after, faults=faults, precision=precision,
                         updates=updates)
        write_outputs(run, folder)
    return run


def run_hil(scenario, out: str | Path, *, port: str, baud: int = 115200,
            cycles: int | None = None, realtime: bool = False,
            timeout: float = LOCKSTEP_TIMEOUT_S, silent_after: float = SILENT_AFTER_S,
            faults: LinkFaults | None = None, updates: list[ParamUpdate] | None = None) -> PilRun:
    """Hardware in the loop: the same host code on a real serial port (pyserial)."""
    check_options(cycles, timeout, silent_after, scenario.n_joints)
    scenario = firmware_scenario(scenario)
    check_updates(scenario.controller, updates or [])
    check_out(out)
    with SerialPort(port, baud) as target:
        run = run_on(target, scenario, mode="hil-realtime" if realtime else "hil-lockstep",
                     cycles=cycles, realtime=realtime, timeout=timeout,
                     silent_after=silent_after, faults=faults, updates=updates)
    with output_folder(out, command="rfpt hil") as folder:
        write_outputs(run, folder)
    return run


def _json_safe(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _json_safe(val) for k, val in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(val) for val in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def write_outputs(run: PilRun, out: str | Path) -> dict[str, Path]:
    """``pil.json``, ``metrics.json``, the time series (CSV) and a figure in ``out`` (each
    file written atomically)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    name = run.result.meta.get("scenario", "run")
    paths = {"pil": out / "pil.json", "metrics": out / "metrics.json",
             "series": inside(out, f"{name}.csv"), "figure": inside(out, f"{name}.png")}
    write_json(paths["pil"], _json_safe(run.summary()), indent=2)
    write_json(paths["metrics"], _json_safe(
        {"scenario": name, "mode": run.mode, **run.result.metrics().to_dict()}), indent=2)
    run.result.save(paths["series"])
    import matplotlib

    matplotlib.use("Agg")
    fig = run.result.plot(title=f"{name} ({run.mode})")
    save_figure(fig, paths["figure"], dpi=100)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return paths
