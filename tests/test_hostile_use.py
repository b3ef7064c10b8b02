"""Careless and hostile use, second round (issue 22): reproduce, pil, generate, conditions.

One test per case of the issue (the FMU's are in tests/test_fmu_state.py, the output rule's
own in tests/test_outfolder.py): what the user sees (exit status, one error line, escaped
text) and what is on disk afterwards.  Where a case must be refused *before any work*, the
work is replaced by a function that fails the test when called.
"""
from __future__ import annotations

import math

import pytest

from conftest import GENERATED
from pt_codegen.cli import main
from pt_codegen.codegen.outfolder import locked, output_folder

SIM_A = GENERATED / "pteso_ptsmc_sim_a"
SIM_A_F32 = GENERATED / "pteso_ptsmc_sim_a_f32"


def cli(capsys, *argv: str) -> tuple[int, str, list[str]]:
    try:
        rc = main(list(argv))
    except SystemExit as exc:
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, [ln for ln in err.splitlines() if not ln.startswith("pt-codegen: warning:")]


def no_work(*args, **kwargs):
    pytest.fail("the command started its work before refusing")


# --- reproduce ----------------------------------------------------------------------------

@pytest.fixture
def no_runs(monkeypatch):
    import pt_codegen.reports.reproduce as rep

    monkeypatch.setattr(rep, "run_all", no_work)


def test_reproduce_never_overwrites_the_users_report(tmp_path, capsys, no_runs):
    r = tmp_path / "r"
    r.mkdir()
    (r / "report.md").write_text("my report")
    (r / "metrics.json").write_text("{}")
    rc, _, err = cli(capsys, "reproduce", "--quick", "--no-progress", "--out", str(r))
    assert rc == 2 and len(err) == 1 and "metrics.json" in err[0] and "did not make" in err[0], err
    assert (r / "report.md").read_text() == "my report" and (r / "metrics.json").read_text() == "{}"
    assert sorted(p.name for p in r.iterdir()) == ["metrics.json", "report.md"]


@pytest.mark.parametrize("seed", ["-1", str(2**32), "99999999999999999999"])
def test_reproduce_seed_out_of_numpys_range_is_one_line(tmp_path, capsys, no_runs, seed):
    rc, _, err = cli(capsys, "reproduce", "--quick", "--seed", seed, "--out", str(tmp_path / "r"))
    assert rc == 2 and len(err) == 1 and "--seed" in err[0] and "[0, 4294967295]" in err[0], err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("case", ["file", "loop"])
def test_reproduce_unusable_out_is_refused_before_the_runs(tmp_path, capsys, no_runs, case):
    out = tmp_path / "o"
    if case == "file":
        out.write_text("mine")
    else:
        out.symlink_to(tmp_path / "o2")
        (tmp_path / "o2").symlink_to(out)
    rc, _, err = cli(capsys, "reproduce", "--quick", "--out", str(out))
    assert rc == 2 and len(err) == 1 and ("is a file" in err[0] or "loop" in err[0]), err


def test_reproduce_second_writer_is_refused(tmp_path, capsys, no_runs):
    with output_folder(tmp_path / "r"):
        rc, _, err = cli(capsys, "reproduce", "--quick", "--out", str(tmp_path / "r"))
    assert rc == 2 and len(err) == 1 and "another pt-codegen run" in err[0], err


# --- pil ----------------------------------------------------------------------------------

@pytest.fixture
def no_build(monkeypatch):
    import pt_codegen.pil.check as check

    monkeypatch.setattr(check, "build_image", no_work)
    monkeypatch.setattr(check, "record", no_work)


@pytest.mark.parametrize("opts,fragment", [
    (["--timeout", "nan"], "--timeout nan"), (["--timeout", "-1"], "--timeout -1.0"), (["--timeout", "inf"], "--timeout inf"),
    (["--timeout", "0"], "--timeout 0.0"), (["--steps", "99999999999"], "--steps 99999999999"),
    (["--steps", "3000000"], "[1, 2000000]"), (["--steps", "0"], "--steps 0"), (["--cpu", "cortex-a53"], "--cpu 'cortex-a53'")])
def test_pil_options_are_checked_before_any_work(capsys, no_build, opts, fragment):
    rc, _, err = cli(capsys, "pil", str(SIM_A_F32), *opts)
    assert rc == 2 and len(err) == 1 and fragment in err[0], err


def test_pil_path_with_a_newline_cannot_forge_a_line(tmp_path, capsys, no_build):
    rc, out, err = cli(capsys, "pil", str(tmp_path / "x\nverify: PASS"))
    assert rc == 2 and len(err) == 1 and "\\n" in err[0] and out == "", err


