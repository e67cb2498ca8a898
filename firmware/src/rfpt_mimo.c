/*
 * rfpt_mimo.c - the n-joint RFPT controller, C99 transcription of
 * rfpt.robots._controller.joint_rfpt_step (docs/robots.md §1), operation for operation, so that
 * double-precision results are bit-equal to Python (tests/test_robots_firmware.py); with
 * RFPT_USE_FLOAT everything is float, within the tolerance docs/robots.md states.  Build with
 * -ffp-contract=off (or -std=c99) and without -ffast-math (see docs/firmware.md).
 */
#include "rfpt_mimo.h"

#include <math.h>
#include <string.h>

/* REAL: double, or float with RFPT_USE_FLOAT (rfpt_mimo.h); LIT: a literal of that type */
#define REAL RFPT_MIMO_REAL
#define LIT(x) RFPT_MIMO_C(x)
#ifdef RFPT_USE_FLOAT
#define FABS fabsf
#define TANH tanhf
#define SQRT sqrtf
#else
#define FABS fabs
#define TANH tanh
#define SQRT sqrt
#endif

#define P_N RFPT_MIMO_P_N_JOINTS
#define J(s, j, f) ((s)[RFPT_MIMO_S_SIZE + (j) * RFPT_MIMO_J_SIZE + (f)])
#define PJ(p, j, f) ((p)[RFPT_MIMO_P_SIZE + (j) * RFPT_MIMO_PJ_SIZE + (f)])

size_t rfpt_mimo_params_size(int n_joints)
{
    return (size_t)RFPT_MIMO_P_SIZE + (size_t)n_joints * RFPT_MIMO_PJ_SIZE;
}

size_t rfpt_mimo_state_size(int n_joints)
{
    return 2u * ((size_t)RFPT_MIMO_S_SIZE + (size_t)n_joints * RFPT_MIMO_J_SIZE);
}

/* ---- parameter check (robots/_controller.py JointRFPTConfig) ----------------------------- */
static int positive(REAL x) { return isfinite(x) && x > LIT(0.0); }

static int one_of(REAL x, int n) /* an integer code 0..n-1 */
{
    int i;
    for (i = 0; i < n; ++i)
        if (x == (REAL)i)
            return 1;
    return 0;
}

#define MIMO_BAD(i) return (int)(i) + 1

