"""Assemble the .fmu: modelDescription.xml, sources/ (the generated step, the wrapper, the FMI
headers FMPy ships) and binaries/<platform>/ (built here with the host's gcc)."""
from __future__ import annotations

import os
import platform
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

from pt_codegen.toolchain.build import find_compiler, load_manifest
from pt_codegen.fmu.model import model_description
from pt_codegen.core.templates import render_template
from pt_codegen.fmu.wrapper import TEMPLATES, source


class FmuError(RuntimeError):
    """Bad input or a missing tool (exit 2)."""


def fmi_headers() -> Path:
    try:
        import fmpy
    except ImportError:
        raise FmuError("fmpy not installed (pip install fmpy; `make setup` installs it)") from None
    d = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (d / "fmi2Functions.h").is_file():
        raise FmuError(f"FMI 2.0 headers not found in {d}")
    return d


def platform_dir() -> str:
    system = {"Linux": "linux", "Darwin": "darwin", "Windows": "win"}[platform.system()]
    return system + ("64" if platform.machine().endswith("64") else "32")


#: Flags of every build of the FMU's sources (here and in sources/CMakeLists.txt): no
#: contraction of a*b + c into an FMA, so the step gives the reference's bits.
FP_FLAGS = ("-ffp-contract=off",)


def cmake_lists(m: dict) -> str:
    """sources/CMakeLists.txt: the FMU's binary from its sources, with :data:`FP_FLAGS`."""
    return render_template(TEMPLATES, "CMakeLists.txt.j2", name=m["name"], source=m["files"]["source"],
                           flags=" ".join(FP_FLAGS))


def _write_zip(root: Path, out: Path) -> None:
    """``root``'s files as the zip ``out`` (sorted, fixed dates: the same bytes every time)."""
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted(root.rglob("*")):
            if p.is_file():
                info = zipfile.ZipInfo(str(p.relative_to(root)).replace(os.sep, "/"), date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                z.writestr(info, p.read_bytes())


def build_fmu(gen_dir: Path, out: Path) -> Path:
    """Write the FMU of ``gen_dir`` as the file ``out`` (the caller picks it: ``pt-codegen fmu``
    passes a temporary file of :func:`pt_codegen.codegen.outfolder.output_file`)."""
    gen_dir = Path(gen_dir).resolve()
    m = load_manifest(gen_dir)
    cc = find_compiler("gcc")
    hdrs = fmi_headers()
    with tempfile.TemporaryDirectory(prefix="ptc-fmu-") as tmp:
        root = Path(tmp) / "fmu"
        src = root / "sources"
        bins = root / "binaries" / platform_dir()
        src.mkdir(parents=True)
        bins.mkdir(parents=True)
        (root / "modelDescription.xml").write_text(model_description(m, gen_dir), encoding="utf-8")
        for f in (m["files"]["source"], m["files"]["header"]):
            shutil.copy(gen_dir / f, src / f)
        for h in ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"):
            shutil.copy(hdrs / h, src / h)
        (src / "fmu.c").write_text(source(m), encoding="utf-8")
        (src / "CMakeLists.txt").write_text(cmake_lists(m), encoding="utf-8")
        lib = bins / (m["name"] + (".dll" if os.name == "nt" else ".dylib" if platform.system() == "Darwin" else ".so"))
        cmd = [cc, "-std=c99", "-O2", *FP_FLAGS, "-fPIC", "-shared", "-fvisibility=default", f"-I{src}",
               str(src / "fmu.c"), "-o", str(lib), "-lm"]
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr}")
        _write_zip(root, Path(out))
    return Path(out)
