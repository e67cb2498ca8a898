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

static const rfpt_params_t rfpt_fmu_params = RFPT_CONFIG_INIT;
static const double rfpt_fmu_param_real[] = RFPT_FMU_PARAM_REAL_VALUES;
static const int32_t rfpt_fmu_param_int[] = RFPT_FMU_PARAM_INT_VALUES;
#define RFPT_FMU_N_PARAM_REAL (sizeof rfpt_fmu_param_real / sizeof rfpt_fmu_param_real[0])
#define RFPT_FMU_N_PARAM_INT (sizeof rfpt_fmu_param_int / sizeof rfpt_fmu_param_int[0])

void rfpt_fmu_reset(rfpt_fmu_t *c, double t_start)
{
    memset(c, 0, sizeof *c);
    c->params = rfpt_fmu_params;
    rfpt_init(&c->state);
    c->t_start = t_start;
    c->t = t_start;
    c->next_cycle = 0;
}

/* the control instant t_start + k dt [s] */
static double rfpt_fmu_instant(const rfpt_fmu_t *c, long long k)
{
    return c->t_start + (double)k * RFPT_CONFIG_DT; /* the double literal, also in a float build */
}

static void rfpt_fmu_cycle(rfpt_fmu_t *c)
{
    const double *x = c->in;
    RFPT_REAL u = rfpt_step(&c->params, &c->state, (RFPT_REAL)x[0], (RFPT_REAL)x[4],
                            (RFPT_REAL)x[5], (RFPT_REAL)x[1], (RFPT_REAL)x[2], (RFPT_REAL)x[3]);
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
    if (!(h > 0.0) || !(fabs(t - c->t) <= eps + 1e-12 * fabs(t)))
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
        *value = rfpt_fmu_param_real[vr - RFPT_FMU_VR_PARAM_REAL];
        return 0;
    }
    switch (vr) {
    case RFPT_FMU_VR_TIME: *value = c->t; return 0;
    case RFPT_FMU_VR_U: *value = c->u; return 0;
    case RFPT_FMU_VR_DIAG + 0: *value = (double)d->q_used; return 0;
    case RFPT_FMU_VR_DIAG + 1: *value = (double)d->dq_raw; return 0;
    case RFPT_FMU_VR_DIAG + 2: *value = (double)d->dq_used; return 0;
    case RFPT_FMU_VR_DIAG + 3: *value = (double)d->ddq_raw; return 0;
    case RFPT_FMU_VR_DIAG + 4: *value = (double)d->ddq_real_used; return 0;
    case RFPT_FMU_VR_DIAG + 5: *value = (double)d->ddq_des; return 0;
    case RFPT_FMU_VR_DIAG + 6: *value = (double)d->ddq_def; return 0;
    case RFPT_FMU_VR_DIAG + 7: *value = (double)d->ddq_def_used; return 0;
    default: return -1;
    }
}

int rfpt_fmu_set_real(rfpt_fmu_t *c, uint32_t vr, double value)
{
    if (vr >= RFPT_FMU_VR_Q_MEASURED && vr < RFPT_FMU_VR_Q_MEASURED + RFPT_FMU_N_INPUTS) {
        c->in[vr - RFPT_FMU_VR_Q_MEASURED] = value;
        return 0;
    }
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
