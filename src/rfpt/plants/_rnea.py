"""The rigid-body table's compiled inverse dynamics: RNEA (Featherstone's recursive
Newton-Euler algorithm, local frames) over a packed table (``rfpt.plants._rigid_body_layout``)::

    tau = M(q) ddq + C(q, dq) dq + g(q)                          (rigid bodies, gravity)
        + armature * ddq                                         (rotor inertia)
        + damping * dq + coulomb * phi(dq, coulomb_velocity)     (joint friction)

    phi(v, v_c) = v / sqrt(v^2 + v_c^2)     (v_c > 0: a smoothed sign)
    phi(v, 0)   = sign(v)                   (sign(0) = 0)

The first two lines are ``pinocchio.rnea`` (which adds the armature and ignores friction); the
friction line is this table's own (Pinocchio reads ``<dynamics damping friction>`` into
``model.damping`` / ``model.friction`` and applies neither).

Every compiled function works in caller-owned arrays: ``work`` of ``work_size(n)`` entries is
the scratch, allocated once (no allocation per call); they are compiled without numba's
reference counting (``_nrt=False``), as ``rfpt.plants._table_loop`` says why.
"""

from __future__ import annotations

import math

from numba import njit

from .._trig import sincos
from ._rigid_body_layout import (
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
    JOINT_PRISMATIC,
    JW,
    W_ACC,
    W_ALPHA,
    W_FORCE,
    W_MOMENT,
    W_OMEGA,
    W_POS,
    W_ROT,
    W_VEL,
    WW,
)

__all__ = ["coulomb_shape", "force_to_parent", "joint_projection", "motion_to_child",
           "placement", "put6", "rnea_batch", "rnea_into", "vec3"]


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


@njit(cache=True, error_model="numpy", inline="always")
def vec3(a, o):  # pragma: no cover - compiled
    """The three entries ``a[o], a[o + 1], a[o + 2]`` (a vector of a packed layout)."""
    return a[o], a[o + 1], a[o + 2]


@njit(cache=True, error_model="numpy", inline="always")
def put6(a, o, v0, v1, v2, v3, v4, v5):  # pragma: no cover - compiled
    """Store six entries at ``a[o:o + 6]`` (a spatial vector here; also the per-step
    controller's row of six inputs, ``rfpt.controllers._api_step``)."""
    a[o] = v0
    a[o + 1] = v1
    a[o + 2] = v2
    a[o + 3] = v3
    a[o + 4] = v4
    a[o + 5] = v5


@njit(cache=True, error_model="numpy", _nrt=False)
def _place(table, q, work):  # pragma: no cover - compiled
    """Each joint's frame in its parent's: ``R = E R_axis(q)`` (revolute, continuous) or
    ``p = r + E axis q`` (prismatic), ``E, r`` the placement; into ``work``."""
    n = int(table[H_N])
    for i in range(n):
        b = HW + i * JW
        w = i * WW
        ax, ay, az = vec3(table, b + J_AXIS)
        e00, e01, e02 = vec3(table, b + J_ROT)
        e10, e11, e12 = vec3(table, b + J_ROT + 3)
        e20, e21, e22 = vec3(table, b + J_ROT + 6)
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


@njit(cache=True, error_model="numpy", inline="always")
def placement(work, w):  # pragma: no cover - compiled
    """The placement ``_place`` wrote at ``work[w]`` (joint ``w / WW`` in its parent's frame):
    ``(r00, r01, ..., r22, px, py, pz)``, ``R`` row by row, then ``p``."""
    r00, r01, r02 = vec3(work, w + W_ROT)
    r10, r11, r12 = vec3(work, w + W_ROT + 3)
    r20, r21, r22 = vec3(work, w + W_ROT + 6)
    px, py, pz = vec3(work, w + W_POS)
    return r00, r01, r02, r10, r11, r12, r20, r21, r22, px, py, pz