int rfpt_mimo_params_check(const REAL *p)
{
    int n, order, i, j;
    const REAL *g;
    if (p == NULL)
        return -1;
    if (!(p[P_N] >= LIT(1.0) && p[P_N] <= (REAL)RFPT_MAX_JOINTS && p[P_N] == (REAL)(int)p[P_N]))
        MIMO_BAD(P_N);
    n = (int)p[P_N];
    if (!one_of(p[RFPT_MIMO_P_VARIANT], 3))
        MIMO_BAD(RFPT_MIMO_P_VARIANT);
    if (!(p[RFPT_MIMO_P_ORDER] >= LIT(1.0) && p[RFPT_MIMO_P_ORDER] <= (REAL)RFPT_MIMO_MAX_ORDER
          && p[RFPT_MIMO_P_ORDER] == (REAL)(int)p[RFPT_MIMO_P_ORDER]))
        MIMO_BAD(RFPT_MIMO_P_ORDER);
    order = (int)p[RFPT_MIMO_P_ORDER];
    if (!one_of(p[RFPT_MIMO_P_DEFORMATION], 2))
        MIMO_BAD(RFPT_MIMO_P_DEFORMATION);
    if (!one_of(p[RFPT_MIMO_P_SIGMOID], 2))
        MIMO_BAD(RFPT_MIMO_P_SIGMOID);
    if (!positive(p[RFPT_MIMO_P_K_C]))
        MIMO_BAD(RFPT_MIMO_P_K_C);
    if (!(p[RFPT_MIMO_P_B_C] == LIT(1.0) || p[RFPT_MIMO_P_B_C] == LIT(-1.0)))
        MIMO_BAD(RFPT_MIMO_P_B_C);
    for (i = RFPT_MIMO_P_A_C; i <= RFPT_MIMO_P_H_LIMIT; ++i) /* A_c, dt, h_limit */
        if (!positive(p[i]))
            MIMO_BAD(i);
    for (i = RFPT_MIMO_P_FILTER_POSITION; i <= RFPT_MIMO_P_ADAPTIVE; ++i)
        if (!one_of(p[i], 2))
            MIMO_BAD(i);
    if (!one_of(p[RFPT_MIMO_P_MODEL_KIND], 3)) /* external, arm2, siso */
        MIMO_BAD(RFPT_MIMO_P_MODEL_KIND);
    for (i = RFPT_MIMO_P_MODEL; i < RFPT_MIMO_P_GUARDS; ++i) /* arm model, compartments */
        if (!isfinite(p[i]))
            MIMO_BAD(i);
    if (!positive(p[RFPT_MIMO_P_FILTER_QV + 5]))
        MIMO_BAD(RFPT_MIMO_P_FILTER_QV + 5);
    if (!positive(p[RFPT_MIMO_P_FILTER_ACC + 5]))
        MIMO_BAD(RFPT_MIMO_P_FILTER_ACC + 5);
    g = p + RFPT_MIMO_P_GUARDS;
    for (i = 0; i <= RFPT_MIMO_G_REARM_CYCLES; ++i) {
        int count = i == RFPT_MIMO_G_GROWTH_CYCLES || i == RFPT_MIMO_G_MAX_SATURATED;
        int ok = i == RFPT_MIMO_G_REARM_CYCLES ? (g[i] >= LIT(0.0) && g[i] <= LIT(2147483647.0))
                 : count ? (g[i] >= LIT(1.0) && g[i] <= LIT(2147483647.0))
                         : g[i] > LIT(0.0); /* NaN fails; INFINITY: the guard is off */
        if (!ok)
            MIMO_BAD(RFPT_MIMO_P_GUARDS + i);
    }
    for (j = 0; j < n; ++j)
        for (i = 0; i < RFPT_MIMO_PJ_SIZE; ++i) {
            REAL x = PJ(p, j, i);
            int gain = i >= RFPT_MIMO_PJ_GAINS && i < RFPT_MIMO_PJ_GAINS + order;
            if (gain ? !positive(x) : !isfinite(x))
                MIMO_BAD(RFPT_MIMO_P_SIZE + j * RFPT_MIMO_PJ_SIZE + i);
        }
    return 0;
}

#undef MIMO_BAD

/* ---- eq. 32a/32b (blocks/_differences.py) ------------------------------------------------ */
static REAL backward_velocity(const REAL *h, REAL dt)
{
    return (LIT(3.0) * h[0] - LIT(4.0) * h[1] + h[2]) / (LIT(2.0) * dt);
}

static REAL backward_acceleration(const REAL *h, REAL dt)
{
    return (LIT(2.0) * h[0] - LIT(5.0) * h[1] + LIT(4.0) * h[2] - h[3]) / (dt * dt);
}

static void push_position(REAL *h, REAL q)
{
    int i;
    for (i = RFPT_MIMO_HISTORY - 1; i > 0; --i)
        h[i] = h[i - 1];
    h[0] = q;
}

/* ---- eq. 22/29/30: double compartment (blocks/_compartment.py) --------------------------- */
static REAL compartment(const REAL *c, REAL *x, REAL u)
{
    /* c = phi00, phi10, phi11, gamma0, gamma1, 1/tau */
    REAL s1 = c[0] * x[0] + c[3] * u;
    REAL s2 = c[1] * x[0] + c[2] * x[1] + c[4] * u;
    x[0] = s1;
    x[1] = s2;
    return s2 * c[5];
}

static void compartment_rest(const REAL *c, REAL *x, REAL u0)
{
    REAL tau = LIT(1.0) / c[5];
    x[0] = tau * u0;
    x[1] = tau * u0;
}

/* ---- eq. 14 / eq. 7: prescription (blocks/_prescription.py) ------------------------------- */
static void integrate_error(REAL *integrals, REAL e, REAL dt, int n_integrals)
{
    REAL prev = e;
    int i;
    for (i = 0; i < n_integrals; ++i) {
        integrals[i] += prev * dt;
        prev = integrals[i];
    }
}

static REAL desired_acceleration(REAL nominal, REAL de, REAL e, const REAL *integrals,
                                 const REAL *gains, int order)
{
    REAL acc = nominal + gains[0] * de;
    int l;
    if (order >= 2)
        acc += gains[1] * e;
    for (l = 2; l < order; ++l)
        acc += gains[l] * integrals[l - 2];
    return acc;
}

