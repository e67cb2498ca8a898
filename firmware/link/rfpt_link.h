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
 * which RESET restores) and one controller state per joint; all joints share the parameter set.
 *
 * What the target does with a frame:
 *   - a frame whose CRC or COBS is wrong, or that overflows the receive buffer, is never acted
 *     on: it is counted (crc_errors) and answered with an ERROR frame (seq 0xFFFFFFFF);
 *   - a CYCLE frame with the next sequence number runs one rfpt_step per joint and is answered
 *     with a REPLY frame;
 *   - a CYCLE frame after a gap in the sequence numbers (frames lost on the way) first runs one
 *     cycle with a NaN sample per lost frame (at most RFPT_LINK_MAX_BRIDGED), so that the
 *     controller's own measurement-loss handling bridges or holds (rfpt.h), with the previous
 *     frame's nominal values; the reply is flagged RFPT_LINK_FLAG_GAP;
 *   - a CYCLE frame with the last sequence number again (a duplicate) is not run a second
 *     time: the previous reply is sent again, flagged RFPT_LINK_FLAG_DUPLICATE;
 *   - an older sequence number (stale), a wrong version, length, joint count or dt is answered
 *     with an ERROR frame and not acted on;
 *   - a parameter update (all of a CYCLE's, or none) is applied only when the new block passes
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
#define RFPT_LINK_VERSION 3 /* (a build may define another, e.g. to test a mismatch) */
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
#define RFPT_LINK_PACKED_PARAMS 41         /* entries of a fingerprinted block (FIRMWARE_PARAMS) */
#define RFPT_LINK_JOINT_IN 32              /* 4 x f64: q, q_nom, dq_nom, ddq_nom */
#define RFPT_LINK_JOINT_DERIV 16           /* 2 x f64: dq, ddq (RFPT_LINK_CYCLE_DERIVATIVES) */
#define RFPT_LINK_JOINT_OUT 9              /* f64 command, u8 fault */
#define RFPT_LINK_CYCLE_FIXED 18           /* u8 n, u8 flags, f64 t, f64 dt */
#define RFPT_LINK_PARAM_BODY 9             /* u8 index, f64 value (each update; after a u8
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
    uint8_t param_index[RFPT_LINK_MAX_PARAMS]; /* index in the packed order (rfpt_config.h) */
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
 * hexadecimal digits of the SHA-256 of its RFPT_LINK_PACKED_PARAMS entries in the packed order
 * (rfpt_params_t's fields up to the guards), each as little-endian binary64.  For a double
 * build it equals the host's fingerprint of the same packed values; a float build hashes its
 * float values widened to double. */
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

/* A controller other than rfpt.h's single-joint rfpt_step, e.g. the n-joint controller of
 * rfpt_mimo.h (firmware/pil/main.c with PIL_MIMO): the link then calls these instead of one
 * rfpt_step per joint (rfpt_link_init_controller). */
typedef struct {
    void (*reset)(void *ctx); /* fresh controller state (RESET, init) */
    /* one cycle of all n joints together: in[j] -> u[j], fault[j]; a bridged lost frame has
     * q = dq = ddq = NaN and the previous frame's nominal values */
    void (*step)(void *ctx, int n, const rfpt_link_joint_in_t *in, double *u, uint8_t *fault);
    /* n parameter updates, all or none: RFPT_LINK_FLAG_PARAM_APPLIED or _REJECTED (NULL: all
     * refused) */
    uint8_t (*set_params)(void *ctx, unsigned n, const uint8_t *index, const double *value);
    /* the fingerprint of the parameters in force after an applied update (required with
     * set_params; reset must restore the compiled parameters, whose fingerprint the link
     * reports until the next applied update) */
    void (*fingerprint)(void *ctx, char out[16]);
    double dt;         /* the compiled control period [s], as the controller stores it */
    uint8_t real_size; /* sizeof of the controller's real type: 8 double, 4 float */
    void *ctx;
} rfpt_link_controller_t;

typedef struct {
    rfpt_link_io_t io;
    rfpt_link_controller_t ext;               /* used instead of rfpt_step when external */
    int external;
    rfpt_params_t params[2];                  /* RAM copies, the host may update them: the
                                                 active one and the next one being built */
    int active;
    rfpt_params_t compiled;                   /* the block of rfpt_link_init: RESET restores it */
    int modified;                             /* 1: an update applied since init or RESET */
    const char *fingerprint;                  /* RFPT_CONFIG_FINGERPRINT, or NULL */
    int n_joints;
    rfpt_state_t ctrl[RFPT_LINK_MAX_JOINTS];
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

/* A link serving n_joints (1..RFPT_LINK_MAX_JOINTS) controllers with the parameters *p (copied:
 * the compiled block).  Returns 0, or -1 for a bad joint count, a NULL argument (or no
 * io->write_byte) or a block that fails rfpt_params_check. */
int rfpt_link_init(rfpt_link_t *l, const rfpt_params_t *p, int n_joints, const char *fingerprint,
                   const rfpt_link_io_t *io);

/* A link serving n_joints (1..RFPT_LINK_MAX_JOINTS) joints with the controller *ctrl (all joints
 * in one call a cycle) instead of rfpt.h's.  Returns 0, or -1 for a bad joint count, a NULL
 * argument or a controller without reset/step (or with set_params but no fingerprint). */
int rfpt_link_init_controller(rfpt_link_t *l, int n_joints, const char *fingerprint,
                              const rfpt_link_io_t *io, const rfpt_link_controller_t *ctrl);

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
