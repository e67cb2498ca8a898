/*
 * rfpt_rnea.c - the rigid-body table's inverse dynamics (see rfpt_rnea.h), a transcription of
 * rfpt.plants._rigid_body._place and _rnea_placed: the same operations in the same order.
 */
#include "rfpt_rnea.h"

#include <math.h>

#ifdef RFPT_USE_FLOAT
#define RNEA_SQRT sqrtf
#else
#define RNEA_SQRT sqrt
#endif

#define HW RFPT_RNEA_H_SIZE
#define JW RFPT_RNEA_J_SIZE
#define WW RFPT_RNEA_W_SIZE
#define J_TYPE RFPT_RNEA_J_TYPE
#define J_PARENT RFPT_RNEA_J_PARENT
#define J_AXIS RFPT_RNEA_J_AXIS
#define J_ROT RFPT_RNEA_J_ROTATION
#define J_POS RFPT_RNEA_J_TRANSLATION
#define J_MASS RFPT_RNEA_J_MASS
#define J_COM RFPT_RNEA_J_COM
#define J_INERTIA RFPT_RNEA_J_INERTIA
#define J_ARMATURE RFPT_RNEA_J_ARMATURE
#define J_DAMPING RFPT_RNEA_J_DAMPING
#define J_COULOMB RFPT_RNEA_J_COULOMB
#define J_COULOMB_V RFPT_RNEA_J_COULOMB_VELOCITY
#define W_ROT RFPT_RNEA_W_ROTATION
#define W_POS RFPT_RNEA_W_TRANSLATION
#define W_OMEGA RFPT_RNEA_W_OMEGA
#define W_VEL RFPT_RNEA_W_VELOCITY
#define W_ALPHA RFPT_RNEA_W_ALPHA
#define W_ACC RFPT_RNEA_W_ACCEL
#define W_MOMENT RFPT_RNEA_W_MOMENT
#define W_FORCE RFPT_RNEA_W_FORCE

typedef RFPT_REAL real;

static int joint_count(const real *table)
{
    real v = table[RFPT_RNEA_H_N_JOINTS];
    int n;
    if (!(v >= RFPT_C(1.0) && v <= (real)RFPT_RNEA_MAX_JOINTS))
        return -1;
    n = (int)v;
    return ((real)n == v) ? n : -1;
}

int rfpt_rnea_table_check(const real *table, size_t size)
{
    int n, i, k;
    if (table == NULL || size < HW)
        return RFPT_RNEA_BAD_COUNT;
    n = joint_count(table);
    if (n < 0)
        return RFPT_RNEA_BAD_COUNT;
    if (size != (size_t)RFPT_RNEA_SIZE(n))
        return RFPT_RNEA_BAD_SIZE;
    for (k = 0; k < (int)size; ++k)
        if (!isfinite(table[k]))
            return RFPT_RNEA_NONFINITE;
    for (i = 0; i < n; ++i) {
        const real *j = table + HW + i * JW;
        real t = j[J_TYPE], p = j[J_PARENT];
        if (!(t == RFPT_C(0.0) || t == RFPT_C(1.0) || t == RFPT_C(2.0)))
            return RFPT_RNEA_BAD_TYPE;
        if (!(p >= RFPT_C(-1.0) && p < (real)i && (real)(int)p == p))
            return RFPT_RNEA_BAD_PARENT;
        if (j[J_MASS] < RFPT_C(0.0) || j[J_ARMATURE] < RFPT_C(0.0) ||
            j[J_DAMPING] < RFPT_C(0.0) || j[J_COULOMB] < RFPT_C(0.0) ||
            j[J_COULOMB_V] < RFPT_C(0.0))
            return RFPT_RNEA_NONFINITE;
    }
    return RFPT_RNEA_OK;
}

/* phi(v, v_c) of rfpt_rnea.h (rfpt.plants._rigid_body.coulomb_shape) */
static real coulomb_shape(real v, real v_c)
{
    if (v_c > RFPT_C(0.0))
        return v / RNEA_SQRT(v * v + v_c * v_c);
    if (v > RFPT_C(0.0))
        return RFPT_C(1.0);
    if (v < RFPT_C(0.0))
        return RFPT_C(-1.0);
    return RFPT_C(0.0);
}

