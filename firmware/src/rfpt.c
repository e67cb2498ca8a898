/*
 * rfpt.c - the RFPT controller for 1..RFPT_MAX_JOINTS joints, a C99 transcription of
 * rfpt.controllers._rfpt.rfpt_step (and _rfpt_start.py, _models.py, _guards.py).
 *
 * Each block below is one equation of the paper (Actuators 2025, 14, 490) or of docs/robots.md
 * and mirrors the Python function of the same name, operation for operation (the modules in
 * rfpt/blocks, rfpt/controllers, rfpt/plants/_arm2.py).  Keep it so: the golden-vector replays
 * (tests/test_firmware*.py, tests/test_robots_firmware.py) compare this file with the Python
 * reference bit for bit in double precision.
 */
#include "rfpt.h"

#include <math.h>
#include <string.h>

#define REAL RFPT_REAL
#define L(x) RFPT_C(x)
#ifdef RFPT_USE_FLOAT
#define TANH tanhf
#define ATANH atanhf
#define FLOOR floorf
#define FABS fabsf
#define EXPM1 expm1f
#define EXP expf
#define POW powf
#define SQRT sqrtf
#else
#define TANH tanh
#define ATANH atanh
#define FLOOR floor
#define FABS fabs
#define EXPM1 expm1
#define EXP exp
#define POW pow
#define SQRT sqrt
#endif

/* lowpass_delay (the "formerly used" treatment, kept for comparison): compiled in builds with
 * delay lines (RFPT_MAX_DELAY_SAMPLES >= 1); a build without refuses the variant */
#define LOWPASS (RFPT_MAX_DELAY_SAMPLES > 0)
#define IS_LOWPASS(p) (LOWPASS && (p)->variant == RFPT_VARIANT_LOWPASS_DELAY)

typedef rfpt_joint_state_t joint_t;
typedef rfpt_joint_params_t jparams_t;

/* ---- eq. 32a/32b: second-order backward differences (blocks/_differences.py) ------------ */

static REAL backward_velocity(const REAL *h, REAL dt)
{
    /* (3 q(t) - 4 q(t - dt) + q(t - 2 dt)) / (2 dt), eq. 32a */
    return (L(3.0) * h[0] - L(4.0) * h[1] + h[2]) / (L(2.0) * dt);
}

static REAL backward_acceleration(const REAL *h, REAL dt)
{
    /* (2 q(t) - 5 q(t - dt) + 4 q(t - 2 dt) - q(t - 3 dt)) / dt^2, eq. 32b */
    return (L(2.0) * h[0] - L(5.0) * h[1] + L(4.0) * h[2] - h[3]) / (dt * dt);
}

/* eq. 32a on unequally spaced samples (backward_velocity_unequal): Lagrange (Fornberg 1988)
 * weights of the quadratic through the three newest samples; spacings h1 = t0 - t1,
 * h2 = t1 - t2.  The acceleration of a timed step stays eq. 32b per nominal cycle
 * (estimate_derivatives_timed_at, docs/conventions.md §3.11). */
static REAL backward_velocity_unequal(const REAL *q, REAL h1, REAL h2)
{
    REAL s = h1 + h2;
    return (q[0] * (L(2.0) * h1 + h2) / (h1 * s) - q[1] * s / (h1 * h2) + q[2] * h1 / (h2 * s));
}

static void push_position(REAL *h, REAL q)
{
    int i;
    for (i = RFPT_HISTORY - 1; i > 0; --i)
        h[i] = h[i - 1];
    h[0] = q;
}

static int measurement_is_finite(int source, REAL q, REAL dq, REAL ddq)
{
    if (!isfinite(q))
        return 0;
    if (source == RFPT_DERIVATIVES_MEASURED && !(isfinite(dq) && isfinite(ddq)))
        return 0;
    return 1;
}

/* entry i of a restarted history before q is pushed: the motion at the last velocity estimate
 * (eq. 32 then gives dq_last and no acceleration; restart_history) */
static REAL restart_history(REAL q, REAL dq_last, REAL dt, int i)
{
    return q - (REAL)(i + 1) * dt * dq_last;
}

/* ---- eq. 22/29/30: double compartment, exact ZOH step (blocks/_compartment.py) --------- */

static REAL compartment_step(const rfpt_compartment_t *c, REAL x[2], REAL u)
{
    /* [S_1, S_2] advanced by one period with u held (eq. 22, 30); output S_2 / tau (eq. 29) */
    REAL s1 = c->phi00 * x[0] + c->gamma0 * u;
    REAL s2 = c->phi10 * x[0] + c->phi11 * x[1] + c->gamma1 * u;
    x[0] = s1;
    x[1] = s2;
    return s2 * c->inv_tau;
}

static void compartment_rest(const rfpt_compartment_t *c, REAL x[2], REAL u0)
{
    /* at rest under a constant input u0: S_1 = S_2 = tau u0 (docs/conventions.md §3.5) */
    REAL tau = L(1.0) / c->inv_tau;
    x[0] = tau * u0;
    x[1] = tau * u0;
}

/* ---- lowpass_delay: one compartment (eq. 22a) then an exact delay line (blocks/_delay.py) */

static REAL delay_line_step(REAL *line, int n, REAL u)
{
    /* push u, return the sample that entered n steps ago (y[k] = u[k - n]); line[n] holds the
     * write position (a position outside 0..n-1, never written by the controller, reads 0) */
    REAL y, at = line[n];
    int idx = 0;
    if (n == 0)
        return u;
    if (at >= L(0.0) && at < (REAL)n)
        idx = (int)at;
    y = line[idx];
    line[idx] = u;
    line[n] = (REAL)((idx + 1) % n);
    return y;
}

static REAL lowpass_delay(const rfpt_lowpass_t *c, int delay, REAL *x, REAL *line, REAL u)
{
    /* compartment_chain_step of one compartment: S_1 = gamma u + phi S_1, output S_1 / tau */
    REAL acc = c->gamma * u;
    acc += c->phi * x[0];
    x[0] = acc;
    return delay_line_step(line, delay, x[0] * c->inv_tau);
}

static void lowpass_delay_rest(const rfpt_lowpass_t *c, int delay, REAL *x, REAL *line, REAL u0)
{
    /* at rest under u0 (S_1 = tau u0), the delay line filled with u0 */
    int i;
    x[0] = u0 / c->inv_tau;
    for (i = 0; i < delay; ++i)
        line[i] = u0;
    line[delay] = L(0.0);
}

static int compartment_ok(const rfpt_compartment_t *c);

int rfpt_compartment_coefficients(REAL tau, REAL dt, rfpt_compartment_t *c)
{
    /* Phi = e^(-a) [[1, 0], [a, 1]], Gamma = tau [1 - e^(-a), 1 - e^(-a) (1 + a)], a = dt/tau */
    REAL a, e;
    rfpt_compartment_t k;
    if (c == NULL || !(tau > L(0.0)) || !(dt > L(0.0)) || !isfinite(tau) || !isfinite(dt))
        return -1;
    a = dt / tau;
    e = EXP(-a);
    k.phi00 = e;
    k.phi10 = a * e;
    k.phi11 = e;
    k.gamma0 = -tau * EXPM1(-a);
    k.gamma1 = tau * (-EXPM1(-a) - a * e);
    k.inv_tau = L(1.0) / tau;
    if (!compartment_ok(&k)) /* extreme tau: 1/tau or dt/tau overflowed */
        return -1;
    *c = k;
    return 0;
}

/* ---- eq. 7/14: kinematic prescription (blocks/_prescription.py) ------------------------- */

int rfpt_prescription_gains(REAL lambda, int order, REAL gains[RFPT_MAX_ORDER])
{
    /* C(n, l) Lambda^l, l = 1..n (eq. 7; prescription_gains: math.comb(n, l) * lambda**l) */
    REAL g[RFPT_MAX_ORDER];
    REAL comb = L(1.0);
    int l;
    if (gains == NULL || order < 1 || order > RFPT_MAX_ORDER || !(lambda > L(0.0))
        || !isfinite(lambda))
        return -1;
    for (l = 1; l <= order; ++l) {
        comb = comb * (REAL)(order - l + 1) / (REAL)l; /* exact: small integers */
        g[l - 1] = comb * POW(lambda, (REAL)l);
        if (!(isfinite(g[l - 1]) && g[l - 1] > L(0.0))) /* overflow or underflow */
            return -1;
    }
    for (l = 0; l < RFPT_MAX_ORDER; ++l)
        gains[l] = l < order ? g[l] : L(0.0);
    return 0;
}

static void integrate_error(REAL *integrals, REAL e, REAL dt, int n_integrals)
{
    /* I_1 += e dt, I_2 += I_1 dt, ... (rectangle rule, newest sample included) */
    REAL prev = e;
    int i;
    for (i = 0; i < n_integrals; ++i) {
        integrals[i] += prev * dt;
        prev = integrals[i];
    }
}

static REAL desired_acceleration(REAL nominal_acc, REAL de, REAL e, const REAL *integrals,
                                 const REAL *gains, int order)
{
    /* q_des = q_N'' + sum_l C(n, l) Lambda^l s_l, s = (de, e, int e, ...) (eq. 7, 14) */
    REAL acc = nominal_acc + gains[0] * de;
    int l;
    if (order >= 2)
        acc += gains[1] * e;
    for (l = 2; l < order; ++l)
        acc += gains[l] * integrals[l - 2];
    return acc;
}

/* ---- eq. 15: deformation (blocks/_deformation.py) --------------------------------------- */

static REAL deformation(REAL q_def_prev, REAL q_real_prev, REAL q_des, REAL k_c, REAL b_c,
                        REAL a_c)
{
    /* (q_def_prev + K_c) [1 + B_c tanh(A_c (q_real_prev - q_des))] - K_c, eq. 15 */
    return (q_def_prev + k_c) * (L(1.0) + b_c * TANH(a_c * (q_real_prev - q_des))) - k_c;
}

static REAL deformation_mismatch(REAL q_def_prev, REAL q_def_next, REAL k_c, REAL b_c, REAL a_c)
{
    /* eq. 15 solved for q_des - q_real_prev: the mismatch that moves q_def_prev to q_def_next
     * in one cycle; NAN when one cycle cannot make that step */
    REAL x = ((q_def_next + k_c) / (q_def_prev + k_c) - L(1.0)) / b_c;
    if (!(FABS(x) < L(1.0)))
        return (REAL)NAN;
    return -ATANH(x) / a_c;
}

