"""C configuration header of the firmware controller, generated from the packed parameters.

The header holds the very numbers ``RFPTConfig.pack`` (or ``CTCConfig.pack``) produces, for one
axis or ``n`` joints, written as exact C99 hexadecimal floating literals in the struct
``rfpt_params_t`` of ``firmware/include/rfpt.h`` (whose fields follow the layouts ``PARAMS``,
``JOINT_PARAMS`` and the vector model's parameters of ``rfpt.controllers._rfpt_config``), so
that the simulated and the deployed controller cannot drift apart: nothing is recomputed here,
in particular not the compartment coefficients (eq. 22, 30).  It also holds the packed array
itself and the compile-time limits the configuration needs (``RFPT_MAX_JOINTS`` ...).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import _validate as check
from .._output import write_text
from ..blocks import MAX_ORDER as _BLOCKS_MAX_ORDER
from ..controllers import CTCConfig, RFPTConfig
from ..controllers._common import HISTORY, MAX_SUBSTITUTED
from ..controllers._guards import GLOBAL_GUARDS, GUARD_INTEGER_FIELDS, INT32_MAX, JOINT_GUARDS
from ..controllers._rfpt_config import (
    JOINT_PARAMS,
    MAX_JOINTS,
    MAX_MODEL_PARAMS,
    MODEL_KINDS,
    MODEL_PYTHON,
    MODEL_USER,
    P_DELAY,
    P_DT,
    P_GUARDS,
    P_JOINTS,
    P_MODEL_KIND,
    P_MODEL_REF,
    P_MODEL_SIZE,
    P_N,
    P_VARIANT,
    PARAMS,
    PJ_GUARDS,
    PJ_SIZE,
    VARIANT_LOWPASS_DELAY,
    n_params,
)
from ._c_text import c_literal, fingerprint

MAX_ORDER = JOINT_PARAMS.width("gains")
"""Gains the firmware stores per joint (``RFPT_MAX_ORDER``)."""
assert MAX_ORDER == _BLOCKS_MAX_ORDER

INT_FIELDS = ("n_joints", "variant", "order", "deformation", "sigmoid", "filter_position",
              "filter_velocity", "derivatives", "adaptive", "anti_windup", "delay",
              "model_kind", "model_size", "model_ref")
"""Parameter fields (global and per joint) that are ``int32_t`` in ``rfpt_params_t``."""
COMPARTMENT_FIELDS = ("phi00", "phi10", "phi11", "gamma0", "gamma1", "inv_tau")
"""Members of ``rfpt_compartment_t``, in the packed order of ``filter_qv`` / ``filter_acc``."""
LOWPASS_FIELDS = ("phi", "gamma", "inv_tau")
"""Members of ``rfpt_lowpass_t``, in the packed order of ``lowpass_qv`` / ``lowpass_acc``."""
STRUCT_FIELDS = {"guards": tuple(GLOBAL_GUARDS.fields)}
"""Global parameter fields that are C structs, with their members in packed order."""
JOINT_STRUCT_FIELDS = {"filter_qv": COMPARTMENT_FIELDS, "filter_acc": COMPARTMENT_FIELDS,
                       "lowpass_qv": LOWPASS_FIELDS, "lowpass_acc": LOWPASS_FIELDS,
                       "guards": tuple(JOINT_GUARDS.fields)}
"""Per-joint parameter fields that are C structs, with their members in packed order."""

C_DEFAULT_LIMITS = {"RFPT_MAX_JOINTS": 1, "RFPT_MAX_MODEL_SIZE": 8, "RFPT_MAX_DELAY_SAMPLES": 0}
"""The compile-time limits of ``rfpt.h`` without any ``-D`` (a one-axis firmware)."""


@dataclass(frozen=True)
class DriveSettings:
    """PWM drive of eq. 34 as the firmware applies it.

    Attributes
    ----------
    pwm_max : int
        Largest duty (255 for the 8-bit PWM of eq. 34).
    polarity : int
        +1 when a positive command drives the motor in the positive direction, else -1.
    """

    pwm_max: int = 255
    polarity: int = 1

    def __post_init__(self) -> None:
        check.integer("pwm_max", self.pwm_max, ge=1, le=INT32_MAX)
        check.sign("polarity", self.polarity)


def layout_macros() -> str:
    """The packed-layout block of ``firmware/include/rfpt.h`` (``RFPT_P_*``, ``RFPT_PJ_*``,
    ``RFPT_GG_*``, ``RFPT_JG_*``), rendered from the Python layouts; a test checks that the
    header holds exactly this text."""
    consts = dict(PARAMS.constants("RFPT_P_"))
    consts["RFPT_P_JOINTS"] = P_JOINTS
    consts.update(JOINT_PARAMS.constants("RFPT_PJ_"))
    consts["RFPT_PJ_SIZE"] = PJ_SIZE
    consts.update(GLOBAL_GUARDS.constants("RFPT_GG_"))
    consts.update(JOINT_GUARDS.constants("RFPT_JG_"))
    return "\n".join(f"#define {name} {value}" for name, value in consts.items())


def joint_count(p: np.ndarray) -> int:
    """Joints of a packed block."""
    return int(p[P_N])


def model_size(p: np.ndarray) -> int:
    """Entries of the vector model's parameters of a packed block."""
    return int(p[P_MODEL_SIZE])


