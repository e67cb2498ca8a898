"""The loop's sensor noise: numba's own ``np.random.standard_normal()`` stream, drawn inline.

The compiled loop seeds numba's per-thread legacy generator (MT19937, ``np.random.seed``) at
the start of a run and draws one standard normal per joint and cycle.  numba compiles
``np.random.standard_normal()`` into calls that look the thread's generator state up again for
every uniform they draw (a thread-local lookup in numba's helper library) and are not inlined
into the caller: 38 ns per draw on the benchmark machine, against 16 ns for the same draw
inlined (docs/benchmarks.md, "The one-run cycle against plain C").  ``standard_normal`` here is
that draw written with numba's own pieces -- the state of ``np.random`` (its lookup is marked
``readnone``, so the compiler does it once per run), its next double (``(a 2^26 + b) / 2^53``
of two tempered words) and the polar method numba uses, pair and cached second value
included -- so it returns the very numbers ``np.random.standard_normal()`` returns, from the
same state: draws of both kinds may be mixed in any order (tests/test_noise.py).
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import config, njit, types
from numba.cpython import randomimpl
from numba.extending import intrinsic

__all__ = ["standard_normal"]


@intrinsic
def _next_double(typingctx):  # type: ignore[no-untyped-def]  # noqa: ARG001
    """The next uniform double in [0, 1) of numba's ``np.random`` state."""
    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]  # noqa: ARG001
        state = randomimpl.get_state_ptr(context, builder, "np")
        return randomimpl.get_next_double(context, builder, state)

    return types.float64(), codegen


@intrinsic
def _take_cached(typingctx):  # type: ignore[no-untyped-def]  # noqa: ARG001
    """``(has_gauss, gauss)`` of numba's ``np.random`` state, its ``has_gauss`` cleared."""
    sig = types.Tuple((types.boolean, types.float64))()

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]  # noqa: ARG001
        state = randomimpl.get_state_ptr(context, builder, "np")
        has_ptr = randomimpl.get_has_gauss_ptr(builder, state)
        has = builder.load(has_ptr)
        cached = builder.load(randomimpl.get_gauss_ptr(builder, state))
        builder.store(ir.Constant(has.type, 0), has_ptr)
        flag = builder.icmp_signed("!=", has, ir.Constant(has.type, 0))
        return context.make_tuple(builder, signature.return_type, [flag, cached])

    return sig, codegen


@intrinsic
def _keep_cached(typingctx, value):  # type: ignore[no-untyped-def]  # noqa: ARG001
    """Store the pair's other value as numba's ``np.random`` state's cached normal."""
    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]  # noqa: ARG001
        state = randomimpl.get_state_ptr(context, builder, "np")
        builder.store(args[0], randomimpl.get_gauss_ptr(builder, state))
        has_ptr = randomimpl.get_has_gauss_ptr(builder, state)
        builder.store(ir.Constant(has_ptr.type.pointee, 1), has_ptr)
        return context.get_dummy_value()

    return types.void(types.float64), codegen


@njit(cache=True, error_model="numpy", inline="always")
def standard_normal() -> float:
    """``np.random.standard_normal()`` of compiled code, inlined (module docstring): the
    cached second value of the last pair, or a new pair by the polar method."""
    has_cached, cached = _take_cached()
    if has_cached:
        return 0.0 + 1.0 * cached  # numba's normal(0, 1): loc + scale * value
    while True:
        x1 = 2.0 * _next_double() - 1.0
        x2 = 2.0 * _next_double() - 1.0
        r2 = x1 * x1 + x2 * x2
        if r2 < 1.0 and r2 != 0.0:
            break
    f = math.sqrt(-2.0 * math.log(r2) / r2)
    _keep_cached(f * x1)
    return 0.0 + 1.0 * (f * x2)


if config.DISABLE_JIT:  # plain Python (NUMBA_DISABLE_JIT=1: benchmarks/run.py's baseline)
    def standard_normal() -> float:  # noqa: F811
        """``np.random.standard_normal()``: the function's meaning in Python."""
        return float(np.random.standard_normal())  # noqa: NPY002
