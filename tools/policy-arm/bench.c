/* Instructions per frame of an exported policy on a Cortex-M4, under qemu-system-arm -icount.
 *
 * stdin (semihosting): the replay harness's format (`r` / `f x y theta v0 ... vN-1`). Each
 * engram_policy_step is timed with SysTick on the CPU clock; under `-icount shift=S` qemu's
 * virtual clock advances 2^S ns per instruction, so instructions = ticks * (1e9 / cpu_hz) /
 * 2^S (run.sh does the arithmetic). The harness's own parsing is outside the timed window. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "engram_policy.h"

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

int main(void) {
    static char line[4096];
    uint64_t ticks = 0, event_ticks = 0, max_ticks = 0;
    uint32_t frames = 0, events = 0;
    uint32_t c0, c1;
    SYST_RVR = 0x00FFFFFFu;
    SYST_CVR = 0;
    SYST_CSR = 5; /* enable, CPU clock, no interrupt */
    /* Calibration: 2 x 100000 instructions (subs + bne per iteration), so instructions per
     * tick are measured, not assumed. */
    c0 = SYST_CVR;
    __asm volatile("ldr r0, =100000\n1: subs r0, r0, #1\n bne 1b" ::: "r0", "cc");
    c1 = SYST_CVR;
    printf("calibration instructions 200000 ticks %lu\n", (unsigned long)((c0 - c1) & 0x00FFFFFFu));
    engram_policy_reset();
    while (fgets(line, sizeof line, stdin)) {
        char *p = line + 1, *end;
        float sensors[ENGRAM_N_SENSORS];
        double pose[3];
        engram_policy_motor m;
        uint32_t t0, t1, dt;
        int i;
        if (line[0] == 'r') {
            engram_policy_reset();
            continue;
        }
        if (line[0] != 'f') continue;
        for (i = 0; i < 3; i++) {
            pose[i] = strtod(p, &end);
            p = end;
        }
        for (i = 0; i < ENGRAM_N_SENSORS; i++) {
            sensors[i] = strtof(p, &end);
            p = end;
        }
        t0 = SYST_CVR;
        engram_policy_pose(pose[0], pose[1], pose[2]);
        engram_policy_step(sensors, &m);
        t1 = SYST_CVR;
        dt = (t0 - t1) & 0x00FFFFFFu; /* a down counter */
        ticks += dt;
        if (dt > max_ticks) max_ticks = dt;
        frames++;
        if (m.decision) {
            events++;
            event_ticks += dt;
        }
    }
    printf("frames %lu events %lu ticks %llu event_ticks %llu max_ticks %llu\n",
           (unsigned long)frames, (unsigned long)events, (unsigned long long)ticks,
           (unsigned long long)event_ticks, (unsigned long long)max_ticks);
    return 0;
}