@njit(cache=True, error_model="numpy", inline="always")
def motion_to_child(pl, ox, oy, oz, lx, ly, lz):  # pragma: no cover - compiled
    """A motion of the parent (angular ``o``, linear ``l`` at the parent's origin) at the
    joint's origin, in the joint's frame: ``(R^T o, R^T (l + o x p))``, ``pl`` a
    ``placement``."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22, px, py, pz = pl
    tx = lx + (oy * pz - oz * py)
    ty = ly + (oz * px - ox * pz)
    tz = lz + (ox * py - oy * px)
    return (r00 * ox + r10 * oy + r20 * oz, r01 * ox + r11 * oy + r21 * oz,
            r02 * ox + r12 * oy + r22 * oz, r00 * tx + r10 * ty + r20 * tz,
            r01 * tx + r11 * ty + r21 * tz, r02 * tx + r12 * ty + r22 * tz)


@njit(cache=True, error_model="numpy", inline="always")
def force_to_parent(pl, nx, ny, nz, fx, fy, fz):  # pragma: no cover - compiled
    """A spatial force (moment ``n`` about the joint's origin, force ``f``) of the joint's
    frame in its parent's: ``(R n + p x R f, R f)``, ``pl`` a ``placement``."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22, px, py, pz = pl
    gx = r00 * fx + r01 * fy + r02 * fz
    gy = r10 * fx + r11 * fy + r12 * fz
    gz = r20 * fx + r21 * fy + r22 * fz
    return ((r00 * nx + r01 * ny + r02 * nz) + (py * gz - pz * gy),
            (r10 * nx + r11 * ny + r12 * nz) + (pz * gx - px * gz),
            (r20 * nx + r21 * ny + r22 * nz) + (px * gy - py * gx), gx, gy, gz)


@njit(cache=True, error_model="numpy", inline="always")
def joint_projection(table, b, nx, ny, nz, fx, fy, fz):  # pragma: no cover - compiled
    """``S^T (n, f)`` of the joint at table offset ``b``: ``a . f`` (prismatic) or ``a . n``."""
    if int(table[b + J_TYPE]) == JOINT_PRISMATIC:
        return table[b + J_AXIS] * fx + table[b + J_AXIS + 1] * fy + table[b + J_AXIS + 2] * fz
    return table[b + J_AXIS] * nx + table[b + J_AXIS + 1] * ny + table[b + J_AXIS + 2] * nz


@njit(cache=True, error_model="numpy", inline="always")
def _parent_motion(table, work, par):  # pragma: no cover - compiled
    """The velocity and acceleration ``(omega, v, alpha, a)`` of joint ``par``'s frame from
    ``work``; the world's (``par < 0``): at rest, accelerating upwards against gravity."""
    if par < 0:
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -table[H_G], -table[H_G + 1],
                -table[H_G + 2])
    u = par * WW
    wx, wy, wz = vec3(work, u + W_OMEGA)
    vx, vy, vz = vec3(work, u + W_VEL)
    lx, ly, lz = vec3(work, u + W_ALPHA)
    ax, ay, az = vec3(work, u + W_ACC)
    return wx, wy, wz, vx, vy, vz, lx, ly, lz, ax, ay, az


@njit(cache=True, error_model="numpy", inline="always")
def _joint_rates(px: float, py: float, pz: float, qx: float, qy: float, qz: float, sx: float,
                 sy: float, sz: float, ex: float, ey: float, ez: float, ddq: float, wx: float,
                 wy: float, wz: float) -> tuple[float, float, float, float, float, float]:
    """A joint's own motion added to its body's: ``(p + s, q + e ddq + w x s)`` with ``s = e
    dq`` (``e`` the axis) and ``w`` the body's angular velocity."""
    return (px + sx, py + sy, pz + sz, qx + ex * ddq + (wy * sz - wz * sy),
            qy + ey * ddq + (wz * sx - wx * sz), qz + ez * ddq + (wx * sy - wy * sx))


@njit(cache=True, error_model="numpy", inline="always")
def _rnea_motion(table, dq, ddq, work, i):  # pragma: no cover - compiled
    """RNEA forward pass, joint ``i``: its spatial velocity and acceleration (the parent's
    moved to this joint's frame, plus the joint's own motion) into ``work``."""
    b = HW + i * JW
    w = i * WW
    par = int(table[b + J_PARENT])
    pl = placement(work, w)
    (wpx, wpy, wpz, vpx, vpy, vpz, lpx, lpy, lpz, apx, apy,
     apz) = _parent_motion(table, work, par)
    wx, wy, wz, vx, vy, vz = motion_to_child(pl, wpx, wpy, wpz, vpx, vpy, vpz)
    lx, ly, lz, aax, aay, aaz = motion_to_child(pl, lpx, lpy, lpz, apx, apy, apz)
    # plus the joint's own motion S dq, S ddq and the velocity product v x S dq
    ax, ay, az = vec3(table, b + J_AXIS)
    sx = ax * dq[i]
    sy = ay * dq[i]
    sz = az * dq[i]
    if int(table[b + J_TYPE]) == JOINT_PRISMATIC:  # linear: v += S dq, a += S ddq + w x S dq
        vx, vy, vz, aax, aay, aaz = _joint_rates(vx, vy, vz, aax, aay, aaz, sx, sy, sz,
                                                 ax, ay, az, ddq[i], wx, wy, wz)
    else:  # angular: w += S dq, alpha += S ddq + w x S dq (the new w), a += v x S dq
        wx, wy, wz, lx, ly, lz = _joint_rates(wx, wy, wz, lx, ly, lz, sx, sy, sz, ax, ay, az,
                                              ddq[i], wx + sx, wy + sy, wz + sz)
        aax = aax + (vy * sz - vz * sy)
        aay = aay + (vz * sx - vx * sz)
        aaz = aaz + (vx * sy - vy * sx)
    put6(work, w + W_OMEGA, wx, wy, wz, vx, vy, vz)  # spatial velocity (omega, v)
    put6(work, w + W_ALPHA, lx, ly, lz, aax, aay, aaz)  # spatial acceleration (alpha, a)


