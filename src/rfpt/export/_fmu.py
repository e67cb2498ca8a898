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

import dataclasses
import hashlib
import os
import re
import shlex
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from .. import __version__
from .._layout import Layout
from .._validate import choice
from ..controllers._common import DIAGNOSTIC_NAMES, FAULT_REASONS
from ..controllers._rfpt_config import (
    MODEL_PARAMETERS,
    MODELS,
    P_A_C,
    P_ADAPTIVE,
    P_B_C,
    P_DT,
    P_K_C,
    VARIANTS,
)
from ._header import c_literal, fingerprint, limits_needed, packed_parameters, render_c_header
from ._host import firmware_dir
from ._scenario import HEADER_NAME, drive_of

FMI_VERSIONS = ("2", "3")
"""Supported FMI versions (co-simulation)."""

PRECISIONS = ("double", "float")
"""``RFPT_REAL`` of the compiled controller."""

FMU_CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-ffp-contract=off", "-fPIC", "-shared",
              "-fvisibility=hidden")
"""Flags of the FMU binary: those of the host build (no fused multiply-add, as numba), and only
the FMI functions exported."""

PLATFORM_DIR = {"2": "linux64", "3": "x86_64-linux"}
"""Binary folder of a Linux x86-64 build, per FMI version."""

WRAPPER = {"2": "rfpt_fmi2.c", "3": "rfpt_fmi3.c"}
"""The one translation unit of the FMU, per FMI version."""

_FMI_HEADERS = {"2": ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
                "3": ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}

# Value references, declared once: rfpt_fmu_model.h receives them as RFPT_FMU_VR_* macros,
# which firmware/fmu/rfpt_fmu_core.c reads; modelDescription.xml is written from the same.
VR_TIME = 0
"""FMI 3 independent variable ``time`` [s]."""
VR_INPUTS = Layout(("q_measured", 1), ("q_nominal", 1), ("dq_nominal", 1), ("ddq_nominal", 1),
                   ("dq_measured", 1), ("ddq_measured", 1), start=1)
"""Inputs of one cycle (``rfpt_step``'s arguments)."""
VR_OUTPUTS = Layout(("u", 1), ("fault", 1), ("pwm", 1), start=10)
"""Outputs; ``pwm`` only with a PWM drive."""
VR_DIAG = Layout(*((name, 1) for name in DIAGNOSTIC_NAMES[:8]), start=20)
"""Internal signals of the latest cycle, in the order of ``rfpt_diag_t``."""
VR_PARAM_REAL = 100
"""First calculated real parameter (``fmu_parameters``)."""
VR_PARAM_INT = 200
"""First calculated integer parameter (one axis; ``VR_PARAM_INT_JOINTS`` for n joints)."""
VR_PARAM_INT_JOINTS = 900
"""First integer parameter of an n-joint FMU (its real parameters may pass 100 entries)."""
JOINT_STRIDE = 1000
"""An n-joint FMU: joint ``j``'s inputs, ``u``, ``fault`` and diagnostics sit at the one-axis
value references plus ``j * JOINT_STRIDE`` (joint 0's are the one-axis ones); time, ``pwm`` and
the parameters are in joint 0's block."""

ROLES = {"fixed": 0, "lambda": 1, "k_c": 2, "a_c": 3, "tau": 4, "tau_acc": 5,
         "joint_model": 6}
"""What a retune of a real parameter recomputes in ``firmware/fmu/rfpt_fmu_core.c``
(``RFPT_FMU_ROLE_*``): the joint's gains of eq. 7 (``lambda``), K_c, A_c, the joint's
compartment coefficients of eq. 22, 30 (``tau``, ``tau_acc``), an entry of the joint's
built-in model; ``fixed``: compiled in."""

INPUT_DESCRIPTIONS = {
    "q_measured": "sampled position at the control instant [m or rad, the scenario's unit]; "
                  "NaN: a failed read (bridged, docs/firmware.md)",
    "q_nominal": "nominal position at the control instant",
    "dq_nominal": "nominal velocity at the control instant",
    "ddq_nominal": "nominal acceleration at the control instant",
    "dq_measured": "measured velocity; read only with derivatives = measured",
    "ddq_measured": "measured acceleration; read only with derivatives = measured",
}


