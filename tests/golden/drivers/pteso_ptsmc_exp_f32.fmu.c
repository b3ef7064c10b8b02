/* FMI 2.0 co-simulation wrapper of pteso_ptsmc_exp_f32, written by pt_codegen.fmu.wrapper.
 *
 * One translation unit: the generated step is included below, after the pragmas that turn
 * floating-point contraction off (a*b + c is never fused into an FMA), so any build of this file
 * -- pt-codegen's, FMPy's CMake rebuild, sources/CMakeLists.txt or a tool's own -- gives the
 * reference's bits without a flag.  Build with -ffp-contract=off all the same.
 *
 * The FMI 2.0 co-simulation state machine is enforced: a call in a state where FMI 2.0 does not
 * allow it, exitInitializationMode with parameters out of range, and a doStep whose step is not
 * finite, not positive, not a whole number of samples or more than 10000000 samples return
 * fmi2Error, and the reason goes to the logger callback. */
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize ("fp-contract=off") /* gcc ignores the standard pragma */
/* contraction is off in this translation unit (the pragma above): the step's refusal of gcc's
 * GNU-mode contraction on an FMA target does not apply here */
#define PT_CODEGEN_FP_CONTRACT_OFF 1
#else
#pragma STDC FP_CONTRACT OFF
#endif
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
#include "pteso_ptsmc_exp_f32.c"

/* Where an instance is in the FMI 2.0 co-simulation state machine. */
enum { INSTANTIATED = 1, INIT_MODE = 2, STEPPING = 4, TERMINATED = 8, FAILED = 16 };

typedef struct {
    pteso_ptsmc_exp_f32_state st, next;
    pteso_ptsmc_exp_f32_params p;
    pteso_ptsmc_exp_f32_input in;
    pteso_ptsmc_exp_f32_output out;
    int status, dirty, mode;
    fmi2Real time;
    fmi2CallbackFunctions cb;
    char name[64];
} Component;

static const double TS = 0.0001;
/* Most samples one fmi2DoStep computes (10000000: 1000 s). */
static const double MAX_SAMPLES = 10000000.0;

/* The logger's message is its format too (a master in another language, FMPy among them, cannot
 * apply printf arguments): one formatted line, with no '%' left in it. */
static void log_line(const fmi2CallbackFunctions *cb, fmi2String instance, const char *call, const char *why)
{
    char line[320];
    size_t i;
    if (cb == NULL || cb->logger == NULL) {
        return;
    }
    (void)snprintf(line, sizeof line, "%s: %s", call, why);
    for (i = 0; line[i] != '\0'; ++i) {
        if (line[i] == '%') {
            line[i] = '?';
        }
    }
    cb->logger(cb->componentEnvironment, instance, fmi2Error, "logStatusError", line);
}

/* Log ``why`` through the environment's logger (always: a refusal must reach the user). */
static fmi2Status refuse(Component *k, const char *call, const char *why)
{
    if (k != NULL) {
        log_line(&k->cb, k->name, call, why);
    }
    return fmi2Error;
}

/* fmi2OK when ``c`` is an instance in one of the ``allowed`` modes, else refused and logged. */
static fmi2Status allowed(Component *k, int modes, const char *call)
{
    static const char *const names[] = {"instantiated", "initialization mode", "stepping", "terminated", "error"};
    char why[160];
    int i = 0;
    if (k == NULL) {
        return fmi2Error;
    }
    if ((k->mode & modes) != 0) {
        return fmi2OK;
    }
    while (i < 4 && (k->mode >> i) > 1) {
        ++i;
    }
    (void)snprintf(why, sizeof why, "not allowed in state '%s' (FMI 2.0 co-simulation state machine)", names[i]);
    return refuse(k, call, why);
}

