"""The per-step API's compiled entry points (``rfpt.Controller.step``): one call per cycle.

A call from Python pays for every argument numba types and unboxes (an array costs far more
than a number) and for every numpy operation of the glue around it; at 1 kHz in a ROS node
that is most of the cycle (docs/benchmarks.md, "The per-step API").  So a controller keeps
everything the compiled cycle reads and writes in one float64 buffer:

    [kind, n, m] [inputs: 6 rows of n] [outputs: n] [NaN: n] [parameters: m] [state]

(the header as numbers: controller kind, joints ``n``, parameter count ``m``; the inputs in
the order ``q, dq, ddq, q_nom, dq_nom, ddq_nom``; the NaN row the derivatives not measured),
and the per-step call passes that buffer,
the caller's inputs and the sample spacing:

* ``scalar_step`` for one axis: the six inputs as numbers, the output returned as a number;
  the inputs go into the buffer inside the compiled code, so no numpy array is made or
  filled in Python.  Its compiled entry point itself is called (no dispatcher: it converts
  each number with ``float()`` and never checks an array), so the caller passes Python floats
  and a buffer of ``new_buffer`` only.
* ``vector_step`` for ``n`` joints: float64 C-contiguous vectors as the caller gives them,
  through numba's dispatcher compiled for that one signature (it matches the types and never
  compiles; any other type raises ``TypeError``); a vector whose length is not ``n`` is
  refused (``NOT_STEPPED``) before anything is written, so the caller's checks and
  conversions run only on that path.  Without measured derivatives (the usual call) a
  second entry takes the four nominal-trajectory inputs only.

Both write the spacing into the parameters (``P_SPACING``, RFPT/CTC only) and run the same
``controller_step`` as ``rfpt.simulate``.  The model and controller arguments are bound as
globals of the entry point (a first-class function passed from Python costs ~17 us of typing
per call), so the entry points are compiled once per process and model (about a second); the
cycle they call is disk-cached.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from numba import njit, types
from numba.extending import register_jitable

from ..plants._rnea import put6
from ._dispatch import CONTROLLER_RFPT, controller_step
from ._rfpt_config import P_SPACING

B_KIND, B_JOINTS, B_PARAMS, HEADER = 0, 1, 2, 3
"""The buffer's header: controller kind, joints ``n``, parameter count ``m``; its length."""

N_INPUTS = 6
"""Input rows of the buffer: ``q, dq, ddq, q_nom, dq_nom, ddq_nom``."""

NOT_STEPPED = -1
"""``vector_step``'s return when an input's length is not the controller's (nothing done)."""

_VECTOR = types.float64[::1]
SCALAR_ARGS = (_VECTOR,) + (types.float64,) * 7
"""``scalar_step(buffer, q, dq, ddq, q_nom, dq_nom, ddq_nom, spacing) -> u``."""
VECTOR_ARGS = (_VECTOR,) * 7 + (types.float64,)
"""``vector_step(buffer, q, dq, ddq, q_nom, dq_nom, ddq_nom, spacing) -> fault``."""
NOMINAL_ARGS = (_VECTOR,) * 5 + (types.float64,)
"""``vector_step``'s second entry: ``(buffer, q, q_nom, dq_nom, ddq_nom, spacing) -> fault``."""


@register_jitable
def buffer_offsets(n: int, m: int) -> tuple[int, int, int, int, int]:
    """Offsets of the inputs, outputs, NaN row, parameters and state in a buffer of ``n``
    joints and ``m`` parameters (module docstring; Python and compiled)."""
    u0 = HEADER + N_INPUTS * n
    return HEADER, u0, u0 + n, u0 + 2 * n, u0 + 2 * n + m


def new_buffer(kind: int, n: int, params: np.ndarray, state_size: int) -> np.ndarray:
    """A zeroed buffer for a controller of ``kind`` on ``n`` joints with the packed
    ``params`` (module docstring)."""
    m = params.shape[0]
    _, _, nan0, p0, s0 = buffer_offsets(n, m)
    buf = np.zeros(s0 + state_size)
    buf[B_KIND], buf[B_JOINTS], buf[B_PARAMS] = kind, n, m
    buf[nan0:p0] = np.nan
    buf[p0:s0] = params
    return buf


