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


#: SI base-unit exponents and factor of the unit symbols the manifests use ("um/s^2" is read as
#: um * s^-2); a unit made of other symbols gets a Unit element without a BaseUnit.
_BASE = {"um": ({"m": 1}, 1e-6), "s": ({"s": 1}, 1.0), "V": ({"kg": 1, "m": 2, "s": -3, "A": -1}, 1.0), "1": ({}, 1.0)}
#: What each status code of the step means (the manifest's names, in words).
_STATUS_WORDS = {"ok": "ok", "bad_input": "bad input (safe output)", "bad_result": "bad result (safe output)",
                 "bad_params": "parameters out of range (safe output)", "bad_state": "invalid state (safe output)"}


def has_unit(unit: str) -> bool:
    """True for a physical unit (not "-" or empty: dimensionless)."""
    return unit not in ("", "-")


def base_unit(unit: str) -> str:
    """The ``<BaseUnit .../>`` of ``unit`` (SI exponents, factor), or "" when it is not made of
    the symbols of :data:`_BASE`."""
    exps: dict[str, int] = {}
    factor = 1.0
    for i, part in enumerate(unit.split("/")):
        sym, _, power = part.partition("^")
        if sym not in _BASE or not (power == "" or power.isdigit()):
            return ""
        n = (int(power) if power else 1) * (1 if i == 0 else -1)
        base, f = _BASE[sym]
        factor *= f ** n
        for k, e in base.items():
            exps[k] = exps.get(k, 0) + e * n
    attrs = "".join(f' {k}="{e}"' for k, e in sorted(exps.items()) if e)
    return f"<BaseUnit{attrs}" + (f' factor="{factor!r}"' if factor != 1.0 else "") + "/>"


def unit_definitions(vs: list[dict]) -> list[str]:
    """The ``<UnitDefinitions>`` lines: one Unit per distinct unit of ``vs``, sorted."""
    units = sorted({v["unit"] for v in vs if has_unit(v["unit"])})
    if not units:
        return []
    return (["  <UnitDefinitions>"] + [f'    <Unit name={quoteattr(u)}>{base_unit(u)}</Unit>' for u in units]
            + ["  </UnitDefinitions>"])


def status_description(m: dict) -> str:
    """Every status code of the step, in words (from the manifest's status table)."""
    return ", ".join(f"{code} {_STATUS_WORDS.get(name, name.replace('_', ' '))}"
                     for name, code in sorted(m["status"].items(), key=lambda kv: kv[1]))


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
             '    <SourceFiles><File name="fmu.c"/></SourceFiles>',
             '  </CoSimulation>']
    vs = variables(m)
    lines += unit_definitions(vs)
    lines += [f'  <DefaultExperiment startTime="0.0" stepSize="{m["Ts"]!r}"/>', "  <ModelVariables>"]
    for v in vs:
        desc = quoteattr(f"[{v['unit']}]")
        unit = f" unit={quoteattr(v['unit'])}" if has_unit(v["unit"]) else ""
        head = f'    <ScalarVariable name="{v["name"]}" valueReference="{v["vr"]}" causality="{v["causality"]}"'
        if v["kind"] == "input":
            lines.append(f'{head} variability="continuous" description={desc}><Real start="0.0"{unit}/></ScalarVariable>')
        elif v["kind"] == "output":
            lines.append(f'{head} variability="discrete" initial="calculated" description={desc}><Real{unit}/></ScalarVariable>')
        else:
            start = float(getattr(py.params, v["name"]))
            lines.append(f'{head} variability="tunable" description={desc}><Real start="{start!r}"{unit}/></ScalarVariable>')
    lines.append('    <ScalarVariable name="status" valueReference="0" causality="output" variability="discrete" '
                 f'initial="calculated" description={quoteattr("status of the step: " + status_description(m))}>'
                 '<Integer/></ScalarVariable>')
    lines.append("  </ModelVariables>")
    outs = [i + 1 for i, v in enumerate(vs) if v["kind"] == "output"] + [len(vs) + 1]
    ins = " ".join(str(i + 1) for i, v in enumerate(vs) if v["kind"] == "input")
    lines.append("  <ModelStructure>")
    lines.append("    <Outputs>" + "".join(f'<Unknown index="{i}" dependencies="{ins}"/>' for i in outs) + "</Outputs>")
    lines.append("    <InitialUnknowns>" + "".join(f'<Unknown index="{i}" dependencies="{ins}"/>' for i in outs) + "</InitialUnknowns>")
    lines.append("  </ModelStructure>")
    lines.append("</fmiModelDescription>")
    return "\n".join(lines) + "\n"
