"""Tests for emato_sumo.world.cycles (drive cycles, resampling, paper windows)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from emato_sumo.errors import InputError
from emato_sumo.world import cycles
from emato_sumo.world.cycles import (
    CYCLE_NAMES,
    CYCLES_ENV,
    PACKAGED_DIR,
    PAPER_INITIAL_GAPS_M,
    PAPER_WINDOWS_S,
    DriveCycle,
    LeaderProfile,
    cycle_file,
    load,
    load_paper_windows,
    read_csv,
    read_mat,
    total_distance_m,
    total_duration_s,
)

MPH = 1609.34 / 3600.0

# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------


def write_mat(path: Path, time_s, speed_mph, **extra) -> Path:
    data = {"cyc_mph": np.column_stack([time_s, speed_mph]).astype(float)}
    data.update(extra)
    scipy.io.savemat(str(path), data)
    return path


def write_csv(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def small_cycle() -> DriveCycle:
    """1 Hz cycle: v = 0, 1, 3, 3 m/s at t = 0, 1, 2, 3 s."""
    return DriveCycle("small", np.array([0.0, 1.0, 2.0, 3.0]), np.array([0.0, 1.0, 3.0, 3.0]))


# --------------------------------------------------------------------------------------------
# constants
# --------------------------------------------------------------------------------------------


def test_constants_cover_all_cycles():
    assert CYCLE_NAMES == ("HWFET", "EUDC", "INDIA_HWY", "INDIA_URBAN", "MANHATTAN", "NYCC",
                           "NYCTRUCK")
    assert set(PAPER_WINDOWS_S) == set(CYCLE_NAMES) == set(PAPER_INITIAL_GAPS_M)
    assert PAPER_WINDOWS_S["HWFET"] == (12, 750)
    assert PAPER_WINDOWS_S["NYCTRUCK"] == (160, 1000)
    assert PAPER_INITIAL_GAPS_M["HWFET"] == 14.25
    assert CYCLES_ENV == "EMATO_CYCLES"
    assert cycles.MPH_TO_MPS == pytest.approx(1609.34 / 3600.0, rel=0, abs=0)


# --------------------------------------------------------------------------------------------
# resampling
# --------------------------------------------------------------------------------------------


def test_resample_hand_computed():
    p = small_cycle().resample(0.5)
    np.testing.assert_allclose(p.time_s, [0.0, 0.5, 1.0, 1.5, 2.0, 2.5])  # t = 3 dropped
    np.testing.assert_allclose(p.v_mps, [0.0, 0.5, 1.0, 2.0, 3.0, 3.0])
    np.testing.assert_allclose(p.s_m, [0.0, 0.25, 0.75, 1.75, 3.25, 4.75])
    np.testing.assert_allclose(p.a_mps2, [0.0, 1.0, 1.0, 2.0, 2.0, 0.0])
    assert p.dt_s == 0.5 and p.name == "small"


def test_resample_identities_random_cycle():
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 101.0)
    v = rng.uniform(0.0, 30.0, t.size)
    p = DriveCycle("r", t, v).resample(0.1)
    assert len(p) == 1000  # arange(0, 100, 0.1): the last second is dropped
    assert p.time_s[-1] == pytest.approx(99.9)
    np.testing.assert_allclose(p.time_s, np.arange(1000) * 0.1)
    np.testing.assert_allclose(p.v_mps, np.interp(p.time_s, t, v))
    np.testing.assert_allclose(p.s_m, np.cumsum(p.v_mps * 0.1))
    assert p.s_m[0] == pytest.approx(0.1 * p.v_mps[0])
    assert p.a_mps2[0] == 0.0
    np.testing.assert_allclose(p.a_mps2[1:], np.diff(p.v_mps) / 0.1)
    # the 1 Hz samples are reproduced on the fine grid
    np.testing.assert_allclose(p.v_mps[::10], v[:-1])


@pytest.mark.parametrize(
    "t_last, dt, n",
    [(3.0, 0.1, 30), (765.0, 0.1, 7650), (3.0, 0.4, 8), (2689.0, 0.1, 26890), (1.0, 0.3, 4)],
)
def test_resample_grid_count_no_float_drift(t_last, dt, n):
    p = DriveCycle("g", np.array([0.0, t_last]), np.array([1.0, 1.0])).resample(dt)
    assert len(p) == n
    assert p.time_s[-1] < t_last


def test_resample_keeps_cycle_clock():
    p = DriveCycle("late", np.array([5.0, 6.0, 7.0]), np.array([2.0, 4.0, 4.0])).resample(0.5)
    np.testing.assert_allclose(p.time_s, [5.0, 5.5, 6.0, 6.5])
    w = p.window(5.5, 6.5)
    np.testing.assert_allclose(w.time_s, [5.5, 6.0, 6.5])
    assert w.distance_m == pytest.approx(p.s_m[3] - p.s_m[1])


def test_resample_bad_dt():
    with pytest.raises(InputError, match="dt_s"):
        small_cycle().resample(0.0)
    with pytest.raises(InputError, match="fewer than 2"):
        small_cycle().resample(5.0)


def test_arrays_are_read_only():
    p = small_cycle().resample(0.5)
    with pytest.raises(ValueError):
        p.s_m[0] = 1.0
    with pytest.raises(ValueError):
        LeaderProfile("x", 0.1, [0.0, 0.1], [0.0], [0.0, 0.0], [0.0, 0.0])


# --------------------------------------------------------------------------------------------
# windows
# --------------------------------------------------------------------------------------------


def test_window_inclusive_hand_computed():
    p = small_cycle().resample(0.5)
    w = p.window(0.5, 2.0)  # i0 = 1, i1 = 4
    np.testing.assert_allclose(w.time_s, [0.5, 1.0, 1.5, 2.0])
    np.testing.assert_allclose(w.s_m, [0.25, 0.75, 1.75, 3.25])  # absolute positions kept
    np.testing.assert_allclose(w.v_mps, [0.5, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(w.a_mps2, [1.0, 1.0, 2.0, 2.0])
    assert w.n_steps == 3
    assert w.distance_m == pytest.approx(3.0)
    assert w.duration_s == pytest.approx(1.0)  # (K - 1) * dt = t[K-1] - t[0]
    whole = p.window(0.0, 2.5)
    assert len(whole) == 6 and whole.distance_m == pytest.approx(4.75)


def test_window_rounds_to_grid():
    p = small_cycle().resample(0.5)
    w = p.window(0.49, 2.01)
    np.testing.assert_allclose(w.time_s, [0.5, 1.0, 1.5, 2.0])


@pytest.mark.parametrize("ts, te", [(0.0, 3.0), (-1.0, 2.0), (2.0, 2.0), (2.0, 1.0),
                                    (0.0, float("nan"))])
def test_window_errors(ts, te):
    p = small_cycle().resample(0.5)
    with pytest.raises(InputError) as exc:
        p.window(ts, te)
    assert "small" in str(exc.value) and "window" in str(exc.value)


def test_paper_window_unknown_name():
    p = small_cycle().resample(0.5)
    with pytest.raises(InputError) as exc:
        p.paper_window()
    msg = str(exc.value)
    assert "small" in msg and "HWFET" in msg and "NYCTRUCK" in msg


def test_paper_window_synthetic_and_file_stem(tmp_path):
    t = np.arange(0.0, 801.0)
    path = write_mat(tmp_path / "CYC_HWFET.mat", t, np.full(t.size, 10.0))
    cyc = load(path)
    assert cyc.name == "CYC_HWFET"  # path-loaded: the file stem
    w = cyc.resample(0.1).paper_window()  # ADVISOR stems are recognised
    assert len(w) == 7381 and w.n_steps == 7380
    assert w.time_s[0] == pytest.approx(12.0) and w.time_s[-1] == pytest.approx(750.0)
    assert w.distance_m == pytest.approx(738.0 * 10 * MPH, abs=1e-6)
    assert w.duration_s == pytest.approx(737.9)


# --------------------------------------------------------------------------------------------
# readers
# --------------------------------------------------------------------------------------------


def test_read_mat_converts_mph(tmp_path):
    path = write_mat(tmp_path / "cyc.mat", [0, 1, 2], [0, 10, 20], ans=np.uint8(1))
    cyc = read_mat(path)
    assert cyc.name == "cyc"
    np.testing.assert_allclose(cyc.time_s, [0, 1, 2])
    np.testing.assert_allclose(cyc.speed_mps, [0, 10 * MPH, 20 * MPH])


def test_read_mat_caches_the_array_by_content(tmp_path, monkeypatch):
    monkeypatch.setenv("EMATO_CACHE", str(tmp_path / "cache"))
    path = write_mat(tmp_path / "cyc.mat", [0, 1, 2], [0, 10, 20])
    first = read_mat(path)
    cached = list((tmp_path / "cache" / "cycles").glob("cyc_*.npy"))
    assert len(cached) == 1
    np.save(cached[0], np.array([[0.0, 0.0], [1.0, 5.0], [2.0, 5.0]]))  # the cache is what a hit reads
    assert read_mat(path).speed_mps[1] == pytest.approx(5 * MPH)
    write_mat(path, [0, 1, 2], [0, 10, 30])  # new content, new entry
    np.testing.assert_allclose(read_mat(path).speed_mps, [0, 10 * MPH, 30 * MPH])
    assert len(list((tmp_path / "cache" / "cycles").glob("cyc_*.npy"))) == 2
    assert first.speed_mps[2] == pytest.approx(20 * MPH)


@pytest.mark.parametrize(
    "time_header, speed_header, factor",
    [
        ("time_s", "speed_mps", 1.0),
        ("time [s]", "v [m/s]", 1.0),
        ("t_s", "speed_m/s", 1.0),
        ("time", "speed_kmh", 1 / 3.6),
        ("time_s", "speed [km/h]", 1 / 3.6),
        ("Time (s)", "kph", 1 / 3.6),
        ("time_s", "speed_mph", MPH),
        ("time_s", "[mph]", MPH),
        ("TIME_S", "Speed [MPH]", MPH),
    ],
)
def test_read_csv_units(tmp_path, time_header, speed_header, factor):
    path = write_csv(tmp_path / "c.csv",
                     f"{time_header},{speed_header}\n0,0\n1,36\n2,72.5\n")
    cyc = read_csv(path)
    assert cyc.name == "c"
    np.testing.assert_allclose(cyc.time_s, [0, 1, 2])
    np.testing.assert_allclose(cyc.speed_mps, np.array([0, 36, 72.5]) * factor)


def test_read_csv_extra_columns_spaces_and_blank_lines(tmp_path):
    path = write_csv(tmp_path / "c.csv",
                     "grade, time_s , speed_kmh\n0.1, 0, 0\n0.2, 1 , 36\n\n")
    cyc = read_csv(path)
    np.testing.assert_allclose(cyc.speed_mps, [0.0, 10.0])


def test_load_csv_and_mat_paths(tmp_path):
    csv_path = write_csv(tmp_path / "mine.csv", "time_s,speed_mps\n0,1\n1,2\n")
    assert load(str(csv_path)).name == "mine"
    assert load(csv_path).name == "mine"
    mat_path = write_mat(tmp_path / "other.mat", [0, 1], [0, 1])
    assert load(str(mat_path)).name == "other"


# --------------------------------------------------------------------------------------------
# names and files
# --------------------------------------------------------------------------------------------


def test_cycle_file_naming(tmp_path):
    for name in CYCLE_NAMES:
        stem = f"CYC_{name}_SAMPLE" if name.startswith("INDIA") else f"CYC_{name}"
        write_mat(tmp_path / f"{stem}.mat", [0, 1], [0, 1])
    assert cycle_file("hwfet", tmp_path) == tmp_path / "CYC_HWFET.mat"
    assert cycle_file("India_Hwy", tmp_path) == tmp_path / "CYC_INDIA_HWY_SAMPLE.mat"
    assert cycle_file("INDIA_URBAN", tmp_path) == tmp_path / "CYC_INDIA_URBAN_SAMPLE.mat"


def test_load_by_name_from_env(tmp_path, monkeypatch):
    write_mat(tmp_path / "CYC_INDIA_HWY_SAMPLE.mat", [0, 1, 2], [0, 5, 0])
    monkeypatch.setenv(CYCLES_ENV, str(tmp_path))
    cyc = load("india_hwy")
    assert cyc.name == "INDIA_HWY"
    np.testing.assert_allclose(cyc.speed_mps, [0, 5 * MPH, 0])
    # an explicit folder wins over the environment variable
    other = tmp_path / "other"
    other.mkdir()
    write_mat(other / "CYC_INDIA_HWY_SAMPLE.mat", [0, 1], [0, 1])
    assert len(load("INDIA_HWY", other).time_s) == 2


def test_without_emato_cycles_the_packaged_csv_files_are_read(monkeypatch):
    for unset in (None, "", "  "):  # unset, empty and blank all mean: the packaged cycles
        if unset is None:
            monkeypatch.delenv(CYCLES_ENV, raising=False)
        else:
            monkeypatch.setenv(CYCLES_ENV, unset)
        for name in CYCLE_NAMES:
            assert cycle_file(name.lower()) == PACKAGED_DIR / f"{name}.csv"
    assert PACKAGED_DIR == Path(cycles.__file__).parent / "data" / "cycles"
    nycc = load("nycc")
    assert nycc.name == "NYCC" and len(nycc.time_s) == 599
    assert (PACKAGED_DIR / "NYCC.csv").read_text().splitlines()[0] == "time_s,speed_mps"


def test_a_folder_may_hold_either_naming_scheme_as_mat_or_csv(tmp_path, monkeypatch):
    """EMATO_CYCLES (or an explicit folder) replaces the packaged cycles; each cycle is the
    first of CYC_<NAME>[_SAMPLE].mat, .csv, <NAME>.csv, <NAME>.mat found there."""
    assert cycles.cycle_file_names("INDIA_URBAN") == (
        "CYC_INDIA_URBAN_SAMPLE.mat", "CYC_INDIA_URBAN_SAMPLE.csv", "INDIA_URBAN.csv", "INDIA_URBAN.mat")
    monkeypatch.setenv(CYCLES_ENV, str(tmp_path))
    write_mat(tmp_path / "HWFET.mat", [0, 1, 2], [0, 10, 0])
    write_csv(tmp_path / "EUDC.csv", "time_s,speed_mps\n0,0\n1,4\n")
    write_csv(tmp_path / "CYC_NYCC.csv", "time_s,speed_kmh\n0,0\n1,36\n")
    write_mat(tmp_path / "CYC_INDIA_HWY_SAMPLE.mat", [0, 1], [0, 1])
    assert load("hwfet").speed_mps[1] == 10 * MPH and load("hwfet").name == "HWFET"
    assert load("EUDC").speed_mps[1] == 4.0
    assert load("NYCC").speed_mps[1] == pytest.approx(10.0) and load("NYCC").name == "NYCC"
    assert load("INDIA_HWY").speed_mps[1] == MPH
    write_csv(tmp_path / "CYC_HWFET.mat.csv", "time_s,speed_mps\n0,0\n1,1\n")  # not a name looked for
    write_csv(tmp_path / "CYC_HWFET.csv", "time_s,speed_mps\n0,0\n1,7\n")  # the ADVISOR stem comes first
    assert cycle_file("HWFET") == tmp_path / "CYC_HWFET.csv" and load("HWFET").speed_mps[1] == 7.0
    write_mat(tmp_path / "CYC_HWFET.mat", [0, 1], [0, 2])  # and .mat before .csv
    assert cycle_file("HWFET") == tmp_path / "CYC_HWFET.mat" and load("HWFET").speed_mps[1] == 2 * MPH



def test_error_unknown_name(tmp_path):
    with pytest.raises(InputError) as exc:
        load("FTP75", tmp_path)
    msg = str(exc.value)
    assert "FTP75" in msg
    for name in CYCLE_NAMES:
        assert name in msg


def test_error_missing_file(tmp_path, monkeypatch):
    monkeypatch.setenv(CYCLES_ENV, str(tmp_path))
    with pytest.raises(InputError) as exc:
        load("EUDC")
    assert str(exc.value) == (
        f"the paper's cycle EUDC is not in EMATO_CYCLES={tmp_path} (looked in {tmp_path} for CYC_EUDC.mat, "
        "CYC_EUDC.csv, EUDC.csv, EUDC.mat); the folder must hold ADVISOR .mat files (variable cyc_mph) or CSV "
        "files under one of these names; unset EMATO_CYCLES to use the packaged cycles")
    with pytest.raises(InputError) as exc:
        load("INDIA_HWY", tmp_path)  # an explicit folder: no word of the environment variable
    assert f"is not in {tmp_path} (looked in {tmp_path} for CYC_INDIA_HWY_SAMPLE.mat," in str(exc.value)
    assert "EMATO_CYCLES" not in str(exc.value)
    for reader in (read_mat, read_csv, load):
        missing = tmp_path / "nothing_here.csv"
        with pytest.raises(InputError) as exc:
            reader(missing)
        assert "nothing_here.csv" in str(exc.value) and "not found" in str(exc.value)


def test_error_unsupported_suffix(tmp_path):
    path = write_csv(tmp_path / "cycle.txt", "time_s,speed_mps\n0,1\n1,1\n")
    with pytest.raises(InputError) as exc:
        load(path)
    assert "cycle.txt" in str(exc.value) and ".csv" in str(exc.value)


# --------------------------------------------------------------------------------------------
# input errors
# --------------------------------------------------------------------------------------------


def test_error_missing_cyc_mph(tmp_path):
    path = tmp_path / "bad.mat"
    scipy.io.savemat(str(path), {"speed": np.zeros((3, 2)), "vc_key_on": np.ones((3, 2))})
    with pytest.raises(InputError) as exc:
        read_mat(path)
    msg = str(exc.value)
    assert "bad.mat" in msg and "cyc_mph" in msg and "speed" in msg and "vc_key_on" in msg
    assert exc.value.key == "cyc_mph"


def test_error_cyc_mph_wrong_shape(tmp_path):
    path = tmp_path / "shape.mat"
    scipy.io.savemat(str(path), {"cyc_mph": np.zeros((4, 3))})
    with pytest.raises(InputError) as exc:
        read_mat(path)
    msg = str(exc.value)
    assert "shape.mat" in msg and "cyc_mph" in msg and "(4, 3)" in msg


def test_error_not_a_mat_file(tmp_path):
    path = write_csv(tmp_path / "fake.mat", "this is not a mat file")
    with pytest.raises(InputError, match="fake.mat"):
        read_mat(path)


def test_error_non_monotonic_time_mat(tmp_path):
    path = write_mat(tmp_path / "mono.mat", [0, 1, 2, 2, 3], [0, 1, 1, 1, 0])
    with pytest.raises(InputError) as exc:
        read_mat(path)
    msg = str(exc.value)
    assert "mono.mat" in msg and "cyc_mph" in msg and "strictly increasing" in msg
    assert "row 4" in msg and "time 2 s" in msg


def test_error_non_monotonic_time_csv(tmp_path):
    path = write_csv(tmp_path / "mono.csv", "time_s,speed_mps\n0,0\n2,1\n1,1\n")
    with pytest.raises(InputError) as exc:
        read_csv(path)
    msg = str(exc.value)
    assert "mono.csv" in msg and "time_s" in msg and "row 3" in msg and "time 1 s" in msg


def test_error_negative_speed(tmp_path):
    path = write_csv(tmp_path / "neg.csv", "time_s,speed_kmh\n0,0\n1,5\n2,-3.5\n3,-1\n")
    with pytest.raises(InputError) as exc:
        read_csv(path)
    msg = str(exc.value)
    assert "neg.csv" in msg and "speed_kmh" in msg and "-3.5 km/h" in msg and "time 2 s" in msg
    path = write_mat(tmp_path / "neg.mat", [0, 1, 2], [0, -2, 0])
    with pytest.raises(InputError) as exc:
        read_mat(path)
    msg = str(exc.value)
    assert "neg.mat" in msg and "cyc_mph" in msg and "-2 mph" in msg and "time 1 s" in msg


@pytest.mark.parametrize("cell", ["nan", "abc", "", "inf"])
def test_error_nan_csv(tmp_path, cell):
    path = write_csv(tmp_path / "nan.csv", f"time_s,speed_mps\n0,0\n1,{cell}\n2,0\n")
    with pytest.raises(InputError) as exc:
        read_csv(path)
    msg = str(exc.value)
    assert "nan.csv" in msg and "speed_mps" in msg and "row 2" in msg and "finite" in msg


def test_error_nan_mat(tmp_path):
    path = write_mat(tmp_path / "nan.mat", [0, 1, 2], [0, np.nan, 0])
    with pytest.raises(InputError) as exc:
        read_mat(path)
    msg = str(exc.value)
    assert "nan.mat" in msg and "cyc_mph" in msg and "row 2" in msg


def test_error_too_few_samples(tmp_path):
    path = write_csv(tmp_path / "one.csv", "time_s,speed_mps\n0,0\n")
    with pytest.raises(InputError, match="at least 2 samples") as exc:
        read_csv(path)
    assert "one.csv" in str(exc.value)


@pytest.mark.parametrize("header", ["speed", "speed [ft/s]", "v_knots"])
def test_error_unknown_speed_unit(tmp_path, header):
    path = write_csv(tmp_path / "unit.csv", f"time_s,{header}\n0,0\n1,1\n")
    with pytest.raises(InputError) as exc:
        read_csv(path)
    msg = str(exc.value)
    assert "unit.csv" in msg and header in msg and "unit" in msg
    assert "speed_kmh" in msg and "speed_mph" in msg and "speed_mps" in msg  # accepted headers


def test_error_no_speed_column(tmp_path):
    path = write_csv(tmp_path / "nospeed.csv", "time_s,grade\n0,0\n1,1\n")
    with pytest.raises(InputError) as exc:
        read_csv(path)
    msg = str(exc.value)
    assert "nospeed.csv" in msg and "column speed" in msg and "grade" in msg


@pytest.mark.parametrize(
    "header, culprit",
    [("time_s,speed_kmh,speed_mph", "speed_mph"), ("time_s,speed_kmh_mph", "speed_kmh_mph")],
)
def test_error_ambiguous_speed_unit(tmp_path, header, culprit):
    path = write_csv(tmp_path / "amb.csv", f"{header}\n" + "\n".join(
        ",".join(["0"] * len(header.split(","))) for _ in range(2)))
    with pytest.raises(InputError) as exc:
        read_csv(path)
    msg = str(exc.value)
    assert "amb.csv" in msg and culprit in msg and ("ambiguous" in msg or "several" in msg)


@pytest.mark.parametrize(
    "header, expected",
    [("speed_mps,grade", "no time column"), ("time_s,t_s,speed_mps", "several time columns"),
     ("time [min],speed_mps", "time [min]")],
)
def test_error_time_column(tmp_path, header, expected):
    path = write_csv(tmp_path / "time.csv", f"{header}\n" + "\n".join(
        ",".join([str(i)] * len(header.split(","))) for i in range(2)))
    with pytest.raises(InputError) as exc:
        read_csv(path)
    msg = str(exc.value)
    assert "time.csv" in msg and expected in msg


def test_error_empty_csv(tmp_path):
    with pytest.raises(InputError, match="empty.csv"):
        read_csv(write_csv(tmp_path / "empty.csv", ""))


# --------------------------------------------------------------------------------------------
# the real ADVISOR files
# --------------------------------------------------------------------------------------------

PAPER_WINDOW_FIGURES = {
    "HWFET": (16377.83, 737.9),
    "EUDC": (6873.18, 343.9),
    "INDIA_HWY": (11469.31, 849.9),
    "INDIA_URBAN": (5972.14, 844.9),
    "MANHATTAN": (2172.42, 719.9),
    "NYCC": (1786.87, 499.9),
    "NYCTRUCK": (3280.70, 839.9),
}


@pytest.fixture(scope="module")
def real_windows() -> list[LeaderProfile]:
    """The paper's seven windows, from the packaged cycles."""
    return load_paper_windows()


