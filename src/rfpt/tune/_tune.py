"""``tune_scenario``: the body of ``rfpt tune`` (search, held-out check, outputs)."""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .. import _validate
from ._problem import (
    DEFAULT_OBJECTIVES,
    HELD_OUT_SEEDS,
    Problem,
    make_problem,
    parse_objectives,
)
from ._report import best_trial, feasible, pareto_trials, write_outputs
from ._space import in_range, search_space
from ._study import (
    claim_streams,
    die_with_parent,
    fail_dead_trials,
    join_workers,
    make_sampler,
    n_trials_in,
    open_storage,
    open_study,
    run_trials,
    split_trials,
    sqlite_file,
    start_workers,
    storage_lock,
    stream_seed,
)

RESULT = "result"
"""The folder inside ``--out`` that holds a tuning run's report (``tune.json``, the tuned
scenario, the figures), replaced as a whole when the run completes (rfpt._output); the study
database ``study.db`` stays beside it, so that processes sharing it never see it move."""


def make_objective(problem: Problem) -> Callable[[Any], list[float]]:
    """The optuna objective of ``problem``: a trial's parameters -> objective values.

    The constraint value is set as the trial's ``convergence_margin`` constraint (optuna's
    samplers and ``best_trial`` honour it); a trial that violates it is not
    simulated (its values are ``inf``), nor one the controller rejects.
    """
    k = len(problem.objectives)

    def objective(trial: Any) -> list[float] | float:
        params = {p.name: p.suggest(trial) for p in problem.space}
        margin = problem.margin(params)
        if margin is not None:
            trial.set_constraint("convergence_margin", margin)
            trial.set_user_attr("max_abs_g_prime", margin + 1.0)
        if margin is not None and margin > 0:
            trial.set_user_attr("skipped", "convergence constraint |G'| < 1 violated")
            values = [math.inf] * k
        else:
            try:
                values, diverged = problem.evaluate(params)
                trial.set_user_attr("diverged_runs", diverged)
            except ValueError as exc:
                trial.set_user_attr("skipped", str(exc).splitlines()[0])
                values = [math.inf] * k
        return values if k > 1 else values[0]

    return objective


def _config(problem: Problem) -> dict[str, Any]:
    """What identifies the problem a study tunes (checked when a study is resumed)."""
    source = json.dumps(problem.scenario.source, sort_keys=True, default=str)
    return {"scenario": problem.scenario.name,
            "scenario_sha1": hashlib.sha1(source.encode()).hexdigest(),
            "objectives": list(problem.objectives),
            "space": [r.to_dict() for r in problem.space], **problem.settings}


def _problem_of(doc: Mapping[str, Any], options: Mapping[str, Any], threads: int | None,
                base_dir: str | None = None) -> Problem:
    from ..experiments import scenario_from_dict

    sc = scenario_from_dict(doc, base_dir)  # base_dir: a robot's files next to the scenario
    space = search_space(sc.controller, options["ranges"], options["parameters"])
    return make_problem(sc, space, tuple(options["objectives"]), robust=options["robust"],
                        spread=options["spread"], seed=options["seed"], threads=threads)


def _worker(parent: int, doc: dict, options: dict, storage_url: str, study_name: str,
            n_trials: int, sampler_seed: int, base_dir: str | None = None) -> None:
    """One parallel worker process: adds ``n_trials`` trials to the shared study; ends with
    its parent ``parent``."""
    die_with_parent(parent)
    from .._jit_cache import share_compiles

    share_compiles()  # the workers start at once, cold: each function compiled once
    problem = _problem_of(doc, options, threads=1, base_dir=base_dir)
    study = open_study(open_storage(storage_url), study_name,
                       ["minimize"] * len(problem.objectives), _config(problem))
    study.sampler = make_sampler(options["sampler"], sampler_seed)
    from .. import _progress

    _progress.set_quiet(True)
    run_trials(study, make_objective(problem), n_trials)