def param_int_start(n_joints: int) -> int:
    """First value reference of the integer parameters of an FMU of ``n_joints`` joints."""
    return VR_PARAM_INT if n_joints == 1 else VR_PARAM_INT_JOINTS


def joint_name(name: str, j: int, n_joints: int) -> str:
    """A per-joint variable's name: ``name`` for one axis, ``name[j+1]`` for n joints (FMI
    structured naming, 1-based like Modelica arrays)."""
    return name if n_joints == 1 else f"{name}[{j + 1}]"


def value_reference_macros(n_joints: int = 1) -> list[str]:
    """``#define RFPT_FMU_VR_*`` lines of every value reference (and the block sizes)."""
    consts = {"RFPT_FMU_VR_TIME": VR_TIME}
    for layout in (VR_INPUTS, VR_OUTPUTS):
        consts.update(layout.constants("RFPT_FMU_VR_"))
    consts.update({"RFPT_FMU_N_INPUTS": VR_INPUTS.size, "RFPT_FMU_VR_DIAG": VR_DIAG.start,
                   "RFPT_FMU_N_DIAG": VR_DIAG.size, "RFPT_FMU_VR_PARAM_REAL": VR_PARAM_REAL,
                   "RFPT_FMU_VR_PARAM_INT": param_int_start(n_joints),
                   "RFPT_FMU_N_JOINTS": n_joints, "RFPT_FMU_JOINT_STRIDE": JOINT_STRIDE})
    consts.update({f"RFPT_FMU_ROLE_{k.upper()}": v for k, v in ROLES.items()})
    return [f"#define {name} {value}" for name, value in consts.items()]


TUNING_RANGE = 1.0e3
"""How far a tunable parameter may be set from its exported value: within a factor
``TUNING_RANGE`` of it (Λ, K_c, A_c, τ, τ_acc, all > 0), Λ also at most ``max(Λ_0, 1/dt)``
(the prescription's time constant 1/Λ not below one control period), a model parameter within
``±TUNING_RANGE · max(|v_0|, 1)``.  The model description states each range as ``min`` and
``max``; the C core refuses a value outside it (fmiError, nothing changed)."""

FAULT_DESCRIPTION = "fault code of the latest cycle (enum rfpt_fault): " + "; ".join(
    f"{code} {reason}" for code, reason in sorted(FAULT_REASONS.items()))
"""The ``fault`` output's description: every code of ``rfpt.controllers._common``."""


@dataclass(frozen=True)
class FmuParameter:
    """One parameter of the FMU: name, value, description, whether an importer may set it
    (a tunable parameter, derived and armed in C) or only read it (a calculated parameter),
    the range a tunable one may take (``TUNING_RANGE``; a fixed one: its value), and what a
    retune recomputes (``role``, one of ``ROLES``) for which joint and model entry."""

    name: str
    value: float | int
    description: str
    tunable: bool = False
    min: float | None = None
    max: float | None = None
    role: str = "fixed"
    joint: int = 0
    index: int = 0

    @property
    def bounds(self) -> tuple[float, float]:
        """``(min, max)``: the stated range, or the value itself for a fixed parameter."""
        if self.min is None or self.max is None:
            return float(self.value), float(self.value)
        return float(self.min), float(self.max)


def _ranged(par: FmuParameter, dt: float) -> FmuParameter:
    """A tunable parameter with its ``TUNING_RANGE`` bounds."""
    if not par.tunable:
        return par
    v = float(par.value)
    if par.role == "joint_model":
        m = TUNING_RANGE * max(abs(v), 1.0)
        lo, hi = -m, m
    else:
        lo, hi = v / TUNING_RANGE, v * TUNING_RANGE
        if par.role == "lambda":
            hi = max(v, min(hi, 1.0 / dt))
    return dataclasses.replace(par, min=lo, max=hi)


def model_identifier(name: str) -> str:
    """C identifier (and file name) of the FMU for a scenario name."""
    ident = re.sub(r"[^A-Za-z0-9_]+", "_", name).strip("_") or "rfpt"
    return ident if not ident[0].isdigit() else "rfpt_" + ident


