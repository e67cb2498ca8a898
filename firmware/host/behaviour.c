/*
 * behaviour.c - small tests of the C library, one per behaviour, run from
 * tests/test_firmware_safety.py (built with -fsanitize=address,undefined).
 *
 * Built with -DRFPT_MAX_JOINTS >= 2 (the test builds 4) the n-joint tests are in too.
 *
 * usage: behaviour NAME   (exit 0: passed; 1: failed, with the reason on stderr)
 *        behaviour --list (the names)
 */
#include <stdio.h>
#include <string.h>

#include "params_util.h"
#include "rfpt.h"

#define RFPT_FABS_TEST(x) ((x) < 0 ? -(x) : (x))
#define J0(s) ((s).core.joint[0])

#define CHECK(cond)                                                                     \
    do {                                                                                \
        if (!(cond)) {                                                                  \
            fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond);    \
            return 1;                                                                   \
        }                                                                               \
    } while (0)

/* a few cycles of a sine at rest-to-motion, for the tests that need a running controller */
static RFPT_REAL run(const rfpt_params_t *p, rfpt_state_t *s, int n, int k0)
{
    RFPT_REAL u = RFPT_C(0.0);
    int k;
    for (k = k0; k < k0 + n; ++k) {
        RFPT_REAL t = (RFPT_REAL)k * p->dt;
        RFPT_REAL qn = (RFPT_REAL)sin((double)t);
        u = rfpt_step(p, s, qn * RFPT_C(0.99), 0, 0, qn, (RFPT_REAL)cos((double)t), -qn);
    }
    return u;
}

static int NanBeforeFirstSample(void)
{
    rfpt_params_t p;
    rfpt_state_t s;
    RFPT_REAL u;
    util_vdp_params(&p);
    CHECK(rfpt_init(&s, &p) == RFPT_OK);
    u = rfpt_step(&p, &s, (RFPT_REAL)NAN, 0, 0, 0, 0, 0);
    CHECK(u == RFPT_C(0.0) && J0(s).diag.fault == RFPT_FAULT_MEASUREMENT_LOST);
    CHECK(s.core.global.started == 0);
    u = rfpt_step(&p, &s, RFPT_C(0.0), 0, 0, 0, 0, 0); /* the first valid sample starts it */
    CHECK(isfinite(u) && J0(s).diag.fault == RFPT_FAULT_NONE && s.core.global.started == 1);
    return 0;
}

static int SixNansInARow(void)
{
    rfpt_params_t p;
    rfpt_state_t s;
    RFPT_REAL u, u_last, dq_last;
    int k;
    util_vdp_params(&p);
    CHECK(rfpt_init(&s, &p) == RFPT_OK);
    u_last = run(&p, &s, 100, 0);
    for (k = 0; k < RFPT_MAX_SUBSTITUTED; ++k) { /* bridged by extrapolation */
        u = rfpt_step(&p, &s, (RFPT_REAL)NAN, 0, 0, 0, 0, 0);
        CHECK(isfinite(u) && J0(s).diag.fault == RFPT_FAULT_NONFINITE_MEASUREMENT);
        u_last = u;
    }
    u = rfpt_step(&p, &s, (RFPT_REAL)NAN, 0, 0, 0, 0, 0); /* the sixth: lost, output held */
    CHECK(u == u_last && J0(s).diag.fault == RFPT_FAULT_MEASUREMENT_LOST && s.core.global.started == 0);
    dq_last = J0(s).diag.dq_raw;
    CHECK(dq_last != RFPT_C(0.0));
    u = rfpt_step(&p, &s, RFPT_C(0.1), 0, 0, RFPT_C(0.1), 0, 0); /* restart */
    /* the history seeded with the last velocity (then shifted by the new sample) */
    CHECK(isfinite(u) && J0(s).diag.fault == RFPT_FAULT_NONE);
    CHECK(J0(s).hist[3] == RFPT_C(0.1) - (RFPT_REAL)3 * p.dt * dq_last);
    CHECK(RFPT_FABS_TEST(J0(s).diag.dq_raw - dq_last) <= 1e-9 * RFPT_FABS_TEST(dq_last));
    return 0;
}

static int OrderOutOfRangeRejected(void)
{
    rfpt_params_t p;
    rfpt_state_t s;
    RFPT_REAL u;
    util_vdp_params(&p);
    p.order = RFPT_MAX_ORDER + 1;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_ORDER);
    CHECK(rfpt_init(&s, &p) == RFPT_ERR_ORDER);
    u = rfpt_step(&p, &s, RFPT_C(0.0), 0, 0, 0, 0, 0); /* never run: no write to integrals */
    CHECK(u == RFPT_C(0.0) && J0(s).diag.fault == RFPT_FAULT_INVALID_PARAMETERS);
    p.order = 0;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_ORDER);
    p.order = -2147483647 - 1;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_ORDER);
    return 0;
}

