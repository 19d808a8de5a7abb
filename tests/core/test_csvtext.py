"""The column-wise CSV writer against pandas' ``to_csv(index=False)``, the writer whose bytes
the output contract's files had: edge values, every column type a run writes, the frames it
hands to pandas, and real short runs of each kind. Each frame is written by the native rows
where g++ is on the PATH (counted: it is the writer that ran) and again by the Python writer
(the library made unavailable), to the same bytes."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from emato_sumo.core import csv_rows, csvtext, io
from emato_sumo.core.native import Compiler
from emato_sumo.kinds import KINDS
from emato_sumo.kinds.base import RunSetup, road_context
from emato_sumo.study import scenario as scenario_file
from emato_sumo.study.run import execute

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
EDGE_FLOATS = [0.1, 1e-05, 0.0001, 1e16, 9.999999999999999e15, 123456789012345.6, -0.0, 0.0, np.inf, -np.inf, np.nan,
               5e-324, 1.7976931348623157e308, -2.5e-300, 1.0, 3.0, 0.30000000000000004]


def pandas_bytes(frame: pd.DataFrame) -> bytes:
    return frame.to_csv(index=False).encode()


NATIVE = shutil.which("g++") is not None


@pytest.fixture(autouse=True)
def native_chunks(monkeypatch) -> list[int]:
    """The rows of each chunk the native writer wrote during the test (its real function, counted)."""
    chunks: list[int] = []
    real = csv_rows.rows_text

    def counted(columns, line_end: str) -> str:
        chunks.append(len(columns[0]))
        return real(columns, line_end)

    monkeypatch.setattr(csv_rows, "rows_text", counted)
    return chunks


@contextmanager
def python_writer() -> Iterator[None]:
    """The native library unavailable in the block (its compiler not on the PATH): the Python writer writes."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(csv_rows, "CXX_COMPILER", Compiler("C++", "no-such-compiler", ()))
        csv_rows.library.cache_clear()
        try:
            assert csv_rows.library() is None
            yield
        finally:
            csv_rows.library.cache_clear()


def written_bytes(frame: pd.DataFrame, tmp_path: Path) -> bytes:
    """The file the writer writes (natively where g++ is), once checked the same bytes as the Python writer's."""
    content = io.write_csv_atomic(frame, tmp_path / "out.csv").read_bytes()
    with python_writer():
        assert io.write_csv_atomic(frame, tmp_path / "python.csv").read_bytes() == content
    return content


def test_floats_are_written_with_the_shortest_round_trip_digits_and_nan_empty(tmp_path: Path, native_chunks: list[int]) -> None:
    rng = np.random.default_rng(28)
    values = np.concatenate([EDGE_FLOATS, rng.normal(size=2000) * 10.0 ** rng.integers(-30, 30, 2000)])
    frame = pd.DataFrame({"x": values, "nan_half": np.where(np.arange(len(values)) % 2, np.nan, values),
                          "all_nan": np.nan, "zeros": 0.0, "negative_zeros": -0.0, "one": 7.25})
    assert written_bytes(frame, tmp_path) == pandas_bytes(frame)
    assert csvtext.csv_text(frame) == frame.to_csv(index=False)
    assert native_chunks == ([len(frame)] * 2 if NATIVE else [])


def test_every_column_type_a_run_writes_and_quoting_match_pandas(tmp_path: Path, native_chunks: list[int]) -> None:
    n = 7
    frame = pd.DataFrame({
        "ints": np.arange(n) - 3, "unsigned": np.arange(n, dtype=np.uint8), "flags": np.arange(n) % 3 == 0,
        "text": ["a", "b,c", 'say "hi"', "", "plain", "x", ","],
        "missing_text": pd.array(["a", None, "c", None, "e", "f", "g"], dtype="str"),
        "objects": np.array([np.float64(0.1), None, pd.NA, True, np.int64(3), 1.5, "z"], dtype=object),
        "yaml": ["[a, b]", "{k: 1}", "x", "y", "z", "w", "v"],
        'name, with "quotes"': 1.0,
    })
    assert frame["text"].dtype == "str" and frame["objects"].dtype == object
    assert written_bytes(frame, tmp_path) == pandas_bytes(frame)
    assert written_bytes(frame.iloc[:0], tmp_path) == pandas_bytes(frame.iloc[:0]) == b'ints,unsigned,flags,text,missing_text,objects,yaml,"name, with ""quotes"""\n'
    assert native_chunks == ([n] if NATIVE else [])


