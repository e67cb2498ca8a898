/*
 * fuzz.c - random parameter blocks and measurement sequences through the C library, built with
 * -fsanitize=address,undefined by tests/test_firmware_safety.py (test_c_sanitizer_*).
 *
 * usage: fuzz SEED N_BLOCKS CYCLES
 *
 * Each block starts valid (random variant, order, K_c, A_c, dt, filters, model, gains, guards),
 * then half of them get one field set to a value rfpt_params_check must reject (among them the
 * gains the Python RFPTConfig cannot produce: gains[order-1] = 0, a negative or NaN gain; an
 * order above RFPT_MAX_ORDER; compartment coefficients of an extreme tau); that block's status
 * must name that field. rfpt_compartment_coefficients of extreme tau (1e-320 .. 1e300 s) must
 * return an error, or finite coefficients that pass the check. Every block goes through
 * rfpt_init and CYCLES cycles of rfpt_step with random samples (smooth motion, NaN, +-inf,
 * 1e300, jumps) and, half-way, rfpt_set_params with another random block; a quarter of the way,
 * rfpt_start_from_prev with random arguments (a bumpless switch), and rfpt_applied with a
 * random applied input every fifth cycle. Checked: the output is always finite; a rejected
 * block is never run (fault RFPT_FAULT_INVALID_PARAMETERS, output 0); rfpt_start_from_prev
 * returns RFPT_OK (and the state's output is u_now), RFPT_ERR_NOT_ARMED or RFPT_ERR_INPUT.  The
 * sanitizers report any out-of-bounds access or undefined behaviour and abort.
 *
 * Built with -DRFPT_FUZZ_UNCHECKED the driver arms every block without the check (what
 * rfpt_step did before rfpt_params_check existed): the sanitizers must then report.
 * Prints "fuzz: N blocks (A accepted, R rejected), C cycles" and exits 0 when all is well.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "params_util.h"
#include "rfpt.h"

static uint64_t rng_state;

static uint64_t next_u64(void)
{
    /* xorshift64* */
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 2685821657736338717ull;
}

static double uniform(void) { return (double)(next_u64() >> 11) * (1.0 / 9007199254740992.0); }

static int below(int n) { return (int)(next_u64() % (uint64_t)n); }

static double log_uniform(double lo, double hi) { return lo * pow(hi / lo, uniform()); }

static const double bad_reals[] = {NAN, INFINITY, -INFINITY, 0.0, -1.0, -1e300};

static double bad_real(void) { return bad_reals[below(6)]; }

static const double bad_b_c[] = {NAN, INFINITY, 0.0, 0.5, -2.0};

static const int32_t bad_ints[] = {-1, 2, 3, 7, 1000, INT32_MIN, INT32_MAX, -1000000};

static void random_guards(rfpt_guards_t *g)
{
    util_guards_off(g);
    if (below(2))
        g->max_jump = (RFPT_REAL)log_uniform(1e-4, 10.0);
    if (below(2))
        g->max_deformation = (RFPT_REAL)log_uniform(1.0, 1e6);
    if (below(2))
        g->growth_floor = (RFPT_REAL)log_uniform(1.0, 1e6);
    g->growth_cycles = 1 + below(10);
    if (below(2))
        g->max_error = (RFPT_REAL)log_uniform(1e-3, 10.0);
    if (below(2))
        g->u_limit = (RFPT_REAL)log_uniform(1.0, 1e4);
    g->max_saturated_cycles = 1 + below(20);
    g->rearm_cycles = below(3) ? below(30) : 0;
}

static void random_valid(rfpt_params_t *p)
{
    int i;
    RFPT_REAL dt = (RFPT_REAL)log_uniform(1e-4, 1e-2);
    memset(p, 0, sizeof *p);
    p->variant = below(3);
    p->order = 1 + below(RFPT_MAX_ORDER);
    p->k_c = (RFPT_REAL)log_uniform(10.0, 1e7);
    p->b_c = below(2) ? RFPT_C(1.0) : RFPT_C(-1.0);
    p->a_c = (RFPT_REAL)(log_uniform(0.01, 2.0) / (double)p->k_c);
    p->dt = dt;
    p->filter_position = below(2);
    p->filter_velocity = below(2);
    p->derivatives = below(2);
    p->model_kind = below(2);
    for (i = 0; i < RFPT_MAX_MODEL_PARAMS; ++i)
        p->model[i] = (RFPT_REAL)(uniform() * 200.0 - 100.0);
    util_gains((RFPT_REAL)log_uniform(1.0, 50.0), p->order, p->gains);
    rfpt_compartment_coefficients((RFPT_REAL)(dt * log_uniform(0.5, 20.0)), dt, &p->filter_qv);
    rfpt_compartment_coefficients((RFPT_REAL)(dt * log_uniform(0.5, 20.0)), dt, &p->filter_acc);
    p->adaptive = below(5) ? 1 : 0;
    random_guards(&p->guards);
    p->model_fn = NULL;
}

