/*
 * golden_row.h - one cycle of a golden vector: the call it names, made on the controller.
 *
 * Shared by the emulated target's replay (target/main.c) and the host replay
 * (host/replay.c), so that both make the same calls for the same vectors.bin rows
 * (rfpt.export._golden.save_golden).  Version 2 rows (9 columns) are plain rfpt_step cycles
 * from one state; version 3 rows (GOLDEN_COLUMNS_CALLS columns) also say, per cycle:
 *   call       GOLDEN_CALL_STEP (rfpt_step), GOLDEN_CALL_TIMED (rfpt_step_timed with the
 *              row's spacing), GOLDEN_CALL_START_FROM (rfpt_start_from with u_now and the
 *              row's dq, ddq as the velocity and acceleration estimates; its output is u_now)
 *              or GOLDEN_CALL_START_FROM_PREV (rfpt_start_from_prev, also given u_prev)
 *   spacing    the measured spacing dt_k [s] of rfpt_step_timed
 *   u_now      the other controller's output of rfpt_start_from
 *   u_applied  the input the actuator applied: rfpt_applied after the call (NaN: no call)
 *   init       1: rfpt_init before the call (a new controller instance)
 *   u_prev     the other controller's previous output of rfpt_start_from_prev
 */
#ifndef GOLDEN_ROW_H
#define GOLDEN_ROW_H

#include <math.h>

#include "rfpt.h"

/* columns of a vectors.bin row (rfpt.export._golden: INPUT_COLUMNS, u, pwm, fault, then
 * CALL_COLUMNS) */
enum {
    G_Q, G_DQ, G_DDQ, G_Q_NOM, G_DQ_NOM, G_DDQ_NOM, G_U, G_PWM, G_FAULT,
    G_COLUMNS = 9,
    G_CALL = 9, G_SPACING, G_U_NOW, G_U_APPLIED, G_INIT, G_U_PREV,
    G_COLUMNS_CALLS = 15
};

/* rfpt.export._golden.CALL_* */
enum { GOLDEN_CALL_STEP = 0, GOLDEN_CALL_TIMED = 1, GOLDEN_CALL_START_FROM = 2,
       GOLDEN_CALL_START_FROM_PREV = 3, GOLDEN_CALLS = 4 };

/* the call of a row (GOLDEN_CALL_STEP for a version 2 row) */
static inline int golden_row_call(const double *row, int with_calls)
{
    int call = with_calls ? (int)row[G_CALL] : GOLDEN_CALL_STEP;
    return (call >= 0 && call < GOLDEN_CALLS) ? call : GOLDEN_CALL_STEP;
}

/* whether the row calls rfpt_applied after its call */
static inline int golden_row_applies(const double *row, int with_calls)
{
    return with_calls && row[G_U_APPLIED] == row[G_U_APPLIED];
}

/* The row's notification after its call: rfpt_applied with u_applied, if any (returns 1 if
 * it called). */
static inline int golden_row_apply(const rfpt_params_t *p, rfpt_state_t *s, const double *row,
                                   int with_calls)
{
    if (!golden_row_applies(row, with_calls))
        return 0;
    rfpt_applied(p, s, (RFPT_REAL)row[G_U_APPLIED]);
    return 1;
}

/* Make the row's call on (p, s) (rfpt_init first where init is set); returns the cycle's
 * output (NaN if rfpt_init or rfpt_start_from refuses: a mismatch).  The fault code of the
 * cycle is s->core.joint[0].diag.fault; golden_row_apply follows. */
static inline RFPT_REAL golden_row_run(const rfpt_params_t *p, rfpt_state_t *s,
                                       const double *row, int with_calls)
{
    RFPT_REAL u;
    if (with_calls && row[G_INIT] != 0.0 && rfpt_init(s, p) != RFPT_OK)
        return (RFPT_REAL)NAN;
    switch (golden_row_call(row, with_calls)) {
    case GOLDEN_CALL_TIMED:
        u = rfpt_step_timed(p, s, (RFPT_REAL)row[G_SPACING], (RFPT_REAL)row[G_Q],
                            (RFPT_REAL)row[G_DQ], (RFPT_REAL)row[G_DDQ], (RFPT_REAL)row[G_Q_NOM],
                            (RFPT_REAL)row[G_DQ_NOM], (RFPT_REAL)row[G_DDQ_NOM]);
        break;
    case GOLDEN_CALL_START_FROM:
        u = rfpt_start_from(p, s, (RFPT_REAL)row[G_U_NOW], (RFPT_REAL)row[G_Q],
                            (RFPT_REAL)row[G_DQ], (RFPT_REAL)row[G_DDQ],
                            (RFPT_REAL)row[G_Q_NOM], (RFPT_REAL)row[G_DQ_NOM],
                            (RFPT_REAL)row[G_DDQ_NOM]) == RFPT_OK
                ? (RFPT_REAL)row[G_U_NOW] : (RFPT_REAL)NAN;
        break;
    case GOLDEN_CALL_START_FROM_PREV:
        u = rfpt_start_from_prev(p, s, (RFPT_REAL)row[G_U_NOW], (RFPT_REAL)row[G_U_PREV],
                                 (RFPT_REAL)row[G_Q], (RFPT_REAL)row[G_DQ],
                                 (RFPT_REAL)row[G_DDQ], (RFPT_REAL)row[G_Q_NOM],
                                 (RFPT_REAL)row[G_DQ_NOM], (RFPT_REAL)row[G_DDQ_NOM]) == RFPT_OK
                ? (RFPT_REAL)row[G_U_NOW] : (RFPT_REAL)NAN;
        break;
    default:
        u = rfpt_step(p, s, (RFPT_REAL)row[G_Q], (RFPT_REAL)row[G_DQ], (RFPT_REAL)row[G_DDQ],
                      (RFPT_REAL)row[G_Q_NOM], (RFPT_REAL)row[G_DQ_NOM],
                      (RFPT_REAL)row[G_DDQ_NOM]);
        break;
    }
    return u;
}

#endif /* GOLDEN_ROW_H */