static int BcNotUnitRejected(void)
{
    rfpt_params_t p;
    util_vdp_params(&p);
    p.b_c = RFPT_C(0.5);
    CHECK(rfpt_params_check(&p) == RFPT_ERR_B_C);
    p.b_c = (RFPT_REAL)NAN;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_B_C);
    p.b_c = RFPT_C(1.0);
    CHECK(rfpt_params_check(&p) == RFPT_OK);
    return 0;
}

static int NonFinitePositiveParametersRejected(void)
{
    rfpt_params_t p;
    util_vdp_params(&p);
    p.k_c = (RFPT_REAL)INFINITY;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_K_C);
    util_vdp_params(&p);
    p.a_c = RFPT_C(0.0);
    CHECK(rfpt_params_check(&p) == RFPT_ERR_A_C);
    util_vdp_params(&p);
    p.dt = (RFPT_REAL)NAN;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_DT);
    util_vdp_params(&p);
    p.joint[0].filter_acc.inv_tau = RFPT_C(-1.0);
    CHECK(rfpt_params_check(&p) == RFPT_ERR_COEFFICIENTS);
    return 0;
}

static int UnknownVariantAndModelRejected(void)
{
    rfpt_params_t p;
    util_vdp_params(&p);
    p.variant = 4;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_VARIANT);
    util_vdp_params(&p);
    p.joint[0].model_kind = 2;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_MODEL);
    util_vdp_params(&p);
    p.derivatives = 5;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_DERIVATIVES);
    CHECK(rfpt_params_check(NULL) == RFPT_ERR_NULL);
    return 0;
}

static int GuardBoundsChecked(void)
{
    rfpt_params_t p;
    util_vdp_params(&p);
    CHECK(rfpt_params_check(&p) == RFPT_OK); /* INFINITY: off */
    p.joint[0].guards.max_error = (RFPT_REAL)NAN;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_GUARDS);
    util_vdp_params(&p);
    p.joint[0].guards.u_limit = RFPT_C(0.0);
    CHECK(rfpt_params_check(&p) == RFPT_ERR_GUARDS);
    util_vdp_params(&p);
    p.guards.growth_cycles = 0;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_GUARDS);
    util_vdp_params(&p);
    p.guards.rearm_cycles = -1;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_GUARDS);
    return 0;
}

static int StepWithAnotherBlockRefused(void)
{
    rfpt_params_t p, other;
    rfpt_state_t s;
    RFPT_REAL u_last, u;
    util_vdp_params(&p);
    other = p;
    CHECK(rfpt_init(&s, &p) == RFPT_OK);
    u_last = run(&p, &s, 50, 0);
    u = rfpt_step(&other, &s, RFPT_C(0.0), 0, 0, 0, 0, 0); /* not the armed block */
    CHECK(u == u_last && J0(s).diag.fault == RFPT_FAULT_INVALID_PARAMETERS);
    return 0;
}

static int SetParamsRejectsBadBlockAndKeepsState(void)
{
    rfpt_params_t p, bad;
    rfpt_state_t s, before;
    util_vdp_params(&p);
    CHECK(rfpt_init(&s, &p) == RFPT_OK);
    run(&p, &s, 50, 0);
    bad = p;
    bad.order = 9;
    before = s;
    CHECK(rfpt_set_params(&s, &bad) == RFPT_ERR_ORDER);
    CHECK(memcmp(&before, &s, sizeof s) == 0);
    CHECK(isfinite(run(&p, &s, 10, 50)) && J0(s).diag.fault == RFPT_FAULT_NONE);
    return 0;
}

static int SetParamsSwitchesBlockAndDropsUnusedIntegrals(void)
{
    rfpt_params_t p, q;
    rfpt_state_t s;
    util_vdp_params(&p);
    p.order = 4;
    util_gains(RFPT_C(16.0), 4, p.joint[0].gains);
    CHECK(rfpt_init(&s, &p) == RFPT_OK);
    run(&p, &s, 200, 0);
    CHECK(J0(s).integrals[1] != RFPT_C(0.0));
    util_vdp_params(&q); /* order 3: the second integral is unused */
    CHECK(rfpt_set_params(&s, &q) == RFPT_OK);
    CHECK(J0(s).integrals[1] == RFPT_C(0.0) && J0(s).integrals[0] != RFPT_C(0.0));
    CHECK(isfinite(run(&q, &s, 10, 200)) && J0(s).diag.fault == RFPT_FAULT_NONE);
    rfpt_step(&p, &s, 0, 0, 0, 0, 0, 0); /* the old block is no longer armed */
    CHECK(J0(s).diag.fault == RFPT_FAULT_INVALID_PARAMETERS);
    return 0;
}

