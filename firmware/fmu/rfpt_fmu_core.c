/*
 * rfpt_fmu_core.c - the RFPT controller behind an FMU (see rfpt_fmu_core.h).
 *
 * The only file of the FMU that calls the controller's API (rfpt_init, rfpt_step_n,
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
/* the min and max of each real parameter in the model description (rfpt.export._fmu
 * fmu_parameters: one definition for both) */
static const double rfpt_fmu_param_min[] = RFPT_FMU_PARAM_REAL_MIN;
static const double rfpt_fmu_param_max[] = RFPT_FMU_PARAM_REAL_MAX;
/* what a retune of each real parameter recomputes, and for which joint and entry */
static const int rfpt_fmu_param_role[] = RFPT_FMU_PARAM_REAL_ROLE;
static const int rfpt_fmu_param_joint[] = RFPT_FMU_PARAM_REAL_JOINT;
static const int rfpt_fmu_param_index[] = RFPT_FMU_PARAM_REAL_INDEX;
#define RFPT_FMU_N_PARAM_INT (sizeof rfpt_fmu_param_int / sizeof rfpt_fmu_param_int[0])

/* rfpt_fmu_model.h: RFPT_FMU_N_PARAM_REAL is the length of its lists (compile-time check) */
typedef char rfpt_fmu_n_param_real_check[
    (RFPT_FMU_N_PARAM_REAL == sizeof rfpt_fmu_param_real / sizeof rfpt_fmu_param_real[0]
     && RFPT_FMU_N_PARAM_REAL == sizeof rfpt_fmu_param_tunable / sizeof(int)
     && RFPT_FMU_N_PARAM_REAL == sizeof rfpt_fmu_param_min / sizeof(double)
     && RFPT_FMU_N_PARAM_REAL == sizeof rfpt_fmu_param_max / sizeof(double)
     && RFPT_FMU_N_PARAM_REAL == sizeof rfpt_fmu_param_role / sizeof(int)
     && RFPT_FMU_N_PARAM_REAL == sizeof rfpt_fmu_param_joint / sizeof(int)
     && RFPT_FMU_N_PARAM_REAL == sizeof rfpt_fmu_param_index / sizeof(int)) ? 1 : -1];
typedef char rfpt_fmu_n_joints_check[
    (RFPT_FMU_N_JOINTS >= 1 && RFPT_FMU_N_JOINTS <= RFPT_MAX_JOINTS) ? 1 : -1];

void rfpt_fmu_reset(rfpt_fmu_t *c, double t_start)
{
    memset(c, 0, sizeof *c);
    c->params[0] = rfpt_fmu_params;
    c->params[1] = rfpt_fmu_params;
    c->active = 0;
    memcpy(c->param_real, rfpt_fmu_param_real, sizeof c->param_real);
#ifdef RFPT_FMU_TAU_ACC_FOLLOWS
    {
        int j;
        for (j = 0; j < RFPT_FMU_N_JOINTS; ++j)
            c->tau_acc_follows[j] = 1;
    }
#endif
    (void)rfpt_init(&c->state, &c->params[0]); /* the exported block passed rfpt_params_check */
    c->t_start = t_start;
    c->t = t_start;
    c->next_cycle = 0;
    c->mode = RFPT_FMU_INSTANTIATED;
}

int rfpt_fmu_start(rfpt_fmu_t *c, double t_start)
{
    if (!(isfinite(t_start) && fabs(t_start) <= RFPT_FMU_MAX_TIME))
        return -1;
    /* the parameters in force (a start value set in the instantiated mode is a retune of the
     * fresh controller: rfpt_set_params) and the inputs stay; the controller starts afresh */
    (void)rfpt_init(&c->state, &c->params[c->active]);
    memset(c->u, 0, sizeof c->u);
    c->pwm = 0;
    c->t_start = t_start;
    c->t = t_start;
    c->next_cycle = 0;
    return 0;
}

double rfpt_fmu_time_tolerance(double t)
{
    return 1e-3 * RFPT_CONFIG_DT + 16.0 * 2.220446049250313e-16 * fabs(t);
}

