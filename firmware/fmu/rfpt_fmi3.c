/*
 * rfpt_fmi3.c - FMI 3.0 co-simulation wrapper of the RFPT controller.
 *
 * One translation unit: the generated rfpt_fmu_model.h (model identifier, token, precision),
 * the controller (rfpt.c) and the FMU core (rfpt_fmu_core.c) are included here, so that the
 * FMU builds with one compiler call, as sources/buildDescription.xml says:
 *
 *   cc -std=c99 -O2 -ffp-contract=off -fPIC -shared -I sources sources/rfpt_fmi3.c -lm
 *
 * Only co-simulation is provided (no model exchange, no scheduled execution, no event mode,
 * no clocks); every other function of the standard exists and returns fmi3Error.  Inputs and
 * the real outputs are Float64, the fault code and the PWM duty Int32.  The FMU state can be
 * saved, restored and serialized (a copy of the instance's core, mode included); a restored
 * or deserialized state is checked (rfpt_fmu_adopt) and refused with fmi3Error unless it is
 * a state of this FMU.
 */
#include "rfpt_fmu_model.h" /* first: RFPT_USE_FLOAT for every file below */

#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#include "rfpt.c"
#ifdef RFPT_FMU_RNEA /* a URDF robot: its rigid-body table's RNEA is the model */
#include "rfpt_rnea.c"
#endif
#include "rfpt_fmu_core.c"

typedef struct {
    rfpt_fmu_t core;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    int logging;
} instance_t;

