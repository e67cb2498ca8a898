/*
 * rfpt_link.h - framed serial protocol between a host (plant simulation, or the test bench) and
 * a target running the RFPT controller: processor- and hardware-in-the-loop (docs/protocol.md).
 *
 * Wire format, protocol version RFPT_LINK_VERSION:
 *   frame   = COBS(payload || crc32) 0x00          (COBS: no zero byte inside a frame)
 *   crc32   = CRC-32 (IEEE 802.3 / ISO-HDLC, zlib's) of the payload: reflected polynomial
 *             0xEDB88320, initial value and final XOR 0xFFFFFFFF (check value 0xCBF43926 for
 *             "123456789"), little-endian
 *   payload = u8 version, u8 type, u32 seq, body      (every number little-endian; reals are
 *             IEEE-754 binary64 on the wire, converted to RFPT_REAL on the target)
 * The bodies of each type are listed in docs/protocol.md and at the codecs below.
 *
 * Portable: no heap, no global state, no I/O of its own.  A board supplies three functions,
 * read byte / write byte / read cycle counter (rfpt_link_io_t), and calls rfpt_link_poll() from
 * its main loop (or rfpt_link_feed() for each byte from a UART interrupt).  One rfpt_link_t
 * holds the parameters (a RAM copy, so that the host can update them, and the compiled block,
 * which RESET restores) and the state of the one controller (rfpt.h) of all its joints: one
 * axis, or n joints (the joint count of the block).
 *
 * What the target does with a frame:
 *   - a frame whose CRC or COBS is wrong, or that overflows the receive buffer, is never acted
 *     on: it is counted (crc_errors) and answered with an ERROR frame (seq 0xFFFFFFFF);
 *   - a CYCLE frame with the next sequence number runs one cycle of the controller
 *     (rfpt_step_n on every joint) and is answered with a REPLY frame;
 *   - a CYCLE frame after a gap in the sequence numbers (frames lost on the way) first runs one
 *     cycle with a NaN sample per lost frame (at most RFPT_LINK_MAX_BRIDGED), so that the
 *     controller's own measurement-loss handling bridges or holds (rfpt.h), with the previous
 *     frame's nominal values; the reply is flagged RFPT_LINK_FLAG_GAP;
 *   - a CYCLE frame with the last sequence number again (a duplicate) is not run a second
 *     time: the previous reply is sent again, flagged RFPT_LINK_FLAG_DUPLICATE;
 *   - an older sequence number (stale), a wrong version, length, joint count or dt is answered
 *     with an ERROR frame and not acted on;
 *   - a parameter update (all of a CYCLE's, or none; each an index into the packed layout of
 *     rfpt.h, RFPT_P_* and RFPT_PJ_* per joint) is applied only when the new block passes
 *     rfpt_params_check: a refused one leaves the running controller exactly as it was;
 *   - RESET restores the compiled block (updates do not survive it) and fresh states; INFO
 *     (the answer to HELLO and RESET) reports the fingerprint of the parameters in force: the
 *     compiled RFPT_CONFIG_FINGERPRINT until an update is applied, then
 *     rfpt_link_params_fingerprint of the block in force.
 */
#ifndef RFPT_LINK_H
#define RFPT_LINK_H

#include <stddef.h>
#include <stdint.h>

#include "rfpt.h"

