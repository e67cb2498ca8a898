"""Which fields of a log are the measured position ``q``, the command ``u``, the reference and
the stamps, per joint: the ``[log]`` table (or the same as CLI options).

::

    [log]
    topic = "/joint_states"          # default topic of the fields below (optional)
    q = "position"                   # an (N, n) field, or a list of one field per joint
    u = "effort"                     # the command the controller sent (optional)
    reference = "/ref:position"      # the reference q_N (optional), with optional
    reference_velocity = "..."       #   dq_N and ddq_N (else differentiated, see below)
    reference_acceleration = "..."
    stamps = "header.stamp"          # a field of the q topic, or "log" (receive time)
    time_unit = "s"                  # of the stamps: "s", "ms", "us", "ns"
    joints = ["shoulder_pan_joint"]  # which columns (by label or index) and their order

A field is ``[TOPIC:]PATH[INDEX]``: ``/cmd:data[2]``, ``position[shoulder_pan_joint]``, or a
column of a table (``q_measured``).  Default stamps: ``header.stamp`` when the q topic has
one, a column ``t`` of a table, else the log time.  Fields on other topics than q's are taken
at q's stamps: the latest message stamped at most half a median q spacing after the q sample
(a command computed right after its sample counts as that cycle's).  A reference without
velocity and acceleration is differentiated by central differences on its stamps
(``numpy.gradient``, second order).  Rows in which a selected value is NaN are dropped and
counted (``Signals.dropped``); stamps that do not increase strictly are an error.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _validate as check
from ._log import Log, LogError, Topic

ROLES = ("q", "u", "reference", "reference_velocity", "reference_acceleration")
KEYS = ("topic", *ROLES, "stamps", "time_unit", "joints")
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_FIELD = re.compile(r"^(?:(?P<topic>[^:\[\]]*):)?(?P<path>[^\[\]]+?)(?:\[(?P<index>[^\[\]]+)\])?$")


@dataclass(frozen=True)
class LogMapping:
    """The ``[log]`` table (module docstring), validated.

    Attributes
    ----------
    q : str or tuple of str
        The measured position: one field of n columns, or one field per joint.
    u : str or tuple of str or None
        The logged command.
    reference, reference_velocity, reference_acceleration : str or tuple of str or None
        The reference and its derivatives.
    topic : str
        Topic of fields given without one.
    stamps : str or None
        Field of the q topic holding the sample instants, ``"log"``, or ``None`` (default).
    time_unit : {"s", "ms", "us", "ns"}
        Unit of the stamps.
    joints : tuple of str or None
        Columns of n-column fields to take, by label or index, in this order.
    """

    q: str | tuple[str, ...]
    u: str | tuple[str, ...] | None = None
    reference: str | tuple[str, ...] | None = None
    reference_velocity: str | tuple[str, ...] | None = None
    reference_acceleration: str | tuple[str, ...] | None = None
    topic: str = ""
    stamps: str | None = None
    time_unit: str = "s"
    joints: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        for role in ROLES:
            v = getattr(self, role)
            if v is None:
                if role == "q":
                    raise check.FieldError("log.q", "a field name (the measured position)", v)
                continue
            if isinstance(v, str):
                check.string(f"log.{role}", v, nonempty=True)
            else:
                check.sequence(f"log.{role}", v, what="a field name or a list of field names")
                for i, x in enumerate(v):
                    check.string(f"log.{role}[{i}]", x, nonempty=True)
        check.string("log.topic", self.topic)
        if self.stamps is not None:
            check.string("log.stamps", self.stamps, nonempty=True)
        check.choice("log.time_unit", self.time_unit, TIME_UNITS)
        if self.joints is not None:
            check.sequence("log.joints", self.joints, what="a list of joint names or indices")
            if not self.joints:
                raise check.FieldError("log.joints", "a non-empty list", list(self.joints))


def mapping_from_dict(table: Mapping[str, Any], path: str = "log") -> LogMapping:
    """Validate a ``[log]`` table (a parsed TOML mapping) into a ``LogMapping``."""
    check.mapping(path, table)
    for k in table:
        if k not in KEYS:
            raise check.FieldError(f"{path}.{k}", "a known key (" + ", ".join(KEYS) + ")",
                                   table[k])
    kw: dict[str, Any] = {}
    for k, v in table.items():
        if isinstance(v, list):
            v = tuple(str(x) if k == "joints" and isinstance(x, int) else x for x in v)
        kw[k] = v
    with check.raising(check.FieldError):
        return LogMapping(**kw)


def load_mapping(path: str | Path) -> LogMapping:
    """The ``[log]`` table of a TOML file."""
    p = Path(path)
    if not p.is_file():
        raise LogError(f"log mapping: file not found: {str(path)!r}")
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise LogError(f"log mapping: {str(path)!r} is not valid TOML ({exc})") from None
    if "log" not in doc:
        raise LogError(f"log mapping: {str(path)!r} has no [log] table")
    return mapping_from_dict(doc["log"])


@dataclass
class Signals:
    """The mapped signals of a log, per joint, on the sample instants.

    Attributes
    ----------
    t : ndarray (N,)
        Sample instants [s] (strictly increasing).
    q : ndarray (N, n)
        Measured positions.
    u : ndarray (N, n) or None
        Logged commands.
    q_ref, dq_ref, ddq_ref : ndarray (N, n) or None
        Reference and derivatives.
    joints : list of str
        Joint names (labels or indices).
    dropped : int
        Rows dropped because a selected value was NaN.
    rows : int
        Rows before dropping.
    derived : list of str
        What was differentiated (``reference_velocity`` ...).
    """

    t: np.ndarray
    q: np.ndarray
    u: np.ndarray | None
    q_ref: np.ndarray | None
    dq_ref: np.ndarray | None
    ddq_ref: np.ndarray | None
    joints: list[str]
    dropped: int = 0
    rows: int = 0
    derived: list[str] = field(default_factory=list)

    @property
    def n_joints(self) -> int:
        """Number of joints (columns)."""
        return int(self.q.shape[1])


def _available(log: Log) -> str:
    parts = []
    for name, tp in log.topics.items():
        fields = ", ".join(f"{k}[{tp.columns(k)}]" if tp.columns(k) > 1 else k
                           for k in tp.fields)
        parts.append(f"{name or '(table)'}: {fields}")
    return "; ".join(parts)


def _parse(ref: str, default_topic: str, role: str) -> tuple[str, str, str | None]:
    m = _FIELD.match(ref)
    if not m:
        raise LogError(f"log.{role}: not a field reference [TOPIC:]PATH[INDEX], got {ref!r}")
    topic = m.group("topic")
    return (default_topic if topic is None else topic), m.group("path"), m.group("index")


def _column(tp: Topic, path: str, index: str, role: str) -> int:
    labels = tp.labels.get(path)
    if labels is not None and index in labels:
        return labels.index(index)
    if re.fullmatch(r"\d+", index):
        i = int(index)
        if i < tp.columns(path):
            return i
    names = labels if labels is not None else [str(i) for i in range(tp.columns(path))]
    raise LogError(f"log.{role}: {path}[{index}] is not a column of {tp.name or 'the table'}; "
                   f"columns: {', '.join(names)}")


def _resolve(log: Log, ref: str, mapping: LogMapping, role: str) -> tuple[Topic, np.ndarray,
                                                                          list[str]]:
    """``(topic, values (N, k), column names)`` of one field reference."""
    topic_name, path, index = _parse(ref, mapping.topic, role)
    if topic_name not in log.topics and not (topic_name == "" and len(log.topics) == 1):
        raise LogError(f"log.{role}: topic {topic_name!r} is not in the log; available: "
                       + _available(log))
    tp = log.topic(topic_name)
    if path not in tp.fields:
        raise LogError(f"log.{role}: field {path!r} is not in topic "
                       f"{tp.name or '(table)'}; available: " + _available(log))
    a = tp.fields[path]
    a2 = a[:, None] if a.ndim == 1 else a
    labels = tp.labels.get(path, [str(i) for i in range(a2.shape[1])])
    if index is not None:
        j = _column(tp, path, index, role)
        return tp, a2[:, j:j + 1], [labels[j] if tp.labels.get(path) else index]
    if mapping.joints is not None and a2.shape[1] > 1:
        cols = [_column(tp, path, str(jn), role) for jn in mapping.joints]
        return tp, a2[:, cols], [labels[c] for c in cols]
    return tp, a2, list(labels)


def _role(log: Log, spec: str | tuple[str, ...], mapping: LogMapping,
          role: str) -> tuple[list[Topic], list[np.ndarray], list[str]]:
    refs = [spec] if isinstance(spec, str) else list(spec)
    topics, cols, names = [], [], []
    for ref in refs:
        tp, a, nm = _resolve(log, ref, mapping, role)
        for j in range(a.shape[1]):
            topics.append(tp)
            cols.append(a[:, j])
            names.append(nm[j])
    return topics, cols, names


def _stamps(tp: Topic, mapping: LogMapping) -> np.ndarray:
    scale = TIME_UNITS[mapping.time_unit]
    if mapping.stamps == "log":
        return tp.t.copy()
    if mapping.stamps is None:
        if "header.stamp" in tp.fields:
            return tp.fields["header.stamp"].astype(float)
        if tp.name == "" and "t" in tp.fields:
            return tp.fields["t"] * scale
        if tp.name == "":
            raise LogError("log.stamps: a table needs its time column named (log.stamps = "
                           "\"COLUMN\"); columns: " + ", ".join(tp.fields))
        return tp.t.copy()
    if mapping.stamps not in tp.fields or tp.fields[mapping.stamps].ndim != 1:
        raise LogError(f"log.stamps: field {mapping.stamps!r} is not a scalar field of "
                       f"{tp.name or 'the table'}; fields: " + ", ".join(
                           k for k, a in tp.fields.items() if a.ndim == 1))
    return tp.fields[mapping.stamps] * scale


def _on(t_q: np.ndarray, tp: Topic, values: np.ndarray, mapping: LogMapping,
        tol: float) -> np.ndarray:
    """Values of another topic at the q stamps: the latest message stamped at most ``tol``
    after each (NaN before the first)."""
    t = _stamps(tp, mapping)
    idx = np.searchsorted(t, t_q + tol, side="right") - 1
    out = np.where(idx >= 0, values[np.clip(idx, 0, None)], np.nan)
    return out


def select(log: Log, mapping: LogMapping) -> Signals:
    """The mapped ``Signals`` of ``log`` (module docstring).

    Raises
    ------
    rfpt.logs.LogError
        A missing topic or field (the message lists the available ones), columns of unequal
        count across roles, stamps that do not increase strictly, no rows left.
    """
    q_topics, q_cols, names = _role(log, mapping.q, mapping, "q")
    tq = q_topics[0]
    if any(tp is not tq for tp in q_topics):
        raise LogError("log.q: every joint's position must come from one topic (one stamp "
                       "per sample)")
    t = _stamps(tq, mapping)
    d = np.diff(t)
    bad = np.flatnonzero(~(d > 0))
    if bad.size:
        i = int(bad[0])
        raise LogError(f"log.stamps: must increase strictly; {bad.size} of {d.size} spacings "
                       f"are not > 0 (first at row {i + 1}: {t[i + 1]!r} s after {t[i]!r} s)")
    n = len(q_cols)
    tol = 0.5 * float(np.median(d)) if d.size else 0.0
    q = np.column_stack(q_cols)
    out: dict[str, np.ndarray | None] = {}
    for role in ROLES[1:]:
        spec = getattr(mapping, role)
        if spec is None:
            out[role] = None
            continue
        topics, cols, _ = _role(log, spec, mapping, role)
        if len(cols) != n:
            raise LogError(f"log.{role}: {len(cols)} columns, but log.q has {n} (one per "
                           "joint)")
        out[role] = np.column_stack([c if tp is tq else _on(t, tp, c, mapping, tol)
                                     for tp, c in zip(topics, cols, strict=True)])
    arrays = [q] + [a for a in out.values() if a is not None]
    keep = np.all(np.isfinite(np.column_stack(arrays)), axis=1) & np.isfinite(t)
    rows = int(t.size)
    if not np.any(keep):
        raise LogError("log: no row has every selected value finite (all NaN)")
    t = t[keep]
    q = q[keep]
    sel = {k: (None if a is None else a[keep]) for k, a in out.items()}
    derived = []
    q_ref = sel["reference"]
    dq_ref, ddq_ref = sel["reference_velocity"], sel["reference_acceleration"]
    if q_ref is not None and dq_ref is None and t.size > 2:
        dq_ref = np.gradient(q_ref, t, axis=0, edge_order=2)
        derived.append("reference_velocity")
    if dq_ref is not None and ddq_ref is None and t.size > 2:
        ddq_ref = np.gradient(dq_ref, t, axis=0, edge_order=2)
        derived.append("reference_acceleration")
    return Signals(t=t, q=q, u=sel["u"], q_ref=q_ref, dq_ref=dq_ref, ddq_ref=ddq_ref,
                   joints=names, dropped=rows - int(t.size), rows=rows, derived=derived)