def packed_entry_names(n_joints: int, n_model: int = 0) -> list[str]:
    """Name of every entry of a packed block: ``k_c``, ``guards[1]``, ``joint0.gains[2]``,
    ``model[0]`` ..."""
    return PARAMS.entry_names() + [f"joint{j}.{e}" for j in range(n_joints)
                                   for e in JOINT_PARAMS.entry_names()] + \
        [f"model[{i}]" for i in range(n_model)]


def limits_needed(p: np.ndarray) -> dict[str, int]:
    """The compile-time limits of ``rfpt.h`` a packed block needs beyond the defaults
    (``RFPT_MAX_JOINTS``, ``RFPT_MAX_MODEL_SIZE``, ``RFPT_MAX_DELAY_SAMPLES``)."""
    need = {"RFPT_MAX_JOINTS": joint_count(p), "RFPT_MAX_MODEL_SIZE": model_size(p),
            # lowpass_delay is compiled in builds with delay lines (at least one entry)
            "RFPT_MAX_DELAY_SAMPLES": max(int(p[P_DELAY]), 1)
            if int(p[P_VARIANT]) == VARIANT_LOWPASS_DELAY else 0}
    return {k: v for k, v in need.items() if v > C_DEFAULT_LIMITS[k]}


def limit_flags(limits: dict[str, int]) -> list[str]:
    """``-D`` flags of the limits (``limits_needed``) for every file of a firmware."""
    return [f"-D{name}={value}" for name, value in sorted(limits.items())]


def header_flags(header: str | Path) -> list[str]:
    """The ``-D`` flags a generated header says its configuration needs
    (``PREFIX_CFLAGS``), for the builds of this package."""
    text = Path(header).read_text()
    m = re.search(r'#define [A-Z][A-Z0-9_]*_CFLAGS "([^"]*)"', text)
    return m.group(1).split() if m and m.group(1) else []


