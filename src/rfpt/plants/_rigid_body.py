"""The rigid-body model of a robot as data: a flat table, and compiled RNEA, CRBA and forward
dynamics over it (docs/robots.md, "The rigid-body table").

Every name of the table is importable from here; each lives in the module named after what it
holds:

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
* ``rfpt.plants._rk4_stiffness``: the RK4 sub-step rule of a table plant.
"""

from __future__ import annotations

from ._crba import (  # noqa: F401
    _crba_placed,
    crba_into,
    forward_dynamics_batch,
    forward_dynamics_into,
    mass_matrix_batch,
)
from ._rigid_body_layout import (  # noqa: F401
    COMPOSITE,
    H_G,
    H_N,
    HW,
    J_ARMATURE,
    J_AXIS,
    J_COM,
    J_COULOMB,
    J_COULOMB_V,
    J_DAMPING,
    J_INERTIA,
    J_MASS,
    J_PARENT,
    J_POS,
    J_ROT,
    J_TYPE,
    JOINT_CONTINUOUS,
    JOINT_PRISMATIC,
    JOINT_REVOLUTE,
    JOINT_TYPES,
    JW,
    MAX_TABLE_JOINTS,
    TABLE_HEAD,
    TABLE_JOINT,
    W_ACC,
    W_ALPHA,
    W_FORCE,
    W_MOMENT,
    W_OMEGA,
    W_POS,
    W_ROT,
    W_VEL,
    WORK_JOINT,
    WW,
    table_size,
    work_size,
)
from ._rigid_body_model import (  # noqa: F401
    RigidBodyModel,
)
from ._rigid_body_pinocchio import (  # noqa: F401
    _axis_of,
    _pin_body_type,
    pinocchio_configuration,
    table_from_pinocchio,
    table_of_model,
)
from ._rigid_body_table import (  # noqa: F401
    RigidBodyTable,
    _combine,
    _consistent,
    _inertia_value,
    _mat3,
    _sym6,
)
from ._rk4_stiffness import (  # noqa: F401
    RK4_REAL_AXIS_BOUND,
    RK4_STIFFNESS_MARGIN,
    Rk4Stiffness,
    _damping_matrix,
    damping_rate,
    rk4_stiffness,
    rk4_substeps_for_rate,
)
from ._rnea import (  # noqa: F401
    _place,
    _rnea_placed,
    coulomb_shape,
    rnea_batch,
    rnea_into,
)

__all__ = [
    "JOINT_CONTINUOUS",
    "JOINT_PRISMATIC",
    "JOINT_REVOLUTE",
    "JOINT_TYPES",
    "MAX_TABLE_JOINTS",
    "RK4_REAL_AXIS_BOUND",
    "RK4_STIFFNESS_MARGIN",
    "TABLE_HEAD",
    "TABLE_JOINT",
    "RigidBodyModel",
    "RigidBodyTable",
    "Rk4Stiffness",
    "coulomb_shape",
    "crba_into",
    "damping_rate",
    "forward_dynamics_batch",
    "forward_dynamics_into",
    "mass_matrix_batch",
    "pinocchio_configuration",
    "rk4_stiffness",
    "rk4_substeps_for_rate",
    "rnea_batch",
    "rnea_into",
    "table_from_pinocchio",
    "table_of_model",
    "work_size",
]
