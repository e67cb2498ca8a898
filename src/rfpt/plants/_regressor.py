"""The joint-torque regressor of a rigid-body table, with two velocities (docs/robots.md, "The
joint-torque regressor").

The inverse dynamics of a table (``rfpt.plants._rigid_body``) are linear in its dynamic
parameters.  With ``pi`` the parameter vector of ``parameter_vector`` (layouts
``REGRESSOR_BODY`` per body, then ``REGRESSOR_JOINT`` per joint)::

    Y(q, dq, dq_r, ddq_r) pi = H(q) ddq_r + C(q, dq) dq_r + g(q)
                               + armature ddq_r + damping dq_r + coulomb phi(dq_r, v_c)

* ``pi``: 10 parameters per body in Pinocchio's order (the columns of
  ``pinocchio.computeJointTorqueRegressor``), then armature, viscous and Coulomb friction per
  joint; what each entry is: ``rfpt.plants._regressor_parameters``.
* ``C(q, dq)`` is the Coriolis matrix of the Christoffel symbols of ``H`` (the one of
  ``pinocchio.computeCoriolisMatrix``), so that ``dH/dt - 2 C`` is skew-symmetric, the property
  Slotine and Li's adaptive controller needs (docs/robots.md §3); ``phi`` the table's Coulomb
  shape (``coulomb_shape``) and ``v_c`` its ``coulomb_velocity``.

With ``dq_r = dq`` and ``ddq_r = ddq`` this is the table's RNEA (``rnea_into``) and its first
``10 n`` columns are ``pinocchio.computeJointTorqueRegressor`` (which leaves out armature and
friction).

The two-velocity recursion (after Niemeyer & Slotine, "Performance in adaptive manipulator
control", IJRR 10(2), 1991, who made Newton-Euler compute ``H ddq_r + C dq_r + g`` with two
velocities).  RNEA's velocity products are quadratic forms ``Q(v)`` in the joint velocities;
the Christoffel ``C`` is the one whose bilinear form ``C(q, v) w`` is *symmetric* in ``v, w``
(its symbols ``Gamma_ijk`` are symmetric in ``j, k``), i.e. the polarization
``B(v, w) = (Q(v + w) - Q(v) - Q(w)) / 2`` of RNEA's own products.  Polarizing each product
of the recursion (spatial vectors, Featherstone's notation, body frames) gives::

    v_i   = X_i v_p + S_i dq_i,          w_i = X_i w_p + S_i dq_r_i     (two velocities)
    a_i   = X_i a_p + S_i ddq_r_i + (v_i x S_i dq_r_i + w_i x S_i dq_i) / 2,   a_0 = -gravity
    f_i   = I_i a_i + (v_i x* I_i w_i + w_i x* I_i v_i) / 2
    tau_i = S_i^T (f_i + sum over the children c of X_c^* f_c)

and, linear in the body's parameters, ``f_i = Yb_i pi_i`` with (``v = (w, v_l)``,
``w = (w_r, u)``, ``a = (alpha, a_l)`` angular then linear, ``A = a_l + (w x u + w_r x v_l)/2``)::

    column m:        n = 0,          f = A
    column m c_k:    n = e_k x A,    f = alpha x e_k + (w_r w_k + w w_r,k) / 2 - (w . w_r) e_k
    column I_o(E):   n = E alpha + (w x E w_r + w_r x E w) / 2,     f = 0

(for ``w = v`` these are RNEA's ``m A``, ``alpha x h + w x (w x h)``, ``I_o alpha +
w x I_o w``).  A column of body ``j`` enters the torque of every joint ``i`` on its path to
the root as ``S_i^T X^*_{i<-j} Yb_j`` (``regressor_into``).

For the adaptive controller the products ``Y pi`` and ``Y^T s`` are what it needs, both in one
pass of O(n) without forming ``Y`` (``regressor_products_into``): ``Y pi`` by summing each
body's columns with its parameters and the backward pass of RNEA, ``Y^T s`` as
``(Y^T s)_{body j} = Yb_j^T z_j`` with ``z_j`` the body velocity the joint rates ``s`` would
give (``z_i = X_i z_p + S_i s_i``: the same projection, transposed).

Every compiled function works in caller-owned arrays (``regressor_work_size(n)`` entries of
scratch; no allocation per call).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._layout import Layout
from ._regressor_parameters import (
    BODY_PARAMETERS,
    JOINT_PARAMETERS,
    REGRESSOR_BODY,
    REGRESSOR_JOINT,
    n_parameters,
    parameter_names,
    parameter_vector,
    table_with_parameters,
)
from ._rigid_body_layout import (
    H_G,
    H_N,
    HW,
    J_AXIS,
    J_COULOMB_V,
    J_PARENT,
    J_TYPE,
    JOINT_PRISMATIC,
    JW,
    WW,
)
from ._rigid_body_model import RigidBodyModel
from ._rigid_body_table import RigidBodyTable
from ._rnea import (
    _place,
    coulomb_shape,
    force_to_parent,
    joint_projection,
    motion_to_child,
    placement,
    put6,
    vec3,
)

__all__ = ["BODY_PARAMETERS", "JOINT_PARAMETERS", "REGRESSOR_BODY", "REGRESSOR_JOINT",
           "SCALE_FLOOR", "adaptation_scales", "n_parameters", "parameter_names",
           "parameter_vector", "regressor", "regressor_into", "regressor_products_into",
           "regressor_work_size", "table_with_parameters"]

TWO_VELOCITY = Layout(("omega", 3), ("velocity", 3), ("omega_r", 3), ("velocity_r", 3),
                      ("alpha", 3), ("accel", 3), ("adjoint", 6), ("force", 6))
"""Scratch of one joint after the placements: the two body velocities, the acceleration, the
body velocity of the rates ``s`` (``Y^T s``), the spatial force (moment, force) it transmits."""
(T_OMEGA, T_VEL, T_OMEGA_R, T_VEL_R, T_ALPHA, T_ACC, T_ADJ, T_FORCE) = TWO_VELOCITY.offsets(
    *TWO_VELOCITY.fields)
TW = TWO_VELOCITY.size
BLOCK = 6 * BODY_PARAMETERS
"""Scratch of one body's regressor block moving up the tree (``regressor_into``)."""


