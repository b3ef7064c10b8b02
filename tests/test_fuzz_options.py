"""Hypothesis over the options of pil, fmu, reproduce and conditions (issue 22 item 6): any
value -- NaN, inf, negative, huge, text with newlines and ESC, paths that are files, folders,
loops or missing -- gives exit 0, 1 or 2 (argparse's usage errors included), never a traceback
or an internal error (exit 3), exactly one error line on exit 2 with no raw control character,
and nothing outside ``--out`` (or ``--json``, ``--markdown``) touched, nothing inside it that
the tool did not make.

The commands' long work is replaced by stand-ins that write through the same output paths (the
reproduction's runs, the FMU's build, the PIL's tool lookup, the conditions' evaluation), so
each example takes milliseconds; what is fuzzed is everything before and around that work:
option checks, path resolution, the output rule, messages.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from conftest import GENERATED
from pt_codegen.cli import main
from pt_codegen.codegen.outfolder import MARKER

SIM_A_F32 = GENERATED / "pteso_ptsmc_sim_a_f32"

NUMBER_TEXT = st.one_of(
    st.sampled_from(["nan", "-nan", "inf", "-inf", "0", "-0", "-1", "1e308", "1e-320", "99999999999", "2000000",
                     "2000001", "4294967295", "4294967296", "1", "300", "0.5", "", "x", "1_0", "0x10"]),
    st.integers(-2**70, 2**70).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)
NASTY_TEXT = st.text(alphabet=st.sampled_from(list("ab./-_") + ["\n", "\x1b", "\t", " ", "\u202e", "\x00"]), max_size=10)
#: Where an output may point: new, an existing folder (empty, the user's, pt-codegen's), a file,
#: a loop, below a file, a name with control characters.
PLACES = ["new", "new/deeper", "empty", "users", "ours", "file", "loop", "file/below", "nasty"]


def _make_places(root: Path) -> None:
    (root / "empty").mkdir()
    (root / "users").mkdir()
    (root / "users" / "report.md").write_text("the user's")
    (root / "ours").mkdir()
    (root / "file").write_text("the user's")
    (root / "loop").symlink_to(root / "loop2")
    (root / "loop2").symlink_to(root / "loop")
    (root / "neighbour").mkdir()
    (root / "neighbour" / "keep.txt").write_text("the user's")


def _place(root: Path, name: str, nasty: str, suffix: str = "") -> Path:
    if name == "nasty":
        return root / ("n\n\x1b[2J" + nasty.replace("/", "_").replace("\x00", "0") + suffix)
    return root / (name + suffix)


def snapshot(root: Path, skip: Path | None) -> dict[str, bytes | str]:
    out: dict[str, bytes | str] = {}
    for p in sorted(root.rglob("*")):
        if skip is not None and (p == skip or skip in p.parents):
            continue
        out[str(p.relative_to(root))] = ("-> " + os.readlink(p)) if p.is_symlink() else (
            p.read_bytes() if p.is_file() else "dir")
    return out


def _stub_work(monkeypatch) -> None:
    """The long work of each command replaced by a stand-in writing through the same paths."""
    import pt_codegen.analysis.conditions as cond
    import pt_codegen.analysis.conditions.report as cond_report
    import pt_codegen.fmu.build as fmu_build
    import pt_codegen.pil.check as pil_check
    import pt_codegen.reports.reproduce as rep
    import pt_codegen.reports.reproduce.report as rep_report
    from pt_codegen.pil.target import PilError

    class Res:
        skipped: list = []
        failures: list = []

    monkeypatch.setattr(rep, "run_all", lambda *a, **k: Res())
    monkeypatch.setattr(rep_report, "write", lambda res, out: {"report": out.write_text("report.md", "r\n")})
    monkeypatch.setattr(fmu_build, "build_fmu", lambda gen, out: Path(out).write_bytes(b"PK\x05\x06" + bytes(18)))

    def no_tools():
        raise PilError("arm-none-eabi-gcc not found (stand-in)")

    monkeypatch.setattr(pil_check, "tools", no_tools)

    class Report:
        exit_status = 0

    monkeypatch.setattr(cond, "check_design", lambda design, rates=(): Report())
    monkeypatch.setattr(cond_report, "text", lambda r: "conditions: stand-in\n")
    monkeypatch.setattr(cond_report, "markdown", lambda r: "# stand-in\n")


@st.composite
def command_lines(draw, root: Path) -> tuple[list[str], Path | None]:
    """A command line of pil, fmu, reproduce or conditions, and its output path (or None)."""
    nasty = draw(NASTY_TEXT)
    cmd = draw(st.sampled_from(["pil", "fmu", "reproduce", "conditions"]))
    if cmd == "reproduce":
        out = _place(root, draw(st.sampled_from(PLACES)), nasty)
        argv = ["reproduce", "--quick", "--no-progress", "--out", str(out)]
        if draw(st.booleans()):
            argv += ["--seed", draw(NUMBER_TEXT)]
        return argv, out
    if cmd == "pil":
        argv = ["pil", str(draw(st.sampled_from([SIM_A_F32, root / "empty", root / "file", _place(root, "nasty", nasty)])))]
        for opt in ("--steps", "--timeout"):
            if draw(st.booleans()):
                argv += [opt, draw(NUMBER_TEXT)]
        if draw(st.booleans()):
            argv += ["--cpu", draw(st.one_of(st.sampled_from(["cortex-m4f", "cortex-m7"]), NASTY_TEXT))]
        out = _place(root, draw(st.sampled_from(PLACES)), nasty, ".json") if draw(st.booleans()) else None
        return argv + (["--json", str(out)] if out else []), out
    if cmd == "fmu":
        out = _place(root, draw(st.sampled_from(PLACES)), nasty, draw(st.sampled_from([".fmu", ".fmu", "", ".zip"])))
        argv = ["fmu", str(draw(st.sampled_from([SIM_A_F32, root / "empty", _place(root, "nasty", nasty)]))),
                "--out", str(out)]
        return argv + (["--force"] if draw(st.booleans()) else []), out
    out = _place(root, draw(st.sampled_from(PLACES)), nasty, ".md") if draw(st.booleans()) else None
    argv = ["conditions", "pteso_ptsmc", "--preset", draw(st.one_of(st.sampled_from(["sim-a", "exp"]), NASTY_TEXT))]
    return argv + (["--markdown", str(out)] if out else []), out


def _run(tmp_path_factory, capsys, monkeypatch, data) -> None:
    root = tmp_path_factory.mktemp("opts")
    _make_places(root)
    with output_folder_made(root / "ours"):
        pass
    argv, out = data.draw(command_lines(root))
    _stub_work(monkeypatch)
    run_checked(root, argv, out, capsys, f"{argv[0]} exit", strict=True)


def run_checked(root: Path, argv: list[str], out: Path | None, capsys, label: str, strict: bool) -> None:
    """Run ``main(argv)`` in ``root`` and check what careless use must never do: an exit other than
    0, 1 or 2, a traceback, a refusal of more than one line, terminal control characters echoed,
    anything touched outside ``out`` or anything of the user's changed inside it.  ``strict``
    (every command but sweep's, whose summary prints more): stdout at most one line (conditions
    aside), and nothing inside ``out`` the tool did not make and list in its marker."""
    before = snapshot(root, out)
    inside_before = snapshot(out, None) if out is not None and out.is_dir() and not out.is_symlink() else {}
    cwd = os.getcwd()
    os.chdir(root)
    try:
        try:
            rc = main(argv)
        except SystemExit as exc:  # argparse: a usage error
            rc = exc.code
    finally:
        os.chdir(cwd)
    stdout, err = capsys.readouterr()
    event(f"{label} {rc}")
    assert rc in (0, 1, 2), (argv, rc, err)
    assert "Traceback" not in err and "internal error" not in err, (argv, err)
    errors = [ln for ln in err.splitlines() if ln.startswith("pt-codegen: error")]
    if rc == 2 and not err.startswith("usage:"):
        assert len(errors) == 1 and len(err.splitlines()) == 1, (argv, err)
    assert "\x1b" not in err + stdout and "\u202e" not in err + stdout, (argv, err, stdout)
    if strict:
        assert len(stdout.splitlines()) <= 1 or argv[0] == "conditions", (argv, stdout)  # no forged line
    after = snapshot(root, out)
    if out is not None:  # the output's missing parent folders may be made (empty but for the output)
        for parent in out.parents:
            key = str(parent.relative_to(root)) if root in parent.parents else None
            if key and key not in before and after.get(key) == "dir":
                del after[key]
    assert after == before, argv  # nothing outside the output touched
    if out is not None and out.is_dir() and not out.is_symlink():
        after = snapshot(out, None)
        for name, content in inside_before.items():  # nothing of the user's changed inside
            assert after.get(name) == content or name.startswith("."), (argv, name)
        if not strict:
            return
        listed = set(json.loads((out / MARKER).read_text())["files"]) if (out / MARKER).is_file() else set()
        for name, content in after.items():  # and nothing there the tool did not make (and list)
            assert name in inside_before or name in listed or name == MARKER or content == "dir", (argv, name)


def output_folder_made(path: Path):
    """A folder pt-codegen made before (its marker), for the 'ours' place."""
    from pt_codegen.codegen.outfolder import output_folder

    return output_folder(path)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_any_options_exit_0_1_or_2_and_touch_nothing_outside_the_output(tmp_path_factory, capsys, monkeypatch, data):
    _run(tmp_path_factory, capsys, monkeypatch, data)


@pytest.mark.slow
@settings(max_examples=1000, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_any_options_many_examples(tmp_path_factory, capsys, monkeypatch, data):
    _run(tmp_path_factory, capsys, monkeypatch, data)
