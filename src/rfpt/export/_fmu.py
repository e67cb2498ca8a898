"""The C99 controller as a self-contained co-simulation FMU (FMI 2.0 or FMI 3.0).

``rfpt export fmu SCENARIO --out DIR`` compiles the firmware controller (``firmware/src/rfpt.c``)
with the scenario's configuration header (``rfpt.export.export_c_header``) and the FMI
wrapper of ``firmware/fmu/`` into ``DIR/<name>.fmu``:

- ``modelDescription.xml``: inputs ``q_measured``, ``q_nominal``, ``dq_nominal``,
  ``ddq_nominal`` (and ``dq_measured``, ``ddq_measured``, read only by a
  ``derivatives = "measured"`` controller), outputs ``u`` (the control input of eq. 3) and
  ``fault`` (the fault code of the cycle; ``pwm``, the signed duty of eq. 34, with a PWM drive),
  the cycle's internal signals as local variables, and the controller's parameters: Λ, K_c,
  A_c, τ, τ_acc and the model's as tunable parameters (set between communication steps; the
  C core derives the gains of eq. 7 and the compartment coefficients of eq. 22, 30 and arms
  the new block bumpless with ``rfpt_set_params``), ``dt``, B_c and the integers as
  calculated parameters (compiled in);
- ``binaries/linux64/`` (FMI 2) or ``binaries/x86_64-linux/`` (FMI 3): the host build
  (``gcc``, or the compiler named by ``CC``);
- ``sources/``: everything needed to rebuild the binary for another platform (one translation
  unit, ``rfpt_fmi2.c`` or ``rfpt_fmi3.c``), listed in the FMI 2 ``<SourceFiles>`` or the
  FMI 3 ``sources/buildDescription.xml``;
- ``documentation/LICENSE-FMI.txt``: the licence of the FMI headers (2-clause BSD).

A robot scenario of ``n`` joints gives the same variables once per joint, ``name[j]``
(``j = 1..n``, value references ``+ (j - 1) JOINT_STRIDE``), and per-joint tunable Λ, τ, τ_acc
(docs/fmu.md, "n joints").

Time grid (``firmware/fmu/rfpt_fmu_core.h``): one controller cycle per control instant
``t_start + k dt`` inside a communication step, with the inputs set before the step; with
communication step ``dt`` the outputs read after ``doStep(t_k, dt)`` are the command computed
from the inputs at ``t_k``.
"""

from __future__ import annotations

import hashlib
import os
import re
import shlex
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from .._validate import choice
from ._fmu_parameters import fmu_parameters, fmu_table
from ._fmu_text import (
    FMI_HEADERS,
    FMI_VERSIONS,
    FMU_CFLAGS,
    PLATFORM_DIR,
    PRECISIONS,
    WRAPPER,
    render_build_description,
    render_model_description,
    render_model_header,
)
from ._header import fingerprint, limits_needed, packed_parameters, render_c_header
from ._host import firmware_dir
from ._scenario import HEADER_NAME, drive_of


def model_identifier(name: str) -> str:
    """C identifier (and file name) of the FMU for a scenario name."""
    ident = re.sub(r"[^A-Za-z0-9_]+", "_", name).strip("_") or "rfpt"
    return ident if not ident[0].isdigit() else "rfpt_" + ident


def _source_hash(fw: Path, version: str) -> str:
    h = hashlib.sha256()
    for f in [fw / "src" / "rfpt.c", fw / "include" / "rfpt.h", fw / "src" / "rfpt_rnea.c",
              fw / "include" / "rfpt_rnea.h", fw / "fmu" / "rfpt_fmu_core.c",
              fw / "fmu" / "rfpt_fmu_core.h",
              fw / "fmu" / WRAPPER[version]]:
        h.update(f.read_bytes())
    return h.hexdigest()


def instantiation_token(params: np.ndarray, version: str, precision: str,
                        source_hash: str) -> str:
    """GUID (FMI 2) / instantiation token (FMI 3): names parameters, sources, version and
    precision, so that a binary refuses a model description made for another one."""
    key = f"rfpt:{__version__}:{fingerprint(params)}:{version}:{precision}:{source_hash}"
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, key)) + "}"


def compiler_command() -> list[str]:
    """The C compiler: ``$CC`` if set (it may carry flags), else ``gcc``; checked on ``PATH``.

    Raises
    ------
    ValueError
        ``CC: C compiler 'x' not found`` when it is not on ``PATH`` (a one-line error, exit 2
        from the CLI).
    """
    cc = os.environ.get("CC", "").strip()
    cmd = shlex.split(cc) if cc else ["gcc"]
    if shutil.which(cmd[0]) is None:
        field = "CC" if cc else "CC (unset: gcc)"
        raise ValueError(f"{field}: C compiler {cmd[0]!r} not found on PATH; install gcc or "
                         f"set CC to a C99 compiler")
    return cmd


