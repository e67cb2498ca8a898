"""Writing a command's results under ``--out`` only, atomically: every file is made in a
private folder inside ``--out`` and moved into place (``os.replace``) once all of them exist;
a failure before that leaves ``--out`` as it was."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ._log import LogError


def check_out(out: str | Path) -> Path:
    """``--out`` must be a folder or not exist yet (one-line error otherwise)."""
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise LogError(f"--out: must be a folder, got the file {str(out)!r}")
    return p


@contextmanager
def staged(out: str | Path) -> Iterator[Path]:
    """A temporary folder inside ``out`` to write into; its files replace those of ``out``
    when the block ends without an error, else it is removed."""
    out = check_out(out)
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".rfpt-partial-", dir=out))
    except OSError as exc:
        raise LogError(f"--out: cannot write to {str(out)!r} ({exc.strerror})") from None
    ok = False
    try:
        yield tmp
        for p in sorted(tmp.iterdir()):
            os.replace(p, out / p.name)
        ok = True
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        if not ok and created:
            shutil.rmtree(out, ignore_errors=True)
