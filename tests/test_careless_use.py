"""Careless and hostile use (issue 12): every case gets one clear line and the right exit code,
never a traceback; no file the tool did not make is lost; the build touches nothing shared.

Each test runs the command line in-process (``pt_codegen.cli.main``) as a user would and
checks what the user sees (exit status, stderr) and what is on disk afterwards.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import stat
from pathlib import Path

import pytest

from conftest import GENERATED, require_compiler
from pt_codegen.cli import main

SIM_A = GENERATED / "pteso_ptsmc_sim_a"


def cli(capsys, *argv: str) -> tuple[int, str, str]:
    """Exit status, stdout and the error lines (``pt-codegen: error``/``internal error``) of one call."""
    try:
        rc = main(list(argv))
    except SystemExit as exc:  # argparse's usage errors
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def error_lines(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if not ln.startswith("pt-codegen: warning:")]


def tree(folder: Path) -> dict[str, bytes | str]:
    """Every entry under ``folder``: file bytes, link targets, folders."""
    out: dict[str, bytes | str] = {}
    for p in sorted(folder.rglob("*")):
        key = str(p.relative_to(folder))
        out[key] = ("-> " + os.readlink(p)) if p.is_symlink() else (p.read_bytes() if p.is_file() else "dir")
    return out


def design_file(tmp_path: Path, text: str | bytes) -> Path:
    f = tmp_path / "d.toml"
    f.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
    return f


# --- crashes that are bad input: one line, file, key and range, exit 2 ------------------------

INFEASIBLE = [
    ("[observer]\nl1 = 1.0\nl2 = 1.0\nl3 = 5.0\n", "observer.l3", "allowed: l3 in (0, 1.0)"),
    ("[design]\nTs = 0.08\n[observer]\nT1 = 0.1\n[controller]\nT2 = 0.2\n", "design.Ts", "Ts < 0.001754 s"),
    ("[design]\nTs = 0.08\n", "observer.T1", "[0.08, "),
    ("[plant]\na0 = 1e50\n", "plant.a0", "[1e-30, 1e+30]"),
    ("[plant]\nb0 = 1e100\n", "plant.b0", "[1e-30, 1e+30]"),
    ("[plant]\nb0 = 1e-320\n", "plant.b0", "[1e-30, 1e+30]"),
    ("[observer]\nrho0 = 1e300\n", "observer.rho0", "[1e-30, 1e+30]"),
    ("[observer]\nl1 = 1e20\n", "observer.l1", "cannot be evaluated in double"),
    ("[observer]\nl3 = 1e300\n", "observer.l3", "[1e-30, 1e+30]"),
    ("[design]\nTs = 1e-300\n", "design.Ts", "[1e-30, 1e+30]"),
    ("[plant]\na0 = 1e20\n", "plant.a0", "|lambda|*Ts < pi"),
    ("[controller]\nT2 = 5e5\n", "controller.T2", "allowed [0.0001, 429496.7295] s"),
    ("[observer]\nT1 = 4.5e5\n[controller]\nT2 = 4.6e5\n", "observer.T1", "uint32 sample counter"),
    ("[observer]\nT1 = 5e-5\n", "observer.T1", "shorter than one sample"),
    ("[scenario]\nt_end = 1e6\n", "scenario.t_end", "[0.0001, 200.0] s"),
    ("[scenario]\nx0 = [5000.0, 0.0]\n", "scenario.x0", "limits.y_abs_max"),
    ("[controller]\nk1 = 1e400\n", "controller.k1", "outside the allowed range"),
    ('[design]\nname = "Ctrl"\n', "design.name", "must be lower case"),
]


@pytest.mark.parametrize("text,key,fragment", INFEASIBLE, ids=[c[1] + "-" + str(i) for i, c in enumerate(INFEASIBLE)])
def test_infeasible_design_is_one_line_and_exit_2(tmp_path, capsys, text, key, fragment):
    """Values the discretization, the counter or the conditions cannot handle (a non-Hurwitz zoh
    observer, Ts that does not resolve the plant, extreme a0/b0/rho0/l1/l3/Ts, a horizon
    beyond the uint32 counter, T1 shorter than a sample, a huge t_end): exit 2 with one line
    naming the file, the key and the allowed range; nothing is written."""
    f = design_file(tmp_path, text)
    out = tmp_path / "out"
    rc, _, err = cli(capsys, "generate", "pteso_ptsmc", "--design-file", str(f), "--out", str(out))
    lines = error_lines(err)
    assert rc == 2 and len(lines) == 1, err
    assert lines[0].startswith("pt-codegen: error: ") and str(f) in lines[0] and key in lines[0] and fragment in lines[0]
    assert not out.exists()


def test_design_file_that_is_not_utf8(tmp_path, capsys):
    """A design file in Latin-1 (or binary): one line naming the file, exit 2."""
    f = design_file(tmp_path, "[design]\ndescription = \"caf\xe9\"\n".encode("latin-1"))
    rc, _, err = cli(capsys, "generate", "pteso_ptsmc", "--design-file", str(f), "--out", str(tmp_path / "o"))
    assert rc == 2 and error_lines(err) == [f"pt-codegen: error: design file '{f}': is not UTF-8 text (byte 0xe9 at offset 27); "
                                            "a design file is TOML, which is UTF-8"]


def test_non_hurwitz_observer_with_rk4_warns_and_strict_names_the_whole_command(tmp_path, capsys):
    """rk4 can print a non-Hurwitz observer: it is generated with the failing gain condition as
    a warning; with --strict it is refused (exit 1) and the hint repeats every design option,
    --design-file and --discretization included."""
    f = design_file(tmp_path, "[observer]\nl1 = 1.0\nl2 = 1.0\nl3 = 5.0\n")
    args = ["generate", "pteso_ptsmc", "--design-file", str(f), "--discretization", "rk4", "--out", str(tmp_path / "o")]
    rc, _, err = cli(capsys, *args)
    assert rc == 0 and "Routh-Hurwitz" in err
    rc, _, err = cli(capsys, *args, "--strict")
    assert rc == 1
    assert f"Details: pt-codegen conditions pteso_ptsmc --preset sim-a --design-file {f} --discretization rk4" in err


def test_unknown_key_is_echoed_without_escapes(tmp_path, capsys):
    """An unknown key carrying an ANSI colour sequence and a newline is echoed with both
    escaped: one line, no ESC byte reaches the terminal."""
    f = design_file(tmp_path, '[controller]\n"k1\\u001b[31mRED\\nrm -rf" = 1.0\n')
    rc, _, err = cli(capsys, "generate", "pteso_ptsmc", "--design-file", str(f))
    assert rc == 2 and "\x1b" not in err and len(error_lines(err)) == 1
    assert "unknown key 'controller.k1\\x1b[31mRED\\nrm -rf'" in err


def test_names_equal_to_locals_are_accepted_and_case_is_refused_for_its_reason(tmp_path):
    """p, st, in, out, sin are valid prefixes (every symbol is <name>_...); a name with upper
    case is refused because its include guard would equal another name's."""
    from pt_codegen.design.design import load_design
    from pt_codegen.core.spec import DesignError

    for name in ("p", "st", "in", "out", "sin"):
        assert load_design("pteso_ptsmc", "sim-a").with_values(design__name=name).name == name
    with pytest.raises(DesignError, match="CTRL_H"):
        load_design("pteso_ptsmc", "sim-a").with_values(design__name="Ctrl")


