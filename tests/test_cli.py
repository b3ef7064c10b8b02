"""The command line: --help, exit codes, errors that name the file, atomic output."""
from __future__ import annotations

import pytest

import json
import subprocess
import sys

from conftest import ROOT, require_compiler


def run(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "pt_codegen.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_help_lists_commands():
    r = run("--help")
    assert r.returncode == 0
    for cmd in ("generate", "verify", "simulate"):
        assert cmd in r.stdout
    assert run("generate", "--help").returncode == 0


@pytest.mark.long
def test_generate_writes_design_folder(tmp_path):
    r = run("generate", "pteso_ptsmc", "--preset", "sim-b", "--discretization", "rk4", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "pteso_ptsmc_sim_b" / "manifest.json").read_text())
    assert m["discretization"] == "rk4"


@pytest.mark.long
def test_bad_design_file_exit_2_and_existing_output_untouched(tmp_path):
    """A refused design exits 2 with the file, key and range, and leaves the old output as it was."""
    out = tmp_path / "gen"
    assert run("generate", "pteso_ptsmc", "--out", str(out)).returncode == 0
    target = out / "pteso_ptsmc_sim_a"
    before = {p.name: p.read_bytes() for p in target.iterdir()}
    bad = tmp_path / "bad.toml"
    bad.write_text("[observer]\nmu1 = 2.0\n")
    r = run("generate", "pteso_ptsmc", "--design-file", str(bad), "--out", str(out))
    assert r.returncode == 2
    assert str(bad) in r.stderr and "observer.mu1" in r.stderr and "(0.0, 1.0)" in r.stderr
    assert {p.name: p.read_bytes() for p in target.iterdir()} == before
    assert sorted(p.name for p in out.iterdir()) == ["pteso_ptsmc_sim_a"]  # no temporary left


@pytest.mark.long
def test_verify_and_simulate_commands(tmp_path):
    require_compiler("gcc")
    r = run("verify", str(ROOT / "generated" / "pteso_ptsmc_sim_a"), "--steps", "500")
    assert r.returncode == 0 and "verify: PASS" in r.stdout and "max rel err" in r.stdout
    assert run("verify", str(tmp_path)).returncode == 2
    mj, png = tmp_path / "m.json", tmp_path / "f.png"
    r = run("simulate", "pteso_ptsmc", "--preset", "sim-a", "--x0", "20,0", "--t-end", "0.15",
            "--metrics-json", str(mj), "--plot", str(png))
    assert r.returncode == 0, r.stderr
    assert json.loads(mj.read_text())["metrics"]["max_abs_e1_after_T2"] < 0.05
    assert png.stat().st_size > 10_000
    assert run("simulate", "pteso_ptsmc", "--x0", "oops").returncode == 2


@pytest.mark.long  # over ~3 s with empty caches (an end-to-end CLI run): CI's test-ci-slow runs it
def test_float32_of_a_pow_scheme_is_refused_with_one_line(tmp_path):
    """The baselines' signed power calls pow, which has no generated float32 form: asking for
    single precision is bad input (exit 2, one line naming the key and what is allowed), not an
    internal error, and nothing is written."""
    for scheme, preset in (("fteso_csmc", "exp"), ("spteso_ptnsmc", "sim-a")):
        r = run("generate", scheme, "--preset", preset, "--precision", "single", "--out", str(tmp_path / "out"))
        assert r.returncode == 2, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "design.precision" in lines[0] and "allowed: 'double'" in lines[0], r.stderr
    assert not (tmp_path / "out").exists()
