/*
 * rfpt.c - RFPT adaptive controller, C99 transcription of rfpt.controllers._rfpt.rfpt_step.
 *
 * Each block below is one equation of the paper (Actuators 2025, 14, 490) and mirrors the
 * Python block of the same name, operation for operation (the modules in rfpt/blocks).  Keep it so: the
 * golden-vector replay (tests/test_firmware.py) compares this file with the Python reference.
 */
#include "rfpt.h"

#include <math.h>
#include <string.h>

#ifdef RFPT_USE_FLOAT
#define RFPT_TANH tanhf
#define RFPT_ATANH atanhf
#define RFPT_FLOOR floorf
#define RFPT_FABS fabsf
#define RFPT_EXPM1 expm1f
#define RFPT_EXP expf
#define RFPT_POW powf
#else
#define RFPT_TANH tanh
#define RFPT_ATANH atanh
#define RFPT_FLOOR floor
#define RFPT_FABS fabs
#define RFPT_EXPM1 expm1
#define RFPT_EXP exp
#define RFPT_POW pow
#endif

/* ---- eq. 32a/32b: second-order backward differences (blocks/_differences.py) ------------ */

static RFPT_REAL backward_velocity(RFPT_REAL q0, RFPT_REAL q1, RFPT_REAL q2, RFPT_REAL dt)
{
    /* (3 q(t) - 4 q(t - dt) + q(t - 2 dt)) / (2 dt), eq. 32a */
    return (RFPT_C(3.0) * q0 - RFPT_C(4.0) * q1 + q2) / (RFPT_C(2.0) * dt);
}

static RFPT_REAL backward_acceleration(RFPT_REAL q0, RFPT_REAL q1, RFPT_REAL q2, RFPT_REAL q3,
                                       RFPT_REAL dt)
{
    /* (2 q(t) - 5 q(t - dt) + 4 q(t - 2 dt) - q(t - 3 dt)) / dt^2, eq. 32b */
    return (RFPT_C(2.0) * q0 - RFPT_C(5.0) * q1 + RFPT_C(4.0) * q2 - q3) / (dt * dt);
}

/* eq. 32a on unequally spaced samples (blocks/_differences.py backward_velocity_unequal):
 * Lagrange (Fornberg 1988) weights of the quadratic through the three newest samples;
 * spacings h1 = t0 - t1, h2 = t1 - t2.  The acceleration of a timed step stays eq. 32b per
 * nominal cycle (controllers/_common.py estimate_derivatives_timed_at, docs/conventions.md
 * §3.11): weights that change every cycle turn quantization error into low-frequency
 * acceleration error. */
static RFPT_REAL backward_velocity_unequal(RFPT_REAL q0, RFPT_REAL q1, RFPT_REAL q2,
                                           RFPT_REAL h1, RFPT_REAL h2)
{
    RFPT_REAL s = h1 + h2;
    return (q0 * (RFPT_C(2.0) * h1 + h2) / (h1 * s) - q1 * s / (h1 * h2) + q2 * h1 / (h2 * s));
}

/* ---- eq. 22/29/30: double compartment, exact ZOH step (blocks/_compartment.py) --------- */

static RFPT_REAL double_compartment_step(const rfpt_compartment_t *c, RFPT_REAL x[2],
                                         RFPT_REAL u)
{
    /* [S_1, S_2] advanced by one period with u held (eq. 22, 30); output S_2 / tau (eq. 29) */
    RFPT_REAL s1 = c->phi00 * x[0] + c->gamma0 * u;
    RFPT_REAL s2 = c->phi10 * x[0] + c->phi11 * x[1] + c->gamma1 * u;
    x[0] = s1;
    x[1] = s2;
    return s2 * c->inv_tau;
}

static void double_compartment_rest(const rfpt_compartment_t *c, RFPT_REAL x[2], RFPT_REAL u0)
{
    /* at rest under a constant input u0: S_1 = S_2 = tau u0 (docs/conventions.md §3.5, quiet past) */
    RFPT_REAL tau = RFPT_C(1.0) / c->inv_tau;
    x[0] = tau * u0;
    x[1] = tau * u0;
}

static int compartment_ok(const rfpt_compartment_t *c);

int rfpt_compartment_coefficients(RFPT_REAL tau, RFPT_REAL dt, rfpt_compartment_t *c)
{
    /* Phi = e^(-a) [[1, 0], [a, 1]], Gamma = tau [1 - e^(-a), 1 - e^(-a) (1 + a)], a = dt/tau */
    RFPT_REAL a, e;
    rfpt_compartment_t k;
    if (c == NULL || !(tau > RFPT_C(0.0)) || !(dt > RFPT_C(0.0)) || !isfinite(tau)
        || !isfinite(dt))
        return -1;
    a = dt / tau;
    e = RFPT_EXP(-a);
    k.phi00 = e;
    k.phi10 = a * e;
    k.phi11 = e;
    k.gamma0 = -tau * RFPT_EXPM1(-a);
    k.gamma1 = tau * (-RFPT_EXPM1(-a) - a * e);
    k.inv_tau = RFPT_C(1.0) / tau;
    if (!compartment_ok(&k)) /* extreme tau: 1/tau or dt/tau overflowed */
        return -1;
    *c = k;
    return 0;
}

