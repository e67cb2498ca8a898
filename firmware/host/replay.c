/*
 * replay.c - host harness for the golden-vector replay and the cost benchmark (ctypes).
 *
 * Compiled together with src/rfpt.c and one generated rfpt_config.h (found on the include
 * path), so what is tested is the header exactly as a firmware project would compile it.
 */
#define _POSIX_C_SOURCE 199309L
#include <string.h>
#include <time.h>

#include "rfpt.h"
#include "rfpt_config.h"
#include "../target/golden_row.h"

static const rfpt_params_t params = RFPT_CONFIG_INIT;

/* sizeof(RFPT_REAL): 8 for the double build, 4 for the float build */
int rfpt_host_real_size(void) { return (int)sizeof(RFPT_REAL); }

/* the compiled parameters back in the packed (Python P_*) order, as double */
void rfpt_host_params(double *out)
{
    int i, k = 0;
    out[k++] = params.variant;
    out[k++] = params.order;
    out[k++] = params.k_c;
    out[k++] = params.b_c;
    out[k++] = params.a_c;
    out[k++] = params.dt;
    out[k++] = params.filter_position;
    out[k++] = params.filter_velocity;
    out[k++] = params.derivatives;
    out[k++] = params.model_kind;
    for (i = 0; i < RFPT_MAX_MODEL_PARAMS; ++i)
        out[k++] = params.model[i];
    for (i = 0; i < RFPT_MAX_ORDER; ++i)
        out[k++] = params.gains[i];
    {
        const rfpt_compartment_t *f[2] = {&params.filter_qv, &params.filter_acc};
        for (i = 0; i < 2; ++i) {
            out[k++] = f[i]->phi00;
            out[k++] = f[i]->phi10;
            out[k++] = f[i]->phi11;
            out[k++] = f[i]->gamma0;
            out[k++] = f[i]->gamma1;
            out[k++] = f[i]->inv_tau;
        }
    }
    out[k++] = params.adaptive;
    out[k++] = params.guards.max_jump;
    out[k++] = params.guards.max_deformation;
    out[k++] = params.guards.growth_floor;
    out[k++] = params.guards.growth_cycles;
    out[k++] = params.guards.max_error;
    out[k++] = params.guards.u_limit;
    out[k++] = params.guards.max_saturated_cycles;
    out[k++] = params.guards.rearm_cycles;
}

/* rfpt_params_check of the compiled parameters (enum rfpt_status) */
int rfpt_host_check(void) { return rfpt_params_check(&params); }

/* number of packed parameters the header declares */
int rfpt_host_n_packed(void) { return RFPT_CONFIG_N_PACKED; }

/*
 * Replay n cycles; in is n x 6 row-major (q_meas, dq_meas, ddq_meas, q_nom, dq_nom, ddq_nom),
 * calls NULL (every cycle rfpt_step, one state) or n x 6 (call, spacing, u_now, u_applied,
 * init, u_prev: the calls of each cycle, made by golden_row_run as on the target).  Writes the output
 * u, the diagnostics of each cycle (n x 8, the order of rfpt_diag_t without the fault), the
 * fault code and the signed PWM (eq. 34).
 */
void rfpt_host_replay(const double *in, const double *calls, long n, int32_t pwm_max,
                      int32_t polarity, double *u, double *diag, int32_t *fault, int32_t *pwm)
{
    rfpt_state_t s;
    long k;
    int i;
    double row[G_COLUMNS_CALLS];
    rfpt_init(&s, &params);
    for (i = 0; i < G_COLUMNS_CALLS; ++i)
        row[i] = 0.0;
    for (k = 0; k < n; ++k) {
        RFPT_REAL uk;
        double *d;
        for (i = 0; i < 6; ++i)
            row[G_Q + i] = in[6 * k + i];
        if (calls != NULL)
            for (i = 0; i < G_COLUMNS_CALLS - G_CALL; ++i)
                row[G_CALL + i] = calls[(G_COLUMNS_CALLS - G_CALL) * k + i];
        uk = golden_row_run(&params, &s, row, calls != NULL);
        u[k] = uk;
        d = diag + 8 * k;
        d[0] = s.diag.q_used;
        d[1] = s.diag.dq_raw;
        d[2] = s.diag.dq_used;
        d[3] = s.diag.ddq_raw;
        d[4] = s.diag.ddq_real_used;
        d[5] = s.diag.ddq_des;
        d[6] = s.diag.ddq_def;
        d[7] = s.diag.ddq_def_used;
        fault[k] = s.diag.fault;
        pwm[k] = rfpt_pwm_signed(uk, pwm_max, polarity);
        golden_row_apply(&params, &s, row, calls != NULL);
    }
}

