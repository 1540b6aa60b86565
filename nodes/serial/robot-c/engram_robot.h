/* engram robot side, wire protocol version 2 (nodes/serial/PROTOCOL.md).
 *
 * Plain C99, no allocation, no hardware dependency: a microcontroller feeds received bytes to
 * engram_decoder_push(), sends what engram_encode_*() wrote, and drives its motors with what
 * engram_watchdog_speeds() says. One prefix (engram_), return values documented per function.
 */
#ifndef ENGRAM_ROBOT_H
#define ENGRAM_ROBOT_H

#include <stddef.h>
#include <stdint.h>

#define ENGRAM_PROTOCOL_VERSION 2
#define ENGRAM_MAX_SENSORS 64
#define ENGRAM_MAX_NAME_LEN 32

/* Message types (byte 1 of a payload). */
enum {
    ENGRAM_CONNECT = 0x01,
    ENGRAM_HELLO = 0x02,
    ENGRAM_SENSORS = 0x03,
    ENGRAM_MOTOR = 0x04,
    ENGRAM_STOP = 0x05,
    ENGRAM_EPISODE = 0x06,
    ENGRAM_EPISODE_ACK = 0x07, /* robot -> host, version 2 */
    ENGRAM_DECISION = 0x08     /* robot -> host: a self-driving robot's decision (version 2) */
};

/* The longest message a robot receives (motor: 2 + 13 + 4 bytes) COBS-encoded, with room. */
#define ENGRAM_RX_MAX 64

typedef struct {
    const char *name; /* 1..=ENGRAM_MAX_NAME_LEN bytes of UTF-8 */
    float min, max;   /* min < max */
} engram_sensor_spec;

typedef struct {
    uint32_t seq;     /* the robot frame answered */
    uint8_t behavior; /* for a display; the speeds are what count */
    float left, right; /* wheel speeds, m/s */
} engram_motor;

/* What a robot that drives itself (its policy on board) decided at its frame `seq`. */
typedef struct {
    uint32_t seq;      /* the frame decided on: send this right after that frame */
    uint8_t behavior;  /* the behavior running; 255 = none (waiting at a goal, motors off) */
    uint8_t decision;  /* 1 when the frame was an event the policy (re)chose at, else 0 */
    uint32_t feasible; /* bit k set when behavior k was feasible */
    float left, right; /* the wheel speeds it drives with, m/s */
} engram_decision;

/* A message from the host. */
typedef struct {
    uint8_t type;     /* ENGRAM_CONNECT, ENGRAM_MOTOR, ENGRAM_STOP or ENGRAM_EPISODE */
    uint32_t episode; /* ENGRAM_EPISODE: the episode that begins */
    engram_motor motor; /* ENGRAM_MOTOR */
} engram_msg;

/* Streaming decoder of host messages; counts what it skipped. */
typedef struct {
    uint8_t frame[ENGRAM_RX_MAX];
    size_t len;
    int overflow;
    uint32_t messages; /* valid messages decoded */
    uint32_t skipped;  /* frames skipped: bad COBS, bad CRC, short, other version/type, too long */
} engram_decoder;

/* The motor watchdog: speeds drop to 0 when no command came for timeout_ms. */
typedef struct {
    uint32_t timeout_ms;
    uint32_t last_ms;
    int active; /* a command is in force */
    float left, right;
    uint32_t stops; /* times the watchdog stopped the motors */
} engram_watchdog;

/* CRC-32 (IEEE 802.3, reflected, init and xor-out 0xFFFFFFFF) of data[0..len). */
uint32_t engram_crc32(const uint8_t *data, size_t len);

/* COBS-encodes data[0..len) into out and appends the 0x00 delimiter. Returns the bytes
 * written, or 0 when cap is too small. */
size_t engram_cobs_frame(const uint8_t *data, size_t len, uint8_t *out, size_t cap);

void engram_decoder_init(engram_decoder *d);

/* Takes one received byte. Returns 1 and fills *out when it completed a valid host message,
 * else 0. */
int engram_decoder_push(engram_decoder *d, uint8_t byte, engram_msg *out);

/* Encoders: write one whole frame (COBS + 0x00) into out; return its length, 0 when cap is
 * too small or an argument is out of range (n = 0 or > ENGRAM_MAX_SENSORS, a long name). */
size_t engram_encode_hello(uint8_t *out, size_t cap, float rate_hz,
                           const engram_sensor_spec *sensors, uint8_t n);
size_t engram_encode_sensors(uint8_t *out, size_t cap, uint32_t seq, uint64_t stamp_us,
                             const float *values, uint8_t n, const float odometry[5]);
/* Host-side messages, for a C host or tests. */
size_t engram_encode_motor(uint8_t *out, size_t cap, const engram_motor *m);
size_t engram_encode_simple(uint8_t *out, size_t cap, uint8_t type); /* CONNECT or STOP */
size_t engram_encode_episode(uint8_t *out, size_t cap, uint32_t episode);
/* The robot's answer to ENGRAM_EPISODE: it stands at the start of `episode`. Send it after the
 * reset (odometry zeroed) and before any frame of the new episode; the host counts no frame
 * before it in the new episode. A request for the episode already begun (the host repeats it
 * every 250 ms until acknowledged) is acknowledged again without a reset:
 * engram_episode_request() says which. */
size_t engram_encode_episode_ack(uint8_t *out, size_t cap, uint32_t episode);
/* A robot that drives itself (the exported policy on board, engram_policy.h): after each
 * sensor frame, what its policy decided at that frame. A host with source.robot_drives
 * records it as the frame's motor command; an older host skips it (unknown type). Such a
 * robot feeds its watchdog from its own policy each frame (engram_watchdog_command with the
 * policy's speeds), ignores ENGRAM_MOTOR and ENGRAM_STOP from a host, and keeps driving when
 * the host goes away; on ENGRAM_EPISODE it resets (engram_policy_reset()) as any robot does.
 * Returns 0 when cap is too small or decision > 1. */
size_t engram_encode_decision(uint8_t *out, size_t cap, const engram_decision *d);

/* The robot's episode state for acknowledging resets. */
typedef struct {
    uint32_t episode; /* the episode running */
    int begun;        /* a reset was taken (episode 0 before the first needs none) */
} engram_episodes;

void engram_episodes_init(engram_episodes *e);
/* The host asked for `episode`: returns 1 when the robot must reset (a new episode), 0 when it
 * is a repeat of the one running (only acknowledge again). Either way, then send the ack. */
int engram_episode_request(engram_episodes *e, uint32_t episode);

void engram_watchdog_init(engram_watchdog *w, uint32_t timeout_ms);
/* A motor command arrived at now_ms. */
void engram_watchdog_command(engram_watchdog *w, const engram_motor *m, uint32_t now_ms);
/* A stop arrived: motors off until the next command. */
void engram_watchdog_stop(engram_watchdog *w);
/* The speeds to drive at now_ms (0, 0 once the last command is older than timeout_ms).
 * Call at least once per control period; now_ms may wrap. */
void engram_watchdog_speeds(engram_watchdog *w, uint32_t now_ms, float *left, float *right);

#endif
