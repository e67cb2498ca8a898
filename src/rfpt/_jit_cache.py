"""Where numba keeps rfpt's compiled code, so that a changed source never runs stale code, and
nobody else can put code there.

numba's on-disk cache checks only the source file of the function it caches, not the files of
the functions it calls: after an edit of a block, a cached simulation loop would still run the
old block.  rfpt therefore keys its cache folder on the content of all its own sources (a hash
of their sizes and modification times, taken once at import), under ``$RFPT_CACHE_DIR`` or
``~/.cache/rfpt``.  A user's own ``NUMBA_CACHE_DIR`` is respected.

The cache holds code that runs: numba's pickled index files (and the compiled code they
point at).  So the folders must be private (``private_folder``): directories, not symbolic
links, owned by the user.  rfpt's own folders (``~/.cache/rfpt``, its ``numba-<key>``
folder) are created with mode 0700 and kept so (a
looser one is tightened, and emptied first if others could write into it).  A folder the user
names (``RFPT_CACHE_DIR``, ``NUMBA_CACHE_DIR``) is never changed: it must be the user's and not
writable by group or others.  Anything else is refused, and compiled code then lives in a
fresh private temporary folder for the process (deleted at exit), never in a shared ``/tmp``
path.

Processes that compile at the same time (rfpt's tuning workers, Dask workers, a test suite's
workers) share the folder, but numba looks into it only before it starts a compile, and it
saves a function's index of signatures without a lock (read, extend, replace: two processes
saving two signatures at once lose one).  ``share_compiles`` makes such processes compile each
function once between them (file locks in the cache folder).
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import os
import shutil
import stat
import sys
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

_CHOSEN: Path | None = None
_SET_BY_RFPT = "RFPT_NUMBA_CACHE_DIR"
"""Where ``configure`` records the ``NUMBA_CACHE_DIR`` it set itself (a child process, which
inherits both, then chooses its own folder as if none were given)."""


def _source_key(root: Path) -> str:
    h = hashlib.sha1()
    for p in sorted(root.rglob("*.py")):
        st = p.stat()
        h.update(f"{p.relative_to(root)}:{st.st_size}:{st.st_mtime_ns}".encode())
    return h.hexdigest()[:16]


def _uid() -> int | None:
    return os.geteuid() if hasattr(os, "geteuid") else None


def private_folder(path: str | os.PathLike[str], *,
                   own: bool = True) -> tuple[Path | None, str]:
    """Make ``path`` a private folder of this user, or refuse it.

    Returns ``(folder, "")`` when ``path`` is (now) a directory owned by the user that no one
    else can write: created with mode 0700 if missing; for rfpt's ``own`` folders the mode is
    made 0700 (the content deleted first when others could write into it); a folder the user
    named (``own=False``) is never changed, and refused when group or others can write it.
    Else ``(None, reason)`` (a symbolic link, not a directory, another user's, writable by
    others, cannot be created).
    """
    p = Path(os.path.abspath(os.fspath(path)))
    uid = _uid()
    try:
        if not os.path.lexists(p):
            p.parent.mkdir(parents=True, exist_ok=True)
            try:
                p.mkdir(mode=0o700)
            except FileExistsError:
                pass
        st = p.lstat()
        if stat.S_ISLNK(st.st_mode):
            return None, "a symbolic link"
        if not stat.S_ISDIR(st.st_mode):
            return None, "not a folder"
        if uid is not None and st.st_uid != uid:
            return None, f"owned by uid {st.st_uid}, not by this user ({uid})"
        if not own:
            if st.st_mode & 0o022:
                return None, f"writable by group or others (mode {stat.S_IMODE(st.st_mode):o})"
            return p, ""
        if st.st_mode & 0o022:  # others could have put files in it: start afresh
            shutil.rmtree(p)
            p.mkdir(mode=0o700)
        os.chmod(p, 0o700)
        st = p.lstat()
        if (uid is not None and st.st_uid != uid) or stat.S_IMODE(st.st_mode) != 0o700:
            return None, "its permissions cannot be made 0700"
    except OSError as exc:
        return None, exc.strerror or type(exc).__name__
    return p, ""


def _temporary() -> Path:
    """A fresh private folder for this process only (mkdtemp: mode 0700), deleted at exit."""
    folder = Path(tempfile.mkdtemp(prefix="rfpt-cache-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return folder


def cache_dir() -> Path:
    """The folder rfpt's compiled code goes to (chosen once per process by
    ``configure``)."""
    global _CHOSEN
    if _CHOSEN is None:
        configure()
    assert _CHOSEN is not None
    return _CHOSEN


def configure() -> None:
    """Point numba's cache at a private folder keyed on rfpt's sources (or the user's
    ``NUMBA_CACHE_DIR``, if private too); warn once on standard error when a folder is
    refused."""
    global _CHOSEN
    numba_dir = os.environ.get("NUMBA_CACHE_DIR")
    if numba_dir and numba_dir == os.environ.get(_SET_BY_RFPT):
        numba_dir = None  # set by rfpt in a parent process, not by the user: choose afresh
    if numba_dir:
        folder, why = private_folder(numba_dir, own=False)
        where = f"NUMBA_CACHE_DIR {numba_dir!r}"
    else:
        given = os.environ.get("RFPT_CACHE_DIR")
        base = Path(given) if given else Path.home() / ".cache" / "rfpt"
        where = f"cache folder {str(base)!r}"
        folder, why = private_folder(base, own=not given)
        if folder is not None:
            folder, why = private_folder(folder / f"numba-{_source_key(Path(__file__).parent)}")
    if folder is None:
        folder = _temporary()
        print(f"rfpt: warning: {where} not used ({why}); compiled code is kept in {folder}, "
              "private to this process", file=sys.stderr)
    _CHOSEN = folder
    if "numba" in sys.modules:
        sys.modules["numba"].config.CACHE_DIR = str(folder)
    elif not (numba_dir and str(folder) == os.path.abspath(numba_dir)):
        # numba reads it when imported (`import rfpt` does not import numba: rfpt._lazy);
        # marked as rfpt's own, unlike a folder the user named
        os.environ["NUMBA_CACHE_DIR"] = os.environ[_SET_BY_RFPT] = str(folder)


_HELD = threading.local()
_SHARING = False
_SHARING_LOCK = threading.Lock()


@contextlib.contextmanager
def _file_lock(folder: Path, key: str) -> Iterator[None]:
    """An exclusive ``flock`` on ``folder``'s lock file for ``key`` (re-entrant per thread)."""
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


