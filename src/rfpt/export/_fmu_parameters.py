"""The FMU's variables: value references (one axis and n joints), the controller parameters it
reports (tunable or compiled in) and their ranges, shared by ``rfpt_fmu_model.h`` and
``modelDescription.xml`` (``rfpt.export._fmu_text``)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._layout import Layout
from .._validate import ConfigError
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
from ..controllers._rfpt_layout import (
    MODEL_ARM2,
    MODEL_JOINTS,
    MODEL_KINDS,
    P_JOINTS,
    P_MODEL_KIND,
    PJ_MODEL,
    PJ_SIZE,
)
from ._header import packed_parameters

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



def _per_joint(value: Any, n: int) -> np.ndarray:
    """A scalar or per-joint setting as ``n`` floats."""
    return np.broadcast_to(np.asarray(value, dtype=float), (n,)).astype(float)


def fmu_table(config: Any) -> Any | None:
    """The rigid-body table an n-joint FMU carries as its model (a URDF robot's,
    ``rfpt.export._header.config_table``; in C ``rfpt_rnea_model`` of
    ``firmware/src/rfpt_rnea.c`` compiled into the FMU), or ``None``."""
    from ._header import config_table

    return config_table(config) if int(getattr(config, "n_joints", 1) or 1) > 1 else None


def _check_model(config: Any) -> np.ndarray:
    """The packed parameters of a controller whose model the FMU computes from the scenario
    alone; one-line errors for the others."""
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
    table = fmu_table(config)
    if table is not None:  # the C RNEA on the table: joint types it computes, or one line
        from ._rigid_body import check_c_joint_types

        check_c_joint_types(table, "controller.model")
    elif n > 1 and kind not in (MODEL_JOINTS, MODEL_ARM2, MODEL_KINDS["none"]):
        raise ConfigError("controller.model", "a model the FMU computes from the scenario "
                          "alone for rfpt export fmu (per-joint built-in models, the "
                          "closed-form arm 'arm2', 'none', or a URDF robot's rigid-body "
                          "table), not a model called in Python or a user's C function",
                          getattr(config.model, "name", type(config.model).__name__))
    return p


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
    p = _check_model(config)
    n = int(getattr(config, "n_joints", 1) or 1)
    kind = int(p[P_MODEL_KIND])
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
        table = fmu_table(config)
        if table is not None:
            ints.append(FmuParameter("model_table_size", int(table.data.size),
                                     "entries of the URDF robot's rigid-body table, the model "
                                     "(rfpt_rnea_model of firmware/src/rfpt_rnea.c; compiled "
                                     "in)"))
    top = VR_PARAM_REAL + len(real)
    if top > param_int_start(n):
        raise ConfigError("controller", f"at most {param_int_start(n) - VR_PARAM_REAL} real "
                          "parameters in an FMU", len(real))
    return [_ranged(x, dt) for x in real], ints
