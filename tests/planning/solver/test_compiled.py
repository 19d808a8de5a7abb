"""Compiled NLP libraries and C sources (through :mod:`emato_sumo.core.native`): cached owner-only, loaded only when their
recorded hash matches."""

from __future__ import annotations

import logging
import os
import re
import shutil
import stat
from contextlib import contextmanager

import casadi as ca
import numpy as np
import pytest

from emato_sumo.core import native
from emato_sumo.core.io import file_sha256
from emato_sumo.core.native import compiled_source, hash_record, is_intact, library_dir
from emato_sumo.planning.solver.compiled import (
    C_COMPILER,
    compiled_functions,
    library_key,
)

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs a C compiler")


def function(scale: float) -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function("f", [x], [scale * ca.sumsqr(x) + ca.sin(x[0])])


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("EMATO_CACHE", str(tmp_path))
    return tmp_path


def test_a_compiled_library_is_owner_only_records_its_hash_and_evaluates_the_same(cache, caplog) -> None:
    plain = function(2.0)
    with caplog.at_level(logging.INFO, logger=native.log.name):
        (compiled,) = compiled_functions([plain], "the test function")
    library = library_dir() / f"nlp_{library_key([plain])}.so"
    assert library.parent == cache / "nlp"
    for path in (library, hash_record(library)):
        assert stat.S_IMODE(path.stat().st_mode) == 0o600, f"{path.name} is readable by its owner only"
    assert stat.S_IMODE(library.parent.stat().st_mode) == 0o700
    assert hash_record(library).read_text().strip() == file_sha256(library) and is_intact(library)
    x = np.array([0.3, -1.2, 2.0])
    assert float(compiled(x)) == pytest.approx(float(plain(x)), rel=1e-15)
    messages = [r.getMessage() for r in caplog.records]
    assert any(m.startswith("compiling the test function") and str(cache / "nlp") in m for m in messages), messages
    assert any(m.startswith("compiled the test function in") for m in messages), messages


def test_the_compile_notice_estimates_from_the_last_compile_on_this_machine(cache, caplog) -> None:
    """No fixed figure: the first compile states none, the next one the time the last one's
    rate gives for its size."""
    with caplog.at_level(logging.INFO, logger=native.log.name):
        compiled_functions([function(2.0)], "the first")
        rate = float((library_dir() / C_COMPILER.rate_file).read_text())
        compiled_functions([function(3.0)], "the second")
    first, second = (next(r.getMessage() for r in caplog.records if r.getMessage().startswith(f"compiling the {n}"))
                     for n in ("first", "second"))
    assert re.match(r"compiling the first \(\d+ kB of C\) into ", first), first
    size_kb = float(re.search(r"\((\d+) kB", second).group(1))
    assert rate > 0 and f"kB of C, about {rate * size_kb:.0f} s at the pace of the last compile here) into" in second


def test_a_cached_library_is_loaded_without_compiling(cache, caplog) -> None:
    compiled_functions([function(2.0)], "the test function")
    with caplog.at_level(logging.INFO, logger=native.log.name):
        compiled_functions([function(2.0)], "the test function")
    assert not any("compil" in r.getMessage() for r in caplog.records)


@pytest.mark.parametrize("tampered", ["library", "record", "no record"])
def test_a_library_that_does_not_match_its_hash_is_compiled_again(cache, caplog, tampered: str) -> None:
    plain = function(3.0)
    compiled_functions([plain], "the test function")
    library = library_dir() / f"nlp_{library_key([plain])}.so"
    original = library.read_bytes()
    if tampered == "library":  # a new file under the name (the loaded one stays mapped intact)
        replacement = library.with_suffix(".new")
        replacement.write_bytes(original[:-64] + b"\0" * 64)
        os.replace(replacement, library)
    elif tampered == "record":
        hash_record(library).write_text("0" * 64 + "\n")
    else:
        hash_record(library).unlink()
    assert not is_intact(library)
    with caplog.at_level(logging.INFO, logger=native.log.name):
        (compiled,) = compiled_functions([plain], "the test function")
    assert any(r.getMessage().startswith("compiling the test function") for r in caplog.records), "rebuilt"
    assert is_intact(library) and hash_record(library).read_text().strip() == file_sha256(library)
    assert float(compiled(np.ones(3))) == pytest.approx(float(plain(np.ones(3))), rel=1e-15)