static void evaluate(Component *c)
{
    if (c->dirty) {
        c->next = c->st;
        c->status = pteso_ptsmc_exp_f32_step(&c->next, &c->p, &c->in, &c->out);
        c->dirty = 0;
    }
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[])
{
    (void)on; (void)n; (void)cat;
    return allowed((Component *)c, INSTANTIATED | INIT_MODE | STEPPING | TERMINATED | FAILED, "fmi2SetDebugLogging");
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Component *c;
    (void)location; (void)visible; (void)loggingOn;
    if (fmuType != fmi2CoSimulation || guid == NULL || strcmp(guid, "{1aed6800-250e-d8de-5ef1-2c0e2659aa5c}") != 0) {
        log_line(functions, instanceName, "fmi2Instantiate", fmuType != fmi2CoSimulation
                 ? "only co-simulation is supported" : "the GUID is not this FMU's");
        return NULL;
    }
    c = (Component *)calloc(1, sizeof *c);
    if (c == NULL) {
        return NULL;
    }
    if (functions != NULL) {
        c->cb = *functions;
    }
    if (instanceName != NULL) {
        (void)snprintf(c->name, sizeof c->name, "%s", instanceName);
    }
    c->p = pteso_ptsmc_exp_f32_default_params;
    (void)pteso_ptsmc_exp_f32_init(&c->st, &c->p);
    c->dirty = 1;
    c->mode = INSTANTIATED;
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDefined, fmi2Real stop)
{
    Component *k = (Component *)c;
    (void)tolDefined; (void)tol;
    if (allowed(k, INSTANTIATED, "fmi2SetupExperiment") != fmi2OK) {
        return fmi2Error;
    }
    if (!isfinite(start) || (stopDefined && !(isfinite(stop) && stop >= start))) {
        return refuse(k, "fmi2SetupExperiment", "the start time must be finite, and the stop time finite and >= start");
    }
    k->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Component *k = (Component *)c;
    if (allowed(k, INSTANTIATED, "fmi2EnterInitializationMode") != fmi2OK) {
        return fmi2Error;
    }
    k->mode = INIT_MODE;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Component *k = (Component *)c;
    if (allowed(k, INIT_MODE, "fmi2ExitInitializationMode") != fmi2OK) {
        return fmi2Error;
    }
    if (pteso_ptsmc_exp_f32_check_params(&k->p) != 0) {
        k->mode = FAILED;
        return refuse(k, "fmi2ExitInitializationMode", "a parameter is out of its range (see the header's "
                      "parameter rules; pteso_ptsmc_exp_f32_check_params returned 3): fix it and call fmi2Reset");
    }
    (void)pteso_ptsmc_exp_f32_init(&k->st, &k->p); /* the initial estimate of the parameters as set */
    k->dirty = 1;
    k->mode = STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    Component *k = (Component *)c;
    if (allowed(k, STEPPING | FAILED, "fmi2Terminate") != fmi2OK) {
        return fmi2Error;
    }
    k->mode = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Component *k = (Component *)c;
    if (allowed(k, INSTANTIATED | INIT_MODE | STEPPING | TERMINATED | FAILED, "fmi2Reset") != fmi2OK) {
        return fmi2Error;
    }
    k->p = pteso_ptsmc_exp_f32_default_params;
    (void)pteso_ptsmc_exp_f32_init(&k->st, &k->p);
    k->dirty = 1;
    k->time = 0.0;
    k->mode = INSTANTIATED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    size_t i;
    Component *k = (Component *)c;
    if (allowed(k, INIT_MODE | STEPPING | TERMINATED | FAILED, "fmi2GetReal") != fmi2OK) {
        return fmi2Error;
    }
    evaluate(k);
    for (i = 0; i < nvr; ++i) {
        switch (vr[i]) {
        case 0u: value[i] = (fmi2Real)k->in.y; break;
        case 1u: value[i] = (fmi2Real)k->in.xd; break;
        case 2u: value[i] = (fmi2Real)k->in.xd_dot; break;
        case 3u: value[i] = (fmi2Real)k->in.xd_ddot; break;
        case 4u: value[i] = (fmi2Real)k->out.u; break;
        case 5u: value[i] = (fmi2Real)k->out.u_raw; break;
        case 6u: value[i] = (fmi2Real)k->out.xhat1; break;
        case 7u: value[i] = (fmi2Real)k->out.xhat2; break;
        case 8u: value[i] = (fmi2Real)k->out.dhat; break;
        case 9u: value[i] = (fmi2Real)k->out.s; break;
        case 10u: value[i] = (fmi2Real)k->out.e1; break;
        case 11u: value[i] = (fmi2Real)k->out.rho; break;
        case 12u: value[i] = (fmi2Real)k->p.rho0; break;
        case 13u: value[i] = (fmi2Real)k->p.mu1; break;
        case 14u: value[i] = (fmi2Real)k->p.T1; break;
        case 15u: value[i] = (fmi2Real)k->p.xh1_0; break;
        case 16u: value[i] = (fmi2Real)k->p.xh2_0; break;
        case 17u: value[i] = (fmi2Real)k->p.dhat_0; break;
        case 18u: value[i] = (fmi2Real)k->p.c1; break;
        case 19u: value[i] = (fmi2Real)k->p.c2; break;
        case 20u: value[i] = (fmi2Real)k->p.k0; break;
        case 21u: value[i] = (fmi2Real)k->p.k1; break;
        case 22u: value[i] = (fmi2Real)k->p.k2; break;
        case 23u: value[i] = (fmi2Real)k->p.mu2; break;
        case 24u: value[i] = (fmi2Real)k->p.T2; break;
        case 25u: value[i] = (fmi2Real)k->p.u_min; break;
        case 26u: value[i] = (fmi2Real)k->p.u_max; break;
        case 27u: value[i] = (fmi2Real)k->p.y_abs_max; break;
        case 28u: value[i] = (fmi2Real)k->p.v_abs_max; break;
        case 29u: value[i] = (fmi2Real)k->p.a_abs_max; break;
        default: return refuse(k, "fmi2GetReal", "unknown value reference");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    size_t i;
    Component *k = (Component *)c;
    if (allowed(k, INSTANTIATED | INIT_MODE | STEPPING, "fmi2SetReal") != fmi2OK) {
        return fmi2Error;
    }
    for (i = 0; i < nvr; ++i) {
        switch (vr[i]) {
        case 0u: k->in.y = (float)value[i]; break;
        case 1u: k->in.xd = (float)value[i]; break;
        case 2u: k->in.xd_dot = (float)value[i]; break;
        case 3u: k->in.xd_ddot = (float)value[i]; break;
        case 12u: k->p.rho0 = (float)value[i]; break;
        case 13u: k->p.mu1 = (float)value[i]; break;
        case 14u: k->p.T1 = (float)value[i]; break;
        case 15u: k->p.xh1_0 = (float)value[i]; break;
        case 16u: k->p.xh2_0 = (float)value[i]; break;
        case 17u: k->p.dhat_0 = (float)value[i]; break;
        case 18u: k->p.c1 = (float)value[i]; break;
        case 19u: k->p.c2 = (float)value[i]; break;
        case 20u: k->p.k0 = (float)value[i]; break;
        case 21u: k->p.k1 = (float)value[i]; break;
        case 22u: k->p.k2 = (float)value[i]; break;
        case 23u: k->p.mu2 = (float)value[i]; break;
        case 24u: k->p.T2 = (float)value[i]; break;
        case 25u: k->p.u_min = (float)value[i]; break;
        case 26u: k->p.u_max = (float)value[i]; break;
        case 27u: k->p.y_abs_max = (float)value[i]; break;
        case 28u: k->p.v_abs_max = (float)value[i]; break;
        case 29u: k->p.a_abs_max = (float)value[i]; break;
        default: return refuse(k, "fmi2SetReal", "unknown value reference, or an output");
        }
    }
    k->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    size_t i;
    Component *k = (Component *)c;
    if (allowed(k, INIT_MODE | STEPPING | TERMINATED | FAILED, "fmi2GetInteger") != fmi2OK) {
        return fmi2Error;
    }
    evaluate(k);
    for (i = 0; i < nvr; ++i) {
        if (vr[i] != 0u) {
            return refuse(k, "fmi2GetInteger", "unknown value reference");
        }
        value[i] = k->status;
    }
    return fmi2OK;
}

/* No Integer inputs, no Booleans or Strings: an empty request is fine, anything else refused. */
#define NO_VARIABLES(call) \
    do { (void)vr; (void)value; return nvr == 0 ? fmi2OK : refuse((Component *)c, call, "no such variable"); } while (0)
/* Optional FMI 2.0 capabilities this FMU does not declare (modelDescription.xml): refused. */
#define UNSUPPORTED(call) return refuse((Component *)c, call, "not supported by this FMU")

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{ NO_VARIABLES("fmi2SetInteger"); }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{ NO_VARIABLES("fmi2GetBoolean"); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{ NO_VARIABLES("fmi2SetBoolean"); }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{ NO_VARIABLES("fmi2GetString"); }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{ NO_VARIABLES("fmi2SetString"); }

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; UNSUPPORTED("fmi2GetFMUstate"); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)s; UNSUPPORTED("fmi2SetFMUstate"); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; UNSUPPORTED("fmi2FreeFMUstate"); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n)
{ (void)s; (void)n; UNSUPPORTED("fmi2SerializedFMUstateSize"); }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
{ (void)s; (void)b; (void)n; UNSUPPORTED("fmi2SerializeFMUstate"); }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s)
{ (void)b; (void)n; (void)s; UNSUPPORTED("fmi2DeSerializeFMUstate"); }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
{ (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; UNSUPPORTED("fmi2GetDirectionalDerivative"); }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{ (void)vr; (void)nvr; (void)order; (void)value; UNSUPPORTED("fmi2SetRealInputDerivatives"); }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{ (void)vr; (void)nvr; (void)order; (void)value; UNSUPPORTED("fmi2GetRealOutputDerivatives"); }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{
    Component *k = (Component *)c;
    double n;
    long i, samples;
    (void)noSetPrior;
    if (allowed(k, STEPPING, "fmi2DoStep") != fmi2OK) {
        return fmi2Error;
    }
    if (!isfinite(t) || !isfinite(h) || !(h > 0.0)) {
        return refuse(k, "fmi2DoStep", "the communication point and step must be finite, the step positive");
    }
    if (fabs(t - k->time) > 0.5 * TS) {
        return refuse(k, "fmi2DoStep", "the communication point is not where the last step ended (the step's "
                      "clock is its sample count: it cannot jump)");
    }
    n = floor(h / TS + 0.5);
    if (n > MAX_SAMPLES) {
        return refuse(k, "fmi2DoStep", "the communication step is more than 10000000 samples; split it");
    }
    if (n < 1.0 || fabs(n * TS - h) > 1e-9 * h) {
        return refuse(k, "fmi2DoStep", "the communication step must be a whole number of samples of Ts = 0.0001 s");
    }
    samples = (long)n;
    for (i = 0; i < samples; ++i) {
        evaluate(k);
        k->st = k->next;
        k->dirty = 1;
        if (i + 1 < samples) {
            evaluate(k);
        }
    }
    k->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { UNSUPPORTED("fmi2CancelStep"); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v)
{
    Component *k = (Component *)c;
    if (allowed(k, STEPPING | TERMINATED | FAILED, "fmi2GetRealStatus") != fmi2OK) {
        return fmi2Error;
    }
    if (s != fmi2LastSuccessfulTime || v == NULL) {
        return refuse(k, "fmi2GetRealStatus", "only fmi2LastSuccessfulTime is provided");
    }
    *v = k->time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
