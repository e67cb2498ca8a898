/*
 * rfpt_link.c - the framed serial protocol of rfpt_link.h: COBS, CRC-16/CCITT-FALSE, the
 * message codecs and the target side.  C99, no heap, no global state.
 */
#include "rfpt_link.h"

#include <math.h>
#include <string.h>

/* --- framing ------------------------------------------------------------------------------- */

uint16_t rfpt_crc16(const uint8_t *data, size_t n)
{
    uint16_t crc = 0xFFFFu;
    size_t i;
    int b;
    for (i = 0; i < n; ++i) {
        crc ^= (uint16_t)((uint16_t)data[i] << 8);
        for (b = 0; b < 8; ++b)
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
    }
    return crc;
}

size_t rfpt_cobs_encode(const uint8_t *in, size_t n, uint8_t *out)
{
    size_t code_at = 0, o = 1, i;
    uint8_t code = 1;
    for (i = 0; i < n; ++i) {
        if (in[i] == 0) {
            out[code_at] = code;
            code_at = o++;
            code = 1;
        } else {
            out[o++] = in[i];
            if (++code == 0xFF) {
                out[code_at] = code;
                code_at = o++;
                code = 1;
            }
        }
    }
    out[code_at] = code;
    return o;
}

long rfpt_cobs_decode(const uint8_t *in, size_t n, uint8_t *out, size_t cap)
{
    size_t i = 0, o = 0;
    while (i < n) {
        uint8_t code = in[i++];
        size_t k;
        if (code == 0)
            return -1;
        for (k = 1; k < code; ++k) {
            if (i >= n || in[i] == 0 || o >= cap)
                return -1;
            out[o++] = in[i++];
        }
        if (code != 0xFF && i < n) {
            if (o >= cap)
                return -1;
            out[o++] = 0;
        }
    }
    return (long)o;
}

size_t rfpt_link_frame(const uint8_t *payload, size_t n, uint8_t *out)
{
    uint8_t buf[RFPT_LINK_MAX_PAYLOAD + 2];
    uint16_t crc;
    size_t m;
    if (n > RFPT_LINK_MAX_PAYLOAD)
        return 0;
    memcpy(buf, payload, n);
    crc = rfpt_crc16(payload, n);
    buf[n] = (uint8_t)(crc & 0xFFu);
    buf[n + 1] = (uint8_t)(crc >> 8);
    m = rfpt_cobs_encode(buf, n + 2, out);
    out[m] = 0;
    return m + 1;
}

long rfpt_link_unframe(const uint8_t *frame, size_t n, uint8_t *payload, size_t cap)
{
    uint8_t buf[RFPT_LINK_MAX_PAYLOAD + 2];
    long m = rfpt_cobs_decode(frame, n, buf, sizeof buf);
    uint16_t crc;
    if (m < RFPT_LINK_HEADER + 2 || (size_t)(m - 2) > cap)
        return -1;
    crc = (uint16_t)(buf[m - 2] | ((uint16_t)buf[m - 1] << 8));
    if (crc != rfpt_crc16(buf, (size_t)(m - 2)))
        return -1;
    memcpy(payload, buf, (size_t)(m - 2));
    return m - 2;
}

/* --- little-endian numbers ----------------------------------------------------------------- */

static void put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)(v & 0xFFu);
    p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t *p, uint32_t v)
{
    int i;
    for (i = 0; i < 4; ++i)
        p[i] = (uint8_t)((v >> (8 * i)) & 0xFFu);
}

static void put_f64(uint8_t *p, double x)
{
    uint64_t v;
    int i;
    memcpy(&v, &x, sizeof v);
    for (i = 0; i < 8; ++i)
        p[i] = (uint8_t)((v >> (8 * i)) & 0xFFu);
}

static uint16_t get_u16(const uint8_t *p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) |
           ((uint32_t)p[3] << 24);
}

static double get_f64(const uint8_t *p)
{
    uint64_t v = 0;
    double x;
    int i;
    for (i = 0; i < 8; ++i)
        v |= (uint64_t)p[i] << (8 * i);
    memcpy(&x, &v, sizeof x);
    return x;
}

static void put_header(uint8_t *p, uint8_t type, uint32_t seq)
{
    p[0] = RFPT_LINK_VERSION;
    p[1] = type;
    put_u32(p + 2, seq);
}

