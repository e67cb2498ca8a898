"""C configuration header of the firmware controller, generated from the packed parameters.

The header holds the very numbers :func:`rfpt.controllers.pack_rfpt` (or ``CTCConfig.pack``)
produces, written as exact C99 hexadecimal floating literals, in the order of the firmware's
``rfpt_params_t`` (``firmware/include/rfpt.h``), so that the simulated and the deployed
controller cannot drift apart: nothing is recomputed here, in particular not the compartment
coefficients (eq. 22, 30).
"""

from __future__ import annotations

import hashlib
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
from ..controllers._guards import GUARD_FIELDS, GUARD_INTEGER_FIELDS, INT32_MAX
from ..controllers._rfpt import FIRMWARE_FIELDS, MAX_MODEL_PARAMS, N_PARAMS, P_DT, PARAMS

MAX_ORDER = PARAMS.width("gains")
"""Gains the firmware stores (``RFPT_MAX_ORDER``)."""
assert MAX_ORDER == _BLOCKS_MAX_ORDER

INT_FIELDS = ("variant", "order", "filter_position", "filter_velocity", "derivatives",
              "model_kind", "adaptive")
"""Parameter fields that are ``int32_t`` in ``rfpt_params_t``."""
COMPARTMENT_FIELDS = ("phi00", "phi10", "phi11", "gamma0", "gamma1", "inv_tau")
"""Members of ``rfpt_compartment_t``, in the packed order of ``filter_qv`` / ``filter_acc``."""
STRUCT_FIELDS = {"filter_qv": COMPARTMENT_FIELDS, "filter_acc": COMPARTMENT_FIELDS,
                 "guards": tuple(GUARD_FIELDS.fields)}
"""Parameter fields that are C structs, with their members in packed order."""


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


def c_literal(x: float) -> str:
    """Exact C99 literal of a float64 (hexadecimal floating constant; ``NAN``/``INFINITY``)."""
    x = float(x)
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "(-INFINITY)"
    return x.hex()


def _int_field(p: np.ndarray, index: int, name: str) -> int:
    v = float(p[index])
    if not (v.is_integer() and abs(v) <= INT32_MAX):
        raise ValueError(f"packed parameter {name} (index {index}) must be a whole number "
                         f"that fits an int32_t, got {v!r}")
    return int(v)


def _c_field(p: np.ndarray, name: str) -> str:
    """The designated initializer of one ``rfpt_params_t`` field (layout ``PARAMS``)."""
    off, width = PARAMS.offset(name), PARAMS.width(name)
    if name in INT_FIELDS:
        return f".{name} = {_int_field(p, off, name)}"
    if name in STRUCT_FIELDS:
        items = []
        for j, member in enumerate(STRUCT_FIELDS[name]):
            if member in GUARD_INTEGER_FIELDS and name == "guards":
                items.append(f".{member} = {_int_field(p, off + j, f'{name}.{member}')}")
            else:
                items.append(f".{member} = {c_literal(p[off + j])}")
        return f".{name} = {{{', '.join(items)}}}"
    if width > 1:
        return f".{name} = {{" + ", ".join(c_literal(p[off + j]) for j in range(width)) + "}"
    return f".{name} = {c_literal(p[off])} /* {float(p[off])!r} */"


FIRMWARE_PARAMS = PARAMS.offset(FIRMWARE_FIELDS[-1]) + PARAMS.width(FIRMWARE_FIELDS[-1])
"""Leading entries of the packed RFPT layout that the C firmware implements (up to the guards).

The entries after them belong to the ``lowpass_delay`` variant (the "formerly used"
treatment, kept for comparison, not for deployment)."""


def packed_parameters(config) -> np.ndarray:
    """The firmware's part of an ``RFPTConfig``/``CTCConfig``'s ``pack()`` (see
    ``FIRMWARE_PARAMS``)."""
    pack = getattr(config, "pack", None)
    if pack is None or not isinstance(config, RFPTConfig | CTCConfig):
        raise ValueError(f"controller config must be an RFPTConfig or CTCConfig, got "
                         f"{type(config).__name__}")
    if getattr(config, "variant", None) == "lowpass_delay":
        raise ValueError("controller.variant: 'lowpass_delay' is not implemented in the C "
                         "firmware (exact_delay, double_compartment, "
                         "double_compartment_aligned and CTC are)")
    p = np.asarray(pack(), dtype=float)
    if p.shape != (N_PARAMS,):
        raise ValueError(f"packed parameters must have {N_PARAMS} entries, got {p.shape}")
    return p[:FIRMWARE_PARAMS].copy()


def fingerprint(p: np.ndarray) -> str:
    """Short SHA-256 of the packed parameters (little-endian float64): names a configuration."""
    return hashlib.sha256(np.asarray(p, dtype="<f8").tobytes()).hexdigest()[:16]


