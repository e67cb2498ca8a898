/*
 * replay.c - host harness of the controller for Python (ctypes): the golden-vector replay, the
 * cost benchmark, per-step use on a caller-owned state, and parameter blocks from packed
 * arrays (the n-joint golden runs, run-time updates).
 *
 * Compiled together with src/rfpt.c and one generated rfpt_config.h (found on the include
 * path, with its RFPT_CONFIG_CFLAGS), so what is tested is the header exactly as a firmware
 * project would compile it.  Every real crosses this interface as double; n-joint vectors are
 * arrays of the block's joint count.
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

/* the build's limits: RFPT_MAX_JOINTS, RFPT_MAX_MODEL_SIZE, RFPT_MAX_DELAY_SAMPLES */
void rfpt_host_limits(int *out)
{
    out[0] = RFPT_MAX_JOINTS;
    out[1] = RFPT_MAX_MODEL_SIZE;
    out[2] = RFPT_MAX_DELAY_SAMPLES;
}

/* number of packed parameters the header declares */
int rfpt_host_n_packed(void) { return RFPT_CONFIG_N_PACKED; }

/* the compiled block (for the calls that take a block) */
const void *rfpt_host_compiled(void) { return &params; }

/* a block back in the packed (Python) order, as double; returns the entries written */
long rfpt_host_pack(const void *block, double *out, long cap)
{
    return (long)rfpt_params_pack((const rfpt_params_t *)block, out, (size_t)cap);
}

/* rfpt_params_check of a block, and the joint that failed (-1: a global field) */
int rfpt_host_check(const void *block, int *joint)
{
    return rfpt_params_check_joint((const rfpt_params_t *)block, joint);
}

/* a caller-owned block from packed doubles (rfpt_params_unpack) */
int rfpt_host_block_size(void) { return (int)sizeof(rfpt_params_t); }

int rfpt_host_unpack(void *block, const double *in, long n)
{
    return rfpt_params_unpack((rfpt_params_t *)block, in, (size_t)n);
}

/* the vector model hook of a block (RFPT_MODEL_USER) */
void rfpt_host_set_model(void *block, rfpt_model_fn fn, void *ctx)
{
    rfpt_params_t *p = (rfpt_params_t *)block;
    p->model_fn = fn;
    p->model_ctx = ctx;
}

/*
 * Replay n cycles of the compiled one-axis block; in is n x 6 row-major (q_meas, dq_meas,
 * ddq_meas, q_nom, dq_nom, ddq_nom), calls NULL (every cycle rfpt_step, one state) or n x 6
 * (call, spacing, u_now, u_applied, init, u_prev: the calls of each cycle, made by
 * golden_row_run as on the target).  Writes the output u, the diagnostics of each cycle (n x 8,
 * the order of rfpt_diag_t without the fault), the fault code and the signed PWM (eq. 34).
 */