#ifdef __cplusplus
extern "C" {
#endif

#ifndef RFPT_LINK_VERSION
#define RFPT_LINK_VERSION 4 /* (a build may define another, e.g. to test a mismatch) */
#endif

#ifndef RFPT_LINK_MAX_JOINTS
#define RFPT_LINK_MAX_JOINTS 8
#endif
#define RFPT_LINK_MAX_BRIDGED 255 /* NaN cycles run at most for one gap */
#define RFPT_LINK_MAX_PARAMS 8     /* parameter updates one CYCLE carries (applied together) */

/* frame types */
enum rfpt_link_type {
    RFPT_LINK_CYCLE = 0x01, /* host -> target: one control cycle */
    RFPT_LINK_HELLO = 0x02, /* host -> target: who are you? */
    RFPT_LINK_RESET = 0x03, /* host -> target: fresh controller states, sequence restarts */
    RFPT_LINK_REPLY = 0x81, /* target -> host: the commands of one cycle */
    RFPT_LINK_INFO = 0x82,  /* target -> host: answer to HELLO and RESET */
    RFPT_LINK_ERROR = 0x8F  /* target -> host: a frame not acted on */
};

/* link flags of a REPLY */
enum rfpt_link_flag {
    RFPT_LINK_FLAG_GAP = 0x01,            /* frames were lost before this one (NaN fed) */
    RFPT_LINK_FLAG_DUPLICATE = 0x02,      /* this cycle was already run: previous reply */
    RFPT_LINK_FLAG_PARAM_APPLIED = 0x04,  /* the parameter update was applied */
    RFPT_LINK_FLAG_PARAM_REJECTED = 0x08  /* the parameter update was refused */
};

/* error codes of an ERROR frame */
enum rfpt_link_error {
    RFPT_LINK_ERR_CRC = 1,     /* CRC or COBS wrong, or the frame overflowed the buffer */
    RFPT_LINK_ERR_VERSION = 2, /* another protocol version */
    RFPT_LINK_ERR_TYPE = 3,    /* unknown frame type */
    RFPT_LINK_ERR_LENGTH = 4,  /* the body's length does not match its type */
    RFPT_LINK_ERR_JOINTS = 5,  /* joint count other than the target's */
    RFPT_LINK_ERR_DT = 6,      /* sample time other than the compiled dt */
    RFPT_LINK_ERR_STALE = 7    /* sequence number older than the last one */
};

/* flags of a CYCLE */
#define RFPT_LINK_CYCLE_PARAM 0x01       /* parameter updates follow the joints */
#define RFPT_LINK_CYCLE_DERIVATIVES 0x02 /* each joint carries measured dq, ddq too */

#define RFPT_LINK_HEADER 6                 /* version, type, seq */
#define RFPT_LINK_CRC_SIZE 4               /* the CRC-32 after the payload */
#define RFPT_LINK_JOINT_IN 32              /* 4 x f64: q, q_nom, dq_nom, ddq_nom */
#define RFPT_LINK_JOINT_DERIV 16           /* 2 x f64: dq, ddq (RFPT_LINK_CYCLE_DERIVATIVES) */
#define RFPT_LINK_JOINT_OUT 9              /* f64 command, u8 fault */
#define RFPT_LINK_CYCLE_FIXED 18           /* u8 n, u8 flags, f64 t, f64 dt */
#define RFPT_LINK_PARAM_BODY 10            /* u16 index, f64 value (each update; after a u8
                                              count 1..RFPT_LINK_MAX_PARAMS) */
#define RFPT_LINK_REPLY_FIXED 8            /* u8 n, u8 flags, u16 crc_errors, u32 cycles */
#define RFPT_LINK_INFO_BODY 32             /* see rfpt_link_info_t */
#define RFPT_LINK_ERROR_BODY 4             /* u8 code, u8 target version, u16 crc_errors */
#define RFPT_LINK_MAX_PAYLOAD                                                                   \
    (RFPT_LINK_HEADER + RFPT_LINK_CYCLE_FIXED +                                              \
     (RFPT_LINK_JOINT_IN + RFPT_LINK_JOINT_DERIV) * RFPT_LINK_MAX_JOINTS + 1 +                 \
     RFPT_LINK_PARAM_BODY * RFPT_LINK_MAX_PARAMS)
/* COBS of payload + CRC, plus the delimiter */
#define RFPT_LINK_MAX_FRAME                                                                   \
    ((RFPT_LINK_MAX_PAYLOAD + RFPT_LINK_CRC_SIZE)                                              \
     + (RFPT_LINK_MAX_PAYLOAD + RFPT_LINK_CRC_SIZE) / 254 + 2)
#define RFPT_LINK_SEQ_NONE 0xFFFFFFFFu     /* seq of an ERROR answering an unreadable frame */

/* --- framing ------------------------------------------------------------------------------- */

