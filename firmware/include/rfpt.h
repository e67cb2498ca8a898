/*
 * rfpt.h - portable C99 RFPT adaptive controller for 1..RFPT_MAX_JOINTS joints (Varga,
 * Horvath, Tar, Actuators 2025, 14, 490; the n-joint form: docs/robots.md §1).
 *
 * A transcription of the Python reference rfpt.controllers._rfpt.rfpt_step: the same
 * arithmetic in the same order, so that a double build reproduces the Python controller bit
 * for bit and a float build to a stated tolerance (docs/firmware.md).  One controller serves
 * one axis (n_joints = 1, the paper's controller) and a robot (n joints); the one-axis calls
 * (rfpt_step, rfpt_applied, rfpt_start_from, ...) are the n-joint ones with n = 1.
 *
 * No dynamic allocation, no global state: the parameters live in one const rfpt_params_t
 * (generated from a scenario by `rfpt export c`), the state of each controller instance in one
 * rfpt_state_t owned by the caller.  The structs follow the Python layouts of
 * rfpt.controllers._rfpt_config field by field (PARAMS, JOINT_PARAMS, the vector model's
 * parameters; JOINT_STATE, STATE, DELAYS, the scratch vectors, the rollback copy).
 *
 * Precision: RFPT_REAL is double unless RFPT_USE_FLOAT is defined (then float, with the float
 * math functions).  Do not compile with -ffast-math (the non-finite guards need IEEE semantics)
 * and keep fused multiply-add off (-std=c99 or -ffp-contract=off): bit-equality needs every
 * product rounded as numba rounds it.
 *
 * Compile-time limits (every file of a firmware must be built with the same ones; the
 * generated rfpt_config.h states what its configuration needs and rfpt_params_check refuses a
 * block built against other limits, RFPT_ERR_LAYOUT):
 *   RFPT_MAX_JOINTS          joints of one controller (default 1: a one-axis firmware)
 *   RFPT_MAX_MODEL_SIZE      parameters of the vector model (the arm: 5; a user model's)
 *   RFPT_MAX_DELAY_SAMPLES   longest delay line of the lowpass_delay variant (default 0: the
 *                            variant is not compiled in)
 *
 * One control cycle of one axis, every control period dt (the parameter set's dt, seconds):
 *
 *   static const rfpt_params_t params = RFPT_CONFIG_INIT;   // from rfpt_config.h
 *   static rfpt_state_t ctrl;
 *   if (rfpt_init(&ctrl, &params) != RFPT_OK) halt();       // once: checks the parameters
 *   ...
 *   // at the control instant t_k (timer interrupt):
 *   q   = encoder_count * RFPT_CONFIG_POSITION_PER_COUNT;    // 1. sample the position
 *   rfpt_nominal(t_k, &qn, &dqn, &ddqn);                     // 2. nominal trajectory at t_k
 *   u   = rfpt_step(&params, &ctrl, q, 0, 0, qn, dqn, ddqn); // 3. one RFPT cycle (eq. 14-33)
 *   pwm = rfpt_pwm_signed(u, 255, +1);                       // 4. drive (eq. 34), hold to t_k+1
 *
 * n joints: fault = rfpt_step_n(&params, &ctrl, q, dq, ddq, qn, dqn, ddqn, u) on arrays of n.
 *
 * The outputs are never NaN or inf.  A joint's non-finite sample (an encoder read error) is
 * replaced, for up to RFPT_MAX_SUBSTITUTED consecutive cycles, by the linear extrapolation of
 * its last two (2 q[k-1] - q[k-2]) with its deformation held (the whole vector's in the
 * projection form; fault RFPT_FAULT_NONFINITE_MEASUREMENT); beyond that, or before any valid
 * sample, every joint holds its last valid output (0 before the first), the fault is
 * RFPT_FAULT_MEASUREMENT_LOST and the next complete sample restarts the controller, each
 * joint's eq. 32 history seeded with its last velocity estimate (a quiet past at the very first
 * start).  A cycle whose result is not finite is rolled back (state as before the cycle, last
 * valid outputs, RFPT_FAULT_NONFINITE_OUTPUT).  A joint's non-finite nominal (q_N, dq_N or
 * ddq_N) is bridged the same way, apart from its sample: q_N by the extrapolation of its last
 * two, dq_N and ddq_N by the last plausible ones, its deformation held
 * (RFPT_FAULT_NONFINITE_NOMINAL; the same limit of RFPT_MAX_SUBSTITUTED cycles, counted
 * apart); a timed step's spacing dt_k outside [dt / RFPT_SPACING_RATIO, RFPT_SPACING_RATIO dt]
 * (or not finite and > 0) bridges every joint's sample (RFPT_FAULT_IMPLAUSIBLE_SPACING).
 *
 * Checked API.  rfpt_params_check() validates a parameter block with the rules of the Python
 * RFPTConfig (joint count 1..RFPT_MAX_JOINTS, order 1..RFPT_MAX_ORDER, B_c = +-1, finite
 * positive K_c, A_c, h_limit, dt, known variant, deformation, sigmoid, derivative source and
 * model, finite model and compartment coefficients, every prescription gain of the order finite
 * and > 0, guard bounds); rfpt_init() and rfpt_set_params() call it and arm the state only for
 * a block that passed (the state remembers which block).  A step with a block other than the
 * one its state was armed with (or an unarmed state) holds the last valid outputs (0 before
 * any) and flags RFPT_FAULT_INVALID_PARAMETERS; with the armed block it never reads or writes
 * out of bounds (fuzzed under AddressSanitizer and UndefinedBehaviorSanitizer,
 * tests/test_firmware_safety.py).  Do not modify an armed block in place: build the new one and
 * pass it to rfpt_set_params().
 *
 * Runtime guards (rfpt.controllers._guards, docs/guards.md): the same rules and fault codes as
 * Python.  A joint's implausible jump (its guards.max_jump) is bridged like a NaN sample, and
 * a jump of its nominal q_N beyond the same bound like a NaN nominal
 * (RFPT_FAULT_IMPLAUSIBLE_NOMINAL); a
 * joint's deformation beyond its max_deformation, the largest deviation growing for
 * growth_cycles cycles above growth_floor, a joint's tracking error beyond its max_error, or
 * more than max_saturated_cycles cycles with some |u_j| >= its u_limit switch the adaptation
 * off (plain computed torque, RFPT_FAULT_ADAPTATION_OFF every cycle) for rearm_cycles cycles
 * (0: until rfpt_init).  INFINITY switches a bound off.  Cycle counters are int32_t and stop at
 * INT32_MAX.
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

#ifndef RFPT_MAX_JOINTS
#define RFPT_MAX_JOINTS 1 /* joints of one controller (Python MAX_JOINTS: 64) */
#endif
#ifndef RFPT_MAX_MODEL_SIZE
#define RFPT_MAX_MODEL_SIZE 8 /* parameters of the vector model (rfpt_params_t.vector_model) */
#endif
#ifndef RFPT_MAX_DELAY_SAMPLES
#define RFPT_MAX_DELAY_SAMPLES 0 /* delay line of lowpass_delay (Python MAX_DELAY_SAMPLES 16) */
#endif
#if RFPT_MAX_JOINTS < 1 || RFPT_MAX_JOINTS > 64
#error "RFPT_MAX_JOINTS must be 1..64 (rfpt.controllers MAX_JOINTS)"
#endif
#if RFPT_MAX_MODEL_SIZE < 1 || RFPT_MAX_DELAY_SAMPLES < 0 || RFPT_MAX_DELAY_SAMPLES > 16
#error "RFPT_MAX_MODEL_SIZE must be >= 1 and RFPT_MAX_DELAY_SAMPLES 0..16"
#endif