def regressor_work_size(n: int) -> int:
    """Entries of the scratch of the compiled regressor functions for ``n`` joints."""
    return n * (WW + TW) + BLOCK


# ---- compiled kernels --------------------------------------------------------------------


@njit(cache=True, error_model="numpy")
def _forward(table, q, dq, dq_r, ddq_r, s, use_s, work):  # pragma: no cover - compiled
    """The placements (``_place``) and the forward pass: each body's two velocities, its
    acceleration (module docstring) and, with ``use_s``, the body velocity ``z`` of the rates
    ``s``; forces zeroed.  Returns the offset of the two-velocity scratch in ``work``."""
    _place(table, q, work)
    n = int(table[H_N])
    t0 = n * WW
    for i in range(n):
        b = HW + i * JW
        w = i * WW
        o = t0 + i * TW
        par = int(table[b + J_PARENT])
        pl = placement(work, w)
        ax, ay, az = vec3(table, b + J_AXIS)
        prismatic = int(table[b + J_TYPE]) == JOINT_PRISMATIC
        # each motion (omega, v) of the parent into this frame: (R^T omega, R^T (v + omega x p))
        for k in range(4):  # v, w, a, z
            if k == 0:
                src = T_OMEGA
                rate = dq[i]
            elif k == 1:
                src = T_OMEGA_R
                rate = dq_r[i]
            elif k == 2:
                src = T_ALPHA
                rate = ddq_r[i]
            else:
                if not use_s:
                    break
                src = T_ADJ
                rate = s[i]
            if par < 0:
                ox = 0.0
                oy = 0.0
                oz = 0.0
                lx = 0.0
                ly = 0.0
                lz = 0.0
                if k == 2:  # the world accelerates upwards against gravity
                    lx = -table[H_G]
                    ly = -table[H_G + 1]
                    lz = -table[H_G + 2]
            else:
                u = t0 + par * TW + src
                ox, oy, oz = vec3(work, u)
                lx, ly, lz = vec3(work, u + 3)
            wx, wy, wz, vx, vy, vz = motion_to_child(pl, ox, oy, oz, lx, ly, lz)
            if prismatic:
                vx = vx + ax * rate
                vy = vy + ay * rate
                vz = vz + az * rate
            else:
                wx = wx + ax * rate
                wy = wy + ay * rate
                wz = wz + az * rate
            d = o + src
            put6(work, d, wx, wy, wz, vx, vy, vz)
        # the polarized velocity product (v x S dq_r + w x S dq) / 2, after both velocities
        sx = ax * dq[i]
        sy = ay * dq[i]
        sz = az * dq[i]
        rx = ax * dq_r[i]
        ry = ay * dq_r[i]
        rz = az * dq_r[i]
        wx, wy, wz = vec3(work, o + T_OMEGA)
        qx, qy, qz = vec3(work, o + T_OMEGA_R)
        if prismatic:  # S = (0, a): v x (0, a r) = (0, omega x a r)
            work[o + T_ACC] += 0.5 * ((wy * rz - wz * ry) + (qy * sz - qz * sy))
            work[o + T_ACC + 1] += 0.5 * ((wz * rx - wx * rz) + (qz * sx - qx * sz))
            work[o + T_ACC + 2] += 0.5 * ((wx * ry - wy * rx) + (qx * sy - qy * sx))
        else:  # S = (a, 0): v x (a r, 0) = (omega x a r, v_l x a r)
            vx, vy, vz = vec3(work, o + T_VEL)
            ux, uy, uz = vec3(work, o + T_VEL_R)
            work[o + T_ALPHA] += 0.5 * ((wy * rz - wz * ry) + (qy * sz - qz * sy))
            work[o + T_ALPHA + 1] += 0.5 * ((wz * rx - wx * rz) + (qz * sx - qx * sz))
            work[o + T_ALPHA + 2] += 0.5 * ((wx * ry - wy * rx) + (qx * sy - qy * sx))
            work[o + T_ACC] += 0.5 * ((vy * rz - vz * ry) + (uy * sz - uz * sy))
            work[o + T_ACC + 1] += 0.5 * ((vz * rx - vx * rz) + (uz * sx - ux * sz))
            work[o + T_ACC + 2] += 0.5 * ((vx * ry - vy * rx) + (ux * sy - uy * sx))
        for k in range(6):
            work[o + T_FORCE + k] = 0.0
    return t0