/* the index of the first control instant at or after t (within the tolerance: a t just
 * before instant k is k), or -1 outside the grid's range */
static long long rfpt_fmu_index_at(const rfpt_fmu_t *c, double t)
{
    const double dt = RFPT_CONFIG_DT; /* the double literal, also in a float build */
    double x, r;
    if (!(isfinite(t) && fabs(t) <= 2.0 * RFPT_FMU_MAX_TIME && t >= c->t_start - dt))
        return -1;
    x = (t - c->t_start) / dt;
    r = floor(x + 0.5);
    if (fabs(x - r) * dt <= rfpt_fmu_time_tolerance(t))
        return r < 0.0 ? 0 : (long long)r;
    return x < 0.0 ? 0 : (long long)ceil(x);
}

static int rfpt_fmu_finite(const RFPT_REAL *x, int n)
{
    int i;
    for (i = 0; i < n; ++i)
        if (!isfinite(x[i]))
            return 0;
    return 1;
}

static int rfpt_fmu_finite_double(const double *x, int n)
{
    int i;
    for (i = 0; i < n; ++i)
        if (!isfinite(x[i]))
            return 0;
    return 1;
}

static int rfpt_fmu_fault_ok(int32_t f)
{
    return f >= RFPT_FAULT_NONE && f <= RFPT_FAULT_MAX;
}

/* the controller state of a block that passed the check: what a step can have left (each
 * joint, the global state, the delay lines' write positions in range) */
static int rfpt_fmu_joint_ok(const rfpt_state_t *s, const rfpt_params_t *p, int j)
{
    const rfpt_joint_state_t *k = &s->core.joint[j];
    const rfpt_diag_t *d = &k->diag;
    const RFPT_REAL diag[8] = {d->q_used, d->dq_raw, d->dq_used, d->ddq_raw, d->ddq_real_used,
                               d->ddq_des, d->ddq_def, d->ddq_def_used};
    int i;
    if (k->missed < 0 || k->nominal_missed < 0 || !rfpt_fmu_fault_ok(d->fault)
        || !rfpt_fmu_fault_ok(k->sample_fault))
        return 0;
    if (!rfpt_fmu_finite(k->hist, RFPT_HISTORY) || !isfinite(k->u_last)
        || !isfinite(k->def_prev) || !rfpt_fmu_finite(k->integrals, RFPT_MAX_ORDER - 2)
        || !rfpt_fmu_finite(k->f_q, 2) || !rfpt_fmu_finite(k->f_dq, 2)
        || !rfpt_fmu_finite(k->f_qn, 2) || !rfpt_fmu_finite(k->f_dqn, 2)
        || !rfpt_fmu_finite(k->f_def, 2) || !rfpt_fmu_finite(k->f_real, 2)
        || !isfinite(k->e_last) || !isfinite(k->de_last) || !rfpt_fmu_finite(diag, 8)
        || !rfpt_fmu_finite(k->qn_hist, 2) || !isfinite(k->dqn_in) || !isfinite(k->ddqn_in))
        return 0;
    if (p->variant == RFPT_VARIANT_LOWPASS_DELAY) {
        const rfpt_delays_t *dl = &s->core.delays[j];
        const RFPT_REAL *lines[4] = {dl->delay_q, dl->delay_dq, dl->delay_def, dl->delay_real};
        for (i = 0; i < 4; ++i)
            if (!rfpt_fmu_finite(lines[i], p->delay + 1))
                return 0;
    }
    return 1;
}

