/*
 * rfpt_rnea.h - inverse dynamics (RNEA) of a robot given as a rigid-body table, C99.
 *
 * The table is the flat array of rfpt.plants._rigid_body.RigidBodyTable.data (docs/robots.md,
 * "The rigid-body table"): RFPT_RNEA_H_SIZE header entries (joint count, gravity [m/s^2] in
 * the world frame), then RFPT_RNEA_J_SIZE entries per joint (type, parent, axis, placement
 * rotation row-major and translation in the parent joint's frame, mass, centre of mass,
 * inertia ixx ixy ixz iyy iyz izz about it, armature, viscous damping, Coulomb friction and
 * its smoothing velocity).  rfpt.export._rigid_body writes one as a C initializer.
 *
 *   tau = M(q) ddq + C(q, dq) dq + g(q) + armature ddq + damping dq + coulomb phi(dq)
 *   phi(v) = v / sqrt(v^2 + v_c^2)  (v_c > 0),  sign(v) (v_c = 0, sign(0) = 0)
 *
 * rfpt_rnea() is rfpt.plants._rigid_body.rnea_into operation for operation, so that a double
 * build is bit-equal to Python (tests/test_rigid_body_firmware.py); the sine and cosine are
 * rfpt_sincos (firmware/src/rfpt.c, link it too, built for 2 or more joints or with
 * -DRFPT_WITH_ARM=1), the same on every target.
 * Build without -ffast-math and without FMA contraction (-std=c99 or -ffp-contract=off).
 *
 * No heap, no globals: the scratch (RFPT_RNEA_W_SIZE entries per joint) is on the stack,
 * sized by the compile-time maximum RFPT_RNEA_MAX_JOINTS (define it to the robot's joint
 * count to keep the stack small: 6 joints, double: 1440 bytes of scratch).
 *
 * Precision: RFPT_REAL as in rfpt.h (double unless RFPT_USE_FLOAT; the table is then the
 * float rounding of the Python table).
 *
 * `rfpt export c` of a URDF robot writes the table as the block's vector_model and
 * .model_fn = rfpt_rnea_model, .model_ctx = NULL (docs/firmware.md); by hand, with a table of
 * rfpt.export._rigid_body.write_rnea_table as the hook's context:
 *   static const RFPT_REAL table[] = RFPT_RNEA_CONFIG_INIT;         // generated
 *   static rfpt_params_t params = RFPT_CONFIG_INIT;                 // model kind USER
 *   if (rfpt_rnea_table_check(table, sizeof table / sizeof table[0]) != RFPT_RNEA_OK) halt();
 *   params.model_fn = rfpt_rnea_model;
 *   params.model_ctx = (void *)table;
 *   if (rfpt_init(&state, &params) != RFPT_OK) halt();
 *   fault = rfpt_step_n(&params, &state, q, NULL, NULL, qn, dqn, ddqn, tau);
 */
#ifndef RFPT_RNEA_H
#define RFPT_RNEA_H

#include <stddef.h>

#ifndef RFPT_WITH_ARM
#define RFPT_WITH_ARM 1 /* rfpt_sincos */
#endif
#include "rfpt.h"

#ifdef __cplusplus
extern "C" {
#endif

#ifndef RFPT_RNEA_MAX_JOINTS
#define RFPT_RNEA_MAX_JOINTS 16
#endif

/* joint types (rfpt.plants._rigid_body.JOINT_*) */
#define RFPT_RNEA_REVOLUTE 0
#define RFPT_RNEA_PRISMATIC 1
#define RFPT_RNEA_CONTINUOUS 2

/* table layout (rfpt.plants._rigid_body.TABLE_HEAD / TABLE_JOINT; checked by a test) */
#define RFPT_RNEA_H_N_JOINTS 0
#define RFPT_RNEA_H_GRAVITY 1
#define RFPT_RNEA_H_SIZE 4
#define RFPT_RNEA_J_TYPE 0
#define RFPT_RNEA_J_PARENT 1
#define RFPT_RNEA_J_AXIS 2
#define RFPT_RNEA_J_ROTATION 5
#define RFPT_RNEA_J_TRANSLATION 14
#define RFPT_RNEA_J_MASS 17
#define RFPT_RNEA_J_COM 18
#define RFPT_RNEA_J_INERTIA 21
#define RFPT_RNEA_J_ARMATURE 27
#define RFPT_RNEA_J_DAMPING 28
#define RFPT_RNEA_J_COULOMB 29
#define RFPT_RNEA_J_COULOMB_VELOCITY 30
#define RFPT_RNEA_J_SIZE 31
#define RFPT_RNEA_SIZE(n) (RFPT_RNEA_H_SIZE + (n) * RFPT_RNEA_J_SIZE)

/* scratch of one joint (rfpt.plants._rigid_body.WORK_JOINT) */
#define RFPT_RNEA_W_ROTATION 0
#define RFPT_RNEA_W_TRANSLATION 9
#define RFPT_RNEA_W_OMEGA 12
#define RFPT_RNEA_W_VELOCITY 15
#define RFPT_RNEA_W_ALPHA 18
#define RFPT_RNEA_W_ACCEL 21
#define RFPT_RNEA_W_MOMENT 24
#define RFPT_RNEA_W_FORCE 27
#define RFPT_RNEA_W_SIZE 30

/* statuses of rfpt_rnea_table_check / rfpt_rnea */
#define RFPT_RNEA_OK 0
#define RFPT_RNEA_BAD_COUNT 1  /* n_joints not a whole number in 1..RFPT_RNEA_MAX_JOINTS */
#define RFPT_RNEA_BAD_SIZE 2   /* the array is not RFPT_RNEA_SIZE(n_joints) long */
#define RFPT_RNEA_BAD_TYPE 3   /* a joint type other than RFPT_RNEA_REVOLUTE..CONTINUOUS */
#define RFPT_RNEA_BAD_PARENT 4 /* a parent not in -1..(joint index - 1) */
#define RFPT_RNEA_NONFINITE 5  /* a non-finite entry, or a negative mass/friction/armature */

/* Check a table of `size` entries; RFPT_RNEA_OK or the first problem found. */
int rfpt_rnea_table_check(const RFPT_REAL *table, size_t size);

/* tau = inverse dynamics at (q, dq, ddq) of a checked table (n_joints entries each).  Returns
 * RFPT_RNEA_BAD_COUNT (tau untouched) if n_joints is out of range, else RFPT_RNEA_OK. */
int rfpt_rnea(const RFPT_REAL *table, const RFPT_REAL *q, const RFPT_REAL *dq,
              const RFPT_REAL *ddq, RFPT_REAL *tau);

/* rfpt_rnea as the controller's vector model hook (rfpt_model_fn): the table is ctx, or, when
 * ctx is NULL, params (the block's vector_model: what `rfpt export c` writes for a URDF
 * robot); n must be its joint count (tau is left unchanged otherwise). */
void rfpt_rnea_model(const RFPT_REAL *params, int n, const RFPT_REAL *ddq, const RFPT_REAL *dq,
                     const RFPT_REAL *q, RFPT_REAL *tau, void *ctx);

#ifdef __cplusplus
}
#endif

#endif /* RFPT_RNEA_H */