/* ---- eq. 15 (blocks/_deformation.py) ------------------------------------------------------ */
static REAL deformation(REAL def_prev, REAL real_prev, REAL des, REAL k_c, REAL b_c, REAL a_c)
{
    return (def_prev + k_c) * (LIT(1.0) + b_c * TANH(a_c * (real_prev - des))) - k_c;
}

/* ---- docs/robots.md §1, eqs. 2.7-2.10: the projection form -------------------------------- */
static REAL sigmoid(int kind, REAL z)
{
    if (kind == 0)
        return TANH(z);
    return z / (LIT(1.0) + FABS(z));
}

static REAL projection_deformation(const REAL *p, REAL *s, int n)
{
    REAL norm2 = LIT(0.0), norm, b, kc_over_norm;
    int j;
    for (j = 0; j < n; ++j) {
        REAL hj = J(s, j, RFPT_MIMO_J_DDQ_REAL_USED) - J(s, j, RFPT_MIMO_J_DDQ_DES);
        norm2 += hj * hj;
    }
    norm = SQRT(norm2);
    if (!(norm >= p[RFPT_MIMO_P_H_LIMIT])) {
        for (j = 0; j < n; ++j)
            J(s, j, RFPT_MIMO_J_DDQ_DEF) = J(s, j, RFPT_MIMO_J_DDQ_DEF_USED);
        return norm;
    }
    b = p[RFPT_MIMO_P_B_C] * sigmoid((int)p[RFPT_MIMO_P_SIGMOID], p[RFPT_MIMO_P_A_C] * norm);
    kc_over_norm = p[RFPT_MIMO_P_K_C] / norm;
    for (j = 0; j < n; ++j) {
        REAL hj = J(s, j, RFPT_MIMO_J_DDQ_REAL_USED) - J(s, j, RFPT_MIMO_J_DDQ_DES);
        J(s, j, RFPT_MIMO_J_DDQ_DEF) = (LIT(1.0) + b) * J(s, j, RFPT_MIMO_J_DDQ_DEF_USED)
                                       + b * kc_over_norm * hj;
    }
    return norm;
}

/* ---- sin/cos, bit-equal to robots/_trig.py (fdlibm: e_rem_pio2.c, k_sin.c, k_cos.c) ------ */
#ifdef RFPT_USE_FLOAT
void rfpt_mimo_sincos(float x, float *s, float *c)
{
    *s = sinf(x);
    *c = cosf(x);
}
#else
#define TRIG_REDUCTION_LIMIT 1.6e6
#define TRIG_PIO4 0.7853981633974483
#define TRIG_TINY 7.450580596923828125e-09 /* 2^-27 */
#define TRIG_INVPIO2 6.36619772367581382433e-01
#define TRIG_PIO2_1 1.57079632673412561417e+00
#define TRIG_PIO2_1T 6.07710050650619224932e-11
#define TRIG_PIO2_2 6.07710050630396597660e-11
#define TRIG_PIO2_2T 2.02226624879595063154e-21
#define TRIG_PIO2_3 2.02226624871116645580e-21
#define TRIG_PIO2_3T 8.47842766036889956997e-32
#define TRIG_CANCEL_2 1.52587890625e-05 /* 2^-16 */
#define TRIG_CANCEL_3 1.7763568394002505e-15 /* 2^-49 */

static double kernel_sin(double x, double y)
{
    const double S1 = -1.66666666666666324348e-01, S2 = 8.33333333332248946124e-03,
                 S3 = -1.98412698298579493134e-04, S4 = 2.75573137070700676789e-06,
                 S5 = -2.50507602534068634195e-08, S6 = 1.58969099521155010221e-10;
    double z = x * x;
    double w = z * z;
    double r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    double v = z * x;
    return x - ((z * (0.5 * y - v * r) - y) - v * S1);
}

static double kernel_cos(double x, double y)
{
    const double C1 = 4.16666666666666019037e-02, C2 = -1.38888888888741095749e-03,
                 C3 = 2.48015872894767294178e-05, C4 = -2.75573143513906633035e-07,
                 C5 = 2.08757232129817482790e-09, C6 = -1.13596475577881948265e-11;
    double z = x * x;
    double w = z * z;
    double r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    double hz = 0.5 * z;
    w = 1.0 - hz;
    return w + (((1.0 - w) - hz) + (z * r - x * y));
}

