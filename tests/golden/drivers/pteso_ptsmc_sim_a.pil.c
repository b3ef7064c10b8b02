/* PIL replay harness of pteso_ptsmc_sim_a, written by pt_codegen.pil.firmware. */
#include <stdint.h>
#include <string.h>
#include "pil_rt.h"
#include "pteso_ptsmc_sim_a.h"

#define PAINT_WORDS 2048u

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
    pteso_ptsmc_sim_a_state st;
    pteso_ptsmc_sim_a_params p = pteso_ptsmc_sim_a_default_params;
    pteso_ptsmc_sim_a_input in;
    pteso_ptsmc_sim_a_output out;
    double rec[5];
    uint8_t res[512];
    uint32_t n = 0u, k, cal[4], t0, t1;
    const int fi = pil_open("pil_in.bin", 1);
    const int fo = pil_open("pil_out.bin", 5);
    if (fi < 0 || fo < 0) {
        return 4;
    }
    if (pil_read(fi, &n, 4u) != 0) {
        return 5;
    }
    pil_timer_start();
    t0 = pil_timer_now();
    t1 = pil_timer_now();
    cal[0] = t0 - t1;
    t0 = pil_timer_now();
    pil_spin(1000u);
    t1 = pil_timer_now();
    cal[1] = t0 - t1;
    t0 = pil_timer_now();
    pil_spin(11000u);
    t1 = pil_timer_now();
    cal[2] = t0 - t1;
    cal[3] = pil_stack_size();
    if (pil_write(fo, cal, sizeof cal) != 0) {
        return 6;
    }
    pteso_ptsmc_sim_a_init(&st, &p);
    for (k = 0u; k < n; ++k) {
        uint32_t off = 12u, w, *sp, *lo;
        int32_t status;
        if (pil_read(fi, rec, sizeof rec) != 0) {
            return 5;
        }
        in.y = rec[0];
        in.v = rec[1];
        in.xd = rec[2];
        in.xd_dot = rec[3];
        in.xd_ddot = rec[4];
        sp = pil_sp();
        lo = sp - PAINT_WORDS;
        for (w = 0u; w < PAINT_WORDS - 4u; ++w) {
            lo[w] = PIL_PAINT;
        }
        t0 = pil_timer_now();
        status = (int32_t)pteso_ptsmc_sim_a_step(&st, &p, &in, &out);
        t1 = pil_timer_now();
        for (w = 0u; w < PAINT_WORDS - 4u && lo[w] == PIL_PAINT; ++w) {
        }
        w = (PAINT_WORDS - w) * 4u;
        t1 = t0 - t1;
        memcpy(res, &status, 4u);
        memcpy(res + 4, &t1, 4u);
        memcpy(res + 8, &w, 4u);
        memcpy(res + off, &out.u, sizeof out.u);
        off += (uint32_t)sizeof out.u;
        memcpy(res + off, &out.u_raw, sizeof out.u_raw);
        off += (uint32_t)sizeof out.u_raw;
        memcpy(res + off, &out.xhat1, sizeof out.xhat1);
        off += (uint32_t)sizeof out.xhat1;
        memcpy(res + off, &out.xhat2, sizeof out.xhat2);
        off += (uint32_t)sizeof out.xhat2;
        memcpy(res + off, &out.dhat, sizeof out.dhat);
        off += (uint32_t)sizeof out.dhat;
        memcpy(res + off, &out.s, sizeof out.s);
        off += (uint32_t)sizeof out.s;
        memcpy(res + off, &out.e1, sizeof out.e1);
        off += (uint32_t)sizeof out.e1;
        memcpy(res + off, &out.rho, sizeof out.rho);
        off += (uint32_t)sizeof out.rho;
        memcpy(res + off, &st.xh1, sizeof st.xh1);
        off += (uint32_t)sizeof st.xh1;
        memcpy(res + off, &st.xh2, sizeof st.xh2);
        off += (uint32_t)sizeof st.xh2;
        memcpy(res + off, &st.xh3, sizeof st.xh3);
        off += (uint32_t)sizeof st.xh3;
        memcpy(res + off, &st.u_prev, sizeof st.u_prev);
        off += (uint32_t)sizeof st.u_prev;
        memcpy(res + off, &st.tick, sizeof st.tick);
        off += (uint32_t)sizeof st.tick;
        memcpy(res + off, &st.gain_rho, sizeof st.gain_rho);
        off += (uint32_t)sizeof st.gain_rho;
        memcpy(res + off, &st.gain_L1, sizeof st.gain_L1);
        off += (uint32_t)sizeof st.gain_L1;
        memcpy(res + off, &st.gain_L2, sizeof st.gain_L2);
        off += (uint32_t)sizeof st.gain_L2;
        memcpy(res + off, &st.gain_L3, sizeof st.gain_L3);
        off += (uint32_t)sizeof st.gain_L3;
        memcpy(res + off, &st.s_pred, sizeof st.s_pred);
        off += (uint32_t)sizeof st.s_pred;
        if (pil_write(fo, res, off) != 0) {
            return 6;
        }
    }
    pil_close(fi);
    pil_close(fo);
    return 0;
}
