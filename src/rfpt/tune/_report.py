"""What ``rfpt tune`` writes: ``tune.json``, the tuned scenario as TOML, and figures."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._output import inside, save_figure, write_json, write_text


def feasible(trial: Any) -> bool:
    """A finished trial with finite values that meets its constraint (``<= 0``)."""
    return (trial.values is not None and all(math.isfinite(v) for v in trial.values)
            and all(c <= 0 for c in trial.constraints.values()))


def pareto_mask(values: np.ndarray) -> np.ndarray:
    """Rows of ``values`` (all objectives minimized) that no other row dominates (Pareto
    optimality: ``b`` dominates ``a`` if ``b <= a`` everywhere and ``b < a`` somewhere)."""
    v = np.asarray(values, dtype=float)
    keep = np.ones(len(v), dtype=bool)
    for i in range(len(v)):
        dominated = np.all(v <= v[i], axis=1) & np.any(v < v[i], axis=1)
        keep[i] = not dominated.any()
    return keep


def pareto_trials(trials: Sequence[Any]) -> list[Any]:
    """The feasible trials on the Pareto front, sorted by the first objective."""
    ok = [t for t in trials if feasible(t)]
    if not ok:
        return []
    mask = pareto_mask(np.array([t.values for t in ok]))
    return sorted((t for t, m in zip(ok, mask, strict=True) if m),
                  key=lambda t: (t.values[0], t.number))


def best_trial(trials: Sequence[Any]) -> Any | None:
    """The feasible trial with the lowest first objective (ties: the others, then the number);
    with several objectives it is the front's end point of the first one."""
    ok = [t for t in trials if feasible(t)]
    return min(ok, key=lambda t: (*t.values, t.number)) if ok else None


USER_FILE_KEYS = (("plant", "function"), ("plant", "stepper"), ("plant", "path"),
                  ("plant", "urdf"), ("controller", "model", "function"),
                  ("controller", "model", "urdf"))
"""Fields of a scenario that name a file of the user (``"file.py:name"``, an FMU, a robot
file)."""


def _relative_reference(ref: Any, base: Path | None, out: Path) -> Any:
    """The file reference ``ref`` (relative to ``base``, or absolute) relative to ``out``,
    the folder of the tuned scenario, so that it runs from there and names no absolute
    path of the machine it was tuned on."""
    if not isinstance(ref, str):
        return ref
    module, sep, name = ref.rpartition(":") if ref.count(":") == 1 and ".py:" in ref \
        else (ref, "", "")
    file = Path(module)
    if not file.is_absolute():
        if base is None or not (base / file).exists():  # e.g. a shipped robot file's name
            return ref
        file = base / file
    elif not file.exists():
        return ref
    rel = os.path.relpath(os.path.abspath(file), os.path.abspath(out))
    return f"{Path(rel).as_posix()}{sep}{name}"


def tuned_toml(problem: Any, params: dict[str, float], out: Path) -> str:
    """The tuned scenario as TOML text for a file in folder ``out``: the scenario file's own
    text with the tuned values, name and description set (its comments and layout kept, by
    tomlkit), its file references relative to ``out``; a scenario not read from a file is
    written from its document (``tuned_document``)."""
    import tomlkit

    sc = problem.scenario
    path = getattr(sc, "path", None)
    if path is None or not Path(path).is_file():
        doc: Any = tuned_document(problem, params)
        base = None
    else:
        doc = tomlkit.parse(Path(path).read_text(encoding="utf-8"))
        for dotted, value in problem.overrides(params).items():
            table = doc
            *parents, key = dotted.split(".")
            for part in parents:
                if part not in table:
                    table[part] = tomlkit.table()
                table = table[part]
            table[key] = value
        new = tuned_document(problem, params)
        doc["name"] = new["name"]
        doc["description"] = new["description"]
        base = Path(path).parent
    for keys in USER_FILE_KEYS:
        table = doc
        for part in keys[:-1]:
            table = table.get(part) if hasattr(table, "get") else None
            if table is None:
                break
        if table is not None and keys[-1] in table:
            table[keys[-1]] = _relative_reference(table[keys[-1]], base, out)
    return tomlkit.dumps(doc)