/* each joint's frame in its parent's (rfpt.plants._rigid_body._place) */
static void place(const real *table, int n, const real *q, real *work)
{
    int i;
    for (i = 0; i < n; ++i) {
        const real *b = table + HW + i * JW;
        real *w = work + i * WW;
        real ax = b[J_AXIS], ay = b[J_AXIS + 1], az = b[J_AXIS + 2];
        real e00 = b[J_ROT], e01 = b[J_ROT + 1], e02 = b[J_ROT + 2];
        real e10 = b[J_ROT + 3], e11 = b[J_ROT + 4], e12 = b[J_ROT + 5];
        real e20 = b[J_ROT + 6], e21 = b[J_ROT + 7], e22 = b[J_ROT + 8];
        if ((int)b[J_TYPE] == RFPT_RNEA_PRISMATIC) {
            real d = q[i];
            real dx = ax * d, dy = ay * d, dz = az * d;
            w[W_ROT] = e00;
            w[W_ROT + 1] = e01;
            w[W_ROT + 2] = e02;
            w[W_ROT + 3] = e10;
            w[W_ROT + 4] = e11;
            w[W_ROT + 5] = e12;
            w[W_ROT + 6] = e20;
            w[W_ROT + 7] = e21;
            w[W_ROT + 8] = e22;
            w[W_POS] = b[J_POS] + (e00 * dx + e01 * dy + e02 * dz);
            w[W_POS + 1] = b[J_POS + 1] + (e10 * dx + e11 * dy + e12 * dz);
            w[W_POS + 2] = b[J_POS + 2] + (e20 * dx + e21 * dy + e22 * dz);
        } else {
            real s, c, t;
            real r00, r01, r02, r10, r11, r12, r20, r21, r22;
            rfpt_sincos(q[i], &s, &c);
            t = RFPT_C(1.0) - c;
            r00 = c + t * ax * ax;
            r01 = t * ax * ay - s * az;
            r02 = t * ax * az + s * ay;
            r10 = t * ay * ax + s * az;
            r11 = c + t * ay * ay;
            r12 = t * ay * az - s * ax;
            r20 = t * az * ax - s * ay;
            r21 = t * az * ay + s * ax;
            r22 = c + t * az * az;
            w[W_ROT] = e00 * r00 + e01 * r10 + e02 * r20;
            w[W_ROT + 1] = e00 * r01 + e01 * r11 + e02 * r21;
            w[W_ROT + 2] = e00 * r02 + e01 * r12 + e02 * r22;
            w[W_ROT + 3] = e10 * r00 + e11 * r10 + e12 * r20;
            w[W_ROT + 4] = e10 * r01 + e11 * r11 + e12 * r21;
            w[W_ROT + 5] = e10 * r02 + e11 * r12 + e12 * r22;
            w[W_ROT + 6] = e20 * r00 + e21 * r10 + e22 * r20;
            w[W_ROT + 7] = e20 * r01 + e21 * r11 + e22 * r21;
            w[W_ROT + 8] = e20 * r02 + e21 * r12 + e22 * r22;
            w[W_POS] = b[J_POS];
            w[W_POS + 1] = b[J_POS + 1];
            w[W_POS + 2] = b[J_POS + 2];
        }
    }
}