/* C prescription gains of eq. 7 for (lambda, order): RFPT_MAX_ORDER entries */
int rfpt_host_gains(double lambda, int order, double *out)
{
    RFPT_REAL g[RFPT_MAX_ORDER];
    int i, rc = rfpt_prescription_gains((RFPT_REAL)lambda, order, g);
    if (rc == 0)
        for (i = 0; i < RFPT_MAX_ORDER; ++i)
            out[i] = (double)g[i];
    return rc;
}

/* C compartment coefficients for (tau, dt), in the packed order */
int rfpt_host_compartment(double tau, double dt, double *out)
{
    rfpt_compartment_t c;
    int rc = rfpt_compartment_coefficients((RFPT_REAL)tau, (RFPT_REAL)dt, &c);
    if (rc == 0) {
        out[0] = c.phi00;
        out[1] = c.phi10;
        out[2] = c.phi11;
        out[3] = c.gamma0;
        out[4] = c.gamma1;
        out[5] = c.inv_tau;
    }
    return rc;
}

/*
 * Cost benchmark: `repeats` replays of the n inputs (pre-converted to RFPT_REAL in `work`,
 * n x 6), each from a fresh state; returns the best per-replay time [ns] of the loop alone.
 */
double rfpt_host_time(const double *in, long n, int repeats, void *work)
{
    RFPT_REAL *w = (RFPT_REAL *)work;
    volatile RFPT_REAL sink = 0;
    double best = -1.0;
    long k;
    int r;
    for (k = 0; k < 6 * n; ++k)
        w[k] = (RFPT_REAL)in[k];
    for (r = 0; r < repeats; ++r) {
        rfpt_state_t s;
        struct timespec t0, t1;
        RFPT_REAL acc = 0;
        double ns;
        rfpt_init(&s, &params);
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (k = 0; k < n; ++k) {
            const RFPT_REAL *x = w + 6 * k;
            acc += rfpt_step(&params, &s, x[0], x[1], x[2], x[3], x[4], x[5]);
        }
        clock_gettime(CLOCK_MONOTONIC, &t1);
        sink = acc;
        ns = (double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec);
        if (best < 0 || ns < best)
            best = ns;
    }
    (void)sink;
    return best;
}

/* eq. 34 of the library, for one command */
int32_t rfpt_host_pwm(double q_cmd, int32_t pwm_max, int32_t polarity)
{
    return rfpt_pwm_signed((RFPT_REAL)q_cmd, pwm_max, polarity);
}

/* per-step use from the host (closed loop with a simulated plant): caller-owned state */
int rfpt_host_state_size(void) { return (int)sizeof(rfpt_state_t); }

int rfpt_host_state_init(void *state) { return rfpt_init((rfpt_state_t *)state, &params); }

double rfpt_host_step(void *state, double q, double dq, double ddq, double q_nom, double dq_nom,
                      double ddq_nom)
{
    rfpt_state_t *st = (rfpt_state_t *)state;
    return rfpt_step(st->armed != NULL ? st->armed : &params, st, (RFPT_REAL)q, (RFPT_REAL)dq,
                     (RFPT_REAL)ddq, (RFPT_REAL)q_nom, (RFPT_REAL)dq_nom, (RFPT_REAL)ddq_nom);
}

void rfpt_host_applied(void *state, double u_applied)
{
    rfpt_applied(&params, (rfpt_state_t *)state, (RFPT_REAL)u_applied);
}

