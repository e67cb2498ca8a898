"""What the sub-commands of the ``rfpt`` command line share: each package's ``_cli`` registers
its commands through ``add_command`` (``rfpt.cli`` gathers the packages), and a command that
completes ends with ``finished``.

* A sub-command is made from its handler, ``handler(args) -> exit code``: its description is
  the handler's docstring (one text for the reader of the code and of ``--help``), the usual
  arguments (the scenario, ``--out``, ``--threads``) come with the same words everywhere.
* A completed command prints one line, what it found and what it wrote
  (``"NAME: facts; wrote PATHS"``), and exits with ``EXIT_OK``; bad input is a ``ValueError``
  that ``rfpt.cli.main`` turns into one line and ``EXIT_BAD_INPUT``.

Only ``argparse`` and ``inspect`` here: building the command line imports nothing heavy
(tests/test_cli_speed.py).
"""

from __future__ import annotations

import argparse
import inspect
from collections.abc import Callable

__all__ = ["EXIT_BAD_INPUT", "EXIT_OK", "OUT_HELP", "SCENARIO_HELP", "add_command", "finished"]

EXIT_OK = 0
"""Exit code of a command that completed."""
EXIT_BAD_INPUT = 2
"""Exit code of a command refused for its input (one line on standard error)."""

SCENARIO_HELP = "scenario TOML file or the name of a shipped scenario"
"""Help of the positional scenario argument."""
OUT_HELP = "output folder"
"""Help of ``--out`` (every command that writes, writes only there: ``rfpt._output``)."""
THREADS_HELP = "numba threads"
"""Help of ``--threads``."""


def add_command(sub: argparse._SubParsersAction, name: str,
                handler: Callable[[argparse.Namespace], int], help: str, *,
                scenario: bool | str = False, out: bool | str = False,
                threads: bool = False) -> argparse.ArgumentParser:
    """Add the sub-command ``name`` that ``handler`` runs.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        Where to add it (``add_subparsers()`` of ``rfpt`` or of a command).
    name, help : str
        The command's name and its line in the list of commands.
    handler : callable
        ``handler(args) -> exit code``; its docstring is the command's description.
    scenario : bool or str
        Add the positional ``scenario`` argument (``True``: ``SCENARIO_HELP``; a string: its
        help).
    out : bool or str
        Add the required ``--out`` folder (``True``: ``OUT_HELP``; a string: its help).
    threads : bool
        Add ``--threads`` (numba threads, default all).

    Returns
    -------
    argparse.ArgumentParser
        The command's parser, for its own arguments.
    """
    p = sub.add_parser(name, help=help, description=inspect.getdoc(handler))
    if scenario:
        p.add_argument("scenario", help=SCENARIO_HELP if scenario is True else scenario)
    if out:
        p.add_argument("--out", required=True, help=OUT_HELP if out is True else out)
    if threads:
        p.add_argument("--threads", type=int, default=None, help=THREADS_HELP)
    p.set_defaults(func=handler)
    return p


def finished(summary: str, *written: object) -> int:
    """Print a completed command's line, ``"SUMMARY; wrote A, B"`` (``SUMMARY`` alone when it
    wrote nothing), and return ``EXIT_OK``."""
    print(f"{summary}; wrote {', '.join(map(str, written))}" if written else summary)
    return EXIT_OK
