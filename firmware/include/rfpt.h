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
 *   rfpt_init(&ctrl);                                        // once, before the first cycle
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
 * fault is RFPT_FAULT_MEASUREMENT_LOST and the next valid sample restarts from a quiet past.  A
 * cycle whose result is not finite is discarded (state unchanged, last valid output returned,
 * RFPT_FAULT_NONFINITE_OUTPUT).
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
    RFPT_FAULT_MEASUREMENT_LOST = 3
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

/* Parameters; field order = the Python parameter layout P_* (rfpt.controllers._rfpt). */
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
    rfpt_model_fn model_fn;   /* optional hook, NULL: model_kind */
} rfpt_params_t;

/* Internal signals of the latest cycle (rfpt.controllers._common.DIAGNOSTIC_NAMES). */
typedef struct {
    RFPT_REAL q_used, dq_raw, dq_used, ddq_raw, ddq_real_used, ddq_des, ddq_def, ddq_def_used;
    int32_t fault; /* enum rfpt_fault */
} rfpt_diag_t;

/* What one cycle updates; committed only when the cycle's result is finite. */
typedef struct {
    RFPT_REAL hist[RFPT_HISTORY]; /* positions, newest first */
    int32_t started;
    RFPT_REAL u_last;             /* last valid output */
    RFPT_REAL def_prev;           /* q_def of the previous cycle */
    RFPT_REAL integrals[RFPT_MAX_ORDER - 2]; /* int e, int int e, ... */
    RFPT_REAL f_q[2], f_dq[2], f_qn[2], f_dqn[2], f_def[2], f_real[2]; /* [S_1, S_2] each */
    int32_t missed;               /* consecutive non-finite samples */
} rfpt_core_t;

/* One controller instance (the diagnostics are state too: a substituted sample reuses the
 * previous cycle's estimates). */
typedef struct {
    rfpt_core_t core;
    rfpt_diag_t diag;
} rfpt_state_t;

/* A fresh state: not started; history and filters are set at the first sample (quiet past). */
void rfpt_init(rfpt_state_t *s);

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

/* PWM duty of eq. 34: min(|Q|, pwm_max) truncated to whole counts; 0 for NaN. */
int32_t rfpt_pwm_duty(RFPT_REAL q_cmd, int32_t pwm_max);

/* Signed duty polarity * sign(Q) * rfpt_pwm_duty(Q) in [-pwm_max, pwm_max] (eq. 34);
 * polarity +1 or -1 says whether a positive command drives the motor positively. */
int32_t rfpt_pwm_signed(RFPT_REAL q_cmd, int32_t pwm_max, int32_t polarity);

/* Exact ZOH coefficients of a double compartment for time constant tau and period dt [s]
 * (eq. 22, 30), for firmware that changes dt at run time; the exported header already holds
 * them.  Returns 0, or -1 (c untouched) unless tau > 0 and dt > 0. */
int rfpt_compartment_coefficients(RFPT_REAL tau, RFPT_REAL dt, rfpt_compartment_t *c);

#ifdef __cplusplus
}
#endif

#endif /* RFPT_H */
