/*
 * fuzz.c - random parameter blocks and measurement sequences through the C library, built with
 * -fsanitize=address,undefined (and -DRFPT_MAX_JOINTS=4 -DRFPT_MAX_DELAY_SAMPLES=16) by
 * tests/test_firmware_safety.py (test_c_sanitizer_*).
 *
 * usage: fuzz SEED N_BLOCKS CYCLES
 *
 * Each block starts valid: a random joint count 1..RFPT_MAX_JOINTS, variant (lowpass_delay with
 * a random delay line among them), order, deformation (componentwise or projection), sigmoid,
 * K_c, A_c, dt, filters, model (built-in per joint, the closed-form arm on two joints, a vector
 * model hook, none), gains, anti-windup and guards, per joint.  Half of them then get one field
 * set to a value rfpt_params_check must reject (among them what the Python RFPTConfig cannot
 * produce: gains[order-1] = 0, a negative or NaN gain, an order of 6 or 40, 0 joints or more
 * than RFPT_MAX_JOINTS, compartment coefficients of an extreme tau, a delay beyond the build's
 * lines, the arm on another joint count, a model hook missing); that block's status must name
 * that field.  rfpt_compartment_coefficients of extreme tau (1e-320 .. 1e300 s) must return an
 * error, or finite coefficients that pass the check.  Every block goes through rfpt_init and
 * CYCLES cycles of rfpt_step_n (a quarter of the blocks: rfpt_step_timed_n with random
 * spacings) with random samples (smooth motion, NaN, +-inf, 1e300, jumps) and, half-way,
 * rfpt_set_params with another random block (another joint count among them); a quarter of the
 * way, rfpt_start_from_n with random arguments (a bumpless switch), and rfpt_applied_n with
 * random applied inputs every fifth cycle.  Each block also goes through rfpt_params_pack and
 * rfpt_params_unpack (equal again) and an unpack of a random array.  Checked: the outputs are
 * always finite; a rejected block is never run (fault RFPT_FAULT_INVALID_PARAMETERS, outputs
 * 0); rfpt_start_from_n returns RFPT_OK (and the state's outputs are u_now), RFPT_ERR_NOT_ARMED
 * or RFPT_ERR_INPUT.  The sanitizers report any out-of-bounds access or undefined behaviour and
 * abort.
 *
 * Built with -DRFPT_FUZZ_UNCHECKED the driver arms every block without the check (what the
 * step did before rfpt_params_check existed): the sanitizers must then report.
 * Prints "fuzz: N blocks (A accepted, R rejected), C cycles, J joints max" and exits 0 when all
 * is well.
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

/* a vector model hook: an affine model per joint, u_j = p[0] (1 + 0.1 j) ddq_j + p[1] dq_j */
static void hook(const RFPT_REAL *p, int n, const RFPT_REAL *ddq, const RFPT_REAL *dq,
                 const RFPT_REAL *q, RFPT_REAL *u, void *ctx)
{
    int j;
    (void)q;
    (void)ctx;
    for (j = 0; j < n; ++j)
        u[j] = p[0] * (RFPT_C(1.0) + RFPT_C(0.1) * (RFPT_REAL)j) * ddq[j] + p[1] * dq[j];
}

static void random_guards(rfpt_params_t *p)
{
    int j;
    util_guards_off(p);
    if (below(2))
        p->guards.growth_floor = (RFPT_REAL)log_uniform(1.0, 1e6);
    p->guards.growth_cycles = 1 + below(10);
    p->guards.max_saturated_cycles = 1 + below(20);
    p->guards.rearm_cycles = below(3) ? below(30) : 0;
    for (j = 0; j < p->n_joints; ++j) {
        rfpt_joint_guards_t *g = &p->joint[j].guards;
        if (below(2))
            g->max_jump = (RFPT_REAL)log_uniform(1e-4, 10.0);
        if (below(2))
            g->max_deformation = (RFPT_REAL)log_uniform(1.0, 1e6);
        if (below(2))
            g->max_error = (RFPT_REAL)log_uniform(1e-3, 10.0);
        if (below(2))
            g->u_limit = (RFPT_REAL)log_uniform(1.0, 1e4);
    }
}