def test_library_key_follows_the_functions() -> None:
    assert library_key([function(2.0)]) == library_key([function(2.0)]), "rebuilt, the same functions hit the cache"
    assert library_key([function(2.0)]) != library_key([function(3.0)])
    assert library_key([function(2.0), function(3.0)]) != library_key([function(3.0), function(2.0)])


def test_the_c_code_is_compiled_in_a_scratch_folder_a_sweep_can_remove(cache, monkeypatch) -> None:
    """The generated C sits in an ``emato_sumo_<pid>_compile_*`` folder while gcc runs (found
    by :func:`io.remove_stale_scratch` when the process is killed), removed after."""
    import subprocess
    import tempfile

    from emato_sumo.core import io

    scratch = cache / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    during = []
    real_run = subprocess.run

    def run_and_look(*args, **kwargs):  # the real compiler runs; we only note the folders beside it
        during.append(sorted(p.name for p in scratch.iterdir()))
        return real_run(*args, **kwargs)

    monkeypatch.setattr(subprocess, "run", run_and_look)
    compiled_functions([function(5.0)], "the test function")
    assert len(during) == 1 and len(during[0]) == 1, during
    assert io._SCRATCH_NAME.match(during[0][0]).group(1) == str(os.getpid()) and during[0][0].split("_")[3] == "compile"
    assert not list(scratch.iterdir())