@njit(cache=True, error_model="numpy", inline="always")
def _column(k, wx, wy, wz, qx, qy, qz, lx, ly, lz, cx, cy, cz, dot):  # pragma: no cover
    """Column ``k`` (0..9) of a body's regressor block (module docstring): the spatial force
    ``(n, f)`` per unit of parameter ``k``; ``w``, ``q`` the two angular velocities,
    ``l`` = alpha, ``c`` = A, ``dot = w . w_r``."""
    if k == 0:
        return 0.0, 0.0, 0.0, cx, cy, cz
    if k <= 3:
        if k == 1:
            return (0.0, -cz, cy, 0.5 * (qx * wx + wx * qx) - dot,
                    lz + 0.5 * (qy * wx + wy * qx), -ly + 0.5 * (qz * wx + wz * qx))
        if k == 2:
            return (cz, 0.0, -cx, -lz + 0.5 * (qx * wy + wx * qy),
                    0.5 * (qy * wy + wy * qy) - dot, lx + 0.5 * (qz * wy + wz * qy))
        return (-cy, cx, 0.0, ly + 0.5 * (qx * wz + wx * qz),
                -lx + 0.5 * (qy * wz + wy * qz), 0.5 * (qz * wz + wz * qz) - dot)
    # E z for the unit inertia entry (Pinocchio's order xx, xy, yy, xz, yz, zz)
    if k == 4:
        ex, ey, ez = lx, 0.0, 0.0
        fx, fy, fz = qx, 0.0, 0.0  # E w_r
        gx, gy, gz = wx, 0.0, 0.0  # E w
    elif k == 5:
        ex, ey, ez = ly, lx, 0.0
        fx, fy, fz = qy, qx, 0.0
        gx, gy, gz = wy, wx, 0.0
    elif k == 6:
        ex, ey, ez = 0.0, ly, 0.0
        fx, fy, fz = 0.0, qy, 0.0
        gx, gy, gz = 0.0, wy, 0.0
    elif k == 7:
        ex, ey, ez = lz, 0.0, lx
        fx, fy, fz = qz, 0.0, qx
        gx, gy, gz = wz, 0.0, wx
    elif k == 8:
        ex, ey, ez = 0.0, lz, ly
        fx, fy, fz = 0.0, qz, qy
        gx, gy, gz = 0.0, wz, wy
    else:
        ex, ey, ez = 0.0, 0.0, lz
        fx, fy, fz = 0.0, 0.0, qz
        gx, gy, gz = 0.0, 0.0, wz
    nx = ex + 0.5 * ((wy * fz - wz * fy) + (qy * gz - qz * gy))
    ny = ey + 0.5 * ((wz * fx - wx * fz) + (qz * gx - qx * gz))
    nz = ez + 0.5 * ((wx * fy - wy * fx) + (qx * gy - qy * gx))
    return nx, ny, nz, 0.0, 0.0, 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _body_terms(work, o):  # pragma: no cover - compiled
    """A body's velocities, alpha, ``A = a_l + (w x u + w_r x v_l) / 2`` and ``w . w_r``."""
    wx, wy, wz = vec3(work, o + T_OMEGA)
    vx, vy, vz = vec3(work, o + T_VEL)
    qx, qy, qz = vec3(work, o + T_OMEGA_R)
    ux, uy, uz = vec3(work, o + T_VEL_R)
    cx = work[o + T_ACC] + 0.5 * ((wy * uz - wz * uy) + (qy * vz - qz * vy))
    cy = work[o + T_ACC + 1] + 0.5 * ((wz * ux - wx * uz) + (qz * vx - qx * vz))
    cz = work[o + T_ACC + 2] + 0.5 * ((wx * uy - wy * ux) + (qx * vy - qy * vx))
    dot = wx * qx + wy * qy + wz * qz
    return (wx, wy, wz, qx, qy, qz, work[o + T_ALPHA], work[o + T_ALPHA + 1],
            work[o + T_ALPHA + 2], cx, cy, cz, dot)