def _per_joint(value: Any, n: int) -> np.ndarray:
    """A scalar or per-joint setting as ``n`` floats."""
    return np.broadcast_to(np.asarray(value, dtype=float), (n,)).astype(float)


def fmu_parameters(config: Any) -> tuple[list[FmuParameter], list[FmuParameter]]:
    """Real and integer parameters the FMU reports, from a controller config.

    The values of ``dt``, ``k_c``, ``b_c``, ``a_c`` and the model's are the packed ones the
    binary is compiled with; ``lambda``, ``tau``, ``tau_acc`` are the config's (the binary holds
    the gains of eq. 7 and the compartment coefficients of eq. 22, 30 computed from them).
    Tunable (settable before initialization and between communication steps, derived in C
    and armed bumpless), each within its ``TUNING_RANGE`` bounds: ``lambda``, ``k_c``,
    ``a_c``, the built-in models' parameters, and ``tau``/``tau_acc`` with the exact
    discretization; ``dt``, ``b_c``, the closed-form arm's parameters and the integers are
    fixed.  With ``n > 1`` joints the per-joint ones are named ``lambda[1]`` .. ``lambda[n]``
    (likewise ``tau``, ``tau_acc``, ``model_<name>``).
    """
    from .._validate import ConfigError
    from ..controllers._rfpt_layout import (
        MODEL_ARM2,
        MODEL_JOINTS,
        MODEL_KINDS,
        P_JOINTS,
        P_MODEL_KIND,
        PJ_MODEL,
        PJ_SIZE,
    )
    from ..plants._model import Model

    if isinstance(getattr(config, "model", None), Model):
        raise ConfigError("controller.model", "a built-in model for rfpt export fmu (the FMU "
                          "is built from the scenario alone, without C code for a user "
                          "model)", config.model.name)
    p = packed_parameters(config)
    n = int(getattr(config, "n_joints", 1) or 1)
    kind = int(p[P_MODEL_KIND])
    if n == 1 and not (isinstance(config.model, str) and config.model in MODELS):
        raise ConfigError("controller.model", "a one-axis controller with a built-in model "
                          f"({', '.join(repr(m) for m in MODELS)}) for rfpt export fmu",
                          getattr(config.model, "name", config.model))
    if n > 1 and kind not in (MODEL_JOINTS, MODEL_ARM2, MODEL_KINDS["none"]):
        raise ConfigError("controller.model", "a model the FMU computes from the scenario "
                          "alone for rfpt export fmu (per-joint built-in models, the "
                          "closed-form arm 'arm2', or 'none'; a URDF robot's rigid-body "
                          "table goes to C by rfpt export c), not a model called in Python "
                          "or a user's C function", getattr(config.model, "name",
                                                            type(config.model).__name__))
    dt = float(p[P_DT])
    per = "" if n == 1 else " of joint {j}"
    real = [FmuParameter("dt", dt, "control period [s]")]
    lam = _per_joint(config.lambda_, n)
    real += [FmuParameter(joint_name("lambda", j, n), float(lam[j]),
                          "Lambda of eq. 14 [1/s]" + per.format(j=j + 1), tunable=True,
                          role="lambda", joint=j) for j in range(n)]
    adaptive = int(p[P_ADAPTIVE])  # 0 for CTCConfig (no deformation, no compartments)
    if hasattr(config, "k_c"):
        follows = config.tau_acc is None
        tau = _per_joint(config.tau, n)
        tau_acc = tau if follows else _per_joint(config.tau_acc, n)
        # rfpt_compartment_coefficients: the exact double compartment only (not the euler
        # discretization, not the low-passes of lowpass_delay)
        exact = config.discretization == "exact" and config.variant != "lowpass_delay"
        note = " (follows tau until set)" if follows else ""
        real += [FmuParameter("k_c", float(p[P_K_C]), "K_c of eq. 15", tunable=True,
                              role="k_c"),
                 FmuParameter("b_c", float(p[P_B_C]), "B_c of eq. 15 (-1 or +1)"),
                 FmuParameter("a_c", float(p[P_A_C]), "A_c of eq. 15", tunable=True,
                              role="a_c")]
        for j in range(n):
            real += [FmuParameter(joint_name("tau", j, n), float(tau[j]),
                                  "compartment time constant of eq. 22 on q, dq [s]"
                                  + per.format(j=j + 1), tunable=exact, role="tau", joint=j),
                     FmuParameter(joint_name("tau_acc", j, n), float(tau_acc[j]),
                                  "compartment time constant on the accelerations [s]"
                                  + per.format(j=j + 1) + note, tunable=exact,
                                  role="tau_acc", joint=j)]
    if n == 1:
        for i, name in enumerate(MODEL_PARAMETERS[config.model]):
            real.append(FmuParameter(f"model_{name}", float(config.model_params[name]),
                                     f"approximate model ({config.model}) parameter {name}",
                                     tunable=True, role="joint_model", index=i))
    elif kind == MODEL_JOINTS:
        names = MODEL_PARAMETERS[config.model]
        for j in range(n):
            base = P_JOINTS + j * PJ_SIZE + PJ_MODEL
            for i, name in enumerate(names):
                real.append(FmuParameter(
                    joint_name(f"model_{name}", j, n), float(p[base + i]),
                    f"approximate model ({config.model}) parameter {name} of joint {j + 1}",
                    tunable=True, role="joint_model", joint=j, index=i))
    elif kind == MODEL_ARM2:
        arm = config.arm
        for f in dataclasses.fields(arm):
            real.append(FmuParameter(f"arm_{f.name}", float(getattr(arm, f.name)),
                                     f"closed-form arm model parameter {f.name} (SI units; "
                                     "compiled in)"))
    variant = getattr(config, "variant", "exact_delay")
    ints = [FmuParameter("order", int(config.order), "prescription order (eq. 7; 3: eq. 14)"),
            FmuParameter("variant", int(VARIANTS[variant]),
                         ", ".join(f"{v} {k}" for k, v in VARIANTS.items())),
            FmuParameter("adaptive", adaptive, "1: RFPT deformation eq. 15; 0: plain CTC")]
    if n == 1:
        ints.append(FmuParameter("model_kind", int(MODELS[config.model]),
                                 "0 van_der_pol (eq. 31), 1 affine (eq. 33)"))
    else:
        ints += [FmuParameter("n_joints", n, "joints of the controller"),
                 FmuParameter("model_kind", kind, ", ".join(
                     f"{v} {k}" for k, v in MODEL_KINDS.items()))]
    top = VR_PARAM_REAL + len(real)
    if top > param_int_start(n):
        raise ConfigError("controller", f"at most {param_int_start(n) - VR_PARAM_REAL} real "
                          "parameters in an FMU", len(real))
    return [_ranged(x, dt) for x in real], ints