def tune_scenario(scenario: str | Path | Any, out: str | Path, *, trials: int = 60,
                  storage: str | None = "default", objectives: str | Sequence[str] =
                  DEFAULT_OBJECTIVES, robust: int = 0, spread: float = 0.3, workers: int = 1,
                  seed: int = 0, study_name: str | None = None, sampler: str = "tpe",
                  ranges: Mapping[str, tuple[float, float]] | None = None,
                  parameters: Sequence[str] | None = None,
                  log: Callable[[str], None] = print) -> dict[str, Any]:
    """Tune an RFPT scenario with optuna and write the results into ``out``.

    Parameters
    ----------
    scenario : path, shipped scenario name or Scenario
    out : path
        Output folder: the study database ``study.db`` (by default) and the folder
        ``result`` (``RESULT``) with ``tune.json``, ``<name>_tuned.toml`` and the figures,
        replaced as a whole when the run completes.
    trials : int
        Trials to add to the study in this invocation (a resumed study keeps its trials).
    storage : str or None
        optuna storage URL; ``"default"``: ``sqlite:///<out>/study.db``; ``None``: in memory.
    objectives : str or sequence of str
        Names from ``rfpt.tune.OBJECTIVES`` (two or more: a multi-objective study and its
        Pareto front).
    robust : int
        Monte Carlo draws of model mismatch and noise per trial (``0``: nominal plant, three
        noise seeds).
    spread : float
        Relative half-width of the mismatch draws.
    workers : int
        Processes adding trials to the study at once (needs a database storage).
    seed : int
        Seed of the sampler and of the mismatch draws.
    study_name : str, optional
        Default: the scenario's name.
    sampler : {"tpe", "nsga2"}
    ranges : mapping, optional
        ``name -> (low, high)`` replacing default ranges (``rfpt.tune._space``).
    parameters : sequence of str, optional
        The parameters to search (default: all that apply).

    Returns
    -------
    dict
        What ``tune.json`` holds.
    """
    from .. import _output
    from ..experiments import Scenario, load_scenario

    t0 = time.perf_counter()
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    trials = _validate.integer("--trials", trials, ge=0, le=100_000)
    workers = _validate.integer("--workers", workers, ge=1, le=256)
    seed = _validate.integer("--seed", seed, ge=0, le=2**31 - 1)
    objs = parse_objectives(objectives)
    out = Path(out)
    _output.check_out(out)
    _output.check_out(out / RESULT)
    in_out = storage == "default"
    if in_out:
        storage = f"sqlite:///{(out / 'study.db').resolve()}"
    if workers > 1 and storage is None:
        raise _validate.ConfigError("--workers", "1 without a database storage (--storage)",
                                    workers)
    db = sqlite_file(storage)
    if db is not None and db.is_relative_to((out / RESULT).resolve()):
        raise _validate.ConfigError("--storage", f"a database outside {out / RESULT} (that "
                                    "folder is replaced by each run)", storage)
    options = {"ranges": {k: tuple(v) for k, v in dict(ranges or {}).items()},
               "parameters": None if parameters is None else list(parameters),
               "objectives": list(objs), "robust": robust, "spread": spread, "seed": seed,
               "sampler": sampler}
    space = search_space(sc.controller, options["ranges"], options["parameters"])
    problem = make_problem(sc, space, objs, robust=robust, spread=spread, seed=seed,
                           threads=1 if workers > 1 else None)
    make_sampler(sampler, seed)  # validates the name before anything is written
    name = study_name or sc.name
    if in_out:  # the study database goes into out: create it first
        _output.state_folder(out, command="rfpt tune")
    study, n_failed, stream = _open(storage, name, problem, workers)
    if not in_out:  # another storage: opened (checked) before out is created
        _output.state_folder(out, command="rfpt tune")
    n_before = n_trials_in(study)
    log(f"study {name!r} in {storage or 'memory'}: {n_before} trials so far"
        + (f" ({n_failed} left running by a killed process, marked failed)" if n_failed else "")
        + f", adding {trials} ({workers} worker{'s' if workers > 1 else ''})")
    start_params = {r.name: r.start for r in space}
    held_start = problem.held_out(start_params)  # also compiles the loop before the bar
    study.sampler = make_sampler(sampler, stream_seed(seed, stream))
    shares = split_trials(trials, workers)
    if workers > 1:
        base = None if sc.base_dir is None else str(sc.base_dir)
        start_workers(_worker, [(sc.source, options, storage, name, shares[k],
                                 stream_seed(seed, stream + k), base)
                                for k in range(1, workers) if shares[k]])
    try:
        done = (lambda: n_trials_in(study) - n_before) if workers > 1 else None
        run_trials(study, make_objective(problem), shares[0], total=trials,
                   desc=f"tune {sc.name}", on_done=done)
    finally:
        codes = join_workers()
    if any(codes):
        raise RuntimeError(f"a tuning worker failed (exit codes {codes})")
    result = _summary(study, problem, storage, name, held_start, start_params, seed, workers,
                      sampler)
    result["elapsed_s"] = time.perf_counter() - t0
    with _output.output_folder(out / RESULT, command="rfpt tune") as folder:
        write_outputs(folder, study, problem, result, final=Path(out) / RESULT)
    b = result["best"]
    if b is not None:
        ho = result["held_out"]
        log(f"{result['n_trials']} trials; best {objs[0]} {b['values'][0]:.4g}; held-out "
            f"steady-state max error {ho['best']['steady_state_max_error']['mean']:.4g} (start "
            f"{ho['start']['steady_state_max_error']['mean']:.4g}); wrote {out / RESULT}")
    return result