void rfpt_host_replay(const double *in, const double *calls, long n, int32_t pwm_max,
                      int32_t polarity, double *u, double *diag, int32_t *fault, int32_t *pwm)
{
    rfpt_state_t s;
    long k;
    int i;
    double row[G_COLUMNS_CALLS];
    const rfpt_diag_t *dg = &s.core.joint[0].diag;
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
        d[0] = dg->q_used;
        d[1] = dg->dq_raw;
        d[2] = dg->dq_used;
        d[3] = dg->ddq_raw;
        d[4] = dg->ddq_real_used;
        d[5] = dg->ddq_des;
        d[6] = dg->ddq_def;
        d[7] = dg->ddq_def_used;
        fault[k] = dg->fault;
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
    rfpt_state_t s;
    RFPT_REAL *w = (RFPT_REAL *)work;
    volatile RFPT_REAL sink = 0;
    double best = -1.0;
    long k;
    int r;
    for (k = 0; k < 6 * n; ++k)
        w[k] = (RFPT_REAL)in[k];
    for (r = 0; r < repeats; ++r) {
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

/* --- per-step use on a caller-owned state: the calls go to the block the state is armed with
 * (rfpt_host_state_init's, then rfpt_host_set_params'), or to the compiled one when unarmed */

int rfpt_host_state_size(void) { return (int)sizeof(rfpt_state_t); }

/* rfpt_init on a block (NULL: the compiled one) */
int rfpt_host_state_init(void *state, const void *block)
{
    return rfpt_init((rfpt_state_t *)state, block ? (const rfpt_params_t *)block : &params);
}

static const rfpt_params_t *armed(const void *state)
{
    const rfpt_state_t *st = (const rfpt_state_t *)state;
    return st->armed != NULL ? st->armed : &params;
}

static int joints_of(const void *state)
{
    int n = armed(state)->n_joints;
    return n < 1 ? 1 : n > RFPT_MAX_JOINTS ? RFPT_MAX_JOINTS : n;
}

static void to_real(const double *in, RFPT_REAL *out, int n)
{
    int j;
    for (j = 0; j < n; ++j)
        out[j] = (RFPT_REAL)in[j];
}

/* the armed block's joint count */
int rfpt_host_state_joints(const void *state) { return joints_of(state); }

/* one cycle (spacing > 0: rfpt_step_timed_n with it); x: q, dq, ddq, q_nom, dq_nom, ddq_nom,
 * n each; u: n outputs; returns the fault, the diagnostics of each joint into diag (n x 9, the
 * order of rfpt_diag_t) when not NULL */
int rfpt_host_step(void *state, double spacing, const double *x, double *u, double *diag)
{
    rfpt_state_t *st = (rfpt_state_t *)state;
    const int n = joints_of(state);
    RFPT_REAL in[6][RFPT_MAX_JOINTS], out[RFPT_MAX_JOINTS];
    int i, j, fault;
    for (i = 0; i < 6; ++i)
        to_real(x + i * n, in[i], n);
    if (spacing > 0.0)
        fault = rfpt_step_timed_n(armed(state), st, (RFPT_REAL)spacing, in[0], in[1], in[2],
                                  in[3], in[4], in[5], out);
    else
        fault = rfpt_step_n(armed(state), st, in[0], in[1], in[2], in[3], in[4], in[5], out);
    for (j = 0; j < n; ++j) {
        u[j] = (double)out[j];
        if (diag != NULL) {
            const rfpt_diag_t *d = &st->core.joint[j].diag;
            double *r = diag + 9 * j;
            r[0] = d->q_used;
            r[1] = d->dq_raw;
            r[2] = d->dq_used;
            r[3] = d->ddq_raw;
            r[4] = d->ddq_real_used;
            r[5] = d->ddq_des;
            r[6] = d->ddq_def;
            r[7] = d->ddq_def_used;
            r[8] = d->fault;
        }
    }
    return fault;
}

/* one cycle of the one-axis API (rfpt_step; spacing > 0: rfpt_step_timed) */
double rfpt_host_step1(void *state, double spacing, double q, double dq, double ddq,
                       double q_nom, double dq_nom, double ddq_nom)
{
    rfpt_state_t *st = (rfpt_state_t *)state;
    if (spacing > 0.0)
        return rfpt_step_timed(armed(state), st, (RFPT_REAL)spacing, (RFPT_REAL)q,
                               (RFPT_REAL)dq, (RFPT_REAL)ddq, (RFPT_REAL)q_nom,
                               (RFPT_REAL)dq_nom, (RFPT_REAL)ddq_nom);
    return rfpt_step(armed(state), st, (RFPT_REAL)q, (RFPT_REAL)dq, (RFPT_REAL)ddq,
                     (RFPT_REAL)q_nom, (RFPT_REAL)dq_nom, (RFPT_REAL)ddq_nom);
}

void rfpt_host_applied(void *state, const double *u_applied)
{
    RFPT_REAL u[RFPT_MAX_JOINTS];
    to_real(u_applied, u, joints_of(state));
    rfpt_applied_n(armed(state), (rfpt_state_t *)state, u);
}

/* rfpt_start_from_n; x: u_now, q, dq, ddq, q_nom, dq_nom, ddq_nom, u_prev, n each (u_prev
 * NaN: unknown) */
int rfpt_host_start_from(void *state, const double *x)
{
    const int n = joints_of(state);
    RFPT_REAL in[8][RFPT_MAX_JOINTS];
    int i;
    for (i = 0; i < 8; ++i)
        to_real(x + i * n, in[i], n);
    return rfpt_start_from_n(armed(state), (rfpt_state_t *)state, in[0], in[1], in[2], in[3],
                             in[4], in[5], in[6], in[7]);
}

/* rfpt_set_params onto a block (kept by the caller while the state runs on it) */
int rfpt_host_set_params(void *state, const void *block)
{
    return rfpt_set_params((rfpt_state_t *)state, (const rfpt_params_t *)block);
}
