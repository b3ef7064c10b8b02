"""Compile a generated design's C and load it back with cffi.

The generated source is compiled on its own with the strict flags (so the warnings are the
generated code's, not cffi's glue); the cffi extension links that object.  Compilers that are
missing are reported with how to get them.
"""
from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cffi

STRICT_FLAGS = ["-std=c99", "-ffp-contract=off", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wconversion", "-Wshadow"]
SINGLE_FLAGS = ["-Wdouble-promotion", "-Wfloat-conversion"]
HOW_TO_GET = {
    "gcc": "apt-get install gcc (Debian) -- or run .ci/run, which installs it",
    "clang": "apt-get install clang (Debian) -- or run .ci/run, which installs it",
    "arm-none-eabi-gcc": "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi (Debian); make cross does it",
}


#: Set to a -fsanitize= list (e.g. ``address,undefined``) to build every cffi module with those
#: sanitizers (see :func:`sanitizer_flags`; gcc builds only).  ASan inside a Python process
#: needs the ASan runtime preloaded: ``make test-sanitize`` sets LD_PRELOAD and ASAN_OPTIONS.
SANITIZE_ENV = "PT_CODEGEN_SANITIZE"


class CompilerMissing(RuntimeError):
    pass


def sanitizer_flags(kinds: str | None = None) -> list[str]:
    """Compile/link flags for ``kinds`` (default: $PT_CODEGEN_SANITIZE); [] when unset.

    Any finding aborts (-fno-sanitize-recover=all), so a test run cannot pass over one.
    """
    kinds = os.environ.get(SANITIZE_ENV, "") if kinds is None else kinds
    if not kinds:
        return []
    if not all(k in ("address", "undefined", "float-divide-by-zero") for k in kinds.split(",")):
        raise ValueError(f"{SANITIZE_ENV}={kinds!r}: expected a list of address, undefined")
    return [f"-fsanitize={kinds}", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer", "-g"]


def find_compiler(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise CompilerMissing(f"{name} not found: {HOW_TO_GET.get(name, 'install it')}")
    return path


def load_manifest(gen_dir: Path) -> dict:
    return json.loads((Path(gen_dir) / "manifest.json").read_text(encoding="utf-8"))


def strict_flags(manifest: dict) -> list[str]:
    return STRICT_FLAGS + (SINGLE_FLAGS if manifest["precision"] == "float" else [])


def compile_object(gen_dir: Path, out: Path, compiler: str = "gcc", extra: list[str] | None = None) -> Path:
    """Compile the design's .c to an object file with the strict flags; raise on any warning."""
    m = load_manifest(gen_dir)
    cc = find_compiler(compiler)
    src = Path(gen_dir) / m["files"]["source"]
    cmd = [cc, *strict_flags(m), *(extra or ["-O2", "-fPIC"]), "-c", str(src), "-o", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0 or res.stderr.strip():
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr}")
    return out


def cdef(manifest: dict) -> str:
    """cffi declarations of the generated API, made from the manifest."""
    lines = []
    for kind in ("state", "params", "input", "output"):
        s = manifest["structs"][kind]
        fields = " ".join(f"{f['type']} {f['name']};" for f in s["fields"])
        lines.append(f"typedef struct {{ {fields} }} {s['type']};")
    st, pa, inp, out = (manifest["structs"][k]["type"] for k in ("state", "params", "input", "output"))
    lines.append(f"extern const {pa} {manifest['structs']['params']['default']};")
    lines.append(f"void {manifest['functions']['init']}({st} *st, const {pa} *p);")
    lines.append(f"int {manifest['functions']['step']}({st} *st, const {pa} *p, const {inp} *in, {out} *out);")
    return "\n".join(lines)


@dataclass
class CDesign:
    """A compiled design: ``ffi``, ``lib`` and the manifest."""

    ffi: object
    lib: object
    manifest: dict

    def new(self, kind: str):
        return self.ffi.new(self.manifest["structs"][kind]["type"] + " *")

    def default_params(self):
        p = self.new("params")
        p[0] = getattr(self.lib, self.manifest["structs"]["params"]["default"])
        return p

    def init(self, st, p) -> None:
        getattr(self.lib, self.manifest["functions"]["init"])(st, p)

    def step(self, st, p, inp, out) -> int:
        return getattr(self.lib, self.manifest["functions"]["step"])(st, p, inp, out)


def build(gen_dir: str | Path, compiler: str = "gcc", cflags: list[str] | None = None,
          workdir: str | Path | None = None) -> CDesign:
    """Compile ``gen_dir``'s C with ``compiler`` and ``cflags`` and load it through cffi."""
    gen_dir = Path(gen_dir).resolve()
    m = load_manifest(gen_dir)
    # Sanitized builds are gcc's only: the preloaded runtime is gcc's libasan, and clang does
    # not link its sanitizer runtimes into shared objects.
    sanitize = sanitizer_flags() if Path(compiler).name.startswith("gcc") else []
    flags = (cflags or ["-O2", "-fPIC"]) + sanitize
    text = (gen_dir / m["files"]["source"]).read_bytes() + (gen_dir / m["files"]["header"]).read_bytes()
    key = hashlib.sha256(text + compiler.encode() + " ".join(flags).encode()).hexdigest()[:12]
    modname = f"_ptc_{m['name']}_{key}"
    base = Path(workdir) if workdir else Path(tempfile.gettempdir()) / "pt_codegen_build"
    base.mkdir(parents=True, exist_ok=True)
    build_dir = base / modname
    build_dir.mkdir(exist_ok=True)
    existing = list(build_dir.glob(f"{modname}*.so"))
    if not existing:
        obj = compile_object(gen_dir, build_dir / (m["name"] + ".o"), compiler, flags)
        ffi = cffi.FFI()
        ffi.cdef(cdef(m))
        ffi.set_source(modname, f'#include "{m["files"]["header"]}"', include_dirs=[str(gen_dir)],
                       extra_objects=[str(obj)], extra_link_args=[f for f in flags if f.startswith("-fsanitize")])
        env_cc = os.environ.get("CC")
        os.environ["CC"] = find_compiler(compiler)
        try:
            ffi.compile(tmpdir=str(build_dir), verbose=False)
        finally:
            if env_cc is None:
                os.environ.pop("CC", None)
            else:
                os.environ["CC"] = env_cc
        existing = list(build_dir.glob(f"{modname}*.so"))
    spec = importlib.util.spec_from_file_location(modname, existing[0])
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    sys.modules[modname] = mod
    return CDesign(mod.ffi, mod.lib, m)


def load_reference(gen_dir: str | Path):
    """Import the generated Python reference of ``gen_dir`` as a module."""
    gen_dir = Path(gen_dir).resolve()
    m = load_manifest(gen_dir)
    path = gen_dir / m["files"]["python_reference"]
    key = hashlib.sha256(path.read_bytes()).hexdigest()[:12]
    name = f"_ptref_{m['name']}_{key}"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
