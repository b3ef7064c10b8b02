"""A chunk's rows as the result files hold them: an Arrow table (for ``results.parquet``) and its
CSV text (for ``results.csv``).  Made on the worker that ran the chunk, so the driver only
appends them: formatting is the costly part of writing, and it then runs on every worker side by
side instead of in the one driver process."""
from __future__ import annotations

import pandas as pd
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


def chunk_rows(cols: dict) -> tuple[pa.Table, str]:
    """(table, csv) of a chunk's columns (``holds:*`` as nullable booleans, an empty ``error`` as
    :data:`NO_ERROR`); the CSV text has its header line first, which the writer keeps for the
    first chunk only."""
    df = pd.DataFrame(cols)
    df["error"] = [e or NO_ERROR for e in df["error"]]
    for c in df.columns:
        if c.startswith("holds:"):
            df[c] = df[c].astype("boolean")
    table = pa.Table.from_pandas(df, preserve_index=False).replace_schema_metadata(None)
    return table, df.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\n")