#define RFPT_HISTORY 4     /* position samples kept for eq. 32b */
#define RFPT_MAX_ORDER 5   /* largest prescription order (eq. 7) */
#define RFPT_MAX_MODEL_PARAMS 5 /* parameters of a joint's built-in model */
#define RFPT_MAX_SUBSTITUTED 5 /* consecutive non-finite samples bridged by extrapolation */
#define RFPT_SPACING_RATIO 16  /* plausible timed spacing: dt / 16 <= dt_k <= 16 dt */
/* a vector model's inverse solved for the accelerations (rfpt_applied, rfpt_start_from): at
 * most this many secant (one joint) or Newton (n joints) steps, until every joint's model input
 * is within the tolerance times 1 + |u_j| of u_j (MODEL_INVERSION_* of _rfpt_config.py; the
 * float build's rounding, about 6e-8, is above Python's 1e-9: there 1e-5) */
#define RFPT_MODEL_INVERSION_ITERATIONS 20
#ifdef RFPT_USE_FLOAT
#define RFPT_MODEL_INVERSION_TOLERANCE 1.0e-5f
#else
#define RFPT_MODEL_INVERSION_TOLERANCE 1.0e-9
#endif

/* --- the packed parameter layout: offsets into the array of rfpt_params_pack (the Python
 * pack_rfpt), generated from rfpt.controllers._rfpt_config by
 * rfpt.export._header.layout_macros (tests/test_firmware_safety.py checks this block) --- */
