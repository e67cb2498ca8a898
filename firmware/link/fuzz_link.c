/*
 * fuzz_link.c - random byte streams into the target side of rfpt_link, for gcc
 * -fsanitize=address,undefined on the host (tests/test_pil_link.py).
 *
 * usage: fuzz_link N SEED.  Each of the N streams goes into a fresh link and is one of: random
 * bytes (zeros frequent, so that frames are short), a valid CYCLE/HELLO/RESET frame with random
 * bytes flipped, or a random payload with a valid CRC (so the message decoder sees every
 * length and field; a quarter of the CYCLEs carry parameter updates, many of them bad: zero,
 * negative, NaN or huge gains, K_c, A_c, B_c).  Every answer the target sends must itself be a
 * valid frame, and every command of a REPLY finite.  Prints one line and exits 0; a sanitizer
 * report aborts (exit != 0).
 *
 * usage: fuzz_link --corrupt N SEED.  The frame check measured: N valid frames (CYCLE, HELLO,
 * RESET; 1 to 8 joints, with and without updates) each with 2 to 8 of its bytes substituted by
 * other random values (a zero among them splits the frame), fed to one link that would act on
 * any of them.  Counted: the corrupted frames the CRC did not catch (answered with anything but
 * ERROR(CRC)) and those acted on (answered with a REPLY or an INFO).  Prints one line; exits 1
 * if any corrupted frame was acted on.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "rfpt.h"
#include "rfpt_config.h"
#include "rfpt_link.h"

static const rfpt_params_t params = RFPT_CONFIG_INIT;

static uint64_t rng_state;

static uint32_t rnd(void) /* xorshift64* */
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return (uint32_t)((rng_state * 0x2545F4914F6CDD1DULL) >> 32);
}

typedef struct {
    uint8_t buf[4 * RFPT_LINK_MAX_FRAME];
    size_t len;
    unsigned long frames_out, bad_out, nonfinite_out;
    unsigned long crc_errors_out, acting_out; /* ERROR(CRC) answers; REPLY or INFO answers */
} sink_t;

static void sink_write(void *ctx, uint8_t b)
{
    sink_t *s = (sink_t *)ctx;
    if (b == 0) {
        uint8_t payload[RFPT_LINK_MAX_PAYLOAD];
        long n = rfpt_link_unframe(s->buf, s->len, payload, sizeof payload);
        rfpt_link_reply_t r;
        int j;
        if (n < 0)
            s->bad_out++;
        else if (payload[1] == RFPT_LINK_ERROR && payload[RFPT_LINK_HEADER] == RFPT_LINK_ERR_CRC)
            s->crc_errors_out++;
        else if (payload[1] == RFPT_LINK_REPLY || payload[1] == RFPT_LINK_INFO)
            s->acting_out++;
        if (n > 0 && payload[1] == RFPT_LINK_REPLY) {
            if (rfpt_link_decode_reply(payload, (size_t)n, &r) != 0)
                s->bad_out++;
            else
                for (j = 0; j < r.n_joints; ++j)
                    if (!isfinite(r.u[j]))
                        s->nonfinite_out++;
        }
        s->frames_out++;
        s->len = 0;
    } else if (s->len < sizeof s->buf) {
        s->buf[s->len++] = b;
    } else {
        s->bad_out++;
    }
}

static int no_read(void *ctx)
{
    (void)ctx;
    return -1;
}

static uint32_t counter(void *ctx)
{
    (void)ctx;
    return rnd();
}

static double random_real(void)
{
    switch (rnd() % 6) {
    case 0: return 0.0;
    case 1: return (double)NAN;
    case 2: return 1e308 * ((rnd() & 1) ? 10.0 : -10.0); /* +-inf */
    case 3: {
        uint64_t v = ((uint64_t)rnd() << 32) | rnd();
        double x;
        memcpy(&x, &v, sizeof x);
        return x;
    }
    default: return ((double)rnd() / 4294967296.0 - 0.5) * 4.0;
    }
}

/* what rfpt_params_check must refuse: a zero or negative gain (gains[order-1] = 0 among them),
 * K_c or A_c <= 0, B_c not +-1, or a gain so large the prescription overflows */
static double bad_update(int index)
{
    static const double bad[] = {0.0, -1.0, -1e-300, 1e-320, -0.0, 1e308, 0.5, 2.0};
    (void)index;
    return bad[rnd() % 8];
}