static long reduce_pio2(double x, double *y0_out, double *y1_out)
{
    double t = fabs(x);
    long n = (long)(t * TRIG_INVPIO2 + 0.5);
    double fn = (double)n;
    double r = t - fn * TRIG_PIO2_1;
    double w = fn * TRIG_PIO2_1T;
    double y0 = r - w, y1, u;
    if (fabs(y0) < t * TRIG_CANCEL_2) {
        u = r;
        w = fn * TRIG_PIO2_2;
        r = u - w;
        w = fn * TRIG_PIO2_2T - ((u - r) - w);
        y0 = r - w;
        if (fabs(y0) < t * TRIG_CANCEL_3) {
            u = r;
            w = fn * TRIG_PIO2_3;
            r = u - w;
            w = fn * TRIG_PIO2_3T - ((u - r) - w);
            y0 = r - w;
        }
    }
    y1 = (r - y0) - w;
    if (x < 0.0) {
        *y0_out = -y0;
        *y1_out = -y1;
        return -n;
    }
    *y0_out = y0;
    *y1_out = y1;
    return n;
}

void rfpt_mimo_sincos(double x, double *s, double *c)
{
    double t = fabs(x), y0, y1, sk, ck;
    long n;
    if (t <= TRIG_PIO4) {
        if (t < TRIG_TINY) {
            *s = x;
            *c = 1.0;
            return;
        }
        *s = kernel_sin(x, 0.0);
        *c = kernel_cos(x, 0.0);
        return;
    }
    if (!(t <= TRIG_REDUCTION_LIMIT)) {
        *s = sin(x);
        *c = cos(x);
        return;
    }
    n = reduce_pio2(x, &y0, &y1);
    sk = kernel_sin(y0, y1);
    ck = kernel_cos(y0, y1);
    switch (n & 3) {
    case 0:
        *s = sk;
        *c = ck;
        break;
    case 1:
        *s = ck;
        *c = -sk;
        break;
    case 2:
        *s = -sk;
        *c = -ck;
        break;
    default:
        *s = -ck;
        *c = sk;
        break;
    }
}
#endif /* RFPT_USE_FLOAT */

/* ---- docs/robots.md §3: the benchmark arm (robots/_arm2.py) ------------------------------ */
void rfpt_mimo_arm2_inverse(const REAL *p, REAL q2, REAL dq1, REAL dq2, REAL ddq1,
                            REAL ddq2, REAL *tau1, REAL *tau2)
{
    REAL c2, s2;
    rfpt_mimo_sincos(q2, &s2, &c2);
    REAL h12 = p[RFPT_MIMO_ARM2_A2] + p[RFPT_MIMO_ARM2_A3] * c2 + p[RFPT_MIMO_ARM2_A4] * s2;
    REAL h11 = p[RFPT_MIMO_ARM2_A1] + LIT(2.0) * p[RFPT_MIMO_ARM2_A3] * c2
               + LIT(2.0) * p[RFPT_MIMO_ARM2_A4] * s2;
    REAL h22 = p[RFPT_MIMO_ARM2_A2];
    REAL h = p[RFPT_MIMO_ARM2_A3] * s2 - p[RFPT_MIMO_ARM2_A4] * c2;
    REAL fv = p[RFPT_MIMO_ARM2_FV];
    REAL b1 = -h * dq2 * dq1 - h * (dq1 + dq2) * dq2 + fv * dq1;
    REAL b2 = h * dq1 * dq1 + fv * dq2;
    *tau1 = h11 * ddq1 + h12 * ddq2 + b1;
    *tau2 = h12 * ddq1 + h22 * ddq2 + b2;
}