def test_frames_the_writer_does_not_cover_are_written_by_pandas(tmp_path: Path, native_chunks: list[int]) -> None:
    uncovered = [pd.DataFrame({"only": [np.nan, 1.0]}),  # one empty field alone on a row is quoted
                 pd.DataFrame({"a": ["line\nbreak", "x"], "b": [1, 2]}),
                 pd.DataFrame({0: [1.5], 1: [2.5]}),
                 pd.DataFrame({"a": pd.array([1, None], dtype="Int64"), "b": [1, 2]}),
                 pd.DataFrame({"a": np.float32([0.1, 0.2]), "b": [1, 2]}),
                 pd.DataFrame({"a": pd.to_datetime(["2026-12-24", None]), "b": [1, 2]})]
    for frame in uncovered:
        assert not csvtext._covered(frame)
        assert written_bytes(frame, tmp_path) == pandas_bytes(frame), frame.dtypes
    assert csvtext._covered(pd.DataFrame({"a": [1.5], "b": ["x"]}))
    assert native_chunks == []


def test_a_frame_of_several_chunks_is_written_whole(tmp_path: Path, native_chunks: list[int]) -> None:
    n = csvtext.CHUNK_ROWS * 2 + 3
    frame = pd.DataFrame({"k": np.arange(n), "v": np.sin(np.arange(n)), "id": "ego"})
    content = written_bytes(frame, tmp_path)
    assert content == pandas_bytes(frame) and content.count(b"\n") == n + 1
    assert native_chunks == ([csvtext.CHUNK_ROWS, csvtext.CHUNK_ROWS, 3] if NATIVE else [])


def _setup(path: Path, overrides: list[str]) -> RunSetup:
    loaded = scenario_file.load(path, overrides)
    scenario = loaded.runs[0].scenario
    return RunSetup(scenario, scenario.vehicle_model, road_context(scenario, KINDS[scenario.kind]))


@pytest.mark.parametrize(("name", "overrides"), [("acc_hwfet", ["stop.time_s=3"]), ("png_900m", ["stop.distance_m=150"]),
                                                 ("frenet_3lane", ["stop.distance_m=40"])])
def test_a_short_runs_timeseries_is_written_as_pandas_writes_it(name: str, overrides: list[str], tmp_path: Path,
                                                                native_chunks: list[int]) -> None:
    setup = _setup(SCENARIOS / f"{name}.yaml", overrides)
    frame = KINDS[setup.scenario.kind].simulate(setup, None).timeseries.assign(run_id="run")
    assert len(frame) > 20 and frame["fuel_ml"].notna().any() and frame["solve_ms"].isna().any()
    assert written_bytes(frame, tmp_path) == pandas_bytes(frame)
    assert native_chunks == ([len(frame)] if NATIVE else [])


def test_a_runs_files_and_its_sweep_summary_are_written_as_pandas_writes_them(tmp_path: Path, native_chunks: list[int]) -> None:
    loaded = scenario_file.load(SCENARIOS / "acc_combined.yaml", ["stop.time_s=2", "sweep.vehicle=[truck]", "sweep.slope=[flat]",
                                                                  "sweep.algorithm=[Quintic]", "cycle=[HWFET, NYCC]"])
    summary = execute(loaded.runs[0], "combined", tmp_path)
    assert (tmp_path / "combined" / loaded.runs[0].run_id / "summary.csv").read_bytes() == pandas_bytes(summary)
    assert csvtext.csv_text(pd.concat([summary, summary], ignore_index=True)) == pd.concat([summary, summary]).to_csv(index=False)
    rows = len(pd.read_csv(tmp_path / "combined" / loaded.runs[0].run_id / "timeseries.csv"))
    assert native_chunks == ([rows, 1, 2] if NATIVE else [])  # the timeseries, the summary, the two summaries