static int rfpt_fmu_state_ok(const rfpt_state_t *s, const rfpt_params_t *p)
{
    const rfpt_global_state_t *g = &s->core.global;
    int i;
    if (!(g->started == 0 || g->started == 1) || !(g->error_hold == 0 || g->error_hold == 1)
        || !(g->substituted == 0 || g->substituted == 1) || g->fallback < 0
        || g->growth < 0 || g->saturated < 0 || !rfpt_fmu_fault_ok(g->fault)
        || !isfinite(g->deviation) || !isfinite(g->h_norm))
        return 0;
    for (i = 0; i < RFPT_HISTORY - 1; ++i)
        if (!(isfinite(g->hist_dt[i]) && g->hist_dt[i] > RFPT_C(0.0)))
            return 0;
    for (i = 0; i < RFPT_FMU_N_JOINTS; ++i)
        if (!rfpt_fmu_joint_ok(s, p, i))
            return 0;
    return 1;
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
    for (i = 0; i < RFPT_FMU_N_JOINTS; ++i)
        if (!(c->tau_acc_follows[i] == 0 || c->tau_acc_follows[i] == 1))
            return -1;
    if (!(c->mode >= RFPT_FMU_INSTANTIATED && c->mode <= RFPT_FMU_TERMINATED))
        return -1;
    for (i = 0; i < 2; ++i) {
        c->params[i].model_fn = rfpt_fmu_params.model_fn;
        c->params[i].model_ctx = rfpt_fmu_params.model_ctx;
        if (rfpt_params_check(&c->params[i]) != RFPT_OK
            || c->params[i].n_joints != RFPT_FMU_N_JOINTS)
            return -1;
#ifdef RFPT_FMU_RNEA
        /* the rigid-body table is compiled in, never tuned: a block with another one (whose
         * parent indices rfpt_rnea would follow unchecked) is not this FMU's */
        if (c->params[i].model_size != rfpt_fmu_params.model_size
            || memcmp(c->params[i].vector_model, rfpt_fmu_params.vector_model,
                      (size_t)rfpt_fmu_params.model_size * sizeof(RFPT_REAL)) != 0)
            return -1;
#endif
    }
    for (i = 0; i < RFPT_FMU_N_PARAM_REAL; ++i)
        if (!(c->param_real[i] >= rfpt_fmu_param_min[i]
              && c->param_real[i] <= rfpt_fmu_param_max[i]))
            return -1;
    if (!rfpt_fmu_state_ok(&c->state, &c->params[c->active])
        || !rfpt_fmu_finite_double(c->u, RFPT_FMU_N_JOINTS))
        return -1;
#ifdef RFPT_CONFIG_PWM_MAX
    if (c->pwm < -RFPT_CONFIG_PWM_MAX || c->pwm > RFPT_CONFIG_PWM_MAX)
        return -1;
#endif
    if (!(isfinite(c->t_start) && fabs(c->t_start) <= RFPT_FMU_MAX_TIME))
        return -1;
    if (c->next_cycle < 0 || rfpt_fmu_index_at(c, c->t) != c->next_cycle)
        return -1; /* e.g. next_cycle = -1e8, or t not on this grid */
    rfpt_fmu_rearm(c);
    return 0;
}

/* the real parameter of role and joint j (its index), or -1 */
static int rfpt_fmu_param_of(int role, int j)
{
    int i;
    for (i = 0; i < RFPT_FMU_N_PARAM_REAL; ++i)
        if (rfpt_fmu_param_role[i] == role && rfpt_fmu_param_joint[i] == j)
            return i;
    return -1;
}

/* A retune: the armed block with real parameter i set to value and what derives from it
 * (its role, for its joint) recomputed, checked and armed bumpless (rfpt_set_params); 0, or -2
 * (nothing changed). */
