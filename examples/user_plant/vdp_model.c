/*
 * vdp_model.c - the user approximate model of vdp_model.py in C, for the firmware.
 *
 * `rfpt export c examples/user_plant/vdp_model.toml --out build/` writes rfpt_config.h and
 * rfpt_user_model.h (the prototype of the firmware's vector model hook); compile this file with
 * the firmware (src/rfpt.c) and rfpt_config.h's RFPT_CONFIG_INIT sets
 * .model_fn = rfpt_user_model.
 */
#include "rfpt_user_model.h"

/* eq. 31 inverted on each of the n joints, p = {k, a, b1, b2, m}: the same operations in the
 * same order as vdp_model.py, so the C output equals the Python one bit for bit in double
 * precision. */
void rfpt_user_model(const RFPT_REAL *p, int n, const RFPT_REAL *ddq_def, const RFPT_REAL *dq,
                     const RFPT_REAL *q, RFPT_REAL *u, void *ctx)
{
    const RFPT_REAL k = p[0], a = p[1], b1 = p[2], b2 = p[3], m = p[4];
    int j;
    (void)ctx;
    for (j = 0; j < n; ++j)
        u[j] = m * ddq_def[j] + k * q[j] - b1 * (a * a - q[j] * q[j]) * dq[j] + b2 * dq[j];
}
