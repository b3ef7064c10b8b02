"""The C of the FMU: the FMI 2.0 co-simulation API around the generated step.

The generated step is compiled as part of ``fmu.c`` (it includes the step's source after
turning floating-point contraction off), so every build of the FMU's sources gives the same bits.
``fmi2GetReal`` of an output evaluates the step at the current communication point (inputs set
since the last step) on a copy of the state; ``fmi2DoStep`` commits it and, for a communication
step of n samples, runs the remaining n - 1 with the inputs held.  Every fmi2Real is converted
to the step's real type once (float32 designs: rounded as the Python reference rounds its
inputs), so the FMU gives the reference's numbers.
"""
from __future__ import annotations


from pt_codegen.core.templates import render_template, templates_dir
from pt_codegen.toolchain.harness import c_api
from pt_codegen.fmu.model import guid, variables

TEMPLATES = templates_dir("fmu")
#: Most samples one ``fmi2DoStep`` computes (a longer communication step is refused and logged:
#: a master asking for 1e20 s wants something else, and the loop must end).  10 million samples
#: are 1000 s at 10 kHz and take about a second.
MAX_SAMPLES = 10_000_000
_MEMBER = {"input": "k->in", "output": "k->out", "params": "k->p"}


def source(m: dict) -> str:
    """C source of the FMU (templates/wrapper.c.j2): one case per variable of
    :func:`pt_codegen.fmu.model.variables` in fmi2GetReal, and in fmi2SetReal but for outputs."""
    cases = [{"vr": v["vr"], "member": f"{_MEMBER[v['kind']]}.{v['name']}", "settable": v["kind"] != "output"}
             for v in variables(m)]
    return render_template(TEMPLATES, "wrapper.c.j2", **c_api(m), name=m["name"], ts=repr(m["Ts"]), guid=guid(m),
                           variables=cases, source=m["files"]["source"], check_params=m["functions"]["check_params"],
                           max_samples=MAX_SAMPLES, max_seconds=f"{MAX_SAMPLES * m['Ts']:g}")
