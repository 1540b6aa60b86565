/* engram robot side, wire protocol version 2. See engram_robot.h and PROTOCOL.md. */
#include "engram_robot.h"

#include <string.h>

uint32_t engram_crc32(const uint8_t *data, size_t len) {
    uint32_t crc = 0xFFFFFFFFu;
    size_t i;
    int k;
    for (i = 0; i < len; i++) {
        crc ^= data[i];
        for (k = 0; k < 8; k++) {
            crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
        }
    }
    return crc ^ 0xFFFFFFFFu;
}

size_t engram_cobs_frame(const uint8_t *data, size_t len, uint8_t *out, size_t cap) {
    size_t code_at = 0, o = 1, i;
    uint8_t code = 1;
    if (cap < len + len / 254 + 2) {
        return 0;
    }
    for (i = 0; i < len; i++) {
        if (data[i] == 0) {
            out[code_at] = code;
            code_at = o++;
            code = 1;
        } else {
            out[o++] = data[i];
            if (++code == 0xFF) {
                out[code_at] = code;
                code_at = o++;
                code = 1;
            }
        }
    }
    out[code_at] = code;
    out[o++] = 0;
    return o;
}

/* Little-endian writers: the wire order on any CPU. */
static size_t put_u32(uint8_t *p, uint32_t v) {
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
    return 4;
}

static size_t put_f32(uint8_t *p, float f) {
    uint32_t v;
    memcpy(&v, &f, 4);
    return put_u32(p, v);
}

static uint32_t get_u32(const uint8_t *p) {
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) |
           ((uint32_t)p[3] << 24);
}

static float get_f32(const uint8_t *p) {
    uint32_t v = get_u32(p);
    float f;
    memcpy(&f, &v, 4);
    return f;
}

/* Appends the CRC to payload[0..len) and frames it. */
static size_t finish(uint8_t *payload, size_t len, uint8_t *out, size_t cap) {
    len += put_u32(payload + len, engram_crc32(payload, len));
    return engram_cobs_frame(payload, len, out, cap);
}

/* Largest payload a robot sends: the hello of ENGRAM_MAX_SENSORS sensors with long names. */
#define PAYLOAD_MAX (2 + 5 + ENGRAM_MAX_SENSORS * (9 + ENGRAM_MAX_NAME_LEN) + 4)

size_t engram_encode_hello(uint8_t *out, size_t cap, float rate_hz,
                           const engram_sensor_spec *sensors, uint8_t n) {
    uint8_t p[PAYLOAD_MAX];
    size_t len = 0, i;
    if (n == 0 || n > ENGRAM_MAX_SENSORS) {
        return 0;
    }
    p[len++] = ENGRAM_PROTOCOL_VERSION;
    p[len++] = ENGRAM_HELLO;
    len += put_f32(p + len, rate_hz);
    p[len++] = n;
    for (i = 0; i < n; i++) {
        size_t name_len = strlen(sensors[i].name);
        if (name_len == 0 || name_len > ENGRAM_MAX_NAME_LEN) {
            return 0;
        }
        len += put_f32(p + len, sensors[i].min);
        len += put_f32(p + len, sensors[i].max);
        p[len++] = (uint8_t)name_len;
        memcpy(p + len, sensors[i].name, name_len);
        len += name_len;
    }
    return finish(p, len, out, cap);
}

size_t engram_encode_sensors(uint8_t *out, size_t cap, uint32_t seq, uint64_t stamp_us,
                             const float *values, uint8_t n, const float odometry[5]) {
    uint8_t p[2 + 13 + 4 * ENGRAM_MAX_SENSORS + 20 + 4];
    size_t len = 0, i;
    if (n == 0 || n > ENGRAM_MAX_SENSORS) {
        return 0;
    }
    p[len++] = ENGRAM_PROTOCOL_VERSION;
    p[len++] = ENGRAM_SENSORS;
    len += put_u32(p + len, seq);
    len += put_u32(p + len, (uint32_t)stamp_us);
    len += put_u32(p + len, (uint32_t)(stamp_us >> 32));
    p[len++] = n;
    for (i = 0; i < n; i++) {
        len += put_f32(p + len, values[i]);
    }
    for (i = 0; i < 5; i++) {
        len += put_f32(p + len, odometry[i]);
    }
    return finish(p, len, out, cap);
}

size_t engram_encode_motor(uint8_t *out, size_t cap, const engram_motor *m) {
    uint8_t p[2 + 13 + 4];
    size_t len = 0;
    p[len++] = ENGRAM_PROTOCOL_VERSION;
    p[len++] = ENGRAM_MOTOR;
    len += put_u32(p + len, m->seq);
    p[len++] = m->behavior;
    len += put_f32(p + len, m->left);
    len += put_f32(p + len, m->right);
    return finish(p, len, out, cap);
}

size_t engram_encode_simple(uint8_t *out, size_t cap, uint8_t type) {
    uint8_t p[2 + 4];
    p[0] = ENGRAM_PROTOCOL_VERSION;
    p[1] = type;
    return finish(p, 2, out, cap);
}

