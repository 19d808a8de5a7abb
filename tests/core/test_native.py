"""The cache of compiled libraries for any language: a C++ source compiled by its own compiler
and flags, its compile time kept apart from C's (the NLP's estimate reads C's), the missing
compiler named with its language. (The cache's records, lock and rebuilds:
tests/planning/solver/test_compiled.py, through the NLP and C sources.)"""

from __future__ import annotations

import ctypes
import logging
import shutil

import pytest

from emato_sumo.core import native
from emato_sumo.core.native import Compiler, compiled_source, is_intact, library_dir

GCC = Compiler("C", "gcc", ("-O2", "-fPIC", "-shared"))
GXX = Compiler("C++", "g++", ("-O2", "-fPIC", "-shared", "-std=c++17"))
HALF = '#include <charconv>\nextern "C" int half_text(double x, char* out) { return std::to_chars(out, out + 32, x / 2).ptr - out; }\n'


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("EMATO_CACHE", str(tmp_path))
    return tmp_path


@pytest.mark.skipif(shutil.which("g++") is None or shutil.which("gcc") is None, reason="needs gcc and g++")
def test_a_cpp_source_is_compiled_by_its_compiler_and_timed_apart_from_c(cache, tmp_path, caplog) -> None:
    cpp, c = tmp_path / "half.cpp", tmp_path / "twice.c"
    cpp.write_text(HALF)
    c.write_text("double twice(double x) { return 2.0 * x; }\n")
    with caplog.at_level(logging.INFO, logger=native.log.name):
        library = compiled_source(cpp, "the test C++", GXX, ("half_text",))
        compiled_source(c, "the test C", GCC, ("twice",))
    assert library is not None and library.parent == library_dir() == cache / "nlp" and is_intact(library)
    half, out = ctypes.CDLL(str(library)).half_text, ctypes.create_string_buffer(32)
    half.restype, half.argtypes = ctypes.c_int, [ctypes.c_double, ctypes.POINTER(ctypes.c_char)]
    size = half(0.2, out)
    assert out.raw[:size] == b"0.1"
    messages = [r.getMessage() for r in caplog.records]
    assert any(m.startswith("compiling the test C++ (") and " kB of C++) into " in m for m in messages), messages
    assert any(m.startswith("compiling the test C (") and " kB of C) into " in m for m in messages), messages
    assert GXX.rate_file != GCC.rate_file and (library_dir() / GXX.rate_file).is_file() and (library_dir() / GCC.rate_file).is_file()


def test_a_missing_compiler_is_named_with_its_language(cache, tmp_path, caplog) -> None:
    source = tmp_path / "half.cpp"
    source.write_text(HALF)
    with caplog.at_level(logging.WARNING, logger=native.log.name):
        assert compiled_source(source, "the test C++", Compiler("C++", "no-such-compiler", ()), fallback="runs slower") is None
    assert [r.getMessage() for r in caplog.records] == ["no C++ compiler (no-such-compiler) on the PATH: the test C++ runs slower"]
    assert not (cache / "nlp").exists(), "nothing written to the cache"


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_code_built_for_this_cpu_is_keyed_by_the_cpu(cache, tmp_path, monkeypatch) -> None:
    """With ``-march=native`` a library belongs to the CPU: a cache shared with a machine whose
    compiler selects other target options holds a library of its own for it; without the flag
    the key is the flags alone."""
    native_gcc = Compiler("C", "gcc", ("-O2", native.NATIVE_FLAG, "-fPIC", "-shared"))
    source = tmp_path / "twice.c"
    source.write_text("double twice(double x) { return 2.0 * x; }\n")
    here = native.native_target("gcc")
    assert len(here) == 12 and int(here, 16) >= 0, "gcc lists the target options -march=native selects"
    assert native_gcc.build_key.endswith(" " + here) and GCC.build_key == "-O2 -fPIC -shared"
    library = compiled_source(source, "the test C", native_gcc, ("twice",))
    monkeypatch.setattr(native, "native_target", lambda program: "0123456789ab")  # another CPU
    elsewhere = compiled_source(source, "the test C", native_gcc, ("twice",))
    assert library is not None and elsewhere is not None and elsewhere != library
    assert compiled_source(source, "the test C", GCC) == compiled_source(source, "the test C", GCC), "no CPU in the flags' key"


def test_a_compiler_that_lists_no_target_leaves_the_cpu_out_of_the_key() -> None:
    assert native.native_target.__wrapped__("false") == ""  # exits 1: no listing (uncached: the process's answers stay)
    assert native.native_target.__wrapped__("no-such-compiler") == ""
