"""A rigid-body table as a plant of the one compiled loop (kind ``PLANT_TABLE``).

The plant's parameters are the table's packed ``data`` (``rfpt.plants._rigid_body_layout``),
its state ``x = [q, dq]`` (``2 n`` entries), its inputs the ``n`` joint torques, and its state
derivative ``[dq, ddq]`` with ``ddq`` the table's forward dynamics
(``rfpt.plants._crba.forward_dynamics_into``: CRBA and Cholesky on the equation of
``rfpt.plants._rnea``).  The loop integrates it by classical RK4 with the torque held, the
arithmetic of ``rfpt.plants._robot_plants.PinocchioPlant.step`` (same stages, same order of
operations), so a run with the table plant equals a run with the Pinocchio-stepped plant of
the same robot to the rounding of the two forward-dynamics algorithms.

Scratch: the loop's work array of ``table_work_rows(2 n)`` rows of ``2 n`` entries, allocated
once per run: rows 0-4 are RK4's stages, the rest the forward dynamics' ``work_size(n)``
entries.  Nothing is allocated per cycle, and the functions are compiled without numba's
reference counting (``_nrt=False``): each slice of ``x``, ``dx`` or the work array would
otherwise cost an atomic add and subtract, ≈ 6 % of the UR5 cycle (docs/benchmarks.md, "The
UR5 batch on two threads").
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._crba import forward_dynamics_into
from ._rigid_body_layout import COMPOSITE, WW
from ._rk4 import RK4_ROWS, rk4

__all__ = ["TABLE_RK4_ROWS", "table_derivative", "table_rk4", "table_work_rows"]

TABLE_RK4_ROWS = RK4_ROWS
"""Rows of the work array RK4 uses (four stages and the trial state), as for any plant."""


@njit(cache=True, error_model="numpy", inline="always")
def table_work_rows(n_state: int) -> int:
    """Rows of ``n_state = 2 n`` entries a table plant's work array needs: RK4's, then the
    forward dynamics' scratch (``work_size(n)`` of ``rfpt.plants._rigid_body_layout``)."""
    n = n_state // 2
    need = n * (WW + COMPOSITE + n + 2)
    return TABLE_RK4_ROWS + (need + n_state - 1) // n_state


@njit(cache=True, error_model="numpy", inline="always")
def _stage(data: tuple, x: np.ndarray, t: float, dx: np.ndarray) -> None:
    """``dx = [dq, ddq]`` under the torques ``u`` (``data = (p, u, scratch)``)."""
    p, u, fd = data
    n = x.shape[0] // 2
    for i in range(n):
        dx[i] = x[n + i]
    forward_dynamics_into(p, x[:n], x[n:], u, dx[n:], fd)


@njit(cache=True, error_model="numpy", _nrt=False)
def table_derivative(p: np.ndarray, x: np.ndarray, u: np.ndarray, dx: np.ndarray,
                     work: np.ndarray) -> None:
    """``dx = [dq, ddq]``: the table's forward dynamics under the torques ``u``."""
    m = x.shape[0]
    flat = work.reshape(work.shape[0] * work.shape[1])
    _stage((p, u, flat[TABLE_RK4_ROWS * m:]), x, 0.0, dx)


@njit(cache=True, error_model="numpy", _nrt=False)
def table_rk4(p: np.ndarray, x: np.ndarray, u: np.ndarray, h: float, n_steps: int,
              work: np.ndarray) -> None:
    """``n_steps`` classical RK4 steps (``rfpt.plants._rk4``) of ``h`` [s] with the torques
    ``u`` held, ``x`` in place (``PinocchioPlant.step``'s arithmetic: the module
    docstring)."""
    m = x.shape[0]
    flat = work.reshape(work.shape[0] * work.shape[1])
    rk4(_stage, (p, u, flat[TABLE_RK4_ROWS * m:]), x, 0.0, h, n_steps, flat[0:m],
        flat[m:2 * m], flat[2 * m:3 * m], flat[3 * m:4 * m], flat[4 * m:5 * m])