@pytest.mark.parametrize("case", ["user-file", "folder"])
def test_pil_json_is_checked_before_any_work(tmp_path, capsys, no_build, case):
    target = tmp_path / "r.json"
    if case == "user-file":
        target.write_text('{"mine": 1}')
    else:
        target.mkdir()
    rc, _, err = cli(capsys, "pil", str(SIM_A_F32), "--json", str(target))
    assert rc == 2 and len(err) == 1 and "--json" in err[0], err
    if case == "user-file":
        assert target.read_text() == '{"mine": 1}'


@pytest.mark.parametrize("blob_len", [0, 7, 16, "one-short"])
def test_pil_truncated_emulator_output_is_one_line(tmp_path, capsys, monkeypatch, blob_len):
    """The emulator wrote a truncated pil_out.bin: exit 2 naming the file and the lengths."""
    import pt_codegen.pil.check as check
    import pt_codegen.pil.target as target
    from pt_codegen.pil.firmware import record_layout
    from pt_codegen.pil.trace import field_size
    from pt_codegen.toolchain.build import load_manifest

    size = 12 + sum(field_size(t) for _, _, t in record_layout(load_manifest(SIM_A_F32)))
    n = 16 + 10 * size - 1 if blob_len == "one-short" else blob_len
    monkeypatch.setattr(check, "tools", lambda: {"arm-none-eabi-gcc": "cc"})
    monkeypatch.setattr(check, "build_image", lambda *a, **k: tmp_path / "pil.elf")
    monkeypatch.setattr(target, "emulate_raw", lambda *a, **k: b"\x01" * n)
    rc, _, err = cli(capsys, "pil", str(SIM_A_F32), "--steps", "10")
    assert rc == 2 and len(err) == 1 and "pil_out.bin" in err[0] and f"wrote {n} bytes" in err[0], err
    assert f"expected {16 + 10 * size}" in err[0], err


def test_pil_output_of_the_right_length_is_parsed(monkeypatch):
    """The length check refuses only wrong lengths (the planted defect check of the test above)."""
    from pt_codegen.pil.boards import BOARDS
    from pt_codegen.pil.firmware import record_layout
    from pt_codegen.pil.target import PilError, parse_output
    from pt_codegen.pil.trace import field_size
    from pt_codegen.toolchain.build import load_manifest

    m = load_manifest(SIM_A_F32)
    size = 12 + sum(field_size(t) for _, _, t in record_layout(m))
    cal = (100).to_bytes(4, "little") + (1000).to_bytes(4, "little") + (5000).to_bytes(4, "little") + bytes(4)
    run = parse_output(cal + bytes(3 * size), m, BOARDS["cortex-m4f"], 3)
    assert len(run.statuses) == 3
    with pytest.raises(PilError, match="calibration"):
        parse_output(bytes(16 + 3 * size), m, BOARDS["cortex-m4f"], 3)


# --- generate -----------------------------------------------------------------------------

def test_generate_second_writer_is_refused(tmp_path, capsys):
    out = tmp_path / "g"
    out.mkdir()
    with locked(out / ".pteso_ptsmc_sim_a.lock", "x"):
        rc, _, err = cli(capsys, "generate", "pteso_ptsmc", "--out", str(out))
    assert rc == 2 and len(err) == 1 and "another pt-codegen run" in err[0], err
    assert list(out.iterdir()) == []


def test_generate_wrote_line_is_escaped(tmp_path, capsys):
    rc, out, _ = cli(capsys, "generate", "pteso_ptsmc", "--out", str(tmp_path / "a\nwrote b\x1b[31m"))
    assert rc == 0 and len(out.splitlines()) == 1 and "\\n" in out and "\x1b" not in out, out


def test_generate_out_through_a_loop_is_refused_before_lowering(tmp_path, capsys, monkeypatch):
    import pt_codegen.codegen.emit as emit

    monkeypatch.setattr(emit, "build_step", no_work)
    (tmp_path / "l").symlink_to(tmp_path / "m")
    (tmp_path / "m").symlink_to(tmp_path / "l")
    rc, _, err = cli(capsys, "generate", "pteso_ptsmc", "--out", str(tmp_path / "l"))
    assert rc == 2 and len(err) == 1 and "loop" in err[0], err


# --- conditions ---------------------------------------------------------------------------

def test_conditions_markdown_onto_a_folder_is_refused_before_the_check(tmp_path, capsys, monkeypatch):
    import pt_codegen.analysis.conditions as cond

    monkeypatch.setattr(cond, "check_design", no_work)
    rc, _, err = cli(capsys, "conditions", "pteso_ptsmc", "--markdown", str(tmp_path))
    assert rc == 2 and len(err) == 1 and "--markdown" in err[0] and "is a folder" in err[0], err


def test_finite_checks_of_the_shared_helper():
    from pt_codegen.commands import check_number
    from pt_codegen.core.spec import DesignError

    check_number("--x", 3, 0, 5)
    check_number("--x", None, 0, 5)
    for bad in (math.nan, math.inf, -1, 6):
        with pytest.raises(DesignError, match="--x"):
            check_number("--x", bad, 0, 5)