static void log_(instance_t *m, fmi3Status status, const char *msg)
{
    if (m && m->log && (m->logging || status >= fmi3Error))
        m->log(m->env, status, status >= fmi3Error ? "logStatusError" : "logAll", msg);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                               size_t nCategories, const fmi3String categories[])
{
    (void)nCategories;
    (void)categories;
    if (!instance)
        return fmi3Error;
    ((instance_t *)instance)->logging = loggingOn ? 1 : 0;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "this FMU supports co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName,
                                         fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    instance_t *m;
    (void)instanceName;
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    if (!instantiationToken || strcmp(instantiationToken, RFPT_FMU_TOKEN) != 0) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "instantiationToken does not match this binary");
        return NULL;
    }
    if (eventModeUsed || nRequiredIntermediateVariables > 0) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "event mode and intermediate variables are not supported");
        return NULL;
    }
    m = (instance_t *)calloc(1, sizeof *m);
    if (!m)
        return NULL;
    m->env = instanceEnvironment;
    m->log = logMessage;
    m->logging = loggingOn ? 1 : 0;
    rfpt_fmu_reset(&m->core, 0.0);
    m->core.mode = RFPT_FMU_INSTANTIATED;
    return m;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "this FMU supports co-simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    instance_t *m = (instance_t *)instance;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!m || m->core.mode != RFPT_FMU_INSTANTIATED)
        return fmi3Error;
    /* the start values set so far (inputs, tunable parameters) are kept */
    if (rfpt_fmu_start(&m->core, startTime) != 0) {
        log_(m, fmi3Error, "fmi3EnterInitializationMode: the start time must be finite and "
                           "within +-1e9 s (RFPT_FMU_MAX_TIME)");
        return fmi3Error;
    }
    m->core.mode = RFPT_FMU_INITIALIZATION;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    instance_t *m = (instance_t *)instance;
    if (!m || m->core.mode != RFPT_FMU_INITIALIZATION)
        return fmi3Error;
    m->core.mode = RFPT_FMU_STEP;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    instance_t *m = (instance_t *)instance;
    if (!m)
        return fmi3Error;
    m->core.mode = RFPT_FMU_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    instance_t *m = (instance_t *)instance;
    if (!m)
        return fmi3Error;
    rfpt_fmu_reset(&m->core, 0.0);
    m->core.mode = RFPT_FMU_INSTANTIATED;
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    instance_t *m = (instance_t *)instance;
    size_t i;
    if (!m || nValues != nValueReferences || (nValues > 0 && (!valueReferences || !values)))
        return fmi3Error;
    for (i = 0; i < nValueReferences; ++i)
        if (rfpt_fmu_get_real(&m->core, valueReferences[i], &values[i]) != 0) {
            log_(m, fmi3Error, "fmi3GetFloat64: unknown value reference");
            return fmi3Error;
        }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    instance_t *m = (instance_t *)instance;
    size_t i;
    if (!m || nValues != nValueReferences || (nValues > 0 && (!valueReferences || !values)))
        return fmi3Error;
    for (i = 0; i < nValueReferences; ++i) {
        int rc = rfpt_fmu_set_real(&m->core, valueReferences[i], values[i]);
        if (rc == -2) {
            log_(m, fmi3Error, "fmi3SetFloat64: parameter value rejected (the derived block "
                               "fails rfpt_params_check); the parameters are unchanged");
            return fmi3Error;
        }
        if (rc != 0) {
            log_(m, fmi3Error, "fmi3SetFloat64: not an input or a tunable parameter "
                               "(outputs and the fixed parameters cannot be set)");
            return fmi3Error;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues)
{
    instance_t *m = (instance_t *)instance;
    size_t i;
    if (!m || nValues != nValueReferences || (nValues > 0 && (!valueReferences || !values)))
        return fmi3Error;
    for (i = 0; i < nValueReferences; ++i) {
        int32_t v;
        if (rfpt_fmu_get_integer(&m->core, valueReferences[i], &v) != 0) {
            log_(m, fmi3Error, "fmi3GetInt32: unknown value reference");
            return fmi3Error;
        }
        values[i] = (fmi3Int32)v;
    }
    return fmi3OK;
}

/* Types this FMU has no variable of: only an empty request succeeds. */
#define RFPT_NO_GET(NAME, T)                                                                  \
    fmi3Status fmi3Get##NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             T values[], size_t nValues)                                      \
    {                                                                                         \
        (void)vr;                                                                             \
        (void)values;                                                                         \
        return (instance && nvr == 0 && nValues == 0) ? fmi3OK : fmi3Error;                   \
    }
#define RFPT_NO_SET(NAME, T)                                                                  \
    fmi3Status fmi3Set##NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             const T values[], size_t nValues)                                \
    {                                                                                         \
        (void)vr;                                                                             \
        (void)values;                                                                         \
        return (instance && nvr == 0 && nValues == 0) ? fmi3OK : fmi3Error;                   \
    }

RFPT_NO_GET(Float32, fmi3Float32)
RFPT_NO_GET(Int8, fmi3Int8)
RFPT_NO_GET(UInt8, fmi3UInt8)
RFPT_NO_GET(Int16, fmi3Int16)
RFPT_NO_GET(UInt16, fmi3UInt16)
RFPT_NO_GET(UInt32, fmi3UInt32)
RFPT_NO_GET(Int64, fmi3Int64)
RFPT_NO_GET(UInt64, fmi3UInt64)
RFPT_NO_GET(Boolean, fmi3Boolean)
RFPT_NO_GET(String, fmi3String)
RFPT_NO_SET(Float32, fmi3Float32)
RFPT_NO_SET(Int8, fmi3Int8)
RFPT_NO_SET(UInt8, fmi3UInt8)
RFPT_NO_SET(Int16, fmi3Int16)
RFPT_NO_SET(UInt16, fmi3UInt16)
RFPT_NO_SET(Int32, fmi3Int32)
RFPT_NO_SET(UInt32, fmi3UInt32)
RFPT_NO_SET(Int64, fmi3Int64)
RFPT_NO_SET(UInt64, fmi3UInt64)
RFPT_NO_SET(Boolean, fmi3Boolean)
RFPT_NO_SET(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                         size_t nValues)
{
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    return (instance && nValueReferences == 0 && nValues == 0) ? fmi3OK : fmi3Error;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues)
{
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    return (instance && nValueReferences == 0 && nValues == 0) ? fmi3OK : fmi3Error;
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[])
{
    (void)valueReferences;
    (void)values;
    return (instance && nValueReferences == 0) ? fmi3OK : fmi3Error;
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[])
{
    (void)valueReferences;
    (void)values;
    return (instance && nValueReferences == 0) ? fmi3OK : fmi3Error;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference;
    if (!instance || !nDependencies)
        return fmi3Error;
    *nDependencies = 0; /* the outputs depend on no input at the same communication point */
    return fmi3OK;
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    return (instance && nDependencies == 0) ? fmi3OK : fmi3Error;
}

/* ---- FMU state: a copy of the instance's core ----------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    instance_t *m = (instance_t *)instance;
    rfpt_fmu_t *s;
    if (!m || !FMUState)
        return fmi3Error;
    s = (rfpt_fmu_t *)(*FMUState ? *FMUState : malloc(sizeof *s));
    if (!s)
        return fmi3Error;
    *s = m->core;
    *FMUState = s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    instance_t *m = (instance_t *)instance;
    rfpt_fmu_t s;
    if (!m || !FMUState)
        return fmi3Error;
    s = *(const rfpt_fmu_t *)FMUState; /* possibly another instance's: checked, re-armed */
    if (rfpt_fmu_adopt(&s) != 0) {
        log_(m, fmi3Error, "fmi3SetFMUState: not a state of this FMU; the instance is "
                           "unchanged");
        return fmi3Error;
    }
    m->core = s;
    rfpt_fmu_rearm(&m->core);
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    if (!instance || !FMUState)
        return fmi3Error;
    free(*FMUState);
    *FMUState = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                      size_t *size)
{
    (void)FMUState;
    if (!instance || !size)
        return fmi3Error;
    *size = sizeof(rfpt_fmu_t);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size)
{
    if (!instance || !FMUState || size < sizeof(rfpt_fmu_t))
        return fmi3Error;
    memcpy(serializedState, FMUState, sizeof(rfpt_fmu_t));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState)
{
    instance_t *m = (instance_t *)instance;
    rfpt_fmu_t *s;
    if (!instance || !FMUState || size != sizeof(rfpt_fmu_t))
        return fmi3Error;
    s = (rfpt_fmu_t *)malloc(sizeof *s);
    if (!s)
        return fmi3Error;
    memcpy(s, serializedState, sizeof *s);
    if (rfpt_fmu_adopt(s) != 0) { /* never trust a pointer or a block from outside */
        free(s);
        log_(m, fmi3Error, "fmi3DeserializeFMUState: not a state of this FMU");
        return fmi3Error;
    }
    *FMUState = s;
    return fmi3OK;
}