#define RFPT_P_N_JOINTS 0
#define RFPT_P_VARIANT 1
#define RFPT_P_ORDER 2
#define RFPT_P_DEFORMATION 3
#define RFPT_P_SIGMOID 4
#define RFPT_P_K_C 5
#define RFPT_P_B_C 6
#define RFPT_P_A_C 7
#define RFPT_P_H_LIMIT 8
#define RFPT_P_DT 9
#define RFPT_P_FILTER_POSITION 10
#define RFPT_P_FILTER_VELOCITY 11
#define RFPT_P_DERIVATIVES 12
#define RFPT_P_ADAPTIVE 13
#define RFPT_P_ANTI_WINDUP 14
#define RFPT_P_DELAY 15
#define RFPT_P_SPACING 16
#define RFPT_P_MODEL_KIND 17
#define RFPT_P_MODEL_SIZE 18
#define RFPT_P_MODEL_REF 19
#define RFPT_P_GUARDS 20
#define RFPT_P_JOINTS 24
#define RFPT_PJ_GAINS 0
#define RFPT_PJ_FILTER_QV 5
#define RFPT_PJ_FILTER_ACC 11
#define RFPT_PJ_LOWPASS_QV 17
#define RFPT_PJ_LOWPASS_ACC 20
#define RFPT_PJ_MODEL_KIND 23
#define RFPT_PJ_MODEL 24
#define RFPT_PJ_GUARDS 29
#define RFPT_PJ_SIZE 33
#define RFPT_GG_GROWTH_FLOOR 0
#define RFPT_GG_GROWTH_CYCLES 1
#define RFPT_GG_MAX_SATURATED_CYCLES 2
#define RFPT_GG_REARM_CYCLES 3
#define RFPT_JG_MAX_JUMP 0
#define RFPT_JG_MAX_DEFORMATION 1
#define RFPT_JG_MAX_ERROR 2
#define RFPT_JG_U_LIMIT 3
/* --- end of the generated layout --- */

/* Entries of the packed parameters of n joints and m vector-model parameters. */
#define RFPT_N_PACKED(n, m) (RFPT_P_JOINTS + (n) * RFPT_PJ_SIZE + (m))
#define RFPT_MAX_PACKED RFPT_N_PACKED(RFPT_MAX_JOINTS, RFPT_MAX_MODEL_SIZE)

/* Feedback treatments (rfpt.controllers._rfpt_config.VARIANTS). */
enum rfpt_variant {
    RFPT_VARIANT_EXACT_DELAY = 0,
    RFPT_VARIANT_DOUBLE_COMPARTMENT = 1,
    RFPT_VARIANT_DOUBLE_COMPARTMENT_ALIGNED = 2,
    RFPT_VARIANT_LOWPASS_DELAY = 3 /* first-order low-passes and exact delay lines */
};

/* The deformation over the joints (DEFORMATIONS) and the projection form's sigma (SIGMOIDS). */
enum rfpt_deformation {
    RFPT_DEFORMATION_COMPONENTWISE = 0, /* eq. 15 per joint (one joint: the paper's) */
    RFPT_DEFORMATION_PROJECTION = 1     /* docs/robots.md §1, eqs. 2.7-2.10 */
};
enum rfpt_sigmoid { RFPT_SIGMOID_TANH = 0, RFPT_SIGMOID_RATIONAL = 1 /* x / (1 + |x|) */ };

/* Velocity/acceleration source (rfpt.controllers._common.DERIVATIVE_SOURCES). */
enum rfpt_derivatives {
    RFPT_DERIVATIVES_BACKWARD = 0, /* eq. 32a/32b on the sampled positions (an encoder) */
    RFPT_DERIVATIVES_MEASURED = 1  /* dq_meas, ddq_meas given each cycle */
};

/* The approximate model Psi~ (rfpt.controllers._rfpt_config MODEL_*). */
enum rfpt_model_kind {
    RFPT_MODEL_JOINTS = 0, /* each joint its built-in one-axis model (enum rfpt_joint_model) */
    RFPT_MODEL_ARM2 = 1,   /* the closed-form benchmark arm (2 joints; vector_model = a1..a4,
                              fv) */
    RFPT_MODEL_USER = 2,   /* the vector model hook model_fn (vector_model: its parameters) */
    RFPT_MODEL_PYTHON = 3, /* Python only (refused) */
    RFPT_MODEL_NONE = 4,   /* no model: the outputs are the deformed accelerations */
    RFPT_MODEL_TABLE = 5   /* a rigid-body table's RNEA (Python for now: refused) */
};

/* A joint's built-in model (rfpt.plants.MODEL_*; JOINT_MODELS). */
enum rfpt_joint_model {
    RFPT_JOINT_MODEL_VAN_DER_POL = 0, /* eq. 31 inverted; model = {k, a, b1, b2, m} */
    RFPT_JOINT_MODEL_AFFINE = 1       /* eq. 33, Q = A_m q_def + B_m; model = {A_m, B_m} */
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
    RFPT_FAULT_INVALID_PARAMETERS = 10,
    RFPT_FAULT_IMPLAUSIBLE_SPACING = 11,
    RFPT_FAULT_NONFINITE_NOMINAL = 12,
    RFPT_FAULT_IMPLAUSIBLE_NOMINAL = 13
};
#define RFPT_FAULT_MAX RFPT_FAULT_IMPLAUSIBLE_NOMINAL /* the largest fault code */

