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
#define RFPT_FLOOR floorf
#define RFPT_FABS fabsf
#define RFPT_EXPM1 expm1f
#define RFPT_EXP expf
#else
#define RFPT_TANH tanh
#define RFPT_FLOOR floor
#define RFPT_FABS fabs
#define RFPT_EXPM1 expm1
#define RFPT_EXP exp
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

int rfpt_compartment_coefficients(RFPT_REAL tau, RFPT_REAL dt, rfpt_compartment_t *c)
{
    /* Phi = e^(-a) [[1, 0], [a, 1]], Gamma = tau [1 - e^(-a), 1 - e^(-a) (1 + a)], a = dt/tau */
    RFPT_REAL a, e;
    if (!(tau > RFPT_C(0.0)) || !(dt > RFPT_C(0.0)) || !isfinite(tau) || !isfinite(dt))
        return -1;
    a = dt / tau;
    e = RFPT_EXP(-a);
    c->phi00 = e;
    c->phi10 = a * e;
    c->phi11 = e;
    c->gamma0 = -tau * RFPT_EXPM1(-a);
    c->gamma1 = tau * (-RFPT_EXPM1(-a) - a * e);
    c->inv_tau = RFPT_C(1.0) / tau;
    return 0;
}

/* ---- eq. 7/14: kinematic prescription (blocks/_prescription.py) ------------------------- */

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

/* ---- eq. 34: PWM mapping (plants/_drive.py) --------------------------------------------- */

int32_t rfpt_pwm_duty(RFPT_REAL q_cmd, int32_t pwm_max)
{
    /* min(|Q|, pwm_max) truncated to whole counts (eq. 34); NaN -> 0, +-inf -> pwm_max */
    RFPT_REAL a;
    if (isnan(q_cmd))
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
    if (isnan(q_cmd))
        return 0;
    duty = rfpt_pwm_duty(q_cmd, pwm_max);
    return (q_cmd >= RFPT_C(0.0)) ? polarity * duty : -polarity * duty;
}

/* ---- one control cycle (controllers/_rfpt.py: rfpt_step) -------------------------------- */

void rfpt_init(rfpt_state_t *s)
{
    memset(s, 0, sizeof *s);
}

static int measurement_is_finite(int source, RFPT_REAL q, RFPT_REAL dq, RFPT_REAL ddq)
{
    if (!isfinite(q))
        return 0;
    if (source == RFPT_DERIVATIVES_MEASURED && !(isfinite(dq) && isfinite(ddq)))
        return 0;
    return 1;
}

RFPT_REAL rfpt_step(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL q_meas,
                    RFPT_REAL dq_meas, RFPT_REAL ddq_meas, RFPT_REAL q_nom, RFPT_REAL dq_nom,
                    RFPT_REAL ddq_nom)
{
    rfpt_core_t c; /* the cycle works on a copy, committed only if its result is finite */
    const int source = p->derivatives;
    const int filtered = p->variant != RFPT_VARIANT_EXACT_DELAY;
    const int aligned = p->variant == RFPT_VARIANT_DOUBLE_COMPARTMENT_ALIGNED;
    const int filter_q = filtered && p->filter_position != 0;
    const int filter_dq = filtered && p->filter_velocity != 0;
    const RFPT_REAL dt = p->dt;
    const int order = p->order;
    int first, i, fault = RFPT_FAULT_NONE;
    RFPT_REAL dq_raw, ddq_raw, q_used, dq_used, q_ref, dq_ref, e, de, ddq_des;
    RFPT_REAL ddq_def, def_used, real_used, u;

    if (!measurement_is_finite(source, q_meas, dq_meas, ddq_meas)) {
        if (s->core.missed < INT32_MAX)
            s->core.missed += 1;
        if (s->core.started == 0 || s->core.missed > RFPT_MAX_SUBSTITUTED) {
            s->core.started = 0; /* restart from a quiet past at the next valid sample */
            s->diag.fault = RFPT_FAULT_MEASUREMENT_LOST;
            return s->core.u_last;
        }
        /* bridge the gap: linear extrapolation keeps the eq. 32 history on its time grid */
        q_meas = RFPT_C(2.0) * s->core.hist[0] - s->core.hist[1];
        dq_meas = s->diag.dq_raw;
        ddq_meas = s->diag.ddq_raw;
        fault = RFPT_FAULT_NONFINITE_MEASUREMENT;
    } else {
        s->core.missed = 0;
    }
    c = s->core;
    first = c.started == 0;
    if (first) {
        /* quiet past (docs/conventions.md §3.5): history at the first sample, position filters at rest */
        for (i = 0; i < RFPT_HISTORY; ++i)
            c.hist[i] = q_meas;
        double_compartment_rest(&p->filter_qv, c.f_q, q_meas);
        double_compartment_rest(&p->filter_qv, c.f_qn, q_nom);
        double_compartment_rest(&p->filter_qv, c.f_dqn, dq_nom);
    }
    for (i = RFPT_HISTORY - 1; i > 0; --i)
        c.hist[i] = c.hist[i - 1];
    c.hist[0] = q_meas;
    if (source == RFPT_DERIVATIVES_MEASURED) {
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

    if (first || p->adaptive == 0) {
        ddq_def = ddq_des; /* initial condition of eq. 15 (and plain CTC: no deformation) */
        def_used = ddq_des;
        real_used = ddq_raw;
    } else if (fault == RFPT_FAULT_NONFINITE_MEASUREMENT) {
        /* a substituted sample tells nothing about the realized acceleration: hold q_def */
        ddq_def = c.def_prev;
        def_used = s->diag.ddq_def_used;
        real_used = s->diag.ddq_real_used;
    } else {
        if (filtered) {
            def_used = double_compartment_step(&p->filter_acc, c.f_def, c.def_prev);
            real_used = double_compartment_step(&p->filter_acc, c.f_real, ddq_raw);
        } else {
            def_used = c.def_prev;
            real_used = ddq_raw;
        }
        ddq_def = deformation(def_used, real_used, ddq_des, p->k_c, p->b_c, p->a_c);
    }

    u = inverse_model(p, ddq_def, dq_used, q_used);
    if (!(isfinite(u) && isfinite(ddq_def))) {
        s->diag.fault = RFPT_FAULT_NONFINITE_OUTPUT;
        return s->core.u_last;
    }

    c.started = 1;
    c.def_prev = ddq_def;
    c.u_last = u;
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
