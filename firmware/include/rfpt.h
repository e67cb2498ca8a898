/*
 * rfpt.h - portable C99 RFPT adaptive controller (Varga, Horvath, Tar, Actuators 2025, 14, 490).
 *
 * A transcription of the Python reference rfpt.controllers._rfpt.rfpt_step: the same
 * arithmetic in the same order, so that a double build reproduces the Python controller to
 * rounding and a float build to a stated tolerance (docs/firmware.md).
 *
 * No dynamic allocation, no global state: the parameters live in one const rfpt_params_t
 * (generated from a scenario by `rfpt export c`), the state of each controller instance in one
 * rfpt_state_t owned by the caller.
 *
 * Precision: RFPT_REAL is double unless RFPT_USE_FLOAT is defined (then float, with the float
 * math functions tanhf/floorf).  Do not compile with -ffast-math: the non-finite guards need
 * IEEE semantics (isfinite).
 *
 * One control cycle, every control period dt (the parameter set's dt, in seconds):
 *
 *   static const rfpt_params_t params = RFPT_CONFIG_INIT;   // from rfpt_config.h
 *   static rfpt_state_t ctrl;
 *   if (rfpt_init(&ctrl, &params) != RFPT_OK) halt();       // once: checks the parameters
 *   ...
 *   // at the control instant t_k (timer interrupt):
 *   q   = encoder_count * RFPT_CONFIG_RAD_PER_COUNT;         // 1. sample the position
 *   rfpt_nominal(t_k, &qn, &dqn, &ddqn);                     // 2. nominal trajectory at t_k
 *   u   = rfpt_step(&params, &ctrl, q, 0, 0, qn, dqn, ddqn); // 3. one RFPT cycle (eq. 14-33)
 *   pwm = rfpt_pwm_signed(u, 255, +1);                       // 4. drive (eq. 34), hold to t_k+1
 *
 * rfpt_step never returns NaN or inf.  A non-finite sample (an encoder read error) is replaced,
 * for up to RFPT_MAX_SUBSTITUTED consecutive cycles, by the linear extrapolation of the last two
 * (2 q[k-1] - q[k-2]) with the deformation held (fault RFPT_FAULT_NONFINITE_MEASUREMENT); beyond
 * that, or before any valid sample, the last valid output (0 before the first) is held, the
 * fault is RFPT_FAULT_MEASUREMENT_LOST and the next valid sample restarts the controller, its
 * eq. 32 history seeded with the last velocity estimate (a quiet past at the very first start).  A
 * cycle whose result is not finite is discarded (state unchanged, last valid output returned,
 * RFPT_FAULT_NONFINITE_OUTPUT).
 *
 * Checked API.  rfpt_params_check() validates a parameter block with the rules of the Python
 * RFPTConfig (order range, B_c = +-1, finite positive K_c/A_c/dt, known variant, derivative
 * source and model, finite model and compartment coefficients, every prescription gain of the
 * order finite and > 0, guard bounds); rfpt_init() and rfpt_set_params() call it and arm the
 * state only for a block that passed (the state remembers which block).  rfpt_step() with a
 * block other than the one its state was armed with (or an unarmed state) holds the last valid
 * output (0 before any) and flags RFPT_FAULT_INVALID_PARAMETERS without reading the block; with
 * the armed block it never reads or writes out of bounds (fuzzed under AddressSanitizer and
 * UndefinedBehaviorSanitizer, tests/test_firmware_safety.py).  Do not modify an armed block in
 * place: build the new one and pass it to rfpt_set_params().
 *
 * Runtime guards (rfpt.controllers._guards, docs/guards.md): the same rules and fault codes as
 * Python.  An implausible jump of the sample (guards.max_jump) is bridged like a NaN sample;
 * a divergence of the deformation (max_deformation, growth_floor/growth_cycles), a tracking
 * error beyond max_error, or more than max_saturated_cycles saturated outputs (|Q| >= u_limit)
 * switch the adaptation off (plain computed torque, RFPT_FAULT_ADAPTATION_OFF every cycle)
 * for rearm_cycles cycles (0: until rfpt_init).  INFINITY switches a bound off.
 */
#ifndef RFPT_H
#define RFPT_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#ifdef RFPT_USE_FLOAT
typedef float RFPT_REAL;
#define RFPT_C(x) x##f
#else
typedef double RFPT_REAL;
#define RFPT_C(x) x
#endif

