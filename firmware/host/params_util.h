/*
 * params_util.h - building parameter blocks in C, for the fuzz driver and the behaviour tests
 * (firmware/host/fuzz.c, firmware/host/behaviour.c).  Not part of the library.
 */
#ifndef RFPT_PARAMS_UTIL_H
#define RFPT_PARAMS_UTIL_H

#include <math.h>
#include <string.h>

#include "rfpt.h"

/* C(n, l) Lambda^l, l = 1..n (eq. 7, 14): the prescription gains */
static inline void util_gains(RFPT_REAL lambda, int order, RFPT_REAL *gains)
{
    int l;
    double binom = 1.0, power = 1.0;
    for (l = 0; l < RFPT_MAX_ORDER; ++l)
        gains[l] = RFPT_C(0.0);
    for (l = 1; l <= order && l <= RFPT_MAX_ORDER; ++l) {
        binom = binom * (double)(order - l + 1) / (double)l;
        power *= (double)lambda;
        gains[l - 1] = (RFPT_REAL)(binom * power);
    }
}

/* one compartment (eq. 22a) of time constant tau over dt: the low-pass of lowpass_delay */
static inline void util_lowpass(RFPT_REAL tau, RFPT_REAL dt, rfpt_lowpass_t *c)
{
    double a = (double)dt / (double)tau;
    c->phi = (RFPT_REAL)exp(-a);
    c->gamma = (RFPT_REAL)(-(double)tau * expm1(-a));
    c->inv_tau = (RFPT_REAL)(1.0 / (double)tau);
}

/* every guard off */
static inline void util_guards_off(rfpt_params_t *p)
{
    int j;
    p->guards.growth_floor = (RFPT_REAL)INFINITY;
    p->guards.growth_cycles = 3;
    p->guards.max_saturated_cycles = 100;
    p->guards.rearm_cycles = 0;
    for (j = 0; j < RFPT_MAX_JOINTS; ++j) {
        rfpt_joint_guards_t *g = &p->joint[j].guards;
        g->max_jump = (RFPT_REAL)INFINITY;
        g->max_deformation = (RFPT_REAL)INFINITY;
        g->max_error = (RFPT_REAL)INFINITY;
        g->u_limit = (RFPT_REAL)INFINITY;
    }
}

/* joint j: the paper's van der Pol joint (§4.1): Lambda, the compartments of tau = dt, the
 * approximate model of Table 1 */
static inline void util_vdp_joint(rfpt_params_t *p, int j, RFPT_REAL lambda)
{
    rfpt_joint_params_t *jp = &p->joint[j];
    jp->model_kind = RFPT_JOINT_MODEL_VAN_DER_POL;
    jp->model[0] = RFPT_C(100.0); /* k, a, b1, b2, m (Table 1, approximate model) */
    jp->model[1] = RFPT_C(1.0);
    jp->model[2] = RFPT_C(1.0);
    jp->model[3] = RFPT_C(2.0);
    jp->model[4] = RFPT_C(1.0);
    util_gains(lambda, p->order, jp->gains);
    rfpt_compartment_coefficients(p->dt, p->dt, &jp->filter_qv);
    rfpt_compartment_coefficients(p->dt, p->dt, &jp->filter_acc);
    util_lowpass(p->dt, p->dt, &jp->lowpass_qv);
    util_lowpass(p->dt, p->dt, &jp->lowpass_acc);
}

/* the paper's van der Pol controller (§4.1) on n joints: double compartment, Lambda 16,
 * order 3, the componentwise deformation (n = 1: the paper's) */
static inline void util_vdp_params_n(rfpt_params_t *p, int n)
{
    int j;
    memset(p, 0, sizeof *p);
    p->struct_size = (uint32_t)sizeof *p;
    p->n_joints = n;
    p->variant = RFPT_VARIANT_DOUBLE_COMPARTMENT;
    p->order = 3;
    p->deformation = RFPT_DEFORMATION_COMPONENTWISE;
    p->sigmoid = RFPT_SIGMOID_TANH;
    p->k_c = RFPT_C(1.0e5);
    p->b_c = RFPT_C(-1.0);
    p->a_c = RFPT_C(0.9e-5);
    p->h_limit = RFPT_C(1.0e-12);
    p->dt = RFPT_C(1.0e-3);
    p->filter_position = 1;
    p->filter_velocity = 1;
    p->derivatives = RFPT_DERIVATIVES_BACKWARD;
    p->adaptive = 1;
    p->anti_windup = 0;
    p->delay = 1; /* Python's default delay_samples (read by lowpass_delay only) */
    p->model_kind = RFPT_MODEL_JOINTS;
    for (j = 0; j < n && j < RFPT_MAX_JOINTS; ++j)
        util_vdp_joint(p, j, RFPT_C(16.0));
    util_guards_off(p);
    p->model_fn = NULL;
    p->model_ctx = NULL;
}

/* one axis */
static inline void util_vdp_params(rfpt_params_t *p)
{
    util_vdp_params_n(p, 1);
}

/* the closed-form benchmark arm's approximate model (docs/robots.md §3), the projection form */
static inline void util_arm2_params(rfpt_params_t *p)
{
    util_vdp_params_n(p, 2);
    p->deformation = RFPT_DEFORMATION_PROJECTION;
    p->model_kind = RFPT_MODEL_ARM2;
    p->model_size = 5;
    p->vector_model[0] = RFPT_C(1.4); /* a1..a4 [kg m^2] (Arm2Parameters.approximate()) */
    p->vector_model[1] = RFPT_C(0.4);
    p->vector_model[2] = RFPT_C(0.5);
    p->vector_model[3] = RFPT_C(0.0);
    p->vector_model[4] = RFPT_C(0.0); /* fv [N m s] */
}

#endif /* RFPT_PARAMS_UTIL_H */