def _source_hash(fw: Path, version: str) -> str:
    h = hashlib.sha256()
    for f in [fw / "src" / "rfpt.c", fw / "include" / "rfpt.h",
              fw / "fmu" / "rfpt_fmu_core.c", fw / "fmu" / "rfpt_fmu_core.h",
              fw / "fmu" / WRAPPER[version]]:
        h.update(f.read_bytes())
    return h.hexdigest()


def instantiation_token(params: np.ndarray, version: str, precision: str,
                        source_hash: str) -> str:
    """GUID (FMI 2) / instantiation token (FMI 3): names parameters, sources, version and
    precision, so that a binary refuses a model description made for another one."""
    key = f"rfpt:{__version__}:{fingerprint(params)}:{version}:{precision}:{source_hash}"
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, key)) + "}"


def _c_array(name: str, items: list[str]) -> list[str]:
    """A ``#define NAME { a, b, ... }`` initializer, one item per line."""
    body = [f"    {item}{',' if i + 1 < len(items) else ''} \\" for i, item in enumerate(items)]
    return [f"#define {name} {{ \\", *body, "}"]


def tunable_macros(real: list[FmuParameter], tau_acc_follows: bool) -> list[str]:
    """``#define`` lines that tell ``rfpt_fmu_core.c`` what each real parameter is: its role
    (``ROLES``), joint and model entry."""
    lines = [f"#define RFPT_FMU_N_PARAM_REAL {len(real)}",
             *_c_array("RFPT_FMU_PARAM_REAL_ROLE",
                       [f"{ROLES[x.role] if x.tunable else 0} /* {x.name} */" for x in real]),
             *_c_array("RFPT_FMU_PARAM_REAL_JOINT", [f"{x.joint} /* {x.name} */" for x in real]),
             *_c_array("RFPT_FMU_PARAM_REAL_INDEX", [f"{x.index} /* {x.name} */" for x in real])]
    if tau_acc_follows:
        lines.append("#define RFPT_FMU_TAU_ACC_FOLLOWS 1 /* tau_acc = tau until set itself */")
    return lines