static void random_valid(rfpt_params_t *p)
{
    int i, j, n = 1 + below(RFPT_MAX_JOINTS), r;
    RFPT_REAL dt = (RFPT_REAL)log_uniform(1e-4, 1e-2);
    util_vdp_params_n(p, n);
    p->variant = below(4);
    p->delay = below(RFPT_MAX_DELAY_SAMPLES + 1);
    p->order = 1 + below(RFPT_MAX_ORDER);
    p->deformation = below(2);
    p->sigmoid = below(2);
    p->k_c = (RFPT_REAL)log_uniform(10.0, 1e7);
    p->b_c = below(2) ? RFPT_C(1.0) : RFPT_C(-1.0);
    p->a_c = (RFPT_REAL)(log_uniform(0.01, 2.0) / (double)p->k_c);
    p->h_limit = (RFPT_REAL)log_uniform(1e-12, 1.0);
    p->dt = dt;
    p->filter_position = below(2);
    p->filter_velocity = below(2);
    p->derivatives = below(2);
    p->adaptive = below(5) ? 1 : 0;
    p->anti_windup = below(2);
    for (j = 0; j < n; ++j) {
        rfpt_joint_params_t *jp = &p->joint[j];
        jp->model_kind = below(2);
        for (i = 0; i < RFPT_MAX_MODEL_PARAMS; ++i)
            jp->model[i] = (RFPT_REAL)(uniform() * 200.0 - 100.0);
        util_gains((RFPT_REAL)log_uniform(1.0, 50.0), p->order, jp->gains);
        rfpt_compartment_coefficients((RFPT_REAL)(dt * log_uniform(0.5, 20.0)), dt,
                                      &jp->filter_qv);
        rfpt_compartment_coefficients((RFPT_REAL)(dt * log_uniform(0.5, 20.0)), dt,
                                      &jp->filter_acc);
        util_lowpass((RFPT_REAL)(dt * log_uniform(0.5, 20.0)), dt, &jp->lowpass_qv);
        util_lowpass((RFPT_REAL)(dt * log_uniform(0.5, 20.0)), dt, &jp->lowpass_acc);
    }
    r = below(8);
    if (r == 0 && n == 2) { /* the closed-form arm (random lumped parameters) */
        p->model_kind = RFPT_MODEL_ARM2;
        p->model_size = 5;
        for (i = 0; i < 5; ++i)
            p->vector_model[i] = (RFPT_REAL)log_uniform(0.05, 3.0);
    } else if (r == 1) { /* the vector model hook */
        p->model_kind = RFPT_MODEL_USER;
        p->model_size = 2;
        p->vector_model[0] = (RFPT_REAL)log_uniform(0.1, 10.0);
        p->vector_model[1] = (RFPT_REAL)(uniform() * 4.0 - 2.0);
        p->model_fn = hook;
    } else if (r == 2) {
        p->model_kind = RFPT_MODEL_NONE;
    }
    random_guards(p);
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
    before = q.joint[0].filter_qv;
    if (rfpt_compartment_coefficients(tau, dt, &q.joint[0].filter_qv) != 0)
        return memcmp(&before, &q.joint[0].filter_qv, sizeof before) == 0;
    return rfpt_params_check(&q) == RFPT_OK;
}

