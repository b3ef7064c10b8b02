"""A chunk's rows as the result files hold them: an Arrow table (for ``results.parquet``) and its
CSV text (for ``results.csv``).  Made on the worker that ran the chunk, so the driver only
appends them: formatting is the costly part of writing, and it then runs on every worker side by
side instead of in the one driver process.

Written with pyarrow and the csv module, not pandas: a worker then starts without importing
pandas (0.7 to 0.9 s of every worker's start-up, issue 23 item 3).  The CSV text is pandas'
``to_csv(index=False, float_format="%.17g", lineterminator="\n")`` of the same columns, byte
for byte (``tests/test_sweep.py`` compares them).
"""
from __future__ import annotations

import csv
import io
import math

import numpy as np
import pyarrow as pa

#: How results.csv writes a float: enough digits to read back the very double.
FLOAT_FORMAT = "%.17g"
#: The ``error`` of a run that ran, in both result files.  Not empty: a CSV column of empty
#: fields reads back as float NaN (pandas' default), so an all-empty column would lose its type;
#: "none" is no reader's missing-value marker (pandas' default list has "None", not "none").
NO_ERROR = "none"


def ran(error: str) -> bool:
    """Whether a row's ``error`` (in memory "" or, in the files, :data:`NO_ERROR`) says it ran."""
    return error in ("", NO_ERROR)


def _arrow(name: str, values) -> pa.Array:
    """One column: ``holds:*`` nullable booleans, ``error`` strings, the rest by their values'
    own type (numpy arrays as they are; lists of floats, ints, bools or strings)."""
    if name.startswith("holds:"):
        return pa.array([None if v is None else bool(v) for v in values], type=pa.bool_())
    if name == "error":
        return pa.array([v or NO_ERROR for v in values], type=pa.large_string())
    if isinstance(values, np.ndarray):
        return pa.array(values)
    if values and all(isinstance(v, str) for v in values):
        return pa.array(values, type=pa.large_string())
    return pa.array(values)


def _cell(v) -> str:
    """A value as pandas' to_csv writes it with FLOAT_FORMAT: floats by it (nan empty), None
    empty, bools True/False."""
    if v is None:
        return ""
    if isinstance(v, (float, np.floating)):
        return "" if math.isnan(v) else FLOAT_FORMAT % v
    if isinstance(v, (bool, np.bool_)):
        return "True" if v else "False"
    return str(v)


def chunk_rows(cols: dict) -> tuple[pa.Table, str]:
    """(table, csv) of a chunk's columns (``holds:*`` as nullable booleans, an empty ``error`` as
    :data:`NO_ERROR`); the CSV text has its header line first, which the writer keeps for the
    first chunk only."""
    table = pa.table({name: _arrow(name, values) for name, values in cols.items()})
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(table.column_names)
    writer.writerows(zip(*([_cell(v) for v in col.to_pylist()] for col in table.columns)))
    return table, text.getvalue()
