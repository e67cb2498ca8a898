"""Raw array operations for compiled code: addresses of arrays, for calls into Python from
code compiled without numba's reference counting (the closed loop's cycles,
``rfpt.sim._kernel``), a block copy, and an atomic counter (the batch's run claiming).

Object mode boxes arrays through numba's runtime; a plant or model that runs in Python is
therefore handed the addresses and lengths of its float64 arrays instead, and sees them as
numpy arrays over the same memory (``array_at``; no copy).  The compiled caller keeps the
arrays alive for the call.
"""

from __future__ import annotations

import ctypes

import numpy as np
from numba import config, types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def array_address(typingctx, arr):  # type: ignore[no-untyped-def]  # noqa: ARG001
    """The address of an array's first element, as an unsigned integer (compiled code)."""
    sig = types.uintp(arr)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.ptrtoint(ary.data, context.get_value_type(types.uintp))

    return sig, codegen


@intrinsic
def copy_within(typingctx, arr, dst, src, n):  # type: ignore[no-untyped-def]  # noqa: ARG001
    """Copy ``arr[src:src + n]`` to ``arr[dst:dst + n]`` with one ``memcpy`` (compiled code;
    the two ranges must not overlap).  A loop over a runtime range of one array compiles to
    a scalar copy (the compiler cannot prove the ranges apart): 4x slower for the controller's
    rollback copy (docs/architecture.md, "Hot path")."""
    sig = types.void(arr, dst, src, n)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        itemsize = context.get_abi_sizeof(context.get_data_type(signature.args[0].dtype))
        to = builder.gep(ary.data, [args[1]])
        frm = builder.gep(ary.data, [args[2]])
        cgutils.raw_memcpy(builder, to, frm, args[3], itemsize)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def fetch_add(typingctx, arr, i):  # type: ignore[no-untyped-def]  # noqa: ARG001
    """Atomically add 1 to the int64 ``arr[i]`` and return its value before (compiled code;
    one ``lock xadd``).  The threads of a parallel region that share ``arr`` each get a value
    no other thread gets: the batch's threads claim its runs this way
    (``rfpt.sim._batch_kernel``)."""
    sig = types.int64(arr, types.intp)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, signature.args[0], ary, [args[1]])
        one = context.get_constant(types.int64, 1)
        return builder.atomic_rmw("add", ptr, one, "monotonic")

    return sig, codegen


if config.DISABLE_JIT:  # plain Python (NUMBA_DISABLE_JIT=1: benchmarks/run.py's baseline)
    def copy_within(arr: np.ndarray, dst: int, src: int, n: int) -> None:  # noqa: F811
        """``arr[dst:dst + n] = arr[src:src + n]``: the intrinsic's meaning in Python."""
        arr[dst:dst + n] = arr[src:src + n]

    def fetch_add(arr: np.ndarray, i: int) -> int:  # noqa: F811
        """``arr[i] += 1``, returning the value before: the intrinsic's meaning in Python."""
        old = int(arr[i])
        arr[i] = old + 1
        return old


_DOUBLE_P = ctypes.POINTER(ctypes.c_double)
_VIEWS: dict[tuple[int, int], np.ndarray] = {}
"""Views made before, by (address, length): a loop calls into Python with the same work
arrays every cycle, and making a view through ctypes costs ~6 us (13 per cycle of a
MuJoCo robot: most of its cycle).  A view is only a pointer and a length, so handing out the
one made earlier for the same memory is the same as making it again."""
MAX_VIEWS = 4096
"""Views kept before the memo starts afresh."""


def array_at(address: int, n: int) -> np.ndarray:
    """The ``n`` float64 values at ``address`` as a numpy array over that memory (Python)."""
    if n == 0:
        return np.zeros(0)
    key = (int(address), int(n))
    view = _VIEWS.get(key)
    if view is None:
        if len(_VIEWS) >= MAX_VIEWS:
            _VIEWS.clear()
        view = _VIEWS[key] = np.ctypeslib.as_array(ctypes.cast(key[0], _DOUBLE_P),
                                                   shape=(key[1],))
    return view