def packed_parameters(config) -> np.ndarray:
    """The packed parameters of an ``RFPTConfig``/``CTCConfig`` as the C firmware runs them:
    its ``pack()`` (one axis or ``n`` joints), a model called in Python (an ``rfpt.Model``
    numba does not compile, a robot model object) being the C model hook (``MODEL_USER``, the
    user's C function ``rfpt_user_model``; ``rfpt.export._user_model``) like a compiled
    ``rfpt.Model``; a robot model with a rigid-body table (``config_table``: a URDF's) is the
    hook ``rfpt_rnea_model`` with the table as the vector model's parameters.

    Raises
    ------
    ValueError
        Another config type.
    """
    pack = getattr(config, "pack", None)
    if pack is None or not isinstance(config, RFPTConfig | CTCConfig):
        raise ValueError(f"controller config must be an RFPTConfig or CTCConfig, got "
                         f"{type(config).__name__}")
    p = np.array(pack(), dtype=float)
    table = config_table(config)
    if table is not None:  # in C: rfpt_rnea_model on the table, the vector model's parameters
        p = np.concatenate([p[:P_JOINTS + int(p[P_N]) * PJ_SIZE], table.data])
        p[P_MODEL_KIND] = MODEL_USER
        p[P_MODEL_REF] = 0.0
        p[P_MODEL_SIZE] = table.data.size
    elif int(p[P_MODEL_KIND]) == MODEL_PYTHON:  # in C: the user's function, like any hook
        p[P_MODEL_KIND] = MODEL_USER
        p[P_MODEL_REF] = 0.0
    return p


def config_table(config) -> object | None:
    """The rigid-body table a controller config's robot model computes
    (``rfpt.export._rigid_body.model_table``), or ``None``."""
    from ._rigid_body import model_table

    model = getattr(config, "model", None)
    return None if model is None or isinstance(model, str) else model_table(model)


def _int_value(p: np.ndarray, index: int, name: str) -> int:
    v = float(p[index])
    if not (v.is_integer() and abs(v) <= INT32_MAX):
        raise ValueError(f"packed parameter {name} (index {index}) must be a whole number "
                         f"that fits an int32_t, got {v!r}")
    return int(v)


def _members(p: np.ndarray, off: int, names: tuple[str, ...], where: str,
             ints: tuple[str, ...] = ()) -> str:
    items = []
    for j, member in enumerate(names):
        if member in ints:
            items.append(f".{member} = {_int_value(p, off + j, f'{where}.{member}')}")
        else:
            items.append(f".{member} = {c_literal(p[off + j])}")
    return "{" + ", ".join(items) + "}"


def _field(p: np.ndarray, layout, base: int, name: str, structs: dict, where: str) -> str:
    """The designated initializer of one field of ``layout`` at ``base``."""
    off, width = base + layout.offset(name), layout.width(name)
    if name in INT_FIELDS:
        return f".{name} = {_int_value(p, off, where + name)}"
    if name in structs:
        return f".{name} = " + _members(p, off, structs[name], where + name,
                                        GUARD_INTEGER_FIELDS)
    if width > 1:
        return f".{name} = {{" + ", ".join(c_literal(p[off + j]) for j in range(width)) + "}"
    return f".{name} = {c_literal(p[off])} /* {float(p[off])!r} */"


def _check_packed(p: np.ndarray) -> tuple[int, int]:
    """``(n_joints, model_size)`` of a packed block whose entries are all usable literals."""
    if p.ndim != 1 or p.size < P_JOINTS + PJ_SIZE:
        raise ValueError(f"packed parameters must have at least {P_JOINTS + PJ_SIZE} entries "
                         f"(one joint), got shape {p.shape}")
    n, m = p[P_N], p[P_MODEL_SIZE]
    if not (float(n).is_integer() and 1 <= n <= MAX_JOINTS and float(m).is_integer()
            and m >= 0):
        raise ValueError(f"packed parameters: n_joints (index {P_N}) must be 1..{MAX_JOINTS} "
                         f"and model_size (index {P_MODEL_SIZE}) a count, got {n!r}, {m!r}")
    n, m = int(n), int(m)
    if p.size != n_params(n, m):
        raise ValueError(f"packed parameters must have {n_params(n, m)} entries ({n} joints, "
                         f"{m} model parameters), got {p.size}")
    names = packed_entry_names(n, m)
    guard_entries = set(range(P_GUARDS, P_GUARDS + GLOBAL_GUARDS.size))
    for j in range(n):
        g0 = P_JOINTS + j * PJ_SIZE + PJ_GUARDS
        guard_entries |= set(range(g0, g0 + JOINT_GUARDS.size))
    bad = [i for i in range(p.size) if not (math.isfinite(p[i]) or (
        i in guard_entries and p[i] == math.inf))]  # inf: a guard off
    if bad:
        raise ValueError(f"packed parameters must be finite, got {p[bad[0]]!r} at index "
                         f"{bad[0]} ({names[bad[0]]})")
    return n, m