def export_fmu(scenario: Any, out: str | Path, *, fmi: str = "2", precision: str = "double",
               source: str = "") -> Path:
    """Build ``out/<name>.fmu``: the scenario's controller as a co-simulation FMU.

    Parameters
    ----------
    scenario : rfpt.experiments.Scenario
        A loaded scenario (its controller must be one the C port implements).
    out : str or Path
        Output folder (created).
    fmi : {"2", "3"}
        FMI version of the FMU.
    precision : {"double", "float"}
        ``RFPT_REAL`` of the compiled controller (the FMU's variables are always 64-bit).
    source : str
        Provenance for the configuration header (the scenario file).

    Returns
    -------
    Path
        The written ``.fmu``.

    Raises
    ------
    ValueError
        A field the FMU cannot honour: ``fmi``, ``precision``, ``controller.variant``
        (``lowpass_delay``), ``controller.guards``, or ``CC`` (no compiler); one line each.
    """
    fmi = choice("fmi", str(fmi), FMI_VERSIONS)
    precision = choice("precision", precision, PRECISIONS)
    config = scenario.controller
    params = packed_parameters(config)  # raises for what the C port does not implement
    real, ints = fmu_parameters(config)
    table = fmu_table(config)
    n = int(getattr(config, "n_joints", 1) or 1)
    cc = compiler_command()
    fw = firmware_dir()
    drive = drive_of(scenario)
    quantum = float(getattr(scenario.sensor, "quantum", 0.0) or 0.0)
    header = render_c_header(params, source=source or scenario.name, drive=drive,
                             quantum=quantum if np.isfinite(quantum) else 0.0,
                             rnea_joints=None if table is None else table.n_joints)
    identifier = model_identifier(scenario.name)
    token = instantiation_token(params, fmi, precision, _source_hash(fw, fmi))
    limits = limits_needed(params)
    if table is not None:  # the wrapper compiles firmware/src/rfpt_rnea.c in (RFPT_FMU_RNEA)
        limits.update({"RFPT_RNEA_MAX_JOINTS": table.n_joints, "RFPT_FMU_RNEA": 1})
    model_h = render_model_header(identifier, token, precision, real, ints,
                                  tau_acc_follows=getattr(config, "tau_acc", 0.0) is None,
                                  limits=limits, n_joints=n)
    description = (f"RFPT controller of scenario {scenario.name} "
                   f"({precision}, C99 firmware port)")
    md = render_model_description(fmi, identifier, token, description, real, ints,
                                  has_pwm=drive is not None, dt=float(config.dt),
                                  stop_time=float(scenario.duration), n_joints=n)
    sources = _sources(fw, fmi, identifier, table is not None)
    sources.update({HEADER_NAME: header, "rfpt_fmu_model.h": model_h})
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return _build(cc, fmi, identifier, sources, md, out)


def _sources(fw: Path, fmi: str, identifier: str, rnea: bool) -> dict[str, str]:
    """The FMU's ``sources/`` (the generated headers apart): the controller, the FMI wrapper
    and headers, the rigid-body table's RNEA for a URDF robot (``rnea``), FMI 3's build
    description."""
    fmu_dir = fw / "fmu"
    sources = {
        "rfpt.c": (fw / "src" / "rfpt.c").read_text(),
        "rfpt.h": (fw / "include" / "rfpt.h").read_text(),
        "rfpt_fmu_core.c": (fmu_dir / "rfpt_fmu_core.c").read_text(),
        "rfpt_fmu_core.h": (fmu_dir / "rfpt_fmu_core.h").read_text(),
        WRAPPER[fmi]: (fmu_dir / WRAPPER[fmi]).read_text(),
    }
    if rnea:
        sources["rfpt_rnea.c"] = (fw / "src" / "rfpt_rnea.c").read_text()
        sources["rfpt_rnea.h"] = (fw / "include" / "rfpt_rnea.h").read_text()
    for h in FMI_HEADERS[fmi]:
        sources[h] = (fmu_dir / f"fmi{fmi}" / h).read_text()
    if fmi == "3":
        sources["buildDescription.xml"] = render_build_description(identifier)
    return sources


def _build(cc: list[str], fmi: str, identifier: str, sources: dict[str, str], md: str,
           out: Path) -> Path:
    """Compile the one translation unit and zip the FMU into ``out`` (atomically)."""
    with tempfile.TemporaryDirectory(prefix="rfpt-fmu-") as tmp:
        src_dir = Path(tmp) / "sources"
        src_dir.mkdir()
        for name, text in sources.items():
            (src_dir / name).write_text(text)
        lib = Path(tmp) / f"{identifier}.so"
        cmd = [*cc, *FMU_CFLAGS, f"-I{src_dir}", str(src_dir / WRAPPER[fmi]), "-o", str(lib),
               "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0 or proc.stderr.strip():
            raise RuntimeError(f"FMU build failed ({' '.join(cmd)}):\n{proc.stderr}")
        fmu = out / f"{identifier}.fmu"
        part = out / f".{identifier}.fmu.{os.getpid()}"
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", md)
            z.write(lib, f"binaries/{PLATFORM_DIR[fmi]}/{identifier}.so")
            for name in sources:
                z.write(src_dir / name, f"sources/{name}")
            z.write(firmware_dir() / "fmu" / "LICENSE-FMI.txt",
                    "documentation/LICENSE-FMI.txt")
        os.replace(part, fmu)
    return fmu