/* CRC-32 of IEEE 802.3 (reflected poly 0xEDB88320, init and final XOR 0xFFFFFFFF; zlib's). */
uint32_t rfpt_crc32(const uint8_t *data, size_t n);

/* COBS-encode n bytes into out (room for n + n / 254 + 1 bytes); returns the length. */
size_t rfpt_cobs_encode(const uint8_t *in, size_t n, uint8_t *out);

/* COBS-decode n bytes (no delimiter) into out (room for cap bytes); returns the length, or -1
 * for an invalid encoding (a zero byte, a code past the end) or when cap is too small. */
long rfpt_cobs_decode(const uint8_t *in, size_t n, uint8_t *out, size_t cap);

/* A whole frame of a payload: COBS(payload || crc32 little-endian) then 0x00; out has room for
 * RFPT_LINK_MAX_FRAME bytes (n <= RFPT_LINK_MAX_PAYLOAD); returns its length (0: n too big). */
size_t rfpt_link_frame(const uint8_t *payload, size_t n, uint8_t *out);

/* The payload of a frame body (the bytes before the 0x00): decodes COBS and checks the CRC;
 * returns the payload length, or -1 when it is not a valid frame. */
long rfpt_link_unframe(const uint8_t *frame, size_t n, uint8_t *payload, size_t cap);

/* --- messages ------------------------------------------------------------------------------ */

typedef struct {
    double q;                   /* measured position */
    double q_nom, dq_nom, ddq_nom; /* nominal trajectory at the sampling instant */
    double dq, ddq;             /* measured velocity, acceleration: sent only with
                                   RFPT_LINK_CYCLE_DERIVATIVES (else 0), read only by a
                                   controller with derivatives = RFPT_DERIVATIVES_MEASURED */
} rfpt_link_joint_in_t;

typedef struct {
    uint32_t seq;
    uint8_t n_joints, flags;    /* flags: RFPT_LINK_CYCLE_PARAM, _DERIVATIVES */
    double t;                   /* sampling instant [s] */
    double dt;                  /* control period [s] (must equal the compiled one) */
    rfpt_link_joint_in_t joint[RFPT_LINK_MAX_JOINTS];
    uint8_t n_params;           /* parameter updates (RFPT_LINK_CYCLE_PARAM), all or none applied */
    uint16_t param_index[RFPT_LINK_MAX_PARAMS]; /* index in the packed order (rfpt_config.h) */
    double param_value[RFPT_LINK_MAX_PARAMS];
} rfpt_link_cycle_t;

typedef struct {
    uint32_t seq;               /* the CYCLE's seq */
    uint8_t n_joints, flags;    /* flags: enum rfpt_link_flag */
    uint16_t crc_errors;        /* frames the target rejected so far (mod 65536) */
    uint32_t cycles;            /* target clock ticks spent on the cycle (cycle counter) */
    double u[RFPT_LINK_MAX_JOINTS];      /* command per joint (rfpt_step's return value) */
    uint8_t fault[RFPT_LINK_MAX_JOINTS]; /* controller fault per joint (enum rfpt_fault) */
} rfpt_link_reply_t;

typedef struct {
    uint8_t n_joints;           /* joints the target controls */
    uint8_t real_size;          /* sizeof(RFPT_REAL): 8 double, 4 float */
    uint8_t max_joints;         /* RFPT_LINK_MAX_JOINTS */
    uint8_t reserved;
    uint32_t clock_hz;          /* frequency of the cycle counter [Hz] */
    double dt;                  /* compiled control period [s] */
    char fingerprint[16];       /* of the parameters in force: the first 16 characters of
                                   RFPT_CONFIG_FINGERPRINT for the compiled block, else
                                   rfpt_link_params_fingerprint */
} rfpt_link_info_t;

/* The fingerprint of a parameter block, as rfpt.export.fingerprint computes it: the first 16
 * hexadecimal digits of the SHA-256 of its packed entries (rfpt_params_pack, the layout of the
 * Python pack_rfpt), each as little-endian binary64.  For a double build it equals the host's
 * fingerprint of the same packed values; a float build hashes its float values widened to
 * double. */