#define RFPT_HISTORY 4     /* position samples kept for eq. 32b */
#define RFPT_MAX_ORDER 5   /* largest prescription order (eq. 7) */
#define RFPT_MAX_MODEL_PARAMS 5
#define RFPT_MAX_SUBSTITUTED 5 /* consecutive non-finite samples bridged by extrapolation */
/* a model_fn hook's inverse solved for the acceleration (rfpt_applied, rfpt_start_from):
 * at most this many secant steps, until the model's input is within the tolerance times
 * 1 + |u| of u (controllers/_rfpt.py MODEL_INVERSION_*) */
#define RFPT_MODEL_INVERSION_ITERATIONS 20
#define RFPT_MODEL_INVERSION_TOLERANCE RFPT_C(1.0e-9)

/* Feedback treatments (rfpt.controllers._rfpt.VARIANTS). */
enum rfpt_variant {
    RFPT_VARIANT_EXACT_DELAY = 0,
    RFPT_VARIANT_DOUBLE_COMPARTMENT = 1,
    RFPT_VARIANT_DOUBLE_COMPARTMENT_ALIGNED = 2
};

/* Velocity/acceleration source (rfpt.controllers._common.DERIVATIVE_SOURCES). */
enum rfpt_derivatives {
    RFPT_DERIVATIVES_BACKWARD = 0, /* eq. 32a/32b on the sampled positions (an encoder) */
    RFPT_DERIVATIVES_MEASURED = 1  /* dq_meas, ddq_meas given each cycle */
};

/* Built-in approximate inverse models Psi~ (rfpt.plants.MODEL_*). */
enum rfpt_model_kind {
    RFPT_MODEL_VAN_DER_POL = 0, /* eq. 31 inverted; model = {k, a, b1, b2, m} */
    RFPT_MODEL_AFFINE = 1       /* eq. 33, Q = A_m q_def + B_m; model = {A_m, B_m} */
};

/* Fault codes of a cycle (rfpt.controllers._common.FAULT_*). */
enum rfpt_fault {
    RFPT_FAULT_NONE = 0,
    RFPT_FAULT_NONFINITE_MEASUREMENT = 1,
    RFPT_FAULT_NONFINITE_OUTPUT = 2,
    RFPT_FAULT_MEASUREMENT_LOST = 3,
    RFPT_FAULT_IMPLAUSIBLE_MEASUREMENT = 4,
    RFPT_FAULT_DEFORMATION_BOUND = 5,
    RFPT_FAULT_DEFORMATION_DIVERGING = 6,
    RFPT_FAULT_TRACKING_ERROR = 7,
    RFPT_FAULT_SATURATED = 8,
    RFPT_FAULT_ADAPTATION_OFF = 9,
    RFPT_FAULT_INVALID_PARAMETERS = 10
};

/* What rfpt_params_check() found wrong (the first field that fails), RFPT_OK otherwise. */
enum rfpt_status {
    RFPT_OK = 0,
    RFPT_ERR_NULL = 1,        /* a NULL pointer */
    RFPT_ERR_VARIANT = 2,     /* variant not one of enum rfpt_variant */
    RFPT_ERR_ORDER = 3,       /* order outside 1..RFPT_MAX_ORDER */
    RFPT_ERR_K_C = 4,         /* K_c not finite and > 0 */
    RFPT_ERR_B_C = 5,         /* B_c not -1 or +1 */
    RFPT_ERR_A_C = 6,         /* A_c not finite and > 0 */
    RFPT_ERR_DT = 7,          /* dt not finite and > 0 */
    RFPT_ERR_FLAG = 8,        /* filter_position, filter_velocity or adaptive not 0 or 1 */
    RFPT_ERR_DERIVATIVES = 9, /* derivatives not one of enum rfpt_derivatives */
    RFPT_ERR_MODEL = 10,      /* model_kind unknown (and no model_fn) */
    RFPT_ERR_COEFFICIENTS = 11, /* a model parameter or compartment coefficient not finite,
                                 * or a compartment's inv_tau not > 0 */
    RFPT_ERR_GUARDS = 12,     /* a guard bound NaN or <= 0, or a cycle count out of range */
    RFPT_ERR_NOT_ARMED = 13,  /* rfpt_start_from: the state is not armed with this block */
    RFPT_ERR_INPUT = 14,      /* rfpt_start_from: a non-finite argument (ddq: NaN allowed) */
    RFPT_ERR_GAINS = 15       /* a prescription gain gains[l - 1], l <= order, not finite and
                               * > 0 (Lambda > 0, eq. 7), or one past the order not finite */
};

