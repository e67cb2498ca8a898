"""The controller's step as the per-step API and the MuJoCo batch run it, called from a test:
``rfpt.controllers._dispatch.controller_step_function``, the one compiled (and disk-cached)
copy, through a small compiled call.  Calling ``controller_step`` or ``rfpt_step`` from Python
instead would compile RFPT's cycle once more in the test process (12 s and 7 s of CPU cold)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from rfpt.controllers._dispatch import controller_function, controller_step_function


@njit(error_model="numpy")
def _call(step, kind, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn, controller_fn):  # type: ignore[no-untyped-def]  # pragma: no cover -- compiled
    return step(kind, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn, controller_fn)


def step_call(kind: int, p: np.ndarray, s: np.ndarray, q: np.ndarray, dq: np.ndarray,
              ddq: np.ndarray, q_nom: np.ndarray, dq_nom: np.ndarray, ddq_nom: np.ndarray,
              u: np.ndarray, model_fn: Any, controller_fn: Any = None) -> int:
    """``controller_step(kind, p, s, ...)`` (its fault code); ``controller_fn`` by default
    ``controller_function(kind, p)``."""
    if controller_fn is None:
        controller_fn = controller_function(kind, p)
    return _call(controller_step_function(), kind, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u,
                 model_fn, controller_fn)
