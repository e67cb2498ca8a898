"""Where commands write: one output folder, replaced as a whole when the command completes.

Every command that writes files (``rfpt run``, ``reproduce``, ``tune``, ``compare``,
``calibrate``, ``faults``, ``analyze``, ``export``, ``pil``/``hil``) writes them through
``output_folder``:

1. ``--out`` is checked before anything is created (``check_out``): it must be a folder
   path in a folder the user can write, and, if it exists, empty or an earlier rfpt result
   (it holds the marker file ``MARKER``), because its content is replaced;
2. the command writes into a fresh temporary folder beside ``--out`` (same parent, a hidden
   name ``.NAME.rfpt-PID-XXXX``);
3. only when the command completes, that folder takes the place of ``--out`` in one atomic
   step (``renameat2(RENAME_EXCHANGE)`` on Linux; two renames elsewhere) and the earlier
   result is deleted.

So a command that fails (bad input found late, an exception, Ctrl-C) leaves an earlier result
in ``--out`` byte for byte as it was, and a SIGKILL at any instant leaves either the earlier
result or the complete new one, never a truncated or mixed folder; a killed command's
temporary folder is removed by the next command writing to the same ``--out``.

Inside the folder, and for files written elsewhere (a sweep's incremental store), each file is
written atomically: into a temporary file in the same folder, flushed to disk, then renamed
over its name (``atomic_path`` and the writers built on it).  A file name that comes from
input (a scenario's ``name``) goes through ``inside``, which refuses anything but a plain
file name.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import math
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ._validate import ConfigError, file_stem

__all__ = ["MARKER", "OutputError", "atomic_path", "check_out", "inside", "json_safe",
           "output_folder", "save_figure", "write_bytes", "write_json", "write_text", "write_toml"]

MARKER = ".rfpt-output"
"""The file that marks a folder as an rfpt result (written last, with the command's name)."""


class OutputError(ConfigError):
    """An output folder or file rfpt cannot use: one line naming the option (``--out``), what
    it must be, the value and why."""

    def __init__(self, path: str, requirement: str, value: Any, reason: str = "") -> None:
        super().__init__(path, requirement, value)
        if reason:
            self.args = (f"{self.args[0]} ({reason})",)


def inside(folder: str | os.PathLike[str], name: str, field: str = "name") -> Path:
    """``folder / name`` for a file ``name`` made from input (a scenario's ``name``), which
    must be a plain file name (``rfpt._validate.file_stem``: no folder part, not ``..``, not
    absolute), so that the file stays inside ``folder``."""
    return Path(folder) / file_stem(field, name)


# --- the output folder ------------------------------------------------------------------------
def _absolute(out: str | os.PathLike[str]) -> Path:
    return Path(os.path.abspath(os.path.expanduser(os.fspath(out))))


def check_out(out: str | os.PathLike[str], option: str = "--out", *,
              replace: bool = True) -> Path:
    """Check ``out`` before anything is created: a folder path (not a file), in a folder the
    user can write, and (with ``replace``) if it exists empty or an earlier rfpt result
    (``MARKER``), since ``output_folder`` replaces its content; ``replace=False`` for
    a folder that is added to in place (a sweep's store).  Returns its absolute path
    (symbolic links resolved: the folder they point to is the one replaced).

    Raises
    ------
    OutputError
        One line naming ``option``, the value and the reason.
    """
    if not isinstance(out, str | os.PathLike) or not os.fspath(out):
        raise OutputError(option, "a folder path", out)
    given = os.fspath(out)
    path = _absolute(out)
    if path.is_symlink():
        path = path.resolve()
    if path == Path(path.anchor):
        raise OutputError(option, "a folder below the root", given)
    if replace:
        with contextlib.suppress(OSError):
            cwd = Path.cwd().resolve()
            if path == cwd or path in cwd.parents:  # it is replaced: not where you stand
                raise OutputError(option, "a folder that does not hold the current folder",
                                  given)
    if path.exists() and not path.is_dir():
        raise OutputError(option, "a folder", given, "an existing file")
    if path.is_dir() and replace:
        try:
            entries = sorted(os.listdir(path))
        except OSError as exc:
            raise OutputError(option, "a folder rfpt can read", given, exc.strerror) from None
        if entries and MARKER not in entries:
            raise OutputError(option, "a new folder, an empty one or an earlier rfpt result "
                              "(its content is replaced)", given,
                              f"it holds {entries[0]!r}, which rfpt did not write")
    ancestor = path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(option, "a folder path", given, f"{str(ancestor)!r} is a file")
    if path.is_dir() and not replace:
        ancestor = path
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputError(option, "in a folder you can write" + (
            " (the result is assembled beside it)" if replace else ""), given,
            f"{str(ancestor)!r} is not writable")
    return path


def _umask() -> int:
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    return 0o022


def _tmp_prefix(final: Path) -> str:
    return f".{final.name[:100]}.rfpt-{os.getpid()}-"


_TMP = re.compile(r"\.(?P<name>.+)\.rfpt-(?P<pid>\d+)-[^/]*")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_stale(final: Path) -> None:
    """Remove the temporary folders beside ``final`` that killed commands left behind."""
    try:
        names = os.listdir(final.parent)
    except OSError:
        return
    uid = os.geteuid() if hasattr(os, "geteuid") else None
    for name in names:
        m = _TMP.fullmatch(name)
        if m is None or m["name"] != final.name[:100] or _alive(int(m["pid"])):
            continue
        p = final.parent / name
        try:
            st = p.lstat()
        except OSError:
            continue
        if stat.S_ISDIR(st.st_mode) and (uid is None or st.st_uid == uid):
            shutil.rmtree(p, ignore_errors=True)


def _exchange(a: Path, b: Path) -> bool:
    """Swap two folders in one step (Linux ``renameat2(RENAME_EXCHANGE)``); ``False`` when
    the system cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_uint]
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _fsync_tree(folder: Path) -> None:
    """Flush every file and folder below ``folder`` to disk (also those a command wrote
    without ``atomic_path``: compiler outputs, an FMU), before it is swapped in."""
    for root, _dirs, files in os.walk(folder):
        for name in files:
            p = os.path.join(root, name)
            if not os.path.islink(p):
                with contextlib.suppress(OSError), open(p, "rb") as f:
                    os.fsync(f.fileno())
        _fsync_dir(Path(root))


def _commit(tmp: Path, final: Path, option: str) -> None:
    """Put the finished folder ``tmp`` in the place of ``final`` (an earlier result is
    replaced in one step and then deleted)."""
    if not os.path.lexists(final):
        try:
            os.rename(tmp, final)
            _fsync_dir(final.parent)
            return
        except OSError as exc:  # created meanwhile (another command): replace it as below
            if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                raise
    check_out(final, option)  # still empty or an rfpt result
    if _exchange(tmp, final):  # tmp now holds the earlier result
        _fsync_dir(final.parent)
        shutil.rmtree(tmp, ignore_errors=True)
        return
    old = tmp.with_name(tmp.name + "-old")  # no atomic swap here: two renames
    os.rename(final, old)
    os.rename(tmp, final)
    _fsync_dir(final.parent)
    shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def output_folder(out: str | os.PathLike[str], *, option: str = "--out",
                  command: str = "") -> Iterator[Path]:
    """The folder a command writes its result into, in the place of ``out`` on success.

    Yields a fresh temporary folder beside ``out``; when the ``with`` block completes, it
    replaces ``out`` (created if missing) in one step, with a ``MARKER`` file naming
    ``command``.  When the block raises, the temporary folder is deleted and ``out`` stays as
    it was.  ``out`` is checked first (``check_out``).

    Raises
    ------
    OutputError
        ``out`` cannot hold a result (one line naming ``option``).
    """
    given = os.fspath(out)
    final = check_out(out, option)
    try:
        final.parent.mkdir(parents=True, exist_ok=True)
        _remove_stale(final)
        tmp = Path(tempfile.mkdtemp(prefix=_tmp_prefix(final), dir=final.parent))
        os.chmod(tmp, 0o777 & ~_umask())
    except OSError as exc:
        raise OutputError(option, "a folder rfpt can create", given,
                          exc.strerror or type(exc).__name__) from None
    try:
        yield tmp
        write_text(tmp / MARKER, f"{command or 'rfpt'}\n")
        _fsync_tree(tmp)
        try:
            _commit(tmp, final, option)
        except OSError as exc:
            raise OutputError(option, "a folder rfpt can replace", given,
                              exc.strerror or type(exc).__name__) from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def state_folder(out: str | os.PathLike[str], *, option: str = "--out",
                 command: str = "") -> Path:
    """Create ``out`` for a command that keeps state there which other processes use in
    place (``rfpt tune``'s study database: a folder that must never move), marked as rfpt's
    (``MARKER``); its result goes into a subfolder through ``output_folder``.
    ``out`` is checked first (``check_out``)."""
    given = os.fspath(out)
    final = check_out(out, option)
    try:
        final.mkdir(parents=True, exist_ok=True)
        if not (final / MARKER).exists():
            write_text(final / MARKER, f"{command or 'rfpt'}\n")
    except OSError as exc:
        raise OutputError(option, "a folder rfpt can create", given,
                          exc.strerror or type(exc).__name__) from None
    return final


# --- atomic files -----------------------------------------------------------------------------
@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path in the folder of ``path`` (same suffix) to write to; when the block
    completes the file is flushed to disk and renamed over ``path``, when it raises it is
    deleted (``path`` untouched)."""
    path = Path(path)
    fd, name = tempfile.mkstemp(prefix=f".{path.stem[:80]}.", suffix=f".tmp{path.suffix}",
                                dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    return write_bytes(path, text.encode("utf-8"))


def json_safe(x: Any) -> Any:
    """``x`` (dicts, lists, tuples, numpy arrays and scalars of numbers and strings) as plain
    JSON values: keys as strings, arrays as lists, every non-finite float as ``None`` (JSON
    has no NaN or infinity)."""
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_safe(v) for v in x]
    if callable(getattr(x, "tolist", None)):  # a numpy array or scalar (numpy not imported)
        return json_safe(x.tolist())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def write_json(path: str | os.PathLike[str], obj: Any, **kwargs: Any) -> Path:
    """Write ``json.dumps(obj, **kwargs)`` to ``path`` atomically."""
    return write_text(path, json.dumps(obj, **kwargs))


def write_toml(path: str | os.PathLike[str], doc: Any) -> Path:
    """Write the TOML document ``doc`` (a dict, through ``tomli_w``) to ``path`` atomically."""
    import tomli_w

    return write_text(path, tomli_w.dumps(doc))


PNG_COMPRESS_LEVEL = 3
"""zlib level of the PNG files ``save_figure`` writes (Pillow's default is 6): the same pixels,
files about 7 % larger, written in half the time (0.05 s instead of 0.11 s for ``rfpt run``'s
figure; docs/benchmarks.md, "Warm rfpt run")."""


def save_figure(fig: Any, path: str | os.PathLike[str], **kwargs: Any) -> Path:
    """``fig.savefig`` to ``path`` atomically (the format from the suffix; a PNG at
    ``PNG_COMPRESS_LEVEL`` unless ``pil_kwargs`` say otherwise)."""
    path = Path(path)
    kwargs.setdefault("format", path.suffix.lstrip(".") or "png")
    if kwargs["format"] == "png":
        kwargs.setdefault("pil_kwargs", {"compress_level": PNG_COMPRESS_LEVEL})
    with atomic_path(path) as tmp:
        fig.savefig(tmp, **kwargs)
    return path