def test_two_that_need_the_same_library_at_once_compile_it_once(cache, monkeypatch, caplog) -> None:
    """The second caller waits on the lock while the first compiles, then loads its library
    (threads here: each call opens the lock file anew, so they exclude each other as processes do)."""
    import threading

    entered, waiting = threading.Event(), threading.Event()
    real_compile = native._compile

    def compile_once_the_other_waits(*args):
        entered.set()
        assert waiting.wait(10), "the second caller never waited"
        return real_compile(*args)

    class NoteWaiting(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            if "waiting for it" in record.getMessage():
                waiting.set()

    monkeypatch.setattr(native, "_compile", compile_once_the_other_waits)
    note = NoteWaiting()
    native.log.addHandler(note)
    results: dict[str, list] = {}
    first = threading.Thread(target=lambda: results.update(first=compiled_functions([function(7.0)], "the test function")))
    second = threading.Thread(target=lambda: results.update(second=compiled_functions([function(7.0)], "the test function")))
    try:
        with caplog.at_level(logging.INFO, logger=native.log.name):
            first.start()
            assert entered.wait(30)
            second.start()
            first.join(60)
            second.join(60)
    finally:
        native.log.removeHandler(note)
    messages = [r.getMessage() for r in caplog.records]
    assert sum(m.startswith("compiling the test function") for m in messages) == 1, messages
    assert sum(m.startswith("another process is compiling the test function") for m in messages) == 1, messages
    x = np.array([0.5, 0.1, -0.4])
    assert float(results["first"][0](x)) == float(results["second"][0](x)) == pytest.approx(float(function(7.0)(x)), rel=1e-15)


def test_a_c_source_is_compiled_once_into_the_cache_and_a_changed_one_again(cache, tmp_path, caplog) -> None:
    import ctypes

    source = tmp_path / "twice.c"
    source.write_text("double twice(double x) { return 2.0 * x; }\n")
    with caplog.at_level(logging.INFO, logger=native.log.name):
        first = compiled_source(source, "the test source", C_COMPILER)
        again = compiled_source(source, "the test source", C_COMPILER)
    assert first == again and first.parent == cache / "nlp" and first.name.startswith("twice_") and is_intact(first)
    assert sum(r.getMessage().startswith("compiling the test source") for r in caplog.records) == 1, "compiled once"
    twice = ctypes.CDLL(str(first)).twice
    twice.restype, twice.argtypes = ctypes.c_double, [ctypes.c_double]
    assert twice(1.25) == 2.5
    source.write_text("double twice(double x) { return x + x; }\n")
    assert compiled_source(source, "the test source", C_COMPILER) != first, "a changed source is another library"


def test_without_a_compiler_a_c_source_has_no_library(cache, tmp_path, monkeypatch, caplog) -> None:
    source = tmp_path / "twice.c"
    source.write_text("double twice(double x) { return 2.0 * x; }\n")
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with caplog.at_level(logging.WARNING, logger=native.log.name):
        assert compiled_source(source, "the test source", C_COMPILER) is None
    assert any("no C compiler" in r.getMessage() and "the test source" in r.getMessage() for r in caplog.records)


TWICE = "double twice(double x) { return 2.0 * x; }\n"


def foreign_library(tmp_path) -> bytes:
    """A real shared library that defines neither ``f`` nor ``twice`` (gcc, in a scratch folder)."""
    import subprocess

    (tmp_path / "other.c").write_text("double other(double x) { return x - 1.0; }\n")
    subprocess.run(["gcc", "-O2", "-fPIC", "-shared", str(tmp_path / "other.c"), "-o", str(tmp_path / "other.so")], check=True)
    return (tmp_path / "other.so").read_bytes()


def source_library(source):
    """Where :func:`compiled_source` caches the library of ``source``."""
    import hashlib

    key = hashlib.sha256(source.read_bytes() + C_COMPILER.build_key.encode()).hexdigest()[:20]
    return library_dir() / f"{source.stem}_{key}.so"


def record_as_is(library, content: bytes) -> None:
    """``content`` under ``library``'s name with a matching SHA-256 record (never loaded before)."""
    library.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    library.write_bytes(content)
    hash_record(library).write_text(file_sha256(library) + "\n")
    assert is_intact(library)


@pytest.mark.parametrize("content", ["junk", "foreign"])
def test_a_library_that_matches_its_record_but_does_not_load_is_compiled_again(cache, tmp_path, caplog, content: str) -> None:
    plain = function(4.0 if content == "junk" else 4.5)
    library = library_dir() / f"nlp_{library_key([plain])}.so"
    record_as_is(library, b"\x7fELF not a library\n" * 50 if content == "junk" else foreign_library(tmp_path))
    with caplog.at_level(logging.INFO, logger=native.log.name):
        (compiled,) = compiled_functions([plain], "the test function")
    messages = [r.getMessage() for r in caplog.records]
    assert any(m.startswith(f"{library} matches its recorded SHA-256 but does not load (") and m.endswith("compiling the test function again")
               for m in messages), messages
    assert sum(m.startswith("compiling the test function") for m in messages) == 1, messages
    assert is_intact(library) and isinstance(compiled, ca.Function)
    x = np.array([0.3, -1.2, 2.0])
    assert float(compiled(x)) == pytest.approx(float(plain(x)), rel=1e-15)


@pytest.mark.parametrize("content", ["junk", "foreign"])
def test_a_c_source_library_that_matches_its_record_but_does_not_load_is_compiled_again(cache, tmp_path, caplog, content: str) -> None:
    import ctypes

    source = tmp_path / f"twice_{content}.c"
    source.write_text(TWICE)
    library = source_library(source)
    record_as_is(library, b"junk" * 100 if content == "junk" else foreign_library(tmp_path))
    with caplog.at_level(logging.WARNING, logger=native.log.name):
        assert compiled_source(source, "the test source", C_COMPILER, ("twice",)) == library
    assert any(r.getMessage().startswith(f"{library} matches its recorded SHA-256 but does not load (") for r in caplog.records)
    twice = ctypes.CDLL(str(library)).twice
    twice.restype, twice.argtypes = ctypes.c_double, [ctypes.c_double]
    assert twice(1.25) == 2.5 and is_intact(library)


def test_a_c_source_whose_library_never_loads_is_not_available(cache, tmp_path, caplog) -> None:
    """It compiles (an undefined symbol is allowed in a shared library) but does not load, rebuilt or not."""
    source = tmp_path / "unresolved.c"
    source.write_text("extern double nowhere_to_be_found(double);\ndouble twice(double x) { return nowhere_to_be_found(x); }\n")
    with caplog.at_level(logging.WARNING, logger=native.log.name):
        assert compiled_source(source, "the test source", C_COMPILER, ("twice",)) is None
    (warning,) = [r.getMessage() for r in caplog.records]
    assert "was compiled but does not load (" in warning and "nowhere_to_be_found" in warning
    assert warning.endswith("the test source is not available")


@contextmanager
def read_only(folder):
    """``folder`` read-only while the block runs (as root: a read-only bind mount, the file
    system's EROFS; otherwise mode 0500); the folder it is in stays writable."""
    import subprocess

    if os.geteuid() != 0:
        folder.chmod(0o500)
        try:
            yield folder
        finally:
            folder.chmod(0o700)
        return
    if subprocess.run(["mount", "--bind", str(folder), str(folder)], capture_output=True, check=False).returncode != 0:
        pytest.skip("cannot bind-mount a folder read-only here")
    try:
        subprocess.run(["mount", "-o", "remount,ro,bind", str(folder)], check=True, capture_output=True)
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)


