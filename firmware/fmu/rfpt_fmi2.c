/*
 * rfpt_fmi2.c - FMI 2.0 co-simulation wrapper of the RFPT controller.
 *
 * One translation unit: the generated rfpt_fmu_model.h (model identifier, token, precision),
 * the controller (rfpt.c) and the FMU core (rfpt_fmu_core.c) are included here, so that the
 * FMU builds with one compiler call, as the FMI 2 source list in modelDescription.xml says:
 *
 *   cc -std=c99 -O2 -ffp-contract=off -fPIC -shared -I sources sources/rfpt_fmi2.c -lm
 *
 * Only the co-simulation interface is provided (no model exchange).  The FMU state can be
 * saved, restored and serialized (a copy of the instance's core, mode included); a restored
 * or deserialized state is checked (rfpt_fmu_adopt) and refused with fmi2Error unless it is
 * a state of this FMU.
 */
#include "rfpt_fmu_model.h" /* first: RFPT_USE_FLOAT for every file below */

#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#include "rfpt.c"
#ifdef RFPT_FMU_RNEA /* a URDF robot: its rigid-body table's RNEA is the model */
#include "rfpt_rnea.c"
#endif
#include "rfpt_fmu_core.c"

typedef struct {
    rfpt_fmu_t core;
    double start_time;
    fmi2CallbackFunctions cb;
    int logging;
    char name[64];
} instance_t;

static void logf_(instance_t *m, fmi2Status status, const char *msg)
{
    if (m && m->cb.logger && (m->logging || status >= fmi2Error))
        m->cb.logger(m->cb.componentEnvironment, m->name, status,
                     status >= fmi2Error ? "logStatusError" : "logAll", "%s", msg);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    (void)nCategories;
    (void)categories;
    if (!c)
        return fmi2Error;
    ((instance_t *)c)->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    instance_t *m;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || fmuType != fmi2CoSimulation)
        return NULL;
    if (!fmuGUID || strcmp(fmuGUID, RFPT_FMU_TOKEN) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError", "GUID %s does not match this binary (%s)",
                              fmuGUID ? fmuGUID : "(null)", RFPT_FMU_TOKEN);
        return NULL;
    }
    m = (instance_t *)functions->allocateMemory(1, sizeof *m);
    if (!m)
        return NULL;
    m->cb = *functions;
    m->logging = loggingOn ? 1 : 0;
    strncpy(m->name, instanceName ? instanceName : "rfpt", sizeof m->name - 1);
    m->name[sizeof m->name - 1] = '\0';
    m->start_time = 0.0;
    rfpt_fmu_reset(&m->core, 0.0);
    m->core.mode = RFPT_FMU_INSTANTIATED;
    return m;
}