/* ---- eq. 7/14: kinematic prescription (blocks/_prescription.py) ------------------------- */

int rfpt_prescription_gains(RFPT_REAL lambda, int order, RFPT_REAL gains[RFPT_MAX_ORDER])
{
    /* C(n, l) Lambda^l, l = 1..n (eq. 7; prescription_gains: math.comb(n, l) * lambda**l) */
    RFPT_REAL g[RFPT_MAX_ORDER];
    RFPT_REAL comb = RFPT_C(1.0);
    int l;
    if (gains == NULL || order < 1 || order > RFPT_MAX_ORDER || !(lambda > RFPT_C(0.0))
        || !isfinite(lambda))
        return -1;
    for (l = 1; l <= order; ++l) {
        comb = comb * (RFPT_REAL)(order - l + 1) / (RFPT_REAL)l; /* exact: small integers */
        g[l - 1] = comb * RFPT_POW(lambda, (RFPT_REAL)l);
        if (!(isfinite(g[l - 1]) && g[l - 1] > RFPT_C(0.0))) /* overflow or underflow */
            return -1;
    }
    for (l = 0; l < RFPT_MAX_ORDER; ++l)
        gains[l] = l < order ? g[l] : RFPT_C(0.0);
    return 0;
}

static void integrate_error(RFPT_REAL *integrals, RFPT_REAL e, RFPT_REAL dt, int n_integrals)
{
    /* I_1 += e dt, I_2 += I_1 dt, ... (rectangle rule, newest sample included) */
    RFPT_REAL prev = e;
    int i;
    for (i = 0; i < n_integrals; ++i) {
        integrals[i] += prev * dt;
        prev = integrals[i];
    }
}

static RFPT_REAL desired_acceleration(RFPT_REAL nominal_acc, RFPT_REAL de, RFPT_REAL e,
                                      const RFPT_REAL *integrals, const RFPT_REAL *gains, int n)
{
    /* q_des = q_N'' + sum_l C(n, l) Lambda^l s_l, s = (de, e, int e, ...) (eq. 7, 14) */
    RFPT_REAL acc = nominal_acc + gains[0] * de;
    int l;
    if (n >= 2)
        acc += gains[1] * e;
    for (l = 2; l < n; ++l)
        acc += gains[l] * integrals[l - 2];
    return acc;
}

/* ---- eq. 15: deformation (blocks/_deformation.py) --------------------------------------- */

static RFPT_REAL deformation(RFPT_REAL q_def_prev, RFPT_REAL q_real_prev, RFPT_REAL q_des,
                             RFPT_REAL k_c, RFPT_REAL b_c, RFPT_REAL a_c)
{
    /* (q_def_prev + K_c) [1 + B_c tanh(A_c (q_real_prev - q_des))] - K_c, eq. 15 */
    return (q_def_prev + k_c) * (RFPT_C(1.0) + b_c * RFPT_TANH(a_c * (q_real_prev - q_des)))
           - k_c;
}

static RFPT_REAL deformation_mismatch(RFPT_REAL q_def_prev, RFPT_REAL q_def_next, RFPT_REAL k_c,
                                      RFPT_REAL b_c, RFPT_REAL a_c)
{
    /* eq. 15 solved for q_des - q_real_prev: the mismatch that moves q_def_prev to q_def_next
     * in one cycle, -artanh(((q_def_next + K_c) / (q_def_prev + K_c) - 1) / B_c) / A_c; NAN
     * when one cycle cannot make that step */
    RFPT_REAL x = ((q_def_next + k_c) / (q_def_prev + k_c) - RFPT_C(1.0)) / b_c;
    if (!(RFPT_FABS(x) < RFPT_C(1.0)))
        return (RFPT_REAL)NAN;
    return -RFPT_ATANH(x) / a_c;
}

/* ---- eq. 3b/31/33: approximate inverse model (plants/_dispatch.py, plants/_vdp.py) ------ */

static RFPT_REAL inverse_model(const rfpt_params_t *p, RFPT_REAL ddq, RFPT_REAL dq, RFPT_REAL q)
{
    const RFPT_REAL *m = p->model;
    if (p->model_fn != NULL)
        return p->model_fn(m, ddq, dq, q);
    switch (p->model_kind) {
    case RFPT_MODEL_VAN_DER_POL:
        /* force for acceleration ddq by eq. 31: m ddq + k q - b1 (a^2 - q^2) dq + b2 dq */
        return m[4] * ddq + m[0] * q - m[2] * (m[1] * m[1] - q * q) * dq + m[3] * dq;
    case RFPT_MODEL_AFFINE:
        /* quasi model-free eq. 33: Q = A_m q_def + B_m */
        return m[0] * ddq + m[1];
    default:
        return (RFPT_REAL)NAN;
    }
}