@njit(cache=True, error_model="numpy")
def _controller_step_call(kind: int, p: np.ndarray, s: np.ndarray, q: np.ndarray,
                          dq: np.ndarray, ddq: np.ndarray, q_nom: np.ndarray,
                          dq_nom: np.ndarray, ddq_nom: np.ndarray, u: np.ndarray,
                          model_fn, controller_fn) -> int:  # pragma: no cover - compiled
    """``controller_step`` compiled once (disk-cached) for the per-step API."""
    return controller_step(kind, p, s, q, dq, ddq, q_nom, dq_nom, ddq_nom, u, model_fn,
                           controller_fn)


@functools.cache
def scalar_step(model_fn: Any, controller_fn: Any) -> Any:
    """The one-axis entry point with the model and controller arguments bound
    (``rfpt.controllers._dispatch.controller_function``): the compiled function of
    ``SCALAR_ARGS`` itself (no type dispatch; module docstring)."""
    fn = model_fn
    cfn = controller_fn

    def step(buf, q, dq, ddq, q_nom, dq_nom, ddq_nom, spacing):  # pragma: no cover
        kind, m = int(buf[B_KIND]), int(buf[B_PARAMS])
        i0, u0, nan0, p0, s0 = buffer_offsets(1, m)
        p = buf[p0:s0]
        if kind == CONTROLLER_RFPT:
            p[P_SPACING] = spacing
        put6(buf, i0, q, dq, ddq, q_nom, dq_nom, ddq_nom)  # the six inputs' row
        _controller_step_call(kind, p, buf[s0:], buf[i0:i0 + 1], buf[i0 + 1:i0 + 2],
                              buf[i0 + 2:i0 + 3], buf[i0 + 3:i0 + 4], buf[i0 + 4:i0 + 5],
                              buf[i0 + 5:u0], buf[u0:nan0], fn, cfn)
        return buf[u0]

    return njit(SCALAR_ARGS, error_model="numpy")(step).get_overload(SCALAR_ARGS)


@functools.cache
def vector_step(model_fn: Any, controller_fn: Any) -> tuple[Any, Any]:
    """The ``n``-joint entry points with the model and controller arguments bound:
    ``VECTOR_ARGS``, and ``NOMINAL_ARGS`` for a cycle without measured derivatives (``dq``,
    ``ddq`` the buffer's NaN row: two vectors fewer to pass)."""
    fn = model_fn
    cfn = controller_fn

    def step(buf, q, dq, ddq, q_nom, dq_nom, ddq_nom, spacing):  # pragma: no cover
        kind, n, m = int(buf[B_KIND]), int(buf[B_JOINTS]), int(buf[B_PARAMS])
        if (q.shape[0] != n or dq.shape[0] != n or ddq.shape[0] != n or q_nom.shape[0] != n
                or dq_nom.shape[0] != n or ddq_nom.shape[0] != n):
            return NOT_STEPPED
        _, u0, nan0, p0, s0 = buffer_offsets(n, m)
        p = buf[p0:s0]
        if kind == CONTROLLER_RFPT:
            p[P_SPACING] = spacing
        return _controller_step_call(kind, p, buf[s0:], q, dq, ddq, q_nom, dq_nom, ddq_nom,
                                     buf[u0:nan0], fn, cfn)

    full = njit(VECTOR_ARGS, error_model="numpy")(step)

    def nominal(buf, q, q_nom, dq_nom, ddq_nom, spacing):  # pragma: no cover
        _, _, nan0, p0, _ = buffer_offsets(int(buf[B_JOINTS]), int(buf[B_PARAMS]))
        nan = buf[nan0:p0]
        return full(buf, q, nan, nan, q_nom, dq_nom, ddq_nom, spacing)

    return full, njit(NOMINAL_ARGS, error_model="numpy")(nominal)
