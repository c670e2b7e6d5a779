/*
 * The Cortex-M4 start-up of the PIL build (processor in the loop on QEMU's mps2-an386):
 * the vector table QEMU's M-profile reset reads (word 0 the initial stack pointer, word 1
 * newlib's rdimon _start, which sets up semihosting, argv and the C library, then calls
 * main), every fault vector to a handler that leaves QEMU through semihosting with an
 * error status instead of spinning for ever.
 *
 * Target code of the harness, not firmware: the firmware's sources are unchanged.
 */
#include <stdint.h>

extern uint32_t __stack;
extern void _start(void);
void porpoise_pil_fault(void);

/* SYS_EXIT (0x18) with ADP_Stopped_RunTimeErrorUnknown (0x20023): QEMU exits with 1. */
void porpoise_pil_fault(void)
{
    __asm__ volatile("movs r0, #0x18\n\tldr r1, =0x20023\n\tbkpt 0xab" ::: "r0", "r1", "memory");
    for (;;) {
    }
}

__attribute__((section(".vectors"), used)) static const uintptr_t porpoise_pil_vectors[16] = {
    (uintptr_t)&__stack,             /* initial SP */
    (uintptr_t)&_start,              /* reset */
    (uintptr_t)&porpoise_pil_fault,  /* NMI */
    (uintptr_t)&porpoise_pil_fault,  /* HardFault */
    (uintptr_t)&porpoise_pil_fault,  /* MemManage */
    (uintptr_t)&porpoise_pil_fault,  /* BusFault */
    (uintptr_t)&porpoise_pil_fault,  /* UsageFault */
    0u, 0u, 0u, 0u,                  /* reserved */
    (uintptr_t)&porpoise_pil_fault,  /* SVCall */
    (uintptr_t)&porpoise_pil_fault,  /* DebugMonitor */
    0u,                              /* reserved */
    (uintptr_t)&porpoise_pil_fault,  /* PendSV */
    (uintptr_t)&porpoise_pil_fault,  /* SysTick */
};