static void model_torques(const REAL *p, const REAL *s, int n, REAL *tau,
                          rfpt_mimo_model_fn model, void *ctx)
{
    int j;
    if (model != NULL) {
        REAL q[RFPT_MAX_JOINTS], dq[RFPT_MAX_JOINTS], ddq[RFPT_MAX_JOINTS];
        for (j = 0; j < n; ++j) {
            q[j] = J(s, j, RFPT_MIMO_J_Q_USED);
            dq[j] = J(s, j, RFPT_MIMO_J_DQ_USED);
            ddq[j] = J(s, j, RFPT_MIMO_J_DDQ_DEF);
        }
        model(n, q, dq, ddq, tau, ctx);
        return;
    }
    if ((int)p[RFPT_MIMO_P_MODEL_KIND] == RFPT_MIMO_MODEL_ARM2 && n == 2) {
        rfpt_mimo_arm2_inverse(p + RFPT_MIMO_P_MODEL, J(s, 1, RFPT_MIMO_J_Q_USED),
                               J(s, 0, RFPT_MIMO_J_DQ_USED), J(s, 1, RFPT_MIMO_J_DQ_USED),
                               J(s, 0, RFPT_MIMO_J_DDQ_DEF), J(s, 1, RFPT_MIMO_J_DDQ_DEF),
                               &tau[0], &tau[1]);
        return;
    }
    for (j = 0; j < n; ++j)
        tau[j] = J(s, j, RFPT_MIMO_J_DDQ_DEF);
}

/* ---- runtime guards (controllers/_guards.py, robots/_controller.py _divergence_guards) ---- */
static int implausible_jump(REAL q, REAL q_prev, REAL q_prev2, REAL max_jump)
{
    return FABS(q - (LIT(2.0) * q_prev - q_prev2)) > max_jump;
}

static int deformation_out_of_bounds(REAL q_def, REAL q_des, REAL max_deformation)
{
    return FABS(q_def - q_des) > max_deformation;
}

static REAL growth_count(REAL deviation, REAL previous, REAL count, REAL floor_)
{
    if (deviation > floor_ && deviation > previous)
        return count + LIT(1.0);
    return LIT(0.0);
}

static int tracking_error_trips(REAL e, REAL max_error, REAL hold)
{
    return hold == LIT(0.0) && FABS(e) > max_error;
}

static REAL saturation_count(REAL u, REAL u_limit, REAL count)
{
    return FABS(u) >= u_limit ? count + LIT(1.0) : LIT(0.0);
}

static int divergence_guards(const REAL *p, REAL *s, int n, REAL max_abs_e)
{
    const REAL *g = p + RFPT_MIMO_P_GUARDS;
    REAL deviation = LIT(0.0);
    int out_of_bounds = 0, trips, j;
    for (j = 0; j < n; ++j) {
        REAL d = FABS(J(s, j, RFPT_MIMO_J_DDQ_DEF) - J(s, j, RFPT_MIMO_J_DDQ_DES));
        if (!(d <= deviation))
            deviation = d;
        if (deformation_out_of_bounds(J(s, j, RFPT_MIMO_J_DDQ_DEF), J(s, j, RFPT_MIMO_J_DDQ_DES),
                                      g[RFPT_MIMO_G_MAX_DEFORMATION]))
            out_of_bounds = 1;
    }
    s[RFPT_MIMO_S_GROWTH] = growth_count(deviation, s[RFPT_MIMO_S_DEVIATION],
                                         s[RFPT_MIMO_S_GROWTH], g[RFPT_MIMO_G_GROWTH_FLOOR]);
    s[RFPT_MIMO_S_DEVIATION] = deviation;
    trips = tracking_error_trips(max_abs_e, g[RFPT_MIMO_G_MAX_ERROR], s[RFPT_MIMO_S_ERROR_HOLD]);
    if (max_abs_e <= g[RFPT_MIMO_G_MAX_ERROR]) /* back within the bound: the guard re-arms */
        s[RFPT_MIMO_S_ERROR_HOLD] = LIT(0.0);
    if (out_of_bounds)
        return RFPT_MIMO_FAULT_DEFORMATION_BOUND;
    if (s[RFPT_MIMO_S_GROWTH] >= g[RFPT_MIMO_G_GROWTH_CYCLES])
        return RFPT_MIMO_FAULT_DEFORMATION_DIVERGING;
    if (trips)
        return RFPT_MIMO_FAULT_TRACKING_ERROR;
    return RFPT_MIMO_FAULT_NONE;
}

