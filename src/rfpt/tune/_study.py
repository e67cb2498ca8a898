"""The optuna side of ``rfpt tune``: storage, sampler, trials, parallel workers.

A study lives in an optuna storage (for ``rfpt tune`` a SQLite database): opening it again with
the same study name resumes it, the trials already there are kept and never recomputed, and
several processes can add trials to it at once (SQLite's locking, a 60 s busy timeout).

Sampler seeds: every process that adds trials to a study (an invocation, each of its
``--workers``) claims the next *stream index* ``k`` of the study (0, 1, 2, ... kept in the study,
claimed under the study's lock) and seeds its sampler with ``SeedSequence([seed, k])``
(``stream_seed``).  So the same command on the same database state proposes the same
parameters (with ``workers = 1`` a run is reproducible trial for trial), a resumed study does
not repeat the random start-up points of an earlier invocation, and two processes started
together with the same ``--seed`` draw different parameters.  With ``workers > 1`` every trial
is still a deterministic function of its parameters, but which parameters are proposed depends
on the order in which the workers finish trials (timing): the set of trials is not
reproducible, each trial's result is.

Processes and crashes: a study database on a local file is created and opened under a lock
file beside it (``study.db.lock``), so that two processes starting together on a fresh database
both succeed and the start point is enqueued once; worker processes end with the process that
started them (Linux ``PR_SET_PDEATHSIG``, and a thread watching the parent's id); each trial
records the process that runs it, and a trial left ``RUNNING`` by a process of this machine that
no longer exists (killed) is marked ``FAIL`` when the study is opened again.  Only finished
trials count (``n_trials``).
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from .. import _progress, _validate

SAMPLERS = ("tpe", "nsga2")
OWNER_ATTR = "rfpt_process"
"""Trial user attribute naming the process that runs the trial (``host:pid:start``)."""
STREAMS_ATTR = "rfpt_streams"
"""Study user attribute: how many sampler seed streams have been claimed."""


def _quiet_optuna() -> Any:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna


def sqlite_file(url: str | None) -> Path | None:
    """The database file of a ``sqlite:///...`` URL (``None`` for another storage or an
    in-memory database)."""
    if not isinstance(url, str) or not url.startswith("sqlite"):
        return None
    from sqlalchemy.engine import make_url

    try:
        db = make_url(url).database
    except Exception:  # noqa: BLE001 - open_storage reports a bad URL
        return None
    if not db or db == ":memory:" or db.startswith("file:"):
        return None
    return Path(db).resolve()


@contextlib.contextmanager
def storage_lock(url: str | None) -> Iterator[None]:
    """Hold the lock file beside a SQLite study database (``<db>.lock``, ``fcntl.flock``)
    while the storage is created, the study opened and the start point enqueued, so that
    processes starting together do not race; nothing for other storages."""
    db = sqlite_file(url)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: the retries of open_storage only
        fcntl = None
    if db is None or fcntl is None or not db.parent.is_dir():
        yield
        return
    with open(f"{db}.lock", "a+b") as f:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


_RACES = ("UNIQUE constraint failed", "already exists", "database is locked")
ORPHAN_AGE_S = 60.0
"""A ``RUNNING`` trial without ``OWNER_ATTR`` this old is failed too: its process ended
before it could record itself (or it is not an rfpt trial)."""
_OWNED: type | None = None


def _owned_storage_class() -> type:
    """optuna's ``RDBStorage`` whose new trials carry ``OWNER_ATTR`` from the start (one
    transaction), so that a process killed at any instant leaves no trial without its owner;
    the enqueued start point gets it right after it is taken (``run_trials``)."""
    global _OWNED
    if _OWNED is None:
        import datetime

        import optuna
        from optuna.trial import FrozenTrial, TrialState

        class OwnedRDBStorage(optuna.storages.RDBStorage):
            def _create_new_trial(self, study_id: int,
                                  template_trial: FrozenTrial | None = None) -> FrozenTrial:
                if template_trial is None:
                    template_trial = FrozenTrial(
                        number=-1, state=TrialState.RUNNING, value=None, values=None,
                        datetime_start=datetime.datetime.now(), datetime_complete=None,
                        params={}, distributions={},
                        user_attrs={OWNER_ATTR: process_identity()}, system_attrs={},
                        intermediate_values={}, trial_id=-1)
                return super()._create_new_trial(study_id, template_trial)

        _OWNED = OwnedRDBStorage
    return _OWNED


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
    for attempt in range(8):
        try:
            return _owned_storage_class()(url, engine_kwargs=kwargs)
        except Exception as exc:  # noqa: BLE001 - sqlalchemy/optuna raise many kinds
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else \
                type(exc).__name__
            if attempt < 7 and any(r in reason for r in _RACES):
                time.sleep(0.05 * 2 ** attempt)  # another process is creating the tables
                continue
            raise ValueError(f"--storage: cannot open {url!r}: {reason}") from None
    raise AssertionError("unreachable")  # pragma: no cover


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
    """Finished trials in the study (complete, pruned or failed; not those running or
    waiting)."""
    return sum(1 for t in study.get_trials(deepcopy=False) if t.state.is_finished())


def _proc_stat(pid: int) -> list[str]:
    """The fields after the command name of ``/proc/PID/stat`` (Linux; ``[]`` elsewhere)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as f:
            return f.read().rpartition(")")[2].split()
    except OSError:
        return []