/* mostly an updatable index (K_c, B_c, A_c, a joint's gains or model, the vector model), any
 * index sometimes (past the block too) */
static uint16_t random_index(void)
{
    const int n = params.n_joints, m = params.model_size;
    uint16_t i;
    if (rnd() % 4 == 0)
        return (uint16_t)(rnd() % (RFPT_N_PACKED(n, m) + 40u));
    do
        i = (uint16_t)(rnd() % (unsigned)RFPT_N_PACKED(n, m));
    while (!rfpt_link_updatable(i, n, m));
    return i;
}

static size_t valid_payload(uint8_t *p, uint32_t seq, int n_joints)
{
    rfpt_link_cycle_t c;
    int j;
    uint32_t kind = rnd() % 8;
    if (kind == 0 || kind == 1) {
        p[0] = RFPT_LINK_VERSION;
        p[1] = kind == 0 ? RFPT_LINK_HELLO : RFPT_LINK_RESET;
        p[2] = (uint8_t)seq;
        p[3] = (uint8_t)(seq >> 8);
        p[4] = (uint8_t)(seq >> 16);
        p[5] = (uint8_t)(seq >> 24);
        return RFPT_LINK_HEADER;
    }
    memset(&c, 0, sizeof c);
    c.seq = seq;
    c.n_joints = (uint8_t)((rnd() % 8) ? n_joints : 1 + (int)(rnd() % RFPT_LINK_MAX_JOINTS));
    c.flags = (uint8_t)(((rnd() % 4 == 0) ? RFPT_LINK_CYCLE_PARAM : 0) |
                        ((rnd() % 2) ? RFPT_LINK_CYCLE_DERIVATIVES : 0));
    c.t = random_real();
    c.dt = (rnd() % 4) ? (double)params.dt : random_real();
    for (j = 0; j < c.n_joints; ++j) {
        c.joint[j].q = random_real();
        c.joint[j].dq = random_real();
        c.joint[j].ddq = random_real();
        c.joint[j].q_nom = random_real();
        c.joint[j].dq_nom = random_real();
        c.joint[j].ddq_nom = random_real();
    }
    c.n_params = (uint8_t)(1 + rnd() % RFPT_LINK_MAX_PARAMS);
    for (j = 0; j < c.n_params; ++j) {
        c.param_index[j] = random_index();
        c.param_value[j] = (rnd() % 2) ? random_real() : bad_update(c.param_index[j]);
    }
    return rfpt_link_encode_cycle(&c, p);
}

/* --corrupt: valid frames with 2..8 bytes substituted, into one link that acts on any valid one */
static int corrupt_main(unsigned long n, uint64_t seed)
{
    static rfpt_link_t link;
    static sink_t sink;
    uint8_t frame[RFPT_LINK_MAX_FRAME], p[RFPT_LINK_MAX_PAYLOAD];
    unsigned long i, undetected = 0, acted = 0, substituted = 0, bytes = 0;
    rfpt_link_io_t io;
    rng_state = seed * 0x9E3779B97F4A7C15ULL + 1;
    io.read_byte = no_read;
    io.write_byte = sink_write;
    io.read_cycles = NULL;
    io.cycle_mask = 0xFFFFFFFFu;
    io.clock_hz = 0u;
    io.ctx = &sink;
    for (i = 0; i < n; ++i) {
        size_t m, k, at[8];
        unsigned long crc_before, acting_before, subs, s_i, o;
        if (i % 1024 == 0) { /* a fresh link now and then */
            if (rfpt_link_init(&link, &params, params.n_joints, RFPT_CONFIG_FINGERPRINT, &io)
                != 0)
                return 2;
        }
        link.have_seq = 0; /* any CYCLE of the right dt and joint count would run */
        m = valid_payload(p, (uint32_t)i, link.n_joints);
        m = rfpt_link_frame(p, m, frame);
        subs = 2 + rnd() % 7;
        for (s_i = 0; s_i < subs; ++s_i) { /* distinct positions (not the delimiter) */
            uint8_t v = (uint8_t)(1u + rnd() % 255u); /* added mod 256: another value */
            do {
                at[s_i] = rnd() % (m - 1);
                for (o = 0; o < s_i && at[o] != at[s_i]; ++o)
                    ;
            } while (o < s_i);
            frame[at[s_i]] = (uint8_t)(frame[at[s_i]] + v);
        }
        substituted += subs;
        bytes += m;
        crc_before = sink.crc_errors_out;
        acting_before = sink.acting_out;
        sink.len = 0;
        (void)rfpt_link_feed(&link, 0); /* a delimiter first: the frame starts clean */
        for (k = 0; k < m; ++k)
            (void)rfpt_link_feed(&link, frame[k]);
        if (sink.acting_out != acting_before)
            ++acted;
        if (sink.crc_errors_out == crc_before || sink.acting_out != acting_before)
            ++undetected; /* no piece of it was caught by the CRC, or one was acted on */
    }
    printf("fuzz_link --corrupt: %lu corrupted frames (%lu bytes, %.2f bytes substituted per "
           "frame), %lu passed the CRC, %lu acted on\n", n, bytes, (double)substituted / (double)n,
           undetected, acted);
    return acted == 0 && sink.bad_out == 0 ? 0 : 1;
}