void fmi2FreeInstance(fmi2Component c)
{
    instance_t *m = (instance_t *)c;
    if (m && m->cb.freeMemory)
        m->cb.freeMemory(m);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    instance_t *m = (instance_t *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!m || m->core.mode != RFPT_FMU_INSTANTIATED)
        return fmi2Error;
    m->start_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    instance_t *m = (instance_t *)c;
    if (!m || m->core.mode != RFPT_FMU_INSTANTIATED)
        return fmi2Error;
    /* the start values set so far (inputs, tunable parameters) are kept */
    if (rfpt_fmu_start(&m->core, m->start_time) != 0) {
        logf_(m, fmi2Error, "fmi2EnterInitializationMode: the start time must be finite and "
                            "within +-1e9 s (RFPT_FMU_MAX_TIME)");
        return fmi2Error;
    }
    m->core.mode = RFPT_FMU_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    instance_t *m = (instance_t *)c;
    if (!m || m->core.mode != RFPT_FMU_INITIALIZATION)
        return fmi2Error;
    m->core.mode = RFPT_FMU_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    instance_t *m = (instance_t *)c;
    if (!m)
        return fmi2Error;
    m->core.mode = RFPT_FMU_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    instance_t *m = (instance_t *)c;
    if (!m)
        return fmi2Error;
    m->start_time = 0.0;
    rfpt_fmu_reset(&m->core, 0.0);
    m->core.mode = RFPT_FMU_INSTANTIATED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    instance_t *m = (instance_t *)c;
    size_t i;
    if (!m || (nvr > 0 && (!vr || !value)))
        return fmi2Error;
    for (i = 0; i < nvr; ++i)
        if (rfpt_fmu_get_real(&m->core, vr[i], &value[i]) != 0) {
            logf_(m, fmi2Error, "fmi2GetReal: unknown value reference");
            return fmi2Error;
        }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    instance_t *m = (instance_t *)c;
    size_t i;
    if (!m || (nvr > 0 && (!vr || !value)))
        return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        int32_t v;
        if (rfpt_fmu_get_integer(&m->core, vr[i], &v) != 0) {
            logf_(m, fmi2Error, "fmi2GetInteger: unknown value reference");
            return fmi2Error;
        }
        value[i] = (fmi2Integer)v;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    (void)vr;
    (void)value;
    return (c && nvr == 0) ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    (void)vr;
    (void)value;
    return (c && nvr == 0) ? fmi2OK : fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    instance_t *m = (instance_t *)c;
    size_t i;
    if (!m || (nvr > 0 && (!vr || !value)))
        return fmi2Error;
    for (i = 0; i < nvr; ++i) {
        int rc = rfpt_fmu_set_real(&m->core, vr[i], value[i]);
        if (rc == -2) {
            logf_(m, fmi2Error, "fmi2SetReal: parameter value rejected (the derived block "
                                "fails rfpt_params_check); the parameters are unchanged");
            return fmi2Error;
        }
        if (rc != 0) {
            logf_(m, fmi2Error, "fmi2SetReal: not an input or a tunable parameter (outputs "
                                "and the fixed parameters cannot be set)");
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    (void)vr;
    (void)value;
    return (c && nvr == 0) ? fmi2OK : fmi2Error;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    (void)vr;
    (void)value;
    return (c && nvr == 0) ? fmi2OK : fmi2Error;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    (void)vr;
    (void)value;
    return (c && nvr == 0) ? fmi2OK : fmi2Error;
}

/* ---- FMU state: a copy of the instance's core ----------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    instance_t *m = (instance_t *)c;
    rfpt_fmu_t *s;
    if (!m || !FMUstate)
        return fmi2Error;
    s = (rfpt_fmu_t *)(*FMUstate ? *FMUstate : m->cb.allocateMemory(1, sizeof *s));
    if (!s)
        return fmi2Error;
    *s = m->core;
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    instance_t *m = (instance_t *)c;
    rfpt_fmu_t s;
    if (!m || !FMUstate)
        return fmi2Error;
    s = *(const rfpt_fmu_t *)FMUstate; /* possibly another instance's: checked, re-armed */
    if (rfpt_fmu_adopt(&s) != 0) {
        logf_(m, fmi2Error, "fmi2SetFMUstate: not a state of this FMU; the instance is "
                            "unchanged");
        return fmi2Error;
    }
    m->core = s;
    rfpt_fmu_rearm(&m->core);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    instance_t *m = (instance_t *)c;
    if (!m || !FMUstate)
        return fmi2Error;
    if (*FMUstate && m->cb.freeMemory)
        m->cb.freeMemory(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    if (!c || !size)
        return fmi2Error;
    *size = sizeof(rfpt_fmu_t);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size)
{
    if (!c || !FMUstate || size < sizeof(rfpt_fmu_t))
        return fmi2Error;
    memcpy(serializedState, FMUstate, sizeof(rfpt_fmu_t));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate)
{
    instance_t *m = (instance_t *)c;
    rfpt_fmu_t *s;
    if (!m || !FMUstate || size != sizeof(rfpt_fmu_t))
        return fmi2Error;
    s = (rfpt_fmu_t *)m->cb.allocateMemory(1, sizeof *s);
    if (!s)
        return fmi2Error;
    memcpy(s, serializedState, sizeof *s);
    if (rfpt_fmu_adopt(s) != 0) { /* never trust a pointer or a block from outside */
        m->cb.freeMemory(s);
        logf_(m, fmi2Error, "fmi2DeSerializeFMUstate: not a state of this FMU");
        return fmi2Error;
    }
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    logf_((instance_t *)c, fmi2Error, "fmi2GetDirectionalDerivative is not provided");
    return fmi2Error;
}

/* ---- co-simulation ----------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    logf_((instance_t *)c, fmi2Error, "fmi2SetRealInputDerivatives: the inputs are sampled");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    size_t i;
    (void)vr;
    (void)order;
    if (!c || (nvr > 0 && !value))
        return fmi2Error;
    for (i = 0; i < nvr; ++i)
        value[i] = 0.0; /* the output is held between control instants */
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    instance_t *m = (instance_t *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!m || m->core.mode != RFPT_FMU_STEP)
        return fmi2Error;
    if (rfpt_fmu_do_step(&m->core, currentCommunicationPoint, communicationStepSize) != 0) {
        logf_(m, fmi2Error, "fmi2DoStep: the step must start at the current communication "
                            "point and have a positive size");
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    (void)c;
    return fmi2Error; /* doStep never returns fmi2Pending */
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    instance_t *m = (instance_t *)c;
    if (!m || !value)
        return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = m->core.t;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    instance_t *m = (instance_t *)c;
    if (!m || !value)
        return fmi2Error;
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard;
}
