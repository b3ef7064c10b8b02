"""A sweep's output folder: its record, the durable parts of finished chunks, and the results
compacted from them.  The folder is written under the rule of
:func:`pt_codegen.codegen.outfolder.output_folder` (new, empty or pt-codegen's own, its marker
listing every file, locked for the whole run, every file through a temporary one).

* ``sweep.json`` (written first): ``"generated_by": "pt-codegen"``, the options that decide the
  runs (:data:`RECORDED`), the design's fingerprint (its values and the hash of every build's
  sources) and the number of runs.  ``--resume`` compares a command with it and refuses, naming
  the first difference.
* ``parts/runs_<start>_<stop>.parquet``: one finished chunk each (its CSV text in the file's
  metadata), flushed to disk (``fsync``) before it is moved into place, so a part on disk is
  always whole, whatever kills the driver.  Parts are only ever added.
* ``results.parquet`` and ``results.csv``: compacted from the parts in run order at the end (and
  again after ``--resume``).  The parquet file has row groups of :data:`ROW_GROUP` rows whatever
  the chunking, so an interrupted and resumed sweep gives the very bytes of an uninterrupted one.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path
from typing import Callable

import pyarrow as pa
import pyarrow.parquet as pq

from pt_codegen.core.spec import DesignError, shown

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
_PART = re.compile(r"^runs_(\d{9})_(\d{9})\.parquet$")


def check_resume(folder, record: dict | None, resume: bool) -> None:
    """Refuse a sweep into a folder that holds one without ``--resume``, ``--resume`` without a
    sweep to continue, and a folder holding another command's output."""
    where = shown(folder.root, None)
    if record is not None and not resume:
        raise DesignError(f"--out '{where}': already holds a sweep ({RECORD}); --resume continues it (running only its "
                          "missing runs), or give a new folder (nothing is overwritten)")
    if record is None and resume:
        raise DesignError(f"--resume: '{where}' holds no sweep to continue (no {RECORD}); leave out --resume")
    if record is None and folder.files:
        raise DesignError(f"--out '{where}': holds another pt-codegen output ({shown(sorted(folder.files)[0])}), not a "
                          "sweep; give a new or empty folder")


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
    """The design a sweep ran and the code that ran it: the base design's values, every build's
    source hash and the package's code (a --resume by another pt-codegen would mix rows of two
    versions, e.g. other condition columns, into one result)."""
    from pt_codegen.core.derivations import code_fingerprint

    text = repr((ctx.base.scheme, sorted((k, repr(v)) for k, v in ctx.base.values.items()),
                 sorted(src.key for src in ctx.builds.values()), code_fingerprint()))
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


def write_record(folder, options: dict, print_: str, total: int) -> None:
    """Write sweep.json."""
    doc = {MARK_KEY: MARK, "command": "sweep", "options": options, "design": print_, "runs": total}
    write(folder, RECORD, (json.dumps(doc, indent=2, sort_keys=True) + "\n").encode())


def write(folder, name: str, data: bytes | Callable[[Path], None]) -> None:
    """Write ``name`` in the output folder through a temporary file (``data``: the bytes, or a
    function writing the temporary path), flushed to disk before it is moved into place."""
    with folder.temp_path(name) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            data(tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())


#: The parquet metadata key of a part's CSV text.
CSV_KEY = b"pt_codegen_csv"


def write_part(folder, start: int, stop: int, table: pa.Table, csv: str) -> None:
    """One finished chunk, durably: its rows, with their CSV text in the file's metadata."""
    table = table.replace_schema_metadata({CSV_KEY: csv.encode("utf-8")})
    write(folder, f"{PARTS}/runs_{start:09d}_{stop:09d}.parquet", lambda p: pq.write_table(table, p))


def done_ranges(out: Path) -> list[tuple[int, int]]:
    """The (start, stop) of every part on disk, in run order."""
    got = []
    for p in (out / PARTS).glob("runs_*.parquet") if (out / PARTS).is_dir() else ():
        m = _PART.match(p.name)
        if m:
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


def _load(piece) -> tuple[pa.Table, str]:
    """A piece's rows and CSV text: an in-memory (table, csv) pair, or a part's path."""
    if isinstance(piece, tuple):
        return piece
    table = pq.read_table(piece)
    return table.replace_schema_metadata(None), table.schema.metadata[CSV_KEY].decode("utf-8")


def _csv_of(piece) -> str:
    return piece[1] if isinstance(piece, tuple) else pq.read_schema(piece).metadata[CSV_KEY].decode("utf-8")


def compact(folder, pieces: list[tuple[int, object]], annotate: Callable[[pa.Schema], pa.Schema],
            seen: Callable[[pa.Table], None]) -> int:
    """Write results.parquet and results.csv from ``pieces`` ((start, a part's path or an
    in-memory (table, csv) pair), in run order); ``annotate`` adds the field metadata (units),
    ``seen`` sees each piece's table once (the summary's totals).  Returns the rows written."""
    if not pieces:
        return 0
    schemas = [p[0].schema if isinstance(p, tuple) else pq.read_schema(p).remove_metadata() for _, p in pieces]
    schema = annotate(_schema(schemas))
    rows = 0

    def write_parquet(tmp: Path) -> None:
        nonlocal rows
        buf: list[pa.Table] = []
        with pq.ParquetWriter(tmp, schema) as w:
            for _, p in pieces:
                table = _load(p)[0]
                seen(table)
                buf.append(table.cast(schema))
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
                text = _csv_of(p)
                f.write(text if i == 0 else text[text.index("\n") + 1:])

    write(folder, RESULTS[1], write_parquet)
    write(folder, RESULTS[0], write_csv)
    return rows
