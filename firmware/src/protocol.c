/* protocol.c -- device side of the apfnav protocol v1; see protocol.h. */
#include "protocol.h"
#include "board.h"

#include <string.h>

#ifdef __AVR__
#include <util/crc16.h>
#endif

struct proto g_proto;

/* ---- CRC-16/XMODEM: poly 0x1021, init 0x0000, no reflection, no final XOR ---------------
 * (check value 0x31C3 over "123456789"; Python binascii.crc_hqx(data, 0)). Of avr-libc's
 * helpers only _crc_xmodem_update computes this one: _crc16_update is the reflected
 * 0xA001 (CRC-16/ARC) and _crc_ccitt_update the reflected 0x8408 (KERMIT). */
uint16_t crc16_xmodem(const uint8_t *p, uint8_t n)
{
    uint16_t crc = 0;
    while (n--) {
#ifdef __AVR__
        crc = _crc_xmodem_update(crc, *p++);
#else
        crc ^= (uint16_t)(*p++) << 8;
        for (uint8_t b = 0; b < 8; b++)
            crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
#endif
    }
    return crc;
}

int8_t cobs_decode(const uint8_t *in, uint8_t n, uint8_t *out, uint8_t cap)
{
    uint8_t i = 0, o = 0;
    while (i < n) {
        uint8_t code = in[i];
        if (code == 0 || (uint16_t)i + code > n)
            return -1;
        for (uint8_t k = 1; k < code; k++) {
            if (in[i + k] == 0 || o >= cap)
                return -1;
            out[o++] = in[i + k];
        }
        i += code;
        if (code != 0xFF && i < n) {
            if (o >= cap)
                return -1;
            out[o++] = 0;
        }
    }
    return (int8_t)o;
}

uint8_t cobs_encode(const uint8_t *in, uint8_t n, uint8_t *out)
{
    /* n <= 32 < 254: no 0xFF runs. */
    uint8_t code_at = 0, o = 1, code = 1;
    for (uint8_t i = 0; i < n; i++) {
        if (in[i] == 0) {
            out[code_at] = code;
            code_at = o++;
            code = 1;
        } else {
            out[o++] = in[i];
            code++;
        }
    }
    out[code_at] = code;
    return o;
}

uint8_t f64_to_float(const uint8_t *b, float *out)
{
    uint16_t e64 = ((uint16_t)(b[7] & 0x7F) << 4) | (b[6] >> 4);
    if (e64 == 0x7FF)
        return 0;                       /* NaN or infinity */
    int16_t e32 = (int16_t)e64 - 1023 + 127;
    uint32_t bits;
    if (e64 == 0 || e32 <= 0) {
        bits = 0;                       /* zero, subnormal, or below float range */
    } else if (e32 >= 255) {
        bits = 0x7F7FFFFFUL;            /* beyond float range: FLT_MAX (clipped later) */
    } else {
        uint32_t m = ((uint32_t)(b[6] & 0x0F) << 19) | ((uint32_t)b[5] << 11)
                   | ((uint32_t)b[4] << 3) | (b[3] >> 5);   /* top 23 of 52 bits */
        bits = ((uint32_t)e32 << 23) | m;
    }
    if (b[7] & 0x80)
        bits |= 0x80000000UL;
    memcpy(out, &bits, sizeof bits);
    return 1;
}

void float_to_f64(float v, uint8_t *b)
{
    uint32_t bits;
    memcpy(&bits, &v, sizeof bits);
    uint32_t sign = bits & 0x80000000UL;
    uint16_t e8 = (uint16_t)((bits >> 23) & 0xFF);
    uint32_t m = bits & 0x7FFFFFUL;
    uint32_t hi, lo;
    if (e8 == 0xFF) {                   /* NaN or infinity: "absent" */
        hi = 0x7FF80000UL;
        lo = 0;
    } else if (e8 == 0) {               /* zero or subnormal */
        hi = sign;
        lo = 0;
    } else {                            /* exponent rebiased 127 -> 1023, mantissa << 29 */
        hi = sign | ((uint32_t)(e8 - 127 + 1023) << 20) | (m >> 3);
        lo = (m & 7UL) << 29;
    }
    for (uint8_t i = 0; i < 4; i++) {
        b[i] = (uint8_t)(lo >> (8 * i));
        b[4 + i] = (uint8_t)(hi >> (8 * i));
    }
}

