"""The rigid-body model of a robot as data: a flat table, and compiled RNEA, CRBA and forward
dynamics over it (docs/robots.md, "The rigid-body table").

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

The inverse dynamics (RNEA, Featherstone's recursive Newton-Euler algorithm, local frames)::

    tau = M(q) ddq + C(q, dq) dq + g(q)                          (rigid bodies, gravity)
        + armature * ddq                                         (rotor inertia)
        + damping * dq + coulomb * phi(dq, coulomb_velocity)     (joint friction)

    phi(v, v_c) = v / sqrt(v^2 + v_c^2)     (v_c > 0: a smoothed sign)
    phi(v, 0)   = sign(v)                   (sign(0) = 0)

The first two lines are ``pinocchio.rnea`` (which adds the armature and ignores friction); the
friction line is this table's own (Pinocchio reads ``<dynamics damping friction>`` into
``model.damping`` / ``model.friction`` and applies neither).  The forward dynamics solve the
same equation for ``ddq``: ``ddq = H(q)^-1 (tau - RNEA(q, dq, 0))`` with ``H`` the joint-space
inertia matrix (CRBA, armature on its diagonal) and a Cholesky factorization.

Every compiled function works in caller-owned arrays: ``work`` of ``work_size(n)`` entries is
the scratch, allocated once (no allocation per call).

Perturbations (``RigidBodyTable.perturbed``) act on the table, in order, each a dict:

``{"link": NAME, "mass_scale": s}``
    the body's mass times ``s > 0`` (its rotational inertia with it: same shape, heavier);
``{"link": NAME, "inertia_scale": s}``
    the body's rotational inertia about its centre of mass times ``s > 0``;
``{"link": NAME, "inertia": I}``
    the body's rotational inertia about its centre of mass set to ``I`` [kg m^2] (3 principal
    values, the 6 values ``ixx ixy ixz iyy iyz izz`` or a 3 x 3 matrix, link frame);
``{"link": NAME, "com_shift": [dx, dy, dz]}``
    the body's centre of mass moved by the vector [m] (joint frame), its inertia about the
    centre of mass kept;
``{"link": NAME, "payload": {"mass": m, "com": [x, y, z], "inertia": I}}``
    a rigid body fixed to the link (any link moving with a joint, also one fixed to a body:
    ``tool0``), centre of mass [m] in that link's frame, inertia as for ``inertia``;
``{"joint": NAME, "damping": d, "coulomb": f, "coulomb_velocity": v, "armature": a}``
    any of the joint's friction values / armature set (>= 0).

``link`` names for the first four are the bodies the joints carry (``link_names``; links fixed
to a body are merged into it, as Pinocchio does).  A perturbed body must stay physically
consistent: mass > 0, rotational inertia symmetric with eigenvalues > 0 each at most the sum of
the other two; otherwise a one-line error names the perturbation and the link.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit

from .._layout import Layout
from .._trig import sincos
from .._validate import ConfigError, finite_array, mapping, number, sequence, string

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
    "work_size",
]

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

RK4_REAL_AXIS_BOUND = 2.785
"""Classical RK4 is stable on the negative real axis for ``h * lambda <= 2.785`` (the real root
of ``|1 + z + z^2/2 + z^3/6 + z^4/24| = 1``, -2.7853)."""
RK4_STIFFNESS_MARGIN = 0.8
"""Share of ``RK4_REAL_AXIS_BOUND`` the sub-step rule keeps ``h * max eig(H^-1 D)`` under."""


def table_size(n: int) -> int:
    """Entries of a table of ``n`` joints."""
    return HW + n * JW


def work_size(n: int) -> int:
    """Entries of the scratch array of the compiled functions for ``n`` joints."""
    return n * (WW + COMPOSITE + n + 2)


# ---- compiled kernels --------------------------------------------------------------------


@njit(cache=True, error_model="numpy", inline="always")
def coulomb_shape(v: float, v_c: float) -> float:
    """``phi(v, v_c)`` of the module docstring: ``v / sqrt(v^2 + v_c^2)``, ``sign(v)`` for
    ``v_c = 0`` (0 at ``v = 0``)."""
    if v_c > 0.0:
        return v / math.sqrt(v * v + v_c * v_c)
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@njit(cache=True, error_model="numpy")
def _place(table, q, work):  # pragma: no cover - compiled
    """Each joint's frame in its parent's: ``R = E R_axis(q)`` (revolute, continuous) or
    ``p = r + E axis q`` (prismatic), ``E, r`` the placement; into ``work``."""
    n = int(table[H_N])
    for i in range(n):
        b = HW + i * JW
        w = i * WW
        ax = table[b + J_AXIS]
        ay = table[b + J_AXIS + 1]
        az = table[b + J_AXIS + 2]
        e00 = table[b + J_ROT]
        e01 = table[b + J_ROT + 1]
        e02 = table[b + J_ROT + 2]
        e10 = table[b + J_ROT + 3]
        e11 = table[b + J_ROT + 4]
        e12 = table[b + J_ROT + 5]
        e20 = table[b + J_ROT + 6]
        e21 = table[b + J_ROT + 7]
        e22 = table[b + J_ROT + 8]
        if int(table[b + J_TYPE]) == JOINT_PRISMATIC:
            d = q[i]
            dx = ax * d
            dy = ay * d
            dz = az * d
            work[w + W_ROT] = e00
            work[w + W_ROT + 1] = e01
            work[w + W_ROT + 2] = e02
            work[w + W_ROT + 3] = e10
            work[w + W_ROT + 4] = e11
            work[w + W_ROT + 5] = e12
            work[w + W_ROT + 6] = e20
            work[w + W_ROT + 7] = e21
            work[w + W_ROT + 8] = e22
            work[w + W_POS] = table[b + J_POS] + (e00 * dx + e01 * dy + e02 * dz)
            work[w + W_POS + 1] = table[b + J_POS + 1] + (e10 * dx + e11 * dy + e12 * dz)
            work[w + W_POS + 2] = table[b + J_POS + 2] + (e20 * dx + e21 * dy + e22 * dz)
        else:
            s, c = sincos(q[i])
            t = 1.0 - c
            # Rodrigues: R_axis = c E + s [a]x + (1 - c) a a^T
            r00 = c + t * ax * ax
            r01 = t * ax * ay - s * az
            r02 = t * ax * az + s * ay
            r10 = t * ay * ax + s * az
            r11 = c + t * ay * ay
            r12 = t * ay * az - s * ax
            r20 = t * az * ax - s * ay
            r21 = t * az * ay + s * ax
            r22 = c + t * az * az
            work[w + W_ROT] = e00 * r00 + e01 * r10 + e02 * r20
            work[w + W_ROT + 1] = e00 * r01 + e01 * r11 + e02 * r21
            work[w + W_ROT + 2] = e00 * r02 + e01 * r12 + e02 * r22
            work[w + W_ROT + 3] = e10 * r00 + e11 * r10 + e12 * r20
            work[w + W_ROT + 4] = e10 * r01 + e11 * r11 + e12 * r21
            work[w + W_ROT + 5] = e10 * r02 + e11 * r12 + e12 * r22
            work[w + W_ROT + 6] = e20 * r00 + e21 * r10 + e22 * r20
            work[w + W_ROT + 7] = e20 * r01 + e21 * r11 + e22 * r21
            work[w + W_ROT + 8] = e20 * r02 + e21 * r12 + e22 * r22
            work[w + W_POS] = table[b + J_POS]
            work[w + W_POS + 1] = table[b + J_POS + 1]
            work[w + W_POS + 2] = table[b + J_POS + 2]


@njit(cache=True, error_model="numpy")
def _rnea_placed(table, dq, ddq, tau, work):  # pragma: no cover - compiled
    """RNEA after ``_place``: forward pass (velocities, accelerations, body forces), backward
    pass (joint torques, forces to the parents), then armature and friction."""
    n = int(table[H_N])
    for i in range(n):
        b = HW + i * JW
        w = i * WW
        par = int(table[b + J_PARENT])
        r00 = work[w + W_ROT]
        r01 = work[w + W_ROT + 1]
        r02 = work[w + W_ROT + 2]
        r10 = work[w + W_ROT + 3]
        r11 = work[w + W_ROT + 4]
        r12 = work[w + W_ROT + 5]
        r20 = work[w + W_ROT + 6]
        r21 = work[w + W_ROT + 7]
        r22 = work[w + W_ROT + 8]
        px = work[w + W_POS]
        py = work[w + W_POS + 1]
        pz = work[w + W_POS + 2]
        if par < 0:  # the world: at rest, accelerating upwards against gravity
            wpx = 0.0
            wpy = 0.0
            wpz = 0.0
            vpx = 0.0
            vpy = 0.0
            vpz = 0.0
            lpx = 0.0
            lpy = 0.0
            lpz = 0.0
            apx = -table[H_G]
            apy = -table[H_G + 1]
            apz = -table[H_G + 2]
        else:
            u = par * WW
            wpx = work[u + W_OMEGA]
            wpy = work[u + W_OMEGA + 1]
            wpz = work[u + W_OMEGA + 2]
            vpx = work[u + W_VEL]
            vpy = work[u + W_VEL + 1]
            vpz = work[u + W_VEL + 2]
            lpx = work[u + W_ALPHA]
            lpy = work[u + W_ALPHA + 1]
            lpz = work[u + W_ALPHA + 2]
            apx = work[u + W_ACC]
            apy = work[u + W_ACC + 1]
            apz = work[u + W_ACC + 2]
        # the parent's motion at this joint's origin, in this joint's frame: R^T (v + w x p)
        tx = vpx + (wpy * pz - wpz * py)
        ty = vpy + (wpz * px - wpx * pz)
        tz = vpz + (wpx * py - wpy * px)
        wx = r00 * wpx + r10 * wpy + r20 * wpz
        wy = r01 * wpx + r11 * wpy + r21 * wpz
        wz = r02 * wpx + r12 * wpy + r22 * wpz
        vx = r00 * tx + r10 * ty + r20 * tz
        vy = r01 * tx + r11 * ty + r21 * tz
        vz = r02 * tx + r12 * ty + r22 * tz
        tx = apx + (lpy * pz - lpz * py)
        ty = apy + (lpz * px - lpx * pz)
        tz = apz + (lpx * py - lpy * px)
        lx = r00 * lpx + r10 * lpy + r20 * lpz
        ly = r01 * lpx + r11 * lpy + r21 * lpz
        lz = r02 * lpx + r12 * lpy + r22 * lpz
        aax = r00 * tx + r10 * ty + r20 * tz
        aay = r01 * tx + r11 * ty + r21 * tz
        aaz = r02 * tx + r12 * ty + r22 * tz
        # plus the joint's own motion S dq, S ddq and the velocity product v x S dq
        ax = table[b + J_AXIS]
        ay = table[b + J_AXIS + 1]
        az = table[b + J_AXIS + 2]
        sx = ax * dq[i]
        sy = ay * dq[i]
        sz = az * dq[i]
        if int(table[b + J_TYPE]) == JOINT_PRISMATIC:
            vx = vx + sx
            vy = vy + sy
            vz = vz + sz
            aax = aax + ax * ddq[i] + (wy * sz - wz * sy)
            aay = aay + ay * ddq[i] + (wz * sx - wx * sz)
            aaz = aaz + az * ddq[i] + (wx * sy - wy * sx)
        else:
            wx = wx + sx
            wy = wy + sy
            wz = wz + sz
            lx = lx + ax * ddq[i] + (wy * sz - wz * sy)
            ly = ly + ay * ddq[i] + (wz * sx - wx * sz)
            lz = lz + az * ddq[i] + (wx * sy - wy * sx)
            aax = aax + (vy * sz - vz * sy)
            aay = aay + (vz * sx - vx * sz)
            aaz = aaz + (vx * sy - vy * sx)
        work[w + W_OMEGA] = wx
        work[w + W_OMEGA + 1] = wy
        work[w + W_OMEGA + 2] = wz
        work[w + W_VEL] = vx
        work[w + W_VEL + 1] = vy
        work[w + W_VEL + 2] = vz
        work[w + W_ALPHA] = lx
        work[w + W_ALPHA + 1] = ly
        work[w + W_ALPHA + 2] = lz
        work[w + W_ACC] = aax
        work[w + W_ACC + 1] = aay
        work[w + W_ACC + 2] = aaz
        # the body's force f = I a + v x* (I v), I: mass m, centre of mass c, I_c about it
        m = table[b + J_MASS]
        cx = table[b + J_COM]
        cy = table[b + J_COM + 1]
        cz = table[b + J_COM + 2]
        ixx = table[b + J_INERTIA]
        ixy = table[b + J_INERTIA + 1]
        ixz = table[b + J_INERTIA + 2]
        iyy = table[b + J_INERTIA + 3]
        iyz = table[b + J_INERTIA + 4]
        izz = table[b + J_INERTIA + 5]
        flx = m * (aax + (ly * cz - lz * cy))  # I a, linear: m (a + alpha x c)
        fly = m * (aay + (lz * cx - lx * cz))
        flz = m * (aaz + (lx * cy - ly * cx))
        fax = (ixx * lx + ixy * ly + ixz * lz) + (cy * flz - cz * fly)  # I_c alpha + c x f
        fay = (ixy * lx + iyy * ly + iyz * lz) + (cz * flx - cx * flz)
        faz = (ixz * lx + iyz * ly + izz * lz) + (cx * fly - cy * flx)
        hlx = m * (vx + (wy * cz - wz * cy))  # I v: momentum h, angular momentum k
        hly = m * (vy + (wz * cx - wx * cz))
        hlz = m * (vz + (wx * cy - wy * cx))
        hax = (ixx * wx + ixy * wy + ixz * wz) + (cy * hlz - cz * hly)
        hay = (ixy * wx + iyy * wy + iyz * wz) + (cz * hlx - cx * hlz)
        haz = (ixz * wx + iyz * wy + izz * wz) + (cx * hly - cy * hlx)
        # v x* (k, h) = (w x k + v x h, w x h)
        work[w + W_MOMENT] = fax + ((wy * haz - wz * hay) + (vy * hlz - vz * hly))
        work[w + W_MOMENT + 1] = fay + ((wz * hax - wx * haz) + (vz * hlx - vx * hlz))
        work[w + W_MOMENT + 2] = faz + ((wx * hay - wy * hax) + (vx * hly - vy * hlx))
        work[w + W_FORCE] = flx + (wy * hlz - wz * hly)
        work[w + W_FORCE + 1] = fly + (wz * hlx - wx * hlz)
        work[w + W_FORCE + 2] = flz + (wx * hly - wy * hlx)
    for i in range(n - 1, -1, -1):
        b = HW + i * JW
        w = i * WW
        ax = table[b + J_AXIS]
        ay = table[b + J_AXIS + 1]
        az = table[b + J_AXIS + 2]
        nx = work[w + W_MOMENT]
        ny = work[w + W_MOMENT + 1]
        nz = work[w + W_MOMENT + 2]
        fx = work[w + W_FORCE]
        fy = work[w + W_FORCE + 1]
        fz = work[w + W_FORCE + 2]
        if int(table[b + J_TYPE]) == JOINT_PRISMATIC:
            t = ax * fx + ay * fy + az * fz
        else:
            t = ax * nx + ay * ny + az * nz
        t = t + table[b + J_ARMATURE] * ddq[i]
        t = t + table[b + J_DAMPING] * dq[i]
        t = t + table[b + J_COULOMB] * coulomb_shape(dq[i], table[b + J_COULOMB_V])
        tau[i] = t
        par = int(table[b + J_PARENT])
        if par >= 0:
            r00 = work[w + W_ROT]
            r01 = work[w + W_ROT + 1]
            r02 = work[w + W_ROT + 2]
            r10 = work[w + W_ROT + 3]
            r11 = work[w + W_ROT + 4]
            r12 = work[w + W_ROT + 5]
            r20 = work[w + W_ROT + 6]
            r21 = work[w + W_ROT + 7]
            r22 = work[w + W_ROT + 8]
            px = work[w + W_POS]
            py = work[w + W_POS + 1]
            pz = work[w + W_POS + 2]
            gx = r00 * fx + r01 * fy + r02 * fz  # R f
            gy = r10 * fx + r11 * fy + r12 * fz
            gz = r20 * fx + r21 * fy + r22 * fz
            u = par * WW
            work[u + W_MOMENT] += (r00 * nx + r01 * ny + r02 * nz) + (py * gz - pz * gy)
            work[u + W_MOMENT + 1] += (r10 * nx + r11 * ny + r12 * nz) + (pz * gx - px * gz)
            work[u + W_MOMENT + 2] += (r20 * nx + r21 * ny + r22 * nz) + (px * gy - py * gx)
            work[u + W_FORCE] += gx
            work[u + W_FORCE + 1] += gy
            work[u + W_FORCE + 2] += gz


@njit(cache=True, error_model="numpy")
def rnea_into(table, q, dq, ddq, tau, work):  # pragma: no cover - compiled
    """Inverse dynamics (module docstring) into ``tau`` [N m or N].

    Parameters
    ----------
    table : ndarray
        A packed table (``RigidBodyTable.data``).
    q, dq, ddq : ndarray
        Joint positions [rad or m], velocities, accelerations (``n_joints`` each).
    tau : ndarray
        Output, ``n_joints`` entries.
    work : ndarray
        Scratch of ``work_size(n_joints)`` entries.
    """
    _place(table, q, work)
    _rnea_placed(table, dq, ddq, tau, work)


@njit(cache=True, error_model="numpy")
def _crba_placed(table, work, hm, ldh):  # pragma: no cover - compiled
    """CRBA after ``_place``: the joint-space inertia matrix (armature on the diagonal) into
    ``hm[i * ldh + j]``; the composite bodies go to the CRBA section of ``work``."""
    n = int(table[H_N])
    cb = n * WW
    for i in range(n):  # entries of joints on different branches stay 0
        for j in range(n):
            hm[i * ldh + j] = 0.0
    for i in range(n):
        b = HW + i * JW
        k = cb + i * COMPOSITE
        m = table[b + J_MASS]
        cx = table[b + J_COM]
        cy = table[b + J_COM + 1]
        cz = table[b + J_COM + 2]
        cc = cx * cx + cy * cy + cz * cz
        work[k] = m  # mass, first moment m c, inertia about the origin I_c + m (|c|^2 E - c c^T)
        work[k + 1] = m * cx
        work[k + 2] = m * cy
        work[k + 3] = m * cz
        work[k + 4] = table[b + J_INERTIA] + m * (cc - cx * cx)
        work[k + 5] = table[b + J_INERTIA + 1] - m * (cx * cy)
        work[k + 6] = table[b + J_INERTIA + 2] - m * (cx * cz)
        work[k + 7] = table[b + J_INERTIA + 3] + m * (cc - cy * cy)
        work[k + 8] = table[b + J_INERTIA + 4] - m * (cy * cz)
        work[k + 9] = table[b + J_INERTIA + 5] + m * (cc - cz * cz)
    for i in range(n - 1, -1, -1):
        b = HW + i * JW
        k = cb + i * COMPOSITE
        m = work[k]
        hx = work[k + 1]
        hy = work[k + 2]
        hz = work[k + 3]
        ixx = work[k + 4]
        ixy = work[k + 5]
        ixz = work[k + 6]
        iyy = work[k + 7]
        iyz = work[k + 8]
        izz = work[k + 9]
        ax = table[b + J_AXIS]
        ay = table[b + J_AXIS + 1]
        az = table[b + J_AXIS + 2]
        # F = I S: revolute S = (a, 0): (I_o a, a x h); prismatic S = (0, a): (h x a, m a)
        if int(table[b + J_TYPE]) == JOINT_PRISMATIC:
            nx = hy * az - hz * ay
            ny = hz * ax - hx * az
            nz = hx * ay - hy * ax
            fx = m * ax
            fy = m * ay
            fz = m * az
            hm[i * ldh + i] = (ax * fx + ay * fy + az * fz) + table[b + J_ARMATURE]
        else:
            nx = ixx * ax + ixy * ay + ixz * az
            ny = ixy * ax + iyy * ay + iyz * az
            nz = ixz * ax + iyz * ay + izz * az
            fx = ay * hz - az * hy
            fy = az * hx - ax * hz
            fz = ax * hy - ay * hx
            hm[i * ldh + i] = (ax * nx + ay * ny + az * nz) + table[b + J_ARMATURE]
        j = i
        par = int(table[b + J_PARENT])
        while par >= 0:  # F to each ancestor's frame: H[i, j] = S_j^T F
            w = j * WW
            r00 = work[w + W_ROT]
            r01 = work[w + W_ROT + 1]
            r02 = work[w + W_ROT + 2]
            r10 = work[w + W_ROT + 3]
            r11 = work[w + W_ROT + 4]
            r12 = work[w + W_ROT + 5]
            r20 = work[w + W_ROT + 6]
            r21 = work[w + W_ROT + 7]
            r22 = work[w + W_ROT + 8]
            px = work[w + W_POS]
            py = work[w + W_POS + 1]
            pz = work[w + W_POS + 2]
            gx = r00 * fx + r01 * fy + r02 * fz
            gy = r10 * fx + r11 * fy + r12 * fz
            gz = r20 * fx + r21 * fy + r22 * fz
            ex = (r00 * nx + r01 * ny + r02 * nz) + (py * gz - pz * gy)
            ey = (r10 * nx + r11 * ny + r12 * nz) + (pz * gx - px * gz)
            ez = (r20 * nx + r21 * ny + r22 * nz) + (px * gy - py * gx)
            nx = ex
            ny = ey
            nz = ez
            fx = gx
            fy = gy
            fz = gz
            j = par
            bj = HW + j * JW
            if int(table[bj + J_TYPE]) == JOINT_PRISMATIC:
                v = table[bj + J_AXIS] * fx + table[bj + J_AXIS + 1] * fy \
                    + table[bj + J_AXIS + 2] * fz
            else:
                v = table[bj + J_AXIS] * nx + table[bj + J_AXIS + 1] * ny \
                    + table[bj + J_AXIS + 2] * nz
            hm[i * ldh + j] = v
            hm[j * ldh + i] = v
            par = int(table[bj + J_PARENT])
        par = int(table[b + J_PARENT])
        if par >= 0:  # the composite body into the parent's (frame of the parent)
            w = i * WW
            r00 = work[w + W_ROT]
            r01 = work[w + W_ROT + 1]
            r02 = work[w + W_ROT + 2]
            r10 = work[w + W_ROT + 3]
            r11 = work[w + W_ROT + 4]
            r12 = work[w + W_ROT + 5]
            r20 = work[w + W_ROT + 6]
            r21 = work[w + W_ROT + 7]
            r22 = work[w + W_ROT + 8]
            px = work[w + W_POS]
            py = work[w + W_POS + 1]
            pz = work[w + W_POS + 2]
            gx = r00 * hx + r01 * hy + r02 * hz  # R h
            gy = r10 * hx + r11 * hy + r12 * hz
            gz = r20 * hx + r21 * hy + r22 * hz
            # R I R^T: T = R I, then T R^T (symmetric: six entries)
            t00 = r00 * ixx + r01 * ixy + r02 * ixz
            t01 = r00 * ixy + r01 * iyy + r02 * iyz
            t02 = r00 * ixz + r01 * iyz + r02 * izz
            t10 = r10 * ixx + r11 * ixy + r12 * ixz
            t11 = r10 * ixy + r11 * iyy + r12 * iyz
            t12 = r10 * ixz + r11 * iyz + r12 * izz
            t20 = r20 * ixx + r21 * ixy + r22 * ixz
            t21 = r20 * ixy + r21 * iyy + r22 * iyz
            t22 = r20 * ixz + r21 * iyz + r22 * izz
            jxx = t00 * r00 + t01 * r01 + t02 * r02
            jxy = t00 * r10 + t01 * r11 + t02 * r12
            jxz = t00 * r20 + t01 * r21 + t02 * r22
            jyy = t10 * r10 + t11 * r11 + t12 * r12
            jyz = t10 * r20 + t11 * r21 + t12 * r22
            jzz = t20 * r20 + t21 * r21 + t22 * r22
            # about the parent's origin: + m (|p|^2 E - p p^T) + 2 (p . h) E - p h^T - h p^T
            pp = px * px + py * py + pz * pz
            ph = px * gx + py * gy + pz * gz
            k = cb + par * COMPOSITE
            work[k] += m
            work[k + 1] += gx + m * px
            work[k + 2] += gy + m * py
            work[k + 3] += gz + m * pz
            work[k + 4] += jxx + m * (pp - px * px) + (2.0 * ph - 2.0 * (px * gx))
            work[k + 5] += jxy - m * (px * py) - (px * gy + gx * py)
            work[k + 6] += jxz - m * (px * pz) - (px * gz + gx * pz)
            work[k + 7] += jyy + m * (pp - py * py) + (2.0 * ph - 2.0 * (py * gy))
            work[k + 8] += jyz - m * (py * pz) - (py * gz + gy * pz)
            work[k + 9] += jzz + m * (pp - pz * pz) + (2.0 * ph - 2.0 * (pz * gz))


@njit(cache=True, error_model="numpy")
def crba_into(table, q, hm, work):  # pragma: no cover - compiled
    """Joint-space inertia matrix ``H(q)`` (armature on the diagonal) into the ``n x n`` array
    ``hm``; ``work`` as for ``rnea_into``."""
    _place(table, q, work)
    n = int(table[H_N])
    _crba_placed(table, work, hm.reshape(n * n), n)


@njit(cache=True, error_model="numpy")
def forward_dynamics_into(table, q, dq, tau, ddq, work):  # pragma: no cover - compiled
    """Forward dynamics into ``ddq``: ``H(q)^-1 (tau - RNEA(q, dq, 0))`` by CRBA and an in-place
    Cholesky factorization (module docstring); ``work`` as for ``rnea_into``.  A matrix that
    is not positive definite gives NaN accelerations."""
    n = int(table[H_N])
    base = n * (WW + COMPOSITE)
    zero = work[base + n * n:base + n * n + n]
    rhs = work[base + n * n + n:base + n * n + 2 * n]
    for i in range(n):
        zero[i] = 0.0
    _place(table, q, work)
    _rnea_placed(table, dq, zero, rhs, work)
    for i in range(n):
        rhs[i] = tau[i] - rhs[i]
    _crba_placed(table, work, work[base:base + n * n], n)
    h = work[base:base + n * n]
    for j in range(n):  # H = L L^T, L in the lower triangle, 1 / L_jj on the diagonal
        s = h[j * n + j]
        for k in range(j):
            s -= h[j * n + k] * h[j * n + k]
        if not s > 0.0:
            for i in range(n):
                ddq[i] = math.nan
            return
        d = 1.0 / math.sqrt(s)
        h[j * n + j] = d
        for i in range(j + 1, n):
            s = h[i * n + j]
            for k in range(j):
                s -= h[i * n + k] * h[j * n + k]
            h[i * n + j] = s * d
    for i in range(n):  # L y = rhs
        s = rhs[i]
        for k in range(i):
            s -= h[i * n + k] * ddq[k]
        ddq[i] = s * h[i * n + i]
    for i in range(n - 1, -1, -1):  # L^T ddq = y
        s = ddq[i]
        for k in range(i + 1, n):
            s -= h[k * n + i] * ddq[k]
        ddq[i] = s * h[i * n + i]


@njit(cache=True, error_model="numpy")
def rnea_batch(table, q, dq, ddq, tau, work):  # pragma: no cover - compiled
    """``rnea_into`` for each row of the ``(k, n)`` arrays ``q, dq, ddq`` into ``tau``."""
    for r in range(q.shape[0]):
        rnea_into(table, q[r], dq[r], ddq[r], tau[r], work)


@njit(cache=True, error_model="numpy")
def forward_dynamics_batch(table, q, dq, tau, ddq, work):  # pragma: no cover - compiled
    """``forward_dynamics_into`` for each row of the ``(k, n)`` arrays into ``ddq``."""
    for r in range(q.shape[0]):
        forward_dynamics_into(table, q[r], dq[r], tau[r], ddq[r], work)


@njit(cache=True, error_model="numpy")
def mass_matrix_batch(table, q, hm, work):  # pragma: no cover - compiled
    """``crba_into`` for each row of the ``(k, n)`` array ``q`` into ``hm`` (``(k, n, n)``)."""
    for r in range(q.shape[0]):
        crba_into(table, q[r], hm[r], work)


# ---- the table ---------------------------------------------------------------------------


def _sym6(m: np.ndarray) -> np.ndarray:
    return np.array([m[0, 0], m[0, 1], m[0, 2], m[1, 1], m[1, 2], m[2, 2]], dtype=float)


def _mat3(v: np.ndarray) -> np.ndarray:
    xx, xy, xz, yy, yz, zz = v
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]], dtype=float)


def _inertia_value(path: str, value: Any) -> np.ndarray:
    """A rotational inertia [kg m^2] given as 3 principal values, 6 values or a 3 x 3 matrix."""
    arr = np.asarray(value, dtype=float) if isinstance(value, list | tuple | np.ndarray) \
        else None
    if arr is None or arr.shape not in ((3,), (6,), (3, 3)) or not np.all(np.isfinite(arr)):
        raise ConfigError(path, "3 principal values, the 6 values ixx ixy ixz iyy iyz izz or a "
                          "3 x 3 matrix of finite numbers [kg m^2]", value)
    if arr.shape == (3,):
        return np.diag(arr)
    if arr.shape == (6,):
        return _mat3(arr)
    if not np.allclose(arr, arr.T, rtol=0.0, atol=1e-12 * max(1.0, np.max(np.abs(arr)))):
        raise ConfigError(path, "a symmetric 3 x 3 matrix [kg m^2]", value)
    return 0.5 * (arr + arr.T)


def _consistent(path: str, what: str, mass: float, inertia: np.ndarray) -> None:
    """A rigid body's mass > 0 and rotational inertia positive definite with each principal
    moment at most the sum of the other two (physically realizable)."""
    eig = np.linalg.eigvalsh(inertia)
    tol = 1e-12 * max(1.0, float(np.max(np.abs(eig))))
    if not mass > 0.0:
        raise ConfigError(path, f"a change leaving {what} a mass > 0 [kg]", mass)
    if not (eig[0] > 0.0 and eig[2] <= eig[0] + eig[1] + tol):
        raise ConfigError(path, f"a change leaving the inertia of {what} positive definite "
                          "(principal moments > 0, each <= the sum of the other two) [kg m^2]",
                          [float(f"{e:.6g}") for e in eig])


def _combine(m1: float, c1: np.ndarray, i1: np.ndarray, m2: float, c2: np.ndarray,
             i2: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Two rigid bodies in one frame as one (parallel-axis theorem)."""
    m = m1 + m2
    c = (m1 * c1 + m2 * c2) / m
    out = np.zeros((3, 3))
    for mk, ck, ik in ((m1, c1, i1), (m2, c2, i2)):
        d = ck - c
        out += ik + mk * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return m, c, out


