/*
 * harness.c - drive an rfpt FMU's C wrapper directly (no importer), for the sanitizer test.
 *
 * Compiled together with the FMU's own sources/rfpt_fmi2.c or sources/rfpt_fmi3.c (define
 * HARNESS_FMI3 for the latter) and -fsanitize=address,undefined.  Reads n x 6 little-endian
 * float64 inputs (q_measured, dq, ddq, q_nominal, dq_nominal, ddq_nominal) from the file in
 * argv[1], steps the FMU once per dt = argv[2], also through a saved, serialized and restored
 * FMU state, and writes the n outputs u as float64 to the file in argv[3].  Exit 0 on success.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

static int fail(const char *what)
{
    fprintf(stderr, "harness: %s failed\n", what);
    return 1;
}

#ifdef HARNESS_FMI3
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message)
{
    (void)env;
    fprintf(stderr, "[%d] %s: %s\n", (int)status, category, message);
}
#else
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list ap;
    (void)env;
    (void)name;
    fprintf(stderr, "[%d] %s: ", (int)status, category);
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}
#endif

int main(int argc, char **argv)
{
    /* the inputs in the order of the golden columns */
    const unsigned int in_vr[6] = {RFPT_FMU_VR_Q_MEASURED, RFPT_FMU_VR_DQ_MEASURED,
                                   RFPT_FMU_VR_DDQ_MEASURED, RFPT_FMU_VR_Q_NOMINAL,
                                   RFPT_FMU_VR_DQ_NOMINAL, RFPT_FMU_VR_DDQ_NOMINAL};
    const unsigned int u_vr = RFPT_FMU_VR_U;
    double dt, *in, *u;
    long n, k;
    FILE *f;
    if (argc != 4)
        return fail("usage");
    dt = atof(argv[2]);
    f = fopen(argv[1], "rb");
    if (!f)
        return fail("open inputs");
    fseek(f, 0, SEEK_END);
    n = ftell(f) / (long)(6 * sizeof(double));
    fseek(f, 0, SEEK_SET);
    in = malloc((size_t)n * 6 * sizeof(double));
    u = malloc((size_t)n * sizeof(double));
    if (!in || !u || fread(in, sizeof(double), (size_t)n * 6, f) != (size_t)n * 6)
        return fail("read inputs");
    fclose(f);
    {
#ifdef HARNESS_FMI3
        fmi3Instance c = fmi3InstantiateCoSimulation("h", RFPT_FMU_TOKEN, NULL, fmi3False,
                                                     fmi3False, fmi3False, fmi3False, NULL, 0,
                                                     NULL, logger, NULL);
        fmi3FMUState saved = NULL, restored = NULL;
        size_t size = 0;
        fmi3Byte *bytes;
        double bad = 0.0;
        if (!c || fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) != fmi3OK
            || fmi3ExitInitializationMode(c) != fmi3OK)
            return fail("initialization");
        if (fmi3SetFloat64(c, &u_vr, 1, &bad, 1) != fmi3Error) /* an output is not settable */
            return fail("set output rejected");
        for (k = 0; k < n; ++k) {
            fmi3Boolean ev, term, early;
            fmi3Float64 last;
            if (k == n / 2) { /* save, serialize, deserialize, restore: the same run */
                if (fmi3GetFMUState(c, &saved) != fmi3OK ||
                    fmi3SerializedFMUStateSize(c, saved, &size) != fmi3OK)
                    return fail("get state");
                bytes = malloc(size);
                if (!bytes || fmi3SerializeFMUState(c, saved, bytes, size) != fmi3OK ||
                    fmi3DeserializeFMUState(c, bytes, size, &restored) != fmi3OK ||
                    fmi3SetFMUState(c, restored) != fmi3OK)
                    return fail("serialize state");
                free(bytes);
                fmi3FreeFMUState(c, &saved);
                fmi3FreeFMUState(c, &restored);
            }
            if (fmi3SetFloat64(c, in_vr, 6, in + 6 * k, 6) != fmi3OK ||
                fmi3DoStep(c, (double)k * dt, dt, fmi3True, &ev, &term, &early, &last) != fmi3OK
                || fmi3GetFloat64(c, &u_vr, 1, u + k, 1) != fmi3OK)
                return fail("step");
        }
        fmi3Terminate(c);
        fmi3FreeInstance(c);
#else
        fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
        fmi2Component c = fmi2Instantiate("h", fmi2CoSimulation, RFPT_FMU_TOKEN, NULL, &cb,
                                          fmi2False, fmi2False);
        fmi2FMUstate saved = NULL, restored = NULL;
        size_t size = 0;
        fmi2Byte *bytes;
        double bad = 0.0;
        if (!c || fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
            fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK)
            return fail("initialization");
        if (fmi2SetReal(c, &u_vr, 1, &bad) != fmi2Error)
            return fail("set output rejected");
        for (k = 0; k < n; ++k) {
            if (k == n / 2) {
                if (fmi2GetFMUstate(c, &saved) != fmi2OK ||
                    fmi2SerializedFMUstateSize(c, saved, &size) != fmi2OK)
                    return fail("get state");
                bytes = malloc(size);
                if (!bytes || fmi2SerializeFMUstate(c, saved, bytes, size) != fmi2OK ||
                    fmi2DeSerializeFMUstate(c, bytes, size, &restored) != fmi2OK ||
                    fmi2SetFMUstate(c, restored) != fmi2OK)
                    return fail("serialize state");
                free(bytes);
                fmi2FreeFMUstate(c, &saved);
                fmi2FreeFMUstate(c, &restored);
            }
            if (fmi2SetReal(c, in_vr, 6, in + 6 * k) != fmi2OK ||
                fmi2DoStep(c, (double)k * dt, dt, fmi2True) != fmi2OK ||
                fmi2GetReal(c, &u_vr, 1, u + k) != fmi2OK)
                return fail("step");
        }
        fmi2Terminate(c);
        fmi2FreeInstance(c);
#endif
    }
    f = fopen(argv[3], "wb");
    if (!f || fwrite(u, sizeof(double), (size_t)n, f) != (size_t)n)
        return fail("write outputs");
    fclose(f);
    free(in);
    free(u);
    return 0;
}
