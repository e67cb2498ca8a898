/*
 * link_behaviour.c - small tests of the target side of rfpt_link, one per behaviour, run from
 * tests/test_pil_link.py (built with -fsanitize=address,undefined and the scenario's
 * rfpt_config.h).
 *
 * usage: link_behaviour NAME   (exit 0: passed; 1: failed, with the reason on stderr)
 *        link_behaviour --list (the names)
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "rfpt.h"
#include "rfpt_config.h"
#include "rfpt_link.h"

static const rfpt_params_t compiled = RFPT_CONFIG_INIT;

#define CHECK(cond)                                                                     \
    do {                                                                                \
        if (!(cond)) {                                                                  \
            fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond);    \
            return 1;                                                                   \
        }                                                                               \
    } while (0)

/* the target's answers: the payload of the latest frame it sent */
typedef struct {
    uint8_t buf[RFPT_LINK_MAX_FRAME];
    size_t len;
    uint8_t payload[RFPT_LINK_MAX_PAYLOAD];
    long n;
} sink_t;

static void sink_write(void *ctx, uint8_t b)
{
    sink_t *s = (sink_t *)ctx;
    if (b == 0) {
        s->n = rfpt_link_unframe(s->buf, s->len, s->payload, sizeof s->payload);
        s->len = 0;
    } else if (s->len < sizeof s->buf) {
        s->buf[s->len++] = b;
    }
}

static int no_read(void *ctx)
{
    (void)ctx;
    return -1;
}

static void send(rfpt_link_t *l, const uint8_t *payload, size_t n)
{
    uint8_t frame[RFPT_LINK_MAX_FRAME];
    size_t m = rfpt_link_frame(payload, n, frame), i;
    for (i = 0; i < m; ++i)
        (void)rfpt_link_feed(l, frame[i]);
}

static int open_link(rfpt_link_t *l, sink_t *s)
{
    rfpt_link_io_t io;
    memset(&io, 0, sizeof io);
    io.read_byte = no_read;
    io.write_byte = sink_write;
    io.cycle_mask = 0xFFFFFFFFu;
    io.ctx = s;
    memset(s, 0, sizeof *s);
    return rfpt_link_init(l, &compiled, 1, RFPT_CONFIG_FINGERPRINT, &io);
}

/* one CYCLE of a slow sine (within the guards), with n_up updates; the reply into *r */
static int cycle(rfpt_link_t *l, sink_t *s, uint32_t k, unsigned n_up, const uint16_t *index,
                 const double *value, rfpt_link_reply_t *r)
{
    rfpt_link_cycle_t c;
    uint8_t p[RFPT_LINK_MAX_PAYLOAD];
    double t = (double)k * (double)compiled.dt;
    unsigned i;
    memset(&c, 0, sizeof c);
    c.seq = k;
    c.n_joints = 1;
    c.flags = n_up ? RFPT_LINK_CYCLE_PARAM : 0;
    c.t = t;
    c.dt = (double)compiled.dt;
    c.joint[0].q = 0.09 * sin(10.0 * t);
    c.joint[0].q_nom = 0.1 * sin(10.0 * t);
    c.joint[0].dq_nom = cos(10.0 * t);
    c.joint[0].ddq_nom = -10.0 * sin(10.0 * t);
    c.n_params = (uint8_t)n_up;
    for (i = 0; i < n_up; ++i) {
        c.param_index[i] = index[i];
        c.param_value[i] = value[i];
    }
    send(l, p, rfpt_link_encode_cycle(&c, p));
    return s->n > 0 && rfpt_link_decode_reply(s->payload, (size_t)s->n, r) == 0;
}

/* HELLO (reset = 0) or RESET: the INFO's fingerprint into fp[16] */
static int info(rfpt_link_t *l, sink_t *s, int reset, uint32_t seq, char fp[16])
{
    uint8_t p[RFPT_LINK_HEADER] = {RFPT_LINK_VERSION, 0, 0, 0, 0, 0};
    p[1] = reset ? RFPT_LINK_RESET : RFPT_LINK_HELLO;
    p[2] = (uint8_t)seq;
    send(l, p, sizeof p);
    if (!(s->n == RFPT_LINK_HEADER + RFPT_LINK_INFO_BODY && s->payload[1] == RFPT_LINK_INFO))
        return 0;
    memcpy(fp, s->payload + RFPT_LINK_HEADER + 16, 16);
    return 1;
}

