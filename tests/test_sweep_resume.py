"""pt-codegen sweep as a long study uses it: careless options refused before any work (one line,
exit 2), the output folder never taken from its owner, chunks durable as they finish, retries
and failed chunks marked per run, ``--resume`` giving the very bytes of an uninterrupted sweep."""
from __future__ import annotations

import errno
import fcntl
import os
import shutil
import signal
import subprocess
import sys
import time

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from conftest import ROOT, require_compiler
from pt_codegen.codegen.outfolder import LOCK
from pt_codegen.cli import main
from pt_codegen.sweep import store
from pt_codegen.sweep.rows import NO_ERROR
from pt_codegen.sweep.worker import FAIL_HOOK

BASE = ["sweep", "pteso_ptsmc", "--preset", "sim-a", "--quiet", "--no-plots", "--conditions", "closed"]
#: A small Monte Carlo over the true plant, a gain and sensor noise: 12 runs in chunks of 3.
MC = ["--grid", "plant.a0=2.56e6:3.85e6", "--grid", "controller.k0=3e2:3e4:log", "--grid", "sim.noise_std=0:0.01",
      "--samples", "12", "--seed", "5", "--chunk", "3", "--workers", "1"]


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """The uninterrupted Monte Carlo sweep the others are compared with."""
    require_compiler("gcc")
    out = tmp_path_factory.mktemp("clean") / "s"
    assert _sweep(out, *MC) == 0
    return out


def _sweep(out, *args) -> int:
    return main([*BASE, "--out", str(out), *args])


def _one_line(capsys, rc: int, *words: str) -> str:
    err = capsys.readouterr().err
    lines = [x for x in err.splitlines() if x.startswith("pt-codegen: error:")]
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


@pytest.mark.parametrize("args, words", [
    (("--timeout", "nan"), ("--timeout", "0 < S")),
    (("--timeout", "-5"), ("--timeout", "0 < S")),
    (("--scheduler", "ucx://127.0.0.1:1"), ("--scheduler", "tcp://HOST:PORT")),
    (("--scheduler", "tcp://127.0.0.1"), ("--scheduler",)),
    (("--seed", "-1", "--samples", "2"), ("--seed -1", "2**64 - 1")),
    (("--seed", str(2**64), "--samples", "2"), ("--seed", "2**64 - 1")),
    (("--samples", "100000000"), ("--samples", "10000000")),
    (("--grid", "controller.k1=1:40:1000000000"), ("n = 1000000000", "10000000")),
    (("--grid", "controller.k1=1:40:4000", "--grid", "controller.c1=1:20:4000"), ("16000000 grid points", "10000000")),
])
def test_bad_options_one_line_exit_2(tmp_path, capsys, args, words):
    """Refused before anything is made: no output folder, one line naming the option and range."""
    grid = () if "--grid" in args else ("--grid", "controller.k0=300,3e3")
    out = tmp_path / "o"
    _one_line(capsys, _sweep(out, *grid, *args), *words)
    assert not out.exists()


def test_folder_owner_and_second_writer(tmp_path, capsys):
    """A folder with the user's files is refused untouched; a folder whose lock another sweep
    holds is refused; a finished sweep is not overwritten without --resume, and --resume of a
    folder without a sweep is refused."""
    user = tmp_path / "user"
    user.mkdir()
    (user / "scatter.png").write_bytes(b"mine")
    _one_line(capsys, _sweep(user, "--grid", "controller.k0=300,3e3"), "scatter.png", "did not make")
    _one_line(capsys, _sweep(tmp_path, "--grid", "controller.k0=300,3e3"), "did not make")  # a folder with others
    assert sorted(p.name for p in user.iterdir()) == ["scatter.png"] and (user / "scatter.png").read_bytes() == b"mine"
    _one_line(capsys, _sweep(user, "--grid", "controller.k0=300,3e3", "--resume"), "scatter.png")
    busy = tmp_path / "busy"
    busy.mkdir()
    fd = os.open(busy / LOCK, os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)  # as a running sweep holds it
    try:
        _one_line(capsys, _sweep(busy, "--grid", "controller.k0=300,3e3"), "another pt-codegen run")
    finally:
        os.close(fd)
    empty = tmp_path / "empty"
    _one_line(capsys, _sweep(empty, "--grid", "controller.k0=300,3e3", "--resume"), "no sweep to continue")
    assert not empty.exists()
    afile = tmp_path / "afile"
    afile.write_text("x")
    _one_line(capsys, _sweep(afile, "--grid", "controller.k0=300,3e3"), "--out")
    assert afile.read_text() == "x"