/* ---- docs/robots.md §1, eqs. 2.7-2.10: the projection form (controllers/_rfpt.py) -------- */

static REAL sigmoid(int kind, REAL z)
{
    if (kind == RFPT_SIGMOID_TANH)
        return TANH(z);
    return z / (L(1.0) + FABS(z));
}

static REAL projection_deformation(const rfpt_params_t *p, rfpt_core_t *c, int n)
{
    /* h = f(x_{k-1}) - x^d, e = h/|h|, B~ = B_c sigma(A_c |h|), x_k = (1 + B~) x_{k-1} +
     * B~ K_c e (x_k = x_{k-1} where |h| < h_limit); returns |h| */
    REAL norm2 = L(0.0), norm, b, kc_over_norm;
    int j;
    for (j = 0; j < n; ++j) {
        REAL hj = c->joint[j].diag.ddq_real_used - c->joint[j].diag.ddq_des;
        norm2 += hj * hj;
    }
    norm = SQRT(norm2);
    if (!(norm >= p->h_limit)) {
        for (j = 0; j < n; ++j)
            c->joint[j].diag.ddq_def = c->joint[j].diag.ddq_def_used;
        return norm;
    }
    b = p->b_c * sigmoid(p->sigmoid, p->a_c * norm);
    kc_over_norm = p->k_c / norm;
    for (j = 0; j < n; ++j) {
        rfpt_diag_t *d = &c->joint[j].diag;
        REAL hj = d->ddq_real_used - d->ddq_des;
        d->ddq_def = (L(1.0) + b) * d->ddq_def_used + b * kc_over_norm * hj;
    }
    return norm;
}

#if RFPT_WITH_ARM /* the arm and its trigonometry: builds for 2 or more joints */
/* ---- sin/cos, bit-equal to _trig.py (fdlibm: e_rem_pio2.c, k_sin.c, k_cos.c) ------ */
#ifdef RFPT_USE_FLOAT
void rfpt_sincos(float x, float *s, float *c)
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

void rfpt_sincos(double x, double *s, double *c)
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

/* ---- docs/robots.md §3: the benchmark arm (plants/_arm2.py) ------------------------------ */

static void arm2_mass_bias(const REAL *a, REAL q2, REAL dq1, REAL dq2, REAL *h11, REAL *h12,
                           REAL *h22, REAL *b1, REAL *b2)
{
    /* arm2_mass_matrix_cs, arm2_bias_cs at (cos q2, sin q2) */
    REAL c2, s2, h, fv = a[4];
    rfpt_sincos(q2, &s2, &c2);
    *h12 = a[1] + a[2] * c2 + a[3] * s2;
    *h11 = a[0] + L(2.0) * a[2] * c2 + L(2.0) * a[3] * s2;
    *h22 = a[1];
    h = a[2] * s2 - a[3] * c2;
    *b1 = -h * dq2 * dq1 - h * (dq1 + dq2) * dq2 + fv * dq1;
    *b2 = h * dq1 * dq1 + fv * dq2;
}

void rfpt_arm2_inverse(const REAL *a, REAL q2, REAL dq1, REAL dq2, REAL ddq1, REAL ddq2,
                       REAL *tau1, REAL *tau2)
{
    /* tau = H(q) ddq + bias(q, dq) (arm2_inverse_dynamics) */
    REAL h11, h12, h22, b1, b2;
    arm2_mass_bias(a, q2, dq1, dq2, &h11, &h12, &h22, &b1, &b2);
    *tau1 = h11 * ddq1 + h12 * ddq2 + b1;
    *tau2 = h12 * ddq1 + h22 * ddq2 + b2;
}

void rfpt_arm2_forward(const REAL *a, REAL q2, REAL dq1, REAL dq2, REAL tau1, REAL tau2,
                       REAL *ddq1, REAL *ddq2)
{
    /* ddq = H^-1 (tau - bias), the 2x2 system in closed form (arm2_forward_dynamics_cs) */
    REAL h11, h12, h22, b1, b2, r1, r2, inv_det;
    arm2_mass_bias(a, q2, dq1, dq2, &h11, &h12, &h22, &b1, &b2);
    r1 = tau1 - b1;
    r2 = tau2 - b2;
    inv_det = L(1.0) / (h11 * h22 - h12 * h12);
    *ddq1 = (h22 * r1 - h12 * r2) * inv_det;
    *ddq2 = (h11 * r2 - h12 * r1) * inv_det;
}

#endif /* RFPT_WITH_ARM */

/* ---- eq. 3b/31/33: approximate inverse model (controllers/_models.py, plants/_vdp.py) --- */

static REAL joint_inverse(const jparams_t *jp, REAL ddq, REAL dq, REAL q)
{
    /* inverse_model_at: the input for the acceleration ddq */
    const REAL *m = jp->model;
    switch (jp->model_kind) {
    case RFPT_JOINT_MODEL_VAN_DER_POL:
        /* force for acceleration ddq by eq. 31: m ddq + k q - b1 (a^2 - q^2) dq + b2 dq */
        return m[4] * ddq + m[0] * q - m[2] * (m[1] * m[1] - q * q) * dq + m[3] * dq;
    case RFPT_JOINT_MODEL_AFFINE:
        /* quasi model-free eq. 33: Q = A_m q_def + B_m */
        return m[0] * ddq + m[1];
    default:
        return (REAL)NAN;
    }
}

static REAL joint_acceleration(const jparams_t *jp, REAL u, REAL dq, REAL q)
{
    /* model_acceleration_at: the acceleration the input u realizes by the model */
    const REAL *m = jp->model;
    switch (jp->model_kind) {
    case RFPT_JOINT_MODEL_VAN_DER_POL:
        /* eq. 31: (-k q + b1 (a^2 - q^2) dq - b2 dq + Q) / m */
        return (-m[0] * q + m[2] * (m[1] * m[1] - q * q) * dq - m[3] * dq + u) / m[4];
    case RFPT_JOINT_MODEL_AFFINE:
        /* eq. 33 inverted: (Q - B_m) / A_m */
        return (u - m[1]) / m[0];
    default:
        return (REAL)NAN;
    }
}

/* u = Psi~(ddq, dq, q) on vectors of n joints (evaluate_model) */
static void evaluate_model(const rfpt_params_t *p, int n, const REAL *ddq, const REAL *dq,
                           const REAL *q, REAL *u)
{
    int j;
    switch (p->model_kind) {
    case RFPT_MODEL_JOINTS:
        for (j = 0; j < n; ++j)
            u[j] = joint_inverse(&p->joint[j], ddq[j], dq[j], q[j]);
        break;
#if RFPT_MAX_JOINTS >= 2
    case RFPT_MODEL_ARM2:
        rfpt_arm2_inverse(p->vector_model, q[1], dq[0], dq[1], ddq[0], ddq[1], &u[0], &u[1]);
        break;
#endif
    case RFPT_MODEL_USER:
        p->model_fn(p->vector_model, n, ddq, dq, q, u, p->model_ctx);
        break;
    default: /* RFPT_MODEL_NONE: the deformed accelerations themselves */
        for (j = 0; j < n; ++j)
            u[j] = ddq[j];
        break;
    }
}

/* stage 6 of the cycle: every joint's input from its deformed acceleration at the velocity and
 * position the cycle used (model_inputs) */
static void model_inputs(const rfpt_params_t *p, rfpt_state_t *s, int n, REAL *u)
{
    rfpt_core_t *c = &s->core;
    REAL *x = s->scratch;
    int j;
    switch (p->model_kind) {
    case RFPT_MODEL_JOINTS: /* the one-axis case: straight from the state */
        for (j = 0; j < n; ++j) {
            const rfpt_diag_t *d = &c->joint[j].diag;
            u[j] = joint_inverse(&p->joint[j], d->ddq_def, d->dq_used, d->q_used);
        }
        return;
#if RFPT_MAX_JOINTS >= 2 /* (a one-axis build refuses the arm: 2 joints) */
    case RFPT_MODEL_ARM2:
        rfpt_arm2_inverse(p->vector_model, c->joint[1].diag.q_used, c->joint[0].diag.dq_used,
                          c->joint[1].diag.dq_used, c->joint[0].diag.ddq_def,
                          c->joint[1].diag.ddq_def, &u[0], &u[1]);
        return;
#endif
    case RFPT_MODEL_USER: /* through the scratch vectors (_vector_model_inputs) */
        for (j = 0; j < n; ++j) {
            x[j] = c->joint[j].diag.ddq_def;
            x[n + j] = c->joint[j].diag.dq_used;
            x[2 * n + j] = c->joint[j].diag.q_used;
        }
        p->model_fn(p->vector_model, n, x, x + n, x + 2 * n, x + 3 * n, p->model_ctx);
        for (j = 0; j < n; ++j)
            u[j] = x[3 * n + j];
        return;
    default: /* RFPT_MODEL_NONE */
        for (j = 0; j < n; ++j)
            u[j] = c->joint[j].diag.ddq_def;
        return;
    }
}

static int converged(REAL out, REAL target)
{
    return FABS(out - target) <= RFPT_MODEL_INVERSION_TOLERANCE * (L(1.0) + FABS(target));
}

/* one joint: eq. 3b solved for ddq by the secant method from x[0] and x[0] + 1 (_secant);
 * w: 2 entries of workspace */
static int secant(const rfpt_params_t *p, REAL target, const REAL *dq, const REAL *q, REAL *x,
                  REAL *w)
{
    REAL xa, ua, xb, ub;
    int i;
    w[0] = x[0];
    evaluate_model(p, 1, w, dq, q, w + 1);
    xa = w[0];
    ua = w[1];
    w[0] = xa + L(1.0);
    evaluate_model(p, 1, w, dq, q, w + 1);
    xb = w[0];
    ub = w[1];
    for (i = 0; i < RFPT_MODEL_INVERSION_ITERATIONS; ++i) {
        w[0] = xa + (target - ua) * (xb - xa) / (ub - ua);
        evaluate_model(p, 1, w, dq, q, w + 1);
        if (converged(w[1], target)) {
            x[0] = w[0];
            return 1;
        }
        xa = xb;
        ua = ub;
        xb = w[0];
        ub = w[1];
    }
    x[0] = (REAL)NAN;
    return 0;
}