/* packed indices of joint 0's gains (order 3: gains[2] the last) */
#define GAIN_0 (RFPT_P_JOINTS + RFPT_PJ_GAINS)
#define GAIN_1 (GAIN_0 + 1)
#define GAIN_LAST (GAIN_0 + 2)

static int RefusedUpdateKeepsTheControllerRunning(void)
{
    static rfpt_link_t a, b; /* b: the same cycles without any update */
    static sink_t sa, sb;
    const uint16_t idx[3][3] = {{GAIN_LAST}, {GAIN_1}, {GAIN_0, GAIN_1, GAIN_LAST}};
    const double val[3][3] = {{0.0}, {-768.0}, {48.0, 768.0, -0.0}};
    const unsigned n_up[3] = {1, 1, 3};
    rfpt_link_reply_t ra, rb;
    double u_prev = 0.0;
    uint32_t k;
    int which;
    CHECK(compiled.order == 3);
    for (which = 0; which < 3; ++which) {
        CHECK(open_link(&a, &sa) == 0 && open_link(&b, &sb) == 0);
        for (k = 0; k < 60; ++k) {
            int up = k == 20;
            CHECK(cycle(&a, &sa, k, up ? n_up[which] : 0, idx[which], val[which], &ra));
            CHECK(cycle(&b, &sb, k, 0, NULL, NULL, &rb));
            if (up)
                CHECK((ra.flags & RFPT_LINK_FLAG_PARAM_REJECTED)
                      && !(ra.flags & RFPT_LINK_FLAG_PARAM_APPLIED));
            CHECK(isfinite(ra.u[0]) && ra.u[0] == rb.u[0]);
            CHECK(k == 0 || ra.fault[0] == RFPT_FAULT_NONE);
            if (k > 20)
                CHECK(ra.u[0] != u_prev); /* still changing: not frozen */
            u_prev = ra.u[0];
        }
        CHECK(a.modified == 0 && memcmp(a.params[a.active].joint[0].gains,
                                        compiled.joint[0].gains, sizeof compiled.joint[0].gains)
                                     == 0);
    }
    return 0;
}

static int ResetRestoresTheCompiledBlock(void)
{
    static rfpt_link_t l, fresh;
    static sink_t s, sf;
    const uint16_t idx[3] = {GAIN_0, GAIN_1, GAIN_LAST};
    const double val[3] = {60.0, 1200.0, 8000.0}; /* lambda = 20 */
    rfpt_link_reply_t r, rf;
    char fp[16], mine[16];
    uint32_t k;
    CHECK(open_link(&l, &s) == 0 && open_link(&fresh, &sf) == 0);
    CHECK(info(&l, &s, 0, 1, fp) && memcmp(fp, RFPT_CONFIG_FINGERPRINT, 16) == 0);
    rfpt_link_params_fingerprint(&compiled, mine); /* the C SHA-256 is the exporter's */
    CHECK(memcmp(mine, RFPT_CONFIG_FINGERPRINT, 16) == 0);
    for (k = 0; k < 30; ++k) {
        CHECK(cycle(&l, &s, k, k == 10 ? 3 : 0, idx, val, &r));
        if (k == 10)
            CHECK(r.flags & RFPT_LINK_FLAG_PARAM_APPLIED);
    }
    CHECK(l.params[l.active].joint[0].gains[2] == 8000.0);
    CHECK(info(&l, &s, 0, 2, fp)); /* HELLO: the block in force */
    rfpt_link_params_fingerprint(&l.params[l.active], mine);
    CHECK(memcmp(fp, mine, 16) == 0 && memcmp(fp, RFPT_CONFIG_FINGERPRINT, 16) != 0);
    CHECK(info(&l, &s, 1, 3, fp)); /* RESET: the compiled block, its fingerprint */
    CHECK(memcmp(fp, RFPT_CONFIG_FINGERPRINT, 16) == 0);
    CHECK(memcmp(l.params[l.active].joint[0].gains, compiled.joint[0].gains,
                 sizeof compiled.joint[0].gains) == 0);
    for (k = 0; k < 30; ++k) { /* and the outputs of a fresh target */
        CHECK(cycle(&l, &s, k, 0, NULL, NULL, &r) && cycle(&fresh, &sf, k, 0, NULL, NULL, &rf));
        CHECK(r.u[0] == rf.u[0]);
    }
    return 0;
}

