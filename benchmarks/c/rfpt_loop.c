/* Plain C baseline of rfpt's closed loop: van der Pol plant (eq. 31), RK4 sub-steps, sensor
 * noise (MT19937 + polar Gauss, the generator numba uses), eq. 32 derivatives, RFPT with
 * double compartments (eq. 14, 15, 22, 29), metrics on the fly.
 *
 * A BENCHMARK BASELINE ONLY: rfpt's equations live in src/rfpt; this transcription exists to
 * measure how close the compiled loop comes to hand-written C, and checks its final state
 * against rfpt's (printed by benchmarks/run.py).  Healthy path only (finite measurements).
 *
 * usage: rfpt_loop REPEATS DT N_STEPS N_SUB SEED  PLANT[5] CTRL[33] TRAJ[6] SENSOR[2] ACT[2]
 * prints: ns_per_step x0 x1 max_error ss_max_error sum_sq_error
 * A negative REPEATS = -N runs a batch of N runs with seeds SEED .. SEED + N - 1 (built with
 * -fopenmp: the runs spread over OMP_NUM_THREADS threads, as rfpt's batch engine spreads
 * them over numba's), and prints: steps_per_second, then each run's max_error.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* ---- MT19937 (init_genrand, genrand_res53) and the polar Gauss of numpy/numba ---------- */
#define MT_N 624
#define MT_M 397
typedef struct { uint32_t mt[MT_N]; int mti; int has_gauss; double gauss; } rng_t;

static void rng_seed(rng_t *r, uint32_t s) {
    r->mt[0] = s;
    for (int i = 1; i < MT_N; i++)
        r->mt[i] = 1812433253U * (r->mt[i - 1] ^ (r->mt[i - 1] >> 30)) + (uint32_t)i;
    r->mti = MT_N; r->has_gauss = 0; r->gauss = 0.0;
}
static uint32_t rng_u32(rng_t *r) {
    static const uint32_t mag01[2] = {0x0U, 0x9908b0dfU};
    uint32_t y;
    if (r->mti >= MT_N) {
        int kk;
        for (kk = 0; kk < MT_N - MT_M; kk++) {
            y = (r->mt[kk] & 0x80000000U) | (r->mt[kk + 1] & 0x7fffffffU);
            r->mt[kk] = r->mt[kk + MT_M] ^ (y >> 1) ^ mag01[y & 1U];
        }
        for (; kk < MT_N - 1; kk++) {
            y = (r->mt[kk] & 0x80000000U) | (r->mt[kk + 1] & 0x7fffffffU);
            r->mt[kk] = r->mt[kk + (MT_M - MT_N)] ^ (y >> 1) ^ mag01[y & 1U];
        }
        y = (r->mt[MT_N - 1] & 0x80000000U) | (r->mt[0] & 0x7fffffffU);
        r->mt[MT_N - 1] = r->mt[MT_M - 1] ^ (y >> 1) ^ mag01[y & 1U];
        r->mti = 0;
    }
    y = r->mt[r->mti++];
    y ^= (y >> 11); y ^= (y << 7) & 0x9d2c5680U; y ^= (y << 15) & 0xefc60000U; y ^= (y >> 18);
    return y;
}
static double rng_double(rng_t *r) {
    uint32_t a = rng_u32(r) >> 5, b = rng_u32(r) >> 6;
    return (a * 67108864.0 + b) / 9007199254740992.0;
}
static double rng_gauss(rng_t *r) {
    if (r->has_gauss) { r->has_gauss = 0; return r->gauss; }
    double x1, x2, r2;
    do {
        x1 = 2.0 * rng_double(r) - 1.0;
        x2 = 2.0 * rng_double(r) - 1.0;
        r2 = x1 * x1 + x2 * x2;
    } while (r2 >= 1.0 || r2 == 0.0);
    double f = sqrt(-2.0 * log(r2) / r2);
    r->gauss = f * x1; r->has_gauss = 1;
    return f * x2;
}

/* ---- plant ----------------------------------------------------------------------------- */
static inline double vdp_acc(const double *p, double q, double dq, double u) {
    return (-p[0] * q + p[2] * (p[1] * p[1] - q * q) * dq - p[3] * dq + u) / p[4];
}
static inline void rk4(const double *p, double *x, double u, double h) {
    double k1q = x[1], k1v = vdp_acc(p, x[0], x[1], u);
    double tq = x[0] + 0.5 * h * k1q, tv = x[1] + 0.5 * h * k1v;
    double k2q = tv, k2v = vdp_acc(p, tq, tv, u);
    tq = x[0] + 0.5 * h * k2q; tv = x[1] + 0.5 * h * k2v;
    double k3q = tv, k3v = vdp_acc(p, tq, tv, u);
    tq = x[0] + h * k3q; tv = x[1] + h * k3v;
    double k4q = tv, k4v = vdp_acc(p, tq, tv, u);
    x[0] += h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
    x[1] += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
}