/* --- messages ------------------------------------------------------------------------------ */

size_t rfpt_link_encode_cycle(const rfpt_link_cycle_t *c, uint8_t *p)
{
    size_t o = RFPT_LINK_HEADER;
    int j, n = c->n_joints > RFPT_LINK_MAX_JOINTS ? RFPT_LINK_MAX_JOINTS : c->n_joints;
    put_header(p, RFPT_LINK_CYCLE, c->seq);
    p[o++] = (uint8_t)n;
    p[o++] = c->flags;
    put_f64(p + o, c->t);
    o += 8;
    put_f64(p + o, c->dt);
    o += 8;
    for (j = 0; j < n; ++j) {
        const rfpt_link_joint_in_t *q = &c->joint[j];
        const double v[6] = {q->q, q->q_nom, q->dq_nom, q->ddq_nom, q->dq, q->ddq};
        int i, m = (c->flags & RFPT_LINK_CYCLE_DERIVATIVES) ? 6 : 4;
        for (i = 0; i < m; ++i, o += 8)
            put_f64(p + o, v[i]);
    }
    if (c->flags & RFPT_LINK_CYCLE_PARAM) {
        unsigned i, m = c->n_params > RFPT_LINK_MAX_PARAMS ? RFPT_LINK_MAX_PARAMS : c->n_params;
        p[o++] = (uint8_t)m;
        for (i = 0; i < m; ++i, o += RFPT_LINK_PARAM_BODY) {
            p[o] = c->param_index[i];
            put_f64(p + o + 1, c->param_value[i]);
        }
    }
    return o;
}

int rfpt_link_decode_cycle(const uint8_t *p, size_t n, rfpt_link_cycle_t *c)
{
    size_t o = RFPT_LINK_HEADER, want, joint;
    int j;
    if (n < RFPT_LINK_HEADER)
        return RFPT_LINK_ERR_LENGTH;
    if (p[0] != RFPT_LINK_VERSION)
        return RFPT_LINK_ERR_VERSION;
    if (p[1] != RFPT_LINK_CYCLE)
        return RFPT_LINK_ERR_TYPE;
    if (n < RFPT_LINK_HEADER + RFPT_LINK_CYCLE_FIXED)
        return RFPT_LINK_ERR_LENGTH;
    c->seq = get_u32(p + 2);
    c->n_joints = p[o++];
    c->flags = p[o++];
    if (c->n_joints < 1 || c->n_joints > RFPT_LINK_MAX_JOINTS)
        return RFPT_LINK_ERR_JOINTS;
    joint = RFPT_LINK_JOINT_IN + ((c->flags & RFPT_LINK_CYCLE_DERIVATIVES) ? RFPT_LINK_JOINT_DERIV
                                                                          : 0);
    want = RFPT_LINK_HEADER + RFPT_LINK_CYCLE_FIXED + (size_t)c->n_joints * joint;
    c->n_params = 0;
    if (c->flags & RFPT_LINK_CYCLE_PARAM) { /* u8 count (1..RFPT_LINK_MAX_PARAMS), the updates */
        if (n <= want || p[want] < 1 || p[want] > RFPT_LINK_MAX_PARAMS)
            return RFPT_LINK_ERR_LENGTH;
        c->n_params = p[want];
        want += 1 + (size_t)c->n_params * RFPT_LINK_PARAM_BODY;
    }
    if (n != want || (c->flags & ~(RFPT_LINK_CYCLE_PARAM | RFPT_LINK_CYCLE_DERIVATIVES)) != 0)
        return RFPT_LINK_ERR_LENGTH;
    c->t = get_f64(p + o);
    o += 8;
    c->dt = get_f64(p + o);
    o += 8;
    for (j = 0; j < c->n_joints; ++j) {
        rfpt_link_joint_in_t *q = &c->joint[j];
        q->q = get_f64(p + o);
        q->q_nom = get_f64(p + o + 8);
        q->dq_nom = get_f64(p + o + 16);
        q->ddq_nom = get_f64(p + o + 24);
        q->dq = q->ddq = 0.0;
        if (c->flags & RFPT_LINK_CYCLE_DERIVATIVES) {
            q->dq = get_f64(p + o + 32);
            q->ddq = get_f64(p + o + 40);
        }
        o += joint;
    }
    if (c->n_params > 0) {
        unsigned i;
        for (i = 0, ++o; i < c->n_params; ++i, o += RFPT_LINK_PARAM_BODY) {
            c->param_index[i] = p[o];
            c->param_value[i] = get_f64(p + o + 1);
        }
    }
    return 0;
}

