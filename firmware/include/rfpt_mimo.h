/*
 * rfpt_mimo.h - the n-joint RFPT controller (rfpt.robots, docs/robots.md), C99.
 *
 * Mirrors rfpt.robots._controller.joint_rfpt_step operation for operation, on the same flat
 * arrays: the parameters are JointRFPTConfig.pack() (RFPT_MIMO_REAL), the state starts as
 * zeros of rfpt_mimo_state_size(n) entries and is updated in place.  No heap, no globals.
 *
 * One control cycle:
 *     int fault = rfpt_mimo_step(params, state, q, q_nom, dq_nom, ddq_nom, tau, model, ctx);
 * q, q_nom, dq_nom, ddq_nom, tau: n joints each.  The approximate model maps the deformed
 * accelerations to torques: pass a function (model by function pointer), or NULL to use the
 * parameters' model kind (RFPT_MIMO_MODEL_ARM2: the closed-form benchmark arm built in;
 * RFPT_MIMO_MODEL_EXTERNAL: tau = the deformed accelerations, for the caller to map).
 *
 * The layout constants below are generated from rfpt.robots._controller's Layouts; a test
 * (tests/test_robots_firmware.py) checks them against Python.
 *
 * Precision: RFPT_MIMO_REAL is double (bit-equal to Python) unless RFPT_USE_FLOAT is defined
 * (then float, for single-precision FPUs, to the tolerance docs/robots.md states; the arrays
 * are then float too: JointRFPTConfig.pack() rounded to float).
 */
#ifndef RFPT_MIMO_H
#define RFPT_MIMO_H

#include <stddef.h>

#ifdef RFPT_USE_FLOAT
typedef float RFPT_MIMO_REAL;
#define RFPT_MIMO_C(x) x##f
#else
typedef double RFPT_MIMO_REAL;
#define RFPT_MIMO_C(x) x
#endif

#define RFPT_MAX_JOINTS 16
#define RFPT_MIMO_MAX_ORDER 5
#define RFPT_MIMO_HISTORY 4

#define RFPT_MIMO_MODEL_EXTERNAL 0
#define RFPT_MIMO_MODEL_ARM2 1

#define RFPT_MIMO_FAULT_NONE 0
#define RFPT_MIMO_FAULT_NONFINITE_MEASUREMENT 1
#define RFPT_MIMO_FAULT_NONFINITE_OUTPUT 2
#define RFPT_MIMO_FAULT_MEASUREMENT_LOST 3
#define RFPT_MIMO_FAULT_IMPLAUSIBLE_MEASUREMENT 4
#define RFPT_MIMO_FAULT_DEFORMATION_BOUND 5
#define RFPT_MIMO_FAULT_DEFORMATION_DIVERGING 6
#define RFPT_MIMO_FAULT_TRACKING_ERROR 7
#define RFPT_MIMO_FAULT_SATURATED 8
#define RFPT_MIMO_FAULT_ADAPTATION_OFF 9
#define RFPT_MIMO_MAX_SUBSTITUTED 5

/* global parameters */
#define RFPT_MIMO_P_N_JOINTS 0
#define RFPT_MIMO_P_VARIANT 1
#define RFPT_MIMO_P_ORDER 2
#define RFPT_MIMO_P_DEFORMATION 3
#define RFPT_MIMO_P_SIGMOID 4
#define RFPT_MIMO_P_K_C 5
#define RFPT_MIMO_P_B_C 6
#define RFPT_MIMO_P_A_C 7
#define RFPT_MIMO_P_DT 8
#define RFPT_MIMO_P_H_LIMIT 9
#define RFPT_MIMO_P_FILTER_POSITION 10
#define RFPT_MIMO_P_FILTER_VELOCITY 11
#define RFPT_MIMO_P_ADAPTIVE 12
#define RFPT_MIMO_P_MODEL_KIND 13
#define RFPT_MIMO_P_MODEL 14
#define RFPT_MIMO_P_FILTER_QV 19
#define RFPT_MIMO_P_FILTER_ACC 25
#define RFPT_MIMO_P_GUARDS 31
#define RFPT_MIMO_P_SIZE 39

/* per-joint parameters, at RFPT_MIMO_P_SIZE + j * RFPT_MIMO_PJ_SIZE */
#define RFPT_MIMO_PJ_GAINS 0
#define RFPT_MIMO_PJ_SISO_MODEL_KIND 5
#define RFPT_MIMO_PJ_SISO_MODEL 6
#define RFPT_MIMO_PJ_SIZE 11

/* global state */
#define RFPT_MIMO_S_FAULT 0
#define RFPT_MIMO_S_H_NORM 1
#define RFPT_MIMO_S_STARTED 2
#define RFPT_MIMO_S_SUBSTITUTED 3
#define RFPT_MIMO_S_FALLBACK 4
#define RFPT_MIMO_S_GROWTH 5
#define RFPT_MIMO_S_DEVIATION 6
#define RFPT_MIMO_S_SATURATED 7
#define RFPT_MIMO_S_ERROR_HOLD 8
#define RFPT_MIMO_S_SIZE 9

