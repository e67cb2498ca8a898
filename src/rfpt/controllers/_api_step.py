"""The per-step API's compiled entry points (``rfpt.Controller.step``): one call per cycle.

A call from Python pays for every argument numba's dispatcher types and unboxes, and for
every numpy operation of the glue around it; at 1 kHz in a ROS node that is most of the cycle
(docs/benchmarks.md, "The per-step API").  So the per-step API calls one of two entry points,
compiled eagerly for one signature (the dispatcher then only matches types, never compiles;
any other argument type raises ``TypeError`` and the caller converts):

* ``scalar_step`` for one axis: the six inputs and the sample spacing as numbers, the output
  returned as a number; the inputs go into a work vector inside the compiled code, so no
  numpy array is made or filled in Python.  Its compiled entry point itself is called (no
  dispatcher: it converts each number with ``float()`` and never checks an array), so the
  caller passes Python floats and the controller's own float64 arrays only.
* ``vector_step`` for ``n`` joints: float64 C-contiguous vectors as the caller gives them; a
  vector whose length is not the controller's is refused (``NOT_STEPPED``) before anything
  is written, so the caller's checks run only on that path.

Both write the spacing into the parameters (``P_SPACING``, RFPT/CTC only) and run the same
``controller_step`` as ``rfpt.simulate``.  The model argument is bound as a global of the
entry point (a first-class function passed from Python costs ~17 us of typing per call), so
the entry points are compiled once per process and model (about a second); the cycle they
call is disk-cached.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from numba import njit, types

from ._dispatch import CONTROLLER_RFPT, controller_step
from ._rfpt_config import P_SPACING

NOT_STEPPED = -1
"""``vector_step``'s return when an input's length is not the controller's (nothing done)."""

W_SIZE = 7
"""Length of ``scalar_step``'s work vector: the six inputs and the output."""

_VECTOR = types.float64[::1]
SCALAR_ARGS = (types.int64, _VECTOR, _VECTOR, _VECTOR) + (types.float64,) * 7
"""``scalar_step(kind, p, s, w, q, dq, ddq, q_nom, dq_nom, ddq_nom, spacing) -> u``."""
VECTOR_ARGS = (types.int64,) + (_VECTOR,) * 9 + (types.float64,)
"""``vector_step(kind, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, spacing) -> fault``."""


@njit(cache=True, error_model="numpy")
def _controller_step_call(kind: int, p: np.ndarray, s: np.ndarray, q: np.ndarray,
                          dq: np.ndarray, ddq: np.ndarray, q_nom: np.ndarray,
                          dq_nom: np.ndarray, ddq_nom: np.ndarray, u: np.ndarray,
                          model_fn) -> int:  # pragma: no cover - compiled
    """``controller_step`` compiled once (disk-cached) for the per-step API."""
    return controller_step(kind, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn)


@functools.cache
def scalar_step(model_fn: Any) -> Any:
    """The one-axis entry point with the model argument bound: the compiled function of
    ``SCALAR_ARGS`` itself (no type dispatch; module docstring)."""
    fn = model_fn

    def step(kind, p, s, w, q, dq, ddq, q_nom, dq_nom, ddq_nom, spacing):  # pragma: no cover
        if kind == CONTROLLER_RFPT:
            p[P_SPACING] = spacing
        w[0] = q
        w[1] = dq
        w[2] = ddq
        w[3] = q_nom
        w[4] = dq_nom
        w[5] = ddq_nom
        _controller_step_call(kind, p, s, w[0:1], w[1:2], w[2:3], w[3:4], w[4:5], w[5:6],
                              w[6:7], fn)
        return w[6]

    return njit(SCALAR_ARGS, error_model="numpy")(step).get_overload(SCALAR_ARGS)


@functools.cache
def vector_step(model_fn: Any) -> Any:
    """The ``n``-joint entry point with the model argument bound (``VECTOR_ARGS``)."""
    fn = model_fn

    def step(kind, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, spacing):  # pragma: no cover
        n = u.shape[0]
        if (q.shape[0] != n or dq.shape[0] != n or ddq.shape[0] != n or q_nom.shape[0] != n
                or dq_nom.shape[0] != n or ddq_nom.shape[0] != n):
            return NOT_STEPPED
        if kind == CONTROLLER_RFPT:
            p[P_SPACING] = spacing
        return _controller_step_call(kind, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, fn)

    return njit(VECTOR_ARGS, error_model="numpy")(step)
