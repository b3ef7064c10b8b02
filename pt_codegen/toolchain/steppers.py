"""One interface over the two generated implementations of a step: the C (through cffi) and
the Python reference.  ``step(inputs) -> (status, outputs)`` with plain dicts of floats."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

from pt_codegen.core.derivations import code_fingerprint, module_source
from pt_codegen.model.schemes import get_scheme
from pt_codegen.toolchain.build import build, load_manifest, load_reference, private_cache
from pt_codegen.design.design import Design
from pt_codegen.codegen.emit import generate


def generated_dir_for(design: Design, workdir: str | Path | None = None) -> Path:
    """Generate ``design`` into a cache folder keyed by its values, the generator's code and its
    scheme's source file (a user's scheme lives outside the package; one built in memory by its
    identity in this process)."""
    values = {k: list(v) if isinstance(v, tuple) else v for k, v in design.values.items()}
    scheme = get_scheme(design.scheme)
    blob = json.dumps({"s": design.scheme, "p": design.preset, "v": values, "code": code_fingerprint(),
                       "src": module_source(scheme) or f"memory:{id(scheme)}"}, sort_keys=True)
    key = hashlib.sha256(blob.encode()).hexdigest()[:16]
    base = Path(workdir) if workdir else private_cache("pt_codegen_designs") / key
    target = base / design.name
    if not (target / "manifest.json").is_file():
        generate(design, base)
    return target


class _Stepper:
    """What both implementations share: field names from the manifest, parameters and state
    read and written by name.  Subclasses set ``params``, ``st`` and implement ``reset`` and
    ``_call(inputs) -> (status, output struct)``."""

    def _fields(self, manifest: dict) -> None:
        self.m = manifest
        self.inputs = [f["name"] for f in manifest["structs"]["input"]["fields"]]
        self.outputs = [f["name"] for f in manifest["structs"]["output"]["fields"]]
        self.state_fields = [f["name"] for f in manifest["structs"]["state"]["fields"]]

    def set_param(self, name: str, value: float) -> None:
        setattr(self.params, name, value)

    def step(self, inputs: dict[str, float]) -> tuple[int, dict[str, float]]:
        status, out = self._call(inputs)
        return status, {n: getattr(out, n) for n in self.outputs}

    def state(self) -> dict[str, float]:
        return {n: getattr(self.st, n) for n in self.state_fields}

    def set_state(self, values: dict[str, float]) -> None:
        for n, v in values.items():
            setattr(self.st, n, v)


class CStepper(_Stepper):
    """The generated C, compiled and loaded with cffi."""

    def __init__(self, gen_dir: Path, compiler: str = "gcc", cflags: list[str] | None = None) -> None:
        self.c = build(gen_dir, compiler, cflags)
        self._fields(self.c.manifest)
        self.params = self.c.default_params()
        self.st = self.c.new("state")
        self._in = self.c.new("input")
        self._out = self.c.new("output")
        self.reset()

    def reset(self) -> None:
        self.c.init(self.st, self.params)

    def _call(self, inputs: dict[str, float]):
        for n in self.inputs:
            setattr(self._in, n, inputs[n])
        return self.c.step(self.st, self.params, self._in, self._out), self._out


class PyStepper(_Stepper):
    """The generated Python reference."""

    def __init__(self, gen_dir: Path) -> None:
        self.mod = load_reference(gen_dir)
        self._fields(load_manifest(gen_dir))
        self.params = self.mod.Params()
        self.st = self.mod.State()
        self._out = self.mod.Output()
        self.reset()

    def reset(self) -> None:
        self.mod.init(self.st, self.params)

    def _call(self, inputs: dict[str, float]):
        inp = self.mod.Input(**{n: inputs[n] for n in self.inputs})
        return self.mod.step(self.st, self.params, inp, self._out), self._out


def make_stepper(design: Design, backend: str = "c", gen_dir: Path | None = None) -> "CStepper | PyStepper":
    """The generated step of ``design`` (generated into a cache unless ``gen_dir`` is given)."""
    gen_dir = gen_dir or generated_dir_for(design)
    return CStepper(gen_dir) if backend == "c" else PyStepper(gen_dir)