static RFPT_REAL model_acceleration(const rfpt_params_t *p, RFPT_REAL u, RFPT_REAL dq,
                                    RFPT_REAL q, RFPT_REAL ddq_at)
{
    /* acceleration the approximate model maps the input u to: eq. 3b inverted
     * (controllers/_rfpt.py model_acceleration_of); with a model_fn hook, the model's inverse
     * solved by the secant method from ddq_at and ddq_at + 1 (invert_model: exact in one step
     * for a model affine in ddq, as eq. 31 and 33 are; NAN if it does not converge) */
    const RFPT_REAL *m = p->model;
    if (p->model_fn != NULL) {
        RFPT_REAL xa = ddq_at, xb = ddq_at + RFPT_C(1.0), x, ux;
        RFPT_REAL ua = p->model_fn(m, xa, dq, q);
        RFPT_REAL ub = p->model_fn(m, xb, dq, q);
        int i;
        for (i = 0; i < RFPT_MODEL_INVERSION_ITERATIONS; ++i) {
            x = xa + (u - ua) * (xb - xa) / (ub - ua);
            ux = p->model_fn(m, x, dq, q);
            if (RFPT_FABS(ux - u)
                <= RFPT_MODEL_INVERSION_TOLERANCE * (RFPT_C(1.0) + RFPT_FABS(u)))
                return x;
            xa = xb;
            ua = ub;
            xb = x;
            ub = ux;
        }
        return (RFPT_REAL)NAN;
    }
    switch (p->model_kind) {
    case RFPT_MODEL_VAN_DER_POL:
        /* eq. 31: (-k q + b1 (a^2 - q^2) dq - b2 dq + Q) / m */
        return (-m[0] * q + m[2] * (m[1] * m[1] - q * q) * dq - m[3] * dq + u) / m[4];
    case RFPT_MODEL_AFFINE:
        /* eq. 33 inverted: (Q - B_m) / A_m */
        return (u - m[1]) / m[0];
    default:
        return (RFPT_REAL)NAN;
    }
}

/* ---- eq. 34: PWM mapping (plants/_drive.py) --------------------------------------------- */

int32_t rfpt_pwm_duty(RFPT_REAL q_cmd, int32_t pwm_max)
{
    /* min(|Q|, pwm_max) truncated to whole counts (eq. 34); NaN -> 0, +-inf -> pwm_max */
    RFPT_REAL a;
    if (isnan(q_cmd) || pwm_max < 1) /* pwm_max < 1: no duty range, no drive */
        return 0;
    a = RFPT_FABS(q_cmd);
    if (!(a < (RFPT_REAL)pwm_max))
        return pwm_max;
    return (int32_t)RFPT_FLOOR(a);
}

int32_t rfpt_pwm_signed(RFPT_REAL q_cmd, int32_t pwm_max, int32_t polarity)
{
    /* polarity * sign(Q) * duty, sign(0) = +1 (eq. 34) */
    int32_t duty;
    if (isnan(q_cmd) || (polarity != 1 && polarity != -1)) /* a bad polarity: no drive */
        return 0;
    duty = rfpt_pwm_duty(q_cmd, pwm_max);
    return (q_cmd >= RFPT_C(0.0)) ? polarity * duty : -polarity * duty;
}

/* ---- parameter check (controllers/_rfpt.py RFPTConfig, controllers/_guards.py Guards) --- */

static int finite_positive(RFPT_REAL x)
{
    return isfinite(x) && x > RFPT_C(0.0);
}

static int compartment_ok(const rfpt_compartment_t *c)
{
    return isfinite(c->phi00) && isfinite(c->phi10) && isfinite(c->phi11) && isfinite(c->gamma0)
           && isfinite(c->gamma1) && finite_positive(c->inv_tau);
}

static int bound_ok(RFPT_REAL x)
{
    return x > RFPT_C(0.0); /* NaN fails; +INFINITY: the guard is off */
}

