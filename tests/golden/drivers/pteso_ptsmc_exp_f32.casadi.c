/* PIL harness of CasADi's generated step, written by pt_codegen.pil.casadi_target. */
#include <stdint.h>
#include <string.h>
#include "pil_rt.h"
#include "casadi_step.h"

#define PAINT_WORDS 2048u
static const casadi_real x0[4] = {(casadi_real)0.125, (casadi_real)0.0, (casadi_real)0.0, (casadi_real)3.0};
static const casadi_real par[1] = {(casadi_real)0.0};

static void __attribute__((noinline)) pil_spin(uint32_t n)
{
    __asm__ volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
}

static inline __attribute__((always_inline)) uint32_t *pil_sp(void)
{
    uint32_t *sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    return sp;
}

int main(void)
{
    static casadi_real x[2][4], outv[2], w[1];
    static casadi_int iw[1];
    static const casadi_real *arg[5];
    static casadi_real *res[4];
    casadi_real row[4];
    uint8_t rec[512];
    uint32_t n = 0u, k, cal[4], t0, t1, cur = 0u;
    const int fi = pil_open("pil_in.bin", 1);
    const int fo = pil_open("pil_out.bin", 5);
    if (fi < 0 || fo < 0 || pil_read(fi, &n, 4u) != 0) {
        return 4;
    }
    pil_timer_start();
    t0 = pil_timer_now(); t1 = pil_timer_now(); cal[0] = t0 - t1;
    t0 = pil_timer_now(); pil_spin(1000u); t1 = pil_timer_now(); cal[1] = t0 - t1;
    t0 = pil_timer_now(); pil_spin(11000u); t1 = pil_timer_now(); cal[2] = t0 - t1;
    cal[3] = pil_stack_size();
    if (pil_write(fo, cal, sizeof cal) != 0) {
        return 6;
    }
    memcpy(x[0], x0, sizeof x0);
    for (k = 0u; k < n; ++k) {
        uint32_t w32, *sp, *lo;
        const int32_t status = 0;
        if (pil_read(fi, row, sizeof row) != 0) {
            return 5;
        }
        arg[0] = x[cur];
        arg[1] = par;
        arg[2] = row;
        res[0] = outv;
        res[1] = x[1u - cur];
        sp = pil_sp();
        lo = sp - PAINT_WORDS;
        for (w32 = 0u; w32 < PAINT_WORDS - 4u; ++w32) {
            lo[w32] = PIL_PAINT;
        }
        t0 = pil_timer_now();
        (void)casadi_step(arg, res, iw, w, 0);
        t1 = pil_timer_now();
        for (w32 = 0u; w32 < PAINT_WORDS - 4u && lo[w32] == PIL_PAINT; ++w32) {
        }
        w32 = (PAINT_WORDS - w32) * 4u;
        t1 = t0 - t1;
        cur = 1u - cur;
        memcpy(rec, &status, 4u);
        memcpy(rec + 4, &t1, 4u);
        memcpy(rec + 8, &w32, 4u);
        memcpy(rec + 12, outv, sizeof outv);
        if (pil_write(fo, rec, 12u + (uint32_t)sizeof outv) != 0) {
            return 6;
        }
    }
    pil_close(fi);
    pil_close(fo);
    return 0;
}
