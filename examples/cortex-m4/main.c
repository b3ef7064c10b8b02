/*
 * Interrupt-driven use of a generated step on a Cortex-M4F: the SysTick interrupt fires at
 * 10 kHz (the design's Ts = 100 us), reads the sample of the (simulated) ADC, calls the step
 * and writes the command to the (simulated) DAC.  The main loop only waits.
 *
 * "ADC": adc_trace.c, written by run_example.py, holds the measured position y and the
 * reference (xd, xd_dot, xd_ddot, and v where the design measures velocity) of a closed loop of
 * the Python reference with the plant, one record per sample, as a DMA buffer would.  "DAC":
 * dac_out[], which the host reads back and compares bit for bit with the reference's u.
 */
#include <stdint.h>

#include "pil_rt.h"             /* semihosting and the APB timer of the emulated board */
#include "pteso_ptsmc_sim_a_f32.h"
#include "adc_trace.h"          /* ADC_SAMPLES, adc_buffer[][ADC_CHANNELS] */

#define TIMER_HZ 25000000u      /* MPS2 APB timer clock (the emulated board's reference) */
#define RATE_HZ 10000u          /* 1/Ts */

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

/* The controller's memory: the state (written only by the ISR) and the parameters. */
static pteso_ptsmc_sim_a_f32_state ctrl_state;
static pteso_ptsmc_sim_a_f32_params ctrl_params;

static float dac_out[ADC_SAMPLES];       /* the command applied at each sample */
static volatile uint32_t sample;         /* samples done; read by main */
static volatile uint32_t bad_status;     /* samples whose status was not OK */
static volatile uint32_t late;           /* interrupts that found the previous one's flag pending */

void SysTick_Handler(void)
{
    const uint32_t k = sample;
    const uint32_t entry = SYST_CSR;     /* reading clears COUNTFLAG, set by the wrap that got us here */
    pteso_ptsmc_sim_a_f32_input in;
    pteso_ptsmc_sim_a_f32_output out;
    if (k >= ADC_SAMPLES) {
        return;
    }
    in.y = adc_buffer[k][0];
    in.v = adc_buffer[k][1];
    in.xd = adc_buffer[k][2];
    in.xd_dot = adc_buffer[k][3];
    in.xd_ddot = adc_buffer[k][4];
    if (pteso_ptsmc_sim_a_f32_step(&ctrl_state, &ctrl_params, &in, &out) != PTESO_PTSMC_SIM_A_F32_OK) {
        bad_status = bad_status + 1u;
    }
    dac_out[k] = out.u;
    (void)entry;
    if ((SYST_CSR & 0x10000u) != 0u) {   /* COUNTFLAG set again: the next period ended during the ISR */
        late = late + 1u;
    }
    sample = k + 1u;
}

/* SysTick's clock, measured against the APB timer.  On a real board it is the core clock
 * (SystemCoreClock); QEMU's mps2-an386 model counts it at its own rate, so measure it. */
static uint32_t systick_hz(void)
{
    uint32_t t0, c0, c1;
    SYST_RVR = 0x00FFFFFFu;
    SYST_CVR = 0u;
    SYST_CSR = 5u;                       /* processor clock, no interrupt, enable */
    while (SYST_CVR == 0u) {             /* the first count loads the reload value */
    }
    t0 = pil_timer_now();
    c0 = SYST_CVR;
    while (t0 - pil_timer_now() < TIMER_HZ / 1000u) {   /* 1 ms */
    }
    c1 = SYST_CVR;
    SYST_CSR = 0u;
    return ((c0 - c1) & 0x00FFFFFFu) * 1000u;
}

int main(void)
{
    uint32_t t0, t1, hz, report[5];
    int fo;
    ctrl_params = pteso_ptsmc_sim_a_f32_default_params;
    pteso_ptsmc_sim_a_f32_init(&ctrl_state, &ctrl_params);
    pil_timer_start();
    hz = systick_hz();
    t0 = pil_timer_now();
    SYST_RVR = (hz + RATE_HZ / 2u) / RATE_HZ - 1u;
    SYST_CVR = 0u;
    SYST_CSR = 7u;                       /* processor clock, interrupt, enable */
    while (sample < ADC_SAMPLES) {
        /* On a board: __WFI() here.  Under QEMU 7.2 with -icount, waking from WFI delivers only
           every other SysTick interrupt (measured: 2.0 s of emulated time for 10,000), so the
           emulated run polls. */
        __asm__ volatile("nop");
    }
    SYST_CSR = 0u;
    t1 = pil_timer_now();
    report[0] = sample;
    report[1] = bad_status;
    report[2] = late;
    report[3] = t0 - t1;                 /* emulated time of the run, in 25 MHz timer ticks */
    report[4] = hz;
    fo = pil_open("example_out.bin", 5);
    if (fo < 0 || pil_write(fo, report, sizeof report) != 0 || pil_write(fo, dac_out, sizeof dac_out) != 0) {
        return 1;
    }
    pil_close(fo);
    return 0;
}