# --- verify: bad input (2) apart from a failed check (1) ---------------------------------------

def _edit_manifest(fn):
    def edit(d: Path) -> None:
        m = json.loads((d / "manifest.json").read_text())
        fn(m)
        (d / "manifest.json").write_text(json.dumps(m))
    return edit


MANIFEST_EDITS = {
    "invalid JSON": (lambda d: (d / "manifest.json").write_text("{not json"), "not valid JSON"),
    "empty": (lambda d: (d / "manifest.json").write_text(""), "is empty"),
    "a list": (lambda d: (d / "manifest.json").write_text("[1, 2]"), "must be a JSON object"),
    "missing key": (_edit_manifest(lambda m: m.pop("functions")), "'functions' is missing"),
    "removed output field": (_edit_manifest(lambda m: m["structs"]["output"]["fields"].pop()), "structs.output.fields[7]"),
    "name with /": (_edit_manifest(lambda m: m.__setitem__("name", "../evil")), "key 'name'"),
    "file name with /": (_edit_manifest(lambda m: m["files"].__setitem__("source", "../x.c")), "files.source"),
    "missing source": (lambda d: (d / "pteso_ptsmc_sim_a.c").unlink(), "not in the folder"),
    "wrong precision": (_edit_manifest(lambda m: m.__setitem__("precision", "float")), "key 'precision' = 'float'"),
    "renamed step": (_edit_manifest(lambda m: m["functions"].__setitem__("step", "other_step")), "functions.step"),
    "changed discretization": (_edit_manifest(lambda m: m["design_values"].__setitem__("design.discretization", "rk4")),
                               "key 'discretization' = 'zoh'"),
    "bad design value": (_edit_manifest(lambda m: m["design_values"].__setitem__("controller.k1", -1.0)), "controller.k1"),
    "unmarked (older) folder": (_edit_manifest(lambda m: m.pop("generated_by")), "generated_by"),
}


