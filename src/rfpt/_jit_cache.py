"""Where numba keeps rfpt's compiled code, so that a changed source never runs stale code.

numba's on-disk cache checks only the source file of the function it caches, not the files of
the functions it calls: after an edit of a block, a cached simulation loop would still run the
old block.  rfpt therefore keys its cache folder on the content of all its own sources (a hash
of their sizes and modification times, taken once at import), under
``$RFPT_CACHE_DIR`` or ``~/.cache/rfpt``.  A user's own ``NUMBA_CACHE_DIR`` is respected.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def _source_key(root: Path) -> str:
    h = hashlib.sha1()
    for p in sorted(root.rglob("*.py")):
        st = p.stat()
        h.update(f"{p.relative_to(root)}:{st.st_size}:{st.st_mtime_ns}".encode())
    return h.hexdigest()[:16]


def configure() -> None:
    """Point numba's cache at a folder keyed on rfpt's sources (unless the user chose one)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    import numba

    base = Path(os.environ.get("RFPT_CACHE_DIR", Path.home() / ".cache" / "rfpt"))
    folder = base / f"numba-{_source_key(Path(__file__).parent)}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return  # read-only home: numba falls back to its default locations
    numba.config.CACHE_DIR = str(folder)
