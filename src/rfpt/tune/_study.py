"""The optuna side of ``rfpt tune``: storage, sampler, trials, parallel workers.

A study lives in an optuna storage (for ``rfpt tune`` a SQLite database): opening it again with
the same study name resumes it, the trials already there are kept and never recomputed, and
several processes can add trials to it at once (SQLite's locking, a 60 s busy timeout).

Reproducibility: the sampler (TPE, or NSGA-II) is seeded with ``seed + n_existing`` where
``n_existing`` is the number of trials already in the study, so the same command on the same
database state proposes the same parameters, and a resumed study does not repeat the random
start-up points of the first invocation.  With ``workers = 1`` a run is reproducible trial for
trial.  With ``workers > 1`` each worker ``k`` is seeded ``seed + n_existing + 7919 k`` and every
trial is still a deterministic function of its parameters, but which parameters are proposed
depends on the order in which the workers finish trials (timing): the set of trials is not
reproducible, each trial's result is.
"""

from __future__ import annotations

import math
import multiprocessing
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

from .. import _progress, _validate

SAMPLERS = ("tpe", "nsga2")
WORKER_SEED_STRIDE = 7919


def _quiet_optuna() -> Any:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna


def open_storage(url: str | None) -> Any:
    """An optuna storage: ``None`` in memory, else an RDB URL (``sqlite:///path/study.db``).

    Raises
    ------
    ValueError
        ``--storage ...: cannot open`` with the reason, when the database cannot be opened.
    """
    optuna = _quiet_optuna()
    if url is None:
        return optuna.storages.InMemoryStorage()
    if not isinstance(url, str) or "://" not in url:
        raise _validate.ConfigError("--storage", "a database URL such as "
                                    "sqlite:///DIR/study.db", url)
    kwargs = {"connect_args": {"timeout": 60}} if url.startswith("sqlite") else {}
    try:
        return optuna.storages.RDBStorage(url, engine_kwargs=kwargs)
    except Exception as exc:  # noqa: BLE001 - sqlalchemy/optuna raise many kinds
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"--storage: cannot open {url!r}: {reason}") from None


def make_sampler(name: str, seed: int) -> Any:
    """A seeded optuna sampler: ``"tpe"`` (multivariate TPE, multi-objective capable) or
    ``"nsga2"``.  Both honour the constraints a trial sets (``trial.set_constraint``)."""
    optuna = _quiet_optuna()
    name = _validate.choice("--sampler", name, SAMPLERS)
    if name == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=seed, population_size=16)
    return optuna.samplers.TPESampler(seed=seed, multivariate=True, n_startup_trials=10)


def open_study(storage: Any, study_name: str, directions: Sequence[str],
               config: dict[str, Any]) -> Any:
    """Create the study, or load it if it exists (then it must be of the same ``config``)."""
    optuna = _quiet_optuna()
    try:
        study = optuna.create_study(storage=storage, study_name=study_name,
                                    directions=list(directions), load_if_exists=True)
    except ValueError as exc:
        raise ValueError(f"--study-name {study_name!r}: {str(exc).splitlines()[0]}") from None
    stored = study.user_attrs.get("rfpt_config")
    if stored is None:
        study.set_user_attr("rfpt_config", config)
    elif stored != config:
        diff = sorted(k for k in set(stored) | set(config) if stored.get(k) != config.get(k))
        raise ValueError(f"--study-name {study_name!r}: the stored study tunes another "
                         f"problem (differs in {', '.join(diff)}); use another --study-name "
                         "or storage")
    return study


def n_trials_in(study: Any) -> int:
    """Trials in the study (any state)."""
    return len(study.get_trials(deepcopy=False))


def run_trials(study: Any, objective: Callable[[Any], Any], n_trials: int, *,
               total: int | None = None, desc: str = "tune",
               on_done: Callable[[], int] | None = None) -> None:
    """``n_trials`` trials of ``objective`` in this process, with a progress bar over
    ``total`` trials (default ``n_trials``; more when worker processes add trials too, which
    ``on_done()`` counts: then the bar follows until the workers end)."""
    total = n_trials if total is None else total
    with _progress.progress(total, desc, unit="trial") as bar:
        def tick(study: Any, trial: Any) -> None:
            if on_done is None:
                bar.update(1)
            else:
                bar.update(max(0, on_done() - bar.n))
            best = [t.values[0] for t in study.get_trials(deepcopy=False)
                    if t.values is not None and math.isfinite(t.values[0])]
            if best:
                bar.set_postfix_str(f"best {min(best):.3g}")
        study.optimize(objective, n_trials=n_trials, callbacks=[tick], catch=())
        if on_done is not None:
            while bar.n < total and _others_running():
                time.sleep(0.5)
                bar.update(max(0, on_done() - bar.n))


_WORKERS: list[multiprocessing.process.BaseProcess] = []


def _others_running() -> bool:
    return any(p.is_alive() for p in _WORKERS)


def start_workers(target: Callable[..., None], args_list: Sequence[tuple]) -> None:
    """Start one spawned process per argument tuple (joined by :func:`join_workers`)."""
    ctx = multiprocessing.get_context("spawn")
    for args in args_list:
        p = ctx.Process(target=target, args=args, daemon=True)
        p.start()
        _WORKERS.append(p)


def join_workers() -> list[int]:
    """Wait for the worker processes; their exit codes."""
    codes = []
    while _WORKERS:
        p = _WORKERS.pop()
        p.join()
        codes.append(int(p.exitcode or 0))
    return codes


def split_trials(n_trials: int, workers: int) -> list[int]:
    """``n_trials`` shared among ``workers`` as evenly as possible (first ones get more)."""
    base, extra = divmod(n_trials, workers)
    return [base + (1 if k < extra else 0) for k in range(workers)]


def minimize(cost: Callable[[dict[str, float]], float], space: Sequence[Any], budget: int, *,
             seed: int = 0, start: bool = True,
             on_trial: Callable[[float], None] | None = None) -> tuple[dict[str, float], float,
                                                                        list[float]]:
    """Minimize ``cost(params)`` over ``space`` (:class:`~rfpt.tune.ParamRange` s) with
    ``budget`` evaluations: seeded multivariate TPE in an in-memory study, the ranges' start
    point evaluated first (when ``start`` and inside the ranges).

    Returns the best parameters, their cost and the cost of every evaluation in order
    (``inf`` for a parameter set the cost rejects).
    """
    from ._space import in_range

    optuna = _quiet_optuna()
    budget = _validate.integer("budget", budget, ge=1)
    study = optuna.create_study(direction="minimize", sampler=make_sampler("tpe", seed))
    first = {r.name: r.start for r in space}
    if start and all(in_range(r, first[r.name]) for r in space):
        study.enqueue_trial(first)
    history: list[float] = []

    def objective(trial: Any) -> float:
        c = float(cost({r.name: r.suggest(trial) for r in space}))
        c = c if math.isfinite(c) else math.inf
        history.append(c)
        if on_trial is not None:
            on_trial(c)
        return c

    study.optimize(objective, n_trials=budget, catch=())
    best = min(study.trials, key=lambda t: (t.value, t.number))
    return dict(best.params), float(best.value), history