/* What rfpt_params_check() found wrong (the first field that fails), RFPT_OK otherwise. */
enum rfpt_status {
    RFPT_OK = 0,
    RFPT_ERR_NULL = 1,        /* a NULL pointer */
    RFPT_ERR_VARIANT = 2,     /* variant not one of enum rfpt_variant (lowpass_delay: builds
                                 with RFPT_MAX_DELAY_SAMPLES >= 1) */
    RFPT_ERR_ORDER = 3,       /* order outside 1..RFPT_MAX_ORDER */
    RFPT_ERR_K_C = 4,         /* K_c not finite and > 0 */
    RFPT_ERR_B_C = 5,         /* B_c not -1 or +1 */
    RFPT_ERR_A_C = 6,         /* A_c not finite and > 0 */
    RFPT_ERR_DT = 7,          /* dt not finite and > 0, or spacing not 0 */
    RFPT_ERR_FLAG = 8,        /* filter_position, filter_velocity, adaptive or anti_windup not
                                 0 or 1 */
    RFPT_ERR_DERIVATIVES = 9, /* derivatives not one of enum rfpt_derivatives */
    RFPT_ERR_MODEL = 10,      /* model kind unknown, Python only, without its hook, the arm
                                 with other than 2 joints or 5 parameters, a joint's model kind
                                 unknown, or model_size outside 0..RFPT_MAX_MODEL_SIZE */
    RFPT_ERR_COEFFICIENTS = 11, /* a model parameter or compartment (low-pass) coefficient not
                                 * finite, or a compartment's inv_tau not > 0 */
    RFPT_ERR_GUARDS = 12,     /* a guard bound NaN or <= 0, or a cycle count out of range */
    RFPT_ERR_NOT_ARMED = 13,  /* rfpt_start_from: the state is not armed with this block */
    RFPT_ERR_INPUT = 14,      /* rfpt_start_from: a non-finite argument (ddq, u_prev: NaN
                                 allowed); rfpt_params_unpack: a bad packed array */
    RFPT_ERR_GAINS = 15,      /* a prescription gain gains[l - 1], l <= order, not finite and
                               * > 0 (Lambda > 0, eq. 7), or one past the order not finite */
    RFPT_ERR_JOINTS = 16,     /* n_joints outside 1..RFPT_MAX_JOINTS; rfpt_set_params: another
                                 joint count than the running controller's */
    RFPT_ERR_DEFORMATION = 17, /* deformation or sigmoid unknown, h_limit not finite and > 0 */
    RFPT_ERR_DELAY = 18,      /* delay outside 0..RFPT_MAX_DELAY_SAMPLES; rfpt_set_params: a
                                 change of the running lowpass_delay's delay or variant */
    RFPT_ERR_LAYOUT = 19      /* struct_size is not this build's sizeof(rfpt_params_t): the
                                 block was compiled with other limits (RFPT_MAX_*) or
                                 precision than rfpt.c */
};

/*
 * The vector model hook (RFPT_MODEL_USER): the control inputs u[0..n) that, by the model,
 * realize the accelerations ddq at velocities dq and positions q (eq. 2a/3b; the Python
 * model_fn(p, ddq, dq, q, u)); params = rfpt_params_t.vector_model (model_size entries), ctx =
 * rfpt_params_t.model_ctx.
 */
typedef void (*rfpt_model_fn)(const RFPT_REAL *params, int n, const RFPT_REAL *ddq,
                              const RFPT_REAL *dq, const RFPT_REAL *q, RFPT_REAL *u, void *ctx);

/* Exact (zero-order-hold) coefficients of one double compartment over one period (eq. 22, 30):
 * Phi = e^(-dt/tau) [[1, 0], [dt/tau, 1]], Gamma = tau [P(1, dt/tau), P(2, dt/tau)]. */
typedef struct {
    RFPT_REAL phi00, phi10, phi11, gamma0, gamma1;
    RFPT_REAL inv_tau; /* 1/tau [1/s]: the output is S_2 / tau (eq. 29) */
} rfpt_compartment_t;

/* One compartment (eq. 22a), the first-order low-pass of lowpass_delay: output S_1 / tau. */
typedef struct {
    RFPT_REAL phi, gamma, inv_tau;
} rfpt_lowpass_t;

/* The guards over all joints; field order = rfpt.controllers._guards.GLOBAL_GUARDS.  Bounds
 * > 0 (INFINITY: off); growth_cycles, max_saturated_cycles >= 1; rearm_cycles >= 0. */