size_t rfpt_link_encode_reply(const rfpt_link_reply_t *r, uint8_t *p)
{
    size_t o = RFPT_LINK_HEADER;
    int j, n = r->n_joints > RFPT_LINK_MAX_JOINTS ? RFPT_LINK_MAX_JOINTS : r->n_joints;
    put_header(p, RFPT_LINK_REPLY, r->seq);
    p[o++] = (uint8_t)n;
    p[o++] = r->flags;
    put_u16(p + o, r->crc_errors);
    o += 2;
    put_u32(p + o, r->cycles);
    o += 4;
    for (j = 0; j < n; ++j) {
        put_f64(p + o, r->u[j]);
        p[o + 8] = r->fault[j];
        o += RFPT_LINK_JOINT_OUT;
    }
    return o;
}

int rfpt_link_decode_reply(const uint8_t *p, size_t n, rfpt_link_reply_t *r)
{
    size_t o = RFPT_LINK_HEADER;
    int j;
    if (n < RFPT_LINK_HEADER)
        return RFPT_LINK_ERR_LENGTH;
    if (p[0] != RFPT_LINK_VERSION)
        return RFPT_LINK_ERR_VERSION;
    if (p[1] != RFPT_LINK_REPLY)
        return RFPT_LINK_ERR_TYPE;
    if (n < RFPT_LINK_HEADER + RFPT_LINK_REPLY_FIXED)
        return RFPT_LINK_ERR_LENGTH;
    r->seq = get_u32(p + 2);
    r->n_joints = p[o++];
    r->flags = p[o++];
    if (r->n_joints < 1 || r->n_joints > RFPT_LINK_MAX_JOINTS)
        return RFPT_LINK_ERR_JOINTS;
    if (n != RFPT_LINK_HEADER + RFPT_LINK_REPLY_FIXED + (size_t)r->n_joints * RFPT_LINK_JOINT_OUT)
        return RFPT_LINK_ERR_LENGTH;
    r->crc_errors = get_u16(p + o);
    o += 2;
    r->cycles = get_u32(p + o);
    o += 4;
    for (j = 0; j < r->n_joints; ++j) {
        r->u[j] = get_f64(p + o);
        r->fault[j] = p[o + 8];
        o += RFPT_LINK_JOINT_OUT;
    }
    return 0;
}

size_t rfpt_link_encode_info(uint32_t seq, const rfpt_link_info_t *info, uint8_t *p)
{
    size_t o = RFPT_LINK_HEADER;
    put_header(p, RFPT_LINK_INFO, seq);
    p[o++] = info->n_joints;
    p[o++] = info->real_size;
    p[o++] = info->max_joints;
    p[o++] = info->reserved;
    put_u32(p + o, info->clock_hz);
    o += 4;
    put_f64(p + o, info->dt);
    o += 8;
    memcpy(p + o, info->fingerprint, sizeof info->fingerprint);
    o += sizeof info->fingerprint;
    return o;
}

size_t rfpt_link_encode_error(uint32_t seq, uint8_t code, uint16_t crc_errors, uint8_t *p)
{
    put_header(p, RFPT_LINK_ERROR, seq);
    p[RFPT_LINK_HEADER] = code;
    p[RFPT_LINK_HEADER + 1] = RFPT_LINK_VERSION;
    put_u16(p + RFPT_LINK_HEADER + 2, crc_errors);
    return RFPT_LINK_HEADER + RFPT_LINK_ERROR_BODY;
}

/* --- the target side ----------------------------------------------------------------------- */

/* The only calls into the controller's API (rfpt.h, or the external controller): a fresh
 * state, and one cycle of every joint. */
static void controllers_reset(rfpt_link_t *l)
{
    int j;
    if (l->external) {
        l->ext.reset(l->ext.ctx);
        return;
    }
    for (j = 0; j < l->n_joints; ++j)
        (void)rfpt_init(&l->ctrl[j], &l->params[l->active]);
}

