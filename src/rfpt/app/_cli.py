"""``rfpt app``: the browser tuning page."""

from __future__ import annotations

import argparse

from .._cli_common import add_command


def _cmd_app(args: argparse.Namespace) -> int:
    """Serve a local page (Panel on a Bokeh server, 127.0.0.1 only) with sliders for Λ, K_c,
    A_c·K_c, τ, noise σ, model mismatch and the variant; every change reruns the simulation
    and redraws; 'save scenario' downloads the settings as TOML for `rfpt run`."""
    from ._serve import serve

    return serve(args.scenario, port=args.port, show=not args.no_browser)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``app`` sub-command."""
    from ..experiments._commands import DEFAULT_SCENARIO

    p = add_command(sub, "app", _cmd_app, "serve the browser tuning page on 127.0.0.1")
    p.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                   help=f"scenario TOML or shipped name (default {DEFAULT_SCENARIO})")
    p.add_argument("--port", type=int, default=5006,
                   help="TCP port on 127.0.0.1 (default 5006; 0 picks a free one)")
    p.add_argument("--no-browser", action="store_true", help="do not open a web browser")
