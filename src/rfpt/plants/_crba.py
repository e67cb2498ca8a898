"""The rigid-body table's compiled joint-space inertia matrix (CRBA, the composite rigid body
algorithm) and forward dynamics: ``ddq = H(q)^-1 (tau - RNEA(q, dq, 0))`` with ``H`` the
joint-space inertia matrix (armature on its diagonal) and a Cholesky factorization; RNEA and
the equation it solves are ``rfpt.plants._rnea``'s.  Compiled without numba's reference counting
(``_nrt=False``; nothing is allocated), as ``rfpt.plants._table_loop`` says why."""

from __future__ import annotations

import math

from numba import njit

from ._rigid_body_layout import (
    COMPOSITE,
    H_N,
    HW,
    J_ARMATURE,
    J_AXIS,
    J_COM,
    J_INERTIA,
    J_MASS,
    J_PARENT,
    J_TYPE,
    JOINT_PRISMATIC,
    JW,
    WW,
)
from ._rnea import _place, _rnea_placed, force_to_parent, joint_projection, placement, vec3

__all__ = ["crba_into", "forward_dynamics_batch", "forward_dynamics_into", "mass_matrix_batch"]


@njit(cache=True, error_model="numpy", inline="always")
def _crba_body(table, work, cb, i):  # pragma: no cover - compiled
    """CRBA, joint ``i``: the body it carries as a composite body (mass, first moment,
    inertia about the joint origin) into its slot of the CRBA section ``cb`` of ``work``."""
    b = HW + i * JW
    k = cb + i * COMPOSITE
    m = table[b + J_MASS]
    cx, cy, cz = vec3(table, b + J_COM)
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


@njit(cache=True, error_model="numpy", inline="always")
def _composite(work, k):  # pragma: no cover - compiled
    """The composite body at ``work[k]`` (``_crba_body``'s layout): mass, first moment,
    inertia about the joint's origin (``xx xy xz yy yz zz``)."""
    return (work[k], work[k + 1], work[k + 2], work[k + 3], work[k + 4], work[k + 5],
            work[k + 6], work[k + 7], work[k + 8], work[k + 9])


@njit(cache=True, error_model="numpy", inline="always")
def _crba_column(table, work, hm, ldh, cb, i):  # pragma: no cover - compiled
    """CRBA, joint ``i``: ``F = I S`` of its composite body, ``H[i, i]`` (with the armature)
    and ``H[i, j] = H[j, i]`` for each ancestor ``j`` into ``hm``."""
    b = HW + i * JW
    k = cb + i * COMPOSITE
    m, hx, hy, hz, ixx, ixy, ixz, iyy, iyz, izz = _composite(work, k)
    ax, ay, az = vec3(table, b + J_AXIS)
    # F = I S: revolute S = (a, 0): (I_o a, a x h); prismatic S = (0, a): (h x a, m a)
    if int(table[b + J_TYPE]) == JOINT_PRISMATIC:
        nx = hy * az - hz * ay
        ny = hz * ax - hx * az
        nz = hx * ay - hy * ax
        fx = m * ax
        fy = m * ay
        fz = m * az
    else:
        nx = ixx * ax + ixy * ay + ixz * az
        ny = ixy * ax + iyy * ay + iyz * az
        nz = ixz * ax + iyz * ay + izz * az
        fx = ay * hz - az * hy
        fy = az * hx - ax * hz
        fz = ax * hy - ay * hx
    hm[i * ldh + i] = joint_projection(table, b, nx, ny, nz, fx, fy, fz) + table[b + J_ARMATURE]
    j = i
    par = int(table[b + J_PARENT])
    while par >= 0:  # F to each ancestor's frame: H[i, j] = S_j^T F
        nx, ny, nz, fx, fy, fz = force_to_parent(placement(work, j * WW), nx, ny, nz, fx, fy,
                                                 fz)
        j = par
        bj = HW + j * JW
        v = joint_projection(table, bj, nx, ny, nz, fx, fy, fz)
        hm[i * ldh + j] = v
        hm[j * ldh + i] = v
        par = int(table[bj + J_PARENT])


@njit(cache=True, error_model="numpy", inline="always")
def _crba_fold(table, work, cb, i):  # pragma: no cover - compiled
    """CRBA, joint ``i``: its composite body added to its parent's (in the parent's frame)."""
    b = HW + i * JW
    k = cb + i * COMPOSITE
    m, hx, hy, hz, ixx, ixy, ixz, iyy, iyz, izz = _composite(work, k)
    par = int(table[b + J_PARENT])
    if par >= 0:  # the composite body into the parent's (frame of the parent)
        r00, r01, r02, r10, r11, r12, r20, r21, r22, px, py, pz = placement(work, i * WW)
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


@njit(cache=True, error_model="numpy", _nrt=False)
def _crba_placed(table, work, hm, ldh):  # pragma: no cover - compiled
    """CRBA after ``_place``: the joint-space inertia matrix (armature on the diagonal) into
    ``hm[i * ldh + j]``; the composite bodies go to the CRBA section of ``work``."""
    n = int(table[H_N])
    cb = n * WW
    for i in range(n):  # entries of joints on different branches stay 0
        for j in range(n):
            hm[i * ldh + j] = 0.0
    for i in range(n):
        _crba_body(table, work, cb, i)
    for i in range(n - 1, -1, -1):
        _crba_column(table, work, hm, ldh, cb, i)
        _crba_fold(table, work, cb, i)


@njit(cache=True, error_model="numpy", _nrt=False)
def crba_into(table, q, hm, work):  # pragma: no cover - compiled
    """Joint-space inertia matrix ``H(q)`` (armature on the diagonal) into the ``n x n`` array
    ``hm``; ``work`` as for ``rnea_into``."""
    _place(table, q, work)
    n = int(table[H_N])
    _crba_placed(table, work, hm.reshape(n * n), n)


@njit(cache=True, error_model="numpy", _nrt=False)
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


@njit(cache=True, error_model="numpy", _nrt=False)
def forward_dynamics_batch(table, q, dq, tau, ddq, work):  # pragma: no cover - compiled
    """``forward_dynamics_into`` for each row of the ``(k, n)`` arrays into ``ddq``."""
    for r in range(q.shape[0]):
        forward_dynamics_into(table, q[r], dq[r], tau[r], ddq[r], work)


@njit(cache=True, error_model="numpy", _nrt=False)
def mass_matrix_batch(table, q, hm, work):  # pragma: no cover - compiled
    """``crba_into`` for each row of the ``(k, n)`` array ``q`` into ``hm`` (``(k, n, n)``)."""
    for r in range(q.shape[0]):
        crba_into(table, q[r], hm[r], work)