/*
 * Approximate-model hook: control input for the acceleration ddq at velocity dq and position q.
 * When rfpt_params_t.model_fn is not NULL it replaces the built-in model_kind.
 */
typedef RFPT_REAL (*rfpt_model_fn)(const RFPT_REAL *model, RFPT_REAL ddq, RFPT_REAL dq,
                                   RFPT_REAL q);

/* Exact (zero-order-hold) coefficients of one double compartment over one period (eq. 22, 30):
 * Phi = e^(-dt/tau) [[1, 0], [dt/tau, 1]], Gamma = tau [P(1, dt/tau), P(2, dt/tau)]. */
typedef struct {
    RFPT_REAL phi00, phi10, phi11, gamma0, gamma1;
    RFPT_REAL inv_tau; /* 1/tau [1/s]: the output is S_2 / tau (eq. 29) */
} rfpt_compartment_t;

/* Runtime guards; field order = rfpt.controllers._guards.GUARD_FIELDS.  Bounds > 0, INFINITY
 * switches one off; growth_cycles, max_saturated_cycles >= 1; rearm_cycles >= 0. */
typedef struct {
    RFPT_REAL max_jump;           /* largest plausible |q_k - (2 q_(k-1) - q_(k-2))| */
    RFPT_REAL max_deformation;    /* largest plausible |q_def - q_des| */
    RFPT_REAL growth_floor;       /* |q_def - q_des| above which sustained growth trips */
    int32_t growth_cycles;        /* consecutive growing cycles that trip */
    RFPT_REAL max_error;          /* largest plausible tracking error |e| */
    RFPT_REAL u_limit;            /* |Q| counted as saturated */
    int32_t max_saturated_cycles; /* consecutive saturated cycles tolerated */
    int32_t rearm_cycles;         /* cycles in the fallback before the adaptation re-arms */
} rfpt_guards_t;

/* Parameters; field order = the Python parameter layout rfpt.controllers._rfpt.PARAMS (up to
 * the guards: the fields the firmware implements). */
typedef struct {
    int32_t variant;          /* enum rfpt_variant */
    int32_t order;            /* prescription order, 1..RFPT_MAX_ORDER (3: eq. 14) */
    RFPT_REAL k_c;            /* K_c of eq. 15 [acceleration units] */
    RFPT_REAL b_c;            /* B_c of eq. 15, -1 or +1 */
    RFPT_REAL a_c;            /* A_c of eq. 15 [1/acceleration units] */
    RFPT_REAL dt;             /* control period [s] */
    int32_t filter_position;  /* compartment on q for the error rule (filtered variants) */
    int32_t filter_velocity;  /* compartment on dq for the error rule (filtered variants) */
    int32_t derivatives;      /* enum rfpt_derivatives */
    int32_t model_kind;       /* enum rfpt_model_kind */
    RFPT_REAL model[RFPT_MAX_MODEL_PARAMS];
    RFPT_REAL gains[RFPT_MAX_ORDER]; /* C(n, l) Lambda^l, l = 1..n (eq. 7, 14) */
    rfpt_compartment_t filter_qv;    /* compartments on q, dq (and q_N, dq_N when aligned) */
    rfpt_compartment_t filter_acc;   /* compartments on the (q_def, q_real) pair */
    int32_t adaptive;         /* 1: deformation eq. 15 (RFPT); 0: q_def = q_des (plain CTC) */
    rfpt_guards_t guards;     /* runtime guards (all INFINITY: off) */
    rfpt_model_fn model_fn;   /* optional hook, NULL: model_kind */
} rfpt_params_t;

/* Internal signals of the latest cycle (rfpt.controllers._common.DIAGNOSTIC_NAMES). */
typedef struct {
    RFPT_REAL q_used, dq_raw, dq_used, ddq_raw, ddq_real_used, ddq_des, ddq_def, ddq_def_used;
    int32_t fault; /* enum rfpt_fault */
} rfpt_diag_t;

/* What one cycle updates; committed only when the cycle's result is finite.  Field order =
 * rfpt.controllers._rfpt.CORE (up to hist_dt). */