def render_model_header(identifier: str, token: str, precision: str,
                        real: list[FmuParameter], ints: list[FmuParameter], *,
                        tau_acc_follows: bool = False,
                        limits: dict[str, int] | None = None, n_joints: int = 1) -> str:
    """Text of ``rfpt_fmu_model.h``: identifier, token, precision, the compile-time limits of
    ``rfpt.h`` the configuration needs (``limits``: ``rfpt.export._header.limits_needed``;
    the FMU is one translation unit that includes this file first) and parameter values."""
    lines = ["/* rfpt_fmu_model.h: this FMU, generated by `rfpt export fmu`.  Do not edit. */",
             "#ifndef RFPT_FMU_MODEL_H", "#define RFPT_FMU_MODEL_H", ""]
    if precision == "float":
        lines += ["#ifndef RFPT_USE_FLOAT", "#define RFPT_USE_FLOAT", "#endif", ""]
    for name, value in sorted((limits or {}).items()):
        lines += [f"#define {name} {value}"]
    lines += [f'#define RFPT_FMU_MODEL_IDENTIFIER "{identifier}"',
              f'#define RFPT_FMU_TOKEN "{token}"',
              "", "/* value references (rfpt.export._fmu) */",
              *value_reference_macros(n_joints), "",
              "/* real parameters, value references RFPT_FMU_VR_PARAM_REAL.. */",
              *_c_array("RFPT_FMU_PARAM_REAL_VALUES",
                        [f"{c_literal(x.value)} /* {x.name} = {x.value!r} */" for x in real]),
              *_c_array("RFPT_FMU_PARAM_REAL_TUNABLE",
                        [f"{int(x.tunable)} /* {x.name} */" for x in real]),
              "/* the min and max of the model description (a fixed one: its value) */",
              *_c_array("RFPT_FMU_PARAM_REAL_MIN",
                        [f"{c_literal(x.bounds[0])} /* {x.name} */" for x in real]),
              *_c_array("RFPT_FMU_PARAM_REAL_MAX",
                        [f"{c_literal(x.bounds[1])} /* {x.name} */" for x in real]),
              *tunable_macros(real, tau_acc_follows),
              "/* calculated parameters, value references RFPT_FMU_VR_PARAM_INT.. */",
              *_c_array("RFPT_FMU_PARAM_INT_VALUES",
                        [f"{int(x.value)} /* {x.name} */" for x in ints]),
              "", "#endif", ""]
    return "\n".join(lines)


def _xml_real(version: str, name: str, vr: int, causality: str, variability: str,
              description: str, *, start: float | None = None, initial: str | None = None,
              integer: bool = False, bounds: tuple[float, float] | None = None) -> str:
    attrs = (f"name={quoteattr(name)} valueReference=\"{vr}\" causality=\"{causality}\" "
             f"variability=\"{variability}\"")
    if initial is not None:
        attrs += f" initial=\"{initial}\""
    attrs += f" description={quoteattr(description)}"
    start_attr = "" if start is None else f" start=\"{start!r}\""
    if bounds is not None:
        start_attr = f" min=\"{bounds[0]!r}\" max=\"{bounds[1]!r}\"" + start_attr
    if version == "2":
        tag = "Integer" if integer else "Real"
        return (f"    <ScalarVariable {attrs}>\n      <{tag}{start_attr}/>\n"
                f"    </ScalarVariable>")
    tag = "Int32" if integer else "Float64"
    return f"    <{tag} {attrs}{start_attr}/>"