int main(int argc, char **argv)
{
    static rfpt_link_t link;
    static sink_t sink;
    static uint8_t stream[8 * RFPT_LINK_MAX_FRAME];
    unsigned long n = argc > 1 ? strtoul(argv[1], NULL, 10) : 100000ul, i, answered = 0;
    unsigned long bytes = 0, rejected = 0, acted = 0;
    rfpt_link_io_t io;
    if (argc > 1 && strcmp(argv[1], "--corrupt") == 0)
        return corrupt_main(argc > 2 ? strtoul(argv[2], NULL, 10) : 1000000ul,
                            argc > 3 ? strtoull(argv[3], NULL, 10) : 1ull);
    rng_state = (argc > 2 ? strtoull(argv[2], NULL, 10) : 1ull) * 0x9E3779B97F4A7C15ULL + 1;
    io.read_byte = no_read;
    io.write_byte = sink_write;
    io.read_cycles = counter;
    io.cycle_mask = 0xFFFFFFu;
    io.clock_hz = 25000000u;
    io.ctx = &sink;
    for (i = 0; i < n; ++i) {
        size_t len = 0, k;
        uint32_t mode = rnd() % 3;
        int n_joints = params.n_joints; /* frames of other joint counts too (valid_payload) */
        if (rfpt_link_init(&link, &params, n_joints, RFPT_CONFIG_FINGERPRINT, &io) != 0)
            return 2;
        sink.len = 0;
        if (mode == 0) { /* random bytes */
            len = rnd() % (2 * RFPT_LINK_MAX_FRAME);
            for (k = 0; k < len; ++k)
                stream[k] = (rnd() % 8 == 0) ? 0 : (uint8_t)rnd();
        } else { /* a few frames, valid ones mutated (mode 1) or random CRC-valid payloads */
            int frames = 1 + (int)(rnd() % 6);
            uint32_t seq = rnd() % 4;
            while (frames-- > 0 && len + RFPT_LINK_MAX_FRAME <= sizeof stream) {
                uint8_t p[RFPT_LINK_MAX_PAYLOAD];
                size_t m, flips;
                if (mode == 1) {
                    m = valid_payload(p, seq, n_joints);
                    seq += rnd() % 3;
                } else {
                    m = rnd() % (RFPT_LINK_MAX_PAYLOAD + 1);
                    for (k = 0; k < m; ++k)
                        p[k] = (uint8_t)rnd();
                    if (m >= 2 && rnd() % 2)
                        p[0] = RFPT_LINK_VERSION;
                    if (m >= 2 && rnd() % 2)
                        p[1] = (uint8_t)(rnd() % 2 ? RFPT_LINK_CYCLE : rnd());
                }
                m = rfpt_link_frame(p, m, stream + len);
                if (mode == 1)
                    for (flips = (rnd() % 2) ? 0 : 1 + rnd() % 2; flips > 0 && m > 1; --flips)
                        stream[len + rnd() % m] ^= (uint8_t)(1u << (rnd() % 8));
                len += m;
            }
        }
        bytes += len;
        for (k = 0; k < len; ++k)
            answered += (unsigned long)rfpt_link_feed(&link, stream[k]);
        rejected += link.crc_errors;
        acted += link.frames;
    }
    if (sink.bad_out || sink.nonfinite_out) {
        printf("fuzz_link: %lu invalid frames, %lu non-finite commands sent by the target\n",
               sink.bad_out, sink.nonfinite_out);
        return 1;
    }
    printf("fuzz_link: %lu streams, %lu bytes, %lu frames answered (%lu rejected, %lu cycles "
           "run), %lu answers all valid\n", n, bytes, answered, rejected, acted,
           sink.frames_out);
    return 0;
}