static int rfpt_fmu_retune(rfpt_fmu_t *c, int i, double value)
{
    const rfpt_params_t *cur = &c->params[c->active];
    rfpt_params_t *next = &c->params[1 - c->active];
    const RFPT_REAL v = (RFPT_REAL)value;
    const int j = rfpt_fmu_param_joint[i];
    rfpt_joint_params_t *jp;
    int tau_acc = -1;
    if (!(value >= rfpt_fmu_param_min[i] && value <= rfpt_fmu_param_max[i])) /* NaN too */
        return -2;
    if (j < 0 || j >= RFPT_FMU_N_JOINTS)
        return -2;
    *next = *cur;
    jp = &next->joint[j];
    switch (rfpt_fmu_param_role[i]) {
    case RFPT_FMU_ROLE_LAMBDA:
        if (rfpt_prescription_gains(v, next->order, jp->gains) != 0)
            return -2;
        break;
    case RFPT_FMU_ROLE_K_C:
        next->k_c = v;
        break;
    case RFPT_FMU_ROLE_A_C:
        next->a_c = v;
        break;
    case RFPT_FMU_ROLE_TAU:
        if (rfpt_compartment_coefficients(v, next->dt, &jp->filter_qv) != 0)
            return -2;
        tau_acc = rfpt_fmu_param_of(RFPT_FMU_ROLE_TAU_ACC, j);
        if (tau_acc >= 0 && c->tau_acc_follows[j]) /* Python's tau_acc = None: the pair too */
            jp->filter_acc = jp->filter_qv;
        break;
    case RFPT_FMU_ROLE_TAU_ACC:
        if (rfpt_compartment_coefficients(v, next->dt, &jp->filter_acc) != 0)
            return -2;
        break;
    case RFPT_FMU_ROLE_JOINT_MODEL:
        jp->model[rfpt_fmu_param_index[i]] = v;
        break;
    default:
        return -2;
    }
    if (rfpt_set_params(&c->state, next) != RFPT_OK)
        return -2; /* the state is untouched and stays armed with the current block */
    c->active = 1 - c->active;
    c->param_real[i] = value;
    if (rfpt_fmu_param_role[i] == RFPT_FMU_ROLE_TAU && tau_acc >= 0 && c->tau_acc_follows[j])
        c->param_real[tau_acc] = value;
    if (rfpt_fmu_param_role[i] == RFPT_FMU_ROLE_TAU_ACC)
        c->tau_acc_follows[j] = 0;
    return 0;
}

static void rfpt_fmu_cycle(rfpt_fmu_t *c)
{
    const rfpt_params_t *p = &c->params[c->active];
    RFPT_REAL in[RFPT_FMU_N_INPUTS][RFPT_FMU_N_JOINTS], u[RFPT_FMU_N_JOINTS];
    int i, j;
    for (j = 0; j < RFPT_FMU_N_JOINTS; ++j)
        for (i = 0; i < RFPT_FMU_N_INPUTS; ++i)
            in[i][j] = (RFPT_REAL)c->in[j][i];
#define RFPT_FMU_IN(vr) in[(vr) - RFPT_FMU_VR_Q_MEASURED]
    (void)rfpt_step_n(p, &c->state, RFPT_FMU_IN(RFPT_FMU_VR_Q_MEASURED),
                      RFPT_FMU_IN(RFPT_FMU_VR_DQ_MEASURED), RFPT_FMU_IN(RFPT_FMU_VR_DDQ_MEASURED),
                      RFPT_FMU_IN(RFPT_FMU_VR_Q_NOMINAL), RFPT_FMU_IN(RFPT_FMU_VR_DQ_NOMINAL),
                      RFPT_FMU_IN(RFPT_FMU_VR_DDQ_NOMINAL), u);
#undef RFPT_FMU_IN
    for (j = 0; j < RFPT_FMU_N_JOINTS; ++j) {
        /* the output limit: |u| <= u_limit (guards.u_limit; INFINITY: none) */
        if (u[j] > p->joint[j].guards.u_limit)
            u[j] = p->joint[j].guards.u_limit;
        else if (u[j] < -p->joint[j].guards.u_limit)
            u[j] = -p->joint[j].guards.u_limit;
        c->u[j] = (double)u[j];
    }
#ifdef RFPT_CONFIG_PWM_MAX
    c->pwm = rfpt_pwm_signed(u[0], RFPT_CONFIG_PWM_MAX, RFPT_CONFIG_PWM_POLARITY);
#endif
}

