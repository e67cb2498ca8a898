"""The rigid-body table's layout: joint types, the packed entries of the table and of the
compiled functions' scratch (docs/robots.md, "The rigid-body table").

A ``RigidBodyTable`` holds a serial or branched robot of revolute, continuous and prismatic
joints as one flat float64 array (layouts ``TABLE_HEAD`` and ``TABLE_JOINT``), so that numba
code (and the C99 ``firmware/src/rfpt_rnea.c``, which reads the same array) needs nothing else:

* ``n_joints``, ``gravity`` [m/s^2] (world frame);
* per joint ``i`` (parents before children): ``type`` (``JOINT_REVOLUTE``,
  ``JOINT_PRISMATIC``, ``JOINT_CONTINUOUS``), ``parent`` (index of the parent joint, -1: the
  world), ``axis`` (unit vector, joint frame), the joint placement in the parent joint's frame
  (``rotation`` row-major, ``translation`` [m]), the inertia of the body the joint carries in
  the joint frame (``mass`` [kg], ``com`` [m], ``inertia`` [kg m^2] about the centre of mass:
  ``ixx ixy ixz iyy iyz izz``), ``armature`` [kg m^2 or kg], ``damping`` (viscous friction
  [N m s/rad or N s/m]), ``coulomb`` (Coulomb friction [N m or N]) and ``coulomb_velocity``
  (its smoothing velocity [rad/s or m/s]).

Conventions.  Joint ``i``'s frame sits at ``X_parent(i) * placement(i) * motion(q_i)``:
``motion`` is the rotation by ``q_i`` about ``axis`` (revolute, continuous) or the translation
by ``q_i`` along it (prismatic).  A continuous joint is a revolute joint without limits; its
coordinate is the angle (Pinocchio's ``JointModelRUB*`` holds ``cos q, sin q`` instead:
``pinocchio_configuration`` converts).  This is Pinocchio's convention, and a table made by
``table_from_pinocchio`` reproduces ``pinocchio.rnea`` / ``pinocchio.aba``.
"""

from __future__ import annotations

from .._layout import Layout

__all__ = ["COMPOSITE", "JOINT_CONTINUOUS", "JOINT_PRISMATIC", "JOINT_REVOLUTE", "JOINT_TYPES",
           "MAX_TABLE_JOINTS", "TABLE_HEAD", "TABLE_JOINT", "WORK_JOINT", "table_size",
           "work_size"]

JOINT_REVOLUTE = 0
"""Rotation about ``axis`` by ``q`` [rad] (URDF ``revolute``)."""
JOINT_PRISMATIC = 1
"""Translation along ``axis`` by ``q`` [m] (URDF ``prismatic``)."""
JOINT_CONTINUOUS = 2
"""Rotation without limits (URDF ``continuous``); the coordinate is the angle [rad]."""
JOINT_TYPES = {"revolute": JOINT_REVOLUTE, "prismatic": JOINT_PRISMATIC,
               "continuous": JOINT_CONTINUOUS}
"""The joint types of the table by URDF name; the C side (``rfpt_rnea.h``) has the same codes."""

MAX_TABLE_JOINTS = 64
"""Most joints of a table in Python (the C side has its compile-time RFPT_RNEA_MAX_JOINTS)."""

TABLE_HEAD = Layout(("n_joints", 1), ("gravity", 3))
"""The table's first entries: joint count, gravity [m/s^2] in the world frame."""
TABLE_JOINT = Layout(("type", 1), ("parent", 1), ("axis", 3), ("rotation", 9),
                     ("translation", 3), ("mass", 1), ("com", 3), ("inertia", 6),
                     ("armature", 1), ("damping", 1), ("coulomb", 1), ("coulomb_velocity", 1))
"""One joint's entries, repeated ``n_joints`` times after ``TABLE_HEAD`` (module docstring)."""
WORK_JOINT = Layout(("rotation", 9), ("translation", 3), ("omega", 3), ("velocity", 3),
                    ("alpha", 3), ("accel", 3), ("moment", 3), ("force", 3))
"""Scratch of one joint in the RNEA: its placement times motion (rotation, translation), its
spatial velocity and acceleration, and the spatial force it transmits (joint frame)."""
COMPOSITE = 10
"""Scratch of one joint in the CRBA: composite mass, first moment, inertia about the origin."""

HW = TABLE_HEAD.size
JW = TABLE_JOINT.size
WW = WORK_JOINT.size
(H_N, H_G) = TABLE_HEAD.offsets("n_joints", "gravity")
(J_TYPE, J_PARENT, J_AXIS, J_ROT, J_POS, J_MASS, J_COM, J_INERTIA, J_ARMATURE, J_DAMPING,
 J_COULOMB, J_COULOMB_V) = TABLE_JOINT.offsets(
    "type", "parent", "axis", "rotation", "translation", "mass", "com", "inertia", "armature",
    "damping", "coulomb", "coulomb_velocity")
(W_ROT, W_POS, W_OMEGA, W_VEL, W_ALPHA, W_ACC, W_MOMENT, W_FORCE) = WORK_JOINT.offsets(
    "rotation", "translation", "omega", "velocity", "alpha", "accel", "moment", "force")


def table_size(n: int) -> int:
    """Entries of a table of ``n`` joints."""
    return HW + n * JW


def work_size(n: int) -> int:
    """Entries of the scratch array of the compiled functions for ``n`` joints."""
    return n * (WW + COMPOSITE + n + 2)
