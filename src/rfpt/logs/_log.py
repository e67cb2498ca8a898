"""One in-memory representation of a measured run: topics of time-stamped numeric fields.

A ``Log`` holds ``Topic`` objects by name.  A topic has its log (receive) times ``t``
[s] and numeric fields by path (``position``, ``header.stamp``, ``pose.position.x``); a field is
an array of shape ``(N,)`` or ``(N, k)`` (one column per element of a message array, e.g. one
per joint of ``sensor_msgs/JointState.position``), with column ``labels`` where the message
names them (``JointState.name``).  Every reader (ROS 2 / ROS 1 bags, MCAP, ULog, CSV,
Parquet, NPZ) produces this, and everything downstream (``rfpt log inspect``, the mapping,
replay, identification) reads only this.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

GAP_FACTOR = 1.5
"""A gap: a spacing of the stamps longer than this times their median spacing."""


@dataclass
class Topic:
    """A stream of messages (or a table's rows) with numeric fields.

    Attributes
    ----------
    name : str
        The topic (``/joint_states``), the ULog message name, or ``""`` for a table file.
    msgtype : str
        The message type (``sensor_msgs/msg/JointState``), ``""`` for tables.
    t : ndarray (N,)
        Log (receive) time of each message [s]; for tables the row index.
    fields : dict of str to ndarray
        Numeric fields by path, each ``(N,)`` or ``(N, k)`` float64.
    labels : dict of str to list of str
        Column names of ``(N, k)`` fields where the messages carry them (joint names).
    """

    name: str
    msgtype: str
    t: np.ndarray
    fields: dict[str, np.ndarray] = field(default_factory=dict)
    labels: dict[str, list[str]] = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of messages."""
        return int(self.t.size)

    def columns(self, path: str) -> int:
        """Number of columns of a field (1 for a scalar field)."""
        a = self.fields[path]
        return 1 if a.ndim == 1 else int(a.shape[1])


@dataclass
class Log:
    """A measured run: topics by name, read from ``source`` in ``format``."""

    topics: dict[str, Topic]
    source: str = ""
    format: str = ""

    def topic(self, name: str) -> Topic:
        """The topic ``name`` (a one-line ``KeyError`` listing the topics otherwise)."""
        if name in self.topics:
            return self.topics[name]
        if name == "" and len(self.topics) == 1:
            return next(iter(self.topics.values()))
        raise LogError(f"log.topic: {name!r} is not in the log; topics: "
                       + ", ".join(repr(k) for k in self.topics))


class LogError(ValueError):
    """A log that cannot be read or used as asked (one line, the CLI's exit 2)."""


def stamp_stats(t: np.ndarray) -> dict[str, float | int]:
    """Rate [Hz], time span [s], median spacing [s] and gaps of a stamp array.

    A gap is a spacing above ``GAP_FACTOR`` times the median spacing; ``max_gap`` is the
    longest spacing [s]; ``non_monotonic`` counts spacings that are not > 0.
    """
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return {"n": int(t.size), "rate_hz": float("nan"), "start": float(t[0]) if t.size
                else float("nan"), "end": float(t[-1]) if t.size else float("nan"),
                "span": 0.0, "median_dt": float("nan"), "gaps": 0, "max_gap": float("nan"),
                "non_monotonic": 0}
    d = np.diff(t)
    med = float(np.median(d))
    return {"n": int(t.size), "rate_hz": 1.0 / med if med > 0 else float("nan"),
            "start": float(t[0]), "end": float(t[-1]), "span": float(t[-1] - t[0]),
            "median_dt": med, "gaps": int(np.sum(d > GAP_FACTOR * med)) if med > 0 else 0,
            "max_gap": float(np.max(d)), "non_monotonic": int(np.sum(~(d > 0)))}
