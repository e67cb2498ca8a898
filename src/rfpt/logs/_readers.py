"""Readers of measured runs into a ``rfpt.logs.Log``, each through the field's library.

====================  ===========================================================  =========
what                  recognised by                                                library
====================  ===========================================================  =========
ROS 2 bag             a folder with ``metadata.yaml`` (sqlite3 ``.db3`` or ``.mcap``  rosbags
                      storage), or a file inside one
ROS 1 bag             ``.bag``                                                       rosbags
MCAP                  a ``.mcap`` file without a ``metadata.yaml`` beside it         mcap,
                      (ROS 2 CDR messages)                                           mcap-ros2
PX4 ULog              ``.ulg``                                                       pyulog
CSV                   ``.csv``                                                       pandas
Parquet               ``.parquet`` (needs pyarrow or fastparquet)                    pandas
NPZ                   ``.npz`` (one array per field)                                 numpy
====================  ===========================================================  =========

A message becomes numeric fields by path: every number and numeric array of the message,
``a.b.c`` for nested messages, ``items[2].x`` in arrays of messages; a time
(``builtin_interfaces/Time``: ``sec``, ``nanosec``) becomes one field in seconds
(``header.stamp``).  A list of strings beside numeric arrays of the same length labels their
columns (``JointState.name`` labels ``position``, ``velocity``, ``effort``).  The log time of
a message (when the recorder received it) is the topic's ``t``.  Tables (CSV, Parquet, NPZ) are
one topic named ``""``; columns ``x[0]``, ``x[1]``, ... are one field ``x`` of shape ``(N, k)``;
``t`` is the row number (name the stamp column in the mapping).  CSV numbers are parsed to the
nearest double (pandas 3's default, ``float_precision = "round_trip"`` before), so a log
written with Python's ``repr`` digits reads back bit for bit.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from ._log import Log, LogError, Topic

FORMATS = ("rosbag2", "rosbag1", "mcap", "ulog", "csv", "parquet", "npz")
_INDEXED = re.compile(r"^(.*)\[(\d+)\]$")


def detect_format(path: Path) -> str:
    """The format of ``path`` by its shape and ending (module docstring)."""
    if path.is_dir():
        if (path / "metadata.yaml").exists():
            return "rosbag2"
        raise LogError(f"log: {str(path)!r} is a folder without metadata.yaml (not a ROS 2 bag)")
    suffix = path.suffix.lower()
    if suffix in (".db3", ".mcap") and (path.parent / "metadata.yaml").exists():
        return "rosbag2"
    table = {".bag": "rosbag1", ".mcap": "mcap", ".ulg": "ulog", ".csv": "csv",
             ".parquet": "parquet", ".npz": "npz"}
    if suffix in table:
        return table[suffix]
    raise LogError(f"log: cannot tell the format of {str(path)!r} (known: a ROS 2 bag folder, "
                   ".bag, .mcap, .ulg, .csv, .parquet, .npz)")


def read_log(path: str | Path, format: str | None = None) -> Log:
    """Read a measured run (module docstring) into a ``Log``.

    Parameters
    ----------
    path : str or Path
        The file, or a ROS 2 bag's folder.
    format : str, optional
        One of ``FORMATS``; default: by the path (``detect_format``).

    Raises
    ------
    rfpt.logs.LogError
        A missing or unreadable file, an unknown format (one line).
    """
    p = Path(path)
    if not p.exists():
        raise LogError(f"log: file not found: {str(path)!r}")
    fmt = detect_format(p) if format is None else format
    if fmt not in FORMATS:
        raise LogError(f"log.format: must be one of {', '.join(FORMATS)}, got {fmt!r}")
    reader = {"rosbag2": _read_rosbag2, "rosbag1": _read_rosbag1, "mcap": _read_mcap,
              "ulog": _read_ulog, "csv": _read_csv, "parquet": _read_parquet,
              "npz": _read_npz}[fmt]
    try:
        topics = reader(p)
    except LogError:
        raise
    except ImportError as exc:
        raise LogError(f"log: reading {fmt} needs {exc.name or exc} (pip install "
                       f"'rfpt[logs]')") from None
    except Exception as exc:  # noqa: BLE001 -- a library's error on a bad file: one line
        text = str(exc).strip().splitlines()
        raise LogError(f"log: cannot read {str(path)!r} as {fmt} ({type(exc).__name__}: "
                       f"{text[0] if text else ''})") from None
    if not topics:
        raise LogError(f"log: {str(path)!r} holds no messages")
    return Log(topics, str(path), fmt)


# --- messages -> fields -----------------------------------------------------------------------
def _attributes(msg: Any) -> list[str] | None:
    """The field names of a decoded message (rosbags dataclass or mcap-ros2 object)."""
    fields = getattr(msg, "__dataclass_fields__", None)
    if fields is not None:
        return [k for k in fields if not k.startswith("__")]
    slots = getattr(type(msg), "__slots__", None)
    if slots:
        return [k for k in slots if not k.startswith("_")]
    d = getattr(msg, "__dict__", None)
    if d:
        return [k for k in d if not k.startswith("_")]
    return None


def _flatten(obj: Any, prefix: str, out: dict[str, Any], labels: dict[str, list[str]]) -> None:
    if isinstance(obj, bool | np.bool_):
        out[prefix] = float(obj)
        return
    if isinstance(obj, int | float | np.integer | np.floating):
        out[prefix] = float(obj)
        return
    if isinstance(obj, str | bytes):
        return
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind in "biuf":
            out[prefix] = obj.astype(float).ravel()
        return
    if isinstance(obj, list | tuple):
        if obj and all(isinstance(x, str) for x in obj):
            labels[prefix] = list(obj)
        elif all(isinstance(x, int | float | np.number) and not isinstance(x, bool)
                 for x in obj):
            out[prefix] = np.asarray(obj, dtype=float)
        else:
            for i, x in enumerate(obj):
                _flatten(x, f"{prefix}[{i}]", out, labels)
        return
    names = _attributes(obj)
    if names is None:
        return
    if "sec" in names and ("nanosec" in names or "nsec" in names) and len(names) == 2:
        ns = getattr(obj, "nanosec", None)
        out[prefix] = float(obj.sec) + 1e-9 * float(ns if ns is not None else obj.nsec)
        return
    level: dict[str, list[str]] = {}
    for name in names:
        _flatten(getattr(obj, name), f"{prefix}.{name}" if prefix else name, out, level)
    for key, names_list in level.items():  # a string list labels its numeric siblings
        base = key.rpartition(".")[0]
        for path, v in out.items():
            if path.rpartition(".")[0] == base and isinstance(v, np.ndarray) \
                    and v.size == len(names_list):
                labels.setdefault(path, names_list)
        labels.setdefault(key, names_list)


class _Collector:
    """Messages of one topic, flattened, stacked into a ``Topic`` at the end."""

    def __init__(self, name: str, msgtype: str) -> None:
        self.name = name
        self.msgtype = msgtype
        self.t: list[float] = []
        self.rows: list[dict[str, Any]] = []
        self.labels: dict[str, list[str]] = {}

    def add(self, t: float, msg: Any) -> None:
        out: dict[str, Any] = {}
        labels: dict[str, list[str]] = {}
        _flatten(msg, "", out, labels)
        for k, v in labels.items():
            self.labels.setdefault(k, v)
        self.t.append(t)
        self.rows.append(out)

    def topic(self) -> Topic:
        n = len(self.rows)
        widths: dict[str, int] = {}
        for row in self.rows:
            for k, v in row.items():
                w = v.size if isinstance(v, np.ndarray) else 0
                widths[k] = max(widths.get(k, 0), w) if k in widths else w
        fields: dict[str, np.ndarray] = {}
        for k, w in widths.items():
            a = np.full((n, w) if w else n, np.nan)
            for i, row in enumerate(self.rows):
                v = row.get(k)
                if v is None:
                    continue
                if w:
                    a[i, :v.size] = v
                else:
                    a[i] = v
            fields[k] = a
        labels = {k: v for k, v in self.labels.items() if k in fields
                  and fields[k].ndim == 2 and fields[k].shape[1] == len(v)}
        return Topic(self.name, self.msgtype, np.asarray(self.t, dtype=float), fields, labels)


def _finish(collectors: dict[str, _Collector]) -> dict[str, Topic]:
    return {name: c.topic() for name, c in collectors.items() if c.rows}


def _read_rosbag2(path: Path) -> dict[str, Topic]:
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.LATEST)
    return _read_bag(Reader(path if path.is_dir() else path.parent), store,
                     store.deserialize_cdr)


def _read_bag(reader: Any, store: Any, deserialize: Any) -> dict[str, Topic]:
    """Every message of a ``rosbags`` bag ``reader`` (ROS 2 or ROS 1), its stamp [ns] in s,
    by topic; ``deserialize(raw, msgtype)`` the bag's format (types it defines but the store
    lacks registered first)."""
    collectors: dict[str, _Collector] = {}
    with reader:
        _register_bag_types(store, reader.connections)
        for conn, stamp, raw in reader.messages():
            c = collectors.setdefault(conn.topic, _Collector(conn.topic, conn.msgtype))
            c.add(stamp * 1e-9, deserialize(raw, conn.msgtype))
    return _finish(collectors)


def _register_bag_types(store: Any, connections: Iterable[Any]) -> None:
    """Message types the bag defines but the type store lacks (custom messages)."""
    from rosbags.typesys import get_types_from_msg

    for conn in connections:
        if conn.msgtype in store.types:
            continue
        msgdef = getattr(conn, "msgdef", None)
        text = getattr(msgdef, "data", msgdef)
        if isinstance(text, str) and text:
            try:
                store.register(get_types_from_msg(text, conn.msgtype))
            except Exception:  # noqa: BLE001 -- left to fail at deserialization, named there
                pass


def _read_rosbag1(path: Path) -> dict[str, Topic]:
    from rosbags.rosbag1 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    return _read_bag(Reader(path), store, store.deserialize_ros1)


def _read_mcap(path: Path) -> dict[str, Topic]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    collectors: dict[str, _Collector] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            c = collectors.setdefault(channel.topic, _Collector(
                channel.topic, schema.name if schema is not None else ""))
            c.add(message.log_time * 1e-9, decoded)
    return _finish(collectors)


def _group_indexed(columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Columns ``x[0]``, ``x[1]``, ... as one ``(N, k)`` field ``x``; others as they are."""
    groups: dict[str, dict[int, np.ndarray]] = {}
    out: dict[str, np.ndarray] = {}
    for name, col in columns.items():
        m = _INDEXED.match(name)
        if m:
            groups.setdefault(m.group(1), {})[int(m.group(2))] = col
        else:
            out[name] = col
    for base, cols in groups.items():
        if sorted(cols) == list(range(len(cols))) and base not in out:
            out[base] = np.column_stack([cols[i] for i in range(len(cols))])
        else:
            for i, col in cols.items():
                out[f"{base}[{i}]"] = col
    return out


