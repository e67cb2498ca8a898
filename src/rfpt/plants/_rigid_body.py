"""The rigid-body model of a robot as data: a flat table, and compiled RNEA, CRBA and forward
dynamics over it (docs/robots.md, "The rigid-body table").

The table's public names are importable from here; each lives in the module named after what
it holds (the compiled code imports from those):

* ``rfpt.plants._rigid_body_layout``: the joint types, the layouts ``TABLE_HEAD`` and
  ``TABLE_JOINT`` of the packed table (what it holds, its conventions) and of the scratch;
* ``rfpt.plants._rigid_body_table``: ``RigidBodyTable`` (the table as data) and its
  perturbations;
* ``rfpt.plants._rnea``: the compiled inverse dynamics (RNEA) and the equation it computes;
* ``rfpt.plants._crba``: the compiled joint-space inertia matrix (CRBA) and forward dynamics;
* ``rfpt.plants._rigid_body_model``: ``RigidBodyModel``, those compiled functions behind a
  robot model's methods;
* ``rfpt.plants._rigid_body_pinocchio``: ``table_from_pinocchio`` and
  ``pinocchio_configuration``;
* ``rfpt.plants._rk4_stiffness`` (not re-exported here): the RK4 sub-step rule of a table
  plant.
"""

from __future__ import annotations

from ._crba import crba_into, forward_dynamics_batch, forward_dynamics_into, mass_matrix_batch
from ._rigid_body_layout import (
    JOINT_CONTINUOUS,
    JOINT_PRISMATIC,
    JOINT_REVOLUTE,
    JOINT_TYPES,
    MAX_TABLE_JOINTS,
    TABLE_HEAD,
    TABLE_JOINT,
    WORK_JOINT,
    table_size,
    work_size,
)
from ._rigid_body_model import RigidBodyModel
from ._rigid_body_pinocchio import pinocchio_configuration, table_from_pinocchio, table_of_model
from ._rigid_body_table import RigidBodyTable
from ._rnea import coulomb_shape, rnea_batch, rnea_into

__all__ = [
    "JOINT_CONTINUOUS",
    "JOINT_PRISMATIC",
    "JOINT_REVOLUTE",
    "JOINT_TYPES",
    "MAX_TABLE_JOINTS",
    "TABLE_HEAD",
    "TABLE_JOINT",
    "WORK_JOINT",
    "RigidBodyModel",
    "RigidBodyTable",
    "coulomb_shape",
    "crba_into",
    "forward_dynamics_batch",
    "forward_dynamics_into",
    "mass_matrix_batch",
    "pinocchio_configuration",
    "rnea_batch",
    "rnea_into",
    "table_from_pinocchio",
    "table_of_model",
    "table_size",
    "work_size",
]