int rfpt_fmu_do_step(rfpt_fmu_t *c, double t, double h)
{
    long long k_end;
    if (!(h > 0.0 && isfinite(h)) || !(fabs(t - c->t) <= rfpt_fmu_time_tolerance(t)))
        return -1;
    /* the cycles of the instants in [t, t + h): up to the index at t + h, derived from the
     * communication point (never accumulated) */
    k_end = rfpt_fmu_index_at(c, t + h);
    if (k_end < 0)
        return -1;
    while (c->next_cycle < k_end) {
        rfpt_fmu_cycle(c);
        c->next_cycle += 1;
    }
    c->t = t + h;
    return 0;
}

/* the joint of value reference vr and the reference within joint 0's block, or -1 */
static int rfpt_fmu_joint_of(uint32_t vr, uint32_t *local)
{
    const uint32_t j = vr / RFPT_FMU_JOINT_STRIDE;
    if (j >= (uint32_t)RFPT_FMU_N_JOINTS)
        return -1;
    *local = vr - j * RFPT_FMU_JOINT_STRIDE;
    return (int)j;
}

int rfpt_fmu_get_real(const rfpt_fmu_t *c, uint32_t vr, double *value)
{
    uint32_t r;
    const int j = rfpt_fmu_joint_of(vr, &r);
    const rfpt_diag_t *d;
    if (j < 0)
        return -1;
    d = &c->state.core.joint[j].diag;
    if (r >= RFPT_FMU_VR_Q_MEASURED && r < RFPT_FMU_VR_Q_MEASURED + RFPT_FMU_N_INPUTS) {
        *value = c->in[j][r - RFPT_FMU_VR_Q_MEASURED];
        return 0;
    }
    if (r >= RFPT_FMU_VR_DIAG && r < RFPT_FMU_VR_DIAG + RFPT_FMU_N_DIAG) {
        /* the order of rfpt_diag_t (rfpt.controllers._common.DIAGNOSTIC_NAMES) */
        const RFPT_REAL diag[8] = {d->q_used, d->dq_raw, d->dq_used, d->ddq_raw,
                                   d->ddq_real_used, d->ddq_des, d->ddq_def, d->ddq_def_used};
        *value = (double)diag[r - RFPT_FMU_VR_DIAG];
        return 0;
    }
    if (r == RFPT_FMU_VR_U) {
        *value = c->u[j];
        return 0;
    }
    if (j != 0)
        return -1;
    if (vr >= RFPT_FMU_VR_PARAM_REAL && vr < RFPT_FMU_VR_PARAM_REAL + RFPT_FMU_N_PARAM_REAL) {
        *value = c->param_real[vr - RFPT_FMU_VR_PARAM_REAL];
        return 0;
    }
    if (vr == RFPT_FMU_VR_TIME) {
        *value = c->t;
        return 0;
    }
    return -1;
}

int rfpt_fmu_set_real(rfpt_fmu_t *c, uint32_t vr, double value)
{
    uint32_t r;
    const int j = rfpt_fmu_joint_of(vr, &r);
    if (j < 0)
        return -1;
    if (r >= RFPT_FMU_VR_Q_MEASURED && r < RFPT_FMU_VR_Q_MEASURED + RFPT_FMU_N_INPUTS) {
        c->in[j][r - RFPT_FMU_VR_Q_MEASURED] = value;
        return 0;
    }
    if (j == 0 && vr >= RFPT_FMU_VR_PARAM_REAL
        && vr < RFPT_FMU_VR_PARAM_REAL + RFPT_FMU_N_PARAM_REAL
        && rfpt_fmu_param_tunable[vr - RFPT_FMU_VR_PARAM_REAL])
        return rfpt_fmu_retune(c, (int)(vr - RFPT_FMU_VR_PARAM_REAL), value);
    return -1;
}

int rfpt_fmu_get_integer(const rfpt_fmu_t *c, uint32_t vr, int32_t *value)
{
    uint32_t r;
    const int j = rfpt_fmu_joint_of(vr, &r);
    if (j < 0)
        return -1;
    if (r == RFPT_FMU_VR_FAULT) {
        *value = c->state.core.joint[j].diag.fault;
        return 0;
    }
    if (j != 0)
        return -1;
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
