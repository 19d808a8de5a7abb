"""The native CSV rows: each float64 value exactly as ``float.__repr__`` writes it (edge values,
every decade and its neighbours, random bit patterns), rows joined as the Python writer joins
them, and the Python writer in its place, with one warning, where the library is not there."""

from __future__ import annotations

import io
import logging
import shutil

import numpy as np
import pandas as pd
import pytest

from emato_sumo.core import csv_rows, csvtext

SPECIAL = [0.0, -0.0, np.inf, -np.inf, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, -1.7976931348623157e308,
           1e16, 1e-5, 1e-4, 9999999999999998.0, 1e15, 123456789012345.6, 0.1, 0.2, 0.30000000000000004, 1 / 3, 2 / 3, 1.0, -1.5,
           100.0, 1e22, 1e23, 2.0 ** 53, 2.0 ** 53 + 2, 4.35, 0.000123456789012345678]


def native_lines(values: np.ndarray) -> list[str]:
    """The native text of ``values`` as one column, a value a line."""
    return csv_rows.rows_text([values], "\n").split("\n")[:-1]


def python_lines(values: np.ndarray) -> list[str]:
    return ["" if np.isnan(v) else repr(v) for v in values.tolist()]


@pytest.fixture
def native() -> None:
    if shutil.which("g++") is None:
        pytest.skip("needs a C++ compiler (g++)")
    assert csv_rows.library() is not None, "g++ is on the PATH: the library compiles and loads"


def test_the_edge_values_are_written_as_repr_and_nan_empty(native) -> None:
    values = np.array([*SPECIAL, np.nan, -np.nan])
    lines = native_lines(values)
    assert lines == python_lines(values)
    assert lines[:5] == ["0.0", "-0.0", "inf", "-inf", "5e-324"] and lines[9:13] == ["1e+16", "1e-05", "0.0001", "9999999999999998.0"]
    assert lines[-2:] == ["", ""]


def test_every_decade_its_neighbours_and_every_power_of_two_are_written_as_repr(native) -> None:
    decades = np.array([float(f"1e{k}") for k in range(-323, 309)])
    powers = np.ldexp(1.0, np.arange(-1074, 1024))
    around = np.concatenate([decades, powers])
    values = np.concatenate([around, np.nextafter(around, 0.0), np.nextafter(around, np.inf)])
    values = np.concatenate([values, -values])
    assert len(values) > 16000 and native_lines(values) == python_lines(values)


def test_random_bit_patterns_are_written_as_repr(native) -> None:
    values = np.random.default_rng(28).integers(0, 2 ** 64, 400_000, dtype=np.uint64).view(np.float64)  # signs, exponents, mantissas uniform
    values = values[np.isfinite(values)]
    assert len(values) > 399_000 and (values < 0).sum() > 199_000 and (np.abs(values) < 2.2250738585072014e-308).sum() > 50  # subnormals
    assert native_lines(values) == python_lines(values)


def test_rows_of_floats_and_text_are_joined_as_the_python_writer_joins_them(native) -> None:
    floats = np.array([1.5, np.nan, -0.0, 1e-7])
    text = ["a", "", '"b,c"', "é"]
    for line_end in ("\n", "\r\n"):
        expected = "".join(f"{x},{t},{y}{line_end}" for x, t, y in zip(python_lines(floats), text, python_lines(floats[::-1]), strict=True))
        assert csv_rows.rows_text([floats, text, floats[::-1]], line_end) == expected


@pytest.fixture
def fresh_library():
    """The library not yet loaded in this process; loaded anew after the test."""
    csv_rows.library.cache_clear()
    yield
    csv_rows.library.cache_clear()


@pytest.fixture
def without_gxx(fresh_library, monkeypatch) -> None:
    """``g++`` not found on the PATH (the other programs are)."""
    which = shutil.which
    monkeypatch.setattr(shutil, "which", lambda name, *args, **kwargs: None if name == "g++" else which(name, *args, **kwargs))


def test_without_gxx_the_python_writer_writes_the_same_bytes_with_one_warning(without_gxx, caplog) -> None:
    rng = np.random.default_rng(5)
    frame = pd.DataFrame({"x": np.concatenate([SPECIAL, [np.nan], rng.normal(size=500)]), "id": "ego"})
    frame["k"] = np.arange(len(frame))
    with caplog.at_level(logging.WARNING):
        first, second = csvtext.csv_text(frame), csvtext.csv_text(frame)
    assert first == second == frame.to_csv(index=False)
    (warning,) = [r.getMessage() for r in caplog.records]
    assert warning == "no C++ compiler (g++) on the PATH: the CSV writer's float formatting formats in Python (slower)"
    assert csv_rows.library() is None


@pytest.mark.skipif(shutil.which("g++") is None, reason="needs a C++ compiler (g++)")
def test_a_cache_folder_that_cannot_be_written_leaves_the_python_writer(fresh_library, tmp_path, monkeypatch, caplog) -> None:
    """Writing results never fails for the cache: the library is not compiled, the text is the same."""
    (tmp_path / "a_file").write_text("")
    monkeypatch.setenv("EMATO_CACHE", str(tmp_path / "a_file"))
    frame = pd.DataFrame({"x": [0.1, np.nan, 1e300], "y": [1, 2, 3]})
    with caplog.at_level(logging.WARNING):
        text = io.StringIO(newline="")
        csvtext.write_csv(frame, text)
    assert text.getvalue() == frame.to_csv(index=False)
    (warning,) = [r.getMessage() for r in caplog.records]
    assert warning.startswith(f"EMATO_CACHE: the cache folder {tmp_path / 'a_file'}: ")
    assert warning.endswith(f"(set EMATO_CACHE to a folder that can be written): {csv_rows.DESCRIPTION} {csv_rows.FALLBACK}")