def test_a_read_only_library_folder_loads_what_it_holds_and_falls_back_for_the_rest(cache, tmp_path, caplog) -> None:
    source = tmp_path / "twice.c"
    source.write_text(TWICE)
    cached = compiled_source(source, "the test source", C_COMPILER, ("twice",))
    with read_only(library_dir()) as folder, caplog.at_level(logging.WARNING, logger=native.log.name):
        assert compiled_source(source, "the test source", C_COMPILER, ("twice",)) == cached  # an intact library needs no writing
        assert not caplog.records
        plain = function(8.0)
        assert compiled_functions([plain], "the test function") == [plain]
        other = tmp_path / "thrice.c"
        other.write_text("double thrice(double x) { return 3.0 * x; }\n")
        assert compiled_source(other, "the other source", C_COMPILER) is None
    first, second = (r.getMessage() for r in caplog.records)
    assert first.startswith(f"cannot write {folder}/nlp_") and "the test function runs uncompiled (several times slower)" in first
    assert first.endswith("make it writable or set EMATO_CACHE to another folder")
    assert ("Read-only file system" if os.geteuid() == 0 else "Permission denied") in first
    assert second.startswith(f"cannot write {folder}/thrice_") and "the other source is not available" in second


@pytest.mark.sumo
@pytest.mark.slow
def test_an_emato_run_over_a_junk_cached_step_library_rebuilds_it_and_runs(cache, tmp_path, wave_cycle) -> None:
    """A real EMATO-R run (its own process: the step library loads once per process) whose
    cache holds a junk ``kkt_step`` library recorded as it is: rebuilt with a warning, the run
    finishes."""
    import subprocess
    import sys

    from emato_sumo.planning.solver.kkt_step import SOURCE

    library = source_library(SOURCE)
    record_as_is(library, b"junk" * 100)
    (tmp_path / "acc.yaml").write_text(f"kind: acc\nvehicle: truck\ncycle: {wave_cycle}\nwindow: full\nalgorithm: EMATO-R\n"
                                       "acc: {initial_gap_m: 40}\nstop: {time_s: 2}\n")
    done = subprocess.run([sys.executable, "-m", "emato_sumo", str(tmp_path / "acc.yaml"), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, env={**os.environ, "EMATO_CACHE": str(cache)}, check=False)
    assert done.returncode == 0, done.stderr
    assert f"{library} matches its recorded SHA-256 but does not load (" in done.stderr
    assert is_intact(library) and (tmp_path / "out" / "acc" / "single" / "summary.csv").is_file()
