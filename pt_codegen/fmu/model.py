"""modelDescription.xml of the FMU: one variable per input, output and parameter of the manifest.

Value references: Reals numbered inputs, then outputs, then parameters (in manifest order);
the Integer 0 is the step's status.  Outputs depend on the inputs of the same communication
point (direct feedthrough): the step computes u(t_k) from y(t_k), and ``fmi2DoStep`` from t_k
to t_k + n*Ts commits the state (n samples, the inputs held).
"""
from __future__ import annotations

import hashlib
import json
from xml.sax.saxutils import quoteattr

from pt_codegen.toolchain.steppers import PyStepper


def variables(m: dict) -> list[dict]:
    s = m["structs"]
    out = []
    for kind, causality in (("input", "input"), ("output", "output"), ("params", "parameter")):
        for f in s[kind]["fields"]:
            out.append({"name": f["name"], "kind": kind, "causality": causality, "unit": f["unit"], "vr": len(out)})
    return out


def guid(m: dict) -> str:
    h = hashlib.sha256(json.dumps(m, sort_keys=True).encode()).hexdigest()
    return "{" + f"{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}" + "}"


def model_description(m: dict, gen_dir) -> str:
    py = PyStepper(gen_dir)
    about = quoteattr(f"pt-codegen step of {m['design']} (preset {m['preset']}), Ts = {m['Ts']} s, {m['precision']}")
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(m["name"])} guid="{guid(m)}" '
             f'description={about} '
             'generationTool="pt-codegen" variableNamingConvention="flat" numberOfEventIndicators="0">',
             f'  <CoSimulation modelIdentifier="{m["name"]}" canHandleVariableCommunicationStepSize="true" '
             'canNotUseMemoryManagementFunctions="true" canBeInstantiatedOnlyOncePerProcess="false">',
             f'    <SourceFiles><File name="fmu.c"/><File name="{m["files"]["source"]}"/></SourceFiles>',
             '  </CoSimulation>',
             f'  <DefaultExperiment startTime="0.0" stepSize="{m["Ts"]!r}"/>', "  <ModelVariables>"]
    vs = variables(m)
    for v in vs:
        desc = quoteattr(f"[{v['unit']}]")
        if v["kind"] == "input":
            lines.append(f'    <ScalarVariable name="{v["name"]}" valueReference="{v["vr"]}" causality="input" variability="continuous" description={desc}><Real start="0.0"/></ScalarVariable>')
        elif v["kind"] == "output":
            lines.append(f'    <ScalarVariable name="{v["name"]}" valueReference="{v["vr"]}" causality="output" variability="discrete" initial="calculated" description={desc}><Real/></ScalarVariable>')
        else:
            start = float(getattr(py.params, v["name"]))
            lines.append(f'    <ScalarVariable name="{v["name"]}" valueReference="{v["vr"]}" causality="parameter" variability="tunable" description={desc}><Real start="{start!r}"/></ScalarVariable>')
    lines.append('    <ScalarVariable name="status" valueReference="0" causality="output" variability="discrete" initial="calculated" '
                 'description="0 ok, 1 bad input, 2 bad result"><Integer/></ScalarVariable>')
    lines.append("  </ModelVariables>")
    outs = [i + 1 for i, v in enumerate(vs) if v["kind"] == "output"] + [len(vs) + 1]
    ins = " ".join(str(i + 1) for i, v in enumerate(vs) if v["kind"] == "input")
    lines.append("  <ModelStructure>")
    lines.append("    <Outputs>" + "".join(f'<Unknown index="{i}" dependencies="{ins}"/>' for i in outs) + "</Outputs>")
    lines.append("    <InitialUnknowns>" + "".join(f'<Unknown index="{i}" dependencies="{ins}"/>' for i in outs) + "</InitialUnknowns>")
    lines.append("  </ModelStructure>")
    lines.append("</fmiModelDescription>")
    return "\n".join(lines) + "\n"
