/*
 * main_mimo.c - golden-vector replay of the n-joint controller (rfpt_mimo.c) on the emulated
 * Cortex-M7 (QEMU mps2-an500, semihosting).  vectors.bin: rfpt.robots._golden (runs of
 * header, parameters, cycles; a 0 word ends the file).  Prints one line per run (cycles whose
 * torques and fault code equal Python's bit for bit, the first that does not, the largest
 * torque error relative to the run's full scale) and a summary; exits 0 if every cycle is
 * bit-equal, or if -DRFPT_MIMO_TOLERANCE=x is given and every error is within x and every
 * fault code equal, else 1.  With -DRFPT_USE_FLOAT the float build of rfpt_mimo.c is replayed
 * (parameters and inputs rounded to float).
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "rfpt_mimo.h"
#include "semihost.h"

extern const double golden_vectors[];

#define MAGIC 4835.0
#define MAX_PARAMS (RFPT_MIMO_P_SIZE + RFPT_MAX_JOINTS * RFPT_MIMO_PJ_SIZE)
#define MAX_STATE (2 * (RFPT_MIMO_S_SIZE + RFPT_MAX_JOINTS * RFPT_MIMO_J_SIZE))

static RFPT_MIMO_REAL state[MAX_STATE];
static RFPT_MIMO_REAL params_r[MAX_PARAMS]; /* the run's parameters in the build's precision */

static char *put_str(char *p, const char *s)
{
    while (*s)
        *p++ = *s++;
    return p;
}

static char *put_uint(char *p, unsigned long v)
{
    char tmp[12];
    int n = 0;
    do {
        tmp[n++] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v);
    while (n)
        *p++ = tmp[--n];
    return p;
}

/* x >= 0 in scientific notation with 3 significant digits, e.g. 4.73e-03 */
static char *put_sci(char *p, double x)
{
    int e = 0;
    unsigned long m;
    if (!(x == x))
        return put_str(p, "nan");
    if (x > 1e300)
        return put_str(p, "inf");
    if (x == 0.0)
        return put_str(p, "0");
    while (x >= 10.0) {
        x /= 10.0;
        ++e;
    }
    while (x < 1.0) {
        x *= 10.0;
        --e;
    }
    m = (unsigned long)(x * 100.0 + 0.5);
    if (m >= 1000u) {
        m /= 10u;
        ++e;
    }
    *p++ = (char)('0' + m / 100u);
    *p++ = '.';
    *p++ = (char)('0' + (m / 10u) % 10u);
    *p++ = (char)('0' + m % 10u);
    *p++ = 'e';
    *p++ = e < 0 ? '-' : '+';
    if (e < 0)
        e = -e;
    *p++ = (char)('0' + e / 10);
    *p++ = (char)('0' + e % 10);
    return p;
}

static int same_bits(double a, double b)
{
    uint64_t x, y;
    memcpy(&x, &a, sizeof x);
    memcpy(&y, &b, sizeof y);
    return x == y;
}

int main(void)
{
    const double *v = golden_vectors;
    unsigned long runs = 0, cycles = 0, equal = 0;
    double worst = 0.0;
    int faults_ok = 1;
    char line[200], *p;
    while (v[0] == MAGIC) {
        int n = (int)v[2], j;
        unsigned long n_cycles = (unsigned long)v[3], k, run_equal = 0, first = n_cycles;
        size_t n_params = (size_t)v[4];
        const double *params = v + 8;
        size_t i;
        const double *row = params + n_params, *r;
        double scale = 0.0, run_worst = 0.0;
        if (n < 1 || n > RFPT_MAX_JOINTS || n_params != rfpt_mimo_params_size(n)) {
            semihost_write0("mimo: bad vectors.bin header\n");
            return 2;
        }
        for (k = 0, r = row; k < n_cycles; ++k, r += 5 * n + 1)
            for (j = 0; j < n; ++j)
                if (fabs(r[4 * n + j]) > scale)
                    scale = fabs(r[4 * n + j]);
        memset(state, 0, sizeof state);
        for (i = 0; i < n_params; ++i) /* float build: each rounded once, as numpy does */
            params_r[i] = (RFPT_MIMO_REAL)params[i];
        for (k = 0; k < n_cycles; ++k, row += 5 * n + 1) {
            RFPT_MIMO_REAL tau[RFPT_MAX_JOINTS], in[4 * RFPT_MAX_JOINTS];
            int fault;
            for (j = 0; j < 4 * n; ++j)
                in[j] = (RFPT_MIMO_REAL)row[j];
            fault = rfpt_mimo_step(params_r, state, in, in + n, in + 2 * n, in + 3 * n, tau,
                                   NULL, NULL);
            int ok = fault == (int)row[5 * n];
            faults_ok = faults_ok && ok;
            for (j = 0; j < n; ++j) {
                double err = fabs((double)tau[j] - row[4 * n + j]) / scale;
                ok = ok && same_bits((double)tau[j], row[4 * n + j]);
                if (!(err <= run_worst))
                    run_worst = err;
            }
            if (ok)
                ++run_equal;
            else if (first == n_cycles)
                first = k;
        }
        p = put_str(line, "mimo: run ");
        p = put_uint(p, runs);
        p = put_str(p, ": ");
        p = put_uint(p, run_equal);
        p = put_str(p, "/");
        p = put_uint(p, n_cycles);
        p = put_str(p, " cycles bit-equal");
        if (first < n_cycles) {
            p = put_str(p, ", first difference at cycle ");
            p = put_uint(p, first);
        }
        p = put_str(p, ", max relative error ");
        p = put_sci(p, run_worst);
        p = put_str(p, "\n");
        *p = '\0';
        semihost_write0(line);
        cycles += n_cycles;
        equal += run_equal;
        if (!(run_worst <= worst))
            worst = run_worst;
        ++runs;
        v = row;
    }
    p = put_str(line, "mimo: ");
    p = put_uint(p, equal);
    p = put_str(p, " of ");
    p = put_uint(p, cycles);
    p = put_str(p, " vectors bit-equal, max relative error ");
    p = put_sci(p, worst);
    p = put_str(p, " (");
    p = put_uint(p, runs);
#ifdef RFPT_USE_FLOAT
    p = put_str(p, " runs, float, qemu mps2-an500 Cortex-M7)\n");
#else
    p = put_str(p, " runs, double, qemu mps2-an500 Cortex-M7)\n");
#endif
    *p = '\0';
    semihost_write0(line);
    if (equal == cycles)
        return 0;
#ifdef RFPT_MIMO_TOLERANCE
    return (faults_ok && worst <= RFPT_MIMO_TOLERANCE) ? 0 : 1;
#else
    return 1;
#endif
}