#if RFPT_MAX_JOINTS >= 2 /* Newton's method: n joints */
/* a x = b (n x n, row-major) by Gaussian elimination with partial pivoting; x into b, a
 * destroyed; 0 for a singular or non-finite a (solve_in_place) */
static int solve_in_place(REAL *a, REAL *b, int n)
{
    int k, i, j, piv;
    for (k = 0; k < n; ++k) {
        piv = k;
        for (i = k + 1; i < n; ++i)
            if (FABS(a[i * n + k]) > FABS(a[piv * n + k]))
                piv = i;
        if (!(FABS(a[piv * n + k]) > L(0.0)) || !isfinite(a[piv * n + k]))
            return 0;
        if (piv != k) {
            REAL t;
            for (j = 0; j < n; ++j) {
                t = a[k * n + j];
                a[k * n + j] = a[piv * n + j];
                a[piv * n + j] = t;
            }
            t = b[k];
            b[k] = b[piv];
            b[piv] = t;
        }
        for (i = k + 1; i < n; ++i) {
            REAL f = a[i * n + k] / a[k * n + k];
            for (j = k; j < n; ++j)
                a[i * n + j] -= f * a[k * n + j];
            b[i] -= f * b[k];
        }
    }
    for (k = n - 1; k >= 0; --k) {
        REAL acc = b[k];
        for (j = k + 1; j < n; ++j)
            acc -= a[k * n + j] * b[j];
        b[k] = acc / a[k * n + k];
    }
    return 1;
}

/* n joints: eq. 3b solved for the accelerations by Newton's method from x, the Jacobian by unit
 * forward differences (_newton); w: 4 n + n^2 entries of workspace */
static int newton(const rfpt_params_t *p, int n, const REAL *target, const REAL *dq,
                  const REAL *q, REAL *x, REAL *w)
{
    REAL *u0 = w, *u1 = w + n, *xt = w + 2 * n, *r = w + 3 * n, *jac = w + 4 * n;
    int it, i, j, done;
    for (it = 0; it < RFPT_MODEL_INVERSION_ITERATIONS; ++it) {
        evaluate_model(p, n, x, dq, q, u0);
        done = 1;
        for (i = 0; i < n; ++i)
            if (!converged(u0[i], target[i]))
                done = 0;
        if (done)
            return 1;
        for (j = 0; j < n; ++j) {
            for (i = 0; i < n; ++i)
                xt[i] = x[i];
            xt[j] = x[j] + L(1.0);
            evaluate_model(p, n, xt, dq, q, u1);
            for (i = 0; i < n; ++i)
                jac[i * n + j] = u1[i] - u0[i];
        }
        for (i = 0; i < n; ++i)
            r[i] = target[i] - u0[i];
        if (!solve_in_place(jac, r, n))
            break;
        for (i = 0; i < n; ++i)
            x[i] += r[i];
    }
    for (i = 0; i < n; ++i)
        x[i] = (REAL)NAN;
    return 0;
}

#endif

/* the accelerations the model maps the inputs to (eq. 3b inverted; model_accelerations), on
 * the scratch vectors: inputs u in the fourth, velocities and positions in the second and
 * third, the start of a numerical inverse in the first, which receives the result */
static int model_accelerations(const rfpt_params_t *p, rfpt_state_t *s, int n)
{
    REAL *x = s->scratch, *dq = x + n, *q = x + 2 * n, *u = x + 3 * n, *w = x + 4 * n;
    int j, ok = 1;
    switch (p->model_kind) {
    case RFPT_MODEL_JOINTS:
        for (j = 0; j < n; ++j) {
            x[j] = joint_acceleration(&p->joint[j], u[j], dq[j], q[j]);
            ok = ok && isfinite(x[j]);
        }
        return ok;
#if RFPT_MAX_JOINTS >= 2
    case RFPT_MODEL_ARM2:
        rfpt_arm2_forward(p->vector_model, q[1], dq[0], dq[1], u[0], u[1], &x[0], &x[1]);
        return isfinite(x[0]) && isfinite(x[1]);
#endif
    case RFPT_MODEL_NONE:
        for (j = 0; j < n; ++j)
            x[j] = u[j];
        return 1;
    case RFPT_MODEL_USER:
#if RFPT_MAX_JOINTS >= 2
        if (n > 1)
            return newton(p, n, u, dq, q, x, w);
#endif
        return secant(p, u[0], dq, q, x, w);
    default:
        return 0;
    }
}

/* ---- eq. 34: PWM mapping (plants/_drive.py) --------------------------------------------- */

int32_t rfpt_pwm_duty(REAL q_cmd, int32_t pwm_max)
{
    /* min(|Q|, pwm_max) truncated to whole counts (eq. 34); NaN -> 0, +-inf -> pwm_max */
    REAL a;
    if (isnan(q_cmd) || pwm_max < 1) /* pwm_max < 1: no duty range, no drive */
        return 0;
    a = FABS(q_cmd);
    if (!(a < (REAL)pwm_max))
        return pwm_max;
    return (int32_t)FLOOR(a);
}

int32_t rfpt_pwm_signed(REAL q_cmd, int32_t pwm_max, int32_t polarity)
{
    /* polarity * sign(Q) * duty, sign(0) = +1 (eq. 34) */
    int32_t duty;
    if (isnan(q_cmd) || (polarity != 1 && polarity != -1)) /* a bad polarity: no drive */
        return 0;
    duty = rfpt_pwm_duty(q_cmd, pwm_max);
    return (q_cmd >= L(0.0)) ? polarity * duty : -polarity * duty;
}

/* ---- parameter check (controllers/_rfpt_config.py RFPTConfig, _guards.py Guards) -------- */

static int finite_positive(REAL x)
{
    return isfinite(x) && x > L(0.0);
}

static int compartment_ok(const rfpt_compartment_t *c)
{
    return isfinite(c->phi00) && isfinite(c->phi10) && isfinite(c->phi11) && isfinite(c->gamma0)
           && isfinite(c->gamma1) && finite_positive(c->inv_tau);
}

static int lowpass_ok(const rfpt_lowpass_t *c)
{
    return isfinite(c->phi) && isfinite(c->gamma) && finite_positive(c->inv_tau);
}

static int bound_ok(REAL x)
{
    return x > L(0.0); /* NaN fails; +INFINITY: the guard is off */
}

static int flag_ok(int32_t x)
{
    return x == 0 || x == 1;
}

static int joint_check(const rfpt_params_t *p, const jparams_t *jp)
{
    int i;
    if (p->model_kind == RFPT_MODEL_JOINTS && jp->model_kind != RFPT_JOINT_MODEL_VAN_DER_POL
        && jp->model_kind != RFPT_JOINT_MODEL_AFFINE)
        return RFPT_ERR_MODEL;
    for (i = 0; i < RFPT_MAX_MODEL_PARAMS; ++i)
        if (!isfinite(jp->model[i]))
            return RFPT_ERR_COEFFICIENTS;
    /* eq. 7: C(n, l) Lambda^l with Lambda > 0 (RFPTConfig.lambda_, prescription_gains): every
     * gain of the order finite and > 0 -- rfpt_set_params and rfpt_start_from divide by
     * gains[2] -- and the unused ones finite */
    for (i = 0; i < RFPT_MAX_ORDER; ++i)
        if (i < p->order ? !finite_positive(jp->gains[i]) : !isfinite(jp->gains[i]))
            return RFPT_ERR_GAINS;
    if (!compartment_ok(&jp->filter_qv) || !compartment_ok(&jp->filter_acc)
        || !lowpass_ok(&jp->lowpass_qv) || !lowpass_ok(&jp->lowpass_acc))
        return RFPT_ERR_COEFFICIENTS;
    if (!bound_ok(jp->guards.max_jump) || !bound_ok(jp->guards.max_deformation)
        || !bound_ok(jp->guards.max_error) || !bound_ok(jp->guards.u_limit))
        return RFPT_ERR_GUARDS;
    return RFPT_OK;
}

static int global_check(const rfpt_params_t *p)
{
    int i, max_delay;
    if (p->struct_size != (uint32_t)sizeof(rfpt_params_t))
        return RFPT_ERR_LAYOUT;
    if (p->n_joints < 1 || p->n_joints > RFPT_MAX_JOINTS)
        return RFPT_ERR_JOINTS;
    if (p->variant < RFPT_VARIANT_EXACT_DELAY || p->variant > RFPT_VARIANT_LOWPASS_DELAY
        || (!LOWPASS && p->variant == RFPT_VARIANT_LOWPASS_DELAY))
        return RFPT_ERR_VARIANT;
    if (p->order < 1 || p->order > RFPT_MAX_ORDER)
        return RFPT_ERR_ORDER;
    if ((p->deformation != RFPT_DEFORMATION_COMPONENTWISE
         && p->deformation != RFPT_DEFORMATION_PROJECTION)
        || (p->sigmoid != RFPT_SIGMOID_TANH && p->sigmoid != RFPT_SIGMOID_RATIONAL)
        || !finite_positive(p->h_limit))
        return RFPT_ERR_DEFORMATION;
    if (!finite_positive(p->k_c))
        return RFPT_ERR_K_C;
    if (!(p->b_c == L(1.0) || p->b_c == L(-1.0)))
        return RFPT_ERR_B_C;
    if (!finite_positive(p->a_c))
        return RFPT_ERR_A_C;
    if (!finite_positive(p->dt) || p->spacing != L(0.0))
        return RFPT_ERR_DT;
    if (!flag_ok(p->filter_position) || !flag_ok(p->filter_velocity) || !flag_ok(p->adaptive)
        || !flag_ok(p->anti_windup))
        return RFPT_ERR_FLAG;
    if (p->derivatives != RFPT_DERIVATIVES_BACKWARD && p->derivatives != RFPT_DERIVATIVES_MEASURED)
        return RFPT_ERR_DERIVATIVES;
    /* delay_samples: 0..MAX_DELAY_SAMPLES (16) in Python; this build's delay lines hold
     * RFPT_MAX_DELAY_SAMPLES */
    max_delay = p->variant == RFPT_VARIANT_LOWPASS_DELAY ? RFPT_MAX_DELAY_SAMPLES : 16;
    if (p->delay < 0 || p->delay > max_delay)
        return RFPT_ERR_DELAY;
    if (p->model_size < 0 || p->model_size > RFPT_MAX_MODEL_SIZE)
        return RFPT_ERR_MODEL;
    switch (p->model_kind) {
    case RFPT_MODEL_JOINTS:
    case RFPT_MODEL_NONE:
        break;
    case RFPT_MODEL_ARM2:
        if (p->n_joints != 2 || p->model_size != 5)
            return RFPT_ERR_MODEL;
        break;
    case RFPT_MODEL_USER:
        if (p->model_fn == NULL)
            return RFPT_ERR_MODEL;
        break;
    default: /* RFPT_MODEL_PYTHON, unknown */
        return RFPT_ERR_MODEL;
    }
    for (i = 0; i < p->model_size; ++i)
        if (!isfinite(p->vector_model[i]))
            return RFPT_ERR_COEFFICIENTS;
    if (!bound_ok(p->guards.growth_floor) || p->guards.growth_cycles < 1
        || p->guards.max_saturated_cycles < 1 || p->guards.rearm_cycles < 0)
        return RFPT_ERR_GUARDS;
    return RFPT_OK;
}

