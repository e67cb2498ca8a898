"""Classical fourth-order Runge-Kutta with the input held: the one integrator of every plant
the loop integrates itself (the built-in one-axis plants, a rigid-body table, a user's compiled
right-hand side; in Python for a right-hand side called in Python).

``rk4`` takes the plant's derivative as an argument, ``derivative(data, x, t, dx)`` writing
the time derivative at ``(t, x)`` into ``dx`` (``data``: what it reads, e.g. the parameters and
the held input).  It is inlined into its caller and the derivative with it (a compiled
function passed to a compiled function is bound when the caller is compiled), so each caller
is one function with the plant's equations in it: disk-cached when the caller is, no call
through a pointer per stage.  The stages live in arrays the caller provides; arrays of a
constant length on the stack (``stack_array``) the compiler keeps in registers.

The arithmetic (same stages, same order of operations, hence the same bits everywhere):
``k1 = f(t_j, x)``, ``k2 = f(t_j + h/2, x + h/2 k1)``, ``k3 = f(t_j + h/2, x + h/2 k2)``,
``k4 = f(t_j + h, x + h k3)``, ``x += h/6 (k1 + 2 k2 + 2 k3 + k4)``, ``t_j = t + j h``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from llvmlite import ir
from numba import config, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["RK4_ROWS", "rk4", "stack_array"]

RK4_ROWS = 5
"""Arrays of the state's length ``rk4`` works in: the four stages and the trial state."""


@njit(cache=True, error_model="numpy", inline="always")
def rk4(derivative: Any, data: Any, x: np.ndarray, t: float, h: float, n_steps: int,
        k1: np.ndarray, k2: np.ndarray, k3: np.ndarray, k4: np.ndarray,
        xt: np.ndarray) -> None:
    """``n_steps`` classical Runge-Kutta steps of ``h`` [s] from time ``t``, ``x`` in place
    (the module docstring); ``k1`` ... ``k4``, ``xt``: scratch of ``x``'s length."""
    m = xt.shape[0]
    hh = 0.5 * h
    for j in range(n_steps):
        tj = t + j * h
        derivative(data, x, tj, k1)
        for i in range(m):
            xt[i] = x[i] + hh * k1[i]
        derivative(data, xt, tj + hh, k2)
        for i in range(m):
            xt[i] = x[i] + hh * k2[i]
        derivative(data, xt, tj + hh, k3)
        for i in range(m):
            xt[i] = x[i] + h * k3[i]
        derivative(data, xt, tj + h, k4)
        for i in range(m):
            x[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@intrinsic
def stack_array(typingctx, n):  # type: ignore[no-untyped-def]  # noqa: ARG001
    """A float64 array of the compile-time length ``n`` on the stack of the compiled function
    (no allocation, no reference count; it lives until the function returns): scratch that
    the compiler can keep in registers once the code using it is inlined."""
    if not isinstance(n, types.IntegerLiteral):
        return None
    size = n.literal_value
    array_type = types.Array(types.float64, 1, "C")

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        double = context.get_value_type(types.float64)
        intp = context.get_value_type(types.intp)
        buf = cgutils.alloca_once(builder, ir.ArrayType(double, size))
        zero = ir.Constant(ir.IntType(32), 0)
        array = context.make_array(array_type)(context, builder)
        context.populate_array(array, data=builder.gep(buf, [zero, zero]),
                               shape=cgutils.pack_array(builder, [ir.Constant(intp, size)]),
                               strides=cgutils.pack_array(builder, [ir.Constant(intp, 8)]),
                               itemsize=ir.Constant(intp, 8), meminfo=None)
        return array._getvalue()

    return array_type(n), codegen


if config.DISABLE_JIT:  # plain Python (NUMBA_DISABLE_JIT=1: benchmarks/run.py's baseline)
    def stack_array(n: int) -> np.ndarray:  # noqa: F811
        """The intrinsic's meaning in Python: a new array of ``n`` entries."""
        return np.empty(n)
