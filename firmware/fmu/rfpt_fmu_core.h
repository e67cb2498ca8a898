/*
 * rfpt_fmu_core.h - the RFPT controller behind an FMU: one instance, its inputs, its outputs.
 *
 * Shared by the FMI 2 (rfpt_fmi2.c) and FMI 3 (rfpt_fmi3.c) co-simulation wrappers; this
 * interface is the only place that calls the controller's C API (rfpt.h).
 *
 * Time: the controller runs one cycle (rfpt_step) at every control instant
 * t_k = t_start + k dt (dt = RFPT_CONFIG_DT) that falls inside a communication step
 * [t, t + h), with the inputs set before the step, and holds its output until the next
 * instant.  With h = dt (the intended use) every doStep(t_k, dt) runs exactly cycle k, and the
 * outputs read after it are the command computed from the inputs at t_k, to be held over
 * [t_k, t_k + dt): a master that steps the controller before the plant gets the sampled-data
 * loop of rfpt.simulate.  The cycle index is derived from the communication point, not
 * accumulated: a step ending within rfpt_fmu_time_tolerance of a control instant ends at that
 * instant, so a master whose time carries rounding error (t += h, or a start time of 1e9 s)
 * runs the same cycles as one computing t = t_start + k h.
 */
#ifndef RFPT_FMU_CORE_H
#define RFPT_FMU_CORE_H

#include <stdint.h>

#include "rfpt.h"

/* Value references: RFPT_FMU_VR_TIME, RFPT_FMU_VR_Q_MEASURED .. RFPT_FMU_VR_DDQ_MEASURED
 * (RFPT_FMU_N_INPUTS consecutive inputs), RFPT_FMU_VR_U, RFPT_FMU_VR_FAULT, RFPT_FMU_VR_PWM
 * (outputs), RFPT_FMU_VR_DIAG (RFPT_FMU_N_DIAG locals, the order of rfpt_diag_t),
 * RFPT_FMU_VR_PARAM_REAL and RFPT_FMU_VR_PARAM_INT (parameters) come from the generated
 * rfpt_fmu_model.h, written from the same declaration as modelDescription.xml
 * (rfpt.export._fmu).  A controller of RFPT_FMU_N_JOINTS > 1 joints has the inputs, u, fault
 * and the diagnostics of joint j at those value references + j RFPT_FMU_JOINT_STRIDE; time,
 * pwm and the parameters are joint 0's only.  Each real parameter has a role
 * (RFPT_FMU_ROLE_*: what a retune recomputes) and a joint (RFPT_FMU_PARAM_REAL_ROLE,
 * RFPT_FMU_PARAM_REAL_JOINT, RFPT_FMU_PARAM_REAL_INDEX). */
#include "rfpt_fmu_model.h"

/* The FMI state machine of an instance (both wrappers). */
enum rfpt_fmu_mode {
    RFPT_FMU_INSTANTIATED = 0,
    RFPT_FMU_INITIALIZATION = 1,
    RFPT_FMU_STEP = 2,
    RFPT_FMU_TERMINATED = 3
};

typedef struct {
    rfpt_params_t params[2];      /* the armed block [active] and the spare a retune fills */
    int active;
    double param_real[RFPT_FMU_N_PARAM_REAL]; /* current values of the real parameters */
    int32_t tau_acc_follows[RFPT_FMU_N_JOINTS]; /* 1: joint's tau_acc never set, follows tau */
    rfpt_state_t state;
    double in[RFPT_FMU_N_JOINTS][RFPT_FMU_N_INPUTS]; /* [joint][vr - RFPT_FMU_VR_Q_MEASURED] */
    double u[RFPT_FMU_N_JOINTS];  /* outputs held since the latest cycle */
    int32_t pwm;
    double t_start;               /* first control instant [s] */
    double t;                     /* current communication point [s] */
    long long next_cycle;         /* index k of the next control instant t_start + k dt */
    int32_t mode;                 /* enum rfpt_fmu_mode: a saved FMU state carries it */
} rfpt_fmu_t;

/* Fresh instance: the compiled parameters, a fresh controller (rfpt_init) whose first control
 * instant is t_start [s], inputs 0, mode RFPT_FMU_INSTANTIATED. */
void rfpt_fmu_reset(rfpt_fmu_t *c, double t_start);

/* Enter initialization at start time t_start [s]: a fresh controller state on the parameters
 * in force (start values of the tunable parameters set before keep their effect) and the
 * inputs set so far; the time grid starts at t_start.  Returns 0, or -1 for a t_start that is
 * not finite or beyond RFPT_FMU_MAX_TIME. */
int rfpt_fmu_start(rfpt_fmu_t *c, double t_start);

/* The largest |time| [s] the time grid serves (the index of the cycle stays exact). */
#define RFPT_FMU_MAX_TIME 1.0e9

/* Communication points this close [s] to a control instant are that instant: 1e-3 dt, plus
 * the rounding of time values of magnitude |t| (16 units in the last place). */
double rfpt_fmu_time_tolerance(double t);

/* After a copy of the whole struct (FMU state restored, possibly saved from another instance):
 * point the controller state at this copy's own armed parameter block again. */
void rfpt_fmu_rearm(rfpt_fmu_t *c);

/* A struct read from outside (an FMU state saved by another instance, or deserialized): the
 * model hook of the compiled block (never a pointer from outside), both parameter blocks
 * checked (rfpt_params_check; with RFPT_FMU_RNEA, a URDF robot's FMU, the rigid-body table
 * equal to the compiled one), the tunable values within their bounds, the controller state
 * plausible (finite signals, counters in range), the time grid consistent (t_start and t
 * finite, next_cycle the first control instant at or after t), a known mode; the state armed
 * with the active block.  Returns 0, or -1 if the data is not a state of this FMU (then *c
 * must not be used). */
int rfpt_fmu_adopt(rfpt_fmu_t *c);

/* Advance from communication point t over h > 0 [s]: one rfpt_step_n per control instant in
 * [t, t + h).  Returns 0, or -1 if t is not the current communication point or h <= 0. */
int rfpt_fmu_do_step(rfpt_fmu_t *c, double t, double h);

/* Real variable of value reference vr; returns 0, or -1 for an unknown reference.  The output
 * u (of each joint) is the latest cycle's command clamped to +-u_limit (guards.u_limit, when
 * finite). */
int rfpt_fmu_get_real(const rfpt_fmu_t *c, uint32_t vr, double *value);

/* Set a real input or a tunable parameter; returns 0, -1 if vr is neither, or -2 if the
 * parameter value is rejected (outside the min..max of the model description, or the derived
 * block fails rfpt_params_check): then nothing changes. A tunable parameter (Lambda, K_c, A_c,
 * tau, tau_acc, the model's) takes effect from the next cycle, bumpless (rfpt_set_params): the
 * gains of eq. 7 and the compartment coefficients of eq. 22, 30 are derived in C
 * (rfpt_prescription_gains, rfpt_compartment_coefficients). */
int rfpt_fmu_set_real(rfpt_fmu_t *c, uint32_t vr, double value);

/* Integer variable of value reference vr (each joint's fault, pwm, integer parameters); 0 or
 * -1. */
int rfpt_fmu_get_integer(const rfpt_fmu_t *c, uint32_t vr, int32_t *value);

#endif /* RFPT_FMU_CORE_H */