@pytest.mark.long
def test_full_disk_names_the_file_and_resume_continues(tmp_path, capsys, monkeypatch, clean):
    """No space left while a part is written: one line naming that part, exit 2; the folder is
    not blocked: --resume runs the missing runs and gives the bytes of an uninterrupted sweep."""
    whole = clean
    real = pq.write_table
    calls = []

    def full(table, where, **kw):  # the disk fills while the third part is written
        calls.append(where)
        if len(calls) == 3:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(table, where, **kw)

    monkeypatch.setattr(pq, "write_table", full)
    cut = tmp_path / "cut"
    line = _one_line(capsys, _sweep(cut, *MC), "No space left on device", f"{store.PARTS}/runs_000000006_000000009.parquet")
    assert str(cut) in line
    monkeypatch.setattr(pq, "write_table", real)
    assert store.done_ranges(cut) == [(0, 3), (3, 6)]
    assert sorted(p.name for p in (cut / store.PARTS).iterdir()) == ["runs_000000000_000000003.parquet",
                                                                    "runs_000000003_000000006.parquet"]
    assert _sweep(cut, *MC, "--resume") == 0
    for f in store.RESULTS:
        assert (cut / f).read_bytes() == (whole / f).read_bytes(), f


def test_resume_refuses_another_command(tmp_path, capsys, clean):
    """--resume with another --grid, --seed or control law: refused, naming the option."""
    out = tmp_path / "s"
    shutil.copytree(clean, out)
    other = [a.replace("3e2:3e4", "3e2:3e3") for a in MC]
    _one_line(capsys, _sweep(out, *other, "--resume"), "--grid differs")
    _one_line(capsys, _sweep(out, *[("6" if a == "5" else a) for a in MC], "--resume"), "--seed differs")
    _one_line(capsys, _sweep(out, *MC, "--controller", "explicit", "--resume"), "--controller differs")
    _one_line(capsys, _sweep(out, *MC), "already holds a sweep")
    before = (out / "results.parquet").read_bytes()
    assert _sweep(out, *MC, "--resume") == 0  # nothing missing: the same results again
    assert (out / "results.parquet").read_bytes() == before


def test_resume_refuses_another_pt_codegen(tmp_path, capsys, clean, monkeypatch):
    """--resume by other code (the package's sources changed): refused, its rows could differ."""
    from pt_codegen.core import derivations

    out = tmp_path / "s"
    shutil.copytree(clean, out)
    real = derivations.code_fingerprint
    monkeypatch.setattr(derivations, "code_fingerprint", lambda: real() + "-edited")
    _one_line(capsys, _sweep(out, *MC, "--resume"), "the design differs", "pt-codegen version changed")


@pytest.mark.long
def test_retried_and_persistent_chunk_failures(tmp_path, capsys, monkeypatch, clean):
    """A chunk failing once is retried (Dask retries=) and the results are those of a clean sweep;
    one failing every time has its 3 runs marked in error with the reason, the other 9 are
    present, the summary is written, exit 1 with the count; --resume then completes it."""
    attempts = tmp_path / "attempts"
    attempts.mkdir()
    monkeypatch.setenv(FAIL_HOOK, f"4:1:{attempts}")
    once = tmp_path / "once"
    assert _sweep(once, *MC) == 0
    assert len(list(attempts.iterdir())) == 2  # failed, then retried and passed
    assert (once / "results.parquet").read_bytes() == (clean / "results.parquet").read_bytes()
    monkeypatch.setenv(FAIL_HOOK, "4")
    bad = tmp_path / "bad"
    rc = _sweep(bad, *MC)
    err = capsys.readouterr().err
    assert rc == 1 and "3 run(s) failed" in err and "Traceback" not in err, err
    df = pd.read_parquet(bad / "results.parquet")
    assert list(df["run"]) == list(range(12))
    marked = df[df["error"] != NO_ERROR]
    assert list(marked["run"]) == [3, 4, 5] and marked["max_e1_after_T2"].isna().all()
    assert marked["error"].str.contains("planted failure of the chunk holding run 4").all()
    good = pd.read_parquet(clean / "results.parquet")
    pd.testing.assert_frame_equal(df[df["error"] == NO_ERROR], good[~good["run"].isin([3, 4, 5])], check_dtype=False)
    assert "3 run(s) failed" in (bad / "summary.md").read_text()
    monkeypatch.delenv(FAIL_HOOK)
    assert _sweep(bad, *MC, "--resume") == 0
    assert (bad / "results.parquet").read_bytes() == (clean / "results.parquet").read_bytes()