def _start_ticks(pid: int) -> str:
    """When process ``pid`` started (clock ticks since boot, Linux; ``""`` elsewhere): tells
    a process from a later one that reuses its id."""
    fields = _proc_stat(pid)
    return fields[19] if len(fields) > 19 else ""


def process_identity(pid: int | None = None) -> str:
    """``host:pid:start`` of this process (or of ``pid``)."""
    pid = os.getpid() if pid is None else pid
    return f"{socket.gethostname()}:{pid}:{_start_ticks(pid)}"


def _process_gone(identity: str) -> bool:
    """Whether the process ``identity`` (``process_identity``) of this machine has
    ended; ``False`` when it is another machine's or cannot be told."""
    parts = identity.rsplit(":", 2)
    if len(parts) != 3 or parts[0] != socket.gethostname() or not parts[1].isdigit():
        return False
    pid, start = int(parts[1]), parts[2]
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        pass
    fields = _proc_stat(pid)
    if fields and fields[0] in ("Z", "X"):  # ended, not yet reaped (a zombie)
        return True
    return bool(start) and _start_ticks(pid) not in ("", start)


def fail_dead_trials(study: Any) -> int:
    """Mark ``FAIL`` every ``RUNNING`` trial whose process (``OWNER_ATTR``) has ended on
    this machine (a killed ``rfpt tune`` or worker), and those without an owner older than
    ``ORPHAN_AGE_S``; returns how many."""
    import datetime

    from optuna.trial import TrialState

    n = 0
    now = datetime.datetime.now()
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        owner = t.user_attrs.get(OWNER_ATTR)
        orphan = owner is None and t.datetime_start is not None and \
            (now - t.datetime_start).total_seconds() > ORPHAN_AGE_S
        if orphan or (isinstance(owner, str) and _process_gone(owner)):
            with contextlib.suppress(Exception):  # finished meanwhile: leave it
                study._storage.set_trial_user_attr(t._trial_id, "failed_because",
                                                   "its process ended while it ran")
                study._storage.set_trial_state_values(t._trial_id, TrialState.FAIL)
                n += 1
    return n


def claim_streams(study: Any, n: int) -> int:
    """Claim ``n`` sampler seed streams of the study (call under ``storage_lock``);
    returns the first index."""
    first = int(study.user_attrs.get(STREAMS_ATTR, 0))
    study.set_user_attr(STREAMS_ATTR, first + n)
    return first


def stream_seed(seed: int, stream: int) -> int:
    """The sampler seed of stream ``stream`` of ``--seed`` (``SeedSequence([seed, stream])``)."""
    import numpy as np

    return int(np.random.SeedSequence([seed, stream]).generate_state(1)[0])


def die_with_parent(parent: int) -> None:
    """Make this (worker) process end when its parent ``parent`` ends: Linux
    ``prctl(PR_SET_PDEATHSIG, SIGKILL)``, and a daemon thread that exits when the parent's id
    changes (any system)."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent:  # the parent ended before the line above
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(0.25)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="rfpt-parent-watch", daemon=True).start()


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
        identity = process_identity()

        def owned(trial: Any) -> Any:  # which process runs the trial (fail_dead_trials)
            if trial.user_attrs.get(OWNER_ATTR) != identity:  # an enqueued one taken
                trial.set_user_attr(OWNER_ATTR, identity)
            return objective(trial)

        study.optimize(owned, n_trials=n_trials, callbacks=[tick], catch=())
        if on_done is not None:
            while bar.n < total and _others_running():
                time.sleep(0.5)
                bar.update(max(0, on_done() - bar.n))


_WORKERS: list[multiprocessing.process.BaseProcess] = []


def _others_running() -> bool:
    return any(p.is_alive() for p in _WORKERS)


def start_workers(target: Callable[..., None], args_list: Sequence[tuple]) -> None:
    """Start one spawned process per argument tuple (joined by ``join_workers``);
    ``target`` gets this process's id as its first argument (for ``die_with_parent``)."""
    ctx = multiprocessing.get_context("spawn")
    for args in args_list:
        p = ctx.Process(target=target, args=(os.getpid(), *args), daemon=True)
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
    """Minimize ``cost(params)`` over ``space`` (``ParamRange`` s) with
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