static void controllers_cycle(rfpt_link_t *l, const rfpt_link_joint_in_t *in, double *u,
                              uint8_t *fault)
{
    int j;
    if (l->external) {
        l->ext.step(l->ext.ctx, l->n_joints, in, u, fault);
        return;
    }
    for (j = 0; j < l->n_joints; ++j) {
        const rfpt_link_joint_in_t *q = &in[j];
        u[j] = (double)rfpt_step(&l->params[l->active], &l->ctrl[j], (RFPT_REAL)q->q, (RFPT_REAL)q->dq,
                                 (RFPT_REAL)q->ddq, (RFPT_REAL)q->q_nom, (RFPT_REAL)q->dq_nom,
                                 (RFPT_REAL)q->ddq_nom);
        fault[j] = (uint8_t)l->ctrl[j].diag.fault;
    }
}

/* The compiled control period [s] and sizeof the controller's real type. */
static double link_dt(const rfpt_link_t *l)
{
    return l->external ? l->ext.dt : (double)l->params[l->active].dt;
}

static size_t link_real_size(const rfpt_link_t *l)
{
    return l->external ? (size_t)l->ext.real_size : sizeof(RFPT_REAL);
}

int rfpt_link_init(rfpt_link_t *l, const rfpt_params_t *p, int n_joints, const char *fingerprint,
                   const rfpt_link_io_t *io)
{
    if (!l || !p || !io || n_joints < 1 || n_joints > RFPT_LINK_MAX_JOINTS)
        return -1;
    memset(l, 0, sizeof *l);
    l->io = *io;
    l->params[0] = *p;
    l->fingerprint = fingerprint;
    l->n_joints = n_joints;
    controllers_reset(l);
    return 0;
}

int rfpt_link_init_controller(rfpt_link_t *l, int n_joints, const char *fingerprint,
                              const rfpt_link_io_t *io, const rfpt_link_controller_t *ctrl)
{
    if (!l || !io || !ctrl || !ctrl->reset || !ctrl->step || n_joints < 1 ||
        n_joints > RFPT_LINK_MAX_JOINTS)
        return -1;
    memset(l, 0, sizeof *l);
    l->io = *io;
    l->ext = *ctrl;
    l->external = 1;
    l->fingerprint = fingerprint;
    l->n_joints = n_joints;
    controllers_reset(l);
    return 0;
}

static void send_payload(rfpt_link_t *l, const uint8_t *payload, size_t n)
{
    uint8_t frame[RFPT_LINK_MAX_FRAME];
    size_t m = rfpt_link_frame(payload, n, frame), i;
    for (i = 0; i < m; ++i)
        l->io.write_byte(l->io.ctx, frame[i]);
}

static void send_error(rfpt_link_t *l, uint32_t seq, uint8_t code)
{
    uint8_t p[RFPT_LINK_HEADER + RFPT_LINK_ERROR_BODY];
    send_payload(l, p, rfpt_link_encode_error(seq, code, l->crc_errors, p));
}

static void send_info(rfpt_link_t *l, uint32_t seq)
{
    uint8_t p[RFPT_LINK_HEADER + RFPT_LINK_INFO_BODY];
    rfpt_link_info_t info;
    size_t k;
    memset(&info, 0, sizeof info);
    info.n_joints = (uint8_t)l->n_joints;
    info.real_size = (uint8_t)link_real_size(l);
    info.max_joints = RFPT_LINK_MAX_JOINTS;
    info.clock_hz = l->io.read_cycles ? l->io.clock_hz : 0u;
    info.dt = link_dt(l);
    for (k = 0; l->fingerprint && k < sizeof info.fingerprint && l->fingerprint[k]; ++k)
        info.fingerprint[k] = l->fingerprint[k];
    send_payload(l, p, rfpt_link_encode_info(seq, &info, p));
}

static void send_reply(rfpt_link_t *l, const rfpt_link_reply_t *r)
{
    uint8_t p[RFPT_LINK_HEADER + RFPT_LINK_REPLY_FIXED + RFPT_LINK_JOINT_OUT * RFPT_LINK_MAX_JOINTS];
    send_payload(l, p, rfpt_link_encode_reply(r, p));
}

