/*
 * rfpt_link_mimo.h - the n-joint controller of rfpt_mimo.h behind rfpt_link's external
 * controller hook (rfpt_link_init_controller): one rfpt_mimo_step for all joints a CYCLE, the
 * approximate model of the parameters' model kind (NULL model: RFPT_MIMO_MODEL_ARM2 built in).
 * The parameters are fixed: every parameter update is refused.  Used by firmware/pil/main.c
 * (-DPIL_MIMO) and by the host device simulator (firmware/link/host_link.c, -DPIL_MIMO).
 */
#ifndef RFPT_LINK_MIMO_H
#define RFPT_LINK_MIMO_H

#include "rfpt_link.h"
#include "rfpt_mimo.h"

typedef struct {
    const RFPT_MIMO_REAL *params; /* JointRFPTConfig.pack() (rfpt_mimo_config.h) */
    RFPT_MIMO_REAL *state;        /* rfpt_mimo_state_size(n) entries */
} rfpt_link_mimo_t;

/* Fill *out with the hook of the controller *m (params, state set); returns the joint count
 * (params[RFPT_MIMO_P_N_JOINTS]), or -1 for a NULL argument, a block that fails
 * rfpt_mimo_params_check or a count above RFPT_LINK_MAX_JOINTS. */
int rfpt_link_mimo_controller(rfpt_link_mimo_t *m, rfpt_link_controller_t *out);

#endif /* RFPT_LINK_MIMO_H */