def share_compiles() -> None:
    """Compile each of rfpt's disk-cached numba functions once between the processes that
    share this cache folder and compile at the same time (this process's part; idempotent).

    A compile of an rfpt function for a signature not yet compiled in this process takes a
    file lock named after the function and the signature (folder ``compile-locks`` of the
    cache folder); a process that finds it held waits, then loads what the other saved
    (numba's own compile looks into the disk cache first).  numba's save of a function's
    index is serialized by a second lock.  The locks are taken while holding numba's
    (re-entrant, per-process) compiler lock, and callers lock before callees, so they form no
    cycle.  What is compiled, and how, does not change.  POSIX only (``fcntl``; elsewhere
    nothing changes)."""
    global _SHARING
    with _SHARING_LOCK:  # Dask runs tasks on threads: patch once
        if _SHARING:
            return
        try:
            import fcntl  # noqa: F401 -- POSIX only
        except ImportError:
            return
        _install_locks()
        _SHARING = True


def _install_locks() -> None:
    """``share_compiles``' patches of numba's ``Dispatcher.compile`` and index save."""
    from numba.core import caching, sigutils
    from numba.core.compiler_lock import global_compiler_lock
    from numba.core.dispatcher import Dispatcher

    folder = cache_dir() / "compile-locks"
    folder.mkdir(mode=0o700, exist_ok=True)
    compile_ = Dispatcher.compile
    save_ = caching.IndexDataCacheFile.save

    def compile(self, sig):  # type: ignore[no-untyped-def]  # numba's own signature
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

    def save(self, key, data):  # type: ignore[no-untyped-def]
        with _file_lock(folder, f"index {self._index_path}"):
            return save_(self, key, data)

    Dispatcher.compile = compile
    caching.IndexDataCacheFile.save = save