/* The real-valued parameter at packed index `index` (rfpt_config.h's RFPT_CONFIG_PACKED order)
 * that the host may change at run time, or NULL: K_c, B_c, A_c (eq. 15), the model (eq. 31,
 * 33) and the gains (eq. 14).  The structure (variant, order, dt, compartments) is fixed. */
static RFPT_REAL *updatable(rfpt_params_t *p, unsigned index)
{
    switch (index) {
    case 2: return &p->k_c;
    case 3: return &p->b_c;
    case 4: return &p->a_c;
    default: break;
    }
    if (index >= 10 && index < 10 + RFPT_MAX_MODEL_PARAMS)
        return &p->model[index - 10];
    if (index >= 15 && index < 15 + RFPT_MAX_ORDER)
        return &p->gains[index - 15];
    return NULL;
}

/* A CYCLE's parameter updates, applied together or not at all: built in the inactive copy
 * (the armed block stays readable, rfpt.h), checked, then every joint's state carried over
 * bumplessly (rfpt_set_params) and the copies swapped. */
static uint8_t apply_params(rfpt_link_t *l, unsigned n, const uint8_t *index,
                            const double *value)
{
    rfpt_params_t *next = &l->params[1 - l->active];
    unsigned i;
    int j;
    if (l->external)
        return l->ext.set_params ? l->ext.set_params(l->ext.ctx, n, index, value)
                                 : (uint8_t)RFPT_LINK_FLAG_PARAM_REJECTED;
    *next = l->params[l->active];
    for (i = 0; i < n; ++i) {
        RFPT_REAL *field = updatable(next, index[i]);
        if (!field || !isfinite(value[i]) ||
            (index[i] == 3 && value[i] != 1.0 && value[i] != -1.0))
            return RFPT_LINK_FLAG_PARAM_REJECTED;
        *field = (RFPT_REAL)value[i];
    }
    if (rfpt_params_check(next) != RFPT_OK)
        return RFPT_LINK_FLAG_PARAM_REJECTED;
    for (j = 0; j < l->n_joints; ++j)
        (void)rfpt_set_params(&l->ctrl[j], next); /* checked above: cannot fail */
    l->active = 1 - l->active;
    return RFPT_LINK_FLAG_PARAM_APPLIED;
}

static uint32_t now(const rfpt_link_t *l)
{
    return l->io.read_cycles ? l->io.read_cycles(l->io.ctx) : 0u;
}

static void handle_cycle(rfpt_link_t *l, const uint8_t *payload, size_t n)
{
    rfpt_link_cycle_t c;
    rfpt_link_reply_t *r = &l->last_reply;
    uint32_t gap = 0, c0, k;
    uint8_t flags = 0;
    int j, err = rfpt_link_decode_cycle(payload, n, &c);
    if (err) {
        send_error(l, n >= RFPT_LINK_HEADER ? get_u32(payload + 2) : RFPT_LINK_SEQ_NONE,
                   (uint8_t)err);
        return;
    }
    if (c.n_joints != l->n_joints) {
        send_error(l, c.seq, RFPT_LINK_ERR_JOINTS);
        return;
    }
    /* the compiled dt, to its precision's rounding (a float build stores dt rounded) */
    if (!(fabs(c.dt - link_dt(l)) <= (link_real_size(l) == 4 ? 1e-6 : 1e-9) * link_dt(l))) {
        send_error(l, c.seq, RFPT_LINK_ERR_DT);
        return;
    }
    if (l->have_seq) {
        uint32_t ahead = c.seq - l->last_seq; /* modulo 2^32 */
        if (ahead == 0) {                     /* a duplicate: never run a cycle twice */
            rfpt_link_reply_t again = *r;
            again.flags |= RFPT_LINK_FLAG_DUPLICATE;
            again.crc_errors = l->crc_errors;
            send_reply(l, &again);
            return;
        }
        if (ahead > 0x80000000u) {
            send_error(l, c.seq, RFPT_LINK_ERR_STALE);
            return;
        }
        gap = ahead - 1;
    }
    c0 = now(l);
    if (c.n_params > 0)
        flags |= apply_params(l, c.n_params, c.param_index, c.param_value);
    if (gap > 0) { /* lost frames: one NaN sample each, the controller bridges or holds */
        rfpt_link_joint_in_t lost[RFPT_LINK_MAX_JOINTS];
        double u_lost[RFPT_LINK_MAX_JOINTS];
        uint8_t f_lost[RFPT_LINK_MAX_JOINTS];
        uint32_t bridge = gap < RFPT_LINK_MAX_BRIDGED ? gap : RFPT_LINK_MAX_BRIDGED;
        flags |= RFPT_LINK_FLAG_GAP;
        for (j = 0; j < l->n_joints; ++j) {
            lost[j].q = lost[j].dq = lost[j].ddq = (double)NAN;
            lost[j].q_nom = l->last_nom[j][0];
            lost[j].dq_nom = l->last_nom[j][1];
            lost[j].ddq_nom = l->last_nom[j][2];
        }
        for (k = 0; k < bridge; ++k)
            controllers_cycle(l, lost, u_lost, f_lost);
        l->bridged += bridge;
    }
    r->seq = c.seq;
    r->n_joints = (uint8_t)l->n_joints;
    controllers_cycle(l, c.joint, r->u, r->fault);
    for (j = 0; j < l->n_joints; ++j) {
        l->last_nom[j][0] = c.joint[j].q_nom;
        l->last_nom[j][1] = c.joint[j].dq_nom;
        l->last_nom[j][2] = c.joint[j].ddq_nom;
    }
    r->cycles = (now(l) - c0) & l->io.cycle_mask;
    r->flags = flags;
    r->crc_errors = l->crc_errors;
    l->have_seq = 1;
    l->last_seq = c.seq;
    l->frames++;
    send_reply(l, r);
}

