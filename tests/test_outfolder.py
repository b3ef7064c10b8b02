"""The shared output rule (pt_codegen/backends/outfolder.py): ownership, one writer, temporaries,
resolution before any work, messages naming the file."""
from __future__ import annotations

import errno
import json
import os
import subprocess
import sys

import pytest

from pt_codegen.codegen.outdir import OutputError
from pt_codegen.codegen.outfolder import LOCK, MARKER, output_file, output_folder


def _tree(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def test_new_folder_gets_marker_listing_its_files_and_no_lock(tmp_path):
    out = tmp_path / "a" / "b"
    with output_folder(out) as f:
        f.write_text("report.md", "x\n")
        f.write_bytes("sub/fig.png", b"\x89PNG")
        assert (out / LOCK).is_file()
    assert _tree(out) == [MARKER, "report.md", "sub", "sub/fig.png"]
    assert json.loads((out / MARKER).read_text())["files"] == ["report.md", "sub/fig.png"]
    with output_folder(out) as f:  # ours: may be written again
        f.write_text("report.md", "y\n")
    assert (out / "report.md").read_text() == "y\n"


def test_empty_folder_is_accepted(tmp_path):
    with output_folder(tmp_path) as f:
        f.write_text("a.txt", "a")
    assert (tmp_path / "a.txt").read_text() == "a"


@pytest.mark.parametrize("user_file", ["report.md", "metrics.json", "sub/scatter.png"])
def test_user_files_are_refused_and_kept(tmp_path, user_file):
    p = tmp_path / user_file
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text("mine")
    with pytest.raises(OutputError, match="did not make"):
        with output_folder(tmp_path):
            pytest.fail("entered a folder holding a user's file")
    assert p.read_text() == "mine"
    assert not (tmp_path / MARKER).exists() and not (tmp_path / LOCK).exists()


def test_a_file_the_marker_does_not_list_is_refused(tmp_path):
    with output_folder(tmp_path) as f:
        f.write_text("report.md", "x")
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="notes.txt"):
        with output_folder(tmp_path):
            pass
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_second_writer_is_refused(tmp_path):
    with output_folder(tmp_path) as f:
        f.write_text("a", "1")
        with pytest.raises(OutputError, match="another pt-codegen run"):
            with output_folder(tmp_path):
                pass
        code = ("import sys\nfrom pt_codegen.codegen.outfolder import output_folder\n"
                "try:\n    output_folder(sys.argv[1]).__enter__()\nexcept Exception as e:\n    print(e); sys.exit(2)\n")
        r = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True)
        assert r.returncode == 2 and "another pt-codegen run" in r.stdout
    assert not (tmp_path / LOCK).exists()


def test_stale_lock_of_a_killed_run_is_taken_over_but_a_user_file_so_named_is_not(tmp_path):
    (tmp_path / LOCK).write_text("pt-codegen lock 99999\n")
    with output_folder(tmp_path) as f:
        f.write_text("a", "1")
    assert not (tmp_path / LOCK).exists()
    other = tmp_path / "o"
    other.mkdir()
    (other / LOCK).write_text("my own notes")
    with pytest.raises(OutputError, match="not a pt-codegen lock"):
        with output_folder(other):
            pass
    assert (other / LOCK).read_text() == "my own notes"


def test_temporaries_are_cleaned_up_on_failure(tmp_path):
    with pytest.raises(ZeroDivisionError):
        with output_folder(tmp_path) as f:
            with f.open("results.csv") as fh:
                fh.write("half")
                1 / 0
    assert _tree(tmp_path) == [MARKER]  # listed, never moved into place, no .tmp, no lock
    with output_folder(tmp_path):  # and the folder is still ours
        pass


def test_full_disk_names_the_file(tmp_path, monkeypatch):
    real = os.replace

    def full(src, dst):
        if str(dst).endswith("big.bin"):
            raise OSError(errno.ENOSPC, "No space left on device")
        real(src, dst)

    monkeypatch.setattr(os, "replace", full)
    with pytest.raises(OutputError, match=r"big\.bin.*No space left"):
        with output_folder(tmp_path) as f:
            f.write_bytes("big.bin", b"0" * 100)
    assert sorted(p.name for p in tmp_path.iterdir()) == [MARKER]