static int ImplausibleJumpBridged(void)
{
    rfpt_params_t p;
    rfpt_state_t s;
    RFPT_REAL u;
    util_vdp_params(&p);
    p.joint[0].guards.max_jump = RFPT_C(0.05);
    CHECK(rfpt_init(&s, &p) == RFPT_OK);
    run(&p, &s, 100, 0);
    u = rfpt_step(&p, &s, J0(s).hist[0] + RFPT_C(1.0), 0, 0, 0, 0, 0);
    CHECK(isfinite(u) && J0(s).diag.fault == RFPT_FAULT_IMPLAUSIBLE_MEASUREMENT);
    CHECK(J0(s).diag.ddq_def == J0(s).def_prev); /* the deformation held */
    return 0;
}

static int UnusableSpacingBridged(void)
{
    /* a timed step's dt_k outside [dt / RFPT_SPACING_RATIO, RFPT_SPACING_RATIO dt], 0,
     * negative or NaN: every sample bridged (as for dt_k = INFINITY), flagged, finite */
    static const double bad[] = {0.0, -1e-3, 1e-300, 1.0, INFINITY, NAN};
    rfpt_params_t p;
    rfpt_state_t s;
    RFPT_REAL u, reference = RFPT_C(0.0);
    size_t i;
    int k;
    util_vdp_params(&p);
    for (i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
        CHECK(rfpt_init(&s, &p) == RFPT_OK);
        for (k = 0; k < 100; ++k) {
            RFPT_REAL t = (RFPT_REAL)k * p.dt, qn = (RFPT_REAL)sin((double)t);
            rfpt_step_timed(&p, &s, p.dt, qn * RFPT_C(0.99), 0, 0, qn, (RFPT_REAL)cos((double)t),
                            -qn);
        }
        u = rfpt_step_timed(&p, &s, (RFPT_REAL)bad[i], RFPT_C(0.1), 0, 0, RFPT_C(0.1), 0, 0);
        CHECK(isfinite(u) && J0(s).diag.fault == RFPT_FAULT_IMPLAUSIBLE_SPACING);
        CHECK(s.core.global.hist_dt[0] == p.dt && J0(s).diag.ddq_def == J0(s).def_prev);
        if (i == 0)
            reference = u;
        CHECK(u == reference);
    }
    /* the band's edges are plausible */
    CHECK(rfpt_init(&s, &p) == RFPT_OK);
    run(&p, &s, 10, 0);
    rfpt_step_timed(&p, &s, p.dt / (RFPT_REAL)RFPT_SPACING_RATIO, 0, 0, 0, 0, 0, 0);
    CHECK(J0(s).diag.fault == RFPT_FAULT_NONE);
    rfpt_step_timed(&p, &s, p.dt * (RFPT_REAL)RFPT_SPACING_RATIO, 0, 0, 0, 0, 0, 0);
    CHECK(J0(s).diag.fault == RFPT_FAULT_NONE);
    return 0;
}

static int WrongBcSignFallsBackBeforeSaturating(void)
{
    /* B_c = +1 on the van der Pol plant model repels the iteration (docs/guards.md): the
     * deformation bound trips, and the output returns to computed torque */
    rfpt_params_t p;
    rfpt_state_t s;
    int k, tripped = -1;
    util_vdp_params(&p);
    p.b_c = RFPT_C(1.0);
    p.joint[0].guards.max_deformation = RFPT_C(3000.0);
    p.guards.growth_floor = RFPT_C(2000.0);
    CHECK(rfpt_init(&s, &p) == RFPT_OK);
    for (k = 0; k < 3000 && tripped < 0; ++k) {
        RFPT_REAL t = (RFPT_REAL)k * p.dt, qn = (RFPT_REAL)sin((double)t);
        /* the plant lags: a realized acceleration that does not follow the command */
        rfpt_step(&p, &s, qn * RFPT_C(0.9), 0, 0, qn, (RFPT_REAL)cos((double)t), -qn);
        if (J0(s).diag.fault == RFPT_FAULT_DEFORMATION_BOUND
            || J0(s).diag.fault == RFPT_FAULT_DEFORMATION_DIVERGING)
            tripped = k;
    }
    CHECK(tripped > 0);
    CHECK(J0(s).diag.ddq_def == J0(s).diag.ddq_des);
    rfpt_step(&p, &s, 0, 0, 0, 0, 0, 0);
    CHECK(J0(s).diag.fault == RFPT_FAULT_ADAPTATION_OFF);
    return 0;
}

static int SaturationFallsBackAndRearms(void)
{
    rfpt_params_t p;
    rfpt_state_t s;
    int k, saturated_at = -1, rearmed = 0;
    util_vdp_params(&p);
    p.joint[0].guards.u_limit = RFPT_C(1.0e-6); /* every output counts as saturated */
    p.guards.max_saturated_cycles = 5;
    p.guards.rearm_cycles = 10;
    CHECK(rfpt_init(&s, &p) == RFPT_OK);
    for (k = 0; k < 40; ++k) {
        run(&p, &s, 1, k);
        if (J0(s).diag.fault == RFPT_FAULT_SATURATED && saturated_at < 0)
            saturated_at = k;
        if (saturated_at >= 0 && k > saturated_at && J0(s).diag.fault == RFPT_FAULT_SATURATED)
            rearmed = 1; /* re-armed after rearm_cycles, saturated again, tripped again */
    }
    CHECK(saturated_at == 5); /* cycles 0..5 saturated: more than 5 */
    CHECK(rearmed);
    return 0;
}

