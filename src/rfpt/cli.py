"""The ``rfpt`` command line.

Each feature registers its sub-command here through a ``register(subparsers)`` function that
adds a parser and sets ``func`` (called with the parsed arguments, returning an exit code).
Bad input (a ``ValueError`` raised by validation) ends in a one-line message and exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

from ._cli_common import EXIT_BAD_INPUT


def _registrars() -> list[Callable[[argparse._SubParsersAction], None]]:
    from .analysis import _cli as analysis_cli
    from .app import _cli as app_cli
    from .calibrate import _cli as calibrate_cli
    from .compare import _cli as compare_cli
    from .experiments import _cli as experiments_cli
    from .export import _cli as export_cli
    from .faults import _cli as faults_cli
    from .identify import _cli as identify_cli
    from .logs import _cli as logs_cli
    from .pil import _cli as pil_cli
    from .robots import _cli as robots_cli
    from .sweep import _cli as sweep_cli
    from .tune import _cli as tune_cli

    # robots first: it adds its case to `rfpt reproduce` before experiments builds that command
    return [robots_cli.register, experiments_cli.register, analysis_cli.register,
            sweep_cli.register, export_cli.register, compare_cli.register, faults_cli.register,
            tune_cli.register,
            app_cli.register, pil_cli.register, calibrate_cli.register, logs_cli.register,
            identify_cli.register]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command registered."""
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="rfpt",
        description="Robust Fixed Point Transformation adaptive control: simulate, reproduce "
                    "the paper, analyse.")
    parser.add_argument("--version", action="version", version=f"rfpt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for register in _registrars():
        register(sub)
    for command in sub.choices.values():  # every command: no progress bar with --quiet
        if not any("--quiet" in a.option_strings for a in command._actions):
            command.add_argument("--quiet", action="store_true",
                                 help="no progress bar (there is none when standard error is "
                                      "not a terminal either)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``rfpt`` console script."""
    import os

    from . import _progress

    # rfpt draws nothing with MuJoCo: without a setting, `import mujoco` loads its OpenGL
    # context (glfw, which starts a process to read its version), 0.25 s of a MuJoCo run
    os.environ.setdefault("MUJOCO_GL", "disable")
    parser = build_parser()
    args = parser.parse_args(argv)
    _progress.set_quiet(getattr(args, "quiet", False))
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, KeyError) as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        print(f"rfpt: error: {msg}", file=sys.stderr)
        return EXIT_BAD_INPUT


def console() -> None:
    """The ``rfpt`` program (the console script, ``python -m rfpt.cli``): ``main``, then the
    end of the process without the interpreter's teardown.

    At exit the interpreter frees what the command made object by object (numba's compiled
    code, matplotlib's, MuJoCo's and Pinocchio's objects): 0.3-0.5 s of a warm ``rfpt run``
    (docs/benchmarks.md, "Warm rfpt run").  Once the command has returned, every file it wrote
    is closed and in place (``rfpt._output``), so the process then ends at once: the ``atexit``
    handlers run (child processes joined, logs flushed), standard output and error are flushed,
    and ``os._exit`` ends it.  A command that left a thread running, or an error, takes the
    ordinary exit."""
    import atexit
    import os
    import threading

    code = main()
    run_exitfuncs = getattr(atexit, "_run_exitfuncs", None)  # CPython's
    if threading.active_count() > 1 or run_exitfuncs is None:
        sys.exit(code)
    run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed or broken pipe: nothing more to say
            pass
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    console()
