/*
 * main.c - golden-vector replay on the emulated Cortex-M7 (QEMU mps2-an500, semihosting), for
 * one axis and for n joints (one program, the vectors' magic word says which).
 *
 * One axis (rfpt.export._golden, magic "RFPT"): runs the controller, compiled with the
 * scenario's rfpt_config.h, over every cycle of vectors.bin (the Python run's inputs) and
 * compares each output with Python's: the error relative to the full scale of the run
 * (docs/firmware.md) must stay within the tolerance of the build's precision, and the PWM duty
 * of eq. 34 must be equal (double) or within the float tolerance in counts.  Version 3 vectors
 * name the call of each cycle (rfpt_step, rfpt_step_timed, rfpt_start_from,
 * rfpt_start_from_prev, then rfpt_applied, rfpt_init where a new instance starts;
 * golden_row.h, shared with the host replay): the line then counts the calls made, and the
 * mismatches per call.  Prints one line; exits 0 only if every cycle matched.
 *
 * n joints (rfpt.export._robot_golden, magic 4835): runs of packed parameter blocks (unpacked with
 * rfpt_params_unpack, built with -DRFPT_MAX_JOINTS >= their joint count; a block of model kind
 * RFPT_MODEL_USER takes the header's model hook, e.g. rfpt_rnea_model on the rigid-body table
 * in the block's vector_model, the header's checked once with rfpt_rnea_table_check) and their
 * cycles;
 * rfpt_step_n on every cycle.  Prints one line per run (cycles whose outputs and fault code
 * equal Python's bit for bit, the first that does not, the largest output error relative to
 * the run's full scale, the deepest stack of rfpt_step_n) and a summary; exits 0 if every
 * cycle is bit-equal, or if -DRFPT_JOINTS_TOLERANCE=x is given and every error is within x and
 * every fault code equal, else 1.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "golden_row.h"
#include "rfpt.h"
#include "rfpt_config.h"
#include "semihost.h"

#ifndef RFPT_SCENARIO_LABEL
#define RFPT_SCENARIO_LABEL "scenario"
#endif

extern const double golden_vectors[];

/* header words of vectors.bin (rfpt.export._golden.save_golden) */
enum { H_MAGIC, H_VERSION, H_N, H_COLS, H_HAS_DRIVE, H_PWM_MAX, H_POLARITY, H_TOL_DOUBLE,
       H_TOL_FLOAT, H_PWM_TOL_FLOAT, H_FULL_SCALE, H_WORDS = 16 };

static const rfpt_params_t params = RFPT_CONFIG_INIT;

static char *put_str(char *p, const char *s)
{
    while (*s)
        *p++ = *s++;
    return p;
}

static char *put_uint(char *p, unsigned long v)
{
    char tmp[12];
    int n = 0;
    do {
        tmp[n++] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v);
    while (n)
        *p++ = tmp[--n];
    return p;
}

/* x >= 0 in scientific notation with 3 significant digits, e.g. 4.73e-03 */
static char *put_sci(char *p, double x)
{
    int e = 0;
    unsigned long m;
    if (!(x == x))
        return put_str(p, "nan");
    if (x > 1e300)
        return put_str(p, "inf");
    if (x == 0.0)
        return put_str(p, "0");
    while (x >= 10.0) {
        x /= 10.0;
        ++e;
    }
    while (x < 1.0) {
        x *= 10.0;
        --e;
    }
    m = (unsigned long)(x * 100.0 + 0.5);
    if (m >= 1000u) {
        m /= 10u;
        ++e;
    }
    *p++ = (char)('0' + m / 100u);
    *p++ = '.';
    *p++ = (char)('0' + (m / 10u) % 10u);
    *p++ = (char)('0' + m % 10u);
    *p++ = 'e';
    *p++ = e < 0 ? '-' : '+';
    if (e < 0)
        e = -e;
    if (e < 10)
        *p++ = '0';
    return put_uint(p, (unsigned long)e);
}