static inline void bump(uint16_t *c)
{
    if (*c != 0xFFFF)
        (*c)++;
}

static inline uint16_t rd16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static inline void wr16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static inline void wr32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); p[2] = (uint8_t)(v >> 16); p[3] = (uint8_t)(v >> 24);
}

/* ---- transmit ------------------------------------------------------------------------- */

static void send(uint8_t type, const uint8_t *body, uint8_t n)
{
    uint8_t frame[MAX_FRAME_LEN];
    uint8_t wire[MAX_ENCODED_LEN + 2];
    frame[0] = type;
    wr16(frame + 1, g_proto.tx_seq);
    memcpy(frame + 3, body, n);
    wr16(frame + 3 + n, crc16_xmodem(frame, (uint8_t)(3 + n)));
    wire[0] = 0;
    uint8_t len = cobs_encode(frame, (uint8_t)(5 + n), wire + 1);
    wire[1 + len] = 0;
    g_proto.tx_seq++;                   /* numbered even when the line drops it */
    if (!board_tx(wire, (uint8_t)(len + 2)))
        bump(&g_proto.stats.tx_dropped);
}

static void refuse(uint16_t seq, uint8_t type, uint8_t error)
{
    uint8_t body[4];
    wr16(body, seq);
    body[2] = type;
    body[3] = error;
    bump(&g_proto.stats.refusals);
    send(MSG_REFUSE, body, sizeof body);
}

static void ack(uint16_t seq, uint8_t type)
{
    uint8_t body[3];
    wr16(body, seq);
    body[2] = type;
    send(MSG_ACK, body, sizeof body);
}

uint8_t proto_flags(void)
{
    uint8_t f = board_input_flags() & (FLAG_MOTOR_FAULT | FLAG_BUMPER);
    if (g_proto.tripped)
        f |= FLAG_WATCHDOG_TRIPPED;
    return f;
}

/* f64 gyro_z_rad_s when the board has no gyro: a quiet NaN, 00 00 00 00 00 00 f8 7f */
static const uint8_t no_gyro_f64[8] = {0, 0, 0, 0, 0, 0, 0xF8, 0x7F};

static void send_feedback(void)
{
    uint8_t body[27];
    uint32_t t_us;
    int32_t left, right;
    board_sample(&t_us, &left, &right);
    wr32(body, t_us);
    wr32(body + 4, (uint32_t)left);
    wr32(body + 8, (uint32_t)right);
    body[12] = proto_flags();
    wr16(body + 13, g_proto.last_cmd_seq);
    /* protocol v2+: gyro_z_rad_s, "absent" without a gyro (board.h GYRO_FITTED 0) */
    float gyro;
    if (board_gyro_z(&gyro))
        float_to_f64(gyro, body + 15);
    else
        for (uint8_t i = 0; i < 8; i++)
            body[15 + i] = no_gyro_f64[i];
    /* protocol v3: measured wheel velocities, i16 mrad/s, INT16_MIN while unknown */
    int16_t vl = VELOCITY_ABSENT, vr = VELOCITY_ABSENT;
    if (!board_wheel_velocity(&vl, &vr))
        vl = vr = VELOCITY_ABSENT;
    wr16(body + 23, (uint16_t)vl);
    wr16(body + 25, (uint16_t)vr);
    send(MSG_FEEDBACK, body, sizeof body);
}

/* ---- session -------------------------------------------------------------------------- */

