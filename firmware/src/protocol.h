/* protocol.h -- device side of the apfnav drive-bridge protocol v3 (docs/protocol.md).
 *
 * Portable C99, no AVR headers: the board supplies the hooks declared at the end.
 * Behaviour follows the Python reference device, apfnav.bridge.firmware.VirtualFirmware
 * (real-time mode): frame checks in the order of docs/protocol.md section 3, sequence
 * tracking of section 4, the answers of section 5, error codes of section 6, the command
 * watchdog of section 8.
 */
#ifndef APFNAV_PROTOCOL_H
#define APFNAV_PROTOCOL_H

#include <stdint.h>

#ifndef PROTOCOL_VERSION            /* a test build overrides it to play an older device's
                                     * handshake (tests/test_firmware_sim.py) */
#define PROTOCOL_VERSION 3         /* v2: FEEDBACK gyro_z_rad_s (f64); v3: wheel velocities */
#endif
#define VELOCITY_ABSENT (-32768)    /* i16 wheel velocity "no estimate" (INT16_MIN) */
#define MAX_FRAME_LEN 32
#define MAX_ENCODED_LEN 33          /* 32 + 32/254 + 1 */

enum msg_type {
    MSG_HELLO = 0x01, MSG_SET_WHEELS = 0x02, MSG_STOP = 0x03, MSG_CONFIGURE = 0x04,
    MSG_HEARTBEAT = 0x05,
    MSG_HELLO_REPLY = 0x81, MSG_FEEDBACK = 0x82, MSG_ACK = 0x83, MSG_REFUSE = 0x84,
    MSG_HEARTBEAT_REPLY = 0x85,
};

enum error_code {
    ERR_UNKNOWN_TYPE = 1, ERR_BAD_LENGTH = 2, ERR_BAD_VERSION = 3, ERR_NOT_READY = 4,
    ERR_OUT_OF_RANGE = 5, ERR_MOTOR_FAULT = 6, ERR_WRONG_DIRECTION = 7,
};

enum status_flag {
    FLAG_WATCHDOG_TRIPPED = 0x01, FLAG_MOTOR_FAULT = 0x02, FLAG_BUMPER = 0x04,
};

/* Device-side counters (FirmwareStats of the Python reference), saturating at 65535. */
struct proto_stats {
    uint16_t frames_good, crc_errors, cobs_errors, short_frames, oversized,
             protocol_errors, seq_gaps, duplicates, refusals, commands,
             watchdog_trips, tx_dropped;
};

struct proto {
    /* receiver */
    uint8_t rx_buf[MAX_ENCODED_LEN];
    uint8_t rx_len;
    uint8_t discarding;
    uint8_t have_last_seq;
    uint16_t last_seq;
    /* session */
    uint8_t session;
    uint8_t tripped;
    uint16_t tx_seq;
    uint16_t last_cmd_seq;
    uint32_t last_cmd_us;
    uint32_t watchdog_us;
    uint32_t feedback_period_us;
    uint16_t watchdog_ms;
    uint16_t feedback_hz;
    uint8_t feedback_armed;
    uint32_t next_feedback_us;
    struct proto_stats stats;
};

extern struct proto g_proto;

uint16_t crc16_xmodem(const uint8_t *p, uint8_t n);
/* COBS decode (docs/protocol.md section 2); decoded length or -1 on an invalid block. */
int8_t cobs_decode(const uint8_t *in, uint8_t n, uint8_t *out, uint8_t cap);
/* COBS encode n <= 32 bytes; returns the encoded length (n + 1 here). */
uint8_t cobs_encode(const uint8_t *in, uint8_t n, uint8_t *out);
/* IEEE-754 binary64 (little-endian bytes) to float; 0 when NaN or infinite. */
uint8_t f64_to_float(const uint8_t *b, float *out);
/* float to IEEE-754 binary64 (little-endian bytes), exact; subnormals become 0, NaN and
 * infinities the absent-value NaN. */
void float_to_f64(float v, uint8_t *b);

void proto_init(void);
void proto_rx_byte(uint8_t byte);
/* Control-loop hook: the command watchdog (call before each motor-loop step). */
void proto_watchdog(uint32_t now_us);
/* Main-loop hook: periodic FEEDBACK while a session is open. */
void proto_poll(uint32_t now_us);
/* Status flags as sent: inputs plus WATCHDOG_TRIPPED. */
uint8_t proto_flags(void);

/* ---- board hooks ------------------------------------------------------------------------ */
uint32_t board_now_us(void);
/* Encoder counts and the device time they were sampled at, read atomically. */
void board_sample(uint32_t *t_us, int32_t *left, int32_t *right);
void board_set_wheels(float left_rad_s, float right_rad_s);  /* clipped by the board */
void board_stop_wheels(void);
uint8_t board_input_flags(void);   /* FLAG_MOTOR_FAULT | FLAG_BUMPER from the inputs */
/* Yaw rate of the board's gyro (rad/s, counter-clockwise positive); 0 when none fitted. */
uint8_t board_gyro_z(float *rad_s);
/* Measured wheel velocities (mrad/s, forward positive); 0 while there is no estimate. */
uint8_t board_wheel_velocity(int16_t *left_mrad_s, int16_t *right_mrad_s);
/* Queue one whole wire frame; 0 when it does not fit (then it is dropped, not queued). */
uint8_t board_tx(const uint8_t *wire, uint8_t n);

#endif
