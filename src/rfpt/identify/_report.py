"""``rfpt identify`` outputs: ``identified.toml``, ``identification.json``, ``report.md`` and
figures (the fit against the measurement on the held-out part), written atomically."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .._output import json_safe
from ..logs._output import staged


def _figure(t: np.ndarray, measured: np.ndarray, predicted: np.ndarray, split: int,
            names: list[str], unit: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = measured.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.0 * n + 0.8), squeeze=False, sharex=True)
    tt = t - t[0]
    for j in range(n):
        ax = axes[j, 0]
        ax.plot(tt[split:], measured[split:, j], lw=1.4, label="measured (filtered)")
        ax.plot(tt[split:], predicted[split:, j], lw=0.9, ls="--", label="identified model")
        ax.set_ylabel(f"{names[j]} [{unit}]" if unit else names[j])
        if j == 0:
            ax.legend(fontsize=8)
            ax.set_title("held-out part of the log: command the identified model needs vs "
                         "the logged one")
    axes[-1, 0].set_xlabel("t - t0 [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _axis_report(ident: Any, doc: dict, source: str) -> str:
    d = ident.to_dict()
    lines = [f"# Identification of {source}: {ident.kind}", "",
             f"- samples: {d['samples']['rows']} (NaN rows dropped: "
             f"{d['samples']['dropped_nan_rows']}); regression rows {d['rows']} (decimated)",
             f"- filter: zero-phase Butterworth, order 4, cutoff {ident.cutoff:g} Hz, on the "
             "states, the regressor columns and the command alike",
             f"- condition number (column-normalized regressor): {d['condition_number']:.4g}",
             f"- transport delay from the command to the response: {ident.delay * 1e3:.4g} ms",
             f"- sensor noise: sigma {ident.noise.sigma:.4g}"
             + (f", quantum {ident.noise.quantum:.6g} (noise beside it "
                f"{ident.noise.sigma_beyond_quantization:.3g})" if ident.noise.quantum else ""),
             f"- timing: dt {ident.timing.dt:.9g} s, jitter sigma {ident.timing.jitter_sigma:.4g}"
             f" s, missed cycles {ident.timing.missed} of {ident.timing.ticks}, "
             f"{ident.timing.timing.effects() or 'ideal'}",
             f"- held-out ({ident.holdout:.0%} of the log) NRMSE of the command: "
             f"{ident.holdout_nrmse:.4g} (fitted part: {ident.fit_nrmse:.4g})", "",
             "| parameter | value | standard error |", "|---|---|---|"]
    for k, v in d["parameters"].items():
        lines.append(f"| {k} | {v['value']:.6g} | {v['se']:.3g} |")
    lines += ["", "![fit](fit.png)", "",
              f"`identified.toml` ({doc['name']}) runs with `rfpt run identified.toml`."]
    return "\n".join(lines) + "\n"


def _robot_report(ident: Any, doc: dict, source: str) -> str:
    d = ident.to_dict()
    reg = ident.regressor
    lines = [f"# Identification of {source}: robot ({reg.n} joints)", "",
             f"- samples: {d['samples']['rows']} (NaN rows dropped: "
             f"{d['samples']['dropped_nan_rows']}); regression rows {d['rows']}",
             f"- filter: zero-phase Butterworth, order 4, cutoff {ident.cutoff:g} Hz, on the "
             "regressor columns and the torques alike",
             f"- standard parameters {reg.p} (10 per link, armature, viscous, Coulomb per "
             f"joint), base parameters {d['n_base']}, excited {d['excited']} (standard error "
             "below 1 % of the value)",
             f"- condition number of the base regressor (column-normalized): "
             f"{d['condition_number']:.4g}",
             f"- transport delay: {ident.delay * 1e3:.4g} ms; timing: dt {ident.timing.dt:.9g}"
             f" s, jitter sigma {ident.timing.jitter_sigma:.3g} s, missed "
             f"{ident.timing.missed}",
             "- held-out NRMSE of the torques (base parameters / physically consistent "
             "model): " + ", ".join(f"{jn} {a:.3g} / {b:.3g}" for jn, a, b in zip(
                 reg.joint_names, ident.holdout_nrmse, ident.holdout_nrmse_physical,
                 strict=True)),
             f"- physically consistent fit: {ident.physical_info}",
             "- sensor noise sigma: " + ", ".join(f"{jn} {z.sigma:.3g}" for jn, z in zip(
                 reg.joint_names, ident.noise, strict=True)), "",
             "| base parameter | value | standard error | excited |", "|---|---|---|---|"]
    for k, v in d["base_parameters"].items():
        lines.append(f"| {k} | {v['value']:.6g} | {v['se']:.3g} | "
                     f"{'yes' if v['excited'] else 'no'} |")
    lines += ["", "![fit](fit.png)", "",
              "`identified.toml` is a robot scenario on `identified.urdf` (the physically "
              "consistent inertias, the viscous friction as the joints' damping, the Coulomb "
              "friction as their friction); its MuJoCo plant has the identified armature, "
              "damping and friction loss.  Today's Pinocchio model of the controller reads the "
              "URDF's damping only: the armature and the Coulomb friction are in "
              "`identification.json` (`rfpt.identify.IdentifiedRobotModel` applies them)."]
    return "\n".join(lines) + "\n"


def write_identification(ident: Any, doc: dict[str, Any], out: str | Path, *,
                         source: str, urdf_text: str | None = None) -> dict[str, Path]:
    """All outputs under ``out`` (atomically)."""
    import tomli_w

    robot = urdf_text is not None
    with staged(out, "rfpt identify") as tmp:
        (tmp / "identified.toml").write_text(
            f"# rfpt identify --model {'robot' if robot else ident.kind} {source}\n"
            + tomli_w.dumps(_json_safe_toml(doc)))
        if robot:
            (tmp / "identified.urdf").write_text(urdf_text)
        (tmp / "identification.json").write_text(json.dumps(json_safe(ident.to_dict()),
                                                             indent=1))
        f = ident.filtered
        if robot:
            names = ident.regressor.joint_names
            _figure(f.t, ident.measured, ident.prediction, ident.split, names, "N m",
                    tmp / "fit.png")
            text = _robot_report(ident, doc, source)
        else:
            _figure(f.t, ident.measured[:, None], ident.prediction[:, None], ident.split,
                    ["u"], "", tmp / "fit.png")
            text = _axis_report(ident, doc, source)
        (tmp / "report.md").write_text(text)
    names = ["identified.toml", "identification.json", "report.md", "fit.png"]
    if robot:
        names.append("identified.urdf")
    return {n: Path(out) / n for n in names}


def _json_safe_toml(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _json_safe_toml(v) for k, v in x.items() if v is not None}
    if isinstance(x, list | tuple):
        return [_json_safe_toml(v) for v in x]
    if isinstance(x, np.floating):
        return float(x)
    if isinstance(x, np.integer):
        return int(x)
    return x
