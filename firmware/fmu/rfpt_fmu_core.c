/*
 * rfpt_fmu_core.c - the RFPT controller behind an FMU (see rfpt_fmu_core.h).
 *
 * The only file of the FMU that calls the controller's API (rfpt_init, rfpt_step,
 * rfpt_pwm_signed).  It is compiled into the wrapper's translation unit (rfpt_fmi2.c or
 * rfpt_fmi3.c include it), after rfpt_fmu_model.h, the generated description of this FMU.
 */
#include <math.h>
#include <string.h>

#include "rfpt_fmu_core.h"
#include "rfpt_config.h"

#if RFPT_FMU_N_DIAG != 8
#error "rfpt_fmu_model.h lists another set of diagnostics than rfpt_diag_t"
#endif

static const rfpt_params_t rfpt_fmu_params = RFPT_CONFIG_INIT;
static const double rfpt_fmu_param_real[] = RFPT_FMU_PARAM_REAL_VALUES;
static const int32_t rfpt_fmu_param_int[] = RFPT_FMU_PARAM_INT_VALUES;
static const int rfpt_fmu_param_tunable[] = RFPT_FMU_PARAM_REAL_TUNABLE;
#define RFPT_FMU_N_PARAM_INT (sizeof rfpt_fmu_param_int / sizeof rfpt_fmu_param_int[0])

/* rfpt_fmu_model.h: RFPT_FMU_N_PARAM_REAL is the length of its lists (compile-time check) */
typedef char rfpt_fmu_n_param_real_check[
    (RFPT_FMU_N_PARAM_REAL == sizeof rfpt_fmu_param_real / sizeof rfpt_fmu_param_real[0]
     && RFPT_FMU_N_PARAM_REAL == sizeof rfpt_fmu_param_tunable / sizeof(int)) ? 1 : -1];

void rfpt_fmu_reset(rfpt_fmu_t *c, double t_start)
{
    memset(c, 0, sizeof *c);
    c->params[0] = rfpt_fmu_params;
    c->params[1] = rfpt_fmu_params;
    c->active = 0;
    memcpy(c->param_real, rfpt_fmu_param_real, sizeof c->param_real);
#ifdef RFPT_FMU_TAU_ACC_FOLLOWS
    c->tau_acc_follows = 1;
#endif
    (void)rfpt_init(&c->state, &c->params[0]); /* the exported block passed rfpt_params_check */
    c->t_start = t_start;
    c->t = t_start;
    c->next_cycle = 0;
}

void rfpt_fmu_rearm(rfpt_fmu_t *c)
{
    /* the copied state and block belong together (checked when they were armed); only the
     * pointer still names the block of the struct it was copied from */
    c->state.armed = &c->params[c->active];
}

int rfpt_fmu_adopt(rfpt_fmu_t *c)
{
    int i;
    if (c->active != 0 && c->active != 1)
        return -1;
    for (i = 0; i < 2; ++i) {
        c->params[i].model_fn = rfpt_fmu_params.model_fn;
        if (rfpt_params_check(&c->params[i]) != RFPT_OK)
            return -1;
    }
    rfpt_fmu_rearm(c);
    return 0;
}

/* A retune: the armed block with real parameter i set to value and what derives from it
 * recomputed, checked and armed bumpless (rfpt_set_params); 0, or -2 (nothing changed). */
static int rfpt_fmu_retune(rfpt_fmu_t *c, int i, double value)
{
    const rfpt_params_t *cur = &c->params[c->active];
    rfpt_params_t *next = &c->params[1 - c->active];
    const RFPT_REAL v = (RFPT_REAL)value;
    if (!isfinite(value))
        return -2;
    *next = *cur;
    if (0) {
    }
#ifdef RFPT_FMU_PR_LAMBDA
    else if (i == RFPT_FMU_PR_LAMBDA) {
        if (rfpt_prescription_gains(v, next->order, next->gains) != 0)
            return -2;
    }
#endif
#ifdef RFPT_FMU_PR_K_C
    else if (i == RFPT_FMU_PR_K_C)
        next->k_c = v;
#endif
#ifdef RFPT_FMU_PR_A_C
    else if (i == RFPT_FMU_PR_A_C)
        next->a_c = v;
#endif
#ifdef RFPT_FMU_PR_TAU
    else if (i == RFPT_FMU_PR_TAU) {
        if (rfpt_compartment_coefficients(v, next->dt, &next->filter_qv) != 0)
            return -2;
#ifdef RFPT_FMU_PR_TAU_ACC
        if (c->tau_acc_follows) /* Python's tau_acc = None: the accelerations' pair too */
            next->filter_acc = next->filter_qv;
#endif
    }
#endif
#ifdef RFPT_FMU_PR_TAU_ACC
    else if (i == RFPT_FMU_PR_TAU_ACC) {
        if (rfpt_compartment_coefficients(v, next->dt, &next->filter_acc) != 0)
            return -2;
    }
#endif
#ifdef RFPT_FMU_PR_MODEL
    else if (i >= RFPT_FMU_PR_MODEL && i < RFPT_FMU_PR_MODEL + RFPT_FMU_N_MODEL)
        next->model[i - RFPT_FMU_PR_MODEL] = v;
#endif
    else
        return -2;
    if (rfpt_set_params(&c->state, next) != RFPT_OK)
        return -2; /* the state is untouched and stays armed with the current block */
    c->active = 1 - c->active;
    c->param_real[i] = value;
#if defined(RFPT_FMU_PR_TAU) && defined(RFPT_FMU_PR_TAU_ACC)
    if (i == RFPT_FMU_PR_TAU && c->tau_acc_follows)
        c->param_real[RFPT_FMU_PR_TAU_ACC] = value;
    if (i == RFPT_FMU_PR_TAU_ACC)
        c->tau_acc_follows = 0;
#endif
    return 0;
}

