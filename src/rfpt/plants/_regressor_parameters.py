"""The dynamic parameters of a rigid-body table as one vector ``pi``, the parameters its
joint-torque regressor (``rfpt.plants._regressor``) is linear in: per body ``j`` (the body
joint ``j`` carries, in joint ``j``'s frame), Pinocchio's ordering
(``pinocchio.Inertia.toDynamicParameters``): ``m``, ``m c_x, m c_y, m c_z`` (first moment),
``I_xx, I_xy, I_yy, I_xz, I_yz, I_zz`` of the rotational inertia about the joint frame's
*origin*, ``I_o = I_c + m (|c|^2 E - c c^T)``; then per joint ``i``: ``armature_i``,
``damping_i`` (viscous), ``coulomb_i``.  ``10 n + 3 n`` entries.
"""

from __future__ import annotations

import numpy as np

from .._layout import Layout
from ._rigid_body_table import RigidBodyTable

__all__ = ["BODY_PARAMETERS", "INERTIA_ORDER", "JOINT_PARAMETERS", "REGRESSOR_BODY",
           "REGRESSOR_JOINT", "n_parameters", "parameter_names", "parameter_vector",
           "table_with_parameters"]

REGRESSOR_BODY = Layout(("mass", 1), ("first_moment", 3), ("inertia", 6))
"""One body's dynamic parameters (Pinocchio's order): ``m`` [kg], ``m c`` [kg m], the
rotational inertia about the joint frame's origin ``xx xy yy xz yz zz`` [kg m^2]."""
REGRESSOR_JOINT = Layout(("armature", 1), ("damping", 1), ("coulomb", 1))
"""One joint's parameters after the ``n`` body blocks: armature, viscous and Coulomb friction."""
BODY_PARAMETERS = REGRESSOR_BODY.size
JOINT_PARAMETERS = REGRESSOR_JOINT.size
INERTIA_ORDER = ("xx", "xy", "yy", "xz", "yz", "zz")
"""The order of the six inertia entries (Pinocchio's, not the table's ``xx xy xz yy yz zz``)."""


def n_parameters(n: int) -> int:
    """Entries of the parameter vector of ``n`` joints."""
    return n * (BODY_PARAMETERS + JOINT_PARAMETERS)


def parameter_names(table: RigidBodyTable) -> list[str]:
    """Names of the entries of the parameter vector (``link.m``, ``link.mc_x``, ...,
    ``link.I_zz``, then ``joint.armature``, ``joint.damping``, ``joint.coulomb``)."""
    names = []
    for link in table.link_names:
        names += [f"{link}.m", f"{link}.mc_x", f"{link}.mc_y", f"{link}.mc_z"]
        names += [f"{link}.I_{k}" for k in INERTIA_ORDER]
    for joint in table.joint_names:
        names += [f"{joint}.{k}" for k in REGRESSOR_JOINT.fields]
    return names


def parameter_vector(table: RigidBodyTable) -> np.ndarray:
    """The table's own parameters ``pi`` (module docstring): ``Y(q, dq, dq, ddq) pi`` is its
    RNEA."""
    n = table.n_joints
    pi = np.zeros(n_parameters(n))
    for j, (m, c, ic) in enumerate(zip(table.masses, table.coms, table.inertias, strict=True)):
        io = ic + m * (float(c @ c) * np.eye(3) - np.outer(c, c))
        b = j * BODY_PARAMETERS
        pi[b] = m
        pi[b + 1:b + 4] = m * c
        pi[b + 4:b + 10] = [io[0, 0], io[0, 1], io[1, 1], io[0, 2], io[1, 2], io[2, 2]]
    b = n * BODY_PARAMETERS
    pi[b::JOINT_PARAMETERS] = table.armature
    pi[b + 1::JOINT_PARAMETERS] = table.damping
    pi[b + 2::JOINT_PARAMETERS] = table.coulomb
    return pi


def table_with_parameters(table: RigidBodyTable, pi: np.ndarray,
                          field: str = "parameters") -> RigidBodyTable:
    """The table with the dynamic parameters ``pi`` (its geometry kept): the inverse of
    ``parameter_vector`` for a physically consistent ``pi`` (mass > 0 where the first moment
    is not 0).

    Raises
    ------
    ConfigError
        A body whose parameters are not a rigid body (one line naming it).
    """
    from .._validate import ConfigError, finite_array

    n = table.n_joints
    pi = finite_array(field, pi, shape=(n_parameters(n),))
    masses, coms, inertias = [], [], []
    for j in range(n):
        b = j * BODY_PARAMETERS
        m = float(pi[b])
        h = pi[b + 1:b + 4]
        xx, xy, yy, xz, yz, zz = pi[b + 4:b + 10]
        io = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        if m > 0.0:
            c = h / m
        elif np.all(h == 0.0):
            c = np.zeros(3)
        else:
            raise ConfigError(f"{field}[{b}]", f"a mass > 0 for body {table.link_names[j]!r} "
                              "(its first moment is not 0) [kg]", m)
        masses.append(m)
        coms.append(c)
        inertias.append(io - m * (float(c @ c) * np.eye(3) - np.outer(c, c)))
    b = n * BODY_PARAMETERS
    return RigidBodyTable.from_arrays(
        types=list(table.types), parents=list(table.parents), axes=table.axes,
        rotations=table.rotations, translations=table.translations,
        masses=np.array(masses), coms=np.array(coms), inertias=np.array(inertias),
        armature=pi[b::JOINT_PARAMETERS], damping=pi[b + 1::JOINT_PARAMETERS],
        coulomb=pi[b + 2::JOINT_PARAMETERS], coulomb_velocity=table.coulomb_velocity,
        gravity=table.gravity, joint_names=table.joint_names, link_names=table.link_names,
        frames=table.frames, field=field)
