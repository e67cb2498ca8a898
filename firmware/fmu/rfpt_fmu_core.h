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
 * loop of rfpt.simulate.
 */
#ifndef RFPT_FMU_CORE_H
#define RFPT_FMU_CORE_H

#include <stdint.h>

#include "rfpt.h"

/* Value references: RFPT_FMU_VR_TIME, RFPT_FMU_VR_Q_MEASURED .. RFPT_FMU_VR_DDQ_MEASURED
 * (RFPT_FMU_N_INPUTS consecutive inputs), RFPT_FMU_VR_U, RFPT_FMU_VR_FAULT, RFPT_FMU_VR_PWM
 * (outputs), RFPT_FMU_VR_DIAG (RFPT_FMU_N_DIAG locals, the order of rfpt_diag_t),
 * RFPT_FMU_VR_PARAM_REAL and RFPT_FMU_VR_PARAM_INT (calculated parameters) come from the
 * generated rfpt_fmu_model.h, written from the same declaration as modelDescription.xml
 * (rfpt.export._fmu). */
#include "rfpt_fmu_model.h"

typedef struct {
    rfpt_params_t params[2];      /* the armed block [active] and the spare a retune fills */
    int active;
    double param_real[RFPT_FMU_N_PARAM_REAL]; /* current values of the real parameters */
    int tau_acc_follows;          /* 1: tau_acc was never set, it follows tau (as in Python) */
    rfpt_state_t state;
    double in[RFPT_FMU_N_INPUTS]; /* indexed by value reference - RFPT_FMU_VR_Q_MEASURED */
    double u;                     /* output held since the latest cycle */
    int32_t pwm;
    double t_start;               /* first control instant [s] */
    double t;                     /* current communication point [s] */
    long long next_cycle;         /* index k of the next control instant t_start + k dt */
} rfpt_fmu_t;

/* Fresh controller (rfpt_init) whose first control instant is t_start [s]; inputs 0. */
void rfpt_fmu_reset(rfpt_fmu_t *c, double t_start);

/* After a copy of the whole struct (FMU state restored, possibly saved from another instance):
 * point the controller state at this copy's own armed parameter block again. */
void rfpt_fmu_rearm(rfpt_fmu_t *c);

/* A struct read from outside (a deserialized FMU state): the model hook of the compiled block
 * (never a pointer from outside), both parameter blocks checked (rfpt_params_check), the state
 * armed with the active one.  Returns 0, or -1 if the data is not a state of this FMU. */
int rfpt_fmu_adopt(rfpt_fmu_t *c);

/* Advance from communication point t over h > 0 [s]: one rfpt_step per control instant in
 * [t, t + h).  Returns 0, or -1 if t is not the current communication point or h <= 0. */
int rfpt_fmu_do_step(rfpt_fmu_t *c, double t, double h);

/* Real variable of value reference vr; returns 0, or -1 for an unknown reference. */
int rfpt_fmu_get_real(const rfpt_fmu_t *c, uint32_t vr, double *value);

/* Set a real input or a tunable parameter; returns 0, -1 if vr is neither, or -2 if the
 * parameter value is rejected (the derived block fails rfpt_params_check, e.g. Lambda <= 0):
 * then nothing changes.  A tunable parameter (Lambda, K_c, A_c, tau, tau_acc, the model's)
 * takes effect from the next cycle, bumpless (rfpt_set_params): the gains of eq. 7 and the
 * compartment coefficients of eq. 22, 30 are derived in C (rfpt_prescription_gains,
 * rfpt_compartment_coefficients). */
int rfpt_fmu_set_real(rfpt_fmu_t *c, uint32_t vr, double value);

/* Integer variable of value reference vr (fault, pwm, integer parameters); 0 or -1. */
int rfpt_fmu_get_integer(const rfpt_fmu_t *c, uint32_t vr, int32_t *value);

#endif /* RFPT_FMU_CORE_H */