def _open(storage: str | None, name: str, problem: Problem, workers: int) -> tuple[Any, int,
                                                                                   int]:
    """Open (or create) the study under the storage's lock, fail the trials of ended
    processes, claim ``workers`` seed streams, enqueue the start point of a new study;
    ``(study, trials failed, first stream)``."""
    with storage_lock(storage):  # processes starting together: one at a time here
        study = open_study(open_storage(storage), name,
                           ["minimize"] * len(problem.objectives), _config(problem))
        n_failed = fail_dead_trials(study)
        stream = claim_streams(study, workers)
        if not study.get_trials(deepcopy=False):  # a new study: the start point first
            start = {r.name: r.start for r in problem.space}
            if all(in_range(r, start[r.name]) for r in problem.space):
                study.enqueue_trial(start, user_attrs={"start": True})
    return study, n_failed, stream


def _summary(study: Any, problem: Problem, storage: str | None, name: str,
             held_start: dict, start_params: dict, seed: int, workers: int,
             sampler: str) -> dict[str, Any]:
    trials = study.get_trials(deepcopy=False)
    best = best_trial(trials)
    start_trial = next((t for t in trials if t.user_attrs.get("start")), None)
    pareto = pareto_trials(trials)
    held_best = problem.held_out(best.params) if best is not None else None
    return {
        "scenario": problem.scenario.name,
        "study_name": name,
        "storage": storage,
        "objectives": list(problem.objectives),
        "directions": ["minimize"] * len(problem.objectives),
        "sampler": sampler, "seed": seed, "workers": workers,
        "n_trials": sum(1 for t in trials if t.state.is_finished()),
        "n_complete": sum(1 for t in trials if t.values is not None),
        "n_failed": sum(1 for t in trials if t.state.name == "FAIL"),
        "n_feasible": sum(1 for t in trials if feasible(t)),
        "space": [r.to_dict() for r in problem.space],
        "b_c": problem.b_c,
        "convergence": {"slope_range": problem.slope_range,
                        "fixed_point_range": list(problem.fixed_point_range),
                        "note": problem.constraint_note},
        "training": {"robust": problem.settings["robust"], "spread": problem.settings["spread"],
                     "seeds": problem.seeds, "duration": float(problem.scenario.duration)},
        "start": {"params": start_params},
        "start_values": _finite_list(start_trial.values) if start_trial and start_trial.values
        else None,
        "best": None if best is None else {
            "number": best.number, "params": dict(best.params),
            "values": _finite_list(best.values),
            "max_abs_g_prime": best.user_attrs.get("max_abs_g_prime")},
        "pareto": [{"number": t.number, "params": dict(t.params),
                    "values": _finite_list(t.values)} for t in pareto],
        "held_out": {"seeds": list(HELD_OUT_SEEDS), "start": held_start, "best": held_best},
    }


def _finite_list(values: Sequence[float]) -> list[float | None]:
    return [float(v) if math.isfinite(v) else None for v in values]