static int BadCompiledBlockRefusedAtInit(void)
{
    static rfpt_link_t l;
    rfpt_params_t bad = compiled;
    rfpt_link_io_t io;
    memset(&io, 0, sizeof io);
    io.read_byte = no_read;
    bad.joint[0].gains[bad.order - 1] = 0.0;
    CHECK(rfpt_link_init(&l, &bad, 1, NULL, &io) == -1);
    CHECK(rfpt_link_init(&l, &compiled, 1, NULL, &io) == -1); /* no write_byte */
    return 0;
}

static int OnlyTheTunableEntriesUpdate(void)
{
    /* the structure is fixed: the order, dt, a compartment coefficient, a guard, the joint
     * count, an index past the block are refused; K_c, a gain, a model parameter are not */
    static rfpt_link_t l;
    static sink_t s;
    const uint16_t fixed[] = {RFPT_P_ORDER, RFPT_P_DT, RFPT_P_N_JOINTS,
                              RFPT_P_JOINTS + RFPT_PJ_FILTER_QV,
                              RFPT_P_JOINTS + RFPT_PJ_GUARDS + RFPT_JG_U_LIMIT,
                              RFPT_N_PACKED(1, 0), 65535};
    const uint16_t tunable[] = {RFPT_P_K_C, GAIN_1, RFPT_P_JOINTS + RFPT_PJ_MODEL + 1};
    rfpt_link_reply_t r;
    uint32_t k = 0;
    size_t i;
    CHECK(open_link(&l, &s) == 0);
    for (i = 0; i < sizeof fixed / sizeof fixed[0]; ++i) {
        const double v = 2.0;
        CHECK(!rfpt_link_updatable(fixed[i], 1, compiled.model_size));
        CHECK(cycle(&l, &s, k++, 1, &fixed[i], &v, &r));
        CHECK((r.flags & RFPT_LINK_FLAG_PARAM_REJECTED) && l.modified == 0);
    }
    for (i = 0; i < sizeof tunable / sizeof tunable[0]; ++i) {
        double v;
        double packed[RFPT_MAX_PACKED];
        CHECK(rfpt_params_pack(&l.params[l.active], packed, RFPT_MAX_PACKED) > tunable[i]);
        v = packed[tunable[i]] * 1.01;
        CHECK(rfpt_link_updatable(tunable[i], 1, compiled.model_size));
        CHECK(cycle(&l, &s, k++, 1, &tunable[i], &v, &r));
        CHECK((r.flags & RFPT_LINK_FLAG_PARAM_APPLIED) && l.modified == 1);
        CHECK(rfpt_params_pack(&l.params[l.active], packed, RFPT_MAX_PACKED) > tunable[i]);
        CHECK(packed[tunable[i]] == (double)(RFPT_REAL)v);
    }
    return 0;
}

typedef int (*test_fn)(void);
static const struct {
    const char *name;
    test_fn fn;
} tests[] = {
    {"RefusedUpdateKeepsTheControllerRunning", RefusedUpdateKeepsTheControllerRunning},
    {"ResetRestoresTheCompiledBlock", ResetRestoresTheCompiledBlock},
    {"BadCompiledBlockRefusedAtInit", BadCompiledBlockRefusedAtInit},
    {"OnlyTheTunableEntriesUpdate", OnlyTheTunableEntriesUpdate},
};

int main(int argc, char **argv)
{
    size_t i;
    if (argc == 2 && strcmp(argv[1], "--list") == 0) {
        for (i = 0; i < sizeof tests / sizeof tests[0]; ++i)
            printf("%s\n", tests[i].name);
        return 0;
    }
    for (i = 0; argc == 2 && i < sizeof tests / sizeof tests[0]; ++i)
        if (strcmp(argv[1], tests[i].name) == 0)
            return tests[i].fn();
    fprintf(stderr, "usage: link_behaviour NAME | --list\n");
    return 2;
}