def render_c_header(p: np.ndarray, *, prefix: str = "RFPT_CONFIG", source: str = "",
                    drive: DriveSettings | None = None, quantum: float = 0.0,
                    model_fn: str | None = None, rnea_joints: int | None = None) -> str:
    """Text of the configuration header for the packed parameters ``p``.

    Parameters
    ----------
    p : ndarray
        Packed parameters (``packed_parameters``, one axis or ``n`` joints), used verbatim.
    prefix : str
        Prefix of every macro; ``PREFIX_INIT`` initializes an ``rfpt_params_t``.
    source : str
        Where the configuration came from (scenario file), for the header's comment.
    drive : DriveSettings, optional
        PWM settings of eq. 34 to emit as ``PREFIX_PWM_MAX`` and ``PREFIX_PWM_POLARITY``.
    quantum : float
        Encoder resolution [rad or m per count]; emitted as ``PREFIX_POSITION_PER_COUNT``
        when > 0.
    model_fn : str, optional
        The C function of a user approximate model (``rfpt_user_model``): the header includes
        its prototype header and sets ``.model_fn`` to it (else ``NULL``).
    rnea_joints : int, optional
        The vector model's parameters are the rigid-body table of ``rnea_joints`` joints
        (``packed_parameters`` of a URDF robot): the header includes ``rfpt_rnea.h``, sets
        ``.model_fn = rfpt_rnea_model`` (``.model_ctx = NULL``: the hook reads the table from
        ``vector_model``), names ``PREFIX_MODEL_TABLE_SIZE`` for ``rfpt_rnea_table_check``,
        the source to link (``PREFIX_SOURCES``) and ``-DRFPT_RNEA_MAX_JOINTS`` in
        ``PREFIX_CFLAGS``.
    """
    if not re.fullmatch(r"[A-Z][A-Z0-9_]*", prefix):
        raise ValueError(f"prefix must be an upper-case C identifier, got {prefix!r}")
    p = np.asarray(p, dtype=float)
    n, m = _check_packed(p)
    limits = limits_needed(p)
    flags = limit_flags(limits)
    if rnea_joints is not None:
        from ..plants._rigid_body import table_size

        if model_fn is not None or int(p[P_MODEL_KIND]) != MODEL_USER or \
                m != table_size(int(rnea_joints)):
            raise ValueError("rnea_joints: the table is the vector model of a block of model "
                             "kind RFPT_MODEL_USER without another model_fn")
        flags.append(f"-DRFPT_RNEA_MAX_JOINTS={int(rnea_joints)}")
    lines = _preamble(p, prefix, source, flags, limits, model_fn, rnea_joints)
    lines += _definitions(p, prefix, drive, quantum, rnea_joints)
    lines += ["", f"/* static const rfpt_params_t params = {prefix}_INIT; */",
              f"#define {prefix}_INIT {{ \\", *_initializer(p, model_fn, rnea_joints), "",
              "/* The packed parameter array itself (rfpt.controllers._rfpt_config layouts; "
              "rfpt_params_unpack). */",
              f"#define {prefix}_N_PACKED {p.size}",
              f"#define {prefix}_PACKED {{ \\"]
    for i in range(0, p.size, 4):
        chunk = ", ".join(c_literal(v) for v in p[i:i + 4])
        tail = ", \\" if i + 4 < p.size else " }"
        lines.append(f"    {chunk}{tail}")
    lines += ["", f"#endif /* {prefix}_H */", ""]
    return "\n".join(lines)


