"""Summary table (printed, CSV, markdown) and plot of a sweep Dataset.

The table has one row per combination of the non-seed grid axes; the runs over ``seed`` (and
``sample``) are summarized by median, minimum and maximum of each error metric and the
fraction of diverged runs (docs/conventions.md §3.7: with noise, quote several seeds, never one).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .._output import atomic_path, save_figure, write_text
from ._spec import SAMPLE_DIM, SEED_AXIS, Sweep

SUMMARY_METRICS = ("max_error", "steady_state_max_error", "rms_error", "control_effort")


def summary_frame(ds: Any):
    """``pandas.DataFrame``: per point of the non-seed axes, statistics over seeds/samples."""
    import pandas as pd

    spread = [d for d in (SEED_AXIS, SAMPLE_DIM) if d in ds.dims]
    keys = [d for d in ds["max_error"].dims if d not in spread]  # not a robot's joint
    cols: dict[str, Any] = {}
    for m in SUMMARY_METRICS:
        v = ds[m].where(np.isfinite(ds[m]))
        if spread:
            cols[f"{m}_median"] = v.median(spread)
            cols[f"{m}_min"] = v.min(spread)
            cols[f"{m}_max"] = v.max(spread)
        else:
            cols[m] = v
    cols["diverged_fraction"] = ds["diverged"].mean(spread) if spread else ds["diverged"]
    cols["runs"] = ds["run_done"].sum(spread) if spread else ds["run_done"]
    import xarray as xr

    red = xr.Dataset(cols)
    if keys:
        return red.to_dataframe().reset_index()[keys + list(cols)]
    return pd.DataFrame({k: [float(v.values)] for k, v in red.items()})


def markdown_table(df: Any, floatfmt: str = ".4g") -> str:
    """A pipe table of a DataFrame (no extra dependency)."""
    def fmt(v: Any) -> str:
        if isinstance(v, float | np.floating):
            return format(float(v), floatfmt)
        return str(v)
    head = "| " + " | ".join(str(c) for c in df.columns) + " |"
    sep = "|" + "|".join("---" for _ in df.columns) + "|"
    rows = ["| " + " | ".join(fmt(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join([head, sep, *rows])


def plot_dataset(ds: Any, metric: str = "steady_state_max_error"):
    """Heat map over two non-seed axes, a line with spread over one, else a distribution."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spread = [d for d in (SEED_AXIS, SAMPLE_DIM) if d in ds.dims]
    keys = [d for d in ds["max_error"].dims if d not in spread]  # not a robot's joint
    v = ds[metric].where(np.isfinite(ds[metric]))
    med = v.median(spread) if spread else v
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    if len(keys) >= 2:
        a, b = keys[0], keys[1]
        extra = [k for k in keys[2:]]
        m2 = med.isel({k: 0 for k in extra}) if extra else med
        im = ax.pcolormesh(np.arange(ds.sizes[b]), np.arange(ds.sizes[a]),
                           m2.transpose(a, b).values, shading="nearest")
        ax.set_xticks(np.arange(ds.sizes[b]), [f"{x:.3g}" if isinstance(x, float) else str(x)
                                               for x in ds[b].values], rotation=45)
        ax.set_yticks(np.arange(ds.sizes[a]), [f"{x:.3g}" if isinstance(x, float) else str(x)
                                               for x in ds[a].values])
        ax.set_xlabel(b)
        ax.set_ylabel(a)
        fig.colorbar(im, ax=ax, label=f"{metric} (median over {', '.join(spread) or 'runs'})")
        if extra:
            ax.set_title(f"{', '.join(f'{k} = {ds[k].values[0]}' for k in extra)}")
    elif len(keys) == 1:
        a = keys[0]
        x = ds[a].values
        xs = np.arange(len(x)) if x.dtype.kind in "OUS" else x
        ax.plot(xs, med.values, "o-", label="median")
        if spread:
            ax.fill_between(xs, v.min(spread).values, v.max(spread).values, alpha=0.3,
                            label="min-max")
        ax.set_xlabel(a)
        ax.set_ylabel(metric)
        ax.legend()
    else:
        vals = v.values.ravel()
        vals = vals[np.isfinite(vals)]
        ax.hist(vals, bins=max(5, min(50, int(np.sqrt(max(vals.size, 1))))))
        ax.set_xlabel(metric)
        ax.set_ylabel(f"runs (over {', '.join(spread)})")
    fig.tight_layout()
    return fig


def write_report(ds: Any, sweep: Sweep, out: Path, print_rows: int = 20) -> Any:
    """Print the summary, write ``summary.csv``, ``summary.md`` and ``sweep.png``."""
    df = summary_frame(ds)
    with atomic_path(out / "summary.csv") as tmp:
        df.to_csv(tmp, index=False)
    md = markdown_table(df)
    write_text(out / "summary.md", f"# Sweep {sweep.name}\n\n{ds.attrs['runs_done']} of "
                                   f"{ds.attrs['runs']} runs\n\n{md}\n")
    lines = md.splitlines()
    print("\n".join(lines[:2 + print_rows]))
    if len(lines) > 2 + print_rows:
        print(f"... ({len(lines) - 2 - print_rows} more rows in {out / 'summary.md'})")
    try:
        fig = plot_dataset(ds)
        save_figure(fig, out / "sweep.png", dpi=100)
        import matplotlib.pyplot as plt

        plt.close(fig)
    except ImportError:  # pragma: no cover - matplotlib is a declared dependency
        pass
    return df