def render_c_header(p: np.ndarray, *, prefix: str = "RFPT_CONFIG", source: str = "",
                    drive: DriveSettings | None = None, quantum: float = 0.0,
                    model_fn: str | None = None) -> str:
    """Text of the configuration header for the packed parameters ``p``.

    Parameters
    ----------
    p : ndarray
        Packed parameters (:func:`packed_parameters`), used verbatim.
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
        its prototype header and sets ``.model_fn`` to it (else ``NULL``: the built-in
        ``model_kind``).
    """
    if not re.fullmatch(r"[A-Z][A-Z0-9_]*", prefix):
        raise ValueError(f"prefix must be an upper-case C identifier, got {prefix!r}")
    p = np.asarray(p, dtype=float)
    if p.shape != (FIRMWARE_PARAMS,):
        raise ValueError(f"packed parameters must have {FIRMWARE_PARAMS} entries, got "
                         f"{p.shape}")
    g0 = PARAMS.offset("guards")
    g1 = g0 + PARAMS.width("guards")
    bad = [i for i in range(FIRMWARE_PARAMS) if not (
        math.isfinite(p[i]) or (g0 <= i < g1 and p[i] == math.inf))]  # inf: a guard off
    if bad:
        raise ValueError(f"packed parameters must be finite, got {p[bad[0]]!r} at index "
                         f"{bad[0]} ({PARAMS.entry_names()[bad[0]]})")
    guard = f"{prefix}_H"

    lines = [
        f"/* {prefix}: RFPT controller configuration, generated by `rfpt export c`.",
        f" * Source: {source or '(a controller config object)'}",
        f" * Fingerprint (SHA-256 of the packed float64 parameters): {fingerprint(p)}",
        " * Do not edit: regenerate it from the scenario so that simulated and deployed",
        " * controller stay the same.  Values are exact hexadecimal literals of the Python",
        " * parameters (rfpt.controllers.pack_rfpt); decimal values in the comments. */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        "#include <math.h> /* INFINITY: a guard switched off */",
        '#include "rfpt.h"',
        *([f'#include "{model_fn}.h" /* the user approximate model (fill it in) */']
          if model_fn else []),
        "",
        f"#if RFPT_HISTORY != {HISTORY} || RFPT_MAX_ORDER != {MAX_ORDER} || "
        f"RFPT_MAX_MODEL_PARAMS != {MAX_MODEL_PARAMS} || "
        f"RFPT_MAX_SUBSTITUTED != {MAX_SUBSTITUTED}",
        '#error "rfpt_config.h was generated for another version of the controller (rfpt.h)"',
        "#endif",
        "",
        f'#define {prefix}_FINGERPRINT "{fingerprint(p)}"',
        f"#define {prefix}_DT {c_literal(p[P_DT])} /* control period [s] */",
    ]
    if drive is not None:
        lines += [f"#define {prefix}_PWM_MAX {int(drive.pwm_max)} /* eq. 34 */",
                  f"#define {prefix}_PWM_POLARITY {int(drive.polarity)}"]
    if quantum > 0:
        lines.append(f"#define {prefix}_POSITION_PER_COUNT {c_literal(quantum)} "
                     f"/* encoder resolution per count ({quantum!r}) */")
    body = [_c_field(p, name) for name in FIRMWARE_FIELDS]
    body.append(f".model_fn = {model_fn or 'NULL'}")
    lines.append("")
    lines.append("/* static const rfpt_params_t params = " + prefix + "_INIT; */")
    lines.append(f"#define {prefix}_INIT {{ \\")
    lines += [f"    {b}, \\" for b in body[:-1]]
    lines.append(f"    {body[-1]} }}")
    lines.append("")
    lines.append("/* The packed parameter array itself (rfpt.controllers._rfpt P_* layout). */")
    lines.append(f"#define {prefix}_N_PACKED {FIRMWARE_PARAMS}")
    lines.append(f"#define {prefix}_PACKED {{ \\")
    for i in range(0, FIRMWARE_PARAMS, 4):
        chunk = ", ".join(c_literal(v) for v in p[i:i + 4])
        tail = ", \\" if i + 4 < FIRMWARE_PARAMS else " }"
        lines.append(f"    {chunk}{tail}")
    lines += ["", f"#endif /* {guard} */", ""]
    return "\n".join(lines)


def export_c_header(config, path: str | Path, *, prefix: str = "RFPT_CONFIG",
                    source: str = "", drive: DriveSettings | None = None,
                    quantum: float = 0.0) -> Path:
    """Write the firmware configuration header of a controller config.

    Parameters
    ----------
    config : RFPTConfig or CTCConfig
        The controller configuration; its ``pack()`` is written verbatim.  With a user
        model (:class:`rfpt.Model`) ``rfpt_user_model.h``, its C prototype, is written
        beside ``path``.
    path : str or Path
        Header file to write (its folder is created).
    prefix, source, drive, quantum
        See :func:`render_c_header`.

    Returns
    -------
    Path
        The written file.
    """
    from ._user_model import USER_MODEL_FN, export_user_model_header, user_model_of

    model = user_model_of(config)
    text = render_c_header(packed_parameters(config), prefix=prefix, source=source,
                           drive=drive, quantum=quantum,
                           model_fn=USER_MODEL_FN if model is not None else None)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text(path, text)
    if model is not None:  # the prototype the user fills in, beside the header
        export_user_model_header(model, path.parent)
    return path
