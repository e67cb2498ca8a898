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
  and a buffer of ``new_buffer`` only.  Without measured derivatives and spacing (the usual
  call) a second entry takes the position and the three nominal inputs only.
* ``vector_step`` for ``n`` joints: float64 C-contiguous vectors as the caller gives them,
  through numba's dispatcher compiled for that one signature (it matches the types and never
  compiles; any other type raises ``TypeError``); a vector whose length is not ``n`` is
  refused (``NOT_STEPPED``) before anything is written, so the caller's checks and
  conversions run only on that path.  Without measured derivatives (the usual call) a
  second entry takes the four nominal-trajectory inputs only.

Both write the spacing into the parameters (``P_SPACING``, RFPT/CTC only) and run the same
``controller_step`` as ``rfpt.simulate``, compiled by itself once and disk-cached
(``rfpt.controllers._dispatch.controller_step_function``) and called through its address.  The
model and controller arguments are bound as globals of the entry points (a first-class
function passed from Python costs ~17 us of typing per call), so the entry points are
compiled once per process and model, but small: they call the cycle, they do not contain it
(numba's cache cannot keep them: they hold the functions' addresses).  All are compiled
without numba's reference counting (``_nrt=False``; they allocate nothing): the views of the
buffer would otherwise cost two atomic operations each per call.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from numba import njit, types
from numba.extending import register_jitable

from ..plants._rnea import put6
from ._dispatch import CONTROLLER_RFPT, controller_step_function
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
SCALAR_NOMINAL_ARGS = (_VECTOR,) + (types.float64,) * 4
"""``scalar_step``'s second entry: ``(buffer, q, q_nom, dq_nom, ddq_nom) -> u`` (no measured
derivatives, no spacing)."""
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


@functools.cache
def scalar_step(model_fn: Any, controller_fn: Any) -> tuple[Any, Any]:
    """The one-axis entry points with the model and controller arguments bound
    (``rfpt.controllers._dispatch.controller_function``): the compiled functions of
    ``SCALAR_ARGS`` and of ``SCALAR_NOMINAL_ARGS`` (the usual call: NaN derivatives, no
    spacing; three numbers fewer to pass) themselves (no type dispatch; module docstring)."""
    fn = model_fn
    cfn = controller_fn
    call = controller_step_function()

    def step(buf, q, dq, ddq, q_nom, dq_nom, ddq_nom, spacing):  # pragma: no cover
        kind, m = int(buf[B_KIND]), int(buf[B_PARAMS])
        i0, u0, nan0, p0, s0 = buffer_offsets(1, m)
        p = buf[p0:s0]
        if kind == CONTROLLER_RFPT:
            p[P_SPACING] = spacing
        put6(buf, i0, q, dq, ddq, q_nom, dq_nom, ddq_nom)  # the six inputs' row
        call(kind, p, buf[s0:], buf[i0:i0 + 1], buf[i0 + 1:i0 + 2], buf[i0 + 2:i0 + 3],
             buf[i0 + 3:i0 + 4], buf[i0 + 4:i0 + 5], buf[i0 + 5:u0], buf[u0:nan0], fn, cfn)
        return buf[u0]

    full = njit(SCALAR_ARGS, error_model="numpy", _nrt=False)(step)

    def nominal(buf, q, q_nom, dq_nom, ddq_nom):  # pragma: no cover
        return full(buf, q, np.nan, np.nan, q_nom, dq_nom, ddq_nom, 0.0)

    return (full.get_overload(SCALAR_ARGS),
            njit(SCALAR_NOMINAL_ARGS, error_model="numpy", _nrt=False)(nominal).get_overload(
                SCALAR_NOMINAL_ARGS))


@functools.cache
def vector_step(model_fn: Any, controller_fn: Any) -> tuple[Any, Any]:
    """The ``n``-joint entry points with the model and controller arguments bound:
    ``VECTOR_ARGS``, and ``NOMINAL_ARGS`` for a cycle without measured derivatives (``dq``,
    ``ddq`` the buffer's NaN row: two vectors fewer to pass)."""
    fn = model_fn
    cfn = controller_fn
    call = controller_step_function()

    def step(buf, q, dq, ddq, q_nom, dq_nom, ddq_nom, spacing):  # pragma: no cover
        kind, n, m = int(buf[B_KIND]), int(buf[B_JOINTS]), int(buf[B_PARAMS])
        if (q.shape[0] != n or dq.shape[0] != n or ddq.shape[0] != n or q_nom.shape[0] != n
                or dq_nom.shape[0] != n or ddq_nom.shape[0] != n):
            return NOT_STEPPED
        _, u0, nan0, p0, s0 = buffer_offsets(n, m)
        p = buf[p0:s0]
        if kind == CONTROLLER_RFPT:
            p[P_SPACING] = spacing
        return call(kind, p, buf[s0:], q, dq, ddq, q_nom, dq_nom, ddq_nom, buf[u0:nan0], fn,
                    cfn)

    full = njit(VECTOR_ARGS, error_model="numpy", _nrt=False)(step)

    def nominal(buf, q, q_nom, dq_nom, ddq_nom, spacing):  # pragma: no cover
        _, _, nan0, p0, _ = buffer_offsets(int(buf[B_JOINTS]), int(buf[B_PARAMS]))
        nan = buf[nan0:p0]
        return full(buf, q, nan, nan, q_nom, dq_nom, ddq_nom, spacing)

    return full, njit(NOMINAL_ARGS, error_model="numpy", _nrt=False)(nominal)