static void set_defaults(void)
{
    g_proto.watchdog_ms = DEFAULT_WATCHDOG_MS;
    g_proto.feedback_hz = DEFAULT_FEEDBACK_HZ;
    g_proto.watchdog_us = (uint32_t)g_proto.watchdog_ms * 1000u;
    g_proto.feedback_period_us = 1000000UL / g_proto.feedback_hz;
    g_proto.feedback_armed = 0;
}

void proto_init(void)
{
    memset(&g_proto, 0, sizeof g_proto);
    set_defaults();
    g_proto.last_cmd_us = board_now_us();
}

/* SeqTracker.accept: delta 0 or >= 32768 is a duplicate / stale frame. */
static uint8_t seq_accept(uint16_t seq)
{
    if (!g_proto.have_last_seq) {
        g_proto.have_last_seq = 1;
        g_proto.last_seq = seq;
        return 1;
    }
    uint16_t delta = (uint16_t)(seq - g_proto.last_seq);
    if (delta == 0 || delta >= 0x8000u) {
        bump(&g_proto.stats.duplicates);
        return 0;
    }
    uint16_t lost = delta - 1;
    uint16_t g = g_proto.stats.seq_gaps;
    g_proto.stats.seq_gaps = (uint16_t)(g + lost) < g ? 0xFFFF : (uint16_t)(g + lost);
    g_proto.last_seq = seq;
    return 1;
}

static void wheel_command(uint16_t seq)
{
    bump(&g_proto.stats.commands);
    g_proto.last_cmd_seq = seq;
    g_proto.last_cmd_us = board_now_us();
    g_proto.tripped = 0;
}

/* Body length of each known type, or -1 (unknown). */
static int8_t body_len(uint8_t type)
{
    switch (type) {
    case MSG_HELLO: return 1;
    case MSG_SET_WHEELS: return 16;
    case MSG_STOP: return 0;
    case MSG_CONFIGURE: return 4;
    case MSG_HEARTBEAT: return 4;
    case MSG_HELLO_REPLY: return 8;
    case MSG_FEEDBACK: return 27;
    case MSG_ACK: return 3;
    case MSG_REFUSE: return 4;
    case MSG_HEARTBEAT_REPLY: return 5;
    default: return -1;
    }
}

/* A frame with a valid CRC: docs/protocol.md check 4, then VirtualFirmware._handle. */
static void handle(uint8_t type, uint16_t seq, const uint8_t *body, uint8_t n)
{
    int8_t want = body_len(type);
    float left = 0, right = 0;
    if (want < 0) {
        bump(&g_proto.stats.protocol_errors);
        refuse(seq, type, ERR_UNKNOWN_TYPE);
        return;
    }
    if (n != (uint8_t)want) {
        bump(&g_proto.stats.protocol_errors);
        refuse(seq, type, ERR_BAD_LENGTH);
        return;
    }
    if (type == MSG_SET_WHEELS && !(f64_to_float(body, &left) && f64_to_float(body + 8, &right))) {
        bump(&g_proto.stats.protocol_errors);
        refuse(seq, type, ERR_OUT_OF_RANGE);
        return;
    }
    if ((type == MSG_HELLO || type == MSG_HELLO_REPLY) && body[0] != PROTOCOL_VERSION) {
        bump(&g_proto.stats.protocol_errors);
        refuse(seq, type, ERR_BAD_VERSION);
        return;
    }
    bump(&g_proto.stats.frames_good);
    if (type & 0x80) {
        refuse(seq, type, ERR_WRONG_DIRECTION);
        return;
    }
    if (type == MSG_HELLO) {
        g_proto.have_last_seq = 1;      /* the tracker restarts at the HELLO's seq */
        g_proto.last_seq = seq;
        g_proto.session = 1;
        set_defaults();
        uint8_t reply[8];
        reply[0] = PROTOCOL_VERSION;
        reply[1] = 0;                   /* mode: real time */
        wr16(reply + 2, g_proto.watchdog_ms);
        wr16(reply + 4, g_proto.feedback_hz);
        wr16(reply + 6, CONTROL_RATE_HZ);
        send(MSG_HELLO_REPLY, reply, sizeof reply);
        return;
    }
    if (!seq_accept(seq))
        return;
    if (type == MSG_HEARTBEAT) {
        uint8_t reply[5];
        memcpy(reply, body, 4);
        reply[4] = proto_flags();
        send(MSG_HEARTBEAT_REPLY, reply, sizeof reply);
        return;
    }
    if (!g_proto.session) {
        refuse(seq, type, ERR_NOT_READY);
        return;
    }
    switch (type) {
    case MSG_CONFIGURE: {
        uint16_t wd = rd16(body), fb = rd16(body + 2);
        if (wd < 10 || wd > 60000u || fb < 1 || fb > 1000) {
            refuse(seq, type, ERR_OUT_OF_RANGE);
            return;
        }
        g_proto.watchdog_ms = wd;
        g_proto.feedback_hz = fb;
        g_proto.watchdog_us = (uint32_t)wd * 1000u;
        g_proto.feedback_period_us = 1000000UL / fb;
        g_proto.feedback_armed = 0;
        ack(seq, type);
        return;
    }
    case MSG_STOP:
        board_stop_wheels();
        wheel_command(seq);
        ack(seq, type);
        return;
    case MSG_SET_WHEELS:
        if (proto_flags() & FLAG_MOTOR_FAULT) {
            refuse(seq, type, ERR_MOTOR_FAULT);
            return;
        }
        board_set_wheels(left, right);
        wheel_command(seq);
        send_feedback();
        return;
    default:
        return;
    }
}