@pytest.mark.parametrize("case", list(MANIFEST_EDITS))
def test_verify_refuses_a_malformed_folder_with_exit_2(tmp_path, capsys, case):
    """A manifest that is not what generate wrote is bad input: exit 2 and one line naming the
    manifest and the key, never a traceback and never 1 (which means a check failed)."""
    edit, fragment = MANIFEST_EDITS[case]
    d = tmp_path / SIM_A.name
    shutil.copytree(SIM_A, d)
    edit(d)
    rc, _, err = cli(capsys, "verify", str(d), "--steps", "20", "--no-casadi")
    lines = error_lines(err)
    assert rc == 2 and len(lines) == 1 and fragment in lines[0], err
    assert "manifest.json" in lines[0] or "not in the folder" in lines[0]


def test_verify_failed_checks_exit_1(tmp_path, capsys):
    """A planted defect in the C (a wrong coefficient) and C that does not compile cleanly
    are failed checks: exit 1; the untouched folder passes (exit 0)."""
    require_compiler("gcc")
    d = tmp_path / SIM_A.name
    shutil.copytree(SIM_A, d)
    rc, out, _ = cli(capsys, "verify", str(d), "--steps", "200", "--no-casadi")
    assert rc == 0 and "verify: PASS" in out
    src = d / "pteso_ptsmc_sim_a.c"
    good = src.read_text()
    assert "const double xt1 = y - xh1;" in good
    src.write_text(good.replace("const double xt1 = y - xh1;", "const double xt1 = y - 1.0001 * xh1;"))
    rc, out, _ = cli(capsys, "verify", str(d), "--steps", "200", "--no-casadi")
    assert rc == 1 and "verify: FAIL" in out
    src.write_text(good + "\nint unused_probe(void) { int x; return 0; }\n")
    rc, out, err = cli(capsys, "verify", str(d), "--steps", "200", "--no-casadi")
    assert rc == 1 and "does not compile cleanly" in out and "-Werror" in err


@pytest.mark.parametrize("argv,fragment", [
    (["--steps", "-5"], "outside the allowed range [1, 2000000]"),
    (["--steps", "0"], "outside the allowed range [1, 2000000]"),
    (["--compiler", "/bin/false"], "not a working C compiler"),
    (["--compiler", "/no/such/cc"], "not found"),
])
def test_verify_options_are_checked(capsys, argv, fragment):
    """--steps below 1 (nothing would be checked) and a compiler that is not one: exit 2."""
    rc, _, err = cli(capsys, "verify", str(SIM_A), *argv)
    assert rc == 2 and fragment in err and "Traceback" not in err


# --- simulate options --------------------------------------------------------------------------

@pytest.mark.parametrize("argv,fragment", [
    (["--x0", "nan,0"], "scenario.x0"),
    (["--x0", "1e9,0"], "scenario.x0"),
    (["--t-end", "-1"], "scenario.t_end"),
    (["--t-end", "nan"], "scenario.t_end"),
    (["--t-end", "inf"], "scenario.t_end"),
    (["--t-end", "1e-9"], "from one sample"),
    (["--t-end", "1e6"], "[0.0001, 200.0] s"),
    (["--rate", "continuous", "--t-end", "100"], "allowed [1e-05, 10] s"),
    (["--plot", "x.txt"], "unknown image format '.txt'"),
])
def test_simulate_options_are_checked_before_running(capsys, argv, fragment):
    """Bad --x0, --t-end (negative, NaN, inf, shorter than a sample, or so long that its
    recording would not fit in memory) and --plot formats: exit 2 with one line naming the
    option, before any simulation runs."""
    rc, out, err = cli(capsys, "simulate", "pteso_ptsmc", *argv)
    lines = error_lines(err)
    assert rc == 2 and len(lines) == 1 and fragment in lines[0], err
    assert out == ""