@njit(cache=True, error_model="numpy")
def regressor_into(table, q, dq, dq_r, ddq_r, y, work):  # pragma: no cover - compiled
    """The regressor ``Y(q, dq, dq_r, ddq_r)`` (module docstring) into ``y``.

    Parameters
    ----------
    table : ndarray
        A packed table (``RigidBodyTable.data``); its dynamic parameters are not read (the
        geometry, joint types and ``coulomb_velocity`` are).
    q, dq, dq_r, ddq_r : ndarray
        Positions, the velocity of the Coriolis matrix, the velocity and the acceleration it
        multiplies (``n`` each).
    y : ndarray
        Output, ``(n, n_parameters(n))``, C-contiguous.
    work : ndarray
        Scratch of ``regressor_work_size(n)`` entries.
    """
    n = int(table[H_N])
    t0 = _forward(table, q, dq, dq_r, ddq_r, dq, False, work)
    blk = n * (WW + TW)
    for i in range(n):
        for k in range(y.shape[1]):
            y[i, k] = 0.0
    for j in range(n):
        (wx, wy, wz, qx, qy, qz, lx, ly, lz, cx, cy, cz,
         dot) = _body_terms(work, t0 + j * TW)
        bj = HW + j * JW
        for k in range(BODY_PARAMETERS):
            nx, ny, nz, fx, fy, fz = _column(k, wx, wy, wz, qx, qy, qz, lx, ly, lz, cx, cy,
                                             cz, dot)
            y[j, j * BODY_PARAMETERS + k] = joint_projection(table, bj, nx, ny, nz, fx, fy, fz)
            d = blk + 6 * k
            put6(work, d, nx, ny, nz, fx, fy, fz)
        i = j
        par = int(table[bj + J_PARENT])
        while par >= 0:  # the block up the path to the root
            bp = HW + par * JW
            for k in range(BODY_PARAMETERS):
                d = blk + 6 * k
                nx, ny, nz, fx, fy, fz = force_to_parent(placement(work, i * WW), work[d],
                                                         work[d + 1], work[d + 2], work[d + 3],
                                                         work[d + 4], work[d + 5])
                put6(work, d, nx, ny, nz, fx, fy, fz)
                y[par, j * BODY_PARAMETERS + k] = joint_projection(table, bp, nx, ny, nz, fx,
                                                                   fy, fz)
            i = par
            par = int(table[bp + J_PARENT])
    c0 = n * BODY_PARAMETERS
    for i in range(n):
        b = HW + i * JW
        y[i, c0 + i * JOINT_PARAMETERS] = ddq_r[i]
        y[i, c0 + i * JOINT_PARAMETERS + 1] = dq_r[i]
        y[i, c0 + i * JOINT_PARAMETERS + 2] = coulomb_shape(dq_r[i], table[b + J_COULOMB_V])


