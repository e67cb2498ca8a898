/*
 * offsets.c - where the fields of an FMU state (rfpt_fmu_t, firmware/fmu/rfpt_fmu_core.h) lie
 * in its serialized bytes, for tests/test_fmu.py to craft states the FMU must refuse.
 *
 * Compiled with the FMU's own sources (-include sources/rfpt_fmi2.c); prints "name offset" per
 * line, and "size N".
 */
#include <stddef.h>
#include <stdio.h>

#define FIELD(f) printf("%s %lu\n", #f, (unsigned long)offsetof(rfpt_fmu_t, f))

int main(void)
{
    FIELD(active);
    FIELD(param_real);
    FIELD(tau_acc_follows);
    FIELD(state.core.joint[0].hist);
    FIELD(state.core.global.started);
    FIELD(state.core.joint[0].missed);
    FIELD(state.core.joint[0].diag.fault);
    FIELD(state.core.global.fault);
    FIELD(u);
    FIELD(t_start);
    FIELD(t);
    FIELD(next_cycle);
    FIELD(mode);
    FIELD(params);
    printf("params.order %lu\n", (unsigned long)offsetof(rfpt_params_t, order));
    printf("size %lu\n", (unsigned long)sizeof(rfpt_fmu_t));
    printf("real_size %lu\n", (unsigned long)sizeof(RFPT_REAL));
    return 0;
}
