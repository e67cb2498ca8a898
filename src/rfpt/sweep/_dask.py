"""Chunks of runs as tasks on a Dask distributed cluster.

Each task is ``rfpt.sweep._runner.run_chunk`` on one packed chunk (plain numpy arrays):
the worker runs the compiled batch engine on it with one numba thread (a worker process per
core).  Results come back as they finish and are stored at once by the caller.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from .. import _validate as check
from ._runner import _one_line, pack_chunk, run_chunk, run_errors
from ._spec import Sweep

SCHEDULER_TIMEOUT_S = 5.0
"""Seconds to reach a ``--scheduler`` before the sweep is refused (nothing written yet)."""


def _unreachable(address: str, reason: str) -> check.ConfigError:
    return check.ConfigError("--scheduler", "the address of a Dask scheduler that answers "
                             f"within {SCHEDULER_TIMEOUT_S:g} s ({reason})", address)


def connect_scheduler(address: Any) -> Any:
    """A ``distributed.Client`` connected to the scheduler at ``address``, or one line naming
    ``--scheduler`` after at most about ``SCHEDULER_TIMEOUT_S`` (a refused or silent
    address, a malformed one)."""
    import socket
    from urllib.parse import urlsplit

    from distributed import Client

    if not isinstance(address, str) or not address:
        raise check.ConfigError("--scheduler", "an address tcp://HOST:PORT", address)
    url = urlsplit(address if "://" in address else f"tcp://{address}")
    try:
        port = url.port
    except ValueError:
        port = None
    if url.scheme in ("tcp", "tls") and url.hostname and port:
        try:  # a plain connection first: a refused port fails at once
            socket.create_connection((url.hostname, port), timeout=SCHEDULER_TIMEOUT_S).close()
        except OSError as exc:
            raise _unreachable(address, exc.strerror or type(exc).__name__) from None
    try:
        return Client(address, timeout=SCHEDULER_TIMEOUT_S)
    except Exception as exc:  # noqa: BLE001 -- distributed raises OSError, ValueError, ...
        text = str(exc).strip().splitlines()
        raise _unreachable(address, text[0] if text else type(exc).__name__) from None


def _task(task, threads: int) -> tuple[int, np.ndarray, dict[int, str]]:
    from .._jit_cache import share_compiles

    share_compiles()  # workers starting cold compile each function once between them
    chunk, metrics = run_chunk(task, threads=threads)
    return chunk, metrics, run_errors(chunk)


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A ``distributed.Client``: to ``scheduler``, or on a loopback ``LocalCluster``.

    ``workers`` starts ``LocalCluster(n_workers=workers, processes=True,
    threads_per_worker=1, host="127.0.0.1")``, closed on exit.
    """
    from distributed import Client, LocalCluster

    if scheduler is not None:
        client = connect_scheduler(scheduler)
        try:
            yield client
        finally:
            client.close()
        return
    check.integer("--workers", workers, ge=1)
    cluster = LocalCluster(n_workers=workers, processes=True, threads_per_worker=1,
                           host="127.0.0.1", dashboard_address=None)
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def on_client(sweep: Sweep, client: Any, threads: int = 1, in_flight: int | None = None):
    """A ``submit`` for ``rfpt.sweep._runner.execute`` that runs chunks on ``client``.

    At most ``in_flight`` chunks (default: twice the workers, plus two) are packed and
    submitted ahead, so memory stays bounded however long the sweep.
    """
    from distributed import as_completed

    def submit(todo: list[int]):
        n_workers = max(len(client.scheduler_info().get("workers", {})), 1)
        ahead = in_flight or 2 * n_workers + 2
        queue = list(todo)
        fp = sweep.fingerprint()[:12]
        futures = as_completed()
        running = 0

        chunk_of: dict[str, int] = {}
        failed: list[tuple[int, None, str]] = []

        def add() -> None:
            c = queue.pop(0)
            try:
                task = pack_chunk(sweep, c)
            except Exception as exc:  # noqa: BLE001 -- recorded, the sweep goes on
                failed.append((c, None, _one_line(exc)))
                return
            key = f"rfpt-chunk-{fp}-{c}"
            chunk_of[key] = c
            futures.add(client.submit(_task, task, threads, key=key, pure=False))

        while queue and running < ahead:
            add()
            running += 1
        for fut in futures:
            try:
                item = fut.result()
            except Exception as exc:  # noqa: BLE001 -- a lost worker: chunk stays pending
                item = (chunk_of.get(fut.key, -1), None, _one_line(exc))
            fut.release()
            yield item
            while failed:
                yield failed.pop()
            if queue:
                add()
        while failed:
            yield failed.pop()
    return submit
