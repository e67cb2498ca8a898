/*
 * rfpt_link_mimo.c - the n-joint controller behind rfpt_link's external controller hook
 * (rfpt_link_mimo.h).  C99, no heap, no global state.
 */
#include "rfpt_link_mimo.h"

#include <string.h>

static int n_joints(const rfpt_link_mimo_t *m) { return (int)m->params[RFPT_MIMO_P_N_JOINTS]; }

static void mimo_reset(void *ctx)
{
    rfpt_link_mimo_t *m = (rfpt_link_mimo_t *)ctx;
    /* the controller starts from zeros */
    memset(m->state, 0, rfpt_mimo_state_size(n_joints(m)) * sizeof(RFPT_MIMO_REAL));
}

/* One cycle of every joint, the link's samples in the controller's precision; each joint's
 * fault code is its own, else the controller's. */
static void mimo_step(void *ctx, int n, const rfpt_link_joint_in_t *in, double *u,
                      uint8_t *fault)
{
    rfpt_link_mimo_t *m = (rfpt_link_mimo_t *)ctx;
    RFPT_MIMO_REAL q[RFPT_MAX_JOINTS] = {0}, qn[RFPT_MAX_JOINTS] = {0},
                   dqn[RFPT_MAX_JOINTS] = {0}, ddqn[RFPT_MAX_JOINTS] = {0},
                   tau[RFPT_MAX_JOINTS] = {0};
    int j, code;
    for (j = 0; j < n; ++j) {
        q[j] = (RFPT_MIMO_REAL)in[j].q;
        qn[j] = (RFPT_MIMO_REAL)in[j].q_nom;
        dqn[j] = (RFPT_MIMO_REAL)in[j].dq_nom;
        ddqn[j] = (RFPT_MIMO_REAL)in[j].ddq_nom;
    }
    code = rfpt_mimo_step(m->params, m->state, q, qn, dqn, ddqn, tau, NULL, NULL);
    for (j = 0; j < n; ++j) {
        int own = (int)m->state[RFPT_MIMO_S_SIZE + j * RFPT_MIMO_J_SIZE + RFPT_MIMO_J_FAULT];
        u[j] = (double)tau[j];
        fault[j] = (uint8_t)(own ? own : code);
    }
}

int rfpt_link_mimo_controller(rfpt_link_mimo_t *m, rfpt_link_controller_t *out)
{
    int n;
    if (!m || !m->params || !m->state || !out || rfpt_mimo_params_check(m->params) != 0)
        return -1;
    n = n_joints(m);
    if (n < 1 || n > RFPT_MAX_JOINTS || n > RFPT_LINK_MAX_JOINTS)
        return -1;
    out->reset = mimo_reset;
    out->step = mimo_step;
    out->set_params = NULL; /* fixed parameters: every update refused */
    out->fingerprint = NULL; /* so the compiled one is always in force */
    out->dt = (double)m->params[RFPT_MIMO_P_DT];
    out->real_size = (uint8_t)sizeof(RFPT_MIMO_REAL);
    out->ctx = m;
    return n;
}