/* ---- controller: the packed layout of rfpt.controllers._rfpt --------------------------- */
enum { P_VARIANT = 0, P_ORDER, P_K_C, P_B_C, P_A_C, P_DT, P_FILTER_POSITION, P_FILTER_VELOCITY,
       P_DERIVATIVES, P_MODEL_KIND, P_MODEL, P_GAINS = P_MODEL + 5, P_FILTER_QV = P_GAINS + 5,
       P_FILTER_ACC = P_FILTER_QV + 6, P_ADAPTIVE = P_FILTER_ACC + 6, N_PARAMS };
typedef struct {
    double hist[4]; int started; double u_last, def_prev, integ[3];
    double fq[2], fdq[2], fqn[2], fdqn[2], fdef[2], freal[2];
} ctrl_t;

static inline double filt(const double *c, double *s, double u) {
    double s1 = c[0] * s[0] + c[3] * u;
    double s2 = c[1] * s[0] + c[2] * s[1] + c[4] * u;
    s[0] = s1; s[1] = s2;
    return s2 * c[5];
}
static inline void rest(const double *c, double *s, double u0) {
    double tau = 1.0 / c[5];
    s[0] = tau * u0; s[1] = tau * u0;
}

static double rfpt_step(const double *p, ctrl_t *s, double q, double qn, double dqn,
                        double ddqn) {
    int variant = (int)p[P_VARIANT], order = (int)p[P_ORDER];
    double dt = p[P_DT];
    int filtered = variant != 0, aligned = variant == 2, first = !s->started;
    if (first) {
        for (int i = 0; i < 4; i++) s->hist[i] = q;
        rest(p + P_FILTER_QV, s->fq, q);
        rest(p + P_FILTER_QV, s->fqn, qn);
        rest(p + P_FILTER_QV, s->fdqn, dqn);
    }
    s->hist[3] = s->hist[2]; s->hist[2] = s->hist[1]; s->hist[1] = s->hist[0]; s->hist[0] = q;
    double *h = s->hist;
    double dq_raw = (3.0 * h[0] - 4.0 * h[1] + h[2]) / (2.0 * dt);
    double ddq_raw = (2.0 * h[0] - 5.0 * h[1] + 4.0 * h[2] - h[3]) / (dt * dt);
    int fq = filtered && p[P_FILTER_POSITION] != 0.0, fdq = filtered && p[P_FILTER_VELOCITY] != 0.0;
    double q_used = fq ? filt(p + P_FILTER_QV, s->fq, q) : q;
    double dq_used = fdq ? filt(p + P_FILTER_QV, s->fdq, dq_raw) : dq_raw;
    double q_ref = qn, dq_ref = dqn;
    if (aligned) {
        if (fq) q_ref = filt(p + P_FILTER_QV, s->fqn, qn);
        if (fdq) dq_ref = filt(p + P_FILTER_QV, s->fdqn, dqn);
    }
    double e = q_ref - q_used, de = dq_ref - dq_used;
    int nint = order - 2 > 0 ? order - 2 : 0;
    double prev = e;
    for (int i = 0; i < nint; i++) { s->integ[i] += prev * dt; prev = s->integ[i]; }
    const double *g = p + P_GAINS;
    double des = ddqn + g[0] * de;
    if (order >= 2) des += g[1] * e;
    for (int l = 2; l < order; l++) des += g[l] * s->integ[l - 2];
    double def;
    if (first || p[P_ADAPTIVE] == 0.0) {
        def = des;
    } else {
        double def_used, real_used;
        if (filtered) {
            def_used = filt(p + P_FILTER_ACC, s->fdef, s->def_prev);
            real_used = filt(p + P_FILTER_ACC, s->freal, ddq_raw);
        } else { def_used = s->def_prev; real_used = ddq_raw; }
        def = (def_used + p[P_K_C]) * (1.0 + p[P_B_C] * tanh(p[P_A_C] * (real_used - des)))
              - p[P_K_C];
    }
    const double *m = p + P_MODEL;  /* van der Pol inverse model */
    double u = m[4] * def + m[0] * q_used - m[2] * (m[1] * m[1] - q_used * q_used) * dq_used
               + m[3] * dq_used;
    if (!(isfinite(u) && isfinite(def))) return s->u_last;
    s->started = 1; s->def_prev = def; s->u_last = u;
    return u;
}

