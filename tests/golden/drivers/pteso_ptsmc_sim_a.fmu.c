/* FMI 2.0 co-simulation wrapper of pteso_ptsmc_sim_a, written by pt_codegen.fmu.wrapper. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
#include "pteso_ptsmc_sim_a.h"

typedef struct {
    pteso_ptsmc_sim_a_state st, next;
    pteso_ptsmc_sim_a_params p;
    pteso_ptsmc_sim_a_input in;
    pteso_ptsmc_sim_a_output out;
    int status, dirty, initialized;
    fmi2Real time;
    fmi2CallbackFunctions cb;
    fmi2String name;
} Component;

static const double TS = 0.0001;

static void evaluate(Component *c)
{
    if (c->dirty) {
        c->next = c->st;
        c->status = pteso_ptsmc_sim_a_step(&c->next, &c->p, &c->in, &c->out);
        c->dirty = 0;
    }
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { (void)c; (void)on; (void)n; (void)cat; return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Component *c;
    (void)location; (void)visible; (void)loggingOn;
    if (fmuType != fmi2CoSimulation || guid == NULL || strcmp(guid, "{4a56d3e9-0679-711d-a491-d84aa2fb6af9}") != 0) {
        return NULL;
    }
    c = (Component *)calloc(1, sizeof *c);
    if (c == NULL) {
        return NULL;
    }
    if (functions != NULL) {
        c->cb = *functions;
    }
    c->name = instanceName;
    c->p = pteso_ptsmc_sim_a_default_params;
    pteso_ptsmc_sim_a_init(&c->st, &c->p);
    c->dirty = 1;
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop)
{
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    ((Component *)c)->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Component *k = (Component *)c;
    pteso_ptsmc_sim_a_init(&k->st, &k->p); /* the initial estimate of the parameters as set */
    k->dirty = 1;
    k->initialized = 1;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c)
{
    Component *k = (Component *)c;
    k->p = pteso_ptsmc_sim_a_default_params;
    pteso_ptsmc_sim_a_init(&k->st, &k->p);
    k->dirty = 1;
    k->time = 0.0;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    size_t i;
    evaluate((Component *)c);
    for (i = 0; i < nvr; ++i) {
        Component *k = (Component *)c;
        (void)k;
        switch (vr[i]) {
        case 0u: value[i] = (fmi2Real)k->in.y; break;
        case 1u: value[i] = (fmi2Real)k->in.v; break;
        case 2u: value[i] = (fmi2Real)k->in.xd; break;
        case 3u: value[i] = (fmi2Real)k->in.xd_dot; break;
        case 4u: value[i] = (fmi2Real)k->in.xd_ddot; break;
        case 5u: value[i] = (fmi2Real)k->out.u; break;
        case 6u: value[i] = (fmi2Real)k->out.u_raw; break;
        case 7u: value[i] = (fmi2Real)k->out.xhat1; break;
        case 8u: value[i] = (fmi2Real)k->out.xhat2; break;
        case 9u: value[i] = (fmi2Real)k->out.dhat; break;
        case 10u: value[i] = (fmi2Real)k->out.s; break;
        case 11u: value[i] = (fmi2Real)k->out.e1; break;
        case 12u: value[i] = (fmi2Real)k->out.rho; break;
        case 13u: value[i] = (fmi2Real)k->p.rho0; break;
        case 14u: value[i] = (fmi2Real)k->p.mu1; break;
        case 15u: value[i] = (fmi2Real)k->p.T1; break;
        case 16u: value[i] = (fmi2Real)k->p.xh1_0; break;
        case 17u: value[i] = (fmi2Real)k->p.xh2_0; break;
        case 18u: value[i] = (fmi2Real)k->p.dhat_0; break;
        case 19u: value[i] = (fmi2Real)k->p.c1; break;
        case 20u: value[i] = (fmi2Real)k->p.c2; break;
        case 21u: value[i] = (fmi2Real)k->p.k0; break;
        case 22u: value[i] = (fmi2Real)k->p.k1; break;
        case 23u: value[i] = (fmi2Real)k->p.k2; break;
        case 24u: value[i] = (fmi2Real)k->p.mu2; break;
        case 25u: value[i] = (fmi2Real)k->p.T2; break;
        case 26u: value[i] = (fmi2Real)k->p.y_abs_max; break;
        case 27u: value[i] = (fmi2Real)k->p.v_abs_max; break;
        case 28u: value[i] = (fmi2Real)k->p.a_abs_max; break;
        default: return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    size_t i;
    Component *k = (Component *)c;
    for (i = 0; i < nvr; ++i) {
        switch (vr[i]) {
        case 0u: k->in.y = (double)value[i]; break;
        case 1u: k->in.v = (double)value[i]; break;
        case 2u: k->in.xd = (double)value[i]; break;
        case 3u: k->in.xd_dot = (double)value[i]; break;
        case 4u: k->in.xd_ddot = (double)value[i]; break;
        case 13u: k->p.rho0 = (double)value[i]; break;
        case 14u: k->p.mu1 = (double)value[i]; break;
        case 15u: k->p.T1 = (double)value[i]; break;
        case 16u: k->p.xh1_0 = (double)value[i]; break;
        case 17u: k->p.xh2_0 = (double)value[i]; break;
        case 18u: k->p.dhat_0 = (double)value[i]; break;
        case 19u: k->p.c1 = (double)value[i]; break;
        case 20u: k->p.c2 = (double)value[i]; break;
        case 21u: k->p.k0 = (double)value[i]; break;
        case 22u: k->p.k1 = (double)value[i]; break;
        case 23u: k->p.k2 = (double)value[i]; break;
        case 24u: k->p.mu2 = (double)value[i]; break;
        case 25u: k->p.T2 = (double)value[i]; break;
        case 26u: k->p.y_abs_max = (double)value[i]; break;
        case 27u: k->p.v_abs_max = (double)value[i]; break;
        case 28u: k->p.a_abs_max = (double)value[i]; break;
        default: return fmi2Error;
        }
    }
    k->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    size_t i;
    evaluate((Component *)c);
    for (i = 0; i < nvr; ++i) {
        if (vr[i] != 0u) {
            return fmi2Error;
        }
        value[i] = ((Component *)c)->status;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) { (void)c; (void)vr; (void)value; return nvr == 0 ? fmi2OK : fmi2Error; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) { (void)c; (void)vr; (void)value; return nvr == 0 ? fmi2OK : fmi2Error; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) { (void)c; (void)vr; (void)value; return nvr == 0 ? fmi2OK : fmi2Error; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) { (void)c; (void)vr; (void)value; return nvr == 0 ? fmi2OK : fmi2Error; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) { (void)c; (void)vr; (void)value; return nvr == 0 ? fmi2OK : fmi2Error; }

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { (void)c; (void)s; (void)n; return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { (void)c; (void)s; (void)b; (void)n; return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { (void)c; (void)b; (void)n; (void)s; return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) { (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; return fmi2Error; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], const fmi2Real value[])
{ (void)c; (void)vr; (void)nvr; (void)order; (void)value; return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], fmi2Real value[])
{ (void)c; (void)vr; (void)nvr; (void)order; (void)value; return fmi2Error; }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{
    Component *k = (Component *)c;
    const double n = floor(h / TS + 0.5);
    long i;
    (void)noSetPrior;
    if (n < 1.0 || fabs(n * TS - h) > 1e-9 * h) {
        return fmi2Error; /* the communication step must be a whole number of samples */
    }
    for (i = 0; i < (long)n; ++i) {
        evaluate(k);
        k->st = k->next;
        k->dirty = 1;
        if (i + 1 < (long)n) {
            evaluate(k);
        }
    }
    k->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) { (void)s; *v = ((Component *)c)->time; return fmi2OK; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
