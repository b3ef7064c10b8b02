"""The C of the FMU: the FMI 2.0 co-simulation API around the generated step.

``fmi2GetReal`` of an output evaluates the step at the current communication point (inputs set
since the last step) on a copy of the state; ``fmi2DoStep`` commits it and, for a communication
step of n samples, runs the remaining n - 1 with the inputs held.  Every fmi2Real is converted
to the step's real type once (float32 designs: rounded as the Python reference rounds its
inputs), so the FMU gives the reference's numbers.
"""
from __future__ import annotations

from pt_codegen.fmu.model import variables


def source(m: dict) -> str:
    s = m["structs"]
    name = m["name"]
    real = "float" if m["precision"] == "float" else "double"
    vs = variables(m)
    get_cases, set_cases = [], []
    for v in vs:
        member = {"input": "c->in", "output": "c->out", "params": "c->p"}[v["kind"]] + "." + v["name"]
        get_cases.append(f"        case {v['vr']}u: value[i] = (fmi2Real){member}; break;")
        if v["kind"] != "output":
            set_cases.append(f"        case {v['vr']}u: {member} = ({real})value[i]; break;")
    get_cases, set_cases = "\n".join(get_cases), "\n".join(set_cases)
    return f"""/* FMI 2.0 co-simulation wrapper of {name}, written by pt_codegen.fmu.wrapper. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
#include "{m['files']['header']}"

typedef struct {{
    {s['state']['type']} st, next;
    {s['params']['type']} p;
    {s['input']['type']} in;
    {s['output']['type']} out;
    int status, dirty, initialized;
    fmi2Real time;
    fmi2CallbackFunctions cb;
    fmi2String name;
}} Component;

static const double TS = {m['Ts']!r};

static void evaluate(Component *c)
{{
    if (c->dirty) {{
        c->next = c->st;
        c->status = {m['functions']['step']}(&c->next, &c->p, &c->in, &c->out);
        c->dirty = 0;
    }}
}}

const char *fmi2GetTypesPlatform(void) {{ return fmi2TypesPlatform; }}
const char *fmi2GetVersion(void) {{ return fmi2Version; }}
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {{ (void)c; (void)on; (void)n; (void)cat; return fmi2OK; }}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean loggingOn)
{{
    Component *c;
    (void)location; (void)visible; (void)loggingOn;
    if (fmuType != fmi2CoSimulation || guid == NULL || strcmp(guid, "{_guid(m)}") != 0) {{
        return NULL;
    }}
    c = (Component *)calloc(1, sizeof *c);
    if (c == NULL) {{
        return NULL;
    }}
    if (functions != NULL) {{
        c->cb = *functions;
    }}
    c->name = instanceName;
    c->p = {s['params']['default']};
    {m['functions']['init']}(&c->st, &c->p);
    c->dirty = 1;
    return c;
}}

void fmi2FreeInstance(fmi2Component c) {{ free(c); }}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop)
{{
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    ((Component *)c)->time = start;
    return fmi2OK;
}}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {{ (void)c; return fmi2OK; }}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{{
    Component *k = (Component *)c;
    {m['functions']['init']}(&k->st, &k->p); /* the initial estimate of the parameters as set */
    k->dirty = 1;
    k->initialized = 1;
    return fmi2OK;
}}

fmi2Status fmi2Terminate(fmi2Component c) {{ (void)c; return fmi2OK; }}

fmi2Status fmi2Reset(fmi2Component c)
{{
    Component *k = (Component *)c;
    k->p = {s['params']['default']};
    {m['functions']['init']}(&k->st, &k->p);
    k->dirty = 1;
    k->time = 0.0;
    return fmi2OK;
}}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{{
    size_t i;
    evaluate((Component *)c);
    for (i = 0; i < nvr; ++i) {{
        Component *k = (Component *)c;
        (void)k;
        switch (vr[i]) {{
{get_cases.replace('c->', 'k->')}
        default: return fmi2Error;
        }}
    }}
    return fmi2OK;
}}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{{
    size_t i;
    Component *k = (Component *)c;
    for (i = 0; i < nvr; ++i) {{
        switch (vr[i]) {{
{set_cases.replace('c->', 'k->')}
        default: return fmi2Error;
        }}
    }}
    k->dirty = 1;
    return fmi2OK;
}}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{{
    size_t i;
    evaluate((Component *)c);
    for (i = 0; i < nvr; ++i) {{
        if (vr[i] != 0u) {{
            return fmi2Error;
        }}
        value[i] = ((Component *)c)->status;
    }}
    return fmi2OK;
}}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {{ (void)c; (void)vr; (void)value; return nvr == 0 ? fmi2OK : fmi2Error; }}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {{ (void)c; (void)vr; (void)value; return nvr == 0 ? fmi2OK : fmi2Error; }}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {{ (void)c; (void)vr; (void)value; return nvr == 0 ? fmi2OK : fmi2Error; }}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {{ (void)c; (void)vr; (void)value; return nvr == 0 ? fmi2OK : fmi2Error; }}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {{ (void)c; (void)vr; (void)value; return nvr == 0 ? fmi2OK : fmi2Error; }}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {{ (void)c; (void)s; return fmi2Error; }}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {{ (void)c; (void)s; return fmi2Error; }}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {{ (void)c; (void)s; return fmi2Error; }}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {{ (void)c; (void)s; (void)n; return fmi2Error; }}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {{ (void)c; (void)s; (void)b; (void)n; return fmi2Error; }}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {{ (void)c; (void)b; (void)n; (void)s; return fmi2Error; }}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {{ (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; return fmi2Error; }}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], const fmi2Real value[])
{{ (void)c; (void)vr; (void)nvr; (void)order; (void)value; return fmi2Error; }}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], fmi2Real value[])
{{ (void)c; (void)vr; (void)nvr; (void)order; (void)value; return fmi2Error; }}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{{
    Component *k = (Component *)c;
    const double n = floor(h / TS + 0.5);
    long i;
    (void)noSetPrior;
    if (n < 1.0 || fabs(n * TS - h) > 1e-9 * h) {{
        return fmi2Error; /* the communication step must be a whole number of samples */
    }}
    for (i = 0; i < (long)n; ++i) {{
        evaluate(k);
        k->st = k->next;
        k->dirty = 1;
        if (i + 1 < (long)n) {{
            evaluate(k);
        }}
    }}
    k->time = t + h;
    return fmi2OK;
}}

fmi2Status fmi2CancelStep(fmi2Component c) {{ (void)c; return fmi2Error; }}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {{ (void)c; (void)s; (void)v; return fmi2Discard; }}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {{ (void)s; *v = ((Component *)c)->time; return fmi2OK; }}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) {{ (void)c; (void)s; (void)v; return fmi2Discard; }}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {{ (void)c; (void)s; (void)v; return fmi2Discard; }}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) {{ (void)c; (void)s; (void)v; return fmi2Discard; }}
"""


def _guid(m: dict) -> str:
    from pt_codegen.fmu.model import guid
    return guid(m)
