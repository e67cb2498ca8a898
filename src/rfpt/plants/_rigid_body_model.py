"""``RigidBodyModel``: the compiled dynamics of a rigid-body table (``rfpt.plants._rnea``,
``rfpt.plants._crba``) behind a robot model's methods, with their scratch allocated once."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import finite_array
from ._crba import crba_into, forward_dynamics_into
from ._rigid_body_layout import work_size
from ._rigid_body_table import RigidBodyTable
from ._rnea import rnea_into

__all__ = ["RigidBodyModel"]


class RigidBodyModel:
    """The compiled dynamics of a table with their scratch allocated once.

    Parameters
    ----------
    table : RigidBodyTable
        The robot.

    Notes
    -----
    Same method names as ``rfpt.robots.PinocchioModel`` (``inverse_dynamics``,
    ``forward_dynamics``, ``mass_matrix``); friction is in the table (``rfpt.plants._rnea``).
    """

    def __init__(self, table: RigidBodyTable) -> None:
        self.table = table
        self.n_joints = table.n_joints
        self.joint_names = list(table.joint_names)
        self.damping = table.damping
        # a writable private copy: the table's own data is read-only, a second array type to
        # numba, which would compile crba_into and its callees once more for it
        self._data = np.array(table.data, dtype=float)
        self._work = np.zeros(work_size(self.n_joints))

    def _vec(self, name: str, v: Any) -> np.ndarray:
        return np.ascontiguousarray(finite_array(name, v, shape=(self.n_joints,)))

    def inverse_dynamics(self, q: Any, dq: Any, ddq: Any,
                         out: np.ndarray | None = None) -> np.ndarray:
        """Torques [N m or N] of ``rfpt.plants._rnea``'s equation (``rnea_into``)."""
        tau = np.empty(self.n_joints) if out is None else out
        rnea_into(self._data, self._vec("q", q), self._vec("dq", dq), self._vec("ddq", ddq),
                  tau, self._work)
        return tau

    def forward_dynamics(self, q: Any, dq: Any, tau: Any,
                         out: np.ndarray | None = None) -> np.ndarray:
        """Accelerations of the same equation for the torques ``tau``
        (``forward_dynamics_into``)."""
        ddq = np.empty(self.n_joints) if out is None else out
        forward_dynamics_into(self._data, self._vec("q", q), self._vec("dq", dq),
                              self._vec("tau", tau), ddq, self._work)
        return ddq

    def mass_matrix(self, q: Any) -> np.ndarray:
        """Joint-space inertia matrix ``H(q)`` with the armature (``crba_into``)."""
        h = np.zeros((self.n_joints, self.n_joints))
        crba_into(self._data, self._vec("q", q), h, self._work)
        return h