static int ZeroOrNegativeGainRejected(void)
{
    /* the Python rule (Lambda > 0, eq. 7): every gain of the order finite and > 0 */
    rfpt_params_t p;
    rfpt_state_t s, before;
    RFPT_REAL u_prev, u;
    int k;
    util_vdp_params(&p);
    p.joint[0].gains[p.order - 1] = RFPT_C(0.0); /* rfpt_set_params would divide by it */
    CHECK(rfpt_params_check(&p) == RFPT_ERR_GAINS);
    CHECK(rfpt_init(&s, &p) == RFPT_ERR_GAINS && s.armed == NULL);
    util_vdp_params(&p);
    p.joint[0].gains[0] = -RFPT_C(48.0);
    CHECK(rfpt_params_check(&p) == RFPT_ERR_GAINS);
    util_vdp_params(&p);
    p.joint[0].gains[1] = (RFPT_REAL)NAN;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_GAINS);
    util_vdp_params(&p);
    p.joint[0].gains[3] = (RFPT_REAL)INFINITY; /* past the order: unused, but finite */
    CHECK(rfpt_params_check(&p) == RFPT_ERR_GAINS);
    p.joint[0].gains[3] = -RFPT_C(1.0); /* past the order any finite value is harmless */
    CHECK(rfpt_params_check(&p) == RFPT_OK);
    util_vdp_params(&p);
    p.order = RFPT_MAX_ORDER + 1;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_ORDER);
    /* a running controller refuses the update and keeps running, output finite, changing */
    {
        rfpt_params_t bad;
        util_vdp_params(&p);
        CHECK(rfpt_init(&s, &p) == RFPT_OK);
        run(&p, &s, 100, 0);
        bad = p;
        bad.joint[0].gains[bad.order - 1] = RFPT_C(0.0);
        before = s;
        CHECK(rfpt_set_params(&s, &bad) == RFPT_ERR_GAINS);
        CHECK(memcmp(&before, &s, sizeof s) == 0 && s.armed == &p);
        u_prev = J0(s).u_last;
        for (k = 100; k < 120; ++k) {
            u = run(&p, &s, 1, k);
            CHECK(isfinite(u) && u != u_prev && J0(s).diag.fault == RFPT_FAULT_NONE);
            u_prev = u;
        }
    }
    /* nor do rfpt_prescription_gains give a zero gain: Lambda^5 underflowing */
    {
        RFPT_REAL g[RFPT_MAX_ORDER] = {1, 2, 3, 4, 5};
        CHECK(rfpt_prescription_gains((RFPT_REAL)1e-70, 5, g) == -1 && g[4] == RFPT_C(5.0));
        CHECK(rfpt_prescription_gains(RFPT_C(16.0), 3, g) == 0 && g[2] == RFPT_C(4096.0));
    }
    return 0;
}

static int ExtremeTauCoefficientsRefused(void)
{
    /* 1/tau or dt/tau overflows: an error and the compartment untouched, never success with
     * NaN/inf coefficients */
    static const double taus[] = {1e-320, 4.9e-324, 1e-310}; /* 1/tau = inf, or NaN */
    rfpt_compartment_t c, before;
    size_t i;
    CHECK(rfpt_compartment_coefficients(RFPT_C(1e-3), RFPT_C(1e-3), &c) == 0);
    for (i = 0; i < sizeof taus / sizeof taus[0]; ++i) {
        before = c;
        CHECK(rfpt_compartment_coefficients((RFPT_REAL)taus[i], RFPT_C(1e-3), &c) == -1);
        CHECK(memcmp(&before, &c, sizeof c) == 0);
    }
    CHECK(rfpt_compartment_coefficients(RFPT_C(1e-3), (RFPT_REAL)INFINITY, &c) == -1);
    CHECK(rfpt_compartment_coefficients(RFPT_C(1e-3), RFPT_C(1e-3), NULL) == -1);
    /* tiny (1e-300 s in double) and large taus are fine: finite coefficients the check takes */
    CHECK(rfpt_compartment_coefficients((RFPT_REAL)1e-30, RFPT_C(1e-3), &c) == 0);
    CHECK(isfinite(c.phi00) && isfinite(c.gamma1) && c.inv_tau > RFPT_C(0.0));
    CHECK(rfpt_compartment_coefficients((RFPT_REAL)1e30, RFPT_C(1e-3), &c) == 0);
    CHECK(isfinite(c.phi00) && isfinite(c.gamma1) && c.inv_tau > RFPT_C(0.0));
    return 0;
}