def test_real_paper_windows(real_windows):
    assert [p.name for p in real_windows] == list(CYCLE_NAMES)
    for p in real_windows:
        distance, duration = PAPER_WINDOW_FIGURES[p.name]
        assert p.distance_m == pytest.approx(distance, abs=0.01), p.name
        assert p.duration_s == pytest.approx(duration, abs=1e-9), p.name
        ts, te = PAPER_WINDOWS_S[p.name]
        assert p.n_steps == round((te - ts) / 0.1)


def test_real_totals(real_windows):
    assert total_distance_m(real_windows) == pytest.approx(47932.45, abs=0.01)
    assert total_duration_s(real_windows) == pytest.approx(4836.3, abs=1e-9)
    without_eudc = [p for p in real_windows if p.name != "EUDC"]
    assert total_distance_m(without_eudc) == pytest.approx(41059.28, abs=0.01)
    assert total_duration_s(without_eudc) == pytest.approx(4492.4, abs=1e-9)


def test_real_leader_start_states(real_windows):
    """Leader position / speed at ts (docs/method.md section 4.3)."""
    start = {p.name: (p.s_m[0], p.v_mps[0]) for p in real_windows}
    assert start["HWFET"] == pytest.approx((61.55, 11.53), abs=0.005)
    assert start["NYCC"] == pytest.approx((111.57, 1.12), abs=0.005)