@njit(cache=True, error_model="numpy")
def regressor_products_into(table, pi, q, dq, dq_r, ddq_r, s, tau, yts,
                            work):  # pragma: no cover - compiled
    """``tau = Y(q, dq, dq_r, ddq_r) pi`` and ``yts = Y^T s`` in one O(n) pass, without
    forming ``Y`` (module docstring).

    Parameters
    ----------
    table : ndarray
        A packed table (geometry, joint types, ``coulomb_velocity``).
    pi : ndarray
        Parameters (``n_parameters(n)``, layout of the module docstring).
    q, dq, dq_r, ddq_r, s : ndarray
        As ``regressor_into``; ``s`` the joint rates of ``Y^T s`` (``n`` each).
    tau, yts : ndarray
        Outputs, ``n`` and ``n_parameters(n)`` entries.
    work : ndarray
        Scratch of ``regressor_work_size(n)`` entries.
    """
    n = int(table[H_N])
    t0 = _forward(table, q, dq, dq_r, ddq_r, s, True, work)
    for j in range(n):
        o = t0 + j * TW
        (wx, wy, wz, qx, qy, qz, lx, ly, lz, cx, cy, cz, dot) = _body_terms(work, o)
        zwx, zwy, zwz = vec3(work, o + T_ADJ)
        zlx, zly, zlz = vec3(work, o + T_ADJ + 3)
        sn0 = 0.0
        sn1 = 0.0
        sn2 = 0.0
        sf0 = 0.0
        sf1 = 0.0
        sf2 = 0.0
        p0 = j * BODY_PARAMETERS
        for k in range(BODY_PARAMETERS):
            nx, ny, nz, fx, fy, fz = _column(k, wx, wy, wz, qx, qy, qz, lx, ly, lz, cx, cy,
                                             cz, dot)
            yts[p0 + k] = (zwx * nx + zwy * ny + zwz * nz) + (zlx * fx + zly * fy + zlz * fz)
            pk = pi[p0 + k]
            sn0 += pk * nx
            sn1 += pk * ny
            sn2 += pk * nz
            sf0 += pk * fx
            sf1 += pk * fy
            sf2 += pk * fz
        work[o + T_FORCE] += sn0
        work[o + T_FORCE + 1] += sn1
        work[o + T_FORCE + 2] += sn2
        work[o + T_FORCE + 3] += sf0
        work[o + T_FORCE + 4] += sf1
        work[o + T_FORCE + 5] += sf2
    c0 = n * BODY_PARAMETERS
    for i in range(n - 1, -1, -1):
        b = HW + i * JW
        o = t0 + i * TW
        nx, ny, nz = vec3(work, o + T_FORCE)
        fx, fy, fz = vec3(work, o + T_FORCE + 3)
        phi = coulomb_shape(dq_r[i], table[b + J_COULOMB_V])
        pj = c0 + i * JOINT_PARAMETERS
        tau[i] = (joint_projection(table, b, nx, ny, nz, fx, fy, fz)
                  + (pi[pj] * ddq_r[i] + pi[pj + 1] * dq_r[i] + pi[pj + 2] * phi))
        yts[pj] = s[i] * ddq_r[i]
        yts[pj + 1] = s[i] * dq_r[i]
        yts[pj + 2] = s[i] * phi
        par = int(table[b + J_PARENT])
        if par >= 0:
            mx, my, mz, gx, gy, gz = force_to_parent(placement(work, i * WW), nx, ny, nz, fx, fy,
                                                     fz)
            u = t0 + par * TW + T_FORCE
            work[u] += mx
            work[u + 1] += my
            work[u + 2] += mz
            work[u + 3] += gx
            work[u + 4] += gy
            work[u + 5] += gz