/* ---- one cycle (robots/_controller.py joint_rfpt_step) ----------------------------------- */
int rfpt_mimo_step(const REAL *p, REAL *s, const REAL *q, const REAL *q_nom,
                   const REAL *dq_nom, const REAL *ddq_nom, REAL *tau,
                   rfpt_mimo_model_fn model, void *ctx)
{
    int n = (int)p[P_N];
    size_t core = (size_t)RFPT_MIMO_S_SIZE + (size_t)n * RFPT_MIMO_J_SIZE;
    int started = s[RFPT_MIMO_S_STARTED] != LIT(0.0);
    int fault = RFPT_MIMO_FAULT_NONE, substituted = 0, lost = 0, first, projection, ok;
    int variant = (int)p[RFPT_MIMO_P_VARIANT], order = (int)p[RFPT_MIMO_P_ORDER];
    int filtered = variant != 0, aligned = variant == 2;
    int filter_q = filtered && p[RFPT_MIMO_P_FILTER_POSITION] != LIT(0.0);
    int filter_dq = filtered && p[RFPT_MIMO_P_FILTER_VELOCITY] != LIT(0.0);
    REAL dt = p[RFPT_MIMO_P_DT];
    const REAL *fqv = p + RFPT_MIMO_P_FILTER_QV, *facc = p + RFPT_MIMO_P_FILTER_ACC;
    const REAL *g = p + RFPT_MIMO_P_GUARDS;
    REAL max_abs_e = LIT(0.0), max_abs_tau = LIT(0.0);
    int j, i, fallback;

    if (n < 1 || n > RFPT_MAX_JOINTS)
        return RFPT_MIMO_FAULT_NONFINITE_OUTPUT;
    for (j = 0; j < n; ++j) { /* measurement front-end per joint (SISO rules) */
        int finite = isfinite(q[j]);
        J(s, j, RFPT_MIMO_J_FAULT) = RFPT_MIMO_FAULT_NONE;
        if (finite && !(started && implausible_jump(q[j], J(s, j, RFPT_MIMO_J_HIST),
                                                    J(s, j, RFPT_MIMO_J_HIST + 1),
                                                    g[RFPT_MIMO_G_MAX_JUMP]))) {
            J(s, j, RFPT_MIMO_J_MISSED) = LIT(0.0);
            J(s, j, RFPT_MIMO_J_Q_IN) = q[j];
        } else {
            int jf = !finite ? RFPT_MIMO_FAULT_NONFINITE_MEASUREMENT
                             : RFPT_MIMO_FAULT_IMPLAUSIBLE_MEASUREMENT;
            J(s, j, RFPT_MIMO_J_MISSED) += LIT(1.0);
            if (!started || J(s, j, RFPT_MIMO_J_MISSED) > RFPT_MIMO_MAX_SUBSTITUTED)
                lost = 1;
            J(s, j, RFPT_MIMO_J_Q_IN) = LIT(2.0) * J(s, j, RFPT_MIMO_J_HIST)
                                        - J(s, j, RFPT_MIMO_J_HIST + 1);
            J(s, j, RFPT_MIMO_J_FAULT) = jf;
            substituted = 1;
            fault = jf;
        }
    }
    if (lost) {
        s[RFPT_MIMO_S_STARTED] = LIT(0.0);
        s[RFPT_MIMO_S_FAULT] = RFPT_MIMO_FAULT_MEASUREMENT_LOST;
        for (j = 0; j < n; ++j)
            tau[j] = J(s, j, RFPT_MIMO_J_U_LAST);
        return RFPT_MIMO_FAULT_MEASUREMENT_LOST;
    }
    first = !started;
    if (first) { /* quiet past (docs/conventions.md §3.5) */
        for (j = 0; j < n; ++j) {
            for (i = 0; i < RFPT_MIMO_HISTORY; ++i)
                J(s, j, RFPT_MIMO_J_HIST + i) = J(s, j, RFPT_MIMO_J_Q_IN);
            compartment_rest(fqv, &J(s, j, RFPT_MIMO_J_F_Q), J(s, j, RFPT_MIMO_J_Q_IN));
            compartment_rest(fqv, &J(s, j, RFPT_MIMO_J_F_QN), q_nom[j]);
            compartment_rest(fqv, &J(s, j, RFPT_MIMO_J_F_DQN), dq_nom[j]);
        }
    }
    memcpy(s + core, s, core * sizeof(REAL)); /* the pre-cycle state, for a rollback */

    for (j = 0; j < n; ++j) { /* error rule and prescription per joint */
        const REAL *gains = &PJ(p, j, RFPT_MIMO_PJ_GAINS);
        REAL qm = J(s, j, RFPT_MIMO_J_Q_IN), dq_raw, ddq_raw, q_used, dq_used, q_ref, dq_ref;
        REAL e, de;
        push_position(&J(s, j, RFPT_MIMO_J_HIST), qm);
        dq_raw = backward_velocity(&J(s, j, RFPT_MIMO_J_HIST), dt);
        ddq_raw = backward_acceleration(&J(s, j, RFPT_MIMO_J_HIST), dt);
        q_used = filter_q ? compartment(fqv, &J(s, j, RFPT_MIMO_J_F_Q), qm) : qm;
        dq_used = filter_dq ? compartment(fqv, &J(s, j, RFPT_MIMO_J_F_DQ), dq_raw) : dq_raw;
        q_ref = q_nom[j];
        dq_ref = dq_nom[j];
        if (aligned) {
            if (filter_q)
                q_ref = compartment(fqv, &J(s, j, RFPT_MIMO_J_F_QN), q_nom[j]);
            if (filter_dq)
                dq_ref = compartment(fqv, &J(s, j, RFPT_MIMO_J_F_DQN), dq_nom[j]);
        }
        e = q_ref - q_used;
        de = dq_ref - dq_used;
        if (!(FABS(e) <= max_abs_e))
            max_abs_e = FABS(e);
        integrate_error(&J(s, j, RFPT_MIMO_J_INTEGRALS), e, dt, order - 2 > 0 ? order - 2 : 0);
        J(s, j, RFPT_MIMO_J_Q_USED) = q_used;
        J(s, j, RFPT_MIMO_J_DQ_RAW) = dq_raw;
        J(s, j, RFPT_MIMO_J_DQ_USED) = dq_used;
        J(s, j, RFPT_MIMO_J_DDQ_RAW) = ddq_raw;
        J(s, j, RFPT_MIMO_J_DDQ_DES) = desired_acceleration(
            ddq_nom[j], de, e, &J(s, j, RFPT_MIMO_J_INTEGRALS), gains, order);
    }

    projection = (int)p[RFPT_MIMO_P_DEFORMATION] == 0;
    fallback = s[RFPT_MIMO_S_FALLBACK] != LIT(0.0);
    if (first || p[RFPT_MIMO_P_ADAPTIVE] == LIT(0.0) || fallback) {
        /* initial condition; plain CTC; the fallback after a divergence fault */
        for (j = 0; j < n; ++j) {
            if (fallback && filtered) { /* keep the pair's filters current for a re-arm */
                compartment(facc, &J(s, j, RFPT_MIMO_J_F_DEF), J(s, j, RFPT_MIMO_J_DEF_PREV));
                compartment(facc, &J(s, j, RFPT_MIMO_J_F_REAL), J(s, j, RFPT_MIMO_J_DDQ_RAW));
            }
            J(s, j, RFPT_MIMO_J_DDQ_DEF) = J(s, j, RFPT_MIMO_J_DDQ_DES);
            J(s, j, RFPT_MIMO_J_DDQ_DEF_USED) = J(s, j, RFPT_MIMO_J_DDQ_DES);
            J(s, j, RFPT_MIMO_J_DDQ_REAL_USED) = J(s, j, RFPT_MIMO_J_DDQ_RAW);
        }
        if (fallback) {
            REAL rearm = g[RFPT_MIMO_G_REARM_CYCLES];
            fault = RFPT_MIMO_FAULT_ADAPTATION_OFF;
            s[RFPT_MIMO_S_FALLBACK] += LIT(1.0);
            if (rearm > LIT(0.0) && s[RFPT_MIMO_S_FALLBACK] > rearm) { /* back on next cycle */
                s[RFPT_MIMO_S_FALLBACK] = LIT(0.0);
                s[RFPT_MIMO_S_GROWTH] = LIT(0.0);
                s[RFPT_MIMO_S_SATURATED] = LIT(0.0);
                s[RFPT_MIMO_S_ERROR_HOLD] = LIT(1.0); /* tracking-error guard waits */
            }
        }
    } else {
        for (j = 0; j < n; ++j) {
            int hold = J(s, j, RFPT_MIMO_J_FAULT) != RFPT_MIMO_FAULT_NONE
                       || (projection && substituted);
            if (hold) { /* a substitute tells nothing about the realized acceleration */
                J(s, j, RFPT_MIMO_J_DDQ_DEF) = J(s, j, RFPT_MIMO_J_DEF_PREV);
                continue;
            }
            if (filtered) {
                J(s, j, RFPT_MIMO_J_DDQ_DEF_USED) = compartment(
                    facc, &J(s, j, RFPT_MIMO_J_F_DEF), J(s, j, RFPT_MIMO_J_DEF_PREV));
                J(s, j, RFPT_MIMO_J_DDQ_REAL_USED) = compartment(
                    facc, &J(s, j, RFPT_MIMO_J_F_REAL), J(s, j, RFPT_MIMO_J_DDQ_RAW));
            } else {
                J(s, j, RFPT_MIMO_J_DDQ_DEF_USED) = J(s, j, RFPT_MIMO_J_DEF_PREV);
                J(s, j, RFPT_MIMO_J_DDQ_REAL_USED) = J(s, j, RFPT_MIMO_J_DDQ_RAW);
            }
            if (!projection) /* eq. 15 per joint */
                J(s, j, RFPT_MIMO_J_DDQ_DEF) = deformation(
                    J(s, j, RFPT_MIMO_J_DDQ_DEF_USED), J(s, j, RFPT_MIMO_J_DDQ_REAL_USED),
                    J(s, j, RFPT_MIMO_J_DDQ_DES), p[RFPT_MIMO_P_K_C], p[RFPT_MIMO_P_B_C],
                    p[RFPT_MIMO_P_A_C]);
        }
        if (projection && !substituted)
            s[RFPT_MIMO_S_H_NORM] = projection_deformation(p, s, n);
        if (!substituted) { /* divergence guards (off: infinite bounds never trip) */
            int guard_fault = divergence_guards(p, s, n, max_abs_e);
            if (guard_fault != RFPT_MIMO_FAULT_NONE) { /* computed torque from now on */
                fault = guard_fault;
                s[RFPT_MIMO_S_FALLBACK] = LIT(1.0);
                for (j = 0; j < n; ++j)
                    J(s, j, RFPT_MIMO_J_DDQ_DEF) = J(s, j, RFPT_MIMO_J_DDQ_DES);
            }
        }
    }

    model_torques(p, s, n, tau, model, ctx);
    for (j = 0; j < n; ++j)
        if (!(FABS(tau[j]) <= max_abs_tau))
            max_abs_tau = FABS(tau[j]);
    s[RFPT_MIMO_S_SATURATED] = saturation_count(max_abs_tau, g[RFPT_MIMO_G_U_LIMIT],
                                                s[RFPT_MIMO_S_SATURATED]);
    if (s[RFPT_MIMO_S_SATURATED] > g[RFPT_MIMO_G_MAX_SATURATED]
        && s[RFPT_MIMO_S_FALLBACK] == LIT(0.0) && p[RFPT_MIMO_P_ADAPTIVE] != LIT(0.0)) {
        s[RFPT_MIMO_S_FALLBACK] = LIT(1.0);
        fault = RFPT_MIMO_FAULT_SATURATED;
        for (j = 0; j < n; ++j)
            J(s, j, RFPT_MIMO_J_DDQ_DEF) = J(s, j, RFPT_MIMO_J_DDQ_DES);
        model_torques(p, s, n, tau, model, ctx);
    }
    ok = 1;
    for (j = 0; j < n; ++j)
        if (!(isfinite(tau[j]) && isfinite(J(s, j, RFPT_MIMO_J_DDQ_DEF))))
            ok = 0;
    if (!ok) {
        memcpy(s, s + core, core * sizeof(REAL));
        s[RFPT_MIMO_S_FAULT] = RFPT_MIMO_FAULT_NONFINITE_OUTPUT;
        for (j = 0; j < n; ++j)
            tau[j] = J(s, j, RFPT_MIMO_J_U_LAST);
        return RFPT_MIMO_FAULT_NONFINITE_OUTPUT;
    }
    s[RFPT_MIMO_S_STARTED] = LIT(1.0);
    s[RFPT_MIMO_S_SUBSTITUTED] = substituted ? LIT(1.0) : LIT(0.0);
    for (j = 0; j < n; ++j) {
        J(s, j, RFPT_MIMO_J_DEF_PREV) = J(s, j, RFPT_MIMO_J_DDQ_DEF);
        J(s, j, RFPT_MIMO_J_U_LAST) = tau[j];
    }
    s[RFPT_MIMO_S_FAULT] = fault;
    return fault;
}
