/* long-run closed loop, written by pt_codegen.toolchain.harness */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include "pteso_ptsmc_exp_f32.h"

static const double TWO_PI = 6.283185307179586;
static double sin_x[2000], cos_x[2000], sin_d[1000];

int main(void)
{
    pteso_ptsmc_exp_f32_state st;
    pteso_ptsmc_exp_f32_params p = pteso_ptsmc_exp_f32_default_params;
    pteso_ptsmc_exp_f32_input in;
    pteso_ptsmc_exp_f32_output out;
    double x1 = 0.0, x2 = 0.0;
    uint64_t rng = 88172645463325252ull;
    uint64_t k, n_bad = 0, n_expected_bad = 0, n_unexpected = 0, n_nonfinite = 0, n_bound = 0;
    double max_xh[3] = {0.0, 0.0, 0.0}, max_u = 0.0, max_e1 = 0.0, max_x1 = 0.0;
    const double w = TWO_PI / (2000.0 * 0.0001);
    for (k = 0; k < 2000ull; ++k) {
        sin_x[k] = sin(TWO_PI * (double)k / 2000.0 + 0.25);
        cos_x[k] = cos(TWO_PI * (double)k / 2000.0 + 0.25);
    }
    for (k = 0; k < 1000ull; ++k) {
        sin_d[k] = sin(TWO_PI * (double)k / 1000.0 + 1.5707963267948966);
    }
    pteso_ptsmc_exp_f32_init(&st, &p);
    for (k = 0; k < 864000000ull; ++k) {
        const double sx = sin_x[k % 2000ull], cx = cos_x[k % 2000ull];
        const double xd = 10.0 * sx + 10.0;
        const double d = 500000.0 * sin_d[k % 1000ull];
        double y, noise;
        int glitch = 0;
        int status;
        rng ^= rng << 13; rng ^= rng >> 7; rng ^= rng << 17;
        noise = 0.001 * ((double)(rng >> 11) / 9007199254740992.0 - 0.5) * 2.0;
        y = x1 + noise;
        if (k % 1000003ull == 1000002ull) { y = NAN; glitch = 1; }
        if (k % 1000003ull == 500001ull) { y = 1.0e6; glitch = 1; }
        in.y = (float)y;
        in.xd = (float)xd;
        in.xd_dot = (float)(10.0 * w * cx);
        in.xd_ddot = (float)(-10.0 * w * w * sx);
        status = pteso_ptsmc_exp_f32_step(&st, &p, &in, &out);
        if (status != 0) { ++n_bad; }
        if (glitch) { ++n_expected_bad; if (status != 1) { ++n_unexpected; } }
        else if (status != 0) { ++n_unexpected; }
        if (!(isfinite((double)st.xh1) && isfinite((double)st.xh2) && isfinite((double)st.xh3) && isfinite((double)out.u))) { ++n_nonfinite; }
        if (k >= 2000ull) {
            if (fabs((double)st.xh1) > max_xh[0]) max_xh[0] = fabs((double)st.xh1);
            if (fabs((double)st.xh2) > max_xh[1]) max_xh[1] = fabs((double)st.xh2);
            if (fabs((double)st.xh3) > max_xh[2]) max_xh[2] = fabs((double)st.xh3);
            if (fabs((double)out.u) > max_u) max_u = fabs((double)out.u);
            if (fabs(x1) > max_x1) max_x1 = fabs(x1);
            if (fabs(x1 - xd) > max_e1) max_e1 = fabs(x1 - xd);
            if (fabs((double)st.xh1) > 1000.0 || fabs((double)st.xh2) > 1000000.0 || fabs((double)st.xh3) > 100000000.0) { ++n_bound; }
        }
        {
            const double u = (double)out.u;
            const double nx1 = 1.0 * x1 + 9.99e-05 * x2 + 4.99e-09 * d + 2.5e-06 * u;
            const double nx2 = -0.0123 * x1 + 0.9987 * x2 + 9.98e-05 * d + 0.05 * u;
            x1 = nx1;
            x2 = nx2;
        }
        if ((k + 1) % 100000000ull == 0) {
            printf("progress %llu max_e1 %.6g max_xh3 %.6g\n", (unsigned long long)(k + 1), max_e1, max_xh[2]);
            fflush(stdout);
        }
    }
    printf("steps %llu\n", (unsigned long long)k);
    printf("rejected %llu\nglitches %llu\nunexpected_status %llu\nnonfinite %llu\nout_of_bound %llu\n",
           (unsigned long long)n_bad, (unsigned long long)n_expected_bad, (unsigned long long)n_unexpected,
           (unsigned long long)n_nonfinite, (unsigned long long)n_bound);
    printf("max_xh1 %.9g\nmax_xh2 %.9g\nmax_xh3 %.9g\nmax_u %.9g\nmax_x1 %.9g\nmax_e1 %.9g\n",
           max_xh[0], max_xh[1], max_xh[2], max_u, max_x1, max_e1);
    printf("final_tick %llu\nfinal_xh1 %.9g\nfinal_xh2 %.9g\nfinal_xh3 %.9g\n", (unsigned long long)st.tick,
           (double)st.xh1, (double)st.xh2, (double)st.xh3);
    return (n_unexpected == 0 && n_nonfinite == 0 && n_bound == 0 && max_e1 <= 0.5) ? 0 : 1;
}