def test_metrics_json_is_strict_json_and_unwritable_files_are_one_line(tmp_path, capsys):
    """A run that ends before T2 has metrics that are not defined (NaN): the JSON writes null and
    says what null means; json.loads refusing NaN tokens reads it.  --metrics-json /dev/full
    (a full disk) is one line, exit 2."""
    require_compiler("gcc")
    mj = tmp_path / "m.json"
    rc, _, err = cli(capsys, "simulate", "pteso_ptsmc", "--t-end", "0.05", "--metrics-json", str(mj))
    assert rc == 0, err

    def no_constants(tok):
        raise AssertionError(f"non-JSON token {tok}")

    doc = json.loads(mj.read_text(), parse_constant=no_constants)
    assert doc["metrics"]["max_abs_e1_after_T2"] is None and "null" in doc["null_means"]
    assert all(v is None or math.isfinite(v) for v in doc["metrics"].values())
    if Path("/dev/full").exists():
        rc, _, err = cli(capsys, "simulate", "pteso_ptsmc", "--t-end", "0.01", "--metrics-json", "/dev/full")
        assert rc == 2 and error_lines(err) == ["pt-codegen: error: cannot write '/dev/full': No space left on device"]


# --- lost data ---------------------------------------------------------------------------------

def _gen(capsys, out: Path, *extra: str) -> tuple[int, str]:
    rc, _, err = cli(capsys, "generate", "pteso_ptsmc", "--out", str(out), *extra)
    return rc, err


def test_a_users_folder_with_the_designs_name_is_never_replaced(tmp_path, capsys):
    """design.name = "documents" and --out home where home/documents is the user's: refused
    (exit 2, one line), the user's files byte for byte as they were, nothing else written."""
    home = tmp_path / "home"
    (home / "documents" / "sub").mkdir(parents=True)
    (home / "documents" / "thesis.txt").write_text("years of work")
    (home / "documents" / "sub" / "data.bin").write_bytes(b"\x00\x01")
    before = tree(home)
    f = design_file(tmp_path, '[design]\nname = "documents"\n')
    rc, err = _gen(capsys, home, "--design-file", str(f))
    lines = error_lines(err)
    assert rc == 2 and len(lines) == 1 and "was not made by pt-codegen" in lines[0]
    assert tree(home) == before


@pytest.mark.long
def test_a_users_note_inside_a_generated_folder_is_kept(tmp_path, capsys):
    """A note the user put into a generated folder: regeneration is refused naming the file,
    and the folder (note and generated files) is unchanged."""
    out = tmp_path / "gen"
    assert _gen(capsys, out)[0] == 0
    (out / "pteso_ptsmc_sim_a" / "NOTES.md").write_text("my tuning notes")
    before = tree(out)
    rc, err = _gen(capsys, out, "--discretization", "rk4")
    assert rc == 2 and "NOTES.md" in err and "never deletes" in err
    assert tree(out) == before


@pytest.mark.long
def test_the_references_bytecode_cache_does_not_block_regeneration(tmp_path, capsys):
    """Importing the Python reference may leave __pycache__/<name>_ref.*.pyc: that is the
    generator's own, so regeneration replaces the folder, cache included."""
    out = tmp_path / "gen"
    assert _gen(capsys, out)[0] == 0
    cache = out / "pteso_ptsmc_sim_a" / "__pycache__"
    cache.mkdir()
    (cache / "pteso_ptsmc_sim_a_ref.cpython-311.pyc").write_bytes(b"pyc")
    assert _gen(capsys, out, "--discretization", "rk4")[0] == 0
    assert sorted(p.name for p in (out / "pteso_ptsmc_sim_a").iterdir()) == [
        "manifest.json", "pteso_ptsmc_sim_a.c", "pteso_ptsmc_sim_a.h", "pteso_ptsmc_sim_a_ref.py"]


@pytest.mark.parametrize("kind", ["file", "symlink to a folder", "symlink to a generated folder", "dangling symlink"])
def test_a_file_or_symlink_target_is_refused_cleanly(tmp_path, capsys, kind):
    """<out>/<name> is a file or a symbolic link: one line, exit 2, nothing replaced, no
    .<name>.old or temporary left; a second try says the same (no state was poisoned)."""
    out = tmp_path / "out"
    out.mkdir()
    target = out / "pteso_ptsmc_sim_a"
    elsewhere = tmp_path / "elsewhere"
    if kind == "file":
        target.write_text("a file")
    elif kind == "symlink to a folder":
        elsewhere.mkdir()
        (elsewhere / "keep.txt").write_text("keep")
        target.symlink_to(elsewhere)
    elif kind == "symlink to a generated folder":
        assert _gen(capsys, elsewhere)[0] == 0
        target.symlink_to(elsewhere / "pteso_ptsmc_sim_a")
    else:
        target.symlink_to(tmp_path / "nowhere")
    before = tree(tmp_path)
    for _ in range(2):
        rc, err = _gen(capsys, out)
        assert rc == 2 and len(error_lines(err)) == 1 and ("symbolic link" in err or "not a folder" in err)
        assert tree(tmp_path) == before


