"""Serving the tuning page on a local Bokeh server (Panel), bound to 127.0.0.1 only."""

from __future__ import annotations

import socket
import sys
from pathlib import Path

from .. import _validate as v
from ..experiments import load_scenario
from ..experiments._commands import DEFAULT_SCENARIO  # the paper's van der Pol with noise
from ._session import TuningSession

ADDRESS = "127.0.0.1"


def check_port(port: int) -> int:
    """The port to serve on: ``port`` if it is free on 127.0.0.1, a free one if it is 0.

    Raises
    ------
    ValueError
        If the port is out of range or in use (one line naming ``--port``).
    """
    port = v.integer("--port", port, ge=0, le=65535)
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((ADDRESS, port))
        except OSError as exc:
            raise ValueError(f"--port: {ADDRESS}:{port} is in use ({exc.strerror})") from None
        return int(s.getsockname()[1])


def serve(scenario: str | Path = DEFAULT_SCENARIO, port: int = 5006, show: bool = True,
          quiet: bool = False) -> int:
    """Serve the tuning page for ``scenario`` on ``http://127.0.0.1:port/`` until interrupted.

    The scenario is loaded and validated, and the simulation compiled (or loaded from the
    numba cache), before the server starts, so a bad scenario or a busy port fails at once.

    Parameters
    ----------
    scenario : path or shipped scenario name
        An RFPT scenario (``controller.kind = "rfpt"``).
    port : int
        TCP port on 127.0.0.1; 0 picks a free one.
    show : bool
        Open the page in the default web browser.
    quiet : bool
        Do not print the address.

    Returns
    -------
    int
        The exit code (0 after Ctrl+C).
    """
    session = TuningSession(load_scenario(scenario))
    port = check_port(port)
    session.run(session.defaults)  # compile (or load the cache) before the first page
    import panel as pn

    from ._page import build_page

    if not quiet:
        print(f"rfpt app: serving http://{ADDRESS}:{port}/ (Ctrl+C to stop)", flush=True)
    server = pn.serve({"/": lambda: build_page(session)}, port=port, address=ADDRESS,
                      websocket_origin=[f"{ADDRESS}:{port}", f"localhost:{port}"],
                      show=show, start=False, title=f"rfpt app — {session.base.name}",
                      verbose=False)
    try:
        server.io_loop.start()
    except KeyboardInterrupt:
        print("", file=sys.stderr)
    finally:
        server.stop()
    return 0
