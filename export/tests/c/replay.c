/* Feeds recorded frames to an exported policy: the test harness of export/tests/equivalence.rs.
 *
 * stdin, one line each:  `r` (an episode starts)  or  `f x y theta v0 v1 ... v(N-1)`  (a frame:
 * its odometry, then its ENGRAM_N_SENSORS sensor values; `nan`, `inf` allowed).
 * stdout, one line per frame: behavior feasible decision action winner held left right, then
 * the ENGRAM_N_ACTIONS values (0 unless a decision), every float as the hex bits (so the
 * comparison is exact). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "engram_policy.h"

static unsigned bits(float f) {
    unsigned u;
    memcpy(&u, &f, sizeof u);
    return u;
}

int main(void) {
    char line[4096];
    while (fgets(line, sizeof line, stdin)) {
        char *p = line, *end;
        float sensors[ENGRAM_N_SENSORS];
        double pose[3];
        engram_policy_motor m;
        int i;
        if (line[0] == 'r') {
            engram_policy_reset();
            continue;
        }
        if (line[0] != 'f') continue;
        p++;
        for (i = 0; i < 3; i++) {
            pose[i] = strtod(p, &end);
            p = end;
        }
        for (i = 0; i < ENGRAM_N_SENSORS; i++) {
            sensors[i] = strtof(p, &end);
            if (end == p) {
                fprintf(stderr, "short frame line: %s", line);
                return 2;
            }
            p = end;
        }
        engram_policy_pose(pose[0], pose[1], pose[2]);
        engram_policy_step(sensors, &m);
        printf("%u %u %u %u %d %u %08x %08x", (unsigned)m.behavior, (unsigned)m.feasible,
               (unsigned)m.decision, (unsigned)m.action, (int)m.winner, (unsigned)m.held,
               bits(m.left), bits(m.right));
        for (i = 0; i < ENGRAM_N_ACTIONS; i++) printf(" %08x", bits(m.values[i]));
        printf("\n");
    }
    return 0;
}