static int PwmBadArgumentsGiveZero(void)
{
    CHECK(rfpt_pwm_duty(RFPT_C(100.0), 255) == 100 && rfpt_pwm_duty(RFPT_C(1e9), 255) == 255);
    CHECK(rfpt_pwm_duty(RFPT_C(100.0), 0) == 0 && rfpt_pwm_duty(RFPT_C(100.0), -5) == 0);
    CHECK(rfpt_pwm_duty((RFPT_REAL)INFINITY, INT32_MIN) == 0);
    CHECK(rfpt_pwm_signed(-RFPT_C(100.5), 255, 1) == -100);
    CHECK(rfpt_pwm_signed(-RFPT_C(100.5), 255, -1) == 100);
    CHECK(rfpt_pwm_signed(RFPT_C(100.0), 255, 0) == 0);
    CHECK(rfpt_pwm_signed(RFPT_C(100.0), 255, 2) == 0);
    CHECK(rfpt_pwm_signed(RFPT_C(100.0), 255, INT32_MIN) == 0);
    CHECK(rfpt_pwm_signed(-(RFPT_REAL)INFINITY, 0, 1) == 0);
    CHECK(rfpt_pwm_signed(-(RFPT_REAL)INFINITY, INT32_MAX, -1) == INT32_MAX);
    return 0;
}

#if RFPT_MAX_JOINTS >= 2
/* a few cycles of a sine on every joint of an n-joint block (the joints a little apart) */
static int run_n(const rfpt_params_t *p, rfpt_state_t *s, int cycles, int k0, RFPT_REAL *u)
{
    int k, j, fault = RFPT_FAULT_NONE;
    for (k = k0; k < k0 + cycles; ++k) {
        RFPT_REAL q[RFPT_MAX_JOINTS], qn[RFPT_MAX_JOINTS], dqn[RFPT_MAX_JOINTS],
            ddqn[RFPT_MAX_JOINTS];
        for (j = 0; j < p->n_joints; ++j) {
            double t = (double)k * (double)p->dt, w = 1.0 + 0.5 * j;
            qn[j] = (RFPT_REAL)(0.3 * sin(w * t));
            dqn[j] = (RFPT_REAL)(0.3 * w * cos(w * t));
            ddqn[j] = (RFPT_REAL)(-0.3 * w * w * sin(w * t));
            q[j] = qn[j] * RFPT_C(0.99);
        }
        fault = rfpt_step_n(p, s, q, NULL, NULL, qn, dqn, ddqn, u);
    }
    return fault;
}

static int NJointOrderAndJointCountRefused(void)
{
    /* the n-joint blocks: order 6 or 40, 0 joints, more than RFPT_MAX_JOINTS; never
     * run (no write past gains[] or integrals[] or joint[]) */
    static const int32_t orders[] = {6, 40, 0, -3};
    static const int32_t counts[] = {0, RFPT_MAX_JOINTS + 1, -1, 1000};
    rfpt_params_t p;
    rfpt_state_t s;
    RFPT_REAL u[RFPT_MAX_JOINTS];
    size_t i;
    int joint = 7;
    for (i = 0; i < sizeof orders / sizeof orders[0]; ++i) {
        util_arm2_params(&p);
        p.order = orders[i];
        CHECK(rfpt_params_check_joint(&p, &joint) == RFPT_ERR_ORDER && joint == -1);
        CHECK(rfpt_init(&s, &p) == RFPT_ERR_ORDER && s.armed == NULL);
        CHECK(rfpt_step_n(&p, &s, u, NULL, NULL, u, u, u, u) == RFPT_FAULT_INVALID_PARAMETERS);
        CHECK(u[0] == RFPT_C(0.0) && u[1] == RFPT_C(0.0));
    }
    for (i = 0; i < sizeof counts / sizeof counts[0]; ++i) {
        util_vdp_params_n(&p, 2);
        p.n_joints = counts[i];
        CHECK(rfpt_params_check(&p) == RFPT_ERR_JOINTS);
        CHECK(rfpt_init(&s, &p) == RFPT_ERR_JOINTS);
        CHECK(rfpt_step_n(&p, &s, u, NULL, NULL, u, u, u, u) == RFPT_FAULT_INVALID_PARAMETERS);
    }
    util_vdp_params_n(&p, RFPT_MAX_JOINTS);
    CHECK(rfpt_params_check(&p) == RFPT_OK);
    return 0;
}