@njit(cache=True, error_model="numpy", inline="always")
def _rnea_body_force(table, work, i):  # pragma: no cover - compiled
    """RNEA forward pass, joint ``i``: the spatial force on the body it carries,
    ``f = I a + v x* (I v)``, from its velocity and acceleration in ``work``."""
    b = HW + i * JW
    w = i * WW
    wx, wy, wz = vec3(work, w + W_OMEGA)
    vx, vy, vz = vec3(work, w + W_VEL)
    lx, ly, lz = vec3(work, w + W_ALPHA)
    aax, aay, aaz = vec3(work, w + W_ACC)
    # the body's force f = I a + v x* (I v), I: mass m, centre of mass c, I_c about it
    m = table[b + J_MASS]
    cx, cy, cz = vec3(table, b + J_COM)
    ixx, ixy, ixz = vec3(table, b + J_INERTIA)
    iyy, iyz, izz = vec3(table, b + J_INERTIA + 3)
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
    put6(work, w + W_MOMENT,  # spatial force (moment, force)
         fax + ((wy * haz - wz * hay) + (vy * hlz - vz * hly)),
         fay + ((wz * hax - wx * haz) + (vz * hlx - vx * hlz)),
         faz + ((wx * hay - wy * hax) + (vx * hly - vy * hlx)),
         flx + (wy * hlz - wz * hly), fly + (wz * hlx - wx * hlz), flz + (wx * hly - wy * hlx))


@njit(cache=True, error_model="numpy", inline="always")
def _rnea_transmit(table, dq, ddq, tau, work, i):  # pragma: no cover - compiled
    """RNEA backward pass, joint ``i``: its torque (plus armature and friction) into ``tau``,
    its force added to its parent's in ``work``."""
    b = HW + i * JW
    w = i * WW
    nx, ny, nz = vec3(work, w + W_MOMENT)
    fx, fy, fz = vec3(work, w + W_FORCE)
    t = joint_projection(table, b, nx, ny, nz, fx, fy, fz)
    t = t + table[b + J_ARMATURE] * ddq[i]
    t = t + table[b + J_DAMPING] * dq[i]
    t = t + table[b + J_COULOMB] * coulomb_shape(dq[i], table[b + J_COULOMB_V])
    tau[i] = t
    par = int(table[b + J_PARENT])
    if par >= 0:
        mx, my, mz, gx, gy, gz = force_to_parent(placement(work, w), nx, ny, nz, fx, fy, fz)
        u = par * WW
        work[u + W_MOMENT] += mx
        work[u + W_MOMENT + 1] += my
        work[u + W_MOMENT + 2] += mz
        work[u + W_FORCE] += gx
        work[u + W_FORCE + 1] += gy
        work[u + W_FORCE + 2] += gz


@njit(cache=True, error_model="numpy", _nrt=False)
def _rnea_placed(table, dq, ddq, tau, work):  # pragma: no cover - compiled
    """RNEA after ``_place``: forward pass (velocities, accelerations, body forces), backward
    pass (joint torques, forces to the parents), then armature and friction."""
    n = int(table[H_N])
    for i in range(n):
        _rnea_motion(table, dq, ddq, work, i)
        _rnea_body_force(table, work, i)
    for i in range(n - 1, -1, -1):
        _rnea_transmit(table, dq, ddq, tau, work, i)


@njit(cache=True, error_model="numpy", _nrt=False)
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


@njit(cache=True, error_model="numpy", _nrt=False)
def rnea_batch(table, q, dq, ddq, tau, work):  # pragma: no cover - compiled
    """``rnea_into`` for each row of the ``(k, n)`` arrays ``q, dq, ddq`` into ``tau``."""
    for r in range(q.shape[0]):
        rnea_into(table, q[r], dq[r], ddq[r], tau[r], work)