def render_model_description(version: str, identifier: str, token: str, description: str,
                             real: list[FmuParameter], ints: list[FmuParameter], *,
                             has_pwm: bool, dt: float, stop_time: float,
                             n_joints: int = 1) -> str:
    """Text of ``modelDescription.xml`` (FMI 2.0 or 3.0 co-simulation); ``n_joints > 1``:
    the per-joint variables ``name[j]`` (``JOINT_STRIDE``, structured naming)."""
    n = n_joints
    variables: list[tuple[int, str]] = []  # (value reference, xml)
    vr_u, vr_fault, vr_pwm = VR_OUTPUTS.offsets("u", "fault", "pwm")
    outputs: list[int] = []
    out_init = "exact"
    for j in range(n):
        off = j * JOINT_STRIDE
        of = "" if n == 1 else f" (joint {j + 1})"
        for name, vr, _ in VR_INPUTS.items():
            variables.append((vr + off, _xml_real(
                version, joint_name(name, j, n), vr + off, "input", "continuous",
                INPUT_DESCRIPTIONS[name] + of, start=0.0)))
        variables.append((vr_u + off, _xml_real(
            version, joint_name("u", j, n), vr_u + off, "output", "discrete",
            "control input Q of the latest cycle (eq. 3: force [N], torque, or the command "
            "of eq. 33), held until the next control instant, clamped to +-guards.u_limit"
            + of, start=0.0, initial=out_init)))
        variables.append((vr_fault + off, _xml_real(
            version, joint_name("fault", j, n), vr_fault + off, "output", "discrete",
            FAULT_DESCRIPTION + of, start=0, initial=out_init, integer=True,
            bounds=(min(FAULT_REASONS), max(FAULT_REASONS)))))
        outputs += [vr_u + off, vr_fault + off]
        if has_pwm and j == 0:
            variables.append((vr_pwm, _xml_real(
                version, "pwm", vr_pwm, "output", "discrete",
                "signed PWM duty of eq. 34 for u", start=0, initial=out_init, integer=True)))
            outputs.append(vr_pwm)
        for name, vr, _ in VR_DIAG.items():
            variables.append((vr + off, _xml_real(
                version, joint_name(name, j, n), vr + off, "local", "discrete",
                f"internal signal {name} of the latest cycle{of}", start=0.0,
                initial="exact")))
    vr_int = param_int_start(n)
    for i, par in enumerate(real):
        if par.tunable:
            variables.append((VR_PARAM_REAL + i, _xml_real(
                version, par.name, VR_PARAM_REAL + i, "parameter", "tunable",
                f"{par.description}; tunable (bumpless, from the next control cycle) within "
                f"{par.bounds[0]!r}..{par.bounds[1]!r}", start=par.value, initial="exact",
                bounds=par.bounds)))
        else:
            variables.append((VR_PARAM_REAL + i, _xml_real(
                version, par.name, VR_PARAM_REAL + i, "calculatedParameter", "fixed",
                f"{par.description}; compiled in: {par.value!r}", initial="calculated")))
    for i, par in enumerate(ints):
        variables.append((vr_int + i, _xml_real(
            version, par.name, vr_int + i, "calculatedParameter", "fixed",
            f"{par.description}; compiled in: {par.value!r}", initial="calculated",
            integer=True)))
    initial_unknowns = [VR_PARAM_REAL + i for i, x in enumerate(real) if not x.tunable] + \
        [vr_int + i for i in range(len(ints))]
    index = {vr: k + 1 for k, (vr, _) in enumerate(variables)}
    gen = f"rfpt {__version__}"
    exp = f"  <DefaultExperiment startTime=\"0.0\" stopTime=\"{stop_time!r}\" " \
          f"stepSize=\"{dt!r}\"/>"
    head = ['<?xml version="1.0" encoding="UTF-8"?>']
    naming = "flat" if n == 1 else "structured"
    if version == "2":
        head.append(
            f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(identifier)} '
            f'guid="{token}" description={quoteattr(description)} generationTool="{gen}" '
            f'variableNamingConvention="{naming}" numberOfEventIndicators="0">')
        head += [f'  <CoSimulation modelIdentifier="{identifier}" '
                 'canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" '
                 'canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="false">',
                 "    <SourceFiles>", f'      <File name="{WRAPPER["2"]}"/>',
                 "    </SourceFiles>", "  </CoSimulation>", exp, "  <ModelVariables>"]
        body = [x for _, x in variables]
        tail = ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
        tail += [f'      <Unknown index="{index[vr]}" dependencies=""/>' for vr in outputs]
        tail += ["    </Outputs>", "    <InitialUnknowns>"]
        tail += [f'      <Unknown index="{index[vr]}" dependencies=""/>'
                 for vr in initial_unknowns]
        tail += ["    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>", ""]
    else:
        head.append(
            f'<fmiModelDescription fmiVersion="3.0" modelName={quoteattr(identifier)} '
            f'instantiationToken="{token}" description={quoteattr(description)} '
            f'generationTool="{gen}" variableNamingConvention="{naming}">')
        head += [f'  <CoSimulation modelIdentifier="{identifier}" '
                 'canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true" '
                 'canSerializeFMUState="true" providesIntermediateUpdate="false" '
                 'hasEventMode="false" canReturnEarlyAfterIntermediateUpdate="false"/>',
                 exp, "  <ModelVariables>"]
        body = [f'    <Float64 name="time" valueReference="{VR_TIME}" causality="independent" '
                'variability="continuous" description="simulation time [s]"/>']
        body += [x for _, x in variables]
        tail = ["  </ModelVariables>", "  <ModelStructure>"]
        tail += [f'    <Output valueReference="{vr}" dependencies=""/>' for vr in outputs]
        tail += [f'    <InitialUnknown valueReference="{vr}" dependencies=""/>'
                 for vr in initial_unknowns]
        tail += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(head + body + tail)


