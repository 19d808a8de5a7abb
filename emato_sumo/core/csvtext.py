"""CSV text of a data frame, the bytes pandas' ``to_csv(index=False)`` writes, made column by column.

pandas formats a float column through numpy's ``astype(str)`` (about 1 us a value) and hands
every row to the ``csv`` module; a run's ``timeseries.csv`` (34 columns, two rows a step) spent
about a quarter of a whole car-following run's wall time there (issue 28). This writer
formats each column of a chunk of rows at once and joins the rows in C: a float64 column
as ``float.__repr__`` writes it (the same shortest round-trip digits as numpy's ``str``: ``0.1``,
``1e-05``, ``-0.0``, ``inf``; natively, with the rows joined there too, by
:mod:`emato_sumo.core.csv_rows` where its library loads, else by ``float.__repr__`` itself
and ``str.join``), NaN as the empty field, integers and booleans by ``str``,
strings as they are (quoted like the ``csv`` module's minimal quoting when they hold a comma or
a double quote), other objects by ``str`` and missing values (``None``, NaN, ``pd.NA``) as
empty. Frames it does not cover (fewer than two columns, column names that are not strings,
extension or date-time dtypes other than strings, text with line breaks) go to pandas itself,
so the output is always pandas' (``tests/core/test_csvtext.py`` compares them).
"""

from __future__ import annotations

import io
import math
import os
from typing import TextIO

import numpy as np
import pandas as pd

from emato_sumo.core import csv_rows

CHUNK_ROWS = 1 << 15  # rows formatted at once: bounds the memory of a large frame's strings
_NEEDS_QUOTES = (",", '"')
_LINE_BREAKS = ("\n", "\r")


def write_csv(frame: pd.DataFrame, handle: TextIO) -> None:
    """Write ``frame`` (no index) to the text ``handle`` (opened with ``newline=""``) as pandas'
    ``frame.to_csv(handle, index=False)`` would."""
    if not _covered(frame):
        frame.to_csv(handle, index=False)
        return
    handle.write(",".join(map(_quoted, frame.columns)) + os.linesep)
    native = csv_rows.library() is not None
    for start in range(0, len(frame), CHUNK_ROWS):
        part = frame.iloc[start:start + CHUNK_ROWS]
        if native:
            handle.write(csv_rows.rows_text([_native_column(part.iloc[:, i]) for i in range(part.shape[1])], os.linesep))
        else:
            columns = [_column_text(part.iloc[:, i]) for i in range(part.shape[1])]
            handle.write(os.linesep.join(map(",".join, zip(*columns))) + os.linesep)


def csv_text(frame: pd.DataFrame) -> str:
    """``frame`` (no index) as CSV text, the string ``frame.to_csv(index=False)`` returns."""
    text = io.StringIO(newline="")
    write_csv(frame, text)
    return text.getvalue()


def _covered(frame: pd.DataFrame) -> bool:
    """Whether this writer reproduces pandas for ``frame``: two columns or more (a row of one
    empty field is quoted), string names, and columns of float64, integers, booleans, strings
    or objects, without line breaks in any text."""
    if frame.shape[1] < 2 or isinstance(frame.columns, pd.MultiIndex) or not all(isinstance(c, str) for c in frame.columns):
        return False
    if any(c in name for name in frame.columns for c in _LINE_BREAKS):
        return False
    for i, dtype in enumerate(frame.dtypes):
        if isinstance(dtype, pd.StringDtype) or dtype == object:
            if _holds(_object_text(frame.iloc[:, i]), _LINE_BREAKS):
                return False
        elif not (isinstance(dtype, np.dtype) and (dtype == np.float64 or dtype.kind in "iub")):
            return False
    return True


def _column_text(column: pd.Series) -> list[str]:
    """The CSV fields of one column (quoted where needed)."""
    values = column.to_numpy()
    if values.dtype == np.float64:
        return _float_text(values)
    if values.dtype == bool:
        return np.where(values, "True", "False").tolist()
    if values.dtype.kind in "iu":
        return list(map(str, values.tolist()))
    fields = _object_text(column)
    return list(map(_quoted, fields)) if _holds(fields, _NEEDS_QUOTES) else fields


def _native_column(column: pd.Series) -> np.ndarray | list[str]:
    """A column as :func:`~emato_sumo.core.csv_rows.rows_text` takes it: float64 values as they
    are (formatted natively), the fields of any other column."""
    values = column.to_numpy()
    return values if values.dtype == np.float64 else _column_text(column)


def _float_text(values: np.ndarray) -> list[str]:
    """Shortest round-trip digits of each value, NaN as the empty field; a column of one
    value (bit for bit: 0.0 and -0.0 differ) is formatted once."""
    if len(values) and (values.view(np.int64) == values.view(np.int64)[0]).all():
        return ["" if math.isnan(values[0]) else repr(float(values[0]))] * len(values)
    missing = np.isnan(values)
    if not missing.any():
        return list(map(float.__repr__, values.tolist()))
    fields = np.full(len(values), "", dtype=object)
    present = ~missing
    fields[present] = list(map(float.__repr__, values[present].tolist()))
    return fields.tolist()


def _object_text(column: pd.Series) -> list[str]:
    """``str`` of each value of a column of strings or objects, the empty field for a missing one."""
    values = column.to_numpy(dtype=object, na_value="").tolist()
    if isinstance(column.dtype, pd.StringDtype):
        return values
    return [v if type(v) is str else str(v) for v in values]


def _holds(fields: list[str], characters: tuple[str, ...]) -> bool:
    """Whether any of ``fields`` holds one of ``characters``."""
    text = "".join(fields)
    return any(c in text for c in characters)


def _quoted(field: str) -> str:
    """``field`` as the ``csv`` module's minimal quoting writes it: in double quotes (doubled
    inside) when it holds a comma or a double quote."""
    if any(c in field for c in _NEEDS_QUOTES):
        return '"' + field.replace('"', '""') + '"'
    return field