def regressor(table: RigidBodyTable, q: np.ndarray, dq: np.ndarray, dq_r: np.ndarray | None
              = None, ddq_r: np.ndarray | None = None) -> np.ndarray:
    """``Y(q, dq, dq_r, ddq_r)`` from Python (``dq_r = dq`` and ``ddq_r = 0`` by default), an
    ``(n, n_parameters(n))`` array."""
    n = table.n_joints
    q = np.ascontiguousarray(q, dtype=float)
    dq = np.ascontiguousarray(dq, dtype=float)
    dq_r = dq if dq_r is None else np.ascontiguousarray(dq_r, dtype=float)
    ddq_r = np.zeros(n) if ddq_r is None else np.ascontiguousarray(ddq_r, dtype=float)
    y = np.zeros((n, n_parameters(n)))
    data = np.array(table.data, dtype=float)  # writable, as the loop's (one signature)
    regressor_into(data, q, dq, dq_r, ddq_r, y, np.zeros(regressor_work_size(n)))
    return y


SCALE_FLOOR = 1e-12
"""A parameter whose ``E_k`` is below this share of the largest is not excited by the
reference (``adaptation_scales`` gives it 0: it does not adapt)."""


def adaptation_scales(table: RigidBodyTable, q: np.ndarray, dq: np.ndarray,
                      ddq: np.ndarray) -> np.ndarray:
    """``1 / E_k`` per parameter, ``E_k`` the mean of ``Y_k^T H~^-1 Y_k`` over the samples
    ``(q, dq, ddq)`` of a reference (``Y = Y(q, dq, dq, ddq)``, column ``k``; ``H~`` the
    table's inertia matrix); 0 for a parameter the reference does not excite (``E_k`` below
    ``SCALE_FLOOR`` of the largest).

    With ``Gamma = gamma diag(1 / E_k)`` the loop of one parameter, ``H~ ds/dt = Y_k a~_k``
    and ``da~_k/dt = -Gamma_k Y_k^T s``, has ``omega^2 = gamma`` on average along the
    reference, whatever the parameter's unit and the size of the body it belongs to: the
    generalization of ``Gamma = gamma I`` to parameters of kg, kg m and kg m^2 on links from
    the base to the wrist.
    """
    from .._validate import ConfigError

    model = RigidBodyModel(table)
    rows = [np.atleast_2d(np.asarray(v, dtype=float)) for v in (q, dq, ddq)]
    n = table.n_joints
    if any(r.ndim != 2 or r.shape[1] != n or r.shape[0] != rows[0].shape[0] for r in rows):
        raise ConfigError("reference", f"three arrays (q, dq, ddq) of shape (k, {n})",
                          [r.shape for r in rows])
    e = np.zeros(n_parameters(n))
    for qk, dqk, ddqk in zip(*rows, strict=True):
        y = regressor(table, qk, dqk, dqk, ddqk)
        e += np.einsum("ik,ik->k", y, np.linalg.solve(model.mass_matrix(qk), y))
    e /= rows[0].shape[0]
    return np.where(e > SCALE_FLOOR * np.max(e), 1.0 / np.where(e > 0.0, e, 1.0), 0.0)
