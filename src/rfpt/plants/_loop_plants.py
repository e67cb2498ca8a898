"""How the one compiled closed loop reaches a plant of any kind, with inputs of n joints.

Built-in plants (the one-axis van der Pol and DC motors, the closed-form benchmark arm, a
rigid-body table: ``rfpt.plants._table_loop``) are integer kinds dispatched inline.  A user's
compiled right-hand side reaches the loop through two first-class function arguments
(``PLANT_ADVANCE``, ``PLANT_DERIVATIVE``): small wrappers compiled per process around the
user's function (its RK4 with the function inlined, ``plant_functions``), while the loop
itself is one compiled, disk-cached code for every plant.  Python plants (Python right-hand
sides, steppers such as FMUs and MuJoCo) are called through C callbacks with their registry
key (``rfpt.plants._pyplant``).
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
from numba import njit, types

from ._arm2 import arm2_forward_dynamics, arm2_rk4
from ._dispatch import (
    PLANT_ARM2,
    PLANT_DC_MOTOR_INDUCTIVE,
    PLANT_TABLE,
    plant_derivative,
    rk4_steps,
)
from ._pyplant import python_plant_advance, python_plant_derivative
from ._rk4 import RK4_ROWS, rk4, stack_array
from ._table_loop import table_derivative, table_rk4, table_work_rows
from ._user import FORM_IN_PLACE, PLANT_COMPILED

PLANT_ADVANCE = types.void(types.float64[::1], types.float64[::1], types.float64[::1],
                           types.float64, types.float64, types.int64, types.float64[:, ::1])
"""``advance(p, x, u, t, h, n_steps, work)``: ``n_steps`` RK4 steps of ``h`` from ``t`` with
``u`` held, ``x`` in place; ``work``: 5 x len(x) scratch."""
PLANT_DERIVATIVE = types.void(types.float64[::1], types.float64[::1], types.float64[::1],
                              types.float64, types.float64[::1], types.float64[:, ::1])
"""``derivative(p, x, u, t, dx, work)``: the time derivative at ``(t, x, u)`` into ``dx``
(``work``: the loop's plant work array, as for ``advance``)."""


MAX_STACK_STATE = 64
"""Longest state a user plant's RK4 keeps on the stack (``stack_array``); a longer one works in
the loop's ``work`` rows (the stack of a batch's worker thread is small)."""


@njit(cache=True, error_model="numpy")
def _arm2_derivative(p: np.ndarray, x: np.ndarray, u: np.ndarray, dx: np.ndarray) -> None:
    """The closed-form arm's state derivative (a call of its own: kept out of the one-axis
    plants' inlined path)."""
    a1, a2 = arm2_forward_dynamics(p, 0, x[1], x[2], x[3], u[0], u[1])
    dx[0] = x[2]
    dx[1] = x[3]
    dx[2] = a1
    dx[3] = a2


@njit(cache=True, error_model="numpy", inline="always")
def loop_plant_work_rows(kind: int, n_state: int) -> int:
    """Rows of ``n_state`` entries of the loop's plant work array (allocated once per run):
    RK4's five, plus a table plant's forward-dynamics scratch."""
    if kind == PLANT_TABLE:
        return table_work_rows(n_state)
    return RK4_ROWS


@njit(cache=True, error_model="numpy", inline="always")
def loop_plant_derivative(kind: int, p: np.ndarray, ref: int, x: np.ndarray, u: np.ndarray,
                          t: float, dx: np.ndarray, work: np.ndarray, derivative_fn) -> None:
    """The time derivative of the plant state ``x`` under inputs ``u`` into ``dx``
    (``work``: the loop's plant work array, ``loop_plant_work_rows``)."""
    if kind <= PLANT_DC_MOTOR_INDUCTIVE:
        plant_derivative(kind, p, x, u[0], t, dx)
    elif kind <= PLANT_COMPILED:  # the arm, a table, a user's: first-class functions
        derivative_fn(p, x, u, t, dx, work)
    else:
        python_plant_derivative(ref, p, x, u, t, dx)


@njit(cache=True, error_model="numpy", inline="always")
def loop_plant_advance(kind: int, p: np.ndarray, ref: int, x: np.ndarray, u: np.ndarray,
                       t: float, h: float, n_steps: int, work: np.ndarray, advance_fn) -> None:
    """Advance the plant by ``n_steps`` steps of ``h`` [s] from ``t`` with ``u`` held."""
    if kind <= PLANT_DC_MOTOR_INDUCTIVE:
        rk4_steps(kind, p, x, u[0], t, h, n_steps)
    elif kind <= PLANT_COMPILED:  # the arm, a table, a user's: first-class functions
        advance_fn(p, x, u, t, h, n_steps, work)
    else:
        python_plant_advance(ref, p, x, u, t, h, n_steps, work)


@njit(cache=True, error_model="numpy", inline="always")
def loop_plant_in_python(kind: int) -> bool:
    """Whether the plant of ``kind`` runs in Python (each call enters Python; the loop
    then advances it and takes the next cycle's derivative in one call,
    ``python_plant_advance_derivative``)."""
    return kind > PLANT_COMPILED


@functools.cache
def plant_functions(func: Any, form: str, n_state: int, n_inputs: int) -> tuple[Any, Any]:
    """``(advance, derivative)`` first-class functions of a user's compiled right-hand side:
    the one RK4 (``rfpt.plants._rk4``) with the user's function inlined and the state's length
    a constant (its loops unroll).  A one-input plant's function takes the input as a number,
    an n-input plant's as the vector.  Made once per function and process (about a second),
    not cached on disk: the loop they are passed to is."""
    from numba import cfunc

    rhs = njit(error_model="numpy", inline="always")(func)
    n = int(n_state)
    scalar = n_inputs == 1
    if form == FORM_IN_PLACE:
        if scalar:
            @njit(error_model="numpy", inline="always")
            def deriv(p, x, u, t, dx):  # pragma: no cover -- compiled
                rhs(t, x, u[0], p, dx)
        else:
            @njit(error_model="numpy", inline="always")
            def deriv(p, x, u, t, dx):  # pragma: no cover -- compiled
                rhs(t, x, u, p, dx)
    else:
        if scalar:
            @njit(error_model="numpy", inline="always")
            def deriv(p, x, u, t, dx):  # pragma: no cover -- compiled
                d = rhs(t, x, u[0], p)
                for i in range(n):
                    dx[i] = d[i]
        else:
            @njit(error_model="numpy", inline="always")
            def deriv(p, x, u, t, dx):  # pragma: no cover -- compiled
                d = rhs(t, x, u, p)
                for i in range(n):
                    dx[i] = d[i]

    def derivative(p, x, u, t, dx, work):  # pragma: no cover -- compiled
        deriv(p, x, u, t, dx)

    @njit(error_model="numpy", inline="always")
    def stage(data, x, t, dx):  # pragma: no cover -- compiled
        p, u = data
        deriv(p, x, u, t, dx)

    def advance_on_stack(p, x, u, t, h, n_steps, work):  # pragma: no cover -- compiled
        # the stages and the state in stack arrays of the constant length n: with the user's
        # function inlined, the compiler keeps them in registers, as for the built-in plants
        xs = stack_array(n)
        for i in range(n):
            xs[i] = x[i]
        rk4(stage, (p, u), xs, t, h, n_steps, stack_array(n), stack_array(n), stack_array(n),
            stack_array(n), stack_array(n))
        for i in range(n):
            x[i] = xs[i]

    def advance_in_work(p, x, u, t, h, n_steps, work):  # pragma: no cover -- compiled
        rk4(stage, (p, u), x, t, h, n_steps, work[0], work[1], work[2], work[3], work[4])

    advance = advance_on_stack if n <= MAX_STACK_STATE else advance_in_work
    return (cfunc(PLANT_ADVANCE, error_model="numpy")(advance),
            cfunc(PLANT_DERIVATIVE, error_model="numpy")(derivative))


@functools.cache
def no_plant_functions() -> tuple[Any, Any]:
    """The plant arguments of a loop whose plant is not a user's compiled one (never called)."""
    from numba import cfunc

    def advance(p, x, u, t, h, n_steps, work):  # pragma: no cover -- compiled
        for i in range(x.shape[0]):
            x[i] = np.nan

    def derivative(p, x, u, t, dx, work):  # pragma: no cover -- compiled
        for i in range(dx.shape[0]):
            dx[i] = np.nan

    return (cfunc(PLANT_ADVANCE, cache=True, error_model="numpy")(advance),
            cfunc(PLANT_DERIVATIVE, cache=True, error_model="numpy")(derivative))


def _arm2_advance(p, x, u, t, h, n_steps, work):  # pragma: no cover -- compiled
    arm2_rk4(p, x, u[0], u[1], h, n_steps)


def _arm2_derivative_fn(p, x, u, t, dx, work):  # pragma: no cover -- compiled
    _arm2_derivative(p, x, u, dx)


def _table_advance(p, x, u, t, h, n_steps, work):  # pragma: no cover -- compiled
    table_rk4(p, x, u, h, n_steps, work)


def _table_derivative(p, x, u, t, dx, work):  # pragma: no cover -- compiled
    table_derivative(p, x, u, dx, work)


@functools.cache
def builtin_plant_functions(kind: int) -> tuple[Any, Any]:
    """``(advance, derivative)`` first-class functions of the closed-form arm
    (``PLANT_ARM2``) or a rigid-body table (``PLANT_TABLE``): their own RK4 and derivative,
    compiled once and cached on disk, passed to the loop as a user's compiled plant is.  The
    loop's own compiled code thus holds only the one-axis plants inline; the arm's and the
    table's code is compiled in a process that runs them, not in every one (and not again
    into each function that calls the loop: docs/benchmarks.md, "Cold compile")."""
    from numba import cfunc

    advance, derivative = ((_arm2_advance, _arm2_derivative_fn) if kind == PLANT_ARM2
                           else (_table_advance, _table_derivative))
    return (cfunc(PLANT_ADVANCE, cache=True, error_model="numpy", _nrt=False)(advance),
            cfunc(PLANT_DERIVATIVE, cache=True, error_model="numpy", _nrt=False)(derivative))