int rfpt_params_check(const rfpt_params_t *p)
{
    int i;
    if (p == NULL)
        return RFPT_ERR_NULL;
    if (p->variant < RFPT_VARIANT_EXACT_DELAY
        || p->variant > RFPT_VARIANT_DOUBLE_COMPARTMENT_ALIGNED)
        return RFPT_ERR_VARIANT;
    if (p->order < 1 || p->order > RFPT_MAX_ORDER)
        return RFPT_ERR_ORDER;
    if (!finite_positive(p->k_c))
        return RFPT_ERR_K_C;
    if (!(p->b_c == RFPT_C(1.0) || p->b_c == RFPT_C(-1.0)))
        return RFPT_ERR_B_C;
    if (!finite_positive(p->a_c))
        return RFPT_ERR_A_C;
    if (!finite_positive(p->dt))
        return RFPT_ERR_DT;
    if ((p->filter_position != 0 && p->filter_position != 1)
        || (p->filter_velocity != 0 && p->filter_velocity != 1)
        || (p->adaptive != 0 && p->adaptive != 1))
        return RFPT_ERR_FLAG;
    if (p->derivatives != RFPT_DERIVATIVES_BACKWARD && p->derivatives != RFPT_DERIVATIVES_MEASURED)
        return RFPT_ERR_DERIVATIVES;
    if (p->model_fn == NULL && p->model_kind != RFPT_MODEL_VAN_DER_POL
        && p->model_kind != RFPT_MODEL_AFFINE)
        return RFPT_ERR_MODEL;
    for (i = 0; i < RFPT_MAX_MODEL_PARAMS; ++i)
        if (!isfinite(p->model[i]))
            return RFPT_ERR_COEFFICIENTS;
    /* eq. 7: C(n, l) Lambda^l with Lambda > 0 (RFPTConfig.lambda_, prescription_gains): every
     * gain of the order finite and > 0 -- rfpt_set_params and rfpt_start_from divide by
     * gains[2] -- and the unused ones finite */
    for (i = 0; i < RFPT_MAX_ORDER; ++i)
        if (i < p->order ? !finite_positive(p->gains[i]) : !isfinite(p->gains[i]))
            return RFPT_ERR_GAINS;
    if (!compartment_ok(&p->filter_qv) || !compartment_ok(&p->filter_acc))
        return RFPT_ERR_COEFFICIENTS;
    if (!bound_ok(p->guards.max_jump) || !bound_ok(p->guards.max_deformation)
        || !bound_ok(p->guards.growth_floor) || !bound_ok(p->guards.max_error)
        || !bound_ok(p->guards.u_limit) || p->guards.growth_cycles < 1
        || p->guards.max_saturated_cycles < 1 || p->guards.rearm_cycles < 0)
        return RFPT_ERR_GUARDS;
    return RFPT_OK;
}

/* ---- runtime guards (controllers/_guards.py), one rule each ------------------------------ */

static int implausible_jump(RFPT_REAL q, RFPT_REAL q_prev, RFPT_REAL q_prev2, RFPT_REAL max_jump)
{
    /* farther from the linear extrapolation of the last two than any physical acceleration
     * takes it in one period */
    return RFPT_FABS(q - (RFPT_C(2.0) * q_prev - q_prev2)) > max_jump;
}

static int deformation_out_of_bounds(RFPT_REAL q_def, RFPT_REAL q_des, RFPT_REAL max_deformation)
{
    return RFPT_FABS(q_def - q_des) > max_deformation;
}

static int32_t increment(int32_t count)
{
    return count < INT32_MAX ? count + 1 : count;
}

static int32_t growth_count(RFPT_REAL deviation, RFPT_REAL previous, int32_t count,
                            RFPT_REAL floor_)
{
    /* consecutive cycles in which |q_def - q_des| grew while above floor_ */
    if (deviation > floor_ && deviation > previous)
        return increment(count);
    return 0;
}

static int tracking_error_trips(RFPT_REAL e, RFPT_REAL max_error, int32_t hold)
{
    /* |e| > max_error, unless on hold after a re-arm until |e| is back within the bound */
    return hold == 0 && RFPT_FABS(e) > max_error;
}