/* per-joint state, at RFPT_MIMO_S_SIZE + j * RFPT_MIMO_J_SIZE */
#define RFPT_MIMO_J_Q_USED 0
#define RFPT_MIMO_J_DQ_RAW 1
#define RFPT_MIMO_J_DQ_USED 2
#define RFPT_MIMO_J_DDQ_RAW 3
#define RFPT_MIMO_J_DDQ_REAL_USED 4
#define RFPT_MIMO_J_DDQ_DES 5
#define RFPT_MIMO_J_DDQ_DEF 6
#define RFPT_MIMO_J_DDQ_DEF_USED 7
#define RFPT_MIMO_J_FAULT 8
#define RFPT_MIMO_J_Q_IN 9
#define RFPT_MIMO_J_HIST 10
#define RFPT_MIMO_J_INTEGRALS 14
#define RFPT_MIMO_J_F_Q 17
#define RFPT_MIMO_J_F_DQ 19
#define RFPT_MIMO_J_F_QN 21
#define RFPT_MIMO_J_F_DQN 23
#define RFPT_MIMO_J_F_DEF 25
#define RFPT_MIMO_J_F_REAL 27
#define RFPT_MIMO_J_DEF_PREV 29
#define RFPT_MIMO_J_U_LAST 30
#define RFPT_MIMO_J_MISSED 31
#define RFPT_MIMO_J_SIZE 32

/* runtime guards (rfpt.controllers.Guards.pack), at RFPT_MIMO_P_GUARDS */
#define RFPT_MIMO_G_MAX_JUMP 0
#define RFPT_MIMO_G_MAX_DEFORMATION 1
#define RFPT_MIMO_G_GROWTH_FLOOR 2
#define RFPT_MIMO_G_GROWTH_CYCLES 3
#define RFPT_MIMO_G_MAX_ERROR 4
#define RFPT_MIMO_G_U_LIMIT 5
#define RFPT_MIMO_G_MAX_SATURATED 6
#define RFPT_MIMO_G_REARM_CYCLES 7
/* arm2 model parameters (at RFPT_MIMO_P_MODEL): a1, a2, a3, a4 [kg m^2], fv [N m s] */
#define RFPT_MIMO_ARM2_A1 0
#define RFPT_MIMO_ARM2_A2 1
#define RFPT_MIMO_ARM2_A3 2
#define RFPT_MIMO_ARM2_A4 3
#define RFPT_MIMO_ARM2_FV 4

/* The approximate model: tau = H~(q) ddq + n~(q, dq) for n joints; ctx is the caller's. */
typedef void (*rfpt_mimo_model_fn)(int n, const RFPT_MIMO_REAL *q, const RFPT_MIMO_REAL *dq,
                                   const RFPT_MIMO_REAL *ddq, RFPT_MIMO_REAL *tau, void *ctx);

size_t rfpt_mimo_params_size(int n_joints);
size_t rfpt_mimo_state_size(int n_joints);

/* (sin x, cos x), x [rad]: in double, fdlibm's algorithm with IEEE basic operations only,
 * bit-equal to rfpt.robots._trig.sincos on every IEEE-754 target built without FMA
 * contraction, platform-independent for |x| <= 1.6e6 (beyond: the C library's sin/cos); in
 * the float build, the C library's sinf/cosf. */
void rfpt_mimo_sincos(RFPT_MIMO_REAL x, RFPT_MIMO_REAL *s, RFPT_MIMO_REAL *c);

/* The closed-form benchmark arm's inverse dynamics (docs/robots.md §3); p = its 5 parameters. */
void rfpt_mimo_arm2_inverse(const RFPT_MIMO_REAL *p, RFPT_MIMO_REAL q2, RFPT_MIMO_REAL dq1,
                            RFPT_MIMO_REAL dq2, RFPT_MIMO_REAL ddq1, RFPT_MIMO_REAL ddq2,
                            RFPT_MIMO_REAL *tau1, RFPT_MIMO_REAL *tau2);

/* The rules of the Python JointRFPTConfig on a packed block (robots/_controller.py): joint
 * count 1..RFPT_MAX_JOINTS, variant, deformation, sigmoid and model kind known, order
 * 1..RFPT_MIMO_MAX_ORDER, K_c, A_c, h_limit, dt finite and > 0, B_c = +-1, flags 0 or 1, the
 * arm model and compartment coefficients finite (1/tau > 0), the guard bounds > 0 (INFINITY:
 * off) with their cycle counts in range, and per joint every prescription gain of the order
 * finite and > 0 (eq. 7, Lambda > 0), the others and the SISO model finite.  Returns 0, or 1 +
 * the index of the first entry that breaks a rule (never reads past the block of its joint
 * count).  rfpt_link_mimo_controller refuses a block that fails it. */
int rfpt_mimo_params_check(const RFPT_MIMO_REAL *params);

/* One cycle; returns the fault code.  n = params[RFPT_MIMO_P_N_JOINTS] <= RFPT_MAX_JOINTS. */
int rfpt_mimo_step(const RFPT_MIMO_REAL *params, RFPT_MIMO_REAL *state, const RFPT_MIMO_REAL *q,
                   const RFPT_MIMO_REAL *q_nom, const RFPT_MIMO_REAL *dq_nom,
                   const RFPT_MIMO_REAL *ddq_nom, RFPT_MIMO_REAL *tau, rfpt_mimo_model_fn model,
                   void *ctx);

#endif /* RFPT_MIMO_H */
