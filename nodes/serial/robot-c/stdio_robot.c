/* A robot on stdin/stdout, for testing the C side against the Rust side: it decodes host
 * messages from stdin and answers on stdout.
 *   connect   -> hello: 5 sensors "a".."e", ranges [i, i + 1], 5 Hz
 *   motor     -> a sensor frame: seq = command seq + 1, values = {left, right, behavior,
 *                messages decoded, skipped frames}, odometry = {left, right, 0, 0, 0}; then
 *                a decision for that frame: behavior, decision = behavior & 1, feasible = 5,
 *                left, right (as a self-driving robot sends after each frame)
 *   episode   -> a reset when it is a new episode (engram_episode_request), then the
 *                acknowledgement, then a sensor frame with seq = episode, values = episode and
 *                values[4] = 1 when it reset, 0 for a repeated request
 *   stop      -> a sensor frame with seq 0xFFFFFFFF, values zero
 * At end of input: one last frame, seq 0xFFFFFFFE, values = {messages, skipped, 0, 0, 0}. */
#include "engram_robot.h"

#include <stdio.h>

static void send(const uint8_t *b, size_t n) {
    fwrite(b, 1, n, stdout);
    fflush(stdout);
}

int main(void) {
    static const engram_sensor_spec specs[5] = {
        {"a", 0.0f, 1.0f}, {"b", 1.0f, 2.0f}, {"c", 2.0f, 3.0f}, {"d", 3.0f, 4.0f}, {"e", 4.0f, 5.0f}};
    uint8_t out[512];
    engram_decoder d;
    engram_episodes episodes;
    engram_msg m;
    int c;
    size_t n;
    engram_decoder_init(&d);
    engram_episodes_init(&episodes);
    while ((c = getchar()) != EOF) {
        float v[5] = {0, 0, 0, 0, 0}, odo[5] = {0, 0, 0, 0, 0};
        uint32_t seq = 0;
        if (!engram_decoder_push(&d, (uint8_t)c, &m)) {
            continue;
        }
        switch (m.type) {
        case ENGRAM_CONNECT:
            n = engram_encode_hello(out, sizeof out, 5.0f, specs, 5);
            send(out, n);
            continue;
        case ENGRAM_MOTOR:
            seq = m.motor.seq + 1;
            v[0] = m.motor.left;
            v[1] = m.motor.right;
            v[2] = (float)m.motor.behavior;
            v[3] = (float)d.messages;
            v[4] = (float)d.skipped;
            odo[0] = m.motor.left;
            odo[1] = m.motor.right;
            break;
        case ENGRAM_EPISODE: {
            int reset = engram_episode_request(&episodes, m.episode);
            n = engram_encode_episode_ack(out, sizeof out, m.episode);
            send(out, n);
            seq = m.episode;
            v[0] = v[1] = v[2] = v[3] = (float)m.episode;
            v[4] = (float)reset;
            break;
        }
        case ENGRAM_STOP:
            seq = 0xFFFFFFFFu;
            break;
        default:
            continue;
        }
        n = engram_encode_sensors(out, sizeof out, seq, 1000u * seq, v, 5, odo);
        send(out, n);
        if (m.type == ENGRAM_MOTOR) {
            engram_decision dec;
            dec.seq = seq;
            dec.behavior = m.motor.behavior;
            dec.decision = (uint8_t)(m.motor.behavior & 1u);
            dec.feasible = 5u;
            dec.left = m.motor.left;
            dec.right = m.motor.right;
            n = engram_encode_decision(out, sizeof out, &dec);
            send(out, n);
        }
    }
    {
        float v[5] = {0, 0, 0, 0, 0}, odo[5] = {0, 0, 0, 0, 0};
        v[0] = (float)d.messages;
        v[1] = (float)d.skipped;
        n = engram_encode_sensors(out, sizeof out, 0xFFFFFFFEu, 0, v, 5, odo);
        send(out, n);
    }
    return 0;
}