/* one field made invalid; returns the status rfpt_params_check must give */
static int mutate(rfpt_params_t *p)
{
    rfpt_joint_params_t *jp = &p->joint[below(p->n_joints)];
    switch (below(26)) {
    case 0: p->variant = bad_ints[3 + below(5)]; return RFPT_ERR_VARIANT;
    case 1: { /* the orders: 6 and 40, and others out of range */
        static const int32_t orders[] = {6, 40, 0, -1, 1000, INT32_MAX, INT32_MIN};
        p->order = orders[below(7)];
        return RFPT_ERR_ORDER;
    }
    case 2: p->k_c = (RFPT_REAL)bad_real(); return RFPT_ERR_K_C;
    case 3: p->b_c = (RFPT_REAL)bad_b_c[below(5)]; return RFPT_ERR_B_C;
    case 4: p->a_c = (RFPT_REAL)bad_real(); return RFPT_ERR_A_C;
    case 5: p->dt = (RFPT_REAL)bad_real(); return RFPT_ERR_DT;
    case 6: p->filter_velocity = below(2) ? 2 : -1; return RFPT_ERR_FLAG;
    case 7: p->derivatives = below(2) ? 2 : INT32_MIN; return RFPT_ERR_DERIVATIVES;
    case 8: /* a joint's built-in model kind unknown */
        p->model_kind = RFPT_MODEL_JOINTS;
        p->model_size = 0;
        jp->model_kind = below(2) ? 2 : -1;
        return RFPT_ERR_MODEL;
    case 9: jp->gains[below(RFPT_MAX_ORDER)] = below(2) ? (RFPT_REAL)NAN : (RFPT_REAL)INFINITY;
        return RFPT_ERR_GAINS;
    case 10: jp->filter_acc.inv_tau = below(2) ? RFPT_C(0.0) : (RFPT_REAL)NAN;
        return RFPT_ERR_COEFFICIENTS;
    case 11: jp->guards.max_jump = below(2) ? (RFPT_REAL)NAN : RFPT_C(0.0);
        return RFPT_ERR_GUARDS;
    case 12: p->guards.growth_cycles = below(2) ? 0 : INT32_MIN; return RFPT_ERR_GUARDS;
    case 13: /* the highest gain zero: Lambda^n underflowed, or a hand-made block */
        jp->gains[p->order - 1] = below(2) ? RFPT_C(0.0) : -RFPT_C(0.0);
        return RFPT_ERR_GAINS;
    case 14: /* a negative gain of the order (Lambda > 0 gives none) */
        jp->gains[below(p->order)] = -(RFPT_REAL)log_uniform(1e-300, 1e6);
        return RFPT_ERR_GAINS;
    case 15: /* what the unchecked coefficients of tau = 1e-320 s were: 1/tau = inf, NaN */
        jp->filter_qv.inv_tau = (RFPT_REAL)INFINITY;
        jp->filter_qv.phi10 = (RFPT_REAL)NAN;
        return RFPT_ERR_COEFFICIENTS;
    case 16: { /* the joint counts: 0, more than RFPT_MAX_JOINTS */
        static const int32_t counts[] = {0, RFPT_MAX_JOINTS + 1, -1, 64, 1000, INT32_MIN};
        p->n_joints = counts[below(6)];
        return RFPT_ERR_JOINTS;
    }
    case 17: p->deformation = below(2) ? 2 : -1; return RFPT_ERR_DEFORMATION;
    case 18: p->h_limit = (RFPT_REAL)bad_real(); return RFPT_ERR_DEFORMATION;
    case 19: /* a delay line longer than the build's (or negative) */
        p->variant = RFPT_VARIANT_LOWPASS_DELAY;
        p->delay = below(2) ? RFPT_MAX_DELAY_SAMPLES + 1 + below(100) : -1 - below(100);
        return RFPT_ERR_DELAY;
    case 20: /* the arm on another joint count, or with another parameter count */
        p->model_kind = RFPT_MODEL_ARM2;
        p->model_size = p->n_joints == 2 ? 4 : 5;
        return RFPT_ERR_MODEL;
    case 21: /* the hook missing, a Python model, an unknown kind, a model size out of range */
        switch (below(4)) {
        case 0: p->model_kind = RFPT_MODEL_USER; p->model_fn = NULL; break;
        case 1: p->model_kind = RFPT_MODEL_PYTHON; break;
        case 2: p->model_kind = bad_ints[3 + below(5)]; break;
        default: p->model_size = below(2) ? -1 : RFPT_MAX_MODEL_SIZE + 1; break;
        }
        return RFPT_ERR_MODEL;
    case 22: p->vector_model[0] = (RFPT_REAL)NAN; p->model_size = 1 + below(RFPT_MAX_MODEL_SIZE);
        p->model_kind = RFPT_MODEL_NONE;
        return RFPT_ERR_COEFFICIENTS;
    case 23: jp->lowpass_qv.gamma = (RFPT_REAL)INFINITY; return RFPT_ERR_COEFFICIENTS;
    case 24: p->struct_size = below(2) ? 0 : p->struct_size + 8; return RFPT_ERR_LAYOUT;
    default: p->sigmoid = below(2) ? 2 : INT32_MAX; return RFPT_ERR_DEFORMATION;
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

/* pack and unpack a block: equal again; and an unpack of a random array refused or checked */
static int pack_round_trip(const rfpt_params_t *p)
{
    static double v[RFPT_MAX_PACKED], w[RFPT_MAX_PACKED];
    rfpt_params_t q;
    size_t n = rfpt_params_pack(p, v, RFPT_MAX_PACKED), i;
    if (p->n_joints < 1 || p->n_joints > RFPT_MAX_JOINTS || p->model_size < 0
        || p->model_size > RFPT_MAX_MODEL_SIZE)
        return n == 0;
    if (n != (size_t)RFPT_N_PACKED(p->n_joints, p->model_size))
        return 0;
    if (rfpt_params_unpack(&q, v, n) != RFPT_OK)
        return 0; /* (the integer fields of a block are whole numbers) */
    if (rfpt_params_pack(&q, w, RFPT_MAX_PACKED) != n)
        return 0;
    for (i = 0; i < n; ++i) /* the same values (NaN where there was NaN) */
        if (!(v[i] == w[i] || (v[i] != v[i] && w[i] != w[i])))
            return 0;
    for (i = 0; i < n; ++i) /* random entries, random length: refused, or any status */
        v[i] = below(3) ? v[i] : (below(2) ? bad_real() : uniform() * 100.0);
    if (rfpt_params_unpack(&q, v, (size_t)below((int)n + 2)) == RFPT_OK)
        (void)rfpt_params_check(&q);
    return 1;
}

int main(int argc, char **argv)
{
    long n_blocks, b, accepted = 0, rejected = 0, cycles = 0;
    int n_cycles, max_joints = 0;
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
        int expect = RFPT_OK, rc, k, j, n, timed;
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
        if (!pack_round_trip(p))
            return fail("rfpt_params_pack/unpack do not round-trip", b);
#ifdef RFPT_FUZZ_UNCHECKED
        s->armed = p; /* what the step did before the check: trust any block */
#endif
        if (rc == RFPT_OK) {
            ++accepted;
            if (p->n_joints > max_joints)
                max_joints = p->n_joints;
        } else {
            ++rejected;
        }
        random_valid(q);
        if (below(2))
            (void)mutate(q);
        cur = p;
        timed = below(4) == 0;
        /* the outputs checked: as many joints as the block says (at most the build's) */
        n = p->n_joints < 0 ? 0 : p->n_joints > RFPT_MAX_JOINTS ? RFPT_MAX_JOINTS : p->n_joints;
        for (k = 0; k < n_cycles; ++k) {
            RFPT_REAL qm[RFPT_MAX_JOINTS], dq[RFPT_MAX_JOINTS], ddq[RFPT_MAX_JOINTS];
            RFPT_REAL qn[RFPT_MAX_JOINTS], dqn[RFPT_MAX_JOINTS], ddqn[RFPT_MAX_JOINTS];
            RFPT_REAL u[RFPT_MAX_JOINTS], ua[RFPT_MAX_JOINTS];
            for (j = 0; j < RFPT_MAX_JOINTS; ++j) {
                RFPT_REAL phase = (RFPT_REAL)j * RFPT_C(0.3);
                qn[j] = (RFPT_REAL)sin((double)(t + phase));
                dqn[j] = (RFPT_REAL)cos((double)(t + phase));
                ddqn[j] = -qn[j];
                qm[j] = random_sample(qn[j]);
                dq[j] = random_sample(RFPT_C(0.0));
                ddq[j] = random_sample(RFPT_C(0.0));
                u[j] = (RFPT_REAL)NAN;
            }
            if (k == n_cycles / 2 && rfpt_set_params(s, q) == RFPT_OK) {
                cur = q;
                n = q->n_joints;
            }
            if (k == n_cycles / 4) { /* a bumpless switch from another controller */
                RFPT_REAL u_now[RFPT_MAX_JOINTS], u_prev[RFPT_MAX_JOINTS];
                int sr, same = 1;
                for (j = 0; j < RFPT_MAX_JOINTS; ++j) {
                    u_now[j] = random_sample(RFPT_C(0.0));
                    u_prev[j] = random_sample(RFPT_C(0.0));
                }
                sr = rfpt_start_from_n(cur, s, u_now, qm, dq, ddq, qn, dqn, ddqn,
                                       below(4) ? u_prev : NULL);
                for (j = 0; j < n && sr == RFPT_OK; ++j)
                    same = same && s->core.joint[j].u_last == u_now[j];
                if (!(sr == RFPT_ERR_NOT_ARMED || sr == RFPT_ERR_INPUT
                      || (sr == RFPT_OK && same)))
                    return fail("rfpt_start_from_n gave an unexpected status", b);
                ++cycles;
                t += RFPT_C(0.01);
                continue;
            }
            if (timed) {
                RFPT_REAL dt_k = below(10) ? (RFPT_REAL)((double)cur->dt * log_uniform(0.5, 2.0))
                                           : (RFPT_REAL)bad_real();
                (void)rfpt_step_timed_n(cur, s, dt_k, qm, dq, ddq, qn, dqn, ddqn, u);
            } else {
                (void)rfpt_step_n(cur, s, qm, dq, ddq, qn, dqn, ddqn, u);
            }
            if (k % 5 == 4) {
                for (j = 0; j < RFPT_MAX_JOINTS; ++j)
                    ua[j] = u[j] + random_sample(RFPT_C(0.0));
                rfpt_applied_n(cur, s, ua);
            }
            ++cycles;
            for (j = 0; j < n; ++j) {
                if (!isfinite(u[j]))
                    return fail("a step returned a non-finite output", b);
#ifndef RFPT_FUZZ_UNCHECKED
                if (s->armed == NULL && !(u[j] == RFPT_C(0.0)
                                          && s->core.joint[j].diag.fault
                                                 == RFPT_FAULT_INVALID_PARAMETERS))
                    return fail("a rejected block was run", b);
#endif
            }
            t += RFPT_C(0.01);
        }
        free(p);
        free(q);
        free(s);
    }
    printf("fuzz: %ld blocks (%ld accepted, %ld rejected), %ld cycles, %d joints max\n",
           n_blocks, accepted, rejected, cycles, max_joints);
    return 0;
}