@pytest.mark.parametrize("case", ["loop", "file", "parent-file"])
def test_unresolvable_out_is_refused_before_any_work(tmp_path, case):
    if case == "loop":
        (tmp_path / "l1").symlink_to(tmp_path / "l2")
        (tmp_path / "l2").symlink_to(tmp_path / "l1")
        out, why = tmp_path / "l1", "loop"
    elif case == "file":
        (tmp_path / "f").write_text("mine")
        out, why = tmp_path / "f", "is a file"
    else:
        (tmp_path / "f").write_text("mine")
        out, why = tmp_path / "f" / "sub", "is a file"
    with pytest.raises(OutputError, match=why):
        with output_folder(out, "--out"):
            pytest.fail("work started")


def test_message_escapes_control_characters(tmp_path):
    bad = tmp_path / "x\nverify: PASS\x1b[2J"
    bad.write_text("mine")
    with pytest.raises(OutputError) as e:
        with output_folder(bad, "--out"):
            pass
    assert "\n" not in str(e.value) and "\x1b" not in str(e.value) and "\\n" in str(e.value)


def test_output_file_needs_force_and_never_replaces_a_folder(tmp_path):
    out = tmp_path / "d.fmu"
    with output_file(out, "--out", force=False) as tmp:
        tmp.write_bytes(b"one")
    assert out.read_bytes() == b"one"
    with pytest.raises(OutputError, match="--force"):
        with output_file(out, "--out", force=False):
            pass
    with output_file(out, "--out", force=True) as tmp:
        tmp.write_bytes(b"two")
    assert out.read_bytes() == b"two"
    (tmp_path / "dir.fmu").mkdir()
    with pytest.raises(OutputError, match="is a folder"):
        with output_file(tmp_path / "dir.fmu", "--out", force=True):
            pass
    with pytest.raises(RuntimeError):
        with output_file(out, "--out", force=True) as tmp:
            tmp.write_bytes(b"three")
            raise RuntimeError
    assert out.read_bytes() == b"two"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.fmu", "dir.fmu"]


def test_a_refused_or_failed_run_leaves_no_folder_it_made(tmp_path):
    with pytest.raises(RuntimeError):
        with output_folder(tmp_path / "new" / "deep"):
            raise RuntimeError("the run failed before writing")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(RuntimeError):
        with output_file(tmp_path / "a" / "b.fmu", "--out"):
            raise RuntimeError
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "kept").mkdir()
    with pytest.raises(RuntimeError):
        with output_folder(tmp_path / "kept"):
            raise RuntimeError
    assert (tmp_path / "kept").is_dir()  # not made by this run: never removed


def test_keep_on_error_keeps_what_was_written(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with output_folder(tmp_path) as f:
            with f.open("results.csv", keep_on_error=True) as fh:
                fh.write("a,b\n1,2\n")
                raise KeyboardInterrupt
    assert (tmp_path / "results.csv").read_text() == "a,b\n1,2\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [MARKER, "results.csv"]


def test_racing_writers_never_both_write(tmp_path):
    """Four processes started together on one new folder, each holding it for 0.5 s: at most one
    writes, the others are refused with the one-writer message (never two results mixed)."""
    code = ("import sys, time\nfrom pt_codegen.codegen.outfolder import output_folder\n"
            "try:\n    with output_folder(sys.argv[1]) as f:\n        f.write_text('who', sys.argv[2])\n"
            "        time.sleep(0.5)\n    print('wrote')\nexcept Exception as e:\n    print(e)\n")
    out = tmp_path / "shared"
    procs = [subprocess.Popen([sys.executable, "-c", code, str(out), str(i)], stdout=subprocess.PIPE, text=True)
             for i in range(4)]
    lines = [p.communicate(timeout=60)[0].strip() for p in procs]
    wrote = [i for i, ln in enumerate(lines) if ln == "wrote"]
    assert len(wrote) <= 1, lines
    assert all(ln == "wrote" or "another pt-codegen run" in ln for ln in lines), lines
    if wrote:
        assert (out / "who").read_text() == str(wrote[0])