int rfpt_params_check_joint(const rfpt_params_t *p, int *joint)
{
    int rc, j;
    if (joint != NULL)
        *joint = -1;
    if (p == NULL)
        return RFPT_ERR_NULL;
    rc = global_check(p);
    if (rc != RFPT_OK)
        return rc;
    for (j = 0; j < p->n_joints; ++j) {
        rc = joint_check(p, &p->joint[j]);
        if (rc != RFPT_OK) {
            if (joint != NULL)
                *joint = j;
            return rc;
        }
    }
    return RFPT_OK;
}

int rfpt_params_check(const rfpt_params_t *p)
{
    return rfpt_params_check_joint(p, NULL);
}

/* ---- the packed layout (pack_rfpt): one walk over the fields for both directions -------- */

static int whole_int32(double x)
{
    return x >= -2147483648.0 && x <= 2147483647.0 && x == floor(x);
}

typedef struct {
    double *v;
    size_t k;
    int unpack, bad;
} walk_t;

static void walk_real(walk_t *w, REAL *x)
{
    if (w->unpack)
        *x = (REAL)w->v[w->k];
    else
        w->v[w->k] = (double)*x;
    w->k++;
}

static void walk_int(walk_t *w, int32_t *x)
{
    if (!w->unpack)
        w->v[w->k] = (double)*x;
    else if (whole_int32(w->v[w->k]))
        *x = (int32_t)w->v[w->k];
    else
        w->bad = 1;
    w->k++;
}

static void walk_reals(walk_t *w, REAL *x, int n)
{
    int i;
    for (i = 0; i < n; ++i)
        walk_real(w, &x[i]);
}

static void walk_compartment(walk_t *w, rfpt_compartment_t *c)
{
    walk_real(w, &c->phi00);
    walk_real(w, &c->phi10);
    walk_real(w, &c->phi11);
    walk_real(w, &c->gamma0);
    walk_real(w, &c->gamma1);
    walk_real(w, &c->inv_tau);
}

static void walk_lowpass(walk_t *w, rfpt_lowpass_t *c)
{
    walk_real(w, &c->phi);
    walk_real(w, &c->gamma);
    walk_real(w, &c->inv_tau);
}

/* PARAMS, JOINT_PARAMS per joint, the vector model (n joints, m model entries) */
static void walk(walk_t *w, rfpt_params_t *p, int n, int m)
{
    int j;
    walk_int(w, &p->n_joints);
    walk_int(w, &p->variant);
    walk_int(w, &p->order);
    walk_int(w, &p->deformation);
    walk_int(w, &p->sigmoid);
    walk_real(w, &p->k_c);
    walk_real(w, &p->b_c);
    walk_real(w, &p->a_c);
    walk_real(w, &p->h_limit);
    walk_real(w, &p->dt);
    walk_int(w, &p->filter_position);
    walk_int(w, &p->filter_velocity);
    walk_int(w, &p->derivatives);
    walk_int(w, &p->adaptive);
    walk_int(w, &p->anti_windup);
    walk_int(w, &p->delay);
    walk_real(w, &p->spacing);
    walk_int(w, &p->model_kind);
    walk_int(w, &p->model_size);
    walk_int(w, &p->model_ref);
    walk_real(w, &p->guards.growth_floor); /* GLOBAL_GUARDS */
    walk_int(w, &p->guards.growth_cycles);
    walk_int(w, &p->guards.max_saturated_cycles);
    walk_int(w, &p->guards.rearm_cycles);
    for (j = 0; j < n; ++j) {
        jparams_t *jp = &p->joint[j];
        walk_reals(w, jp->gains, RFPT_MAX_ORDER);
        walk_compartment(w, &jp->filter_qv);
        walk_compartment(w, &jp->filter_acc);
        walk_lowpass(w, &jp->lowpass_qv);
        walk_lowpass(w, &jp->lowpass_acc);
        walk_int(w, &jp->model_kind);
        walk_reals(w, jp->model, RFPT_MAX_MODEL_PARAMS);
        walk_real(w, &jp->guards.max_jump); /* JOINT_GUARDS */
        walk_real(w, &jp->guards.max_deformation);
        walk_real(w, &jp->guards.max_error);
        walk_real(w, &jp->guards.u_limit);
    }
    walk_reals(w, p->vector_model, m);
}

size_t rfpt_params_pack(const rfpt_params_t *p, double *out, size_t cap)
{
    walk_t w;
    size_t need;
    if (p == NULL || out == NULL || p->n_joints < 1 || p->n_joints > RFPT_MAX_JOINTS
        || p->model_size < 0 || p->model_size > RFPT_MAX_MODEL_SIZE)
        return 0;
    need = (size_t)RFPT_N_PACKED(p->n_joints, p->model_size);
    if (need > cap)
        return 0;
    w.v = out;
    w.k = 0;
    w.unpack = 0;
    w.bad = 0;
    walk(&w, (rfpt_params_t *)p, p->n_joints, p->model_size); /* read only (unpack = 0) */
    return w.k;
}

int rfpt_params_unpack(rfpt_params_t *p, const double *in, size_t n)
{
    walk_t w;
    double nj, ms;
    if (p == NULL || in == NULL || n <= RFPT_P_MODEL_SIZE)
        return p == NULL || in == NULL ? RFPT_ERR_NULL : RFPT_ERR_INPUT;
    nj = in[RFPT_P_N_JOINTS];
    ms = in[RFPT_P_MODEL_SIZE];
    if (!(nj >= 1.0 && nj <= (double)RFPT_MAX_JOINTS && nj == floor(nj)))
        return RFPT_ERR_JOINTS;
    if (!(ms >= 0.0 && ms <= (double)RFPT_MAX_MODEL_SIZE && ms == floor(ms)))
        return RFPT_ERR_MODEL;
    if (n != (size_t)RFPT_N_PACKED((int)nj, (int)ms))
        return RFPT_ERR_INPUT;
    memset(p, 0, sizeof *p);
    p->struct_size = (uint32_t)sizeof(rfpt_params_t);
    w.v = (double *)in; /* read only (unpack = 1) */
    w.k = 0;
    w.unpack = 1;
    w.bad = 0;
    walk(&w, p, (int)nj, (int)ms);
    p->model_fn = NULL;
    p->model_ctx = NULL;
    return w.bad ? RFPT_ERR_INPUT : RFPT_OK;
}

/* ---- runtime guards (controllers/_guards.py), one rule each ------------------------------ */

static int implausible_jump(REAL q, REAL q_prev, REAL q_prev2, REAL max_jump)
{
    /* farther from the linear extrapolation of the last two than any physical acceleration
     * takes it in one period */
    return FABS(q - (L(2.0) * q_prev - q_prev2)) > max_jump;
}

/* a timed step's measured spacing within [dt / RFPT_SPACING_RATIO, RFPT_SPACING_RATIO dt]
 * (never NaN; plausible_spacing) */
static int plausible_spacing(REAL spacing, REAL dt)
{
    return dt / (REAL)RFPT_SPACING_RATIO <= spacing && spacing <= (REAL)RFPT_SPACING_RATIO * dt;
}

/* the nominal's fault: not finite, or (once started) q_N's implausible jump (nominal_fault) */
static int nominal_fault(REAL q_nom, REAL dq_nom, REAL ddq_nom, REAL qn_prev, REAL qn_prev2,
                         REAL max_jump, int started)
{
    if (!(isfinite(q_nom) && isfinite(dq_nom) && isfinite(ddq_nom)))
        return RFPT_FAULT_NONFINITE_NOMINAL;
    if (started && implausible_jump(q_nom, qn_prev, qn_prev2, max_jump))
        return RFPT_FAULT_IMPLAUSIBLE_NOMINAL;
    return RFPT_FAULT_NONE;
}

/* a front-end fault: a joint's sample or nominal bridged (is_substitution) */
static int is_substitution(int fault)
{
    return fault == RFPT_FAULT_NONFINITE_MEASUREMENT || fault == RFPT_FAULT_IMPLAUSIBLE_MEASUREMENT
           || fault == RFPT_FAULT_IMPLAUSIBLE_SPACING || fault == RFPT_FAULT_NONFINITE_NOMINAL
           || fault == RFPT_FAULT_IMPLAUSIBLE_NOMINAL;
}

static int deformation_out_of_bounds(REAL q_def, REAL q_des, REAL max_deformation)
{
    return FABS(q_def - q_des) > max_deformation;
}

static int32_t increment(int32_t count)
{
    return count < INT32_MAX ? count + 1 : count;
}

static int32_t growth_count(REAL deviation, REAL previous, int32_t count, REAL floor_)
{
    /* consecutive cycles in which max_j |q_def_j - q_des_j| grew while above floor_ */
    if (deviation > floor_ && deviation > previous)
        return increment(count);
    return 0;
}

static int tracking_error_trips(REAL e, REAL max_error, int32_t hold)
{
    /* |e| > max_error, unless on hold after a re-arm until |e| is back within the bound */
    return hold == 0 && FABS(e) > max_error;
}

static int is_saturated(REAL u, REAL u_limit)
{
    return FABS(u) >= u_limit; /* never for a NaN u */
}

