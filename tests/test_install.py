"""The package as a user installs it: a wheel built from this tree carries every template (the
top-level templates/ folder, as pt_codegen/templates) and every data file of the package, and a
non-editable install into a fresh virtual environment generates and verifies a design from
another folder."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

from conftest import ROOT

SOURCES = ("pt_codegen", "templates", "pyproject.toml", "README.md")


def _tree(dst: Path) -> Path:
    """A copy of what a wheel is built from (no caches, no .venv)."""
    for name in SOURCES:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dst / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy(src, dst / name)
    return dst


def _wheel(tree: Path, out: Path) -> Path:
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", str(out),
                        str(tree)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    (whl,) = out.glob("pt_codegen-*.whl")
    return whl


def missing_from_wheel(whl: Path, tree: Path) -> list[str]:
    """Files a user needs that the wheel lacks: every template and every non-Python file of the
    package (presets, the PIL's C sources)."""
    names = set(zipfile.ZipFile(whl).namelist())
    want = [f"pt_codegen/templates/{p.relative_to(tree / 'templates')}" for p in (tree / "templates").rglob("*.j2")]
    want += [str(p.relative_to(tree)) for p in (tree / "pt_codegen").rglob("*")
             if p.is_file() and p.suffix not in (".py", ".pyc") and "__pycache__" not in p.parts]
    return sorted(w for w in want if w not in names)


def test_no_template_inside_the_package():
    assert not list((ROOT / "pt_codegen").rglob("*.j2"))
    assert len(list((ROOT / "templates").rglob("*.j2"))) >= 11


def test_wheel_ships_every_template_and_data_file(tmp_path):
    tree = _tree(tmp_path / "src")
    assert missing_from_wheel(_wheel(tree, tmp_path / "dist"), tree) == []


def test_wheel_check_can_fail(tmp_path):
    """Without the force-include of templates/ the wheel lacks them, and the check says so."""
    tree = _tree(tmp_path / "src")
    py = tree / "pyproject.toml"
    py.write_text(py.read_text().replace('"templates" = "pt_codegen/templates"\n', ""))
    missing = missing_from_wheel(_wheel(tree, tmp_path / "dist"), tree)
    assert "pt_codegen/templates/c/step.c.j2" in missing and "pt_codegen/templates/fmu/wrapper.c.j2" in missing


@pytest.mark.long
def test_non_editable_install_generates_and_verifies(tmp_path):
    """A fresh venv (seeing this environment's dependencies through a path entry, so nothing is
    downloaded), ``pip install --no-deps .`` (not editable), then generate and verify run from
    an unrelated folder, with the installed package, not this tree."""
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=True)
    py = env_dir / "bin" / "python"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    deps = [p for p in sys.path if p.endswith("site-packages")]
    Path(site, "host_deps.pth").write_text("\n".join(deps) + "\n")
    tree = _tree(tmp_path / "src")
    r = subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", str(tree)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    shutil.rmtree(tree)  # nothing may be read from the source tree any more
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    where = subprocess.run([str(py), "-c", "import pt_codegen; print(pt_codegen.__file__)"], cwd=work, env=env,
                           capture_output=True, text=True, check=True).stdout
    assert where.startswith(site), where
    exe = env_dir / "bin" / "pt-codegen"
    gen = subprocess.run([str(exe), "generate", "pteso_ptsmc", "--preset", "sim-a", "--out", "out"], cwd=work, env=env,
                         capture_output=True, text=True, timeout=600)
    assert gen.returncode == 0, gen.stderr[-2000:]
    ver = subprocess.run([str(exe), "verify", "out/pteso_ptsmc_sim_a", "--steps", "500"], cwd=work, env=env,
                         capture_output=True, text=True, timeout=900)
    assert ver.returncode == 0, ver.stdout[-2000:] + ver.stderr[-2000:]
