"""Writing a command's results under ``--out`` only (``rfpt replay``, ``rfpt identify``): the
shared ``rfpt._output`` helper, so these commands give the guarantee of every other one (a
fresh folder beside ``--out``, swapped in as a whole when the command completes; a failure or
a kill leaves an earlier result as it was; docs/scenarios.md, *Where results go*)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .. import _output


def check_out(out: str | Path) -> Path:
    """``--out`` checked before anything is created (``rfpt._output.check_out``: a folder
    path in a writable folder; new, empty or an earlier rfpt result)."""
    return _output.check_out(out)


@contextmanager
def staged(out: str | Path, command: str = "") -> Iterator[Path]:
    """The folder to write into; it replaces ``out`` as a whole when the block ends without
    an error, else it is removed and ``out`` stays as it was (``rfpt._output.output_folder``)."""
    with _output.output_folder(out, command=command) as folder:
        yield folder