/* ---- one control cycle (controllers/_rfpt.py: rfpt_step) -------------------------------- */

int rfpt_init(rfpt_state_t *s, const rfpt_params_t *p)
{
    int rc;
    if (s == NULL)
        return RFPT_ERR_NULL;
    memset(s, 0, sizeof *s);
    s->armed = NULL;
    rc = rfpt_params_check(p);
    if (rc == RFPT_OK)
        s->armed = p;
    return rc;
}

/* the joint's (previous deformed, realized) acceleration pair as the deformation sees it:
 * through identical compartments, low-pass + delay lines, or raw (feed_pair) */
static void feed_pair(const rfpt_params_t *p, rfpt_core_t *c, int j, REAL def_in, REAL real_in,
                      REAL *def_out, REAL *real_out)
{
    const jparams_t *jp = &p->joint[j];
    joint_t *js = &c->joint[j];
    if (IS_LOWPASS(p)) {
        rfpt_delays_t *dl = &c->delays[j];
        *def_out = lowpass_delay(&jp->lowpass_acc, p->delay, js->f_def, dl->delay_def, def_in);
        *real_out = lowpass_delay(&jp->lowpass_acc, p->delay, js->f_real, dl->delay_real,
                                  real_in);
    } else if (p->variant != RFPT_VARIANT_EXACT_DELAY) {
        *def_out = compartment_step(&jp->filter_acc, js->f_def, def_in);
        *real_out = compartment_step(&jp->filter_acc, js->f_real, real_in);
    } else {
        *def_out = def_in;
        *real_out = real_in;
    }
}

/* the nominal's state of a joint at a (re)start: its history the motion at its velocity
 * (seed_nominal) */
static void seed_nominal(joint_t *js, REAL dt, REAL q_nom, REAL dq_nom, REAL ddq_nom)
{
    js->qn_hist[0] = q_nom;
    js->qn_hist[1] = q_nom - dt * dq_nom;
    js->dqn_in = dq_nom;
    js->ddqn_in = ddq_nom;
    js->nominal_missed = 0;
}

/* joint j's nominal into its state, or its substitute (accept_nominal); *lost: it cannot be
 * bridged (before the start, or more than RFPT_MAX_SUBSTITUTED cycles in a row) */
static int accept_nominal(const rfpt_params_t *p, joint_t *js, int j, int started, REAL q_nom,
                          REAL dq_nom, REAL ddq_nom, int *lost)
{
    REAL extrapolated;
    int fault = nominal_fault(q_nom, dq_nom, ddq_nom, js->qn_hist[0], js->qn_hist[1],
                              p->joint[j].guards.max_jump, started);
    *lost = 0;
    if (fault == RFPT_FAULT_NONE) {
        if (started) {
            js->qn_hist[1] = js->qn_hist[0];
            js->qn_hist[0] = q_nom;
            js->dqn_in = dq_nom;
            js->ddqn_in = ddq_nom;
            js->nominal_missed = 0;
        } else {
            seed_nominal(js, p->dt, q_nom, dq_nom, ddq_nom);
        }
        return fault;
    }
    js->nominal_missed = increment(js->nominal_missed);
    extrapolated = L(2.0) * js->qn_hist[0] - js->qn_hist[1];
    js->qn_hist[1] = js->qn_hist[0];
    js->qn_hist[0] = extrapolated;
    *lost = !started || js->nominal_missed > RFPT_MAX_SUBSTITUTED;
    return fault;
}

/* stage 1 per joint: accept the sample or substitute it, the nominal likewise (_front_end);
 * *substituted, *lost */
static int front_end(const rfpt_params_t *p, rfpt_core_t *c, int n, const REAL *q,
                     const REAL *dq, const REAL *ddq, const REAL *q_nom, const REAL *dq_nom,
                     const REAL *ddq_nom, int spacing_ok, int *substituted, int *lost)
{
    int j, fault = RFPT_FAULT_NONE, started = c->global.started != 0;
    *substituted = 0;
    *lost = 0;
    for (j = 0; j < n; ++j) {
        joint_t *js = &c->joint[j];
        REAL dqj = dq != NULL ? dq[j] : L(0.0), ddqj = ddq != NULL ? ddq[j] : L(0.0);
        int nominal_lost, finite;
        int nominal = accept_nominal(p, js, j, started, q_nom[j], dq_nom[j], ddq_nom[j],
                                     &nominal_lost);
        if (nominal != RFPT_FAULT_NONE) {
            *lost = *lost || nominal_lost;
            *substituted = 1;
            fault = nominal;
        }
        finite = measurement_is_finite(p->derivatives, q[j], dqj, ddqj);
        if (finite && spacing_ok && !(started && implausible_jump(q[j], js->hist[0], js->hist[1],
                                                                  p->joint[j].guards.max_jump))) {
            js->missed = 0;
            js->q_in = q[j];
            js->dq_in = dqj;
            js->ddq_in = ddqj;
            js->sample_fault = nominal;
        } else {
            int jf = !finite      ? RFPT_FAULT_NONFINITE_MEASUREMENT
                     : !spacing_ok ? RFPT_FAULT_IMPLAUSIBLE_SPACING
                                   : RFPT_FAULT_IMPLAUSIBLE_MEASUREMENT;
            js->missed = increment(js->missed);
            if (!started || js->missed > RFPT_MAX_SUBSTITUTED)
                *lost = 1;
            /* bridge the gap: linear extrapolation keeps the eq. 32 history on its time grid */
            js->q_in = L(2.0) * js->hist[0] - js->hist[1];
            js->dq_in = js->diag.dq_raw;
            js->ddq_in = js->diag.ddq_raw;
            js->sample_fault = jf;
            *substituted = 1;
            fault = jf;
        }
    }
    return fault;
}

/* the first cycle (or the restart after a loss): history, position compartments at rest
 * (docs/conventions.md §3.5), the history seeded with the last velocity estimate (_quiet_past) */
static void quiet_past(const rfpt_params_t *p, rfpt_core_t *c, int n, const REAL *q_nom,
                       const REAL *dq_nom)
{
    int j, i, lowpass = IS_LOWPASS(p);
    for (j = 0; j < n; ++j) {
        const jparams_t *jp = &p->joint[j];
        joint_t *js = &c->joint[j];
        REAL qj = js->q_in;
        for (i = 0; i < RFPT_HISTORY; ++i)
            js->hist[i] = restart_history(qj, js->diag.dq_raw, p->dt, i);
        compartment_rest(&jp->filter_qv, js->f_q, qj);
        compartment_rest(&jp->filter_qv, js->f_qn, q_nom[j]);
        compartment_rest(&jp->filter_qv, js->f_dqn, dq_nom[j]);
        if (lowpass) { /* quiet past: position at rest at q(0), the others at 0 */
            rfpt_delays_t *dl = &c->delays[j];
            lowpass_delay_rest(&jp->lowpass_qv, p->delay, js->f_q, dl->delay_q, qj);
            lowpass_delay_rest(&jp->lowpass_qv, p->delay, js->f_dq, dl->delay_dq, L(0.0));
            lowpass_delay_rest(&jp->lowpass_acc, p->delay, js->f_def, dl->delay_def, L(0.0));
            lowpass_delay_rest(&jp->lowpass_acc, p->delay, js->f_real, dl->delay_real, L(0.0));
        }
    }
    for (i = 0; i < RFPT_HISTORY - 1; ++i)
        c->global.hist_dt[i] = p->dt;
}

/* stages 1-3 per joint: eq. 32, the feedback treatment, eq. 14 (_error_rule), on each joint's
 * nominal of the cycle or its substitute (accept_nominal) */
static void error_rule(const rfpt_params_t *p, rfpt_core_t *c, int n, REAL spacing)
{
    const int source = p->derivatives, order = p->order;
    const REAL dt = p->dt;
    const int filtered = p->variant != RFPT_VARIANT_EXACT_DELAY;
    const int lowpass = IS_LOWPASS(p);
    const int aligned = p->variant == RFPT_VARIANT_DOUBLE_COMPARTMENT_ALIGNED;
    const int filter_q = filtered && p->filter_position != 0;
    const int filter_dq = filtered && p->filter_velocity != 0;
    const int timed = spacing > L(0.0) && source != RFPT_DERIVATIVES_MEASURED;
    REAL *hd = c->global.hist_dt;
    int j;
    if (timed) {
        /* measured instants: eq. 32a on the unequal spacing, eq. 32b per nominal cycle (the
         * error integral keeps the nominal dt too; docs/conventions.md §3.11) */
        hd[2] = hd[1];
        hd[1] = hd[0];
        hd[0] = spacing;
    }
    for (j = 0; j < n; ++j) {
        const jparams_t *jp = &p->joint[j];
        joint_t *js = &c->joint[j];
        rfpt_delays_t *dl = &c->delays[j];
        REAL qm = js->q_in, dq_raw, ddq_raw, q_used, dq_used, q_ref, dq_ref, e, de;
        push_position(js->hist, qm);
        if (timed) {
            dq_raw = backward_velocity_unequal(js->hist, hd[0], hd[1]);
            ddq_raw = backward_acceleration(js->hist, dt);
        } else if (source == RFPT_DERIVATIVES_MEASURED) {
            dq_raw = js->dq_in;
            ddq_raw = js->ddq_in;
        } else {
            dq_raw = backward_velocity(js->hist, dt);
            ddq_raw = backward_acceleration(js->hist, dt);
        }
        if (lowpass) {
            q_used = filter_q ? lowpass_delay(&jp->lowpass_qv, p->delay, js->f_q, dl->delay_q, qm)
                              : qm;
            dq_used = filter_dq ? lowpass_delay(&jp->lowpass_qv, p->delay, js->f_dq,
                                                dl->delay_dq, dq_raw)
                                : dq_raw;
        } else {
            q_used = filter_q ? compartment_step(&jp->filter_qv, js->f_q, qm) : qm;
            dq_used = filter_dq ? compartment_step(&jp->filter_qv, js->f_dq, dq_raw) : dq_raw;
        }
        q_ref = js->qn_hist[0];
        dq_ref = js->dqn_in;
        if (aligned) {
            if (filter_q)
                q_ref = compartment_step(&jp->filter_qv, js->f_qn, js->qn_hist[0]);
            if (filter_dq)
                dq_ref = compartment_step(&jp->filter_qv, js->f_dqn, js->dqn_in);
        }
        e = q_ref - q_used;
        de = dq_ref - dq_used;
        integrate_error(js->integrals, e, dt, order - 2 > 0 ? order - 2 : 0);
        js->diag.ddq_des = desired_acceleration(js->ddqn_in, de, e, js->integrals, jp->gains,
                                                order);
        js->diag.q_used = q_used;
        js->diag.dq_raw = dq_raw;
        js->diag.dq_used = dq_used;
        js->diag.ddq_raw = ddq_raw;
        js->e_last = e;
        js->de_last = de;
    }
}