typedef struct {
    RFPT_REAL growth_floor;       /* max_j |q_def_j - q_des_j| above which growth trips */
    int32_t growth_cycles;        /* consecutive growing cycles that trip */
    int32_t max_saturated_cycles; /* consecutive saturated cycles tolerated */
    int32_t rearm_cycles;         /* cycles in the fallback before the adaptation re-arms */
} rfpt_guards_t;

/* A joint's guard bounds; field order = JOINT_GUARDS.  > 0, INFINITY: off. */
typedef struct {
    RFPT_REAL max_jump;        /* largest plausible |q_k - (2 q_(k-1) - q_(k-2))| */
    RFPT_REAL max_deformation; /* largest plausible |q_def - q_des| */
    RFPT_REAL max_error;       /* largest plausible tracking error |e| */
    RFPT_REAL u_limit;         /* |u| counted as saturated */
} rfpt_joint_guards_t;

/* A joint's parameters; field order = rfpt.controllers._rfpt_config.JOINT_PARAMS. */
typedef struct {
    RFPT_REAL gains[RFPT_MAX_ORDER]; /* C(n, l) Lambda^l, l = 1..order (eq. 7, 14) */
    rfpt_compartment_t filter_qv;    /* compartments on q, dq (and q_N, dq_N when aligned) */
    rfpt_compartment_t filter_acc;   /* compartments on the (q_def, q_real) pair */
    rfpt_lowpass_t lowpass_qv;       /* lowpass_delay: the low-passes on q, dq */
    rfpt_lowpass_t lowpass_acc;      /* lowpass_delay: the low-passes on the pair */
    int32_t model_kind;              /* RFPT_MODEL_JOINTS: enum rfpt_joint_model */
    RFPT_REAL model[RFPT_MAX_MODEL_PARAMS];
    rfpt_joint_guards_t guards;
} rfpt_joint_params_t;

/* Parameters; field order = rfpt.controllers._rfpt_config.PARAMS, the joint blocks, the vector
 * model's parameters (a fixed array: a block is copied whole, e.g. into a link's RAM copy or an
 * FMU state); struct_size, model_fn and model_ctx are C only. */
typedef struct {
    uint32_t struct_size;     /* sizeof(rfpt_params_t) of the build that made the block */
    int32_t n_joints;         /* 1..RFPT_MAX_JOINTS */
    int32_t variant;          /* enum rfpt_variant */
    int32_t order;            /* prescription order, 1..RFPT_MAX_ORDER (3: eq. 14) */
    int32_t deformation;      /* enum rfpt_deformation */
    int32_t sigmoid;          /* enum rfpt_sigmoid (projection form) */
    RFPT_REAL k_c;            /* K_c of eq. 15 [acceleration units] */
    RFPT_REAL b_c;            /* B_c of eq. 15, -1 or +1 */
    RFPT_REAL a_c;            /* A_c of eq. 15 [1/acceleration units] */
    RFPT_REAL h_limit;        /* projection form: below this |h| the deformation is held */
    RFPT_REAL dt;             /* control period [s] */
    int32_t filter_position;  /* compartment on q for the error rule (filtered variants) */
    int32_t filter_velocity;  /* compartment on dq for the error rule (filtered variants) */
    int32_t derivatives;      /* enum rfpt_derivatives */
    int32_t adaptive;         /* 1: deformation eq. 15 (RFPT); 0: q_def = q_des (plain CTC) */
    int32_t anti_windup;      /* 1: rfpt_applied sets the previous q_def (0: it is ignored) */
    int32_t delay;            /* lowpass_delay: delay line length [samples] */
    RFPT_REAL spacing;        /* 0 (the spacing of a timed step is rfpt_step_timed's dt_k) */
    int32_t model_kind;       /* enum rfpt_model_kind */
    int32_t model_size;       /* entries of vector_model, 0..RFPT_MAX_MODEL_SIZE */
    int32_t model_ref;        /* Python only (0) */
    rfpt_guards_t guards;     /* the guards over all joints */
    rfpt_joint_params_t joint[RFPT_MAX_JOINTS];
    RFPT_REAL vector_model[RFPT_MAX_MODEL_SIZE]; /* the vector model's parameters */
    rfpt_model_fn model_fn;   /* RFPT_MODEL_USER: the model (else NULL) */
    void *model_ctx;          /* handed to model_fn */
} rfpt_params_t;

/* Internal signals of a joint's latest cycle (rfpt.controllers._common.DIAGNOSTIC_NAMES). */
typedef struct {
    RFPT_REAL q_used, dq_raw, dq_used, ddq_raw, ddq_real_used, ddq_des, ddq_def, ddq_def_used;
    int32_t fault; /* enum rfpt_fault */
} rfpt_diag_t;