/* a time constant from 1e-320 s (1/tau overflows) to 1e300 s */
static RFPT_REAL extreme_tau(void)
{
    static const double taus[] = {1e-320, 4.9e-324, 1e-310, 1e-300, 1e-200, 1e300, 1e-40};
    return (RFPT_REAL)taus[below(7)];
}

/* rfpt_compartment_coefficients: an error (c untouched) or coefficients rfpt_params_check
 * takes; returns 1 when that holds */
static int coefficients_checked(RFPT_REAL tau, RFPT_REAL dt)
{
    rfpt_params_t q;
    rfpt_compartment_t before;
    util_vdp_params(&q);
    q.dt = dt;
    before = q.filter_qv;
    if (rfpt_compartment_coefficients(tau, dt, &q.filter_qv) != 0)
        return memcmp(&before, &q.filter_qv, sizeof before) == 0;
    return rfpt_params_check(&q) == RFPT_OK;
}

/* one field made invalid; returns the status rfpt_params_check must give */
static int mutate(rfpt_params_t *p)
{
    switch (below(16)) {
    case 0: p->variant = bad_ints[2 + below(6)]; return RFPT_ERR_VARIANT;
    case 1: p->order = below(2) ? RFPT_MAX_ORDER + 1 + below(1000) : -below(1000);
        return RFPT_ERR_ORDER;
    case 2: p->k_c = (RFPT_REAL)bad_real(); return RFPT_ERR_K_C;
    case 3: p->b_c = (RFPT_REAL)bad_b_c[below(5)]; return RFPT_ERR_B_C;
    case 4: p->a_c = (RFPT_REAL)bad_real(); return RFPT_ERR_A_C;
    case 5: p->dt = (RFPT_REAL)bad_real(); return RFPT_ERR_DT;
    case 6: p->filter_velocity = below(2) ? 2 : -1; return RFPT_ERR_FLAG;
    case 7: p->derivatives = below(2) ? 2 : INT32_MIN; return RFPT_ERR_DERIVATIVES;
    case 8: p->model_kind = below(2) ? 2 : -1; return RFPT_ERR_MODEL;
    case 9: p->gains[below(RFPT_MAX_ORDER)] = below(2) ? (RFPT_REAL)NAN : (RFPT_REAL)INFINITY;
        return RFPT_ERR_GAINS;
    case 13: /* the highest gain zero: Lambda^n underflowed, or a hand-made block */
        p->gains[p->order - 1] = below(2) ? RFPT_C(0.0) : -RFPT_C(0.0);
        return RFPT_ERR_GAINS;
    case 14: /* a negative gain of the order (Lambda > 0 gives none) */
        p->gains[below(p->order)] = -(RFPT_REAL)log_uniform(1e-300, 1e6);
        return RFPT_ERR_GAINS;
    case 15: /* what the unchecked coefficients of tau = 1e-320 s were: 1/tau = inf, NaN */
        p->filter_qv.inv_tau = (RFPT_REAL)INFINITY;
        p->filter_qv.phi10 = (RFPT_REAL)NAN;
        return RFPT_ERR_COEFFICIENTS;
    case 10: p->filter_acc.inv_tau = below(2) ? RFPT_C(0.0) : (RFPT_REAL)NAN;
        return RFPT_ERR_COEFFICIENTS;
    case 11: p->guards.max_jump = below(2) ? (RFPT_REAL)NAN : RFPT_C(0.0); return RFPT_ERR_GUARDS;
    default: p->guards.growth_cycles = below(2) ? 0 : INT32_MIN; return RFPT_ERR_GUARDS;
    }
}