/* the divergence guards over the joints (docs/guards.md; _divergence_guards) */
static int divergence_guards(const rfpt_params_t *p, rfpt_core_t *c, int n)
{
    rfpt_global_state_t *g = &c->global;
    REAL deviation = L(0.0);
    int j, out_of_bounds = 0, trips = 0, within = 1;
    const int32_t hold = g->error_hold;
    for (j = 0; j < n; ++j) {
        const rfpt_joint_guards_t *jg = &p->joint[j].guards;
        const joint_t *js = &c->joint[j];
        REAL d = FABS(js->diag.ddq_def - js->diag.ddq_des);
        if (!(d <= deviation))
            deviation = d;
        if (deformation_out_of_bounds(js->diag.ddq_def, js->diag.ddq_des, jg->max_deformation))
            out_of_bounds = 1;
        if (tracking_error_trips(js->e_last, jg->max_error, hold))
            trips = 1;
        if (!(FABS(js->e_last) <= jg->max_error))
            within = 0;
    }
    g->growth = growth_count(deviation, g->deviation, g->growth, p->guards.growth_floor);
    g->deviation = deviation;
    if (within) /* back within the bound: the guard re-arms */
        g->error_hold = 0;
    if (out_of_bounds)
        return RFPT_FAULT_DEFORMATION_BOUND;
    if (g->growth >= p->guards.growth_cycles)
        return RFPT_FAULT_DEFORMATION_DIVERGING;
    if (trips)
        return RFPT_FAULT_TRACKING_ERROR;
    return RFPT_FAULT_NONE;
}

/* computed torque from this cycle on: every joint's q_def = q_des (_fallback) */
static void fallback(rfpt_core_t *c, int n)
{
    int j;
    c->global.fallback = 1;
    for (j = 0; j < n; ++j)
        c->joint[j].diag.ddq_def = c->joint[j].diag.ddq_des;
}

/* stages 4-5: the pair and the deformation (or computed torque: first cycle, CTC, the fallback
 * after a divergence fault) with the divergence guards (_deform) */
static int deform(const rfpt_params_t *p, rfpt_core_t *c, int n, int first, int fault,
                  int substituted)
{
    rfpt_global_state_t *g = &c->global;
    const int in_fallback = g->fallback != 0;
    int j, projection;
    if (first || p->adaptive == 0 || in_fallback) {
        /* initial condition of eq. 15; plain CTC; the fallback after a divergence fault */
        for (j = 0; j < n; ++j) {
            rfpt_diag_t *d = &c->joint[j].diag;
            if (in_fallback) { /* keep the pair's filters current for a re-arm */
                REAL d_unused, r_unused;
                feed_pair(p, c, j, c->joint[j].def_prev, d->ddq_raw, &d_unused, &r_unused);
            }
            d->ddq_def = d->ddq_des;
            d->ddq_def_used = d->ddq_des;
            d->ddq_real_used = d->ddq_raw;
        }
        if (in_fallback) {
            fault = RFPT_FAULT_ADAPTATION_OFF;
            g->fallback = increment(g->fallback);
            if (p->guards.rearm_cycles > 0 && g->fallback > p->guards.rearm_cycles) {
                g->fallback = 0; /* adaptation back on next cycle */
                g->growth = 0;
                g->saturated = 0;
                /* the fallback's own tracking error must not trip the re-armed deformation */
                g->error_hold = 1;
            }
        }
        return fault;
    }
    projection = p->deformation == RFPT_DEFORMATION_PROJECTION;
    for (j = 0; j < n; ++j) {
        joint_t *js = &c->joint[j];
        REAL def_used, real_used;
        if (js->sample_fault != RFPT_FAULT_NONE || (projection && substituted)) {
            js->diag.ddq_def = js->def_prev; /* held (the pair as it was) */
            continue;
        }
        feed_pair(p, c, j, js->def_prev, js->diag.ddq_raw, &def_used, &real_used);
        js->diag.ddq_def_used = def_used;
        js->diag.ddq_real_used = real_used;
        if (!projection) /* eq. 15 per joint */
            js->diag.ddq_def = deformation(def_used, real_used, js->diag.ddq_des, p->k_c, p->b_c,
                                           p->a_c);
    }
    if (substituted)
        return fault;
    if (projection)
        g->h_norm = projection_deformation(p, c, n);
    {
        int guard_fault = divergence_guards(p, c, n); /* off: infinite bounds never trip */
        if (guard_fault != RFPT_FAULT_NONE) {       /* computed torque from this cycle on */
            fallback(c, n);
            return guard_fault;
        }
    }
    return fault;
}

/* the saturation guard: some |u_j| >= u_limit_j for more than max_saturated_cycles cycles
 * trips (returns 1) unless the adaptation is already off (_saturation) */
static int saturation(const rfpt_params_t *p, rfpt_core_t *c, int n, const REAL *u)
{
    rfpt_global_state_t *g = &c->global;
    int j, saturated = 0;
    for (j = 0; j < n; ++j)
        if (is_saturated(u[j], p->joint[j].guards.u_limit))
            saturated = 1;
    g->saturated = saturated ? increment(g->saturated) : 0;
    return g->saturated > p->guards.max_saturated_cycles && g->fallback == 0 && p->adaptive != 0;
}

static void commit(rfpt_core_t *c, int n, int fault, int substituted, const REAL *u)
{
    const int substitution = is_substitution(fault);
    int j;
    c->global.started = 1;
    c->global.substituted = substituted ? 1 : 0;
    c->global.fault = fault;
    for (j = 0; j < n; ++j) {
        joint_t *js = &c->joint[j];
        js->def_prev = js->diag.ddq_def;
        js->u_last = u[j];
        js->diag.fault = substitution ? js->sample_fault : fault;
    }
}

/* every joint holds its last valid output; the cycle's fault is fault (_hold) */
static int hold(rfpt_core_t *c, int n, int fault, REAL *u)
{
    int j;
    c->global.fault = fault;
    for (j = 0; j < n; ++j) {
        c->joint[j].diag.fault = fault;
        u[j] = c->joint[j].u_last;
    }
    return fault;
}

/* the parts of the core a cycle of n joints changes (the rollback copy) */
static void copy_core(rfpt_core_t *to, const rfpt_core_t *from, int n, int lowpass)
{
    memcpy(to->joint, from->joint, (size_t)n * sizeof from->joint[0]);
    to->global = from->global;
    if (lowpass)
        memcpy(to->delays, from->delays, (size_t)n * sizeof from->delays[0]);
}

/* a block the step may not run: hold, flag; the joint count the caller gave (within bounds) */
static int refuse(const rfpt_params_t *p, rfpt_state_t *s, REAL *u)
{
    int n = 0;
    if (p != NULL)
        n = p->n_joints < 0 ? 0 : p->n_joints > RFPT_MAX_JOINTS ? RFPT_MAX_JOINTS : p->n_joints;
    return hold(&s->core, n, RFPT_FAULT_INVALID_PARAMETERS, u);
}

static int step(const rfpt_params_t *p, rfpt_state_t *s, REAL spacing, const REAL *q,
                const REAL *dq, const REAL *ddq, const REAL *q_nom, const REAL *dq_nom,
                const REAL *ddq_nom, REAL *u)
{
    rfpt_core_t *c = &s->core;
    const int n = p->n_joints;
    const int lowpass = IS_LOWPASS(p);
    /* a timed step's spacing outside the band: the samples are bridged, the history records
     * dt for them (plausible_spacing) */
    const int spacing_ok = !(spacing > L(0.0) && p->derivatives != RFPT_DERIVATIVES_MEASURED)
                           || plausible_spacing(spacing, p->dt);
    int fault, substituted, lost, first, attempt, j;
    fault = front_end(p, c, n, q, dq, ddq, q_nom, dq_nom, ddq_nom, spacing_ok, &substituted,
                      &lost);
    if (lost) {
        c->global.started = 0; /* restart at the next complete sample */
        return hold(c, n, RFPT_FAULT_MEASUREMENT_LOST, u);
    }
    first = c->global.started == 0;
    if (first)
        quiet_past(p, c, n, q_nom, dq_nom);
    copy_core(&s->backup, c, n, lowpass); /* the pre-cycle state, for a rollback */
    error_rule(p, c, n, spacing_ok ? spacing : p->dt);
    fault = deform(p, c, n, first, fault, substituted);
    for (attempt = 0; attempt < 2; ++attempt) {
        model_inputs(p, s, n, u);
        if (attempt == 1 || !saturation(p, c, n, u))
            break;
        fault = RFPT_FAULT_SATURATED; /* the saturation guard trips: computed torque */
        fallback(c, n);
    }
    for (j = 0; j < n; ++j)
        if (!(isfinite(u[j]) && isfinite(c->joint[j].diag.ddq_def))) {
            copy_core(c, &s->backup, n, lowpass);
            return hold(c, n, RFPT_FAULT_NONFINITE_OUTPUT, u);
        }
    commit(c, n, fault, substituted, u);
    return fault;
}

int rfpt_step_n(const rfpt_params_t *p, rfpt_state_t *s, const REAL *q, const REAL *dq,
                const REAL *ddq, const REAL *q_nom, const REAL *dq_nom, const REAL *ddq_nom,
                REAL *u)
{
    if (s == NULL || u == NULL)
        return RFPT_FAULT_INVALID_PARAMETERS;
    if (p == NULL || s->armed != p || q == NULL || q_nom == NULL || dq_nom == NULL
        || ddq_nom == NULL
        || (p->derivatives == RFPT_DERIVATIVES_MEASURED && (dq == NULL || ddq == NULL)))
        return refuse(p, s, u); /* not the block the state was armed with */
    return step(p, s, L(0.0), q, dq, ddq, q_nom, dq_nom, ddq_nom, u);
}