/* A joint's state; field order = JOINT_STATE (its diagnostics first). */
typedef struct {
    rfpt_diag_t diag;
    RFPT_REAL hist[RFPT_HISTORY]; /* positions, newest first */
    RFPT_REAL u_last;             /* last valid output */
    RFPT_REAL def_prev;           /* q_def of the previous cycle */
    RFPT_REAL integrals[RFPT_MAX_ORDER - 2]; /* int e, int int e, ... */
    RFPT_REAL f_q[2], f_dq[2], f_qn[2], f_dqn[2], f_def[2], f_real[2]; /* [S_1, S_2] each */
    int32_t missed;               /* consecutive non-finite (or implausible) samples */
    RFPT_REAL e_last;             /* e = q_ref - q_used of the latest cycle (bumpless updates) */
    RFPT_REAL de_last;            /* de = dq_ref - dq_used of the latest cycle */
    RFPT_REAL q_in, dq_in, ddq_in; /* the cycle's sample, or its substitute */
    int32_t sample_fault;         /* the joint's front-end fault of the cycle */
    RFPT_REAL qn_hist[2];         /* nominal q_N of the cycle and the previous (or substitutes) */
    RFPT_REAL dqn_in, ddqn_in;    /* the cycle's nominal dq_N, ddq_N (or the last plausible) */
    int32_t nominal_missed;       /* consecutive non-finite (or implausible) nominal samples */
} rfpt_joint_state_t;

/* The state over all joints; field order = STATE. */
typedef struct {
    int32_t started;
    int32_t fallback;             /* > 0: adaptation off, cycles since the divergence fault */
    int32_t growth;               /* consecutive cycles of growing max_j |q_def_j - q_des_j| */
    RFPT_REAL deviation;          /* max_j |q_def_j - q_des_j| of the previous cycle */
    int32_t saturated;            /* consecutive saturated cycles */
    int32_t error_hold;           /* 1: tracking-error guard waits since a re-arm for |e| back in */
    int32_t substituted;          /* 1: some joint's sample was substituted in the latest cycle */
    RFPT_REAL h_norm;             /* |h| of the latest projection-form deformation */
    int32_t fault;                /* fault code of the cycle */
    RFPT_REAL hist_dt[RFPT_HISTORY - 1]; /* spacings t0 - t1, t1 - t2, t2 - t3 (timed steps) */
} rfpt_global_state_t;

/* The delay lines of lowpass_delay of one joint (DELAYS; entry `delay` of each holds the
 * write position). */
typedef struct {
    RFPT_REAL delay_q[RFPT_MAX_DELAY_SAMPLES + 1], delay_dq[RFPT_MAX_DELAY_SAMPLES + 1];
    RFPT_REAL delay_def[RFPT_MAX_DELAY_SAMPLES + 1], delay_real[RFPT_MAX_DELAY_SAMPLES + 1];
} rfpt_delays_t;

/* What a cycle updates (and rolls back when its result is not finite). */
typedef struct {
    rfpt_joint_state_t joint[RFPT_MAX_JOINTS];
    rfpt_global_state_t global;
    rfpt_delays_t delays[RFPT_MAX_JOINTS];
} rfpt_core_t;

/* Scratch of a vector model call: ddq, dq, q, u of n joints, then the workspace of a numerical
 * inverse (4 n + n^2 entries; rfpt.controllers._rfpt_config.scratch_size). */
#define RFPT_SCRATCH_SIZE (8 * RFPT_MAX_JOINTS + RFPT_MAX_JOINTS * RFPT_MAX_JOINTS)

/* One controller instance. */
typedef struct {
    rfpt_core_t core;
    RFPT_REAL scratch[RFPT_SCRATCH_SIZE];
    rfpt_core_t backup;         /* the pre-cycle copy of a cycle (rollback) */
    const rfpt_params_t *armed; /* the block rfpt_init/rfpt_set_params checked; NULL: none */
} rfpt_state_t;

/* --- parameters ------------------------------------------------------------------------ */

/* RFPT_OK, or the first problem of the parameter block (enum rfpt_status); never reads past
 * the block. */
int rfpt_params_check(const rfpt_params_t *p);

/* rfpt_params_check, also telling which joint's block failed (*joint; -1: a global field). */
int rfpt_params_check_joint(const rfpt_params_t *p, int *joint);

/* The block in the packed order of the Python pack_rfpt (RFPT_P_*, then RFPT_PJ_* per joint,
 * then the vector model), as double; returns the number of entries written
 * (RFPT_N_PACKED(n_joints, model_size)), or 0 when that exceeds cap or n_joints, model_size
 * are out of range. */
size_t rfpt_params_pack(const rfpt_params_t *p, double *out, size_t cap);

/* The inverse: a block from n packed entries (struct_size set, model_fn and model_ctx NULL).
 * Returns RFPT_OK, or RFPT_ERR_JOINTS / RFPT_ERR_MODEL when n_joints / model_size are out of
 * range, RFPT_ERR_INPUT when n is not their entry count or an integer field is not a whole
 * number within int32_t (then *p is unspecified).  It does not check the block: call
 * rfpt_params_check. */