static int NJointBadJointBlockNamed(void)
{
    /* a joint's own field (gain, compartment, guard, model) refused, with its joint index */
    rfpt_params_t p;
    int joint = -5;
    util_vdp_params_n(&p, 2);
    CHECK(rfpt_params_check_joint(&p, &joint) == RFPT_OK && joint == -1);
    p.joint[1].gains[p.order - 1] = RFPT_C(0.0);
    CHECK(rfpt_params_check_joint(&p, &joint) == RFPT_ERR_GAINS && joint == 1);
    util_vdp_params_n(&p, 2);
    p.joint[1].filter_qv.inv_tau = (RFPT_REAL)NAN;
    CHECK(rfpt_params_check_joint(&p, &joint) == RFPT_ERR_COEFFICIENTS && joint == 1);
    util_vdp_params_n(&p, 2);
    p.joint[0].lowpass_acc.phi = (RFPT_REAL)INFINITY;
    CHECK(rfpt_params_check_joint(&p, &joint) == RFPT_ERR_COEFFICIENTS && joint == 0);
    util_vdp_params_n(&p, 2);
    p.joint[1].guards.u_limit = -RFPT_C(1.0);
    CHECK(rfpt_params_check_joint(&p, &joint) == RFPT_ERR_GUARDS && joint == 1);
    util_vdp_params_n(&p, 2);
    p.joint[1].model_kind = 7;
    CHECK(rfpt_params_check_joint(&p, &joint) == RFPT_ERR_MODEL && joint == 1);
    /* the joints past n_joints are not read */
    util_vdp_params_n(&p, 1);
    p.joint[1].gains[0] = (RFPT_REAL)NAN;
    CHECK(rfpt_params_check(&p) == RFPT_OK);
    return 0;
}

static int ModelKindsChecked(void)
{
    rfpt_params_t p;
    util_arm2_params(&p);
    CHECK(rfpt_params_check(&p) == RFPT_OK);
    p.model_size = 4; /* the arm has 5 parameters */
    CHECK(rfpt_params_check(&p) == RFPT_ERR_MODEL);
    util_arm2_params(&p);
    p.vector_model[2] = (RFPT_REAL)NAN;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_COEFFICIENTS);
    util_arm2_params(&p);
    p.model_size = RFPT_MAX_MODEL_SIZE + 1;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_MODEL);
    util_vdp_params_n(&p, 3);
    p.model_kind = RFPT_MODEL_ARM2; /* the arm: two joints */
    p.model_size = 5;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_MODEL);
    util_vdp_params_n(&p, 2);
    p.model_kind = RFPT_MODEL_USER; /* without its hook */
    CHECK(rfpt_params_check(&p) == RFPT_ERR_MODEL);
    p.model_kind = RFPT_MODEL_PYTHON;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_MODEL);
    p.model_kind = RFPT_MODEL_NONE;
    CHECK(rfpt_params_check(&p) == RFPT_OK);
    p.deformation = 2;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_DEFORMATION);
    util_vdp_params_n(&p, 2);
    p.sigmoid = -1;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_DEFORMATION);
    util_vdp_params_n(&p, 2);
    p.h_limit = RFPT_C(0.0);
    CHECK(rfpt_params_check(&p) == RFPT_ERR_DEFORMATION);
    util_vdp_params_n(&p, 2);
    p.spacing = RFPT_C(1e-3); /* the spacing is rfpt_step_timed's argument */
    CHECK(rfpt_params_check(&p) == RFPT_ERR_DT);
    util_vdp_params_n(&p, 2);
    p.anti_windup = 2;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_FLAG);
    util_vdp_params_n(&p, 2);
    p.variant = RFPT_VARIANT_LOWPASS_DELAY;
    p.delay = RFPT_MAX_DELAY_SAMPLES + 1;
    CHECK(rfpt_params_check(&p) == RFPT_ERR_DELAY);
    p.delay = RFPT_MAX_DELAY_SAMPLES;
    CHECK(rfpt_params_check(&p) == RFPT_OK);
    util_vdp_params_n(&p, 2);
    p.struct_size -= 8; /* built against other limits or precision */
    CHECK(rfpt_params_check(&p) == RFPT_ERR_LAYOUT);
    return 0;
}

static int OneAxisCallsRefuseAnNJointBlock(void)
{
    rfpt_params_t p;
    rfpt_state_t s;
    RFPT_REAL u;
    util_arm2_params(&p);
    CHECK(rfpt_init(&s, &p) == RFPT_OK);
    u = rfpt_step(&p, &s, 0, 0, 0, 0, 0, 0); /* reads one joint, the block has two */
    CHECK(u == RFPT_C(0.0) && J0(s).diag.fault == RFPT_FAULT_INVALID_PARAMETERS);
    CHECK(rfpt_start_from(&p, &s, 1, 0, 0, 0, 0, 0, 0) == RFPT_ERR_NOT_ARMED);
    CHECK(s.core.global.started == 0);
    return 0;
}