int rfpt_step_timed_n(const rfpt_params_t *p, rfpt_state_t *s, REAL dt_k, const REAL *q,
                      const REAL *dq, const REAL *ddq, const REAL *q_nom, const REAL *dq_nom,
                      const REAL *ddq_nom, REAL *u)
{
    if (s == NULL || u == NULL)
        return RFPT_FAULT_INVALID_PARAMETERS;
    if (p == NULL || s->armed != p || q == NULL || q_nom == NULL || dq_nom == NULL
        || ddq_nom == NULL
        || (p->derivatives == RFPT_DERIVATIVES_MEASURED && (dq == NULL || ddq == NULL)))
        return refuse(p, s, u); /* not the armed block: hold, flag */
    /* not > 0 (or NaN): outside the band as well (the samples bridged; Controller.step) */
    return step(p, s, dt_k > L(0.0) ? dt_k : (REAL)INFINITY, q, dq, ddq, q_nom, dq_nom, ddq_nom,
                u);
}

/* ---- saturation-aware deformation (controllers/_rfpt.py: rfpt_applied) ------------------ */

void rfpt_applied_n(const rfpt_params_t *p, rfpt_state_t *s, const REAL *u_applied)
{
    int n, j, same = 1;
    REAL *x;
    if (p == NULL || s == NULL || u_applied == NULL || s->armed != p || p->anti_windup == 0
        || s->core.global.started == 0)
        return;
    n = p->n_joints;
    for (j = 0; j < n; ++j) {
        if (!isfinite(u_applied[j]))
            return;
        if (u_applied[j] != s->core.joint[j].u_last)
            same = 0;
    }
    if (same)
        return;
    x = s->scratch;
    for (j = 0; j < n; ++j) { /* at the velocity and position the cycle used */
        const joint_t *js = &s->core.joint[j];
        x[j] = js->def_prev; /* where a numerical inverse starts */
        x[n + j] = js->diag.dq_used;
        x[2 * n + j] = js->diag.q_used;
        x[3 * n + j] = u_applied[j];
    }
    /* the previous deformed accelerations become the ones the applied inputs answer */
    if (model_accelerations(p, s, n))
        for (j = 0; j < n; ++j)
            s->core.joint[j].def_prev = x[j];
}

/* ---- bumpless start (controllers/_rfpt_start.py: rfpt_start_from) ----------------------- */

static REAL motion_history(REAL q, REAL dq, REAL ddq, REAL jerk, REAL dt, int i)
{
    /* entry i (newest first) of the motion through q whose eq. 32a/32b estimates are dq, ddq,
     * with third derivative jerk (eq. 32a lags a cubic by dt^2 jerk / 3, eq. 32b is exact) */
    REAL h = (REAL)i * dt;
    REAL v = dq + dt * dt * jerk / L(3.0);
    return q - h * v + L(0.5) * h * h * ddq - h * h * h * jerk / L(6.0);
}

static REAL compartment_ramp(const rfpt_compartment_t *c, REAL x[2], REAL u0, REAL rate,
                             REAL dt)
{
    /* the steady state of the discrete recursion (eq. 22) under the sampled ramp
     * u0 + rate (j - k) dt, just after the input u0: x = D u0 - (I - Phi)^-1 Phi D rate dt,
     * D = (I - Phi)^-1 Gamma; returns the output S_2 / tau (eq. 29; _ramp) */
    REAL d0 = c->gamma0 / (L(1.0) - c->phi00);
    REAL d1 = (c->gamma1 + c->phi10 * d0) / (L(1.0) - c->phi11);
    REAL b0 = d0 * rate * dt;
    REAL b1 = d1 * rate * dt;
    REAL y0 = c->phi00 * b0 / (L(1.0) - c->phi00);
    REAL y1 = (c->phi10 * b0 + c->phi11 * b1 + c->phi10 * y0) / (L(1.0) - c->phi11);
    x[0] = d0 * u0 - y0;
    x[1] = d1 * u0 - y1;
    return x[1] * c->inv_tau;
}

static REAL lowpass_delay_ramp(const rfpt_lowpass_t *c, int delay, REAL *x, REAL *line,
                               REAL u0, REAL rate, REAL dt)
{
    /* the low-pass and delay line in the steady state of the sampled ramp just after its
     * input u0; returns the delay line's output of that instant (_lowpass_delay_ramp) */
    REAL d = c->gamma / (L(1.0) - c->phi);
    REAL b = d * rate * dt, y, stp;
    int i;
    x[0] = d * u0 - c->phi * b / (L(1.0) - c->phi);
    y = x[0] * c->inv_tau; /* the low-pass output now; it rises by b / tau per cycle */
    stp = b * c->inv_tau;
    for (i = 0; i < delay; ++i) /* oldest first: entry i entered delay - 1 - i cycles ago */
        line[i] = y - (REAL)(delay - 1 - i) * stp;
    line[delay] = L(0.0);
    return y - (REAL)delay * stp;
}

/* joint j's position and velocity compartments (or low-passes) on their ramps (_signal_ramps) */
static void signal_ramps(const rfpt_params_t *p, rfpt_core_t *c, int j, REAL q, REAL dq,
                         REAL rate, REAL q_nom, REAL dq_nom, REAL ddq_nom, REAL *q_used,
                         REAL *dq_used, REAL *q_ref, REAL *dq_ref)
{
    const jparams_t *jp = &p->joint[j];
    joint_t *js = &c->joint[j];
    rfpt_delays_t *dl = &c->delays[j];
    const int filter_q = p->variant != RFPT_VARIANT_EXACT_DELAY && p->filter_position != 0;
    const int filter_dq = p->variant != RFPT_VARIANT_EXACT_DELAY && p->filter_velocity != 0;
    REAL q_lag, dq_lag;
    *q_used = q;
    *dq_used = dq;
    *q_ref = q_nom;
    *dq_ref = dq_nom;
    if (IS_LOWPASS(p)) {
        q_lag = lowpass_delay_ramp(&jp->lowpass_qv, p->delay, js->f_q, dl->delay_q, q, dq, p->dt);
        dq_lag = lowpass_delay_ramp(&jp->lowpass_qv, p->delay, js->f_dq, dl->delay_dq, dq, rate,
                                    p->dt);
    } else {
        REAL qn_lag, dqn_lag;
        q_lag = compartment_ramp(&jp->filter_qv, js->f_q, q, dq, p->dt);
        dq_lag = compartment_ramp(&jp->filter_qv, js->f_dq, dq, rate, p->dt);
        qn_lag = compartment_ramp(&jp->filter_qv, js->f_qn, q_nom, dq_nom, p->dt);
        dqn_lag = compartment_ramp(&jp->filter_qv, js->f_dqn, dq_nom, ddq_nom, p->dt);
        if (p->variant == RFPT_VARIANT_DOUBLE_COMPARTMENT_ALIGNED) {
            if (filter_q)
                *q_ref = qn_lag;
            if (filter_dq)
                *dq_ref = dqn_lag;
        }
    }
    if (filter_q)
        *q_used = q_lag;
    if (filter_dq)
        *dq_used = dq_lag;
}

/* joint j's (deformed, realized) pair filters on the ramp of rate r_def; the pair as the next
 * cycle's deformation will see it (_pair_ramps) */
static void pair_ramps(const rfpt_params_t *p, rfpt_core_t *c, int j, REAL ddq0, REAL real,
                       REAL r_def, REAL *def_next, REAL *real_next)
{
    const jparams_t *jp = &p->joint[j];
    joint_t *js = &c->joint[j];
    rfpt_delays_t *dl = &c->delays[j];
    const REAL dt = p->dt;
    *def_next = ddq0;
    *real_next = real + dt * r_def;
    if (IS_LOWPASS(p)) {
        const rfpt_lowpass_t *acc = &jp->lowpass_acc;
        *def_next = lowpass_delay_ramp(acc, p->delay, js->f_def, dl->delay_def, ddq0, r_def, dt);
        *real_next = lowpass_delay_ramp(acc, p->delay, js->f_real, dl->delay_real, *real_next,
                                        r_def, dt);
        lowpass_delay_ramp(acc, p->delay, js->f_def, dl->delay_def, ddq0 - dt * r_def, r_def, dt);
        lowpass_delay_ramp(acc, p->delay, js->f_real, dl->delay_real, real, r_def, dt);
    } else if (p->variant != RFPT_VARIANT_EXACT_DELAY) {
        const rfpt_compartment_t *acc = &jp->filter_acc;
        *def_next = compartment_ramp(acc, js->f_def, ddq0, r_def, dt);
        *real_next = compartment_ramp(acc, js->f_real, *real_next, r_def, dt);
        compartment_ramp(acc, js->f_def, ddq0 - dt * r_def, r_def, dt);
        compartment_ramp(acc, js->f_real, real, r_def, dt);
    }
}

static REAL finite_or(REAL x, REAL otherwise)
{
    return isfinite(x) ? x : otherwise;
}

