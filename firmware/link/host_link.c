/*
 * host_link.c - host harness of rfpt_link (ctypes): the codecs for the C/Python agreement
 * tests, and a device simulator (the target side on memory buffers) for the real-port test.
 *
 * Compiled together with src/rfpt.c, link/rfpt_link.c and one generated rfpt_config.h (one
 * axis or n joints: the one controller of rfpt.h, with the limits the header names).
 */
#define _POSIX_C_SOURCE 199309L
#include <string.h>
#include <time.h>

#include "rfpt_config.h"
#include "rfpt.h"
#include "rfpt_link.h"

static const rfpt_params_t config_params = RFPT_CONFIG_INIT;

int pil_host_version(void) { return RFPT_LINK_VERSION; }
int pil_host_max_joints(void) { return RFPT_LINK_MAX_JOINTS; }
int pil_host_real_size(void) { return (int)sizeof(RFPT_REAL); }

uint32_t pil_host_crc32(const uint8_t *d, size_t n) { return rfpt_crc32(d, n); }

int pil_host_packed_params(void) { return RFPT_CONFIG_N_PACKED; }

/* joints of the compiled block */
int pil_host_n_joints(void) { return config_params.n_joints; }

size_t pil_host_cobs_encode(const uint8_t *in, size_t n, uint8_t *out)
{
    return rfpt_cobs_encode(in, n, out);
}

long pil_host_cobs_decode(const uint8_t *in, size_t n, uint8_t *out, size_t cap)
{
    return rfpt_cobs_decode(in, n, out, cap);
}

size_t pil_host_frame(const uint8_t *payload, size_t n, uint8_t *out)
{
    return rfpt_link_frame(payload, n, out);
}

long pil_host_unframe(const uint8_t *frame, size_t n, uint8_t *payload, size_t cap)
{
    return rfpt_link_unframe(frame, n, payload, cap);
}

/* CYCLE payload -> flat: seq, n, flags, t, dt, 6 per joint, n_params, then
 * RFPT_LINK_MAX_PARAMS pairs (param_index, param_value) */
int pil_host_decode_cycle(const uint8_t *payload, size_t n, double *out)
{
    rfpt_link_cycle_t c;
    int j, k = 0, err = rfpt_link_decode_cycle(payload, n, &c);
    if (err)
        return err;
    out[k++] = c.seq;
    out[k++] = c.n_joints;
    out[k++] = c.flags;
    out[k++] = c.t;
    out[k++] = c.dt;
    for (j = 0; j < c.n_joints; ++j) {
        out[k++] = c.joint[j].q;
        out[k++] = c.joint[j].dq;
        out[k++] = c.joint[j].ddq;
        out[k++] = c.joint[j].q_nom;
        out[k++] = c.joint[j].dq_nom;
        out[k++] = c.joint[j].ddq_nom;
    }
    out[k++] = c.n_params;
    for (j = 0; j < RFPT_LINK_MAX_PARAMS; ++j) {
        out[k++] = j < c.n_params ? c.param_index[j] : 0.0;
        out[k++] = j < c.n_params ? c.param_value[j] : 0.0;
    }
    return 0;
}

/* flat (the layout above) -> CYCLE payload; returns its length */
size_t pil_host_encode_cycle(const double *in, uint8_t *payload)
{
    rfpt_link_cycle_t c;
    int j, k = 5;
    memset(&c, 0, sizeof c);
    c.seq = (uint32_t)in[0];
    c.n_joints = (uint8_t)in[1];
    c.flags = (uint8_t)in[2];
    c.t = in[3];
    c.dt = in[4];
    for (j = 0; j < c.n_joints && j < RFPT_LINK_MAX_JOINTS; ++j, k += 6) {
        c.joint[j].q = in[k];
        c.joint[j].dq = in[k + 1];
        c.joint[j].ddq = in[k + 2];
        c.joint[j].q_nom = in[k + 3];
        c.joint[j].dq_nom = in[k + 4];
        c.joint[j].ddq_nom = in[k + 5];
    }
    c.n_params = (uint8_t)in[k];
    for (j = 0; j < RFPT_LINK_MAX_PARAMS; ++j) {
        c.param_index[j] = (uint16_t)in[k + 1 + 2 * j];
        c.param_value[j] = in[k + 2 + 2 * j];
    }
    return rfpt_link_encode_cycle(&c, payload);
}