typedef struct {
    unsigned long n, bad, first_bad;
    int with_calls;                     /* version 3 vectors: a call per cycle */
    unsigned long calls[GOLDEN_CALLS];  /* cycles per call (enum GOLDEN_CALL_*) */
    unsigned long bad_calls[GOLDEN_CALLS];
    unsigned long applied;              /* rfpt_applied calls */
    uint32_t stack_calls[GOLDEN_CALLS]; /* deepest stack [B] of each call (with calls) */
    uint32_t stack_applied;             /* ... of rfpt_applied */
    int bad_params; /* rfpt_init rejected the configuration */
    double max_err;
    uint32_t sp_in_replay; /* stack pointer in the replay loop, where rfpt_step is called */
} replay_result_t;

#define STACK_PAINT 0xC5C5C5C5u
#define STACK_WINDOW 4096u

static volatile uint32_t *stack_lo; /* bottom of the painted stack window (main) */
static uint32_t stack_words;        /* its length in words */

/* Deepest stack use [B] below sp since the window was last painted; paints it again (below
 * sp only: the caller's frame is above). */
__attribute__((always_inline)) static inline uint32_t
stack_depth_repaint(uint32_t sp)
{
    uint32_t i, depth = 0;
    for (i = 0; i < stack_words; ++i)
        if (stack_lo[i] != STACK_PAINT)
            break;
    if (i < stack_words && (uint32_t)(uintptr_t)&stack_lo[i] < sp)
        depth = sp - (uint32_t)(uintptr_t)&stack_lo[i];
    for (; i < stack_words && (uint32_t)(uintptr_t)&stack_lo[i] < sp; ++i)
        stack_lo[i] = STACK_PAINT;
    return depth;
}

__attribute__((noinline)) static void replay(const double *h, replay_result_t *r)
{
    const unsigned long n = (unsigned long)h[H_N];
    const unsigned long cols = (unsigned long)h[H_COLS];
    const double *row = h + H_WORDS;
    const int has_drive = h[H_HAS_DRIVE] != 0.0;
    const int32_t pwm_max = (int32_t)h[H_PWM_MAX];
    const int32_t polarity = (int32_t)h[H_POLARITY];
    const double full_scale = h[H_FULL_SCALE] > 0.0 ? h[H_FULL_SCALE] : 1.0;
#ifdef RFPT_USE_FLOAT
    const double tol = h[H_TOL_FLOAT];
    const int32_t pwm_tol = (int32_t)h[H_PWM_TOL_FLOAT];
#else
    const double tol = h[H_TOL_DOUBLE];
    const int32_t pwm_tol = 0;
#endif
    const int with_calls = h[H_VERSION] == 3.0 && cols >= G_COLUMNS_CALLS;
    rfpt_state_t s;
    unsigned long k;
    int i, armed = rfpt_init(&s, &params) == RFPT_OK;
    __asm volatile("mov %0, sp" : "=r"(r->sp_in_replay));
    r->n = n;
    r->bad = 0;
    r->first_bad = 0;
    r->max_err = 0.0;
    r->bad_params = !armed;
    r->with_calls = with_calls;
    r->applied = 0;
    r->stack_applied = 0;
    for (i = 0; i < GOLDEN_CALLS; ++i)
        r->calls[i] = r->bad_calls[i] = r->stack_calls[i] = 0;
    if (with_calls) /* each call's own depth: paint again after each (rfpt_init's use gone) */
        (void)stack_depth_repaint(r->sp_in_replay);
    for (k = 0; k < n; ++k, row += cols) {
        const int call = golden_row_call(row, with_calls);
        RFPT_REAL u = golden_row_run(&params, &s, row, with_calls);
        double err = fabs((double)u - row[G_U]) / full_scale;
        if (with_calls) {
            uint32_t d = stack_depth_repaint(r->sp_in_replay);
            if (d > r->stack_calls[call])
                r->stack_calls[call] = d;
        }
        int ok = err <= tol;
        if (!(err == err))
            err = INFINITY;
        if (err > r->max_err)
            r->max_err = err;
#ifndef RFPT_USE_FLOAT
        if (s.core.joint[0].diag.fault != (int32_t)row[G_FAULT]) /* the same fault code (double) */
            ok = 0;
#endif
        if (has_drive) {
            int32_t d = rfpt_pwm_signed(u, pwm_max, polarity) - (int32_t)row[G_PWM];
            if (d > pwm_tol || d < -pwm_tol)
                ok = 0;
        }
        ++r->calls[call];
        if (golden_row_apply(&params, &s, row, with_calls)) {
            uint32_t d = stack_depth_repaint(r->sp_in_replay);
            if (d > r->stack_applied)
                r->stack_applied = d;
            ++r->applied;
        }
        if (!ok) {
            ++r->bad_calls[call];
            if (r->bad++ == 0)
                r->first_bad = k;
        }
    }
}