void rfpt_link_params_fingerprint(const rfpt_params_t *p, char out[16]);

/* Codecs: encode returns the payload length; decode returns 0 or an enum rfpt_link_error. */
size_t rfpt_link_encode_cycle(const rfpt_link_cycle_t *c, uint8_t *payload);
int rfpt_link_decode_cycle(const uint8_t *payload, size_t n, rfpt_link_cycle_t *c);
size_t rfpt_link_encode_reply(const rfpt_link_reply_t *r, uint8_t *payload);
int rfpt_link_decode_reply(const uint8_t *payload, size_t n, rfpt_link_reply_t *r);
size_t rfpt_link_encode_info(uint32_t seq, const rfpt_link_info_t *info, uint8_t *payload);
size_t rfpt_link_encode_error(uint32_t seq, uint8_t code, uint16_t crc_errors, uint8_t *payload);

/* --- the target side ----------------------------------------------------------------------- */

/* What a board supplies. */
typedef struct {
    int (*read_byte)(void *ctx);             /* next received byte 0..255, or -1 if none */
    void (*write_byte)(void *ctx, uint8_t b); /* send one byte (may block until sent) */
    uint32_t (*read_cycles)(void *ctx);      /* free-running cycle counter (may be NULL) */
    uint32_t cycle_mask;                     /* the counter's range - 1 (0xFFFFFFFF: 32 bit) */
    uint32_t clock_hz;                       /* its frequency [Hz] */
    void *ctx;
} rfpt_link_io_t;

typedef struct {
    rfpt_link_io_t io;
    rfpt_params_t params[2];                  /* RAM copies, the host may update them: the
                                                 active one and the next one being built */
    int active;
    rfpt_params_t compiled;                   /* the block of rfpt_link_init: RESET restores it */
    int modified;                             /* 1: an update applied since init or RESET */
    const char *fingerprint;                  /* RFPT_CONFIG_FINGERPRINT, or NULL */
    int n_joints;                             /* the block's */
    rfpt_state_t ctrl;                        /* the one controller of all joints */
    uint8_t rx[RFPT_LINK_MAX_FRAME];
    size_t rx_len;
    int rx_overflow;
    int have_seq;
    uint32_t last_seq;
    double last_nom[RFPT_LINK_MAX_JOINTS][3]; /* nominal of the last CYCLE (for bridging) */
    rfpt_link_reply_t last_reply;
    uint16_t crc_errors;                      /* frames rejected (CRC, COBS, overflow) */
    uint32_t frames;                          /* CYCLE frames acted on */
    uint32_t bridged;                         /* NaN cycles run for lost frames */
} rfpt_link_t;

/* A link serving the controller of the parameters *p (copied: the compiled block; one axis or
 * n joints) for n_joints = p->n_joints joints (at most RFPT_LINK_MAX_JOINTS).  Returns 0, or -1
 * for another joint count, a NULL argument (or no io->write_byte) or a block that fails
 * rfpt_params_check. */
int rfpt_link_init(rfpt_link_t *l, const rfpt_params_t *p, int n_joints, const char *fingerprint,
                   const rfpt_link_io_t *io);

/* The packed indices a CYCLE may update (rfpt.h's layout macros): K_c, B_c (+-1), A_c (eq. 15)
 * and, per joint, the gains (eq. 14) and the built-in model's parameters (eq. 31, 33), and the
 * vector model's parameters; the structure (joint count, variant, order, dt, compartments,
 * guards) is fixed.  1 for one of them in a block of n joints and m model parameters. */
int rfpt_link_updatable(unsigned index, int n, int m);

/* One received byte; returns 1 when it completed a frame (answered), else 0. */
int rfpt_link_feed(rfpt_link_t *l, uint8_t byte);

/* Read every byte available through io.read_byte; returns the number of frames answered. */
int rfpt_link_poll(rfpt_link_t *l);

/* Handle one payload (already unframed, CRC checked) and send the answer through io. */
void rfpt_link_handle(rfpt_link_t *l, const uint8_t *payload, size_t n);

#ifdef __cplusplus
}
#endif

#endif /* RFPT_LINK_H */