size_t pil_host_encode_reply(uint32_t seq, int n, int flags, unsigned crc_errors,
                             uint32_t cycles, const double *u, const int32_t *fault,
                             uint8_t *payload)
{
    rfpt_link_reply_t r;
    int j;
    memset(&r, 0, sizeof r);
    r.seq = seq;
    r.n_joints = (uint8_t)n;
    r.flags = (uint8_t)flags;
    r.crc_errors = (uint16_t)crc_errors;
    r.cycles = cycles;
    for (j = 0; j < n && j < RFPT_LINK_MAX_JOINTS; ++j) {
        r.u[j] = u[j];
        r.fault[j] = (uint8_t)fault[j];
    }
    return rfpt_link_encode_reply(&r, payload);
}

/* REPLY payload -> flat: seq, n, flags, crc_errors, cycles, then (u, fault) per joint */
int pil_host_decode_reply(const uint8_t *payload, size_t n, double *out)
{
    rfpt_link_reply_t r;
    int j, k = 0, err = rfpt_link_decode_reply(payload, n, &r);
    if (err)
        return err;
    out[k++] = r.seq;
    out[k++] = r.n_joints;
    out[k++] = r.flags;
    out[k++] = r.crc_errors;
    out[k++] = r.cycles;
    for (j = 0; j < r.n_joints; ++j) {
        out[k++] = r.u[j];
        out[k++] = r.fault[j];
    }
    return 0;
}

/* --- device simulator: the target side over memory buffers ---------------------------------- */

typedef struct {
    rfpt_link_t link;
    uint8_t *out;
    size_t out_len, out_cap;
} pil_device_t;

static void dev_write(void *ctx, uint8_t b)
{
    pil_device_t *d = (pil_device_t *)ctx;
    if (d->out_len < d->out_cap)
        d->out[d->out_len++] = b;
}

static int dev_read(void *ctx)
{
    (void)ctx;
    return -1;
}

static uint32_t dev_cycles(void *ctx)
{
    struct timespec ts;
    (void)ctx;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint32_t)((uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec);
}

int pil_host_device_size(void) { return (int)sizeof(pil_device_t); }

int pil_host_device_init(void *mem, int n_joints)
{
    pil_device_t *d = (pil_device_t *)mem;
    rfpt_link_io_t io;
    io.read_byte = dev_read;
    io.write_byte = dev_write;
    io.read_cycles = dev_cycles;
    io.cycle_mask = 0xFFFFFFFFu;
    io.clock_hz = 1000000000u;
    io.ctx = d;
    d->out = NULL;
    d->out_len = d->out_cap = 0;
    return rfpt_link_init(&d->link, &config_params, n_joints, RFPT_CONFIG_FINGERPRINT, &io);
}

/* Feed n received bytes; the answers go to out (room for cap bytes); returns their length. */
size_t pil_host_device_feed(void *mem, const uint8_t *in, size_t n, uint8_t *out, size_t cap)
{
    pil_device_t *d = (pil_device_t *)mem;
    size_t i;
    d->link.io.ctx = d; /* the buffer may have moved (ctypes) */
    d->link.ctrl.armed = &d->link.params[d->link.active]; /* and the block with it */
    d->out = out;
    d->out_len = 0;
    d->out_cap = cap;
    for (i = 0; i < n; ++i)
        (void)rfpt_link_feed(&d->link, in[i]);
    return d->out_len;
}

/* the fingerprint rfpt_link_params_fingerprint gives the compiled block, and the gains in force
 * of joint j (RFPT_MAX_ORDER entries) */
void pil_host_device_params(const void *mem, int j, char *fingerprint, double *gains)
{
    const pil_device_t *d = (const pil_device_t *)mem;
    int i;
    rfpt_link_params_fingerprint(&d->link.compiled, fingerprint);
    for (i = 0; i < RFPT_MAX_ORDER; ++i)
        gains[i] = (double)d->link.params[d->link.active].joint[j].gains[i];
}

/* crc_errors, frames acted on, NaN cycles bridged */
void pil_host_device_counters(const void *mem, double *out)
{
    const pil_device_t *d = (const pil_device_t *)mem;
    out[0] = d->link.crc_errors;
    out[1] = d->link.frames;
    out[2] = d->link.bridged;
}
