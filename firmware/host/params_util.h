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

/* every guard off */
static inline void util_guards_off(rfpt_guards_t *g)
{
    g->max_jump = (RFPT_REAL)INFINITY;
    g->max_deformation = (RFPT_REAL)INFINITY;
    g->growth_floor = (RFPT_REAL)INFINITY;
    g->growth_cycles = 3;
    g->max_error = (RFPT_REAL)INFINITY;
    g->u_limit = (RFPT_REAL)INFINITY;
    g->max_saturated_cycles = 100;
    g->rearm_cycles = 0;
}

/* the paper's van der Pol controller (§4.1): double compartment, Lambda 16, order 3 */
static inline void util_vdp_params(rfpt_params_t *p)
{
    memset(p, 0, sizeof *p);
    p->variant = RFPT_VARIANT_DOUBLE_COMPARTMENT;
    p->order = 3;
    p->k_c = RFPT_C(1.0e5);
    p->b_c = RFPT_C(-1.0);
    p->a_c = RFPT_C(0.9e-5);
    p->dt = RFPT_C(1.0e-3);
    p->filter_position = 1;
    p->filter_velocity = 1;
    p->derivatives = RFPT_DERIVATIVES_BACKWARD;
    p->model_kind = RFPT_MODEL_VAN_DER_POL;
    p->model[0] = RFPT_C(100.0); /* k, a, b1, b2, m (Table 1, approximate model) */
    p->model[1] = RFPT_C(1.0);
    p->model[2] = RFPT_C(1.0);
    p->model[3] = RFPT_C(2.0);
    p->model[4] = RFPT_C(1.0);
    util_gains(RFPT_C(16.0), 3, p->gains);
    rfpt_compartment_coefficients(RFPT_C(1.0e-3), p->dt, &p->filter_qv);
    rfpt_compartment_coefficients(RFPT_C(1.0e-3), p->dt, &p->filter_acc);
    p->adaptive = 1;
    util_guards_off(&p->guards);
    p->model_fn = NULL;
}

#endif /* RFPT_PARAMS_UTIL_H */
