/* Vector table and reset for the benchmark on qemu's mps2-an386: enables the FPU, copies .data,
 * then newlib's rdimon _start (semihosting: stdin/stdout are qemu's). */
#include <stdint.h>

extern uint32_t __stack, __etext, __data_start__, __data_end__;
extern void _start(void);
void reset_handler(void);

static void fault(void) {
    for (;;) {
    }
}

__attribute__((section(".vectors"), used)) static const void *vectors[16] = {
    &__stack, reset_handler, fault, fault, fault, fault, fault, 0, 0, 0, 0, fault, fault, 0,
    fault, fault};

void reset_handler(void) {
    uint32_t *src = &__etext, *dst = &__data_start__;
    /* CPACR: full access to CP10 and CP11 (the FPU) before any float instruction. */
    *(volatile uint32_t *)0xE000ED88u |= 0xFu << 20;
    __asm volatile("dsb\n isb");
    while (dst < &__data_end__) *dst++ = *src++;
    _start();
    fault();
}