/* ---- n joints (rfpt.export._robot_golden: runs of header, parameters, cycles; a 0 word ends) --- */

#define JOINTS_MAGIC 4835.0

static int same_bits(double a, double b)
{
    uint64_t x, y;
    memcpy(&x, &a, sizeof x);
    memcpy(&y, &b, sizeof y);
    return x == y;
}

static rfpt_params_t run_params; /* the run's block in the build's precision */
static rfpt_state_t run_state;

__attribute__((noinline)) static int replay_runs(const double *v)
{
    unsigned long runs = 0, cycles = 0, equal = 0;
    uint32_t stack_max = 0;
    double worst = 0.0;
    int faults_ok = 1;
    static char line[200];
    char *p;
    uint32_t sp;
    __asm volatile("mov %0, sp" : "=r"(sp));
    while (v[0] == JOINTS_MAGIC) {
        int n = (int)v[2], j, rc;
        unsigned long n_cycles = (unsigned long)v[3], k, run_equal = 0, first = n_cycles;
        size_t n_params = (size_t)v[4];
        const double *row = v + 8 + n_params, *r;
        double scale = 0.0, run_worst = 0.0;
        uint32_t run_stack = 0;
        rc = rfpt_params_unpack(&run_params, v + 8, n_params);
        if (rc == RFPT_OK && run_params.model_kind == RFPT_MODEL_USER) {
            /* the model hook is C only: the header's (a URDF robot's rfpt_rnea_model, which
             * reads the table from the run's own vector_model) */
            run_params.model_fn = params.model_fn;
            run_params.model_ctx = params.model_ctx;
        }
        if (rc == RFPT_OK)
            rc = rfpt_init(&run_state, &run_params);
        if (rc != RFPT_OK || n != run_params.n_joints) {
            p = put_str(line, RFPT_SCENARIO_LABEL ": run ");
            p = put_uint(p, runs);
            p = put_str(p, ": parameters refused, status ");
            p = put_uint(p, (unsigned long)rc);
            p = put_str(p, " (a build with -DRFPT_MAX_JOINTS >= the joints?)\n");
            *p = '\0';
            semihost_write0(line);
            return 2;
        }
        for (k = 0, r = row; k < n_cycles; ++k, r += 5 * n + 1)
            for (j = 0; j < n; ++j)
                if (fabs(r[4 * n + j]) > scale)
                    scale = fabs(r[4 * n + j]);
        (void)stack_depth_repaint(sp);
        for (k = 0; k < n_cycles; ++k, row += 5 * n + 1) {
            RFPT_REAL u[RFPT_MAX_JOINTS], in[4 * RFPT_MAX_JOINTS];
            int fault, ok;
            uint32_t d;
            for (j = 0; j < 4 * n; ++j)
                in[j] = (RFPT_REAL)row[j];
            fault = rfpt_step_n(&run_params, &run_state, in, NULL, NULL, in + n, in + 2 * n,
                                in + 3 * n, u);
            d = stack_depth_repaint(sp);
            if (d > run_stack)
                run_stack = d;
            ok = fault == (int)row[5 * n];
            faults_ok = faults_ok && ok;
            for (j = 0; j < n; ++j) {
                double err = fabs((double)u[j] - row[4 * n + j]) / (scale > 0.0 ? scale : 1.0);
                ok = ok && same_bits((double)u[j], row[4 * n + j]);
                if (!(err <= run_worst))
                    run_worst = err;
            }
            if (ok)
                ++run_equal;
            else if (first == n_cycles)
                first = k;
        }
        p = put_str(line, RFPT_SCENARIO_LABEL ": run ");
        p = put_uint(p, runs);
        p = put_str(p, " (");
        p = put_uint(p, (unsigned long)n);
        p = put_str(p, " joints): ");
        p = put_uint(p, run_equal);
        p = put_str(p, "/");
        p = put_uint(p, n_cycles);
        p = put_str(p, " cycles bit-equal");
        if (first < n_cycles) {
            p = put_str(p, ", first difference at cycle ");
            p = put_uint(p, first);
        }
        p = put_str(p, ", max relative error ");
        p = put_sci(p, run_worst);
        p = put_str(p, ", rfpt_step_n stack ");
        p = put_uint(p, run_stack);
        p = put_str(p, " B\n");
        *p = '\0';
        semihost_write0(line);
        cycles += n_cycles;
        equal += run_equal;
        if (!(run_worst <= worst))
            worst = run_worst;
        if (run_stack > stack_max)
            stack_max = run_stack;
        ++runs;
        v = row;
    }
    p = put_str(line, RFPT_SCENARIO_LABEL ": ");
    p = put_uint(p, equal);
    p = put_str(p, " of ");
    p = put_uint(p, cycles);
    p = put_str(p, " vectors bit-equal, max relative error ");
    p = put_sci(p, worst);
    p = put_str(p, ", rfpt_step_n stack ");
    p = put_uint(p, stack_max);
    p = put_str(p, " B (");
    p = put_uint(p, runs);
#ifdef RFPT_USE_FLOAT
    p = put_str(p, " runs, float, qemu mps2-an500 Cortex-M7)\n");
#else
    p = put_str(p, " runs, double, qemu mps2-an500 Cortex-M7)\n");
#endif
    *p = '\0';
    semihost_write0(line);
    if (equal == cycles)
        return 0;
#ifdef RFPT_JOINTS_TOLERANCE
    return (faults_ok && worst <= RFPT_JOINTS_TOLERANCE) ? 0 : 1;
#else
    (void)faults_ok;
    return 1;
#endif
}

