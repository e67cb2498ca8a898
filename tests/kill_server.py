"""A warm process that forks ``rfpt`` commands and SIGKILLs them at given instants.

Used by tests/test_output.py: started once (``python tests/kill_server.py``), it imports rfpt
and serves requests, one JSON object per line on standard input:

``{"warm": [...]}``: run ``rfpt.cli.main(argv)`` in this process (its output to /dev/null), so
that the compiled code it calls is loaded here and inherited by every child; answers
``{"rc": int, "seconds": float}``;

``{"batch": [{"argv": [...], "kill_after": S}, ...]}``: fork one child per entry at once, run
``rfpt.cli.main(argv)`` in each (output to /dev/null), SIGKILL each ``S`` seconds after the
fork unless it has ended (``S`` null: wait for the end); answers a list of ``{"killed": bool,
"rc": int | null, "seconds": float}``.

Forking a warm process (the numba code loaded, the modules imported) makes each killed run
cost only its own time; the kills are real SIGKILLs of real processes running the commands.
The threading layer is numba's ``workqueue`` (safe to fork).
"""

from __future__ import annotations

import gc
import json
import os
import signal
import sys
import time


def _child(argv: list[str]) -> None:
    gc.disable()  # a short run: no collections touching (and copying) the parent's pages
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    try:
        from rfpt.cli import main

        rc = main(argv)
    except BaseException:  # noqa: BLE001 - the exit code tells
        rc = 99
    os._exit(int(rc or 0))


def run_batch(batch: list[dict]) -> list[dict]:
    gc.collect()
    gc.freeze()  # the warm heap stays shared with the children (copy-on-write)
    t0 = time.perf_counter()
    pids = []
    for req in batch:
        pid = os.fork()
        if pid == 0:
            _child(req["argv"])
        pids.append(pid)
    results: list[dict | None] = [None] * len(batch)
    while any(r is None for r in results):
        now = time.perf_counter() - t0
        for i, (pid, req) in enumerate(zip(pids, batch, strict=True)):
            if results[i] is not None:
                continue
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                results[i] = {"killed": False, "rc": os.waitstatus_to_exitcode(status),
                              "seconds": now}
            elif req.get("kill_after") is not None and now >= req["kill_after"]:
                os.kill(pid, signal.SIGKILL)
                _, status = os.waitpid(pid, 0)
                killed = os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL
                results[i] = {"killed": killed,
                              "rc": None if killed else os.waitstatus_to_exitcode(status),
                              "seconds": now}
        time.sleep(0.002)
    return results


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import rfpt.cli  # noqa: F401 - imported once, inherited by every child
    import rfpt.experiments  # noqa: F401
    import rfpt.tune  # noqa: F401

    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        req = json.loads(line)
        if "warm" in req:
            t0 = time.perf_counter()
            out = os.dup(1), os.dup(2)
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.dup2(devnull, 2)
            try:
                rc = rfpt.cli.main(req["warm"])
            finally:
                sys.stdout.flush()
                os.dup2(out[0], 1)
                os.dup2(out[1], 2)
            print(json.dumps({"rc": rc, "seconds": time.perf_counter() - t0}), flush=True)
            continue
        print(json.dumps(run_batch(req["batch"])), flush=True)


if __name__ == "__main__":
    main()