void rfpt_link_handle(rfpt_link_t *l, const uint8_t *payload, size_t n)
{
    uint32_t seq;
    if (n < RFPT_LINK_HEADER) {
        send_error(l, RFPT_LINK_SEQ_NONE, RFPT_LINK_ERR_LENGTH);
        return;
    }
    seq = get_u32(payload + 2);
    if (payload[0] != RFPT_LINK_VERSION) {
        send_error(l, seq, RFPT_LINK_ERR_VERSION);
        return;
    }
    switch (payload[1]) {
    case RFPT_LINK_CYCLE:
        handle_cycle(l, payload, n);
        break;
    case RFPT_LINK_HELLO:
        if (n != RFPT_LINK_HEADER) {
            send_error(l, seq, RFPT_LINK_ERR_LENGTH);
            break;
        }
        send_info(l, seq);
        break;
    case RFPT_LINK_RESET:
        if (n != RFPT_LINK_HEADER) {
            send_error(l, seq, RFPT_LINK_ERR_LENGTH);
            break;
        }
        controllers_reset(l);
        memset(l->last_nom, 0, sizeof l->last_nom);
        l->have_seq = 0;
        l->crc_errors = 0;
        l->frames = 0;
        l->bridged = 0;
        send_info(l, seq);
        break;
    default:
        send_error(l, seq, RFPT_LINK_ERR_TYPE);
        break;
    }
}

int rfpt_link_feed(rfpt_link_t *l, uint8_t byte)
{
    uint8_t payload[RFPT_LINK_MAX_PAYLOAD];
    long n;
    if (byte != 0) {
        if (l->rx_len < sizeof l->rx)
            l->rx[l->rx_len++] = byte;
        else
            l->rx_overflow = 1;
        return 0;
    }
    if (l->rx_len == 0 && !l->rx_overflow) /* an empty frame: a delimiter to resynchronize */
        return 0;
    n = l->rx_overflow ? -1 : rfpt_link_unframe(l->rx, l->rx_len, payload, sizeof payload);
    l->rx_len = 0;
    l->rx_overflow = 0;
    if (n < 0) { /* never act on a corrupted frame: count it and say so */
        l->crc_errors++;
        send_error(l, RFPT_LINK_SEQ_NONE, RFPT_LINK_ERR_CRC);
        return 1;
    }
    rfpt_link_handle(l, payload, (size_t)n);
    return 1;
}

int rfpt_link_poll(rfpt_link_t *l)
{
    int b, frames = 0;
    while ((b = l->io.read_byte(l->io.ctx)) >= 0)
        frames += rfpt_link_feed(l, (uint8_t)b);
    return frames;
}