@pytest.mark.long
def test_infeasible_folded_combination_marked_per_run(tmp_path):
    """observer.l1 = 1 with l3 = 300 breaks Routh-Hurwitz (l1*l2 > l3): that grid point's run is
    marked with the reason, the other three run."""
    require_compiler("gcc")
    out = tmp_path / "rh"
    assert _sweep(out, "--grid", "observer.l1=1,10", "--grid", "observer.l3=30,300", "--workers", "1") == 0
    df = pd.read_csv(out / "results.csv")
    bad = df[df["error"] != NO_ERROR]
    assert list(zip(bad["observer.l1"], bad["observer.l3"])) == [(1.0, 300.0)]
    assert "l3" in bad["error"].iloc[0]
    assert (df[df["error"] == NO_ERROR]["bad_status_samples"] >= 0).all()


@pytest.mark.long  # over ~3.5 s with empty caches: CI's test-ci-slow runs it
def test_units_in_the_parquet_field_metadata(tmp_path):
    require_compiler("gcc")
    out = tmp_path / "u"
    assert _sweep(out, "--grid", "controller.k0=300,3e4", "--grid", "plant.a0=2.6e6,3.2e6", "--workers", "1") == 0
    schema = pq.read_schema(out / "results.parquet")
    unit = {f.name: f.metadata[b"unit"].decode() for f in schema}
    assert unit["max_e1_after_T2"] == "um" and unit["u_peak"] == "V" and unit["plant.a0"] == "1/s^2"
    _error_column_is_text(out)


def _error_column_is_text(out) -> None:
    """Every run ran: the error column, all NO_ERROR, is a string in both files, as read back by
    pyarrow and by pandas' defaults (not float NaN)."""
    typ = pq.read_schema(out / "results.parquet").field("error").type
    assert pa.types.is_string(typ) or pa.types.is_large_string(typ), typ
    for df in (pd.read_parquet(out / "results.parquet"), pd.read_csv(out / "results.csv")):
        assert df["error"].dtype != "float64" and list(df["error"]) == [NO_ERROR] * len(df), df["error"]


def test_all_empty_error_column_planted(tmp_path, monkeypatch):
    """The check above fails on a planted defect: a run that ran written with an empty error."""
    from pt_codegen.sweep import rows

    cols = {"run": [0, 1], "max_e1_after_T2": [1.0, 2.0], "error": ["", ""]}
    for planted in (False, True):
        if planted:
            monkeypatch.setattr(rows, "NO_ERROR", "")
        table, csv = rows.chunk_rows(cols)
        out = tmp_path / str(planted)
        out.mkdir()
        (out / "results.csv").write_text(csv)
        pq.write_table(table, out / "results.parquet")
        if planted:
            with pytest.raises(AssertionError):
                _error_column_is_text(out)
        else:
            _error_column_is_text(out)


@pytest.mark.slow
def test_sigkill_mid_sweep_then_resume_gives_the_same_bytes(tmp_path):
    """SIGKILL to the driver (and its workers) at about 40 % of the runs, then --resume: the
    result files equal an uninterrupted sweep's byte for byte (10,000 runs, chunks of 250)."""
    require_compiler("gcc")
    grid = ["--grid", "plant.a0=2.56e6:3.85e6", "--grid", "controller.k0=3e2:3e4:log", "--grid",
            "sim.noise_std=0:0.01", "--samples", "10000", "--seed", "3", "--chunk", "250", "--workers", "2"]
    whole = tmp_path / "whole"
    assert _sweep(whole, *grid) == 0
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "pt_codegen.cli", *BASE, "--out", str(out), *grid]
    p = subprocess.Popen(cmd, cwd=ROOT, start_new_session=True, stderr=subprocess.DEVNULL)
    t0 = time.time()
    while time.time() - t0 < 600 and len(store.done_ranges(out)) < 16:
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    n = len(store.done_ranges(out))
    assert 16 <= n < 40, n
    assert _sweep(out, *grid, "--resume") == 0
    for f in store.RESULTS:
        assert (out / f).read_bytes() == (whole / f).read_bytes(), f
