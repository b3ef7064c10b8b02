"""A sweep's output folder: its record, the durable parts of finished chunks, and the results
compacted from them.

* ``sweep.json`` (written first, under the folder's lock): ``"generated_by": "pt-codegen"``, the
  options that decide the runs (:data:`RECORDED`), the design's fingerprint (its values and the
  hash of every build's sources) and the number of runs.  ``--resume`` compares a command with it
  and refuses, naming the first difference.
* ``parts/runs_<start>_<stop>.parquet`` and ``.csv``: one finished chunk each, written to a
  temporary file (``tempfile`` in the same folder), flushed to disk (``fsync``) and renamed into
  place, so a part on disk is always whole, whatever kills the driver.  Parts are only ever added.
* ``results.parquet`` and ``results.csv``: compacted from the parts in run order at the end (and
  again after ``--resume``), each written to a temporary file and renamed.  The parquet file has
  row groups of :data:`ROW_GROUP` rows whatever the chunking, so an interrupted and resumed sweep
  gives the very bytes of an uninterrupted one.
"""
from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import tempfile
from pathlib import Path
from typing import Callable, Iterator

import pyarrow as pa
import pyarrow.parquet as pq

from pt_codegen.design.spec import DesignError, shown

RESULTS = ("results.csv", "results.parquet")
RECORD = "sweep.json"
PARTS = "parts"
MARK_KEY, MARK = "generated_by", "pt-codegen"
#: Rows per row group of results.parquet (independent of the chunking).
ROW_GROUP = 65536
#: The options whose values decide a sweep's runs and rows (the rest -- workers, chunk, out,
#: plots, progress -- change how it runs, not what it computes).
RECORDED = ("design", "preset", "design_file", "discretization", "controller", "delay", "precision", "grid",
            "samples", "seed", "retune", "plant", "substeps", "traces", "conditions")
LOCK = ".sweep.lock"
#: What a sweep folder may hold besides the files its record lists.
OWN = (RECORD, LOCK, PARTS, "traces", *RESULTS, "summary.md")
_PART = re.compile(r"^runs_(\d{9})_(\d{9})\.parquet$")