static int SetParamsKeepsTheJointCount(void)
{
    rfpt_params_t p, q;
    rfpt_state_t s, before;
    RFPT_REAL u[RFPT_MAX_JOINTS];
    util_arm2_params(&p);
    CHECK(rfpt_init(&s, &p) == RFPT_OK);
    CHECK(run_n(&p, &s, 50, 0, u) == RFPT_FAULT_NONE);
    util_vdp_params_n(&q, 1);
    before = s;
    CHECK(rfpt_set_params(&s, &q) == RFPT_ERR_JOINTS);
    CHECK(memcmp(&before, &s, sizeof s) == 0);
    q = p;
    q.variant = RFPT_VARIANT_LOWPASS_DELAY; /* the delay lines would not carry over */
    CHECK(rfpt_set_params(&s, &q) == RFPT_ERR_DELAY);
    q = p;
    util_gains(RFPT_C(12.0), q.order, q.joint[1].gains); /* a retune of one joint: bumpless */
    CHECK(rfpt_set_params(&s, &q) == RFPT_OK && s.armed == &q);
    CHECK(run_n(&q, &s, 5, 50, u) == RFPT_FAULT_NONE && isfinite(u[0]) && isfinite(u[1]));
    return 0;
}

static int NanOnOneJointBridgesThatJoint(void)
{
    /* componentwise: joint 1's NaN sample is bridged and its deformation held; joint 0's cycle
     * is healthy (its own fault 0), the cycle's fault is the substitution */
    rfpt_params_t p;
    rfpt_state_t s;
    RFPT_REAL u[RFPT_MAX_JOINTS], q[2] = {0.1, (RFPT_REAL)NAN}, z[2] = {0, 0};
    int fault;
    util_vdp_params_n(&p, 2);
    CHECK(rfpt_init(&s, &p) == RFPT_OK);
    run_n(&p, &s, 100, 0, u);
    fault = rfpt_step_n(&p, &s, q, NULL, NULL, z, z, z, u);
    CHECK(fault == RFPT_FAULT_NONFINITE_MEASUREMENT && s.core.global.substituted == 1);
    CHECK(s.core.joint[1].diag.fault == RFPT_FAULT_NONFINITE_MEASUREMENT);
    CHECK(s.core.joint[0].diag.fault == RFPT_FAULT_NONE);
    CHECK(s.core.joint[1].diag.ddq_def == s.core.joint[1].def_prev);
    CHECK(isfinite(u[0]) && isfinite(u[1]));
    return 0;
}

static int PackUnpackRoundTrip(void)
{
    rfpt_params_t p, q;
    double v[RFPT_MAX_PACKED], w[RFPT_MAX_PACKED];
    size_t n;
    util_arm2_params(&p);
    p.joint[1].guards.max_jump = RFPT_C(0.25);
    p.guards.rearm_cycles = 40;
    n = rfpt_params_pack(&p, v, RFPT_MAX_PACKED);
    CHECK(n == (size_t)RFPT_N_PACKED(2, 5));
    CHECK(v[RFPT_P_N_JOINTS] == 2.0 && v[RFPT_P_K_C] == (double)p.k_c);
    CHECK(v[RFPT_P_GUARDS + RFPT_GG_REARM_CYCLES] == 40.0);
    CHECK(v[RFPT_P_JOINTS + RFPT_PJ_SIZE + RFPT_PJ_GUARDS + RFPT_JG_MAX_JUMP] == 0.25);
    CHECK(v[RFPT_N_PACKED(2, 0) + 1] == (double)p.vector_model[1]);
    CHECK(rfpt_params_pack(&p, v, n - 1) == 0); /* no room: nothing */
    CHECK(rfpt_params_unpack(&q, v, n) == RFPT_OK && rfpt_params_check(&q) == RFPT_OK);
    CHECK(rfpt_params_pack(&q, w, RFPT_MAX_PACKED) == n && memcmp(v, w, n * sizeof v[0]) == 0);
    CHECK(rfpt_params_unpack(&q, v, n - 1) == RFPT_ERR_INPUT); /* not its length */
    v[RFPT_P_ORDER] = 2.5; /* an integer field: a whole number */
    CHECK(rfpt_params_unpack(&q, v, n) == RFPT_ERR_INPUT);
    v[RFPT_P_ORDER] = 1e300;
    CHECK(rfpt_params_unpack(&q, v, n) == RFPT_ERR_INPUT);
    v[RFPT_P_ORDER] = 40.0; /* whole: unpacked, then refused by the check */
    CHECK(rfpt_params_unpack(&q, v, n) == RFPT_OK && rfpt_params_check(&q) == RFPT_ERR_ORDER);
    v[RFPT_P_N_JOINTS] = (double)(RFPT_MAX_JOINTS + 1);
    CHECK(rfpt_params_unpack(&q, v, n) == RFPT_ERR_JOINTS);
    v[RFPT_P_N_JOINTS] = NAN;
    CHECK(rfpt_params_unpack(&q, v, n) == RFPT_ERR_JOINTS);
    return 0;
}