size_t engram_encode_episode(uint8_t *out, size_t cap, uint32_t episode) {
    uint8_t p[2 + 4 + 4];
    p[0] = ENGRAM_PROTOCOL_VERSION;
    p[1] = ENGRAM_EPISODE;
    put_u32(p + 2, episode);
    return finish(p, 6, out, cap);
}

size_t engram_encode_episode_ack(uint8_t *out, size_t cap, uint32_t episode) {
    uint8_t p[2 + 4 + 4];
    p[0] = ENGRAM_PROTOCOL_VERSION;
    p[1] = ENGRAM_EPISODE_ACK;
    put_u32(p + 2, episode);
    return finish(p, 6, out, cap);
}

size_t engram_encode_decision(uint8_t *out, size_t cap, const engram_decision *d) {
    uint8_t p[2 + 18 + 4];
    size_t len = 0;
    if (d->decision > 1) {
        return 0;
    }
    p[len++] = ENGRAM_PROTOCOL_VERSION;
    p[len++] = ENGRAM_DECISION;
    len += put_u32(p + len, d->seq);
    p[len++] = d->behavior;
    p[len++] = d->decision;
    len += put_u32(p + len, d->feasible);
    len += put_f32(p + len, d->left);
    len += put_f32(p + len, d->right);
    return finish(p, len, out, cap);
}

void engram_episodes_init(engram_episodes *e) {
    memset(e, 0, sizeof *e);
}

int engram_episode_request(engram_episodes *e, uint32_t episode) {
    if (e->begun && e->episode == episode) {
        return 0;
    }
    e->episode = episode;
    e->begun = 1;
    return 1;
}

void engram_decoder_init(engram_decoder *d) {
    memset(d, 0, sizeof *d);
}

/* Undoes COBS in place-free fashion into payload; returns its length, or -1. */
static long cobs_decode(const uint8_t *f, size_t len, uint8_t *payload) {
    size_t i = 0, o = 0, k;
    while (i < len) {
        size_t code = f[i];
        if (code == 0 || i + code > len) {
            return -1;
        }
        for (k = 1; k < code; k++) {
            if (f[i + k] == 0) {
                return -1;
            }
            payload[o++] = f[i + k];
        }
        i += code;
        if (code < 0xFF && i < len) {
            payload[o++] = 0;
        }
    }
    return (long)o;
}

static int parse(const uint8_t *p, size_t len, engram_msg *out) {
    size_t body;
    if (len < 6 || engram_crc32(p, len - 4) != get_u32(p + len - 4)) {
        return 0;
    }
    if (p[0] != ENGRAM_PROTOCOL_VERSION) {
        return 0;
    }
    body = len - 6;
    memset(out, 0, sizeof *out);
    out->type = p[1];
    switch (p[1]) {
    case ENGRAM_CONNECT:
    case ENGRAM_STOP:
        return body == 0;
    case ENGRAM_EPISODE:
        if (body != 4) {
            return 0;
        }
        out->episode = get_u32(p + 2);
        return 1;
    case ENGRAM_MOTOR:
        if (body != 13) {
            return 0;
        }
        out->motor.seq = get_u32(p + 2);
        out->motor.behavior = p[6];
        out->motor.left = get_f32(p + 7);
        out->motor.right = get_f32(p + 11);
        return 1;
    default:
        return 0; /* a type a robot does not receive */
    }
}

int engram_decoder_push(engram_decoder *d, uint8_t byte, engram_msg *out) {
    uint8_t payload[ENGRAM_RX_MAX];
    long n;
    int ok;
    if (byte != 0) {
        if (d->len < ENGRAM_RX_MAX) {
            d->frame[d->len++] = byte;
        } else {
            d->overflow = 1;
        }
        return 0;
    }
    if (d->len == 0 && !d->overflow) {
        return 0; /* an empty frame: a resync marker */
    }
    ok = 0;
    if (!d->overflow) {
        n = cobs_decode(d->frame, d->len, payload);
        ok = n >= 0 && parse(payload, (size_t)n, out);
    }
    d->len = 0;
    d->overflow = 0;
    if (ok) {
        d->messages++;
    } else {
        d->skipped++;
    }
    return ok;
}

void engram_watchdog_init(engram_watchdog *w, uint32_t timeout_ms) {
    memset(w, 0, sizeof *w);
    w->timeout_ms = timeout_ms;
}

void engram_watchdog_command(engram_watchdog *w, const engram_motor *m, uint32_t now_ms) {
    w->left = m->left;
    w->right = m->right;
    w->last_ms = now_ms;
    w->active = 1;
}

void engram_watchdog_stop(engram_watchdog *w) {
    w->left = 0.0f;
    w->right = 0.0f;
    w->active = 0;
}

void engram_watchdog_speeds(engram_watchdog *w, uint32_t now_ms, float *left, float *right) {
    /* Unsigned difference: correct across a wrap of the millisecond counter. */
    if (w->active && (uint32_t)(now_ms - w->last_ms) > w->timeout_ms) {
        engram_watchdog_stop(w);
        w->stops++;
    }
    *left = w->left;
    *right = w->right;
}