def open_folder(out: Path, resume: bool) -> tuple[int, dict | None]:
    """Make or open the output folder and lock it for this process (``fcntl.flock``, held until
    the process ends): (the lock's file descriptor, the folder's sweep record or None).  Refused
    (DesignError naming the folder or file): a path that is not a folder or cannot be made, a
    folder another sweep holds, a folder with files pt-codegen did not make, a sweep without
    ``--resume``, ``--resume`` without a sweep to continue.  A refused folder is left as it was."""
    import fcntl

    where = shown(out, None)
    made = False
    try:
        out.mkdir(parents=True, exist_ok=True)
        if not out.is_dir() or out.is_symlink():
            raise FileExistsError(errno.EEXIST, "exists and is not a folder", str(out))
        try:
            fd = os.open(out / LOCK, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
            made = True
        except FileExistsError:
            fd = os.open(out / LOCK, os.O_RDWR | os.O_NOFOLLOW)
    except OSError as exc:
        raise DesignError(f"--out '{where}': cannot be used as the output folder ({exc.strerror or exc})") from None

    def refuse(text: str) -> DesignError:
        os.close(fd)
        if made:
            _unlink(str(out / LOCK))
        return DesignError(text)

    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        raise refuse(f"--out '{where}': another pt-codegen sweep is writing into it (its lock {LOCK} is held); "
                     "wait for it, or give another folder") from None
    record = read_record(out)
    listed = set(record.get("files", [])) if record else set()
    allowed = (set(OWN) | listed) if record else {LOCK}
    foreign = sorted(p.name for p in out.iterdir() if p.name not in allowed)
    if foreign:
        raise refuse(f"--out '{where}': holds {shown(foreign[0])}, which pt-codegen did not make "
                     f"({len(foreign)} such entr{'y' if len(foreign) == 1 else 'ies'}); nothing is overwritten: give an "
                     "empty or new folder")
    if record is not None and not resume:
        raise refuse(f"--out '{where}': already holds a sweep ({RECORD}); --resume continues it (running only its "
                     "missing runs), or give a new folder (nothing is overwritten)")
    if record is None and resume:
        raise refuse(f"--resume: '{where}' holds no sweep to continue (no {RECORD}); leave out --resume")
    return fd, record


def list_files(out: Path, names: list[str]) -> None:
    """Add ``names`` (files this sweep wrote, e.g. its PNGs) to the record's list."""
    record = read_record(out) or {}
    record["files"] = sorted(set(record.get("files", [])) | set(names))
    atomic_write(out / RECORD, (json.dumps(record, indent=2, sort_keys=True) + "\n").encode())


def _option(name: str) -> str:
    return name if name == "design" else "--" + name.replace("_", "-")


def recorded_options(args) -> dict:
    """The :data:`RECORDED` options of a command (``design_file`` with its content's hash)."""
    out = {k: getattr(args, k, None) for k in RECORDED}
    if out["design_file"]:
        try:
            data = Path(out["design_file"]).read_bytes()
        except OSError:
            data = b""
        out["design_file"] = [out["design_file"], hashlib.sha256(data).hexdigest()]
    return out


def fingerprint(ctx) -> str:
    """The design a sweep ran: the base design's values and every build's source hash."""
    text = repr((ctx.base.scheme, sorted((k, repr(v)) for k, v in ctx.base.values.items()),
                 sorted(src.key for src in ctx.builds.values())))
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def read_record(out: Path) -> dict | None:
    """The folder's sweep record, or None when it holds none that pt-codegen wrote."""
    try:
        data = json.loads((out / RECORD).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get(MARK_KEY) == MARK else None


def check_same(record: dict, options: dict, out: Path) -> None:
    """Refuse (DesignError naming the first difference) a ``--resume`` whose command differs
    from the recorded one."""
    old = record.get("options", {})
    for k in RECORDED:
        if json.loads(json.dumps(options.get(k))) != old.get(k):
            raise DesignError(f"--resume: {_option(k)} differs from the sweep recorded in '{shown(out / RECORD, None)}' "
                              f"(recorded {shown(old.get(k))}, given {shown(options.get(k))}); give the recorded "
                              "options, or a new --out")


def check_design(record: dict, print_: str, out: Path) -> None:
    """Refuse a ``--resume`` whose design (values, generated code) differs from the recorded one."""
    if record.get("design") != print_:
        raise DesignError(f"--resume: the design differs from the one recorded in '{shown(out / RECORD, None)}' "
                          f"(fingerprint {shown(record.get('design'))}, now {print_}: a design file, preset or "
                          "pt-codegen version changed); give a new --out")


def write_record(out: Path, options: dict, print_: str, total: int) -> None:
    """Write sweep.json (atomically)."""
    doc = {MARK_KEY: MARK, "command": "sweep", "options": options, "design": print_, "runs": total, "files": []}
    atomic_write(out / RECORD, (json.dumps(doc, indent=2, sort_keys=True) + "\n").encode())


def atomic_write(path: Path, data: bytes | Callable[[Path], None]) -> None:
    """Write ``path`` through a temporary file in its folder (``data``: the bytes, or a function
    writing the temporary path), flushed to disk, then renamed into place.  An OSError names
    ``path`` (a full disk says which file)."""
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # as open() would make it (mkstemp's files are 0600)
        with os.fdopen(fd, "wb") as f:
            if isinstance(data, bytes):
                f.write(data)
        if not isinstance(data, bytes):
            data(Path(tmp))
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        _unlink(tmp)
        raise OSError(exc.errno or errno.EIO, exc.strerror or str(exc), str(path)) from None
    except BaseException:
        _unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _umask()


def _unlink(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def write_part(out: Path, start: int, stop: int, table: pa.Table, csv: str) -> None:
    """One finished chunk, durably: its CSV part, then its parquet part (whose presence marks
    the chunk done)."""
    parts = out / PARTS
    parts.mkdir(exist_ok=True)
    stem = f"runs_{start:09d}_{stop:09d}"
    atomic_write(parts / f"{stem}.csv", csv.encode("utf-8"))
    atomic_write(parts / f"{stem}.parquet", lambda p: pq.write_table(table, p))


def done_ranges(out: Path) -> list[tuple[int, int]]:
    """The (start, stop) of every part on disk, in run order."""
    got = []
    for p in (out / PARTS).glob("runs_*.parquet") if (out / PARTS).is_dir() else ():
        m = _PART.match(p.name)
        if m and (out / PARTS / p.name.replace(".parquet", ".csv")).is_file():
            got.append((int(m[1]), int(m[2])))
    return sorted(got)


def missing(total: int, done: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """The ranges of runs 0..total-1 that no part covers."""
    gaps, at = [], 0
    for s, e in done:
        if s > at:
            gaps.append((at, s))
        at = max(at, e)
    if at < total:
        gaps.append((at, total))
    return gaps


def _schema(tables: list[pa.Schema]) -> pa.Schema:
    """One schema for every part: a column's first type that is not null."""
    fields = []
    for i, f in enumerate(tables[0]):
        typ = next((s.field(i).type for s in tables if not pa.types.is_null(s.field(i).type)), f.type)
        fields.append(pa.field(f.name, typ))
    return pa.schema(fields)


def compact(out: Path, pieces: list[tuple[int, object]], annotate: Callable[[pa.Schema], pa.Schema],
            seen: Callable[[pa.Table], None]) -> int:
    """Write results.parquet and results.csv from ``pieces`` ((start, part path stem or an
    in-memory (table, csv) pair) in run order); ``annotate`` adds the field metadata (units),
    ``seen`` sees each piece's table (the summary's totals).  Returns the rows written."""
    def load(piece) -> tuple[pa.Table, str]:
        if isinstance(piece, tuple):
            return piece
        return pq.read_table(f"{piece}.parquet"), Path(f"{piece}.csv").read_text(encoding="utf-8")

    schemas = [load(p)[0].schema if isinstance(p, tuple) else pq.read_schema(f"{p}.parquet") for _, p in pieces]
    if not pieces:
        return 0
    schema = annotate(_schema(schemas))
    rows = 0

    def write_parquet(tmp: Path) -> None:
        nonlocal rows
        buf: list[pa.Table] = []
        with pq.ParquetWriter(tmp, schema) as w:
            for table in _tables(pieces, load, schema, seen):
                buf.append(table)
                rows += table.num_rows
                if sum(t.num_rows for t in buf) >= ROW_GROUP:
                    whole = pa.concat_tables(buf)
                    cut = whole.num_rows - whole.num_rows % ROW_GROUP
                    w.write_table(whole.slice(0, cut), row_group_size=ROW_GROUP)
                    buf = [whole.slice(cut)]
            if buf and sum(t.num_rows for t in buf):
                w.write_table(pa.concat_tables(buf), row_group_size=ROW_GROUP)

    def write_csv(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            for i, (_, p) in enumerate(pieces):
                text = load(p)[1]
                f.write(text if i == 0 else text[text.index("\n") + 1:])

    atomic_write(out / RESULTS[1], write_parquet)
    atomic_write(out / RESULTS[0], write_csv)
    return rows


def _tables(pieces, load, schema: pa.Schema, seen) -> Iterator[pa.Table]:
    for _, p in pieces:
        table = load(p)[0]
        seen(table)
        yield table.cast(schema)