int rfpt_host_start_from(void *state, double u_now, double q, double dq, double ddq,
                         double q_nom, double dq_nom, double ddq_nom)
{
    rfpt_state_t *st = (rfpt_state_t *)state;
    return rfpt_start_from(st->armed != NULL ? st->armed : &params, st, (RFPT_REAL)u_now,
                           (RFPT_REAL)q, (RFPT_REAL)dq, (RFPT_REAL)ddq, (RFPT_REAL)q_nom,
                           (RFPT_REAL)dq_nom, (RFPT_REAL)ddq_nom);
}

int rfpt_host_start_from_prev(void *state, double u_now, double u_prev, double q, double dq,
                              double ddq, double q_nom, double dq_nom, double ddq_nom)
{
    rfpt_state_t *st = (rfpt_state_t *)state;
    return rfpt_start_from_prev(st->armed != NULL ? st->armed : &params, st, (RFPT_REAL)u_now,
                                (RFPT_REAL)u_prev, (RFPT_REAL)q, (RFPT_REAL)dq, (RFPT_REAL)ddq,
                                (RFPT_REAL)q_nom, (RFPT_REAL)dq_nom, (RFPT_REAL)ddq_nom);
}

/* a second parameter block, filled from packed (Python P_*) doubles: the inverse of
 * rfpt_host_params; then rfpt_set_params onto it (one update per state at a time) */
static rfpt_params_t updated;

int rfpt_host_set_params_packed(void *state, const double *in)
{
    int i, k = 0;
    memset(&updated, 0, sizeof updated);
    updated.variant = (int32_t)in[k++];
    updated.order = (int32_t)in[k++];
    updated.k_c = (RFPT_REAL)in[k++];
    updated.b_c = (RFPT_REAL)in[k++];
    updated.a_c = (RFPT_REAL)in[k++];
    updated.dt = (RFPT_REAL)in[k++];
    updated.filter_position = (int32_t)in[k++];
    updated.filter_velocity = (int32_t)in[k++];
    updated.derivatives = (int32_t)in[k++];
    updated.model_kind = (int32_t)in[k++];
    for (i = 0; i < RFPT_MAX_MODEL_PARAMS; ++i)
        updated.model[i] = (RFPT_REAL)in[k++];
    for (i = 0; i < RFPT_MAX_ORDER; ++i)
        updated.gains[i] = (RFPT_REAL)in[k++];
    {
        rfpt_compartment_t *f[2] = {&updated.filter_qv, &updated.filter_acc};
        for (i = 0; i < 2; ++i) {
            f[i]->phi00 = (RFPT_REAL)in[k++];
            f[i]->phi10 = (RFPT_REAL)in[k++];
            f[i]->phi11 = (RFPT_REAL)in[k++];
            f[i]->gamma0 = (RFPT_REAL)in[k++];
            f[i]->gamma1 = (RFPT_REAL)in[k++];
            f[i]->inv_tau = (RFPT_REAL)in[k++];
        }
    }
    updated.adaptive = (int32_t)in[k++];
    updated.guards.max_jump = (RFPT_REAL)in[k++];
    updated.guards.max_deformation = (RFPT_REAL)in[k++];
    updated.guards.growth_floor = (RFPT_REAL)in[k++];
    updated.guards.growth_cycles = (int32_t)in[k++];
    updated.guards.max_error = (RFPT_REAL)in[k++];
    updated.guards.u_limit = (RFPT_REAL)in[k++];
    updated.guards.max_saturated_cycles = (int32_t)in[k++];
    updated.guards.rearm_cycles = (int32_t)in[k++];
    updated.model_fn = NULL;
    return rfpt_set_params((rfpt_state_t *)state, &updated);
}

double rfpt_host_step_timed(void *state, double dt_k, double q, double dq, double ddq,
                            double q_nom, double dq_nom, double ddq_nom)
{
    rfpt_state_t *st = (rfpt_state_t *)state;
    return rfpt_step_timed(st->armed != NULL ? st->armed : &params, st, (RFPT_REAL)dt_k,
                           (RFPT_REAL)q, (RFPT_REAL)dq, (RFPT_REAL)ddq, (RFPT_REAL)q_nom,
                           (RFPT_REAL)dq_nom, (RFPT_REAL)ddq_nom);
}