def _preamble(p: np.ndarray, prefix: str, source: str, flags: list[str],
              limits: dict[str, int], model_fn: str | None,
              rnea_joints: int | None) -> list[str]:
    """The header's comment, guard, compile-time limits, includes and version checks."""
    n = int(p[P_N])
    guard = f"{prefix}_H"
    kind = {v: k for k, v in MODEL_KINDS.items()}.get(int(p[P_MODEL_KIND]), "?")
    lines = [
        f"/* {prefix}: RFPT controller configuration ({n} joint{'s' if n > 1 else ''}, model "
        f"'{kind}'), generated by `rfpt export c`.",
        f" * Source: {source or '(a controller config object)'}",
        f" * Fingerprint (SHA-256 of the packed float64 parameters): {fingerprint(p)}",
        " * Do not edit: regenerate it from the scenario so that simulated and deployed",
        " * controller stay the same.  Values are exact hexadecimal literals of the Python",
        " * parameters (rfpt.controllers.pack_rfpt); decimal values in the comments. */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        "/* The compile-time limits of rfpt.h this configuration needs: build every file of the",
        f" * firmware with {prefix}_CFLAGS (rfpt_params_check refuses the block, RFPT_ERR_LAYOUT,",
        " * when rfpt.c was built with other limits). */",
        f'#define {prefix}_CFLAGS "{" ".join(flags)}"',
    ]
    for name, value in sorted(limits.items()):
        lines += [f"#ifndef {name}", f"#define {name} {value}", "#endif"]
    if rnea_joints is not None:
        from ._rigid_body import RNEA_SOURCE

        lines += ["#ifndef RFPT_RNEA_MAX_JOINTS", f"#define RFPT_RNEA_MAX_JOINTS {rnea_joints}",
                  "#endif",
                  "/* The firmware sources this configuration links besides src/rfpt.c (the",
                  " * rigid-body table's inverse dynamics, its model). */",
                  f'#define {prefix}_SOURCES "{RNEA_SOURCE}"']
    lines += [
        "",
        "#include <math.h> /* INFINITY: a guard switched off */",
        '#include "rfpt.h"',
        *([f'#include "{model_fn}.h" /* the user approximate model (fill it in) */']
          if model_fn else []),
        *(['#include "rfpt_rnea.h" /* the model: rfpt_rnea_model on the rigid-body table */']
          if rnea_joints is not None else []),
        "",
        f"#if RFPT_HISTORY != {HISTORY} || RFPT_MAX_ORDER != {MAX_ORDER} || "
        f"RFPT_MAX_MODEL_PARAMS != {MAX_MODEL_PARAMS} || "
        f"RFPT_MAX_SUBSTITUTED != {MAX_SUBSTITUTED} || RFPT_P_JOINTS != {P_JOINTS} || "
        f"RFPT_PJ_SIZE != {PJ_SIZE}",
        f'#error "{prefix}: generated for another version of the controller (rfpt.h)"',
        "#endif",
    ]
    for name, value in sorted(limits.items()):
        lines += [f"#if {name} < {value}",
                  f'#error "{prefix}: build every file with -D{name}={value} ({prefix}_CFLAGS)"',
                  "#endif"]
    return lines


def _definitions(p: np.ndarray, prefix: str, drive: DriveSettings | None, quantum: float,
                 rnea_joints: int | None) -> list[str]:
    """The scalar macros: fingerprint, joints, dt, PWM drive, table size, encoder count."""
    n, m = int(p[P_N]), int(p[P_MODEL_SIZE])
    lines = [
        "",
        f'#define {prefix}_FINGERPRINT "{fingerprint(p)}"',
        f"#define {prefix}_N_JOINTS {n}",
        f"#define {prefix}_DT {c_literal(p[P_DT])} /* control period [s] */",
    ]
    if drive is not None:
        lines += [f"#define {prefix}_PWM_MAX {int(drive.pwm_max)} /* eq. 34 */",
                  f"#define {prefix}_PWM_POLARITY {int(drive.polarity)}"]
    if rnea_joints is not None:
        lines += [
            "",
            "/* The model: rfpt_rnea_model (firmware/src/rfpt_rnea.c) on the rigid-body table",
            " * (rfpt_rnea.h layout) in .vector_model, model_ctx NULL.  Check it once before",
            " * rfpt_init:",
            " *   rfpt_rnea_table_check(params.vector_model, "
            f"{prefix}_MODEL_TABLE_SIZE) == RFPT_RNEA_OK */",
            f"#if RFPT_RNEA_SIZE({n}) != {m}",
            f'#error "{prefix}: generated for another table layout (rfpt_rnea.h)"',
            "#endif",
            f"#define {prefix}_MODEL_TABLE_SIZE {m}",
        ]
    if quantum > 0:
        lines.append(f"#define {prefix}_POSITION_PER_COUNT {c_literal(quantum)} "
                     f"/* encoder resolution per count ({quantum!r}) */")
    return lines