def _read_ulog(path: Path) -> dict[str, Topic]:
    from pyulog import ULog

    ulog = ULog(str(path))
    topics: dict[str, Topic] = {}
    for d in ulog.data_list:
        name = d.name if d.multi_id == 0 else f"{d.name}_{d.multi_id}"
        t = np.asarray(d.data["timestamp"], dtype=float) * 1e-6  # ULog: microseconds
        cols = {k: np.asarray(v, dtype=float) for k, v in d.data.items()
                if np.asarray(v).dtype.kind in "biuf"}
        cols["timestamp"] = t
        topics[name] = Topic(name, "ulog", t, _group_indexed(cols))
    return topics


def _table(columns: dict[str, np.ndarray], n: int) -> dict[str, Topic]:
    return {"": Topic("", "", np.arange(n, dtype=float), _group_indexed(columns))}


def _frame(df: Any) -> dict[str, Topic]:
    cols = {}
    for name in df.columns:
        col = df[name]
        if col.dtype.kind in "biuf":
            cols[str(name)] = col.to_numpy(dtype=float)
    return _table(cols, len(df))


def _read_csv(path: Path) -> dict[str, Topic]:
    import pandas as pd

    major = int(pd.__version__.split(".")[0])
    if major >= 3:  # pandas 3 parses to the nearest double by default (and deprecates the knob)
        return _frame(pd.read_csv(path))
    return _frame(pd.read_csv(path, float_precision="round_trip"))


def _read_parquet(path: Path) -> dict[str, Topic]:
    import importlib.util

    import pandas as pd

    if importlib.util.find_spec("pyarrow") is None and \
            importlib.util.find_spec("fastparquet") is None:
        raise LogError("log: reading Parquet needs pyarrow or fastparquet (pip install "
                       "pyarrow); CSV and NPZ need neither")
    return _frame(pd.read_parquet(path))


def _read_npz(path: Path) -> dict[str, Topic]:
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: np.asarray(z[k]) for k in z.files}
    numeric = {k: a.astype(float) for k, a in arrays.items()
               if a.dtype.kind in "biuf" and a.ndim in (1, 2)}
    lengths = {a.shape[0] for a in numeric.values()}
    if len(lengths) != 1:
        raise LogError(f"log: the arrays of {str(path)!r} must have one length (rows), got "
                       + ", ".join(f"{k}: {a.shape[0]}" for k, a in numeric.items()))
    return _table(numeric, lengths.pop())
