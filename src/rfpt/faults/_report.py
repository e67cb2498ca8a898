"""Writing the fault table: ``faults.json``, ``report.md`` and two figures."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .._output import output_folder, save_figure, write_json, write_text
from ._table import BAND_FACTOR, FLAG_WINDOW, MIN_HOLD, SEVERITIES, VARIANTS

JSON_KEYS = ("fault", "severity", "variant", "output_finite", "max_abs_output", "fault_flagged",
             "recovered", "recovery_time_s")
"""The keys every row of ``faults.json`` has (further keys: diagnostics of the row)."""


def _clean(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else (1e308 if v > 0 else -1e308)
    return v


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "**no**"
    if isinstance(v, float):
        return f"{v:.3g}"
    return str(v)


def _on(row: dict[str, Any]) -> str:
    """`` on joint j`` for a robot's row, else nothing."""
    return f" on joint {row['joint']}" if "joint" in row else ""


def markdown(rows: list[dict[str, Any]], notes: list[str], title: str) -> str:
    """The report: definitions, the table, and the faults never flagged."""
    cols = ("fault", "severity", *(("joint",) if any("joint" in r for r in rows) else ()),
            "variant", "output_finite", "max_abs_output",
            "fault_flagged", "flag_delay_cycles", "recovered", "recovery_time_s",
            "max_error_during", "max_error_after", "band")
    lines = [f"# Fault report: {title}", "",
             f"- flagged: a controller fault code within {FLAG_WINDOW} cycles of the fault's "
             f"first active cycle, or while the fault still acts (overrun: counted from the "
             f"first cycle the controller runs again); flag delay in cycles from that start",
             f"- recovered: after the fault ends, |e| stays within {BAND_FACTOR:g} x the "
             f"fault-free run's max |e| over the same stretch (plus the offset for "
             f"encoder_counts) to the end, for at least {MIN_HOLD:g} s; recovery time from the "
             f"fault end",
             "- severities: " + "; ".join(f"{k}: {', '.join(f'{s:g}' for s in v[0])} ({v[1]})"
                                          for k, v in SEVERITIES.items()), ""]
    lines += [f"- note: {n}" for n in notes]
    lines += ["", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(c)) for c in cols) + " |")
    unflagged = sorted({r["fault"] for r in rows if not r["fault_flagged"]})
    never = sorted({f for f in unflagged
                    if not any(r["fault_flagged"] for r in rows if r["fault"] == f)})
    lost = sorted(f"{r['fault']} {r['severity']:g}{_on(r)} ({r['variant']})" for r in rows
                  if not r["recovered"])
    lines += ["", f"Faults never flagged (any severity, any variant): {', '.join(never) or '-'}",
              "", f"Not recovered: {', '.join(lost) or '-'}", ""]
    top = {k: max(v[0]) for k, v in SEVERITIES.items()}
    worst = [r for r in rows if r["severity"] == top.get(r["fault"])]
    if worst:
        missed = [f"{r['fault']}{_on(r)} ({r['variant']})" for r in worst
                  if not r["fault_flagged"]]
        delays = [r["flag_delay_cycles"] for r in worst if r["fault_flagged"]]
        lines += [f"Highest severities: {len(worst) - len(missed)} of {len(worst)} flagged"
                  + (f", within {max(delays)} cycles" if delays else "")
                  + (f"; not flagged: {', '.join(missed)}" if missed else ""), ""]
    why = [r for r in rows if not r["fault_flagged"] and r.get("why_not_flagged")]
    if why:
        lines += ["## Not flagged, and why", ""]
        lines += [f"- {r['fault']} {r['severity']:g}{_on(r)} ({r['variant']}): "
                  f"{r['why_not_flagged']}" for r in why]
        lines.append("")
    return "\n".join(lines)


def figures(rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """Max error during the fault and recovery time, per fault and severity, per variant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    faults = list(dict.fromkeys(r["fault"] for r in rows))
    variants = [v for v in VARIANTS if any(r["variant"] == v for r in rows)]
    for key, ylabel, name in (("max_error_during", "max |e| during the fault", "faults_error.png"),
                              ("recovery_time_s", "recovery time [s] (missing: not recovered)",
                               "faults_recovery.png")):
        fig, ax = plt.subplots(figsize=(10, 4.5), constrained_layout=True)
        labels = [f"{r['fault']}\n{r['severity']:g}" + (f" j{r['joint']}" if "joint" in r else "")
                  for r in rows if r["variant"] == variants[0]]
        x = np.arange(len(labels))
        w = 0.8 / max(len(variants), 1)
        for j, v in enumerate(variants):
            vals = [r[key] if r[key] is not None else np.nan for r in rows if r["variant"] == v]
            ax.bar(x + (j - (len(variants) - 1) / 2) * w, vals, w, label=v)
        ax.set_xticks(x, labels, rotation=90, fontsize=7)
        ax.set_ylabel(ylabel)
        if key == "max_error_during":
            ax.set_yscale("log")
        ax.legend(fontsize=8)
        ax.set_title(", ".join(faults))
        p = out / name
        save_figure(fig, p, dpi=100)
        plt.close(fig)
        written.append(p)
    return written


def write_fault_report(rows: list[dict[str, Any]], notes: list[str], out: str | Path,
                       title: str = "", meta: dict[str, Any] | None = None) -> Path:
    """Write ``DIR/faults.json``, ``DIR/report.md`` and the figures (the folder replaced as a
    whole when all are written: rfpt._output); returns ``DIR``."""
    out = Path(out)
    doc = {"rows": [{k: _clean(v) for k, v in r.items()} for r in rows], "notes": notes,
           "definitions": {"flag_window_cycles": FLAG_WINDOW, "band_factor": BAND_FACTOR,
                           "min_hold_s": MIN_HOLD,
                           "severities": {k: {"values": list(v[0]), "unit": v[1]}
                                          for k, v in SEVERITIES.items()}},
           "meta": meta or {}}
    with output_folder(out, command="rfpt faults") as folder:
        write_json(folder / "faults.json", doc, indent=1, allow_nan=False)
        write_text(folder / "report.md", markdown(rows, notes, title))
        figures(rows, folder)
    return out