def render_build_description(identifier: str) -> str:
    """Text of the FMI 3 ``sources/buildDescription.xml``."""
    flags = " ".join(f for f in FMU_CFLAGS if f not in ("-fPIC", "-shared"))
    return "\n".join([
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<fmiBuildDescription fmiVersion="3.0">',
        f'  <BuildConfiguration modelIdentifier="{identifier}">',
        f'    <SourceFileSet language="C99" compilerOptions="{flags}">',
        f'      <SourceFile name="{WRAPPER["3"]}"/>',
        "    </SourceFileSet>",
        '    <Library name="m"/>',
        "  </BuildConfiguration>",
        "</fmiBuildDescription>", ""])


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
    cc = compiler_command()
    fw = firmware_dir()
    fmu_dir = fw / "fmu"
    drive = drive_of(scenario)
    quantum = float(getattr(scenario.sensor, "quantum", 0.0) or 0.0)
    header = render_c_header(params, source=source or scenario.name, drive=drive,
                             quantum=quantum if np.isfinite(quantum) else 0.0)
    identifier = model_identifier(scenario.name)
    token = instantiation_token(params, fmi, precision, _source_hash(fw, fmi))
    real, ints = fmu_parameters(config)
    model_h = render_model_header(identifier, token, precision, real, ints,
                                  tau_acc_follows=getattr(config, "tau_acc", 0.0) is None,
                                  limits=limits_needed(params),
                                  n_joints=int(getattr(config, "n_joints", 1) or 1))
    description = (f"RFPT controller of scenario {scenario.name} "
                   f"({precision}, C99 firmware port)")
    md = render_model_description(fmi, identifier, token, description, real, ints,
                                  has_pwm=drive is not None, dt=float(config.dt),
                                  stop_time=float(scenario.duration),
                                  n_joints=int(getattr(config, "n_joints", 1) or 1))
    sources = {
        "rfpt.c": (fw / "src" / "rfpt.c").read_text(),
        "rfpt.h": (fw / "include" / "rfpt.h").read_text(),
        "rfpt_fmu_core.c": (fmu_dir / "rfpt_fmu_core.c").read_text(),
        "rfpt_fmu_core.h": (fmu_dir / "rfpt_fmu_core.h").read_text(),
        WRAPPER[fmi]: (fmu_dir / WRAPPER[fmi]).read_text(),
        HEADER_NAME: header,
        "rfpt_fmu_model.h": model_h,
    }
    for h in _FMI_HEADERS[fmi]:
        sources[h] = (fmu_dir / f"fmi{fmi}" / h).read_text()
    if fmi == "3":
        sources["buildDescription.xml"] = render_build_description(identifier)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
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
            z.write(fmu_dir / "LICENSE-FMI.txt", "documentation/LICENSE-FMI.txt")
        os.replace(part, fmu)
    return fmu
