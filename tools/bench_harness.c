/*
 * Benchmark driver: the pt-codegen step against CasADi's generated code of the same discrete
 * step, on one recorded input sequence, in one process.  scripts/bench.py writes
 * bench_config.h (names, trace, CasADi's initial state and parameter vector) and compiles
 * this file, the design's .c and CasADi's .c at the same optimisation level.
 *
 *   harness time REPEATS     median/min ns per step, per implementation and phase
 *   harness count IMPL PHASE one pass over the trace; run under callgrind with
 *                            --toggle-collect=phase_IMPL_PHASE to count that phase only
 *   harness check            max |u_gen - u_casadi| and max |u_gen| over the trace
 *
 * Phases: early = samples 0..TRACE_K1-1 (t < min(T1, T2): both Gammas vary, nothing is
 * cached), transient = samples 0..TRACE_K-1 (t < max(T1, T2)), steady = TRACE_K..TRACE_N-1.
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "bench_config.h" /* DESIGN_HEADER, D_*, TRACE_*, trace_in, trace_rows, ca_x0, ca_p */
#include DESIGN_HEADER
#include "casadi_step.h"

static D_STATE g_st;
static D_PARAMS g_p;
static D_OUTPUT g_out;
static double u_gen[TRACE_N];
static double u_ca[TRACE_N];

static casadi_real ca_x[2][CA_NX];
static casadi_real ca_out[CA_NO];
static int ca_cur;
static casadi_real ca_w[CA_NW > 0 ? CA_NW : 1];
static casadi_int ca_iw[CA_NIW > 0 ? CA_NIW : 1];

static void gen_reset(void)
{
    g_p = D_DEFAULT_PARAMS;
    D_INIT(&g_st, &g_p);
}

static void ca_reset(void)
{
    memcpy(ca_x[0], ca_x0, sizeof ca_x0);
    ca_cur = 0;
}

__attribute__((noinline)) static void gen_run(int k0, int k1)
{
    int k;
    for (k = k0; k < k1; ++k) {
        (void)D_STEP(&g_st, &g_p, &trace_in[k], &g_out);
        u_gen[k] = g_out.u;
    }
}

__attribute__((noinline)) static void ca_run(int k0, int k1)
{
    const casadi_real *arg[3];
    casadi_real *res[2];
    int k;
    arg[1] = ca_p;
    res[0] = ca_out;
    for (k = k0; k < k1; ++k) {
        arg[0] = ca_x[ca_cur];
        arg[2] = trace_rows[k];
        res[1] = ca_x[1 - ca_cur];
        (void)casadi_step(arg, res, ca_iw, ca_w, 0);
        ca_cur = 1 - ca_cur;
        u_ca[k] = ca_out[CA_U_INDEX];
    }
}

/* One function per (implementation, phase): the names callgrind's --toggle-collect selects. */
__attribute__((noinline)) void phase_gen_early(void) { gen_run(0, TRACE_K1); }
__attribute__((noinline)) void phase_casadi_early(void) { ca_run(0, TRACE_K1); }
__attribute__((noinline)) void phase_gen_transient(void) { gen_run(0, TRACE_K); }
__attribute__((noinline)) void phase_gen_steady(void) { gen_run(TRACE_K, TRACE_N); }
__attribute__((noinline)) void phase_casadi_transient(void) { ca_run(0, TRACE_K); }
__attribute__((noinline)) void phase_casadi_steady(void) { ca_run(TRACE_K, TRACE_N); }

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static void report(const char *label, double *v, int n, int steps)
{
    qsort(v, (size_t)n, sizeof *v, cmp_double);
    if (steps > 0) {
        printf("%s median_ns %.3f min_ns %.3f\n", label, v[n / 2] / steps, v[0] / steps);
    } else {
        printf("%s median_ns nan min_ns nan\n", label); /* no sample in this phase */
    }
}

static int do_time(int repeats)
{
    double *t[6];
    int i, r;
    for (i = 0; i < 6; ++i) {
        t[i] = malloc(sizeof(double) * (size_t)repeats);
        if (!t[i]) return 1;
    }
    /* Warm up caches and branch predictors once; then alternate the implementations in each
     * repeat so that a change in machine load hits both alike. */
    gen_reset(); phase_gen_transient(); phase_gen_steady();
    ca_reset(); phase_casadi_transient(); phase_casadi_steady();
    for (r = 0; r < repeats; ++r) {
        double a, b, c;
        gen_reset();
        a = now_ns(); phase_gen_transient(); b = now_ns(); phase_gen_steady(); c = now_ns();
        t[0][r] = b - a; t[1][r] = c - b;
        ca_reset();
        a = now_ns(); phase_casadi_transient(); b = now_ns(); phase_casadi_steady(); c = now_ns();
        t[2][r] = b - a; t[3][r] = c - b;
        gen_reset();
        a = now_ns(); phase_gen_early(); b = now_ns();
        t[4][r] = b - a;
        ca_reset();
        a = now_ns(); phase_casadi_early(); b = now_ns();
        t[5][r] = b - a;
    }
    report("gen transient", t[0], repeats, TRACE_K);
    report("gen steady", t[1], repeats, TRACE_N - TRACE_K);
    report("casadi transient", t[2], repeats, TRACE_K);
    report("casadi steady", t[3], repeats, TRACE_N - TRACE_K);
    report("gen early", t[4], repeats, TRACE_K1);
    report("casadi early", t[5], repeats, TRACE_K1);
    for (i = 0; i < 6; ++i) free(t[i]);
    return 0;
}

static int do_count(const char *impl, const char *phase)
{
    int gen = strcmp(impl, "gen") == 0;
    int steady = strcmp(phase, "steady") == 0, early = strcmp(phase, "early") == 0;
    if (gen) {
        gen_reset();
        if (steady) { gen_run(0, TRACE_K); phase_gen_steady(); }
        else if (early) { phase_gen_early(); }
        else { phase_gen_transient(); }
    } else {
        ca_reset();
        if (steady) { ca_run(0, TRACE_K); phase_casadi_steady(); }
        else if (early) { phase_casadi_early(); }
        else { phase_casadi_transient(); }
    }
    printf("steps %d\n", steady ? TRACE_N - TRACE_K : (early ? TRACE_K1 : TRACE_K));
    return 0;
}

static int do_check(void)
{
    double diff = 0.0, scale = 0.0;
    int k;
    gen_reset(); gen_run(0, TRACE_N);
    ca_reset(); ca_run(0, TRACE_N);
    for (k = 0; k < TRACE_N; ++k) {
        double d = fabs(u_gen[k] - u_ca[k]);
        if (!(d <= diff)) diff = d; /* a NaN sticks */
        if (fabs(u_gen[k]) > scale) scale = fabs(u_gen[k]);
    }
    printf("max_abs_du %.17g max_abs_u %.17g\n", diff, scale);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc == 3 && strcmp(argv[1], "time") == 0) return do_time(atoi(argv[2]));
    if (argc == 4 && strcmp(argv[1], "count") == 0) return do_count(argv[2], argv[3]);
    if (argc == 2 && strcmp(argv[1], "check") == 0) return do_check();
    fprintf(stderr, "usage: %s time REPEATS | count gen|casadi transient|steady | check\n", argv[0]);
    return 2;
}