/* ---- not provided ------------------------------------------------------------------------ */

#define RFPT_UNSUPPORTED(instance, what)                                                      \
    do {                                                                                      \
        log_((instance_t *)(instance), fmi3Error, what " is not provided by this FMU");       \
        return fmi3Error;                                                                     \
    } while (0)

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance,
                                        const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns;
    (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    RFPT_UNSUPPORTED(instance, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns;
    (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    RFPT_UNSUPPORTED(instance, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    RFPT_UNSUPPORTED(instance, "fmi3EnterConfigurationMode");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    RFPT_UNSUPPORTED(instance, "fmi3ExitConfigurationMode");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    RFPT_UNSUPPORTED(instance, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    RFPT_UNSUPPORTED(instance, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                               size_t nvr, fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    RFPT_UNSUPPORTED(instance, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    RFPT_UNSUPPORTED(instance, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, const fmi3Float64 intervals[])
{
    (void)vr; (void)nvr; (void)intervals;
    RFPT_UNSUPPORTED(instance, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    RFPT_UNSUPPORTED(instance, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                               size_t nvr, const fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    RFPT_UNSUPPORTED(instance, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                size_t nvr, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    RFPT_UNSUPPORTED(instance, "fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    RFPT_UNSUPPORTED(instance, "fmi3EvaluateDiscreteStates");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance,
                                    fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate; (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined; (void)nextEventTime;
    RFPT_UNSUPPORTED(instance, "fmi3UpdateDiscreteStates (event mode)");
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    RFPT_UNSUPPORTED(instance, "fmi3EnterEventMode");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    RFPT_UNSUPPORTED(instance, "fmi3EnterContinuousTimeMode (model exchange)");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    RFPT_UNSUPPORTED(instance, "fmi3CompletedIntegratorStep (model exchange)");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    RFPT_UNSUPPORTED(instance, "fmi3SetTime (model exchange)");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    RFPT_UNSUPPORTED(instance, "fmi3SetContinuousStates (model exchange)");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    (void)derivatives; (void)nContinuousStates;
    RFPT_UNSUPPORTED(instance, "fmi3GetContinuousStateDerivatives (model exchange)");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators)
{
    (void)eventIndicators; (void)nEventIndicators;
    RFPT_UNSUPPORTED(instance, "fmi3GetEventIndicators (model exchange)");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    RFPT_UNSUPPORTED(instance, "fmi3GetContinuousStates (model exchange)");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    (void)nominals; (void)nContinuousStates;
    RFPT_UNSUPPORTED(instance, "fmi3GetNominalsOfContinuousStates (model exchange)");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    if (!instance || !nEventIndicators)
        return fmi3Error;
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    if (!instance || !nContinuousStates)
        return fmi3Error;
    *nContinuousStates = 0;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    RFPT_UNSUPPORTED(instance, "fmi3EnterStepMode (event mode)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance,
                                    const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues)
{
    size_t i;
    (void)valueReferences;
    (void)orders;
    if (!instance || nValues != nValueReferences || (nValues > 0 && !values))
        return fmi3Error;
    for (i = 0; i < nValues; ++i)
        values[i] = 0.0; /* the output is held between control instants */
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    instance_t *m = (instance_t *)instance;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!m || m->core.mode != RFPT_FMU_STEP)
        return fmi3Error;
    if (rfpt_fmu_do_step(&m->core, currentCommunicationPoint, communicationStepSize) != 0) {
        log_(m, fmi3Error, "fmi3DoStep: the step must start at the current communication "
                           "point and have a positive size");
        return fmi3Error;
    }
    if (eventHandlingNeeded)
        *eventHandlingNeeded = fmi3False;
    if (terminateSimulation)
        *terminateSimulation = fmi3False;
    if (earlyReturn)
        *earlyReturn = fmi3False;
    if (lastSuccessfulTime)
        *lastSuccessfulTime = m->core.t;
    return fmi3OK;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference;
    (void)activationTime;
    RFPT_UNSUPPORTED(instance, "fmi3ActivateModelPartition (scheduled execution)");
}
