"""Progress bars with an ETA for the long commands (reproduce, compare, faults, sweep, tune).

One helper for every command: ``progress`` (a context manager giving a bar with
``update(n)``), ``track`` (an iterator wrapper) and ``start_bar`` (a bar to close by
hand).  A bar is drawn with tqdm on standard
error only when standard error is a terminal and the command was not asked to be quiet
(``--quiet``, which ``rfpt.cli.main`` passes on through ``set_quiet``); otherwise the
helpers do nothing and print nothing, so pipes, logs and CI output stay clean.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import IO, Any, TypeVar

T = TypeVar("T")

_QUIET = False


def set_quiet(quiet: bool) -> None:
    """Default of the ``quiet`` argument of ``progress`` and ``track`` (the CLI sets
    it from ``--quiet`` at every invocation)."""
    global _QUIET
    _QUIET = bool(quiet)


def is_quiet() -> bool:
    """The current default set by ``set_quiet``."""
    return _QUIET


def enabled(quiet: bool | None = None, file: IO[str] | None = None) -> bool:
    """Whether a bar is drawn: not quiet, and ``file`` (default standard error) a terminal."""
    if _QUIET if quiet is None else quiet:
        return False
    stream = sys.stderr if file is None else file
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # closed or not a real stream
        return False


class _NoBar:
    """What ``progress`` gives when no bar is drawn: the same methods, doing nothing."""

    def __init__(self, initial: float = 0) -> None:
        self.n = initial

    def update(self, n: float = 1) -> None:
        self.n += n

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        pass

    def set_description_str(self, desc: str = "", refresh: bool = True) -> None:
        pass

    def refresh(self) -> None:
        pass

    def close(self) -> None:
        pass


def start_bar(total: float | None, desc: str = "", *, quiet: bool | None = None,
              unit: str = "it", file: IO[str] | None = None, initial: float = 0) -> Any:
    """A bar as ``progress`` yields it, for loops that cannot sit in a ``with`` block:
    call ``update(n)`` as work finishes and ``close()`` at the end."""
    if not enabled(quiet, file):
        return _NoBar(initial)
    from tqdm import tqdm

    stream = sys.stderr if file is None else file
    try:  # a terminal that reports no size (a fresh pseudo-terminal): 80 x 24
        size = os.get_terminal_size(stream.fileno())
        sized = size.columns > 0 and size.lines > 0
    except (AttributeError, OSError, ValueError):
        sized = False
    return tqdm(total=total, desc=desc, unit=unit, file=stream, dynamic_ncols=sized,
                ncols=None if sized else 80, nrows=None if sized else 24, leave=True,
                mininterval=0.2, initial=initial)


@contextmanager
def progress(total: float | None, desc: str = "", *, quiet: bool | None = None,
             unit: str = "it", file: IO[str] | None = None,
             initial: float = 0) -> Iterator[Any]:
    """A progress bar with an ETA for ``total`` units of work.

    Parameters
    ----------
    total : float or None
        Units of work expected (``None``: unknown, no ETA).
    desc : str
        Label in front of the bar.
    quiet : bool, optional
        No bar when true (default: the setting of ``set_quiet``).
    unit : str
        Name of one unit (``"run"``, ``"trial"``).
    file : text stream, optional
        Where to draw (default standard error); no bar unless it is a terminal.
    initial : float
        Units already done (a resumed job: the rate and ETA count only the new ones).

    Yields
    ------
    bar
        A ``tqdm`` bar, or an object with the same ``update``/``set_postfix_str`` methods that
        draws nothing.
    """
    bar = start_bar(total, desc, quiet=quiet, unit=unit, file=file, initial=initial)
    try:
        yield bar
    finally:
        bar.close()


def track(iterable: Iterable[T], desc: str = "", *, total: float | None = None,
          quiet: bool | None = None, unit: str = "it",
          file: IO[str] | None = None) -> Iterator[T]:
    """Iterate ``iterable`` with a progress bar (see ``progress``)."""
    if total is None:
        try:
            total = len(iterable)  # type: ignore[arg-type]
        except TypeError:
            total = None
    with progress(total, desc, quiet=quiet, unit=unit, file=file) as bar:
        for item in iterable:
            yield item
            bar.update(1)