static int AntiWindupOnlyWhenSwitchedOn(void)
{
    rfpt_params_t p;
    rfpt_state_t s;
    RFPT_REAL u[RFPT_MAX_JOINTS], applied[2], before;
    util_arm2_params(&p);
    CHECK(rfpt_init(&s, &p) == RFPT_OK);
    run_n(&p, &s, 50, 0, u);
    applied[0] = u[0] * RFPT_C(0.5);
    applied[1] = u[1];
    before = s.core.joint[0].def_prev;
    rfpt_applied_n(&p, &s, applied); /* anti_windup = 0: the paper's controller */
    CHECK(s.core.joint[0].def_prev == before);
    p.anti_windup = 1;
    CHECK(rfpt_init(&s, &p) == RFPT_OK);
    run_n(&p, &s, 50, 0, u);
    applied[0] = u[0] * RFPT_C(0.5);
    applied[1] = u[1];
    before = s.core.joint[0].def_prev;
    rfpt_applied_n(&p, &s, applied); /* the arm's forward dynamics of the applied torques */
    CHECK(isfinite(s.core.joint[0].def_prev) && s.core.joint[0].def_prev != before);
    {
        RFPT_REAL t1, t2;
        rfpt_arm2_inverse(p.vector_model, s.core.joint[1].diag.q_used,
                          s.core.joint[0].diag.dq_used, s.core.joint[1].diag.dq_used,
                          s.core.joint[0].def_prev, s.core.joint[1].def_prev, &t1, &t2);
        CHECK(RFPT_FABS_TEST(t1 - applied[0]) <= 1e-9 * (1.0 + RFPT_FABS_TEST(applied[0])));
        CHECK(RFPT_FABS_TEST(t2 - applied[1]) <= 1e-9 * (1.0 + RFPT_FABS_TEST(applied[1])));
    }
    return 0;
}
#define N_JOINT_TESTS                                                                      \
    {"NJointOrderAndJointCountRefused", NJointOrderAndJointCountRefused},                  \
    {"NJointBadJointBlockNamed", NJointBadJointBlockNamed},                                \
    {"ModelKindsChecked", ModelKindsChecked},                                              \
    {"OneAxisCallsRefuseAnNJointBlock", OneAxisCallsRefuseAnNJointBlock},                  \
    {"SetParamsKeepsTheJointCount", SetParamsKeepsTheJointCount},                          \
    {"NanOnOneJointBridgesThatJoint", NanOnOneJointBridgesThatJoint},                      \
    {"PackUnpackRoundTrip", PackUnpackRoundTrip},                                          \
    {"AntiWindupOnlyWhenSwitchedOn", AntiWindupOnlyWhenSwitchedOn},
#else
#define N_JOINT_TESTS
#endif

typedef int (*test_fn)(void);
static const struct {
    const char *name;
    test_fn fn;
} tests[] = {
    {"NanBeforeFirstSample", NanBeforeFirstSample},
    {"SixNansInARow", SixNansInARow},
    {"OrderOutOfRangeRejected", OrderOutOfRangeRejected},
    {"BcNotUnitRejected", BcNotUnitRejected},
    {"NonFinitePositiveParametersRejected", NonFinitePositiveParametersRejected},
    {"UnknownVariantAndModelRejected", UnknownVariantAndModelRejected},
    {"GuardBoundsChecked", GuardBoundsChecked},
    {"StepWithAnotherBlockRefused", StepWithAnotherBlockRefused},
    {"SetParamsRejectsBadBlockAndKeepsState", SetParamsRejectsBadBlockAndKeepsState},
    {"SetParamsSwitchesBlockAndDropsUnusedIntegrals",
     SetParamsSwitchesBlockAndDropsUnusedIntegrals},
    {"ImplausibleJumpBridged", ImplausibleJumpBridged},
    {"UnusableSpacingBridged", UnusableSpacingBridged},
    {"WrongBcSignFallsBackBeforeSaturating", WrongBcSignFallsBackBeforeSaturating},
    {"SaturationFallsBackAndRearms", SaturationFallsBackAndRearms},
    {"ZeroOrNegativeGainRejected", ZeroOrNegativeGainRejected},
    {"ExtremeTauCoefficientsRefused", ExtremeTauCoefficientsRefused},
    {"PwmBadArgumentsGiveZero", PwmBadArgumentsGiveZero},
    N_JOINT_TESTS
};

int main(int argc, char **argv)
{
    size_t i;
    if (argc == 2 && strcmp(argv[1], "--list") == 0) {
        for (i = 0; i < sizeof tests / sizeof tests[0]; ++i)
            printf("%s\n", tests[i].name);
        return 0;
    }
    for (i = 0; argc == 2 && i < sizeof tests / sizeof tests[0]; ++i)
        if (strcmp(argv[1], tests[i].name) == 0)
            return tests[i].fn();
    fprintf(stderr, "usage: behaviour NAME | --list\n");
    return 2;
}
