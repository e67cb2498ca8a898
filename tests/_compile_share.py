"""pytest-xdist workers compile each of rfpt's numba functions once between them.

The workers of one run share numba's disk cache (one folder, keyed on rfpt's sources), but
numba looks into it only before it starts compiling: two workers that need the same loop at
the same time both compile it (the closed loop's ``_cycles`` is minutes of CPU cold), and
both then write the same cache files.  Two workers saving *different* signatures of one
function can also lose an index entry (numba's index is read, extended and replaced without
a lock), which costs a third compile later.

Installed in each xdist worker by tests/conftest.py: a compile of an rfpt function that has
a disk cache takes a file lock named after the function and its signature, under the cache
folder; a worker that finds the lock held waits, then loads what the other worker saved
(numba's own ``compile`` looks into the cache first).  Saves of one function's index are
serialized by a second lock.  Locks are taken only while holding numba's (re-entrant,
per-process) compiler lock, and callers lock before callees, so the locks form no cycle.
Nothing about what is compiled or how changes: the same code is compiled, once.
"""

from __future__ import annotations

import contextlib
import hashlib
import threading
from collections.abc import Iterator
from pathlib import Path

_HELD = threading.local()


@contextlib.contextmanager
def _file_lock(folder: Path, key: str) -> Iterator[None]:
    held = getattr(_HELD, "keys", None)
    if held is None:
        held = _HELD.keys = set()
    if key in held:  # re-entered in this thread: a second flock would wait for itself
        yield
        return
    import fcntl

    path = folder / (hashlib.sha1(key.encode()).hexdigest()[:24] + ".lock")
    with open(path, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        held.add(key)
        try:
            yield
        finally:
            held.discard(key)
            fcntl.flock(f, fcntl.LOCK_UN)


def install() -> None:
    """Patch numba's ``Dispatcher.compile`` and index save (this process only; nothing where
    there is no ``fcntl``, Windows: the workers then compile as before)."""
    try:
        import fcntl  # noqa: F401 -- POSIX only
    except ImportError:
        return
    from rfpt._jit_cache import cache_dir  # first: rfpt points numba at its folder (env)

    folder = cache_dir() / "xdist-compile-locks"
    from numba.core import caching, sigutils
    from numba.core.compiler_lock import global_compiler_lock
    from numba.core.dispatcher import Dispatcher

    folder.mkdir(mode=0o700, exist_ok=True)
    compile_ = Dispatcher.compile
    save_ = caching.IndexDataCacheFile.save

    def compile(self, sig):  # numba's own signature
        py = self.py_func
        if (not (getattr(py, "__module__", None) or "").startswith("rfpt")
                or isinstance(self._cache, caching.NullCache)):
            return compile_(self, sig)
        args, _ = sigutils.normalize_signature(sig)
        if tuple(args) in self.overloads:
            return compile_(self, sig)
        with global_compiler_lock, _file_lock(
                folder, f"compile {py.__module__}.{py.__qualname__} {args}"):
            return compile_(self, sig)

    def save(self, key, data):
        with _file_lock(folder, f"index {self._index_path}"):
            return save_(self, key, data)

    Dispatcher.compile = compile
    caching.IndexDataCacheFile.save = save