int rfpt_params_unpack(rfpt_params_t *p, const double *in, size_t n);

/* --- controller ------------------------------------------------------------------------ */

/* A fresh state: not started; history and filters are set at the first sample (quiet past).
 * Returns rfpt_params_check(p); the state is armed only when it is RFPT_OK. */
int rfpt_init(rfpt_state_t *s, const rfpt_params_t *p);

/*
 * Change the parameters at run time (a retune, a new dt) without a jump in the outputs: checks
 * the new block p first.  RFPT_OK: the state stays armed, keeps its history, deformation and
 * guard counters; every joint's compartment (low-pass) contents are scaled by tau_new /
 * tau_old (their outputs unchanged), the integrals the new order does not use are dropped, and
 * the first integral absorbs a change of the prescription gains (q_des of eq. 14 at the latest
 * errors unchanged; order >= 3; rfpt.controllers._rfpt_start.rfpt_rederive); the previously
 * armed block must still be readable during the call.  Pass p to the steps from the next cycle
 * on.  Otherwise (a bad block, another joint count, a lowpass_delay with another delay or
 * variant) the state is left exactly as it was and the status says why.
 */
int rfpt_set_params(rfpt_state_t *s, const rfpt_params_t *p);

/*
 * One RFPT cycle of n = p->n_joints joints; writes the control inputs u[0..n) (force [N],
 * torque, or the PWM command of eq. 33; RFPT_MODEL_NONE: the deformed accelerations) to hold
 * until the next cycle and returns the cycle's fault (enum rfpt_fault; each joint's own in
 * s->core.joint[j].diag.fault).
 *   q                  sampled positions at this instant [m or rad]
 *   dq, ddq            measured velocities/accelerations, read only with derivatives =
 *                      RFPT_DERIVATIVES_MEASURED (may then be NULL otherwise)
 *   q_nom, dq_nom, ddq_nom  nominal trajectory and its derivatives at this instant
 */
int rfpt_step_n(const rfpt_params_t *p, rfpt_state_t *s, const RFPT_REAL *q,
                const RFPT_REAL *dq, const RFPT_REAL *ddq, const RFPT_REAL *q_nom,
                const RFPT_REAL *dq_nom, const RFPT_REAL *ddq_nom, RFPT_REAL *u);

/*
 * rfpt_step_n with a measured sample spacing dt_k = t_k - t_(k-1) [s] (a timer or cycle
 * counter read at each control instant; the first call after rfpt_init: the nominal dt): eq.
 * 32a is evaluated on the unequally spaced history (the state keeps the last three spacings),
 * eq. 32b per nominal cycle (docs/conventions.md §3.11); the error integral and the
 * compartments keep the block's nominal dt.  The Python Controller.step(..., spacing=dt_k).
 * dt_k outside [dt / RFPT_SPACING_RATIO, RFPT_SPACING_RATIO dt], or not finite and > 0: the
 * instant is not to be trusted; every joint's sample is bridged (as a NaN sample, the history
 * records dt for it) and RFPT_FAULT_IMPLAUSIBLE_SPACING flagged.  Use one of the plain and the
 * timed step for a state, not both.
 */
int rfpt_step_timed_n(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL dt_k,
                      const RFPT_REAL *q, const RFPT_REAL *dq, const RFPT_REAL *ddq,
                      const RFPT_REAL *q_nom, const RFPT_REAL *dq_nom,
                      const RFPT_REAL *ddq_nom, RFPT_REAL *u);

/*
 * Saturation-aware deformation (RFPT anti-windup, p->anti_windup = 1): tell the controller the
 * inputs its actuators applied after the latest step (read back from the drives), in the units
 * of the step's outputs.  When they differ from those outputs, the next deformation (eq. 15)
 * starts from the accelerations the approximate model maps u_applied to (closed form for the
 * built-in models and the arm; the secant (one joint) or Newton (n joints) method for the
 * model hook), so that q_def does not run to the false fixed point -K_c under a long
 * saturation.  anti_windup = 0, equal or non-finite inputs, an unarmed or unstarted state
 * change nothing.
 */
void rfpt_applied_n(const rfpt_params_t *p, rfpt_state_t *s, const RFPT_REAL *u_applied);

/*
 * Bumpless start: take over mid-motion from another controller (call it at the switch instant
 * instead of a step, on a state armed with p; steps from the next cycle on), per joint: u_now
 * the other controller's outputs now, q the samples, dq velocity estimates (eq. 32a on the
 * last three samples), ddq the realized accelerations (eq. 32b on the last four; NAN: the
 * model's accelerations for u_now), u_prev the other controller's outputs of the previous
 * cycle (NAN: unknown; may be NULL: all unknown).  RFPT starts where its own run along the
 * motion would be (rfpt.controllers._rfpt_start.rfpt_start_from; docs/guards.md "Bumpless
 * start").  Returns RFPT_OK (the outputs of this instant are u_now), RFPT_ERR_NULL,
 * RFPT_ERR_NOT_ARMED or RFPT_ERR_INPUT (a non-finite argument: state untouched; a model whose
 * inverse does not reach u_now: the state reset, not started).
 */