int rfpt_start_from_n(const rfpt_params_t *p, rfpt_state_t *s, const REAL *u_now,
                      const REAL *q, const REAL *dq, const REAL *ddq, const REAL *q_nom,
                      const REAL *dq_nom, const REAL *ddq_nom, const REAL *u_prev)
{
    rfpt_core_t *c;
    REAL *x, dt, deviation = L(0.0);
    int n, j, i, prev_known = 1;
    if (p == NULL || s == NULL || u_now == NULL || q == NULL || dq == NULL || ddq == NULL
        || q_nom == NULL || dq_nom == NULL || ddq_nom == NULL)
        return RFPT_ERR_NULL;
    if (s->armed != p)
        return RFPT_ERR_NOT_ARMED;
    n = p->n_joints;
    for (j = 0; j < n; ++j)
        if (!(isfinite(u_now[j]) && (u_prev == NULL || !isinf(u_prev[j])) && isfinite(q[j])
              && isfinite(dq[j]) && !isinf(ddq[j]) && isfinite(q_nom[j]) && isfinite(dq_nom[j])
              && isfinite(ddq_nom[j])))
            return RFPT_ERR_INPUT;
    c = &s->core;
    x = s->scratch;
    dt = p->dt;
    memset(c, 0, sizeof *c);
    memset(s->scratch, 0, sizeof s->scratch);
    for (j = 0; j < n; ++j) { /* mid-motion: every compartment as after its input's ramp */
        joint_t *js = &c->joint[j];
        REAL q_used, dq_used, q_ref, dq_ref;
        signal_ramps(p, c, j, q[j], dq[j], finite_or(ddq[j], L(0.0)), q_nom[j], dq_nom[j],
                     ddq_nom[j], &q_used, &dq_used, &q_ref, &dq_ref);
        js->diag.q_used = q_used;
        js->diag.dq_used = dq_used;
        js->e_last = q_ref - q_used;
        js->de_last = dq_ref - dq_used;
        x[n + j] = dq_used;
        x[2 * n + j] = q_used;
        x[3 * n + j] = u_now[j];
    }
    if (!model_accelerations(p, s, n)) { /* a model that does not reach u_now: not started */
        memset(c, 0, sizeof *c);
        memset(s->scratch, 0, sizeof s->scratch);
        return RFPT_ERR_INPUT;
    }
    for (j = 0; j < n; ++j)
        c->joint[j].def_prev = x[j]; /* ddq0, the model's acceleration of u_now */
    /* the rates of q_def the other controller's outputs show (one cycle back along the ramps) */
    for (j = 0; j < n; ++j) {
        const joint_t *js = &c->joint[j];
        REAL up = u_prev != NULL ? u_prev[j] : (REAL)NAN;
        prev_known = prev_known && isfinite(up);
        x[j] = L(0.0);
        x[n + j] = js->diag.dq_used - dt * finite_or(ddq[j], L(0.0));
        x[2 * n + j] = js->diag.q_used - dt * dq[j];
        x[3 * n + j] = up;
    }
    prev_known = prev_known && model_accelerations(p, s, n);
    for (j = 0; j < n; ++j) {
        const jparams_t *jp = &p->joint[j];
        joint_t *js = &c->joint[j];
        REAL ddq0 = js->def_prev, rate = finite_or(ddq[j], L(0.0));
        REAL real = finite_or(ddq[j], ddq0);
        REAL r_def = prev_known ? (ddq0 - x[j]) / dt : L(0.0);
        REAL def_next, real_next, m, target, ddq_des, d;
        if (!isfinite(r_def))
            r_def = L(0.0);
        for (i = 0; i < RFPT_HISTORY; ++i)
            js->hist[i] = motion_history(q[j], dq[j], rate, r_def, dt, i);
        /* the pair as the next cycle's deformation will see it, and the pair filters' state */
        pair_ramps(p, c, j, ddq0, real, r_def, &def_next, &real_next);
        /* the desired acceleration at which eq. 15 advances q_def by r dt next cycle, one
         * cycle back (it changes at the realized acceleration's rate) */
        m = deformation_mismatch(def_next, ddq0 + dt * r_def, p->k_c, p->b_c, p->a_c);
        if (!isfinite(m))
            m = L(0.0);
        target = real_next + m - dt * r_def;
        ddq_des = desired_acceleration(ddq_nom[j], js->de_last, js->e_last, js->integrals,
                                       jp->gains, p->order);
        if (p->order >= 3) { /* the first integral absorbs the difference (back-calculation) */
            js->integrals[0] = (target - ddq_des) / jp->gains[2];
            ddq_des = desired_acceleration(ddq_nom[j], js->de_last, js->e_last, js->integrals,
                                           jp->gains, p->order);
        }
        d = FABS(ddq0 - ddq_des);
        if (!(d <= deviation))
            deviation = d;
        js->u_last = u_now[j];
        js->diag.dq_raw = dq[j];
        js->diag.ddq_raw = real;
        js->diag.ddq_real_used = real;
        js->diag.ddq_des = ddq_des;
        js->diag.ddq_def = ddq0;
        js->diag.ddq_def_used = ddq0;
        js->diag.fault = RFPT_FAULT_NONE;
        seed_nominal(js, dt, q_nom[j], dq_nom[j], ddq_nom[j]); /* the nominal's jump check */
    }
    for (i = 0; i < RFPT_HISTORY - 1; ++i)
        c->global.hist_dt[i] = dt;
    c->global.started = 1;
    /* the other controller's tracking error must not trip the tracking-error guard */
    c->global.error_hold = 1;
    c->global.deviation = deviation;
    c->global.fault = RFPT_FAULT_NONE;
    return RFPT_OK;
}

/* ---- run-time parameter changes (controllers/_rfpt_start.py: rfpt_rederive) ------------- */

static void rescale(REAL *x, int n, REAL factor)
{
    int i;
    for (i = 0; i < n; ++i)
        x[i] *= factor;
}

int rfpt_set_params(rfpt_state_t *s, const rfpt_params_t *p)
{
    /* bumpless: every compartment's (low-pass's) content scaled by tau_new / tau_old (outputs
     * S / tau unchanged), the integrals the new order does not use cleared, the first integral
     * absorbing the change of the gains (q_des of eq. 14 at the latest errors unchanged) */
    const rfpt_params_t *old;
    int rc, j, i, started, lowpass;
    if (s == NULL)
        return RFPT_ERR_NULL;
    rc = rfpt_params_check(p);
    if (rc != RFPT_OK)
        return rc;
    old = s->armed;
    lowpass = IS_LOWPASS(p);
    if (old != NULL) {
        const int old_lowpass = IS_LOWPASS(old);
        if (p->n_joints != old->n_joints)
            return RFPT_ERR_JOINTS;
        if (old_lowpass != lowpass || (lowpass && p->delay != old->delay))
            return RFPT_ERR_DELAY; /* the delay lines would not carry over */
    }
    started = old != NULL && s->core.global.started != 0;
    for (j = 0; j < p->n_joints; ++j) {
        const jparams_t *jn = &p->joint[j];
        joint_t *js = &s->core.joint[j];
        const int first_unused = p->order - 2 > 0 ? p->order - 2 : 0;
        REAL f_qv, f_acc, f_qvn, before, after;
        int width;
        if (!started) {
            for (i = first_unused; i < RFPT_MAX_ORDER - 2; ++i)
                js->integrals[i] = L(0.0);
            continue;
        }
        {
            const jparams_t *jo = &old->joint[j];
            if (lowpass) {
                f_qv = jo->lowpass_qv.inv_tau / jn->lowpass_qv.inv_tau;
                f_acc = jo->lowpass_acc.inv_tau / jn->lowpass_acc.inv_tau;
                width = 1;
            } else {
                f_qv = jo->filter_qv.inv_tau / jn->filter_qv.inv_tau;
                f_acc = jo->filter_acc.inv_tau / jn->filter_acc.inv_tau;
                width = 2;
            }
            rescale(js->f_q, width, f_qv);
            rescale(js->f_dq, width, f_qv);
            rescale(js->f_def, width, f_acc);
            rescale(js->f_real, width, f_acc);
            f_qvn = jo->filter_qv.inv_tau / jn->filter_qv.inv_tau;
            rescale(js->f_qn, 2, f_qvn);
            rescale(js->f_dqn, 2, f_qvn);
            before = desired_acceleration(L(0.0), js->de_last, js->e_last, js->integrals,
                                          jo->gains, old->order);
        }
        for (i = first_unused; i < RFPT_MAX_ORDER - 2; ++i)
            js->integrals[i] = L(0.0); /* unused at this order: start from 0 if used again */
        if (old->order >= 3 && p->order >= 3) {
            after = desired_acceleration(L(0.0), js->de_last, js->e_last, js->integrals,
                                         jn->gains, p->order);
            js->integrals[0] += (before - after) / jn->gains[2];
        }
    }
    s->armed = p;
    return RFPT_OK;
}

/* ---- one axis: the n-joint calls on one joint ------------------------------------------- */

static int one_axis(const rfpt_params_t *p)
{
    return p != NULL && p->n_joints == 1;
}

RFPT_REAL rfpt_step(const rfpt_params_t *p, rfpt_state_t *s, REAL q_meas, REAL dq_meas,
                    REAL ddq_meas, REAL q_nom, REAL dq_nom, REAL ddq_nom)
{
    REAL u = L(0.0);
    if (s == NULL)
        return u;
    if (!one_axis(p)) {
        hold(&s->core, 1, RFPT_FAULT_INVALID_PARAMETERS, &u);
        return u;
    }
    (void)rfpt_step_n(p, s, &q_meas, &dq_meas, &ddq_meas, &q_nom, &dq_nom, &ddq_nom, &u);
    return u;
}

RFPT_REAL rfpt_step_timed(const rfpt_params_t *p, rfpt_state_t *s, REAL dt_k, REAL q_meas,
                          REAL dq_meas, REAL ddq_meas, REAL q_nom, REAL dq_nom, REAL ddq_nom)
{
    REAL u = L(0.0);
    if (s == NULL)
        return u;
    if (!one_axis(p)) {
        hold(&s->core, 1, RFPT_FAULT_INVALID_PARAMETERS, &u);
        return u;
    }
    (void)rfpt_step_timed_n(p, s, dt_k, &q_meas, &dq_meas, &ddq_meas, &q_nom, &dq_nom, &ddq_nom,
                            &u);
    return u;
}

void rfpt_applied(const rfpt_params_t *p, rfpt_state_t *s, REAL u_applied)
{
    if (one_axis(p))
        rfpt_applied_n(p, s, &u_applied);
}

int rfpt_start_from_prev(const rfpt_params_t *p, rfpt_state_t *s, REAL u_now, REAL u_prev,
                         REAL q, REAL dq, REAL ddq, REAL q_nom, REAL dq_nom, REAL ddq_nom)
{
    if (p == NULL || s == NULL)
        return RFPT_ERR_NULL;
    if (!one_axis(p))
        return RFPT_ERR_NOT_ARMED;
    return rfpt_start_from_n(p, s, &u_now, &q, &dq, &ddq, &q_nom, &dq_nom, &ddq_nom, &u_prev);
}

int rfpt_start_from(const rfpt_params_t *p, rfpt_state_t *s, REAL u_now, REAL q, REAL dq,
                    REAL ddq, REAL q_nom, REAL dq_nom, REAL ddq_nom)
{
    return rfpt_start_from_prev(p, s, u_now, (REAL)NAN, q, dq, ddq, q_nom, dq_nom, ddq_nom);
}