/* forward pass, backward pass, armature and friction (rfpt.plants._rigid_body._rnea_placed) */
static void rnea_placed(const real *table, int n, const real *dq, const real *ddq, real *tau,
                        real *work)
{
    int i;
    for (i = 0; i < n; ++i) {
        const real *b = table + HW + i * JW;
        real *w = work + i * WW;
        int par = (int)b[J_PARENT];
        real r00 = w[W_ROT], r01 = w[W_ROT + 1], r02 = w[W_ROT + 2];
        real r10 = w[W_ROT + 3], r11 = w[W_ROT + 4], r12 = w[W_ROT + 5];
        real r20 = w[W_ROT + 6], r21 = w[W_ROT + 7], r22 = w[W_ROT + 8];
        real px = w[W_POS], py = w[W_POS + 1], pz = w[W_POS + 2];
        real wpx, wpy, wpz, vpx, vpy, vpz, lpx, lpy, lpz, apx, apy, apz;
        real tx, ty, tz, wx, wy, wz, vx, vy, vz, lx, ly, lz, aax, aay, aaz;
        real ax, ay, az, sx, sy, sz;
        real m, cx, cy, cz, ixx, ixy, ixz, iyy, iyz, izz;
        real flx, fly, flz, fax, fay, faz, hlx, hly, hlz, hax, hay, haz;
        if (par < 0) { /* the world: at rest, accelerating upwards against gravity */
            wpx = RFPT_C(0.0);
            wpy = RFPT_C(0.0);
            wpz = RFPT_C(0.0);
            vpx = RFPT_C(0.0);
            vpy = RFPT_C(0.0);
            vpz = RFPT_C(0.0);
            lpx = RFPT_C(0.0);
            lpy = RFPT_C(0.0);
            lpz = RFPT_C(0.0);
            apx = -table[RFPT_RNEA_H_GRAVITY];
            apy = -table[RFPT_RNEA_H_GRAVITY + 1];
            apz = -table[RFPT_RNEA_H_GRAVITY + 2];
        } else {
            const real *u = work + par * WW;
            wpx = u[W_OMEGA];
            wpy = u[W_OMEGA + 1];
            wpz = u[W_OMEGA + 2];
            vpx = u[W_VEL];
            vpy = u[W_VEL + 1];
            vpz = u[W_VEL + 2];
            lpx = u[W_ALPHA];
            lpy = u[W_ALPHA + 1];
            lpz = u[W_ALPHA + 2];
            apx = u[W_ACC];
            apy = u[W_ACC + 1];
            apz = u[W_ACC + 2];
        }
        /* the parent's motion at this joint's origin, in this joint's frame */
        tx = vpx + (wpy * pz - wpz * py);
        ty = vpy + (wpz * px - wpx * pz);
        tz = vpz + (wpx * py - wpy * px);
        wx = r00 * wpx + r10 * wpy + r20 * wpz;
        wy = r01 * wpx + r11 * wpy + r21 * wpz;
        wz = r02 * wpx + r12 * wpy + r22 * wpz;
        vx = r00 * tx + r10 * ty + r20 * tz;
        vy = r01 * tx + r11 * ty + r21 * tz;
        vz = r02 * tx + r12 * ty + r22 * tz;
        tx = apx + (lpy * pz - lpz * py);
        ty = apy + (lpz * px - lpx * pz);
        tz = apz + (lpx * py - lpy * px);
        lx = r00 * lpx + r10 * lpy + r20 * lpz;
        ly = r01 * lpx + r11 * lpy + r21 * lpz;
        lz = r02 * lpx + r12 * lpy + r22 * lpz;
        aax = r00 * tx + r10 * ty + r20 * tz;
        aay = r01 * tx + r11 * ty + r21 * tz;
        aaz = r02 * tx + r12 * ty + r22 * tz;
        /* plus the joint's own motion */
        ax = b[J_AXIS];
        ay = b[J_AXIS + 1];
        az = b[J_AXIS + 2];
        sx = ax * dq[i];
        sy = ay * dq[i];
        sz = az * dq[i];
        if ((int)b[J_TYPE] == RFPT_RNEA_PRISMATIC) {
            vx = vx + sx;
            vy = vy + sy;
            vz = vz + sz;
            aax = aax + ax * ddq[i] + (wy * sz - wz * sy);
            aay = aay + ay * ddq[i] + (wz * sx - wx * sz);
            aaz = aaz + az * ddq[i] + (wx * sy - wy * sx);
        } else {
            wx = wx + sx;
            wy = wy + sy;
            wz = wz + sz;
            lx = lx + ax * ddq[i] + (wy * sz - wz * sy);
            ly = ly + ay * ddq[i] + (wz * sx - wx * sz);
            lz = lz + az * ddq[i] + (wx * sy - wy * sx);
            aax = aax + (vy * sz - vz * sy);
            aay = aay + (vz * sx - vx * sz);
            aaz = aaz + (vx * sy - vy * sx);
        }
        w[W_OMEGA] = wx;
        w[W_OMEGA + 1] = wy;
        w[W_OMEGA + 2] = wz;
        w[W_VEL] = vx;
        w[W_VEL + 1] = vy;
        w[W_VEL + 2] = vz;
        w[W_ALPHA] = lx;
        w[W_ALPHA + 1] = ly;
        w[W_ALPHA + 2] = lz;
        w[W_ACC] = aax;
        w[W_ACC + 1] = aay;
        w[W_ACC + 2] = aaz;
        /* the body's force f = I a + v x* (I v) */
        m = b[J_MASS];
        cx = b[J_COM];
        cy = b[J_COM + 1];
        cz = b[J_COM + 2];
        ixx = b[J_INERTIA];
        ixy = b[J_INERTIA + 1];
        ixz = b[J_INERTIA + 2];
        iyy = b[J_INERTIA + 3];
        iyz = b[J_INERTIA + 4];
        izz = b[J_INERTIA + 5];
        flx = m * (aax + (ly * cz - lz * cy));
        fly = m * (aay + (lz * cx - lx * cz));
        flz = m * (aaz + (lx * cy - ly * cx));
        fax = (ixx * lx + ixy * ly + ixz * lz) + (cy * flz - cz * fly);
        fay = (ixy * lx + iyy * ly + iyz * lz) + (cz * flx - cx * flz);
        faz = (ixz * lx + iyz * ly + izz * lz) + (cx * fly - cy * flx);
        hlx = m * (vx + (wy * cz - wz * cy));
        hly = m * (vy + (wz * cx - wx * cz));
        hlz = m * (vz + (wx * cy - wy * cx));
        hax = (ixx * wx + ixy * wy + ixz * wz) + (cy * hlz - cz * hly);
        hay = (ixy * wx + iyy * wy + iyz * wz) + (cz * hlx - cx * hlz);
        haz = (ixz * wx + iyz * wy + izz * wz) + (cx * hly - cy * hlx);
        w[W_MOMENT] = fax + ((wy * haz - wz * hay) + (vy * hlz - vz * hly));
        w[W_MOMENT + 1] = fay + ((wz * hax - wx * haz) + (vz * hlx - vx * hlz));
        w[W_MOMENT + 2] = faz + ((wx * hay - wy * hax) + (vx * hly - vy * hlx));
        w[W_FORCE] = flx + (wy * hlz - wz * hly);
        w[W_FORCE + 1] = fly + (wz * hlx - wx * hlz);
        w[W_FORCE + 2] = flz + (wx * hly - wy * hlx);
    }
    for (i = n - 1; i >= 0; --i) {
        const real *b = table + HW + i * JW;
        const real *w = work + i * WW;
        real ax = b[J_AXIS], ay = b[J_AXIS + 1], az = b[J_AXIS + 2];
        real nx = w[W_MOMENT], ny = w[W_MOMENT + 1], nz = w[W_MOMENT + 2];
        real fx = w[W_FORCE], fy = w[W_FORCE + 1], fz = w[W_FORCE + 2];
        real t;
        int par;
        if ((int)b[J_TYPE] == RFPT_RNEA_PRISMATIC)
            t = ax * fx + ay * fy + az * fz;
        else
            t = ax * nx + ay * ny + az * nz;
        t = t + b[J_ARMATURE] * ddq[i];
        t = t + b[J_DAMPING] * dq[i];
        t = t + b[J_COULOMB] * coulomb_shape(dq[i], b[J_COULOMB_V]);
        tau[i] = t;
        par = (int)b[J_PARENT];
        if (par >= 0) {
            real r00 = w[W_ROT], r01 = w[W_ROT + 1], r02 = w[W_ROT + 2];
            real r10 = w[W_ROT + 3], r11 = w[W_ROT + 4], r12 = w[W_ROT + 5];
            real r20 = w[W_ROT + 6], r21 = w[W_ROT + 7], r22 = w[W_ROT + 8];
            real px = w[W_POS], py = w[W_POS + 1], pz = w[W_POS + 2];
            real gx = r00 * fx + r01 * fy + r02 * fz;
            real gy = r10 * fx + r11 * fy + r12 * fz;
            real gz = r20 * fx + r21 * fy + r22 * fz;
            real *u = work + par * WW;
            u[W_MOMENT] = u[W_MOMENT] + ((r00 * nx + r01 * ny + r02 * nz) + (py * gz - pz * gy));
            u[W_MOMENT + 1] =
                u[W_MOMENT + 1] + ((r10 * nx + r11 * ny + r12 * nz) + (pz * gx - px * gz));
            u[W_MOMENT + 2] =
                u[W_MOMENT + 2] + ((r20 * nx + r21 * ny + r22 * nz) + (px * gy - py * gx));
            u[W_FORCE] = u[W_FORCE] + gx;
            u[W_FORCE + 1] = u[W_FORCE + 1] + gy;
            u[W_FORCE + 2] = u[W_FORCE + 2] + gz;
        }
    }
}

int rfpt_rnea(const real *table, const real *q, const real *dq, const real *ddq, real *tau)
{
    real work[RFPT_RNEA_MAX_JOINTS * WW];
    int n = joint_count(table);
    if (n < 0)
        return RFPT_RNEA_BAD_COUNT;
    place(table, n, q, work);
    rnea_placed(table, n, dq, ddq, tau, work);
    return RFPT_RNEA_OK;
}

void rfpt_rnea_model(const real *params, int n, const real *ddq, const real *dq, const real *q,
                     real *tau, void *ctx)
{
    const real *table = ctx != NULL ? (const real *)ctx : params;
    if (table == NULL || joint_count(table) != n)
        return;
    (void)rfpt_rnea(table, q, dq, ddq, tau);
}