def test_a_read_only_folder_is_a_clean_error(tmp_path, capsys, monkeypatch):
    """No permission to make the temporary folder (a read-only --out): one line, exit 2, the
    previous output unchanged.  (Simulated with a PermissionError: root ignores file modes.)"""
    out = tmp_path / "gen"
    assert _gen(capsys, out)[0] == 0
    before = tree(out)
    real_mkdir = os.mkdir

    def denied(path, *a, **k):
        if Path(path).parent == out:
            raise PermissionError(13, "Permission denied", str(path))
        return real_mkdir(path, *a, **k)

    monkeypatch.setattr(os, "mkdir", denied)
    rc, err = _gen(capsys, out, "--discretization", "rk4")
    assert rc == 2 and len(error_lines(err)) == 1 and "Permission denied" in err
    assert tree(out) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores file permissions")
def test_a_really_read_only_folder(tmp_path, capsys):
    out = tmp_path / "gen"
    assert _gen(capsys, out)[0] == 0
    before = tree(out)
    out.chmod(0o555)
    try:
        rc, err = _gen(capsys, out, "--discretization", "rk4")
    finally:
        out.chmod(0o755)
    assert rc == 2 and "Permission denied" in err and tree(out) == before


@pytest.mark.long
def test_full_disk_is_a_clean_error(tmp_path, capsys, monkeypatch):
    """ENOSPC while writing the third file: one line, exit 2, the previous output byte for
    byte, no temporary or .old left."""
    out = tmp_path / "gen"
    assert _gen(capsys, out)[0] == 0
    before = tree(out)
    real = Path.write_text
    calls = []

    def full(self, *a, **k):
        calls.append(self)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        return real(self, *a, **k)

    monkeypatch.setattr(Path, "write_text", full)
    rc, err = _gen(capsys, out, "--discretization", "rk4")
    assert rc == 2 and len(error_lines(err)) == 1 and "No space left on device" in err
    assert tree(out) == before


def test_new_folders_follow_the_umask(tmp_path, capsys):
    """With umask 027 the new output folder is rwxr-x--- and its files rw-r----- (a temporary
    folder made by mkdtemp would have been rwx------ whatever the umask)."""
    old = os.umask(0o027)
    try:
        assert _gen(capsys, tmp_path / "gen")[0] == 0
    finally:
        os.umask(old)
    folder = tmp_path / "gen" / "pteso_ptsmc_sim_a"
    assert stat.S_IMODE(folder.stat().st_mode) == 0o750
    assert {stat.S_IMODE(p.stat().st_mode) for p in folder.iterdir()} == {0o640}


# --- build -------------------------------------------------------------------------------------

def test_cbuild_leaves_the_environment_alone(tmp_path, monkeypatch):
    """Building a module (not cached: a fresh work folder) with clang leaves os.environ["CC"]
    as it was, set or unset."""
    require_compiler("gcc")
    from pt_codegen.toolchain.build import build

    monkeypatch.setenv("CC", "my-cross-cc")
    build(SIM_A, "gcc", workdir=tmp_path / "w1")
    assert os.environ["CC"] == "my-cross-cc"
    monkeypatch.delenv("CC")
    build(SIM_A, "gcc", workdir=tmp_path / "w2")
    assert "CC" not in os.environ


def test_shared_object_cache_is_private(tmp_path, monkeypatch):
    """The cache lives in <tmp>/pt_codegen_build-<uid>, mode 0700; a folder of that name that
    anyone else may write (made first by another user on a shared /tmp) is refused."""
    import tempfile

    from pt_codegen.toolchain.build import CompilerMissing, private_cache

    monkeypatch.setattr(tempfile, "gettempdir", lambda: str(tmp_path))
    d = private_cache("pt_codegen_build")
    assert d == tmp_path / f"pt_codegen_build-{os.getuid()}" and stat.S_IMODE(d.stat().st_mode) == 0o700
    d.chmod(0o777)
    with pytest.raises(CompilerMissing, match="mode 0700"):
        private_cache("pt_codegen_build")
    d.rmdir()
    (tmp_path / "elsewhere").mkdir(mode=0o700)
    d.symlink_to(tmp_path / "elsewhere")
    with pytest.raises(CompilerMissing, match="not a folder"):
        private_cache("pt_codegen_build")