def tuned_document(problem: Any, params: dict[str, float]) -> dict[str, Any]:
    """The scenario document with the tuned parameters (a TOML ``rfpt run`` accepts)."""
    from ..experiments import apply_overrides

    doc = apply_overrides(problem.scenario.source, problem.overrides(params))
    doc["name"] = f"{problem.scenario.name}_tuned"
    doc["description"] = (f"{problem.scenario.source.get('description', problem.scenario.name)}"
                          f" -- tuned by rfpt tune ({', '.join(problem.objectives)})")
    return doc


def _plot_front(study: Any, problem: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    trials = study.get_trials(deepcopy=False)
    ok = [t for t in trials if feasible(t)]
    front = pareto_trials(trials)
    fig, ax = plt.subplots(figsize=(6, 4.2))
    if ok:
        v = np.array([t.values for t in ok])
        ax.scatter(v[:, 0], v[:, 1], s=14, c="0.6", label="feasible trials")
    if front:
        f = np.array([t.values for t in front])
        ax.plot(f[:, 0], f[:, 1], "o-", color="C3", ms=5, label="Pareto front")
    start = next((t for t in trials if t.user_attrs.get("start") and feasible(t)), None)
    if start is not None:
        ax.plot(*start.values[:2], "k*", ms=12, label="scenario's settings")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(problem.objectives[0])
    ax.set_ylabel(problem.objectives[1])
    ax.set_title(f"{problem.scenario.name}: {len(trials)} trials")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _plot_history(study: Any, problem: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    trials = study.get_trials(deepcopy=False)
    n = [t.number for t in trials if feasible(t)]
    v = [t.values[0] for t in trials if feasible(t)]
    fig, ax = plt.subplots(figsize=(6, 4.2))
    if v:
        ax.semilogy(n, v, "o", ms=4, color="C0", label=problem.objectives[0])
        ax.semilogy(n, np.minimum.accumulate(v), "-", color="C3", label="best so far")
    bad = [t.number for t in trials if t.values is not None and not feasible(t)]
    if bad and v:
        ax.plot(bad, [max(v)] * len(bad), "x", color="0.5", label="infeasible or diverged")
    ax.set_xlabel("trial")
    ax.set_ylabel(problem.objectives[0])
    ax.set_title("optimization history")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _plot_importances(study: Any, problem: Any, path: Path) -> str | None:
    """optuna's PED-ANOVA parameter importances of the first objective (feasible trials)."""
    import matplotlib.pyplot as plt
    import optuna

    ok = [t for t in study.get_trials(deepcopy=False) if feasible(t)]
    if len(ok) < 3 or len(problem.space) < 2:
        return "fewer than 3 feasible trials"
    sub = optuna.create_study(directions=["minimize"])
    sub.add_trials([optuna.trial.create_trial(params=t.params, distributions=t.distributions,
                                              value=math.log10(t.values[0])) for t in ok])
    imp = optuna.importance.get_param_importances(
        sub, evaluator=optuna.importance.PedAnovaImportanceEvaluator())
    fig, ax = plt.subplots(figsize=(6, 3.2))
    names = list(imp)[::-1]
    ax.barh(names, [imp[k] for k in names], color="C0")
    ax.set_xlabel(f"importance for log10 {problem.objectives[0]} (PED-ANOVA)")
    ax.set_title("parameter importances")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return None


def write_outputs(out: Path, study: Any, problem: Any, result: dict[str, Any],
                  final: Path | None = None) -> None:
    """``tune.json``, ``<name>_tuned.toml`` and the figures into ``out`` (adds their names to
    ``result``); ``final``: the folder ``out`` becomes (the tuned TOML's file references are
    relative to it)."""
    import matplotlib

    matplotlib.use("Agg")

    files = {}
    if result["best"] is not None:
        toml = inside(out, f"{problem.scenario.name}_tuned.toml")
        write_text(toml, tuned_toml(problem, result["best"]["params"], final or out))
        files["scenario"] = toml.name
    if len(problem.objectives) > 1:
        _plot_front(study, problem, out / "pareto_front.png")
        files["pareto_front"] = "pareto_front.png"
    _plot_history(study, problem, out / "history.png")
    files["history"] = "history.png"
    why = _plot_importances(study, problem, out / "importances.png")
    if why is None:
        files["importances"] = "importances.png"
    else:
        result["importances_skipped"] = why
    result["files"] = files
    write_json(out / "tune.json", _plain(result), indent=1, allow_nan=False)


def _plain(x: Any) -> Any:
    """JSON-ready copy: numpy scalars as Python numbers, tuples as lists, non-finite numbers
    (a diverged run's metrics) as ``null``."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