def _initializer(p: np.ndarray, model_fn: str | None, rnea_joints: int | None) -> list[str]:
    """The lines of the ``rfpt_params_t`` initializer after ``PREFIX_INIT {``."""
    n, m = int(p[P_N]), int(p[P_MODEL_SIZE])
    body = ["    .struct_size = (uint32_t)sizeof(rfpt_params_t), \\"]
    body += [f"    {_field(p, PARAMS, 0, name, STRUCT_FIELDS, '')}, \\" for name in PARAMS.fields]
    body.append("    .joint = { \\")
    for j in range(n):
        base = P_JOINTS + j * PJ_SIZE
        items = [_field(p, JOINT_PARAMS, base, name, JOINT_STRUCT_FIELDS, f"joint{j}.")
                 for name in JOINT_PARAMS.fields]
        body.append(f"        {{ /* joint {j} */ \\")
        body += [f"            {item}{',' if k + 1 < len(items) else ''} \\"
                 for k, item in enumerate(items)]
        body.append(f"        }}{',' if j + 1 < n else ''} \\")
    body.append("    }, \\")
    if m:
        m0 = P_JOINTS + n * PJ_SIZE
        body.append("    .vector_model = {" + ", ".join(c_literal(x) for x in p[m0:m0 + m])
                    + "}, \\")
    if rnea_joints is not None:
        body.append("    .model_fn = rfpt_rnea_model, .model_ctx = NULL }")
    else:
        body.append(f"    .model_fn = {model_fn or 'NULL'}, .model_ctx = NULL }}")
    return body


def export_c_header(config, path: str | Path, *, prefix: str = "RFPT_CONFIG",
                    source: str = "", drive: DriveSettings | None = None,
                    quantum: float = 0.0) -> Path:
    """Write the firmware configuration header of a controller config.

    Parameters
    ----------
    config : RFPTConfig or CTCConfig
        The controller configuration (one axis or ``n`` joints); its ``pack()`` is written
        verbatim.  With a user model (``rfpt.Model``) ``rfpt_user_model.h``, its C prototype,
        is written beside ``path``; a robot model with a rigid-body table (``RigidBodyModel``,
        ``PinocchioModel``: ``config_table``) is carried by the firmware instead: the table as
        the vector model's parameters and ``rfpt_rnea_model`` as the hook
        (``render_c_header``'s ``rnea_joints``).
    path : str or Path
        Header file to write (its folder is created).
    prefix, source, drive, quantum
        See ``render_c_header``.

    Returns
    -------
    Path
        The written file.
    """
    from ._rigid_body import check_c_joint_types
    from ._user_model import USER_MODEL_FN, export_user_model_header, user_model_of

    model = user_model_of(config)
    table = config_table(config)
    p = packed_parameters(config)
    if table is not None:  # the firmware carries the model: the table and the C RNEA
        check_c_joint_types(table)
        text = render_c_header(p, prefix=prefix, source=source, drive=drive, quantum=quantum,
                               rnea_joints=table.n_joints)
    else:
        text = render_c_header(p, prefix=prefix, source=source, drive=drive, quantum=quantum,
                               model_fn=USER_MODEL_FN if model is not None else None)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text(path, text)
    if model is not None and table is None:  # the prototype the user fills in
        export_user_model_header(model, path.parent)
    return path
