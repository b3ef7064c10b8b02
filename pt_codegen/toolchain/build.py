"""Compile a generated design's C and load it back with cffi.

The generated source is compiled on its own with the strict flags (so the warnings are the
generated code's, not cffi's glue); the cffi extension links that object.  Compilers that are
missing are reported with how to get them.

The extension is compiled here, with the chosen compiler named on its own command line: the
process's environment (``CC``) is never changed.  Built modules are cached under a private
per-user folder (:func:`private_cache`: mode 0700, owned by the user, checked before use), so no
other user of a shared ``/tmp`` can plant a shared object that this process would load.
"""
from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import io
import os
import shutil
import stat
import subprocess
import sys
import sysconfig
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cffi

from pt_codegen.backends.python import import_reference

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
    """The compiler asked for is not installed or does not compile C."""


class CompileFailed(RuntimeError):
    """The generated C failed to compile cleanly under the strict flags (a failed check)."""


def private_cache(name: str) -> Path:
    """``<tmp>/<name>-<uid>``: created with mode 0700; refused unless it is a real folder owned
    by this user that nobody else may write or read (a shared /tmp lets anyone create it first)."""
    base = Path(tempfile.gettempdir()) / f"{name}-{os.getuid()}"
    try:
        os.mkdir(base, 0o700)
    except FileExistsError:
        pass
    st = os.lstat(base)
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & 0o077:
        raise CompilerMissing(f"refusing the cache folder '{base}': it must be a folder owned by uid {os.getuid()} "
                              f"with mode 0700 (it is {'a folder' if stat.S_ISDIR(st.st_mode) else 'not a folder'}, "
                              f"uid {st.st_uid}, mode {stat.S_IMODE(st.st_mode):o}); remove it")
    return base


_WORKING: dict[str, str] = {}


def working_compiler(name: str) -> str:
    """The path of ``name`` once it has compiled a one-line C file to an object, else raise
    :class:`CompilerMissing` (``/bin/false`` as a compiler is bad input, not a failed check)."""
    cc = find_compiler(name)
    if cc in _WORKING:
        return _WORKING[cc]
    with tempfile.TemporaryDirectory() as tmp:
        src, obj = Path(tmp) / "probe.c", Path(tmp) / "probe.o"
        src.write_text("int probe(void) { return 0; }\n", encoding="utf-8")
        try:
            res = subprocess.run([cc, "-c", str(src), "-o", str(obj)], capture_output=True, text=True, timeout=60)
            ok = res.returncode == 0 and obj.is_file()
        except (OSError, subprocess.SubprocessError):
            ok = False
    if not ok:
        raise CompilerMissing(f"{name} ({cc}) is not a working C compiler: it did not compile a one-line C file")
    _WORKING[cc] = cc
    return cc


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
    """The folder's manifest, checked for the keys and types read here (:mod:`.manifest`)."""
    from pt_codegen.codegen.manifest import read_manifest

    return read_manifest(gen_dir)


def strict_flags(manifest: dict) -> list[str]:
    return STRICT_FLAGS + (SINGLE_FLAGS if manifest["precision"] == "float" else [])


def compile_object(gen_dir: Path, out: Path, compiler: str = "gcc", extra: list[str] | None = None) -> Path:
    """Compile the design's .c to an object file with the strict flags; raise on any warning."""
    m = load_manifest(gen_dir)
    return compile_source(Path(gen_dir) / m["files"]["source"], m, out, compiler, extra)


def compile_source(src: Path, m: dict, out: Path, compiler: str = "gcc", extra: list[str] | None = None) -> Path:
    """Compile the step source ``src`` of the design of manifest ``m`` with the strict flags;
    raise :class:`CompileFailed` on any warning."""
    cc = working_compiler(compiler)
    cmd = [cc, *strict_flags(m), *(extra or ["-O2", "-fPIC"]), "-c", str(src), "-o", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0 or res.stderr.strip():
        raise CompileFailed(f"{' '.join(cmd)} failed:\n{res.stderr}")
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
    lines.append(f"int {manifest['functions']['init']}({st} *st, const {pa} *p);")
    lines.append(f"int {manifest['functions']['check_params']}(const {pa} *p);")
    lines.append(f"int {manifest['functions']['set_params']}({pa} *dst, const {pa} *src);")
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

    def init(self, st, p) -> int:
        return getattr(self.lib, self.manifest["functions"]["init"])(st, p)

    def check_params(self, p) -> int:
        return getattr(self.lib, self.manifest["functions"]["check_params"])(p)

    def set_params(self, dst, src) -> int:
        return getattr(self.lib, self.manifest["functions"]["set_params"])(dst, src)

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
    base = Path(workdir) if workdir else private_cache("pt_codegen_build")
    base.mkdir(parents=True, exist_ok=True)
    so = base / (modname + (sysconfig.get_config_var("EXT_SUFFIX") or ".so"))
    if not so.is_file():
        build_module(m, gen_dir, modname, so, compiler, flags)
    spec = importlib.util.spec_from_file_location(modname, so)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    sys.modules[modname] = mod
    return CDesign(mod.ffi, mod.lib, m)


def build_module(m: dict, gen_dir: Path, modname: str, so: Path, compiler: str, flags: list[str],
                  extra_cdef: str = "", extra_source: str = "", glue_flags: tuple[str, ...] = ()) -> None:
    """The design's object (strict flags) and cffi's glue, linked into ``so`` by ``compiler``;
    built in a fresh folder and moved into place, so concurrent builds never see half a file.
    ``extra_cdef``/``extra_source``: more C declared to and compiled into the glue (the sweep's
    batch simulator), with ``glue_flags``."""
    cc = working_compiler(compiler)
    with tempfile.TemporaryDirectory(dir=so.parent) as tmp:
        obj = compile_source(Path(gen_dir) / m["files"]["source"], m, Path(tmp) / (m["name"] + ".o"), compiler, flags)
        ffi = cffi.FFI()
        ffi.cdef(cdef(m) + ("\n" + extra_cdef if extra_cdef else ""))
        ffi.set_source(modname, extra_source or f'#include "{m["files"]["header"]}"')
        glue = Path(tmp) / f"{modname}.c"
        with contextlib.redirect_stdout(io.StringIO()):  # cffi announces "generating ..." on stdout
            ffi.emit_c_code(str(glue))
        out = Path(tmp) / so.name
        link = [f for f in flags if f.startswith("-fsanitize")]
        cmd = [cc, "-shared", "-fPIC", "-O2", *glue_flags, f"-I{sysconfig.get_paths()['include']}", f"-I{gen_dir}",
               str(glue), str(obj), *link, "-o", str(out)]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            raise CompileFailed(f"{' '.join(cmd)} failed:\n{res.stderr}")
        os.replace(out, so)


def load_reference(gen_dir: str | Path):
    """Import the generated Python reference of ``gen_dir`` as a module (its file's text run by
    :func:`pt_codegen.backends.python.import_reference`)."""
    gen_dir = Path(gen_dir).resolve()
    m = load_manifest(gen_dir)
    path = gen_dir / m["files"]["python_reference"]
    source = path.read_bytes()
    key = hashlib.sha256(source).hexdigest()[:12]
    return import_reference(source, str(path), f"_ptref_{m['name']}_{key}")