static void nominal(const double *tp, double t, double *q, double *dq, double *ddq) {
    double a = tp[1], w = tp[2], th = w * t + tp[3];
    double sn = sin(th), cs = cos(th);
    *q = tp[4] + a * sn; *dq = a * w * cs; *ddq = -a * w * w * sn;
}

static void run(double dt, long n_steps, int n_sub, uint32_t seed, const double *pp,
                const double *cp, const double *tp, const double *sens, const double *act,
                double *x, double *metrics) {
    rng_t rng; rng_seed(&rng, seed);
    ctrl_t s; memset(&s, 0, sizeof s);
    double h = dt / n_sub, u_applied = 0.0, max_e = 0.0, ss_e = 0.0, sse = 0.0;
    long ss_start = n_steps / 2;
    for (long k = 0; k < n_steps; k++) {
        double t = k * dt;
        double noise = rng_gauss(&rng);
        double y = x[0] + sens[0] * noise;
        if (sens[1] > 0.0) y = floor(y / sens[1]) * sens[1];
        double qn, dqn, ddqn;
        nominal(tp, t, &qn, &dqn, &ddqn);
        double u = rfpt_step(cp, &s, y, qn, dqn, ddqn);
        u_applied = fmin(fmax(u, act[0]), act[1]);
        double e = fabs(qn - x[0]);
        if (!isfinite(e) || e > 1e6) break;
        if (e > max_e) max_e = e;
        if (k >= ss_start && e > ss_e) ss_e = e;
        sse += e * e;
        for (int j = 0; j < n_sub; j++) rk4(pp, x, u_applied, h);
    }
    metrics[0] = max_e; metrics[1] = ss_e; metrics[2] = sse;
}

int main(int argc, char **argv) {
    if (argc != 6 + 5 + N_PARAMS + 6 + 2 + 2) {
        fprintf(stderr, "usage: rfpt_loop REPEATS DT N_STEPS N_SUB SEED PLANT[5] CTRL[%d] "
                        "TRAJ[6] SENSOR[2] ACT[2]\n", N_PARAMS);
        return 2;
    }
    int a = 1, repeats = atoi(argv[a++]);
    double dt = atof(argv[a++]);
    long n_steps = atol(argv[a++]);
    int n_sub = atoi(argv[a++]);
    uint32_t seed = (uint32_t)strtoul(argv[a++], NULL, 10);
    double pp[5], cp[N_PARAMS], tp[6], sens[2], act[2];
    for (int i = 0; i < 5; i++) pp[i] = strtod(argv[a++], NULL);
    for (int i = 0; i < N_PARAMS; i++) cp[i] = strtod(argv[a++], NULL);
    for (int i = 0; i < 6; i++) tp[i] = strtod(argv[a++], NULL);
    for (int i = 0; i < 2; i++) sens[i] = strtod(argv[a++], NULL);
    for (int i = 0; i < 2; i++) act[i] = strtod(argv[a++], NULL);
    double best = 1e300, x[2], metrics[3];
    if (repeats < 0) {  /* a batch of -repeats runs, one seed each */
        long n_runs = -(long)repeats;
        double *max_e = malloc(sizeof(double) * (size_t)n_runs);
        if (max_e == NULL) return 1;
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
#pragma omp parallel for schedule(dynamic, 4)
        for (long i = 0; i < n_runs; i++) {
            double xi[2] = {0.0, 0.0}, mi[3];
            run(dt, n_steps, n_sub, seed + (uint32_t)i, pp, cp, tp, sens, act, xi, mi);
            max_e[i] = mi[0];
        }
        clock_gettime(CLOCK_MONOTONIC, &t1);
        double s = (t1.tv_sec - t0.tv_sec) + (t1.tv_nsec - t0.tv_nsec) * 1e-9;
        printf("%.6g", (double)n_runs * (double)n_steps / s);
        for (long i = 0; i < n_runs; i++) printf(" %.17g", max_e[i]);
        printf("\n");
        free(max_e);
        return 0;
    }
    for (int r = 0; r < repeats; r++) {
        x[0] = 0.0; x[1] = 0.0;
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        run(dt, n_steps, n_sub, seed, pp, cp, tp, sens, act, x, metrics);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        double ns = ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / n_steps;
        if (ns < best) best = ns;
    }
    printf("%.3f %.17g %.17g %.17g %.17g %.17g\n", best, x[0], x[1], metrics[0], metrics[1],
           metrics[2]);
    return 0;
}
