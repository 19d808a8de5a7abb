"""CSV rows of a chunk of columns in C++ (``csv_rows.cpp``): the float64 columns formatted and
every row joined natively, the text :mod:`emato_sumo.core.csvtext` writes in Python.

A float64 value is written as ``float.__repr__`` writes it (the shortest digits that
round-trip, ``std::to_chars`` of libstdc++, then Python's layout: fixed notation for decimal
exponents from -4 to 15, ``.0`` on an integral value, else ``1e-05``/``1.5e+300`` with at least
two exponent digits; ``inf``, ``-inf``, ``-0.0``), NaN as the empty field; the other columns
come already formatted (``tests/core/test_csv_rows.py`` checks the text against
``float.__repr__``). The library is compiled once per machine by g++ into the cache of
:mod:`emato_sumo.core.native` (libstdc++ linked in, so it loads whatever libstdc++ the process
already holds); without g++ or a library that loads, :func:`library` is ``None`` (one warning
per process) and the writer formats in Python.
"""

from __future__ import annotations

import ctypes
import logging
from collections.abc import Sequence
from functools import cache
from pathlib import Path

import numpy as np

from emato_sumo.core.native import Compiler, compiled_source
from emato_sumo.errors import InputError

log = logging.getLogger(__name__)

SOURCE = Path(__file__).with_name("csv_rows.cpp")
CXX_COMPILER = Compiler("C++", "g++", ("-O2", "-fPIC", "-shared", "-std=c++17", "-static-libstdc++", "-Wl,--exclude-libs,ALL"))
DESCRIPTION = "the CSV writer's float formatting"
FALLBACK = "formats in Python (slower)"
FLOAT_COLUMN, TEXT_COLUMN = 0, 1  # the kinds of columns csv_rows.cpp takes
FLOAT_BYTES = 25  # room for one value's text (24 characters at most: -2.2250738585072014e-308) and its separator


@cache
def library() -> ctypes.CDLL | None:
    """The compiled rows (loaded once per process), ``None`` without g++, a cache folder to
    compile into or a library that loads (with a warning)."""
    try:
        path = compiled_source(SOURCE, DESCRIPTION, CXX_COMPILER, ("csv_rows",), FALLBACK)
    except InputError as exc:  # the cache folder cannot be written: writing results must not fail for it
        log.warning("%s: %s %s", exc, DESCRIPTION, FALLBACK)
        return None
    if path is None:
        return None
    loaded = ctypes.CDLL(str(path))
    loaded.csv_rows.restype = ctypes.c_size_t
    loaded.csv_rows.argtypes = [ctypes.c_size_t, ctypes.c_size_t, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t,
                                ctypes.c_void_p]
    return loaded


def rows_text(columns: Sequence[np.ndarray | list[str]], line_end: str) -> str:
    """The CSV rows of ``columns`` (of equal length; each a float64 array or a list of fields,
    already quoted, without line breaks): fields joined by ``,``, each row ended by ``line_end``.
    Needs :func:`library`."""
    rows = len(columns[0])
    kinds, data, size = [], [], 0
    for column in columns:
        if isinstance(column, np.ndarray):
            values = np.ascontiguousarray(column, dtype=np.float64)
            kinds.append(FLOAT_COLUMN)
            size += FLOAT_BYTES * rows
        else:
            values = np.frombuffer(("\n".join(column) + "\n").encode("utf-8", "surrogatepass"), dtype=np.uint8)
            kinds.append(TEXT_COLUMN)
            size += values.size
        data.append(values)  # held until the call returns
    end = line_end.encode()
    out = np.empty(size + rows * len(end), dtype=np.uint8)
    kind_array = np.array(kinds, dtype=np.intc)
    written = library().csv_rows(rows, len(columns), kind_array.ctypes.data, (ctypes.c_void_p * len(data))(*(d.ctypes.data for d in data)),
                                 end, len(end), out.ctypes.data)
    return out[:written].tobytes().decode("utf-8", "surrogatepass")