def test_real_load_by_name_env(advisor_cycles, monkeypatch):
    """EMATO_CYCLES at the ADVISOR folder: its .mat files replace the packaged CSV files."""
    monkeypatch.setenv(CYCLES_ENV, str(advisor_cycles))
    assert cycle_file("india_urban") == advisor_cycles / "CYC_INDIA_URBAN_SAMPLE.mat"
    cyc = load("hwfet")
    assert cyc.name == "HWFET"
    assert len(cyc.time_s) == 766
    profile = cyc.resample()
    assert len(profile) == 7650 and profile.time_s[-1] == pytest.approx(764.9)
    indian = load("INDIA_HWY")
    assert indian.name == "INDIA_HWY" and len(indian.time_s) == 882


@pytest.mark.parametrize("name", CYCLE_NAMES)
def test_the_packaged_cycles_are_the_advisor_samples_bit_for_bit(advisor_cycles, name):
    packaged, advisor = load(name), load(name, advisor_cycles)
    assert cycle_file(name).suffix == ".csv" and cycle_file(name, advisor_cycles).suffix == ".mat"
    assert np.array_equal(packaged.time_s, advisor.time_s)
    assert np.array_equal(packaged.speed_mps, advisor.speed_mps)
    ours, theirs = packaged.resample(), advisor.resample()
    for field in ("time_s", "s_m", "v_mps", "a_mps2"):
        assert np.array_equal(getattr(ours, field), getattr(theirs, field)), field
    assert ours.paper_window().distance_m == theirs.paper_window().distance_m