/* the control instant t_start + k dt [s] */
static double rfpt_fmu_instant(const rfpt_fmu_t *c, long long k)
{
    return c->t_start + (double)k * RFPT_CONFIG_DT; /* the double literal, also in a float build */
}

/* the input of value reference vr, as RFPT_REAL */
#define RFPT_FMU_IN(c, vr) ((RFPT_REAL)(c)->in[(vr) - RFPT_FMU_VR_Q_MEASURED])

static void rfpt_fmu_cycle(rfpt_fmu_t *c)
{
    RFPT_REAL u = rfpt_step(&c->params[c->active], &c->state, RFPT_FMU_IN(c, RFPT_FMU_VR_Q_MEASURED),
                            RFPT_FMU_IN(c, RFPT_FMU_VR_DQ_MEASURED),
                            RFPT_FMU_IN(c, RFPT_FMU_VR_DDQ_MEASURED),
                            RFPT_FMU_IN(c, RFPT_FMU_VR_Q_NOMINAL),
                            RFPT_FMU_IN(c, RFPT_FMU_VR_DQ_NOMINAL),
                            RFPT_FMU_IN(c, RFPT_FMU_VR_DDQ_NOMINAL));
    c->u = (double)u;
#ifdef RFPT_CONFIG_PWM_MAX
    c->pwm = rfpt_pwm_signed(u, RFPT_CONFIG_PWM_MAX, RFPT_CONFIG_PWM_POLARITY);
#endif
}

int rfpt_fmu_do_step(rfpt_fmu_t *c, double t, double h)
{
    const double dt = RFPT_CONFIG_DT;
    /* communication points within 1e-9 dt of each other are the same instant */
    const double eps = 1e-9 * dt;
    double end;
    if (!(h > 0.0 && isfinite(h)) || !(fabs(t - c->t) <= eps + 1e-12 * fabs(t)))
        return -1;
    end = t + h;
    while (rfpt_fmu_instant(c, c->next_cycle) < end - eps) {
        rfpt_fmu_cycle(c);
        c->next_cycle += 1;
    }
    c->t = end;
    return 0;
}

int rfpt_fmu_get_real(const rfpt_fmu_t *c, uint32_t vr, double *value)
{
    const rfpt_diag_t *d = &c->state.diag;
    if (vr >= RFPT_FMU_VR_Q_MEASURED && vr < RFPT_FMU_VR_Q_MEASURED + RFPT_FMU_N_INPUTS) {
        *value = c->in[vr - RFPT_FMU_VR_Q_MEASURED];
        return 0;
    }
    if (vr >= RFPT_FMU_VR_PARAM_REAL && vr < RFPT_FMU_VR_PARAM_REAL + RFPT_FMU_N_PARAM_REAL) {
        *value = c->param_real[vr - RFPT_FMU_VR_PARAM_REAL];
        return 0;
    }
    if (vr >= RFPT_FMU_VR_DIAG && vr < RFPT_FMU_VR_DIAG + RFPT_FMU_N_DIAG) {
        /* the order of rfpt_diag_t (rfpt.controllers._common.DIAGNOSTIC_NAMES) */
        const RFPT_REAL diag[8] = {d->q_used, d->dq_raw, d->dq_used, d->ddq_raw,
                                   d->ddq_real_used, d->ddq_des, d->ddq_def, d->ddq_def_used};
        *value = (double)diag[vr - RFPT_FMU_VR_DIAG];
        return 0;
    }
    if (vr == RFPT_FMU_VR_TIME) {
        *value = c->t;
        return 0;
    }
    if (vr == RFPT_FMU_VR_U) {
        *value = c->u;
        return 0;
    }
    return -1;
}

int rfpt_fmu_set_real(rfpt_fmu_t *c, uint32_t vr, double value)
{
    if (vr >= RFPT_FMU_VR_Q_MEASURED && vr < RFPT_FMU_VR_Q_MEASURED + RFPT_FMU_N_INPUTS) {
        c->in[vr - RFPT_FMU_VR_Q_MEASURED] = value;
        return 0;
    }
    if (vr >= RFPT_FMU_VR_PARAM_REAL && vr < RFPT_FMU_VR_PARAM_REAL + RFPT_FMU_N_PARAM_REAL
        && rfpt_fmu_param_tunable[vr - RFPT_FMU_VR_PARAM_REAL])
        return rfpt_fmu_retune(c, (int)(vr - RFPT_FMU_VR_PARAM_REAL), value);
    return -1;
}

int rfpt_fmu_get_integer(const rfpt_fmu_t *c, uint32_t vr, int32_t *value)
{
    if (vr == RFPT_FMU_VR_FAULT) {
        *value = c->state.diag.fault;
        return 0;
    }
#ifdef RFPT_CONFIG_PWM_MAX
    if (vr == RFPT_FMU_VR_PWM) {
        *value = c->pwm;
        return 0;
    }
#endif
    if (vr >= RFPT_FMU_VR_PARAM_INT && vr < RFPT_FMU_VR_PARAM_INT + RFPT_FMU_N_PARAM_INT) {
        *value = rfpt_fmu_param_int[vr - RFPT_FMU_VR_PARAM_INT];
        return 0;
    }
    return -1;
}