typedef struct {
    RFPT_REAL hist[RFPT_HISTORY]; /* positions, newest first */
    int32_t started;
    RFPT_REAL u_last;             /* last valid output */
    RFPT_REAL def_prev;           /* q_def of the previous cycle */
    RFPT_REAL integrals[RFPT_MAX_ORDER - 2]; /* int e, int int e, ... */
    RFPT_REAL f_q[2], f_dq[2], f_qn[2], f_dqn[2], f_def[2], f_real[2]; /* [S_1, S_2] each */
    int32_t missed;               /* consecutive non-finite (or implausible) samples */
    int32_t fallback;             /* > 0: adaptation off, cycles since the divergence fault */
    int32_t growth;               /* consecutive cycles of growing |q_def - q_des| */
    RFPT_REAL deviation;          /* |q_def - q_des| of the previous cycle */
    int32_t saturated;            /* consecutive saturated cycles */
    int32_t error_hold;           /* 1: tracking-error guard waits since a re-arm for |e| back in */
    RFPT_REAL e_last;             /* e = q_ref - q_used of the latest cycle (bumpless updates) */
    RFPT_REAL de_last;            /* de = dq_ref - dq_used of the latest cycle */
    RFPT_REAL hist_dt[RFPT_HISTORY - 1]; /* spacings t0 - t1, t1 - t2, t2 - t3 (timed steps) */
} rfpt_core_t;

/* One controller instance (the diagnostics are state too: a substituted sample reuses the
 * previous cycle's estimates). */
typedef struct {
    rfpt_core_t core;
    rfpt_diag_t diag;
    const rfpt_params_t *armed; /* the block rfpt_init/rfpt_set_params checked; NULL: none */
} rfpt_state_t;

/*
 * Bumpless start: take over mid-motion from another controller (call it at the switch instant
 * instead of rfpt_step, on a state armed with p; rfpt_step from the next cycle on).  u_now is
 * the other controller's output now, q the sample, dq a velocity estimate (eq. 32a on the last
 * three samples), ddq the realized acceleration (eq. 32b on the last four; NAN: the model's
 * acceleration for u_now).  RFPT starts at its fixed point: eq. 32 history = the motion at
 * (dq, ddq), compartments in the steady state of their discrete recursion under the ramps of
 * their inputs, q_def = the model's acceleration for u_now, the first integral making
 * q_des = ddq.  Returns RFPT_OK (the output of this instant is u_now), RFPT_ERR_NOT_ARMED or
 * RFPT_ERR_INPUT (state untouched; a model_fn hook whose inverse does not reach u_now: the
 * state reset, not started).  rfpt_start_from_prev with u_prev = NAN.
 */
int rfpt_start_from(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL u_now, RFPT_REAL q,
                    RFPT_REAL dq, RFPT_REAL ddq, RFPT_REAL q_nom, RFPT_REAL dq_nom,
                    RFPT_REAL ddq_nom);

/*
 * rfpt_start_from, also given the other controller's output of the previous cycle u_prev
 * (NAN: unknown): the rate r of the model's acceleration the two outputs show sets the
 * history's third derivative, the ramps of the (q_def, q_real) compartments, and the first
 * integral so that q_des leads q_real by the mismatch at which eq. 15 moves q_def on by r dt
 * per cycle -- RFPT continues at the outputs' rate instead of starting from rest (the
 * bumpless switch of docs/guards.md).  Same status codes (u_prev = +-inf: RFPT_ERR_INPUT).
 */
int rfpt_start_from_prev(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL u_now,
                         RFPT_REAL u_prev, RFPT_REAL q, RFPT_REAL dq, RFPT_REAL ddq,
                         RFPT_REAL q_nom, RFPT_REAL dq_nom, RFPT_REAL ddq_nom);

/* RFPT_OK, or the first problem of the parameter block (enum rfpt_status); never reads past
 * the block. */
int rfpt_params_check(const rfpt_params_t *p);

/* A fresh state: not started; history and filters are set at the first sample (quiet past).
 * Returns rfpt_params_check(p); the state is armed only when it is RFPT_OK. */
int rfpt_init(rfpt_state_t *s, const rfpt_params_t *p);

/*
 * Change the parameters at run time (a retune, a new dt) without a jump in the output: checks
 * the new block p first.  RFPT_OK: the state stays armed, keeps its history, deformation and
 * guard counters; the compartment contents are scaled by tau_new / tau_old (their outputs
 * unchanged), the integrals the new order does not use are dropped, and the first integral
 * absorbs a change of the prescription gains (q_des of eq. 14 at the latest errors unchanged;
 * order >= 3); the previously armed block must still be readable during the call.  Pass p to
 * rfpt_step from the next cycle on.  Otherwise the state is left exactly as it was (keep
 * stepping with the old block) and the status says why.
 */