def test_the_conversion_script_reproduces_the_packaged_files(advisor_cycles):
    """tools/convert_cycles.py --check: the packaged files are byte for byte what the
    conversion of the .mat files writes, and load bit-identically."""
    script = Path(__file__).resolve().parents[2] / "tools" / "convert_cycles.py"
    done = subprocess.run([sys.executable, str(script), str(advisor_cycles), "--check"], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert [line.split()[0] for line in lines] == list(CYCLE_NAMES)
    assert all(line.endswith("bit-identical") for line in lines)
    assert lines[0].split()[1:3] == ["766", "samples"]


def test_the_provenance_file_names_every_cycle_and_quotes_advisors_licence():
    text = (PACKAGED_DIR / "PROVENANCE.md").read_text(encoding="utf-8")
    assert sorted(p.stem for p in PACKAGED_DIR.glob("*.csv")) == sorted(CYCLE_NAMES)
    for name in CYCLE_NAMES:
        stem = f"CYC_{name}_SAMPLE" if name.startswith("INDIA") else f"CYC_{name}"
        assert f"| {name} | `{stem}.mat` |" in text, name
    licence = text.split("```text\n")[1].split("```")[0]
    assert licence.startswith("Copyright (C) 2002-2011 Alliance for Sustainable Energy, LLC, Inc.\nAll Rights Reserved.\n")
    assert '"ADVISOR (R) Software," which is a registered trademark' in licence
    assert licence.endswith("NEGLIGENCE  OR  OTHER  TORTIOUS  CLAIM  BASED  UPON  THE  ACCESS, USE OR\nPERFORMANCE OF THIS SOFTWARE.\n")
    assert len(licence) == 1906  # the length of advisor/license.txt in the repository it is quoted from
    assert "sateesh12/impact-of-uc-on-li-ion" in text and "advisor/license.txt" in text