static void rx_block(const uint8_t *block, uint8_t n)
{
    uint8_t frame[MAX_FRAME_LEN];
    int8_t len = cobs_decode(block, n, frame, sizeof frame);
    if (len < 0) {
        bump(&g_proto.stats.cobs_errors);
        return;
    }
    if (len < 5) {
        bump(&g_proto.stats.short_frames);
        return;
    }
    uint8_t m = (uint8_t)len;
    if (crc16_xmodem(frame, (uint8_t)(m - 2)) != rd16(frame + m - 2)) {
        bump(&g_proto.stats.crc_errors);
        return;
    }
    handle(frame[0], rd16(frame + 1), frame + 3, (uint8_t)(m - 5));
}

void proto_rx_byte(uint8_t byte)
{
    if (byte == 0) {
        if (g_proto.discarding)
            g_proto.discarding = 0;
        else if (g_proto.rx_len)
            rx_block(g_proto.rx_buf, g_proto.rx_len);
        g_proto.rx_len = 0;
        return;
    }
    if (g_proto.discarding)
        return;
    if (g_proto.rx_len >= MAX_ENCODED_LEN) {  /* bounded buffer: drop to the next 0x00 */
        bump(&g_proto.stats.oversized);
        g_proto.rx_len = 0;
        g_proto.discarding = 1;
        return;
    }
    g_proto.rx_buf[g_proto.rx_len++] = byte;
}

void proto_watchdog(uint32_t now_us)
{
    if (!g_proto.tripped && (uint32_t)(now_us - g_proto.last_cmd_us) >= g_proto.watchdog_us) {
        g_proto.tripped = 1;
        bump(&g_proto.stats.watchdog_trips);
        board_stop_wheels();
    }
}

void proto_poll(uint32_t now_us)
{
    if (!g_proto.session)
        return;
    if (!g_proto.feedback_armed) {
        g_proto.feedback_armed = 1;
        g_proto.next_feedback_us = now_us;
    }
    if ((int32_t)(now_us - g_proto.next_feedback_us) >= 0) {
        g_proto.next_feedback_us += g_proto.feedback_period_us;
        if ((int32_t)(g_proto.next_feedback_us - now_us) < 0)   /* fell behind: no burst */
            g_proto.next_feedback_us = now_us + g_proto.feedback_period_us;
        send_feedback();
    }
}