@dataclass(frozen=True)
class RigidBodyTable:
    """A robot's rigid-body model as one flat array (module docstring).

    Build one with ``table_from_pinocchio`` (any URDF through Pinocchio) or
    ``from_arrays``; change it with ``perturbed``.

    Attributes
    ----------
    data : ndarray
        The packed table (``TABLE_HEAD`` then ``n_joints`` times ``TABLE_JOINT``), read-only.
    joint_names : tuple of str
        One name per joint.
    link_names : tuple of str
        The body each joint carries (links fixed to it are merged into it).
    frames : dict
        Every link moving with a joint: ``name -> (joint index, rotation 3 x 3, translation
        3)``, its frame in the joint's frame (where a payload can be fixed).
    """

    data: np.ndarray
    joint_names: tuple[str, ...]
    link_names: tuple[str, ...]
    frames: Mapping[str, tuple[int, np.ndarray, np.ndarray]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.data.setflags(write=False)

    # -- reading the packed fields --
    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(self.data[H_N])

    def _joint_field(self, name: str) -> np.ndarray:
        n = self.n_joints
        block = self.data[HW:HW + n * JW].reshape(n, JW)
        return block[:, TABLE_JOINT.slice(name)].copy()

    @property
    def gravity(self) -> np.ndarray:
        """Gravity [m/s^2] in the world frame."""
        return self.data[H_G:H_G + 3].copy()

    @property
    def types(self) -> np.ndarray:
        """Joint type codes (``JOINT_REVOLUTE``, ...)."""
        return self._joint_field("type")[:, 0].astype(int)

    @property
    def parents(self) -> np.ndarray:
        """Parent joint of each joint (-1: the world)."""
        return self._joint_field("parent")[:, 0].astype(int)

    @property
    def axes(self) -> np.ndarray:
        """Joint axes (n, 3), joint frame."""
        return self._joint_field("axis")

    @property
    def rotations(self) -> np.ndarray:
        """Joint placement rotations (n, 3, 3) in the parent joint's frame."""
        return self._joint_field("rotation").reshape(-1, 3, 3)

    @property
    def translations(self) -> np.ndarray:
        """Joint placement translations (n, 3) [m] in the parent joint's frame."""
        return self._joint_field("translation")

    @property
    def masses(self) -> np.ndarray:
        """Mass of each joint's body [kg]."""
        return self._joint_field("mass")[:, 0]

    @property
    def coms(self) -> np.ndarray:
        """Centre of mass of each body (n, 3) [m], joint frame."""
        return self._joint_field("com")

    @property
    def inertias(self) -> np.ndarray:
        """Rotational inertia of each body about its centre of mass (n, 3, 3) [kg m^2]."""
        return np.array([_mat3(v) for v in self._joint_field("inertia")]).reshape(-1, 3, 3)

    @property
    def armature(self) -> np.ndarray:
        """Armature (rotor inertia) of each joint."""
        return self._joint_field("armature")[:, 0]

    @property
    def damping(self) -> np.ndarray:
        """Viscous friction of each joint [N m s/rad or N s/m]."""
        return self._joint_field("damping")[:, 0]

    @property
    def coulomb(self) -> np.ndarray:
        """Coulomb friction of each joint [N m or N]."""
        return self._joint_field("coulomb")[:, 0]

    @property
    def coulomb_velocity(self) -> np.ndarray:
        """Smoothing velocity of each joint's Coulomb friction [rad/s or m/s] (0: sign)."""
        return self._joint_field("coulomb_velocity")[:, 0]

    # -- building --
    @classmethod
    def from_arrays(cls, *, types: Sequence[int], parents: Sequence[int], axes: Any,
                    rotations: Any, translations: Any, masses: Any, coms: Any, inertias: Any,
                    armature: Any = 0.0, damping: Any = 0.0, coulomb: Any = 0.0,
                    coulomb_velocity: Any = 0.0, gravity: Sequence[float] = (0.0, 0.0, -9.81),
                    joint_names: Sequence[str] | None = None,
                    link_names: Sequence[str] | None = None,
                    frames: Mapping[str, tuple[int, np.ndarray, np.ndarray]] | None = None,
                    field: str = "table") -> RigidBodyTable:
        """A checked table from per-joint arrays (names as the attributes; ``inertias`` (n, 3,
        3) about each centre of mass; friction values scalar or per joint).

        Raises
        ------
        ConfigError
            A field out of range (``table.parent[2]``, ``table.axis[0]``, ...): one line.
        """
        n = len(types)
        if not 1 <= n <= MAX_TABLE_JOINTS:
            raise ConfigError(f"{field}.n_joints", f"in 1..{MAX_TABLE_JOINTS}", n)
        data = np.zeros(table_size(n))
        data[H_N] = n
        data[H_G:H_G + 3] = finite_array(f"{field}.gravity", gravity, shape=(3,))
        arrays = {
            "axis": finite_array(f"{field}.axis", axes, shape=(n, 3)),
            "rotation": finite_array(f"{field}.rotation", rotations, shape=(n, 3, 3)),
            "translation": finite_array(f"{field}.translation", translations, shape=(n, 3)),
            "mass": finite_array(f"{field}.mass", masses, shape=(n,)),
            "com": finite_array(f"{field}.com", coms, shape=(n, 3)),
            "inertia": finite_array(f"{field}.inertia", inertias, shape=(n, 3, 3)),
        }
        for name, value in (("armature", armature), ("damping", damping), ("coulomb", coulomb),
                            ("coulomb_velocity", coulomb_velocity)):
            arr = np.broadcast_to(finite_array(f"{field}.{name}", value), (n,)) \
                if np.ndim(value) == 0 else finite_array(f"{field}.{name}", value, shape=(n,))
            for i, v in enumerate(arr):
                number(f"{field}.{name}[{i}]", float(v), ge=0.0)
            arrays[name] = np.asarray(arr, dtype=float)
        for i in range(n):
            b = HW + i * JW
            t = types[i]
            if t not in JOINT_TYPES.values():
                raise ConfigError(f"{field}.type[{i}]", "one of " + ", ".join(
                    f"{v} ({k})" for k, v in JOINT_TYPES.items()), t)
            p = parents[i]
            if not (isinstance(p, int | np.integer) and -1 <= p < i):
                raise ConfigError(f"{field}.parent[{i}]", f"a joint before it (-1..{i - 1})", p)
            a = arrays["axis"][i]
            if abs(float(np.linalg.norm(a)) - 1.0) > 1e-12:
                raise ConfigError(f"{field}.axis[{i}]", "a unit vector", a.tolist())
            rot = arrays["rotation"][i]
            if np.max(np.abs(rot @ rot.T - np.eye(3))) > 1e-12 or np.linalg.det(rot) < 0.0:
                raise ConfigError(f"{field}.rotation[{i}]", "a rotation matrix", rot.tolist())
            m = float(arrays["mass"][i])
            inr = arrays["inertia"][i]
            if m < 0.0:
                raise ConfigError(f"{field}.mass[{i}]", "a finite number >= 0 [kg]", m)
            if np.max(np.abs(inr - inr.T)) > 1e-12 * max(1.0, np.max(np.abs(inr))) \
                    or np.linalg.eigvalsh(0.5 * (inr + inr.T))[0] < -1e-12:
                raise ConfigError(f"{field}.inertia[{i}]", "a symmetric positive semi-definite "
                                  "3 x 3 matrix [kg m^2]", inr.tolist())
            data[b + J_TYPE] = t
            data[b + J_PARENT] = p
            data[b + J_AXIS:b + J_AXIS + 3] = a
            data[b + J_ROT:b + J_ROT + 9] = rot.reshape(9)
            data[b + J_POS:b + J_POS + 3] = arrays["translation"][i]
            data[b + J_MASS] = m
            data[b + J_COM:b + J_COM + 3] = arrays["com"][i]
            data[b + J_INERTIA:b + J_INERTIA + 6] = _sym6(0.5 * (inr + inr.T))
            data[b + J_ARMATURE] = arrays["armature"][i]
            data[b + J_DAMPING] = arrays["damping"][i]
            data[b + J_COULOMB] = arrays["coulomb"][i]
            data[b + J_COULOMB_V] = arrays["coulomb_velocity"][i]
        jn = tuple(joint_names) if joint_names is not None else tuple(
            f"joint{i + 1}" for i in range(n))
        ln = tuple(link_names) if link_names is not None else tuple(f"link{i + 1}"
                                                                   for i in range(n))
        if len(jn) != n or len(ln) != n:
            raise ConfigError(f"{field}.joint_names", f"{n} joint and link names",
                              (len(jn), len(ln)))
        fr = dict(frames) if frames is not None else {}
        for i, name in enumerate(ln):
            fr.setdefault(name, (i, np.eye(3), np.zeros(3)))
        return cls(data, jn, ln, fr)

    def _arrays(self) -> dict[str, Any]:
        return {"types": list(self.types), "parents": [int(p) for p in self.parents],
                "axes": self.axes, "rotations": self.rotations,
                "translations": self.translations, "masses": self.masses, "coms": self.coms,
                "inertias": self.inertias, "armature": self.armature, "damping": self.damping,
                "coulomb": self.coulomb, "coulomb_velocity": self.coulomb_velocity,
                "gravity": self.gravity, "joint_names": self.joint_names,
                "link_names": self.link_names, "frames": self.frames}

    def replace(self, field: str = "table", **values: Any) -> RigidBodyTable:
        """A checked copy with the named arrays of ``from_arrays`` replaced."""
        arrays = self._arrays()
        unknown = set(values) - set(arrays)
        if unknown:
            raise ConfigError(f"{field}.{sorted(unknown)[0]}", "a field of the table ("
                              + ", ".join(arrays) + ")", values[sorted(unknown)[0]])
        arrays.update(values)
        return RigidBodyTable.from_arrays(**arrays, field=field)

    def without_friction(self) -> RigidBodyTable:
        """The same robot with viscous and Coulomb friction 0 (what ``pinocchio.rnea`` sees)."""
        return self.replace(damping=0.0, coulomb=0.0)

    def perturbed(self, perturbations: Sequence[Mapping[str, Any]],
                  field: str = "model.perturbations") -> RigidBodyTable:
        """A copy with the perturbations of the module docstring applied, in order.

        Raises
        ------
        ConfigError
            An unknown key, link or joint, a scale <= 0, a body left without a positive mass
            or with an inertia that is not positive definite: one line naming the entry
            (``model.perturbations[1].payload.inertia``).
        """
        a = self._arrays()
        masses = a["masses"].copy()
        coms = a["coms"].copy()
        inertias = a["inertias"].copy()
        joint_values = {k: a[k].copy() for k in ("damping", "coulomb", "coulomb_velocity",
                                                 "armature")}
        sequence(field, perturbations, what="a list of tables")
        body_keys = ("mass_scale", "inertia_scale", "inertia", "com_shift", "payload")
        for i, pert in enumerate(perturbations):
            path = f"{field}[{i}]"
            mapping(path, pert)
            if "joint" in pert:
                unknown = set(pert) - {"joint", *joint_values}
                if unknown:
                    key = sorted(unknown)[0]
                    raise ConfigError(f"{path}.{key}", "one of joint, " + ", ".join(
                        joint_values), pert[key])
                name = pert["joint"]
                if name not in self.joint_names:
                    raise ConfigError(f"{path}.joint", "a joint of the table (" + ", ".join(
                        self.joint_names) + ")", name)
                j = self.joint_names.index(name)
                for key in joint_values:
                    if key in pert:
                        joint_values[key][j] = number(f"{path}.{key}", pert[key], ge=0.0)
                continue
            unknown = set(pert) - {"link", *body_keys}
            if unknown:
                key = sorted(unknown)[0]
                raise ConfigError(f"{path}.{key}", "one of link, joint, " + ", ".join(
                    body_keys), pert[key])
            name = pert.get("link")
            string(f"{path}.link", name, nonempty=True)
            if "payload" in pert:
                if name not in self.frames:
                    raise ConfigError(f"{path}.link", "a link moving with a joint (" + ", ".join(
                        self.frames) + ")", name)
                j, rot, pos = self.frames[name]
                pl = mapping(f"{path}.payload", pert["payload"],
                             what="a table with mass, com, inertia")
                bad = set(pl) - {"mass", "com", "inertia"}
                if bad:
                    key = sorted(bad)[0]
                    raise ConfigError(f"{path}.payload.{key}", "one of mass, com, inertia",
                                      pl[key])
                m2 = number(f"{path}.payload.mass", pl.get("mass"), gt=0.0, unit="kg")
                c2 = finite_array(f"{path}.payload.com", pl.get("com", [0.0, 0.0, 0.0]),
                                  shape=(3,))
                i2 = _inertia_value(f"{path}.payload.inertia", pl.get("inertia", [0.0] * 3))
                eig = np.linalg.eigvalsh(i2)
                if eig[0] < 0.0 or eig[2] > eig[0] + eig[1] + 1e-12 * max(1.0, eig[2]):
                    raise ConfigError(f"{path}.payload.inertia", "a physically consistent "
                                      "inertia (principal moments >= 0, each <= the sum of "
                                      "the other two) [kg m^2]", pl.get("inertia"))
                c2j = rot @ c2 + pos
                i2j = rot @ i2 @ rot.T
                if masses[j] > 0.0:
                    masses[j], coms[j], inertias[j] = _combine(masses[j], coms[j], inertias[j],
                                                               m2, c2j, i2j)
                else:
                    masses[j], coms[j], inertias[j] = m2, c2j, i2j
                extra = set(pert) - {"link", "payload"}
                if extra:
                    key = sorted(extra)[0]
                    raise ConfigError(f"{path}.{key}", "left out beside payload (one change "
                                      "per entry)", pert[key])
                continue
            if name not in self.link_names:
                raise ConfigError(f"{path}.link", "a body the joints carry (" + ", ".join(
                    self.link_names) + "; links fixed to a body are merged into it)", name)
            j = self.link_names.index(name)
            what = f"link {name!r}"
            if "mass_scale" in pert:
                s = number(f"{path}.mass_scale", pert["mass_scale"], gt=0.0)
                masses[j] *= s
                inertias[j] = inertias[j] * s
                _consistent(f"{path}.mass_scale", what, masses[j], inertias[j])
            if "inertia_scale" in pert:
                s = number(f"{path}.inertia_scale", pert["inertia_scale"], gt=0.0)
                inertias[j] = inertias[j] * s
                _consistent(f"{path}.inertia_scale", what, masses[j], inertias[j])
            if "inertia" in pert:
                inertias[j] = _inertia_value(f"{path}.inertia", pert["inertia"])
                _consistent(f"{path}.inertia", what, masses[j], inertias[j])
            if "com_shift" in pert:
                coms[j] = coms[j] + finite_array(f"{path}.com_shift", pert["com_shift"],
                                                 shape=(3,))
        a.update(masses=masses, coms=coms, inertias=inertias, **joint_values)
        return RigidBodyTable.from_arrays(**a, field="table")


def _axis_of(joint: Any) -> tuple[int, np.ndarray] | None:
    """(type code, axis) of a Pinocchio joint model, or None for a joint the table lacks."""
    name = joint.shortname()
    unit = {"X": np.array([1.0, 0.0, 0.0]), "Y": np.array([0.0, 1.0, 0.0]),
            "Z": np.array([0.0, 0.0, 1.0])}
    for prefix, code in (("JointModelRUB", JOINT_CONTINUOUS), ("JointModelR", JOINT_REVOLUTE),
                         ("JointModelP", JOINT_PRISMATIC)):
        if name.startswith(prefix) and name[len(prefix):] in unit:
            return code, unit[name[len(prefix):]]
    unaligned = {"JointModelRevoluteUnaligned": JOINT_REVOLUTE,
                 "JointModelRevoluteUnboundedUnaligned": JOINT_CONTINUOUS,
                 "JointModelPrismaticUnaligned": JOINT_PRISMATIC}
    if name in unaligned:
        ext = joint.extract()
        axis = np.array(ext.axis if hasattr(ext, "axis") else ext.getMotionAxis(), dtype=float)
        return unaligned[name], axis / np.linalg.norm(axis)
    return None


def table_from_pinocchio(model: Any, *, coulomb_velocity: float = 0.0, field: str = "model",
                         source: str = "") -> RigidBodyTable:
    """The table of a Pinocchio model (after ``pinocchio.buildReducedModel`` if joints are
    locked).

    Parameters
    ----------
    model : pinocchio.Model
        A fixed-base robot of revolute, continuous (``JointModelRUB*``) and prismatic joints,
        axis-aligned or not.
    coulomb_velocity : float
        Smoothing velocity of the Coulomb friction of every joint (0: a sign function).
    field : str
        Dotted name in error messages.
    source : str
        The URDF, for error messages.

    Returns
    -------
    RigidBodyTable
        Joint placements, inertias, ``model.armature``, ``model.damping`` (viscous) and
        ``model.friction`` (Coulomb), gravity ``model.gravity.linear``.

    Raises
    ------
    ConfigError
        A joint of another type (free flyer, spherical, planar, mimic, ...): one line naming it.
    """
    types, parents, axes, rots, poss, ms, cs, ins = [], [], [], [], [], [], [], []
    for i in range(1, model.njoints):
        got = _axis_of(model.joints[i])
        if got is None or model.nvs[i] != 1:
            raise ConfigError(f"{field}.urdf", "a robot of revolute, continuous and prismatic "
                              f"joints (joint {model.names[i]!r} is a "
                              f"{model.joints[i].shortname()})", source or model.name)
        types.append(got[0])
        axes.append(got[1])
        parents.append(int(model.parents[i]) - 1)
        placement = model.jointPlacements[i]
        rots.append(np.array(placement.rotation))
        poss.append(np.array(placement.translation))
        inertia = model.inertias[i]
        ms.append(float(inertia.mass))
        cs.append(np.array(inertia.lever))
        ins.append(np.array(inertia.inertia))
    idx_v = [int(model.idx_vs[i]) for i in range(1, model.njoints)]
    link_names: list[str] = []
    frames: dict[str, tuple[int, np.ndarray, np.ndarray]] = {}
    body = _pin_body_type(model)
    for fr in model.frames:
        if fr.type == body and fr.parentJoint > 0:
            frames.setdefault(str(fr.name), (int(fr.parentJoint) - 1,
                                             np.array(fr.placement.rotation),
                                             np.array(fr.placement.translation)))
    for i in range(1, model.njoints):
        first = next((name for name, (j, _, _) in frames.items() if j == i - 1), None)
        link_names.append(first if first is not None else f"{model.names[i]}_body")
    return RigidBodyTable.from_arrays(
        types=types, parents=parents, axes=np.array(axes), rotations=np.array(rots),
        translations=np.array(poss), masses=np.array(ms), coms=np.array(cs),
        inertias=np.array(ins), armature=np.array(model.armature)[idx_v],
        damping=np.array(model.damping)[idx_v], coulomb=np.array(model.friction)[idx_v],
        coulomb_velocity=coulomb_velocity, gravity=np.array(model.gravity.linear),
        joint_names=[str(model.names[i]) for i in range(1, model.njoints)],
        link_names=link_names, frames=frames, field=field)


def _pin_body_type(model: Any) -> Any:
    """Pinocchio's ``FrameType.BODY`` (imported lazily: Pinocchio is the ``robots`` extra)."""
    import pinocchio as pin

    return pin.FrameType.BODY


def pinocchio_configuration(table: RigidBodyTable, q: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration vector for the table's coordinates ``q`` ((n,) or (k, n)):
    ``cos q, sin q`` for a continuous joint, ``q`` otherwise (joints in table order, as
    Pinocchio orders them)."""
    q = np.asarray(q, dtype=float)
    cols = []
    for i, t in enumerate(table.types):
        if t == JOINT_CONTINUOUS:
            cols += [np.cos(q[..., i]), np.sin(q[..., i])]
        else:
            cols.append(q[..., i])
    return np.stack(cols, axis=-1)


class RigidBodyModel:
    """The compiled dynamics of a table with their scratch allocated once.

    Parameters
    ----------
    table : RigidBodyTable
        The robot.

    Notes
    -----
    Same method names as ``rfpt.robots.PinocchioModel`` (``inverse_dynamics``,
    ``forward_dynamics``, ``mass_matrix``); friction is in the table (module docstring).
    """

    def __init__(self, table: RigidBodyTable) -> None:
        self.table = table
        self.n_joints = table.n_joints
        self.joint_names = list(table.joint_names)
        self.damping = table.damping
        self._data = np.ascontiguousarray(table.data)
        self._work = np.zeros(work_size(self.n_joints))

    def _vec(self, name: str, v: Any) -> np.ndarray:
        return np.ascontiguousarray(finite_array(name, v, shape=(self.n_joints,)))

    def inverse_dynamics(self, q: Any, dq: Any, ddq: Any,
                         out: np.ndarray | None = None) -> np.ndarray:
        """Torques [N m or N] of the module docstring's equation (``rnea_into``)."""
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


# ---- the RK4 step rule -------------------------------------------------------------------


def _damping_matrix(table: RigidBodyTable) -> np.ndarray:
    """``D``: viscous friction plus the Coulomb friction's largest slope
    ``coulomb / coulomb_velocity`` (joints with ``coulomb_velocity > 0``), diagonal."""
    d = table.damping.copy()
    v = table.coulomb_velocity
    smooth = v > 0.0
    d[smooth] += table.coulomb[smooth] / v[smooth]
    return np.diag(d)


def damping_rate(table: RigidBodyTable, q: Any) -> float:
    """``max eig(H(q)^-1 D)`` [1/s]: the fastest decay rate the joint friction gives the
    velocities at ``q`` (``D`` of ``_damping_matrix``; a generalized symmetric eigenproblem,
    real and >= 0)."""
    import scipy.linalg

    model = RigidBodyModel(table)
    h = model.mass_matrix(finite_array("q", q, shape=(table.n_joints,)))
    return float(np.max(scipy.linalg.eigh(_damping_matrix(table), h, eigvals_only=True)))


def rk4_substeps_for_rate(rate: float, dt: float,
                          margin: float = RK4_STIFFNESS_MARGIN) -> int:
    """Fewest RK4 sub-steps per control period ``dt`` [s] with ``h * rate <= margin *
    RK4_REAL_AXIS_BOUND``, ``h = dt / n_sub``."""
    number("dt", dt, gt=0.0, unit="s")
    number("margin", margin, gt=0.0, le=1.0)
    number("rate", rate, ge=0.0, unit="1/s")
    return max(1, math.ceil(dt * rate / (margin * RK4_REAL_AXIS_BOUND)))


@dataclass(frozen=True)
class Rk4Stiffness:
    """The stiffness of a table's joint friction against RK4 sub-steps (``rk4_stiffness``).

    Attributes
    ----------
    rate : float
        ``max eig(H^-1 D)`` [1/s] over the configurations.
    q : ndarray
        The configuration of the largest rate.
    dt : float
        Control period [s].
    n_sub : int
        Sub-steps per control period the rule chooses.
    h_rate : float
        ``(dt / n_sub) * rate`` with that choice (<= ``margin * RK4_REAL_AXIS_BOUND``).
    margin : float
        The rule's share of the bound.
    """

    rate: float
    q: np.ndarray
    dt: float
    n_sub: int
    h_rate: float
    margin: float

    def h_rate_at(self, n_sub: int) -> float:
        """``(dt / n_sub) * rate`` for another sub-step count."""
        return self.dt / n_sub * self.rate

    def stable_at(self, n_sub: int) -> bool:
        """Whether ``n_sub`` sub-steps keep ``h * rate`` within ``RK4_REAL_AXIS_BOUND``."""
        return self.h_rate_at(n_sub) <= RK4_REAL_AXIS_BOUND

    def summary(self) -> str:
        """One line: rate, chosen sub-steps, ``h * rate`` against the bound."""
        return (f"h * max eig(H^-1 D) = {self.h_rate:.3g} at {self.n_sub} RK4 sub-steps per "
                f"{self.dt:g} s (max eig {self.rate:.4g} 1/s; RK4's bound "
                f"{RK4_REAL_AXIS_BOUND}, kept under {self.margin:g} of it)")


def rk4_stiffness(table: RigidBodyTable, dt: float, q: Any = None, *, n_random: int = 8,
                  seed: int = 0, margin: float = RK4_STIFFNESS_MARGIN) -> Rk4Stiffness:
    """The RK4 sub-steps per control period that keep the joint friction stable.

    With the torque held over a control period, the velocities of a robot with viscous
    friction ``D`` decay at the rates ``eig(H(q)^-1 D)``; explicit RK4 with step ``h`` is stable
    on them while ``h * rate <= RK4_REAL_AXIS_BOUND`` (2.785).  The rule takes the largest
    rate over the configurations and the fewest sub-steps that keep ``h * rate`` under
    ``margin`` times the bound.  The rest of the dynamics (gravity, Coriolis) is far slower on
    robot arms at millisecond periods and is not part of the rule.

    Parameters
    ----------
    table : RigidBodyTable
        The plant's table.
    dt : float
        Control period [s].
    q : array, optional
        Configurations to check, (n,) or (k, n) (e.g. along the reference); by default the
        zero configuration and ``n_random`` random ones (each coordinate uniform in +-pi,
        ``seed``).
    margin : float
        Share of the bound, ``RK4_STIFFNESS_MARGIN`` by default.

    Returns
    -------
    Rk4Stiffness
    """
    n = table.n_joints
    if q is None:
        rng = np.random.default_rng(seed)
        qs = np.vstack([np.zeros((1, n)), rng.uniform(-np.pi, np.pi, (n_random, n))])
    else:
        qs = np.atleast_2d(finite_array("q", q))
        if qs.ndim != 2 or qs.shape[1] != n:
            raise ConfigError("q", f"configurations of {n} joints, shape (k, {n})",
                              qs.shape)
    rates = [damping_rate(table, row) for row in qs]
    k = int(np.argmax(rates))
    rate = float(rates[k])
    n_sub = rk4_substeps_for_rate(rate, dt, margin)
    return Rk4Stiffness(rate, qs[k].copy(), float(dt), n_sub, float(dt) / n_sub * rate,
                        float(margin))
