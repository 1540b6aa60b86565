/* Self-test of the C reference: CRC, COBS, decoding with garbage, the watchdog. Exit 0 = pass. */
#include "engram_robot.h"

#include <stdio.h>
#include <string.h>

static int failures = 0;
#define CHECK(c)                                                     \
    do {                                                             \
        if (!(c)) {                                                  \
            fprintf(stderr, "%s:%d: CHECK(%s) failed\n", __FILE__, __LINE__, #c); \
            failures++;                                              \
        }                                                            \
    } while (0)

static int feed(engram_decoder *d, const uint8_t *b, size_t n, engram_msg *m) {
    size_t i;
    int got = 0;
    for (i = 0; i < n; i++) {
        got += engram_decoder_push(d, b[i], m);
    }
    return got;
}

int main(void) {
    uint8_t buf[256];
    size_t n;
    engram_decoder d;
    engram_msg m;
    engram_motor cmd = {7, 2, 0.5f, -0.25f};
    engram_watchdog w;
    float l, r;
    const uint8_t garbage[] = {0x13, 0x37, 0xff, 0x00, 0x01, 0x00}; /* two bad frames */

    CHECK(engram_crc32((const uint8_t *)"123456789", 9) == 0xCBF43926u);
    {
        const uint8_t in[] = {0x11, 0x22, 0x00, 0x33};
        const uint8_t want[] = {3, 0x11, 0x22, 2, 0x33, 0};
        n = engram_cobs_frame(in, 4, buf, sizeof buf);
        CHECK(n == 6 && memcmp(buf, want, 6) == 0);
        CHECK(engram_cobs_frame(in, 4, buf, 4) == 0);
    }

    engram_decoder_init(&d);
    CHECK(feed(&d, garbage, sizeof garbage, &m) == 0);
    n = engram_encode_motor(buf, sizeof buf, &cmd);
    CHECK(feed(&d, buf, n, &m) == 1);
    CHECK(m.type == ENGRAM_MOTOR && m.motor.seq == 7 && m.motor.behavior == 2);
    CHECK(m.motor.left == 0.5f && m.motor.right == -0.25f);
    buf[3] ^= 0x01; /* a flipped bit: skipped */
    CHECK(feed(&d, buf, n, &m) == 0);
    n = engram_encode_episode(buf, sizeof buf, 42);
    CHECK(feed(&d, buf, n, &m) == 1 && m.type == ENGRAM_EPISODE && m.episode == 42);
    CHECK(d.messages == 2 && d.skipped == 3);
    {
        /* A frame longer than any host message is cut and skipped; the next decodes. */
        uint8_t big[200];
        memset(big, 0x42, sizeof big);
        big[sizeof big - 1] = 0;
        CHECK(feed(&d, big, sizeof big, &m) == 0);
        n = engram_encode_simple(buf, sizeof buf, ENGRAM_STOP);
        CHECK(feed(&d, buf, n, &m) == 1 && m.type == ENGRAM_STOP);
        CHECK(d.skipped == 4);
    }

    {
        /* The acknowledgement: version 2, type 7, the episode little-endian, CRC; COBS. */
        const uint8_t payload[6] = {ENGRAM_PROTOCOL_VERSION, ENGRAM_EPISODE_ACK, 42, 0, 0, 0};
        uint8_t want[16];
        uint8_t p[10];
        uint32_t crc = engram_crc32(payload, 6);
        size_t wn;
        memcpy(p, payload, 6);
        p[6] = (uint8_t)crc;
        p[7] = (uint8_t)(crc >> 8);
        p[8] = (uint8_t)(crc >> 16);
        p[9] = (uint8_t)(crc >> 24);
        wn = engram_cobs_frame(p, 10, want, sizeof want);
        n = engram_encode_episode_ack(buf, sizeof buf, 42);
        CHECK(ENGRAM_PROTOCOL_VERSION == 2);
        CHECK(n == wn && n > 0 && memcmp(buf, want, n) == 0);
        CHECK(engram_encode_episode_ack(buf, 4, 42) == 0);
    }
    {
        /* A self-driving robot's decision: version 2, type 8, seq, behavior, flags, feasible,
         * left, right, little-endian, CRC; COBS. */
        const engram_decision dec = {9, 1, 1, 5u, 0.25f, -0.5f};
        uint8_t p[24];
        uint8_t want[32];
        uint32_t crc;
        size_t wn;
        const float lr[2] = {0.25f, -0.5f};
        p[0] = ENGRAM_PROTOCOL_VERSION;
        p[1] = ENGRAM_DECISION;
        p[2] = 9;
        p[3] = p[4] = p[5] = 0;
        p[6] = 1;
        p[7] = 1;
        p[8] = 5;
        p[9] = p[10] = p[11] = 0;
        memcpy(p + 12, lr, 8); /* the host running this test is little-endian */
        crc = engram_crc32(p, 20);
        p[20] = (uint8_t)crc;
        p[21] = (uint8_t)(crc >> 8);
        p[22] = (uint8_t)(crc >> 16);
        p[23] = (uint8_t)(crc >> 24);
        wn = engram_cobs_frame(p, 24, want, sizeof want);
        n = engram_encode_decision(buf, sizeof buf, &dec);
        CHECK(n == wn && n > 0 && memcmp(buf, want, n) == 0);
        CHECK(engram_encode_decision(buf, 8, &dec) == 0);
        {
            engram_decision bad = dec;
            bad.decision = 2;
            CHECK(engram_encode_decision(buf, sizeof buf, &bad) == 0);
        }
        /* A host never sends one: the robot's decoder skips it. */
        {
            engram_decoder dd;
            engram_decoder_init(&dd);
            CHECK(feed(&dd, buf, n, &m) == 0 && dd.skipped == 1);
        }
    }
    {
        /* Resets: a new episode resets, a repeated request only acknowledges again. */
        engram_episodes e;
        engram_episodes_init(&e);
        CHECK(engram_episode_request(&e, 1) == 1 && e.episode == 1);
        CHECK(engram_episode_request(&e, 1) == 0);
        CHECK(engram_episode_request(&e, 2) == 1 && e.episode == 2);
        engram_episodes_init(&e);
        CHECK(engram_episode_request(&e, 0) == 1); /* the first request always resets */
    }
    {
        /* A version-1 host message is skipped. */
        engram_decoder d1;
        uint8_t old[6] = {1, ENGRAM_STOP, 0, 0, 0, 0};
        uint32_t crc = engram_crc32(old, 2);
        old[2] = (uint8_t)crc;
        old[3] = (uint8_t)(crc >> 8);
        old[4] = (uint8_t)(crc >> 16);
        old[5] = (uint8_t)(crc >> 24);
        engram_decoder_init(&d1);
        n = engram_cobs_frame(old, 6, buf, sizeof buf);
        CHECK(feed(&d1, buf, n, &m) == 0 && d1.skipped == 1);
    }

    engram_watchdog_init(&w, 500);
    engram_watchdog_speeds(&w, 0, &l, &r);
    CHECK(l == 0.0f && r == 0.0f);
    engram_watchdog_command(&w, &cmd, 1000);
    engram_watchdog_speeds(&w, 1500, &l, &r);
    CHECK(l == 0.5f && r == -0.25f);
    engram_watchdog_speeds(&w, 1501, &l, &r);
    CHECK(l == 0.0f && r == 0.0f && w.stops == 1);
    engram_watchdog_speeds(&w, 3000, &l, &r);
    CHECK(w.stops == 1);
    /* Across a wrap of the millisecond counter. */
    engram_watchdog_command(&w, &cmd, 0xFFFFFF00u);
    engram_watchdog_speeds(&w, 0x80u, &l, &r); /* 384 ms later */
    CHECK(l == 0.5f);
    engram_watchdog_speeds(&w, 0x200u, &l, &r); /* 768 ms later */
    CHECK(l == 0.0f && w.stops == 2);
    engram_watchdog_command(&w, &cmd, 10);
    engram_watchdog_stop(&w);
    engram_watchdog_speeds(&w, 11, &l, &r);
    CHECK(l == 0.0f && r == 0.0f);

    if (failures) {
        fprintf(stderr, "%d checks failed\n", failures);
        return 1;
    }
    puts("robot-c selftest: ok");
    return 0;
}