static int32_t saturation_count(RFPT_REAL u, RFPT_REAL u_limit, int32_t count)
{
    /* consecutive cycles with |u| >= u_limit */
    return RFPT_FABS(u) >= u_limit ? increment(count) : 0;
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

static void rescale(RFPT_REAL x[2], RFPT_REAL factor)
{
    x[0] *= factor;
    x[1] *= factor;
}

int rfpt_set_params(rfpt_state_t *s, const rfpt_params_t *p)
{
    /* bumpless (controllers/_rfpt.py rfpt_rederive): compartment contents scaled by
     * tau_new / tau_old (their outputs S / tau unchanged), the integrals the new order does not
     * use cleared, the first integral absorbing the change of the gains (q_des of eq. 14 at the
     * latest errors unchanged) */
    int rc, i;
    const rfpt_params_t *old;
    RFPT_REAL before = RFPT_C(0.0);
    if (s == NULL)
        return RFPT_ERR_NULL;
    rc = rfpt_params_check(p);
    if (rc != RFPT_OK)
        return rc;
    old = s->armed;
    if (old != NULL && s->core.started != 0) {
        RFPT_REAL f_qv = old->filter_qv.inv_tau / p->filter_qv.inv_tau;
        RFPT_REAL f_acc = old->filter_acc.inv_tau / p->filter_acc.inv_tau;
        rescale(s->core.f_q, f_qv);
        rescale(s->core.f_dq, f_qv);
        rescale(s->core.f_def, f_acc);
        rescale(s->core.f_real, f_acc);
        rescale(s->core.f_qn, f_qv);
        rescale(s->core.f_dqn, f_qv);
        before = desired_acceleration(RFPT_C(0.0), s->core.de_last, s->core.e_last,
                                      s->core.integrals, old->gains, old->order);
    }
    for (i = (p->order - 2 > 0 ? p->order - 2 : 0); i < RFPT_MAX_ORDER - 2; ++i)
        s->core.integrals[i] = RFPT_C(0.0); /* unused at this order: start from 0 if used again */
    if (old != NULL && s->core.started != 0 && old->order >= 3 && p->order >= 3) {
        RFPT_REAL after = desired_acceleration(RFPT_C(0.0), s->core.de_last, s->core.e_last,
                                               s->core.integrals, p->gains, p->order);
        s->core.integrals[0] += (before - after) / p->gains[2];
    }
    s->armed = p;
    return RFPT_OK;
}

static int measurement_is_finite(int source, RFPT_REAL q, RFPT_REAL dq, RFPT_REAL ddq)
{
    if (!isfinite(q))
        return 0;
    if (source == RFPT_DERIVATIVES_MEASURED && !(isfinite(dq) && isfinite(ddq)))
        return 0;
    return 1;
}

/* entry i of a restarted history before q is pushed: the motion at the last velocity estimate
 * (eq. 32 then gives dq_last and no acceleration) */
static RFPT_REAL restart_history(RFPT_REAL q, RFPT_REAL dq_last, RFPT_REAL dt, int i)
{
    return q - (RFPT_REAL)(i + 1) * dt * dq_last;
}

/* the (previous deformed, realized) acceleration pair as the deformation sees it: through
 * identical double compartments, or raw (one cycle old) */
static void feed_pair(const rfpt_params_t *p, rfpt_core_t *c, int filtered, RFPT_REAL def_in,
                      RFPT_REAL real_in, RFPT_REAL *def_out, RFPT_REAL *real_out)
{
    if (filtered) {
        *def_out = double_compartment_step(&p->filter_acc, c->f_def, def_in);
        *real_out = double_compartment_step(&p->filter_acc, c->f_real, real_in);
    } else {
        *def_out = def_in;
        *real_out = real_in;
    }
}

static RFPT_REAL step(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL dt_k, int timed,
                      RFPT_REAL q_meas, RFPT_REAL dq_meas, RFPT_REAL ddq_meas, RFPT_REAL q_nom,
                      RFPT_REAL dq_nom, RFPT_REAL ddq_nom)
{
    rfpt_core_t c; /* the cycle works on a copy, committed only if its result is finite */
    const rfpt_guards_t *g;
    int source, filtered, aligned, filter_q, filter_dq, order, finite, plausible;
    RFPT_REAL dt;
    int first, i, fault = RFPT_FAULT_NONE;
    RFPT_REAL dq_raw, ddq_raw, q_used, dq_used, q_ref, dq_ref, e, de, ddq_des;
    RFPT_REAL ddq_def, def_used, real_used, u;

    if (p == NULL || s->armed != p) { /* not the block the state was armed with */
        s->diag.fault = RFPT_FAULT_INVALID_PARAMETERS;
        return s->core.u_last;
    }
    g = &p->guards;
    source = p->derivatives;
    filtered = p->variant != RFPT_VARIANT_EXACT_DELAY;
    aligned = p->variant == RFPT_VARIANT_DOUBLE_COMPARTMENT_ALIGNED;
    filter_q = filtered && p->filter_position != 0;
    filter_dq = filtered && p->filter_velocity != 0;
    dt = p->dt;
    order = p->order;

    finite = measurement_is_finite(source, q_meas, dq_meas, ddq_meas);
    plausible = finite && !(s->core.started != 0
                            && implausible_jump(q_meas, s->core.hist[0], s->core.hist[1],
                                                g->max_jump));
    if (!plausible) {
        s->core.missed = increment(s->core.missed);
        if (s->core.started == 0 || s->core.missed > RFPT_MAX_SUBSTITUTED) {
            s->core.started = 0; /* restart from a quiet past at the next valid sample */
            s->diag.fault = RFPT_FAULT_MEASUREMENT_LOST;
            return s->core.u_last;
        }
        /* bridge the gap: linear extrapolation keeps the eq. 32 history on its time grid */
        q_meas = RFPT_C(2.0) * s->core.hist[0] - s->core.hist[1];
        dq_meas = s->diag.dq_raw;
        ddq_meas = s->diag.ddq_raw;
        fault = finite ? RFPT_FAULT_IMPLAUSIBLE_MEASUREMENT : RFPT_FAULT_NONFINITE_MEASUREMENT;
    } else {
        s->core.missed = 0;
    }
    c = s->core;
    first = c.started == 0;
    if (first) {
        /* quiet past (docs/conventions.md §3.5): history at the first sample, position filters
         * at rest; after a measurement loss the history is seeded with the last velocity
         * estimate (0 at the very first start: the quiet past itself) */
        for (i = 0; i < RFPT_HISTORY; ++i)
            c.hist[i] = restart_history(q_meas, s->diag.dq_raw, dt, i);
        for (i = 0; i < RFPT_HISTORY - 1; ++i)
            c.hist_dt[i] = dt;
        double_compartment_rest(&p->filter_qv, c.f_q, q_meas);
        double_compartment_rest(&p->filter_qv, c.f_qn, q_nom);
        double_compartment_rest(&p->filter_qv, c.f_dqn, dq_nom);
    }
    for (i = RFPT_HISTORY - 1; i > 0; --i)
        c.hist[i] = c.hist[i - 1];
    c.hist[0] = q_meas;
    if (timed && source != RFPT_DERIVATIVES_MEASURED) {
        /* measured instants: eq. 32a on the unequal spacing, eq. 32b per nominal cycle */
        c.hist_dt[2] = c.hist_dt[1];
        c.hist_dt[1] = c.hist_dt[0];
        c.hist_dt[0] = dt_k; /* the error integral keeps the nominal dt */
        dq_raw = backward_velocity_unequal(c.hist[0], c.hist[1], c.hist[2], c.hist_dt[0],
                                           c.hist_dt[1]);
        ddq_raw = backward_acceleration(c.hist[0], c.hist[1], c.hist[2], c.hist[3], dt);
    } else if (source == RFPT_DERIVATIVES_MEASURED) {
        dq_raw = dq_meas;
        ddq_raw = ddq_meas;
    } else {
        dq_raw = backward_velocity(c.hist[0], c.hist[1], c.hist[2], dt);
        ddq_raw = backward_acceleration(c.hist[0], c.hist[1], c.hist[2], c.hist[3], dt);
    }

    q_used = filter_q ? double_compartment_step(&p->filter_qv, c.f_q, q_meas) : q_meas;
    dq_used = filter_dq ? double_compartment_step(&p->filter_qv, c.f_dq, dq_raw) : dq_raw;
    q_ref = q_nom;
    dq_ref = dq_nom;
    if (aligned) {
        if (filter_q)
            q_ref = double_compartment_step(&p->filter_qv, c.f_qn, q_nom);
        if (filter_dq)
            dq_ref = double_compartment_step(&p->filter_qv, c.f_dqn, dq_nom);
    }

    e = q_ref - q_used;
    de = dq_ref - dq_used;
    integrate_error(c.integrals, e, dt, order - 2 > 0 ? order - 2 : 0);
    ddq_des = desired_acceleration(ddq_nom, de, e, c.integrals, p->gains, order);

    if (first || p->adaptive == 0 || c.fallback != 0) {
        /* initial condition of eq. 15; plain CTC; the fallback after a divergence fault */
        ddq_def = ddq_des;
        def_used = ddq_des;
        real_used = ddq_raw;
        if (c.fallback != 0) {
            RFPT_REAL d_unused, r_unused;
            fault = RFPT_FAULT_ADAPTATION_OFF;
            /* keep the pair's filters current, so that a re-armed deformation starts on the
             * recent past */
            feed_pair(p, &c, filtered, c.def_prev, ddq_raw, &d_unused, &r_unused);
            c.fallback = increment(c.fallback);
            if (g->rearm_cycles > 0 && c.fallback > g->rearm_cycles) {
                c.fallback = 0; /* adaptation back on next cycle */
                c.growth = 0;
                c.saturated = 0;
                c.error_hold = 1; /* the fallback's own error must not trip the re-armed one */
            }
        }
    } else if (fault != RFPT_FAULT_NONE) {
        /* a substituted sample tells nothing about the realized acceleration: hold q_def */
        ddq_def = c.def_prev;
        def_used = s->diag.ddq_def_used;
        real_used = s->diag.ddq_real_used;
    } else {
        RFPT_REAL deviation;
        feed_pair(p, &c, filtered, c.def_prev, ddq_raw, &def_used, &real_used);
        ddq_def = deformation(def_used, real_used, ddq_des, p->k_c, p->b_c, p->a_c);
        /* divergence guards on the deformation (off: infinite bounds never trip) */
        deviation = RFPT_FABS(ddq_def - ddq_des);
        c.growth = growth_count(deviation, c.deviation, c.growth, g->growth_floor);
        c.deviation = deviation;
        if (deformation_out_of_bounds(ddq_def, ddq_des, g->max_deformation))
            fault = RFPT_FAULT_DEFORMATION_BOUND;
        else if (c.growth >= g->growth_cycles)
            fault = RFPT_FAULT_DEFORMATION_DIVERGING;
        else if (tracking_error_trips(e, g->max_error, c.error_hold))
            fault = RFPT_FAULT_TRACKING_ERROR;
        if (RFPT_FABS(e) <= g->max_error)
            c.error_hold = 0;
        if (fault != RFPT_FAULT_NONE) { /* a divergence fault: computed torque from now on */
            c.fallback = 1;
            ddq_def = ddq_des;
        }
    }

    u = inverse_model(p, ddq_def, dq_used, q_used);
    c.saturated = saturation_count(u, g->u_limit, c.saturated);
    if (c.saturated > g->max_saturated_cycles && c.fallback == 0 && p->adaptive != 0) {
        c.fallback = 1;
        fault = RFPT_FAULT_SATURATED;
        ddq_def = ddq_des;
        u = inverse_model(p, ddq_def, dq_used, q_used);
    }
    if (!(isfinite(u) && isfinite(ddq_def))) {
        s->diag.fault = RFPT_FAULT_NONFINITE_OUTPUT;
        return s->core.u_last;
    }

    c.started = 1;
    c.def_prev = ddq_def;
    c.u_last = u;
    c.e_last = e;
    c.de_last = de;
    s->core = c;
    s->diag.q_used = q_used;
    s->diag.dq_raw = dq_raw;
    s->diag.dq_used = dq_used;
    s->diag.ddq_raw = ddq_raw;
    s->diag.ddq_real_used = real_used;
    s->diag.ddq_des = ddq_des;
    s->diag.ddq_def = ddq_def;
    s->diag.ddq_def_used = def_used;
    s->diag.fault = fault;
    return u;
}

RFPT_REAL rfpt_step(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL q_meas,
                    RFPT_REAL dq_meas, RFPT_REAL ddq_meas, RFPT_REAL q_nom, RFPT_REAL dq_nom,
                    RFPT_REAL ddq_nom)
{
    return step(p, s, RFPT_C(0.0), 0, q_meas, dq_meas, ddq_meas, q_nom, dq_nom, ddq_nom);
}

RFPT_REAL rfpt_step_timed(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL dt_k,
                          RFPT_REAL q_meas, RFPT_REAL dq_meas, RFPT_REAL ddq_meas,
                          RFPT_REAL q_nom, RFPT_REAL dq_nom, RFPT_REAL ddq_nom)
{
    if (!(isfinite(dt_k) && dt_k > RFPT_C(0.0))) { /* no usable spacing: hold, flag */
        s->diag.fault = RFPT_FAULT_INVALID_PARAMETERS;
        return s->core.u_last;
    }
    return step(p, s, dt_k, 1, q_meas, dq_meas, ddq_meas, q_nom, dq_nom, ddq_nom);
}

/* ---- saturation-aware deformation (controllers/_rfpt.py: rfpt_applied) ------------------ */

void rfpt_applied(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL u_applied)
{
    RFPT_REAL ddq;
    if (p == NULL || s == NULL || s->armed != p || s->core.started == 0
        || u_applied == s->core.u_last || !isfinite(u_applied))
        return;
    /* the previous deformed acceleration becomes the one the applied input answers */
    ddq = model_acceleration(p, u_applied, s->diag.dq_used, s->diag.q_used, s->core.def_prev);
    if (isfinite(ddq))
        s->core.def_prev = ddq;
}

/* ---- bumpless start (controllers/_rfpt.py: rfpt_start_from) ----------------------------- */

static RFPT_REAL motion_history(RFPT_REAL q, RFPT_REAL dq, RFPT_REAL ddq, RFPT_REAL jerk,
                                RFPT_REAL dt, int i)
{
    /* entry i (newest first) of the motion through q whose eq. 32a/32b estimates are dq, ddq,
     * with third derivative jerk (eq. 32a lags a cubic by dt^2 jerk / 3, eq. 32b is exact) */
    RFPT_REAL h = (RFPT_REAL)i * dt;
    RFPT_REAL v = dq + dt * dt * jerk / RFPT_C(3.0);
    return q - h * v + RFPT_C(0.5) * h * h * ddq - h * h * h * jerk / RFPT_C(6.0);
}

static RFPT_REAL double_compartment_ramp(const rfpt_compartment_t *c, RFPT_REAL x[2],
                                         RFPT_REAL u0, RFPT_REAL rate, RFPT_REAL dt)
{
    /* the steady state of the discrete recursion (eq. 22) under the sampled ramp
     * u0 + rate (j - k) dt, just after the input u0: x = D u0 - (I - Phi)^-1 Phi D rate dt,
     * D = (I - Phi)^-1 Gamma; returns the output S_2 / tau (eq. 29) */
    RFPT_REAL d0 = c->gamma0 / (RFPT_C(1.0) - c->phi00);
    RFPT_REAL d1 = (c->gamma1 + c->phi10 * d0) / (RFPT_C(1.0) - c->phi11);
    RFPT_REAL b0 = d0 * rate * dt;
    RFPT_REAL b1 = d1 * rate * dt;
    RFPT_REAL y0 = c->phi00 * b0 / (RFPT_C(1.0) - c->phi00);
    RFPT_REAL y1 = (c->phi10 * b0 + c->phi11 * b1 + c->phi10 * y0) / (RFPT_C(1.0) - c->phi11);
    x[0] = d0 * u0 - y0;
    x[1] = d1 * u0 - y1;
    return x[1] * c->inv_tau;
}

int rfpt_start_from(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL u_now, RFPT_REAL q,
                    RFPT_REAL dq, RFPT_REAL ddq, RFPT_REAL q_nom, RFPT_REAL dq_nom,
                    RFPT_REAL ddq_nom)
{
    return rfpt_start_from_prev(p, s, u_now, (RFPT_REAL)NAN, q, dq, ddq, q_nom, dq_nom,
                                ddq_nom);
}

int rfpt_start_from_prev(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL u_now,
                         RFPT_REAL u_prev, RFPT_REAL q, RFPT_REAL dq, RFPT_REAL ddq,
                         RFPT_REAL q_nom, RFPT_REAL dq_nom, RFPT_REAL ddq_nom)
{
    rfpt_core_t *c;
    int i, real_known, filtered, filter_q, filter_dq;
    RFPT_REAL rate, q_used, dq_used, q_ref, dq_ref, q_lag, dq_lag, qn_lag, dqn_lag;
    RFPT_REAL ddq0, real, r_def, def_next, real_next, m, target, e, de, ddq_des;
    if (p == NULL || s == NULL)
        return RFPT_ERR_NULL;
    if (s->armed != p)
        return RFPT_ERR_NOT_ARMED;
    if (!(isfinite(u_now) && !isinf(u_prev) && isfinite(q) && isfinite(dq) && !isinf(ddq)
          && isfinite(q_nom) && isfinite(dq_nom) && isfinite(ddq_nom)))
        return RFPT_ERR_INPUT;
    c = &s->core;
    memset(c, 0, sizeof *c);
    memset(&s->diag, 0, sizeof s->diag);
    real_known = isfinite(ddq);
    rate = real_known ? ddq : RFPT_C(0.0);
    filtered = p->variant != RFPT_VARIANT_EXACT_DELAY;
    filter_q = filtered && p->filter_position != 0;
    filter_dq = filtered && p->filter_velocity != 0;
    q_used = q;
    dq_used = dq;
    q_ref = q_nom;
    dq_ref = dq_nom;
    /* mid-motion: every compartment as it is after following its input's ramp for a while */
    q_lag = double_compartment_ramp(&p->filter_qv, c->f_q, q, dq, p->dt);
    dq_lag = double_compartment_ramp(&p->filter_qv, c->f_dq, dq, rate, p->dt);
    qn_lag = double_compartment_ramp(&p->filter_qv, c->f_qn, q_nom, dq_nom, p->dt);
    dqn_lag = double_compartment_ramp(&p->filter_qv, c->f_dqn, dq_nom, ddq_nom, p->dt);
    if (p->variant == RFPT_VARIANT_DOUBLE_COMPARTMENT_ALIGNED) {
        if (filter_q)
            q_ref = qn_lag;
        if (filter_dq)
            dq_ref = dqn_lag;
    }
    if (filter_q)
        q_used = q_lag;
    if (filter_dq)
        dq_used = dq_lag;
    s->diag.q_used = q_used;
    s->diag.dq_used = dq_used;
    /* q_def: the acceleration the model maps u_now to (eq. 3b inverted) */
    ddq0 = model_acceleration(p, u_now, dq_used, q_used, RFPT_C(0.0));
    if (!isfinite(ddq0)) { /* a user model that does not reach u_now: not started */
        memset(c, 0, sizeof *c);
        memset(&s->diag, 0, sizeof s->diag);
        return RFPT_ERR_INPUT;
    }
    real = real_known ? ddq : ddq0;
    /* the rate of q_def the other controller's outputs show (one cycle back along the ramps) */
    r_def = RFPT_C(0.0);
    if (isfinite(u_prev)) {
        r_def = (ddq0 - model_acceleration(p, u_prev, dq_used - p->dt * rate,
                                           q_used - p->dt * dq, RFPT_C(0.0))) / p->dt;
        if (!isfinite(r_def))
            r_def = RFPT_C(0.0);
    }
    for (i = 0; i < RFPT_HISTORY; ++i)
        c->hist[i] = motion_history(q, dq, rate, r_def, p->dt, i);
    for (i = 0; i < RFPT_HISTORY - 1; ++i)
        c->hist_dt[i] = p->dt;
    /* the pair as the next cycle's deformation will see it, and the pair filters' state */
    def_next = ddq0;
    real_next = real + p->dt * r_def;
    if (filtered) {
        def_next = double_compartment_ramp(&p->filter_acc, c->f_def, ddq0, r_def, p->dt);
        real_next = double_compartment_ramp(&p->filter_acc, c->f_real, real_next, r_def, p->dt);
        double_compartment_ramp(&p->filter_acc, c->f_def, ddq0 - p->dt * r_def, r_def, p->dt);
        double_compartment_ramp(&p->filter_acc, c->f_real, real, r_def, p->dt);
    }
    /* the desired acceleration at which eq. 15 advances q_def by r dt next cycle, one cycle
     * back (it changes at the realized acceleration's rate) */
    m = deformation_mismatch(def_next, ddq0 + p->dt * r_def, p->k_c, p->b_c, p->a_c);
    if (!isfinite(m))
        m = RFPT_C(0.0);
    target = real_next + m - p->dt * r_def;
    e = q_ref - q_used;
    de = dq_ref - dq_used;
    ddq_des = desired_acceleration(ddq_nom, de, e, c->integrals, p->gains, p->order);
    if (p->order >= 3) { /* the first integral absorbs the difference (back-calculation) */
        c->integrals[0] = (target - ddq_des) / p->gains[2];
        ddq_des = desired_acceleration(ddq_nom, de, e, c->integrals, p->gains, p->order);
    }
    c->started = 1;
    c->error_hold = 1; /* the other controller's error must not trip the tracking guard */
    c->u_last = u_now;
    c->def_prev = ddq0;
    c->e_last = e;
    c->de_last = de;
    c->deviation = RFPT_FABS(ddq0 - ddq_des);
    s->diag.dq_raw = dq;
    s->diag.ddq_raw = real;
    s->diag.ddq_real_used = real;
    s->diag.ddq_des = ddq_des;
    s->diag.ddq_def = ddq0;
    s->diag.ddq_def_used = ddq0;
    s->diag.fault = RFPT_FAULT_NONE;
    return RFPT_OK;
}
