/* Runtime of the PIL images (startup.c): semihosting, the APB timer, the painted stack. */
#ifndef PIL_RT_H
#define PIL_RT_H
#include <stdint.h>

typedef struct {
    volatile uint32_t CTRL, VALUE, RELOAD, INTSTATUS;
} pil_timer;
#define PIL_TIMER0 ((pil_timer *)0x40000000u)
#define PIL_CPACR (*(volatile uint32_t *)0xE000ED88u)
#define PIL_PAINT 0xC5A5C5A5u

int pil_semihost(int op, void *arg);
void pil_exit(int code) __attribute__((noreturn));
int pil_open(const char *name, int mode); /* mode 1 = "rb", 5 = "wb" */
int pil_read(int fd, void *buf, uint32_t n);
int pil_write(int fd, const void *buf, uint32_t n);
void pil_close(int fd);
void pil_timer_start(void);
static inline uint32_t pil_timer_now(void) { return PIL_TIMER0->VALUE; } /* counts down */
uint32_t pil_stack_size(void);
#endif