int rfpt_set_params(rfpt_state_t *s, const rfpt_params_t *p);

/*
 * One RFPT cycle; returns the control input Q (force [N], torque, or the PWM command of the
 * quasi model-free eq. 33) to hold until the next cycle.
 *   q_meas                 sampled position at this instant [m or rad]
 *   dq_meas, ddq_meas      measured velocity/acceleration, read only with
 *                          derivatives = RFPT_DERIVATIVES_MEASURED (pass 0 otherwise)
 *   q_nom, dq_nom, ddq_nom nominal trajectory and its derivatives at this instant
 */
RFPT_REAL rfpt_step(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL q_meas,
                    RFPT_REAL dq_meas, RFPT_REAL ddq_meas, RFPT_REAL q_nom, RFPT_REAL dq_nom,
                    RFPT_REAL ddq_nom);

/*
 * rfpt_step with a measured sample spacing dt_k = t_k - t_(k-1) [s] (a timer or cycle counter
 * read at each control instant; the first call after rfpt_init: the nominal dt): eq. 32a is
 * evaluated on the unequally spaced history (the state keeps the last three spacings), eq.
 * 32b per nominal cycle (docs/conventions.md §3.11); the error integral and the compartments
 * keep the block's nominal dt.
 * The Python loop's timing.controller_dt = "measured".  dt_k not finite and > 0: the last
 * valid output is held and RFPT_FAULT_INVALID_PARAMETERS flagged.  Use one of rfpt_step and
 * rfpt_step_timed for a state, not both.
 */
RFPT_REAL rfpt_step_timed(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL dt_k,
                          RFPT_REAL q_meas, RFPT_REAL dq_meas, RFPT_REAL ddq_meas,
                          RFPT_REAL q_nom, RFPT_REAL dq_nom, RFPT_REAL ddq_nom);

/*
 * Saturation-aware deformation (RFPT anti-windup): tell the controller the input its actuator
 * applied after the latest rfpt_step (read back from the drive: the clipped command, or what a
 * faulty drive delivers), in the units of rfpt_step's output.  When it differs from that
 * output, the next deformation (eq. 15) starts from the acceleration the approximate model
 * maps u_applied to, so that q_def does not run to the false fixed point -K_c under a long
 * saturation.  Not calling it is the paper's controller (the Python anti_windup = false);
 * an equal or non-finite u_applied, an unarmed or unstarted state change nothing.
 */
void rfpt_applied(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL u_applied);

/* PWM duty of eq. 34: min(|Q|, pwm_max) truncated to whole counts; 0 for NaN.  pwm_max < 1
 * (no duty range) is a bad argument: 0, no drive. */
int32_t rfpt_pwm_duty(RFPT_REAL q_cmd, int32_t pwm_max);

/* Signed duty polarity * sign(Q) * rfpt_pwm_duty(Q) in [-pwm_max, pwm_max] (eq. 34);
 * polarity +1 or -1 says whether a positive command drives the motor positively.  A polarity
 * other than +-1 or pwm_max < 1 is a bad argument: 0, no drive. */
int32_t rfpt_pwm_signed(RFPT_REAL q_cmd, int32_t pwm_max, int32_t polarity);

/* Exact ZOH coefficients of a double compartment for time constant tau and period dt [s]
 * (eq. 22, 30), for firmware that changes dt at run time; the exported header already holds
 * them.  Returns 0, or -1 (c untouched) unless tau > 0 and dt > 0 are finite and every
 * coefficient is finite with 1/tau finite and > 0 (rfpt_params_check's rule; an extreme tau,
 * e.g. 1e-320 s, overflows 1/tau or dt/tau). */
int rfpt_compartment_coefficients(RFPT_REAL tau, RFPT_REAL dt, rfpt_compartment_t *c);

/* The gains C(n, l) Lambda^l, l = 1..n, of the prescription of order n (eq. 7; n = 3: eq. 14),
 * as the exported header holds them (bit-equal to Python's prescription_gains in double), for
 * firmware that retunes Lambda at run time (then rfpt_set_params); entries past n are 0.
 * Returns 0, or -1 (gains untouched) unless 1 <= order <= RFPT_MAX_ORDER, Lambda > 0 is finite
 * and every gain is finite and > 0 (rfpt_params_check's rule: no overflow, no underflow). */
int rfpt_prescription_gains(RFPT_REAL lambda, int order, RFPT_REAL gains[RFPT_MAX_ORDER]);

#ifdef __cplusplus
}
#endif

#endif /* RFPT_H */