int rfpt_start_from_n(const rfpt_params_t *p, rfpt_state_t *s, const RFPT_REAL *u_now,
                      const RFPT_REAL *q, const RFPT_REAL *dq, const RFPT_REAL *ddq,
                      const RFPT_REAL *q_nom, const RFPT_REAL *dq_nom,
                      const RFPT_REAL *ddq_nom, const RFPT_REAL *u_prev);

/* --- one axis (n_joints = 1): the calls above on one joint --------------------------------
 * A block with another joint count is refused like an unarmed one (the step holds its output
 * and flags RFPT_FAULT_INVALID_PARAMETERS, rfpt_start_from returns RFPT_ERR_NOT_ARMED). */

/* One cycle; returns the control input (see rfpt_step_n; pass dq_meas = ddq_meas = 0 unless
 * derivatives = RFPT_DERIVATIVES_MEASURED). */
RFPT_REAL rfpt_step(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL q_meas,
                    RFPT_REAL dq_meas, RFPT_REAL ddq_meas, RFPT_REAL q_nom, RFPT_REAL dq_nom,
                    RFPT_REAL ddq_nom);

/* One cycle with the measured spacing dt_k [s] (see rfpt_step_timed_n). */
RFPT_REAL rfpt_step_timed(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL dt_k,
                          RFPT_REAL q_meas, RFPT_REAL dq_meas, RFPT_REAL ddq_meas,
                          RFPT_REAL q_nom, RFPT_REAL dq_nom, RFPT_REAL ddq_nom);

/* The input the actuator applied (see rfpt_applied_n). */
void rfpt_applied(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL u_applied);

/* Bumpless start without the previous output (see rfpt_start_from_n). */
int rfpt_start_from(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL u_now, RFPT_REAL q,
                    RFPT_REAL dq, RFPT_REAL ddq, RFPT_REAL q_nom, RFPT_REAL dq_nom,
                    RFPT_REAL ddq_nom);

/* Bumpless start also given the other controller's previous output u_prev (NAN: unknown). */
int rfpt_start_from_prev(const rfpt_params_t *p, rfpt_state_t *s, RFPT_REAL u_now,
                         RFPT_REAL u_prev, RFPT_REAL q, RFPT_REAL dq, RFPT_REAL ddq,
                         RFPT_REAL q_nom, RFPT_REAL dq_nom, RFPT_REAL ddq_nom);

/* --- blocks for firmware that derives parameters at run time ---------------------------- */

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

/* The closed-form benchmark arm and its trigonometry: compiled in builds for 2 or more joints
 * (RFPT_MAX_JOINTS >= 2; a one-axis build refuses the arm model, 2 joints), or with
 * -DRFPT_WITH_ARM=1. */
#ifndef RFPT_WITH_ARM
#define RFPT_WITH_ARM (RFPT_MAX_JOINTS >= 2)
#endif
#if RFPT_MAX_JOINTS >= 2 && !RFPT_WITH_ARM
#error "RFPT_WITH_ARM: the arm model of an n-joint build needs it"
#endif
#if RFPT_WITH_ARM
/* (sin x, cos x), x [rad], of the arm model: in double, fdlibm's algorithm with IEEE basic
 * operations only, bit-equal to rfpt._trig.sincos on every IEEE-754 target built without
 * FMA contraction, platform-independent for |x| <= 1.6e6 (beyond: the C library's sin/cos); in
 * the float build, the C library's sinf/cosf. */
void rfpt_sincos(RFPT_REAL x, RFPT_REAL *s, RFPT_REAL *c);

/* The closed-form benchmark arm (docs/robots.md §3; rfpt.plants._arm2): joint torques for the
 * accelerations (inverse) and accelerations under the torques (forward); a = its 5 parameters
 * a1..a4 [kg m^2], fv [N m s]. */
void rfpt_arm2_inverse(const RFPT_REAL *a, RFPT_REAL q2, RFPT_REAL dq1, RFPT_REAL dq2,
                       RFPT_REAL ddq1, RFPT_REAL ddq2, RFPT_REAL *tau1, RFPT_REAL *tau2);
void rfpt_arm2_forward(const RFPT_REAL *a, RFPT_REAL q2, RFPT_REAL dq1, RFPT_REAL dq2,
                       RFPT_REAL tau1, RFPT_REAL tau2, RFPT_REAL *ddq1, RFPT_REAL *ddq2);

#endif /* RFPT_WITH_ARM */

#ifdef __cplusplus
}
#endif

#endif /* RFPT_H */
