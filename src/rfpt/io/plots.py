"""Figures of closed-loop runs (matplotlib, Agg backend; imported only when plotting)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def robust_limits(*series: np.ndarray, pct: float = 99.5, pad: float = 0.1) -> tuple[float, float]:
    """y-limits that contain ``pct`` % of the samples of every series (spikes clipped from view,
    never from the data)."""
    vals = np.concatenate([np.asarray(s)[np.isfinite(s)] for s in series])
    if vals.size == 0:
        return -1.0, 1.0
    lo, hi = np.percentile(vals, [100 - pct, pct])
    if hi <= lo:
        hi, lo = lo + 1.0, lo - 1.0
    with np.errstate(over="ignore", invalid="ignore"):  # a diverged run: values near 1e308
        span = hi - lo
        low, high = lo - pad * span, hi + pad * span
    if not (np.isfinite(low) and np.isfinite(high)):
        low, high = (lo, hi) if np.isfinite(span) else (lo / 2.0, hi / 2.0)
    return float(low), float(high)


PLOT_BUCKETS = 1500
"""A line of more than twice this many samples is drawn as its envelope over this many
equal buckets of samples (``envelope``): more than the pixel columns of a run's figure
(9 in at 110 dpi), so the figure shows every extreme; the data saved stays full."""


def envelope(t: np.ndarray, y: np.ndarray, buckets: int = PLOT_BUCKETS
             ) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` reduced for drawing: of every bucket of ``ceil(N / buckets)`` consecutive
    samples its smallest and its largest, in time order (the line's min/max envelope per
    pixel column; NaN samples count for neither, a bucket of NaN alone stays a gap).  A
    series of at most ``2 * buckets`` samples is returned as it is."""
    t, y = np.asarray(t), np.asarray(y)
    n = t.shape[0]
    if n <= 2 * buckets:
        return t, y
    size = -(-n // buckets)
    full = n // size * size
    block = y[:full].reshape(-1, size)
    finite = np.isfinite(block)
    lo = np.argmin(np.where(finite, block, np.inf), axis=1)
    hi = np.argmax(np.where(finite, block, -np.inf), axis=1)
    start = np.arange(block.shape[0]) * size
    idx = np.stack([start + np.minimum(lo, hi), start + np.maximum(lo, hi)], axis=1).ravel()
    idx = np.concatenate([idx, np.arange(full, n)])
    return t[idx], y[idx]


def _line(ax, t: np.ndarray, y: np.ndarray, *args, **kw):
    """``ax.plot`` of the series' ``envelope``."""
    return ax.plot(*envelope(t, y), *args, **kw)


def window(result, t0: float, t1: float) -> np.ndarray:
    """Boolean mask of the samples of ``result`` with ``t0 <= t <= t1`` [s]."""
    return (result.t >= t0) & (result.t <= t1)



def _figure_axes(axes, rows: int, figsize: tuple[float, float]):  # type: ignore[no-untyped-def]
    """``(figure, flat axes)``: the given axes and their figure, or a new pyplot figure of
    ``rows`` axes above each other (shared time axis)."""
    if axes is None:
        fig, axes = _plt().subplots(rows, 1, figsize=figsize, sharex=True,
                                    constrained_layout=True)
    else:
        fig = np.ravel(axes)[0].figure
    return fig, np.ravel(axes)

def plot_run(result, axes=None, title: str | None = None, unit: str = "m"):
    """Overview of one run: position, velocity, accelerations, input and tracking error (with
    ``n`` joints: positions, the error on a log scale and the input, one line per joint).

    Returns the matplotlib figure.
    """
    if getattr(result, "n_joints", 1) > 1:
        return _plot_joints(result, axes, title, unit)
    fig, ax = _figure_axes(axes, 5, RUN_FIGSIZE)
    t = result.t
    _line(ax[0], t, result.q_measured, lw=0.5, color="0.6", label="measured")
    _line(ax[0], t, result.q_nominal, "k--", lw=1, label="nominal $q^N$")
    _line(ax[0], t, result.q, lw=1, label="true $q^R$")
    ax[0].set_ylabel(f"position [{unit}]")
    _line(ax[1], t, result.dq_raw, lw=0.4, color="0.6", label="eq. 32a estimate")
    _line(ax[1], t, result.dq_used, lw=1, label="used by the error rule")
    _line(ax[1], t, result.dq_nominal, "k--", lw=1, label="nominal")
    ax[1].set_ylim(*robust_limits(result.dq_nominal, result.dq_used))
    ax[1].set_ylabel(f"velocity [{unit}/s]")
    _line(ax[2], t, result.ddq_des, lw=1, label=r"desired $\ddot q^{Des}$")
    _line(ax[2], t, result.ddq_def, lw=0.7, label=r"deformed $\ddot q^{Def}$")
    _line(ax[2], t, result.ddq_real_used, lw=0.7, label=r"realized (used) $\ddot q^{R}$")
    ax[2].set_ylim(*robust_limits(result.ddq_des, result.ddq_def))
    ax[2].set_ylabel(f"acceleration [{unit}/s²]")
    _line(ax[3], t, result.u_applied, lw=0.7)
    ax[3].set_ylim(*robust_limits(result.u_applied))
    ax[3].set_ylabel("control input")
    _line(ax[4], t, result.error, lw=1)
    ax[4].axhline(0, color="k", lw=0.5)
    ax[4].set_ylabel(f"error $q^N - q^R$ [{unit}]")
    ax[4].set_xlabel("time [s]")
    for a in ax[:3]:
        a.legend(loc="upper right", fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def _plot_joints(result, axes, title: str | None, unit: str):
    """``plot_run`` of an n-joint run."""
    return plot_joints(result.t, result.q_nominal, result.q, result.u_applied, axes=axes,
                       title=title, unit="rad" if unit == "m" else unit)


RUN_FIGSIZE = (9, 11)
"""Size [in] of ``plot_run``'s one-axis figure (five panels)."""
JOINTS_FIGSIZE = (9, 8)
"""Size [in] of ``plot_joints``' figure (three panels)."""


RUN_MARGINS_IN = {"left": 0.95, "right": 0.15, "bottom": 0.55, "top": 0.5, "between": 0.12}
"""Margins [in] of ``run_figure``'s panels: left (tick labels and the axis label), right,
bottom (time ticks and label), top (the title) and the gap between the stacked panels (their
shared time axis labelled on the last one only)."""


def run_figure(result, title: str | None = None):
    """``plot_run``'s figure as a bare ``matplotlib.figure.Figure``, outside pyplot (nothing
    to close; ``rfpt run`` saves it without importing pyplot).

    The panels sit at fixed margins (``RUN_MARGINS_IN``), not in a constrained layout: the
    layout engine measures every text of the figure in a draw of its own before the draw that
    renders, a third of the cost of writing the PNG (docs/benchmarks.md, "Warm rfpt run")."""
    from matplotlib.figure import Figure

    one = getattr(result, "n_joints", 1) == 1
    width, height = RUN_FIGSIZE if one else JOINTS_FIGSIZE
    rows = 5 if one else 3
    m = RUN_MARGINS_IN
    panel = (height - m["top"] - m["bottom"] - (rows - 1) * m["between"]) / rows
    fig = Figure(figsize=(width, height))
    fig.subplots_adjust(left=m["left"] / width, right=1.0 - m["right"] / width,
                        bottom=m["bottom"] / height, top=1.0 - m["top"] / height,
                        hspace=m["between"] / panel)
    axes = fig.subplots(rows, 1, sharex=True)
    return plot_run(result, axes=axes, title=title)


def plot_joints(t: np.ndarray, q_nominal: np.ndarray, q: np.ndarray, u: np.ndarray, *,
                axes=None, title: str | None = None, unit: str = "rad",
                input_label: str = "applied input"):
    """An n-joint run: positions (dashed: nominal), the tracking error on a log scale and the
    input, one line per joint (arrays of shape ``(N, n)``).  Returns the figure."""
    fig, ax = _figure_axes(axes, 3, JOINTS_FIGSIZE)
    n = q.shape[1]
    for j in range(n):
        line, = _line(ax[0], t, q[:, j], lw=1, label=f"joint {j + 1}")
        _line(ax[0], t, q_nominal[:, j], "--", lw=0.8, color=line.get_color())
        _line(ax[1], t, np.abs(q_nominal[:, j] - q[:, j]) + 1e-12, lw=0.7,
              color=line.get_color())
        _line(ax[2], t, u[:, j], lw=0.7, color=line.get_color())
    ax[1].set_yscale("log")
    ax[0].set_ylabel(f"position [{unit}] (dashed: nominal)")
    ax[1].set_ylabel(f"|q^N - q| [{unit}]")
    ax[2].set_ylim(*robust_limits(u))
    ax[2].set_ylabel(input_label)
    ax[2].set_xlabel("time [s]")
    ax[0].legend(loc="upper right", fontsize=7, ncol=min(n, 4))
    for a in ax:
        a.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def overlay(ax, results: Sequence, labels: Sequence[str], column: str, mask=None, **kw) -> None:
    """Plot one column of several runs on ``ax``."""
    for r, lab in zip(results, labels, strict=True):
        m = slice(None) if mask is None else mask
        y = r.error if column == "error" else getattr(r, column)
        ax.plot(r.t[m], y[m], label=lab, **kw)