static RFPT_REAL random_sample(RFPT_REAL smooth)
{
    int r = below(40);
    if (r == 0)
        return (RFPT_REAL)NAN;
    if (r == 1)
        return (RFPT_REAL)(below(2) ? INFINITY : -INFINITY);
    if (r == 2)
        return (RFPT_REAL)(below(2) ? 1e300 : -1e300);
    if (r == 3)
        return smooth + (RFPT_REAL)(uniform() * 20.0 - 10.0);
    return smooth + (RFPT_REAL)((uniform() - 0.5) * 1e-3);
}

static int fail(const char *what, long block)
{
    fprintf(stderr, "fuzz: block %ld: %s\n", block, what);
    return 1;
}

int main(int argc, char **argv)
{
    long n_blocks, b, accepted = 0, rejected = 0, cycles = 0;
    int n_cycles;
    if (argc != 4) {
        fprintf(stderr, "usage: fuzz SEED N_BLOCKS CYCLES\n");
        return 2;
    }
    rng_state = (uint64_t)strtoull(argv[1], NULL, 10) * 0x9E3779B97F4A7C15ull + 1u;
    n_blocks = strtol(argv[2], NULL, 10);
    n_cycles = (int)strtol(argv[3], NULL, 10);
    /* blocks and state on the heap, each its own allocation: an overrun is a report */
    for (b = 0; b < n_blocks; ++b) {
        rfpt_params_t *p = malloc(sizeof *p), *q = malloc(sizeof *q), *cur;
        rfpt_state_t *s = malloc(sizeof *s);
        int expect = RFPT_OK, rc, k;
        RFPT_REAL t = RFPT_C(0.0);
        if (!p || !q || !s)
            return 2;
        random_valid(p);
        if (below(2))
            expect = mutate(p);
        if (!coefficients_checked(extreme_tau(), p->dt > RFPT_C(0.0) ? p->dt : RFPT_C(1e-3)))
            return fail("rfpt_compartment_coefficients accepted non-finite coefficients", b);
        rc = rfpt_params_check(p);
        if (rc != expect)
            return fail("rfpt_params_check gave an unexpected status", b);
        if (rfpt_init(s, p) != rc)
            return fail("rfpt_init disagrees with rfpt_params_check", b);
#ifdef RFPT_FUZZ_UNCHECKED
        s->armed = p; /* what rfpt_step did before the check: trust any block */
#endif
        rc == RFPT_OK ? ++accepted : ++rejected;
        random_valid(q);
        if (below(2))
            (void)mutate(q);
        cur = p;
        for (k = 0; k < n_cycles; ++k) {
            RFPT_REAL qn = (RFPT_REAL)sin((double)t), u;
            if (k == n_cycles / 2 && rfpt_set_params(s, q) == RFPT_OK)
                cur = q;
            if (k == n_cycles / 4) { /* a bumpless switch from another controller */
                RFPT_REAL u_now = random_sample(RFPT_C(0.0));
                int sr = rfpt_start_from_prev(cur, s, u_now, random_sample(RFPT_C(0.0)),
                                              random_sample(qn), random_sample(RFPT_C(0.0)),
                                              random_sample(RFPT_C(0.0)), qn,
                                              (RFPT_REAL)cos((double)t), -qn);
                if (!(sr == RFPT_ERR_NOT_ARMED || sr == RFPT_ERR_INPUT
                      || (sr == RFPT_OK && s->core.u_last == u_now)))
                    return fail("rfpt_start_from_prev gave an unexpected status", b);
                ++cycles;
                t += RFPT_C(0.01);
                continue;
            }
            u = rfpt_step(cur, s, random_sample(qn), random_sample(RFPT_C(0.0)),
                          random_sample(RFPT_C(0.0)), qn, (RFPT_REAL)cos((double)t),
                          -qn);
            if (k % 5 == 4)
                rfpt_applied(cur, s, u + random_sample(RFPT_C(0.0)));
            ++cycles;
            if (!isfinite(u))
                return fail("rfpt_step returned a non-finite output", b);
#ifndef RFPT_FUZZ_UNCHECKED
            if (s->armed == NULL && !(u == RFPT_C(0.0)
                                      && s->diag.fault == RFPT_FAULT_INVALID_PARAMETERS))
                return fail("a rejected block was run", b);
#endif
            t += RFPT_C(0.01);
        }
        free(p);
        free(q);
        free(s);
    }
    printf("fuzz: %ld blocks (%ld accepted, %ld rejected), %ld cycles\n", n_blocks, accepted,
           rejected, cycles);
    return 0;
}
