/* replay harness, written by pt_codegen.toolchain.harness */
#include <stdint.h>
#include <stdio.h>
#include "pteso_ptsmc_exp_f32.h"

int main(void)
{
    pteso_ptsmc_exp_f32_state st;
    pteso_ptsmc_exp_f32_params p = pteso_ptsmc_exp_f32_default_params;
    pteso_ptsmc_exp_f32_input in;
    pteso_ptsmc_exp_f32_output out;
    double rec[4];
    double res[18];
    pteso_ptsmc_exp_f32_init(&st, &p);
    while (fread(rec, sizeof rec, 1, stdin) == 1) {
        in.y = (float)rec[0];
        in.xd = (float)rec[1];
        in.xd_dot = (float)rec[2];
        in.xd_ddot = (float)rec[3];
        const int32_t status = (int32_t)pteso_ptsmc_exp_f32_step(&st, &p, &in, &out);
        res[0] = (double)out.u;
        res[1] = (double)out.u_raw;
        res[2] = (double)out.xhat1;
        res[3] = (double)out.xhat2;
        res[4] = (double)out.dhat;
        res[5] = (double)out.s;
        res[6] = (double)out.e1;
        res[7] = (double)out.rho;
        res[8] = (double)st.xh1;
        res[9] = (double)st.xh2;
        res[10] = (double)st.xh3;
        res[11] = (double)st.u_prev;
        res[12] = (double)st.tick;
        res[13] = (double)st.gain_rho;
        res[14] = (double)st.gain_L1;
        res[15] = (double)st.gain_L2;
        res[16] = (double)st.gain_L3;
        res[17] = (double)st.s_pred;
        if (fwrite(&status, sizeof status, 1, stdout) != 1 || fwrite(res, sizeof res, 1, stdout) != 1) {
            return 3;
        }
    }
    return 0;
}
