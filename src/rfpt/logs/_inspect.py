"""``rfpt log inspect LOG``: what a log holds -- topics, types, fields, rates, span, gaps."""

from __future__ import annotations

from typing import Any

import numpy as np

from ._log import Log, stamp_stats


def inspect_log(log: Log) -> list[dict[str, Any]]:
    """One entry per topic: name, message type, message count, rate [Hz], time span [s] of
    the log times (``header.stamp`` when the messages have one), gaps (spacings above
    ``GAP_FACTOR`` x the median), and every numeric field with its column count, labels and
    NaN count."""
    rows = []
    for name, tp in log.topics.items():
        stamps = tp.fields.get("header.stamp", tp.t)
        if name == "" and "t" in tp.fields:
            stamps = tp.fields["t"]
        st = stamp_stats(stamps)
        fields = []
        for path, a in tp.fields.items():
            fields.append({"field": path, "columns": 1 if a.ndim == 1 else int(a.shape[1]),
                           "labels": tp.labels.get(path, []),
                           "nan": int(np.sum(~np.isfinite(a))),
                           "min": float(np.nanmin(a)) if np.any(np.isfinite(a)) else np.nan,
                           "max": float(np.nanmax(a)) if np.any(np.isfinite(a)) else np.nan})
        rows.append({"topic": name, "type": tp.msgtype, "messages": tp.n,
                     "stamps": "header.stamp" if "header.stamp" in tp.fields else
                     ("t" if name == "" and "t" in tp.fields else "log time"),
                     **st, "fields": fields})
    return rows


def render_inspection(log: Log, rows: list[dict[str, Any]]) -> str:
    """The text ``rfpt log inspect`` prints."""
    lines = [f"{log.source} ({log.format}): {len(rows)} topic(s)"]
    for r in rows:
        title = r["topic"] or "(table)"
        kind = f" [{r['type']}]" if r["type"] else ""
        lines.append(f"{title}{kind}: {r['messages']} messages, {r['rate_hz']:.5g} Hz, "
                     f"{r['start']:.6f} .. {r['end']:.6f} s ({r['span']:.6g} s, stamps: "
                     f"{r['stamps']}), {r['gaps']} gap(s) > 1.5 x median spacing "
                     f"(longest {r['max_gap']:.3g} s), {r['non_monotonic']} non-increasing")
        for f in r["fields"]:
            cols = f"[{f['columns']}]" if f["columns"] > 1 else ""
            labels = f" ({', '.join(f['labels'])})" if f["labels"] else ""
            nan = f", {f['nan']} NaN" if f["nan"] else ""
            lines.append(f"  {f['field']}{cols}{labels}: {f['min']:.6g} .. {f['max']:.6g}{nan}")
    return "\n".join(lines)
