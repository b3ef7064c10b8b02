/* Minimal Cortex-M startup for the PIL images, written for pt-codegen (no vendor SDK):
 * vector table, reset handler (copy .data, zero .bss, enable the FPU),
 * semihosting calls (BKPT 0xAB) and the CMSDK APB timer 0 of the MPS2 boards. */
#include <stdint.h>
#include "pil_rt.h"

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _stack_top, _stack_bottom;
extern int main(void);

void Reset_Handler(void);
void Default_Handler(void);
void SysTick_Handler(void) __attribute__((weak, alias("Default_Handler")));

__attribute__((section(".isr_vector"), used))
void (*const pil_vectors[16])(void) = {
    (void (*)(void))(&_stack_top), Reset_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, 0, 0, 0, 0,
    Default_Handler, Default_Handler, 0, Default_Handler, SysTick_Handler,
};

int pil_semihost(int op, void *arg)
{
    register int r0 __asm__("r0") = op;
    register void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void pil_exit(int code)
{
    /* SYS_EXIT: ADP_Stopped_ApplicationExit (0x20026) for 0, ADP_Stopped_RunTimeErrorUnknown otherwise. */
    pil_semihost(0x18, (void *)(code == 0 ? 0x20026 : 0x20023));
    for (;;) {
    }
}

int pil_open(const char *name, int mode)
{
    uint32_t len = 0;
    while (name[len] != '\0') {
        ++len;
    }
    uint32_t args[3] = {(uint32_t)name, (uint32_t)mode, len};
    return pil_semihost(0x01, args);
}

int pil_read(int fd, void *buf, uint32_t n)
{
    uint32_t args[3] = {(uint32_t)fd, (uint32_t)buf, n};
    return pil_semihost(0x06, args); /* bytes NOT read */
}

int pil_write(int fd, const void *buf, uint32_t n)
{
    uint32_t args[3] = {(uint32_t)fd, (uint32_t)buf, n};
    return pil_semihost(0x05, args); /* bytes NOT written */
}

void pil_close(int fd)
{
    uint32_t args[1] = {(uint32_t)fd};
    (void)pil_semihost(0x02, args);
}

void pil_timer_start(void)
{
    PIL_TIMER0->CTRL = 0u;
    PIL_TIMER0->RELOAD = 0xFFFFFFFFu;
    PIL_TIMER0->VALUE = 0xFFFFFFFFu;
    PIL_TIMER0->CTRL = 1u;
}

uint32_t pil_stack_size(void)
{
    return (uint32_t)((uintptr_t)&_stack_top - (uintptr_t)&_stack_bottom);
}

void Reset_Handler(void)
{
    uint32_t *src = &_sidata, *dst = &_sdata;
    while (dst < &_edata) {
        *dst++ = *src++;
    }
    for (dst = &_sbss; dst < &_ebss; ++dst) {
        *dst = 0u;
    }
#if defined(__ARM_FP)
    PIL_CPACR |= (0xFu << 20); /* CP10, CP11: full access to the FPU */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
#endif
    pil_exit(main());
}

void Default_Handler(void)
{
    pil_exit(3);
}