static void paint_stack(void)
{
    volatile uint32_t *w;
    uint32_t sp, i;
    __asm volatile("mov %0, sp" : "=r"(sp));
    w = (volatile uint32_t *)(sp - STACK_WINDOW);
    for (i = 0; i < STACK_WINDOW / 4u - 16u; ++i)
        w[i] = STACK_PAINT;
    stack_lo = w;
    stack_words = STACK_WINDOW / 4u - 16u;
}

int main(void)
{
    static const char *const call_names[GOLDEN_CALLS] = {"rfpt_step", "rfpt_step_timed",
                                                          "rfpt_start_from",
                                                          "rfpt_start_from_prev"};
    static char line[480];
    replay_result_t r;
    volatile uint32_t *w;
    uint32_t sp, lowest = 0, i;
    char *p = line;

    if (golden_vectors[H_MAGIC] == JOINTS_MAGIC) { /* n-joint runs */
#ifdef RFPT_CONFIG_MODEL_TABLE_SIZE /* the model is the rigid-body table: check it once */
        if (rfpt_rnea_table_check(params.vector_model, RFPT_CONFIG_MODEL_TABLE_SIZE) !=
            RFPT_RNEA_OK) {
            semihost_write0(RFPT_SCENARIO_LABEL ": rfpt_rnea_table_check refused the table\n");
            return 2;
        }
#endif
        paint_stack();
        return replay_runs(golden_vectors);
    }
    if (golden_vectors[H_MAGIC] != 1380339796.0 ||
        !((golden_vectors[H_VERSION] == 2.0 && golden_vectors[H_COLS] >= G_COLUMNS) ||
          (golden_vectors[H_VERSION] == 3.0 && golden_vectors[H_COLS] >= G_COLUMNS_CALLS))) {
        semihost_write0("vectors.bin: bad magic, version or columns\n");
        return 2;
    }
    /* paint the stack below us, replay, and find how deep the replay wrote */
    __asm volatile("mov %0, sp" : "=r"(sp));
    w = (volatile uint32_t *)(sp - STACK_WINDOW);
    for (i = 0; i < STACK_WINDOW / 4u - 16u; ++i)
        w[i] = STACK_PAINT;
    stack_lo = w;
    stack_words = STACK_WINDOW / 4u - 16u;
    replay(golden_vectors, &r);
    for (i = 0; i < STACK_WINDOW / 4u - 16u; ++i)
        if (w[i] != STACK_PAINT) {
            lowest = (uint32_t)(uintptr_t)&w[i];
            break;
        }

    p = put_str(p, RFPT_SCENARIO_LABEL);
#ifdef RFPT_USE_FLOAT
    p = put_str(p, " float: ");
#else
    p = put_str(p, " double: ");
#endif
    if (r.bad_params) {
        semihost_write0("rfpt_init rejected the configuration (rfpt_params_check)\n");
        return 2;
    }
    if (r.bad == 0) {
        p = put_uint(p, r.n);
        p = put_str(p, " vectors matched, max relative error ");
    } else {
        p = put_str(p, "MISMATCH in ");
        p = put_uint(p, r.bad);
        p = put_str(p, " of ");
        p = put_uint(p, r.n);
        p = put_str(p, " vectors (first at cycle ");
        p = put_uint(p, r.first_bad);
        p = put_str(p, "), max relative error ");
    }
    p = put_sci(p, r.max_err);
    /* deepest write below the replay loop's frame: rfpt_step and everything it calls (with
     * calls: the deepest of the entry points the vectors call) */
    p = put_str(p, ", rfpt_step stack ");
    if (r.with_calls) { /* the deepest of the calls, each measured on its own */
        lowest = r.stack_applied;
        for (i = 0; i < GOLDEN_CALLS; ++i)
            if (r.stack_calls[i] > lowest)
                lowest = r.stack_calls[i];
        p = put_uint(p, lowest);
    } else {
        p = put_uint(p, lowest ? r.sp_in_replay - lowest : 0);
    }
    p = put_str(p, " B, ");
    if (r.with_calls) { /* "calls rfpt_step 2699 (0 bad, 376 B), ..., rfpt_applied 5398 (.. B), " */
        p = put_str(p, "calls ");
        for (i = 0; i < GOLDEN_CALLS; ++i) {
            p = put_str(p, call_names[i]);
            p = put_str(p, " ");
            p = put_uint(p, r.calls[i]);
            p = put_str(p, " (");
            p = put_uint(p, r.bad_calls[i]);
            p = put_str(p, " bad, ");
            p = put_uint(p, r.stack_calls[i]);
            p = put_str(p, " B), ");
        }
        p = put_str(p, "rfpt_applied ");
        p = put_uint(p, r.applied);
        p = put_str(p, " (");
        p = put_uint(p, r.stack_applied);
        p = put_str(p, " B), ");
    }
    p = put_str(p, "config ");
    p = put_str(p, RFPT_CONFIG_FINGERPRINT);
    p = put_str(p, "\n");
    *p = '\0';
    semihost_write0(line);
    return r.bad == 0 ? 0 : 1;
}
