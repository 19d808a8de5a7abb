"""Shared libraries compiled on first use and cached on disk, for any compiled language.

The package compiles code it ships or generates (the NLP functions CasADi writes as C, the
SQP's ``L D L'`` step in C, the CSV writer's float formatting in C++) with a compiler found
on the PATH, described by a :class:`Compiler`. A library is cached in the folder
:func:`library_dir` (under ``$EMATO_CACHE``, default ``~/.cache/emato_sumo``) under a name
its caller keys by a hash of what determines it, so each is compiled once per machine;
:func:`compiled_source` does that for a source file the package ships, keyed by a hash of
its text and the compiler flags (and the CPU, for code built with ``-march=native``).

Libraries are written readable by their owner only, and the SHA-256 of each is recorded
beside it (``<library>.sha256``); a library whose file no longer matches its record (changed,
truncated, or written by something else) is not loaded but compiled again, and so is one that
matches its record but does not load (a junk or foreign file recorded as it is). Processes that
need the same missing library at once (the workers of a sweep on a fresh machine) take turns
on a lock file beside it: one compiles, the others wait and load its result. When the library
cannot be compiled or loaded (no compiler, a compiler error, a cache folder that cannot be
written, a rebuilt library that still does not load) a warning says so and the caller goes
on without it (the NLP functions run uncompiled, the SQP takes CasADi's ``L D L'`` step, the
CSV writer formats in Python).
"""

from __future__ import annotations

import _ctypes
import ctypes
import fcntl
import hashlib
import logging
import os
import shutil
import subprocess
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import TypeVar

from emato_sumo.core.io import (
    CACHE_ENV,
    atomic_path,
    cache_dir,
    file_sha256,
    scratch_dir,
    write_text_atomic,
)

log = logging.getLogger(__name__)

LIBRARY_FOLDER = "nlp"  # in the cache folder (named when it held the NLP's libraries alone)
OWNER_ONLY = 0o600  # file mode of libraries and their records
OWNER_ONLY_DIR = 0o700
HASH_SUFFIX = ".sha256"
LOCK_SUFFIX = ".lock"
NATIVE_FLAG = "-march=native"  # code for the CPU at hand: its libraries are keyed by the CPU too
Loaded = TypeVar("Loaded")


@dataclass(frozen=True)
class Compiler:
    """A compiler that makes a shared library of one source file: ``program *flags SOURCE -o LIBRARY``."""

    language: str  # named in the messages: "C", "C++"
    program: str  # looked up on the PATH
    flags: tuple[str, ...]

    @property
    def build_key(self) -> str:
        """What a library's cache key holds besides its source: the flags and, when they build
        for the CPU at hand (``-march=native``), the target options it selects here
        (:func:`native_target`)."""
        key = " ".join(self.flags)
        return f"{key} {native_target(self.program)}" if NATIVE_FLAG in self.flags else key

    @property
    def rate_file(self) -> str:
        """The file beside the libraries holding the seconds per kB of source the last compile
        in this language on this machine took."""
        return f"compile_s_per_kb_{self.language.lower().replace('+', 'p')}.txt"


@cache
def native_target(program: str) -> str:
    """A hash of the target options ``program -march=native`` selects on this machine (the
    compiler's own listing), so that a cache shared by machines with other CPUs (a cluster's
    home folder) keeps one library per CPU instead of loading one built with instructions this
    CPU lacks; empty when the compiler does not answer."""
    try:
        listing = subprocess.run([program, NATIVE_FLAG, "-Q", "--help=target"], capture_output=True, text=True, check=True,
                                 timeout=60).stdout
    except (OSError, subprocess.SubprocessError):
        return ""
    return hashlib.sha256(listing.encode()).hexdigest()[:12]


def library_dir() -> Path:
    """Folder of the compiled libraries (created owner-only)."""
    folder = cache_dir(LIBRARY_FOLDER)
    folder.mkdir(mode=OWNER_ONLY_DIR, parents=True, exist_ok=True)
    return folder


def compiled_source(source: Path, description: str, compiler: Compiler, symbols: Sequence[str] = (),
                    fallback: str = "is not available") -> Path | None:
    """The cached library of the source file ``source`` (compiled by ``compiler`` on first use;
    keyed by a hash of its text and the compiler's :attr:`~Compiler.build_key`; it loads with :mod:`ctypes` and
    defines ``symbols``), ``None`` when the compiler is not on the PATH, compiling fails or the
    library does not load (the warning says ``description`` then ``fallback``)."""
    key = hashlib.sha256(source.read_bytes() + compiler.build_key.encode()).hexdigest()[:20]
    return cached_library(f"{source.stem}_{key}", lambda folder: Path(shutil.copy(source, folder)), description,
                          lambda library: _loads(library, symbols), fallback, compiler)


def _loads(library: Path, symbols: Sequence[str]) -> Path:
    """``library``, once :mod:`ctypes` has loaded it and found ``symbols`` in it; :class:`OSError` when not."""
    loaded = ctypes.CDLL(str(library))
    missing = [name for name in symbols if not hasattr(loaded, name)]
    if missing:
        _ctypes.dlclose(loaded._handle)  # unmapped: a library rebuilt under the same path then loads anew
        raise OSError(f"{library.name} defines no {', '.join(missing)}")
    return library


def hash_record(library: Path) -> Path:
    """The file recording the SHA-256 of ``library``."""
    return library.with_name(library.name + HASH_SUFFIX)


def is_intact(library: Path) -> bool:
    """True when ``library`` exists and matches its recorded SHA-256."""
    record = hash_record(library)
    if not (library.is_file() and record.is_file()):
        return False
    return record.read_text().strip() == file_sha256(library)


def _load(load: Callable[[Path], Loaded], library: Path) -> tuple[Loaded | None, str]:
    """``load(library)`` and ``""``, or ``None`` and the loader's message when it does not load."""
    try:
        return load(library), ""
    except (OSError, RuntimeError) as exc:  # ctypes' dlopen error; CasADi's (a RuntimeError)
        return None, " ".join(str(exc).split())[:300]


def cached_library(stem: str, write_source: Callable[[Path], Path], description: str, load: Callable[[Path], Loaded],
                   fallback: str, compiler: Compiler) -> Loaded | None:
    """``load`` of the cached shared library ``<stem>.so``, compiled by ``compiler`` from the
    source file ``write_source(folder)`` writes into a scratch folder when it is missing, not
    intact or does not load. ``None``, with a warning that ``description`` then ``fallback``
    (e.g. "runs uncompiled"), when the compiler is not on the PATH or the library cannot be
    compiled, written to the cache or loaded."""
    if shutil.which(compiler.program) is None:
        log.warning("no %s compiler (%s) on the PATH: %s %s", compiler.language, compiler.program, description, fallback)
        return None
    try:
        target = library_dir() / f"{stem}.so"
        unloadable = None  # the SHA-256 of a cached library that matches its record but does not load
        if is_intact(target):
            loaded, error = _load(load, target)
            if not error:
                return loaded
            unloadable = file_sha256(target)
            log.warning("%s matches its recorded SHA-256 but does not load (%s): compiling %s again", target, error, description)
        with _compile_lock(target, description):
            if is_intact(target) and file_sha256(target) != unloadable:  # compiled by another process while this one waited
                loaded, error = _load(load, target)
                if not error:
                    return loaded
            elif target.exists() and unloadable is None:
                log.warning("%s does not match its recorded SHA-256: compiling it again", target)
            if _compile(write_source, description, target, compiler) is None:
                log.warning("%s %s", description, fallback)
                return None
    except OSError as exc:  # a cache folder, lock or scratch folder that cannot be written
        log.warning("cannot write %s (%s): %s %s; make it writable or set %s to another folder",
                    exc.filename or "the cache of compiled libraries", exc.strerror or exc, description, fallback, CACHE_ENV)
        return None
    loaded, error = _load(load, target)
    if error:
        log.warning("%s was compiled but does not load (%s): %s %s", target, error, description, fallback)
        return None
    return loaded


@contextmanager
def _compile_lock(target: Path, description: str) -> Iterator[None]:
    """Hold the exclusive lock of ``target`` (a file beside it; released when the process
    ends, however it ends), waiting for another process that holds it."""
    with open(target.with_name(target.name + LOCK_SUFFIX), "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            log.info("another process is compiling %s: waiting for it", description)
            fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _compile(write_source: Callable[[Path], Path], description: str, target: Path, compiler: Compiler) -> Path | None:
    """Compile the source file ``write_source`` writes into ``target``; ``None`` when the compiler fails."""
    started = time.perf_counter()
    rate_file = target.parent / compiler.rate_file
    with scratch_dir("compile") as work:
        source = write_source(Path(work))
        size_kb = source.stat().st_size / 1024
        log.info("compiling %s (%.0f kB of %s%s) into %s", description, size_kb, compiler.language, _expected(rate_file, size_kb),
                 target.parent)
        try:
            with atomic_path(target) as partial:
                subprocess.run([compiler.program, *compiler.flags, str(source), "-o", str(partial)], capture_output=True, text=True,
                               check=True)
                os.chmod(partial, OWNER_ONLY)
        except subprocess.CalledProcessError as exc:
            log.warning("compiling %s failed: %s", description, exc.stderr.strip()[:500])
            return None
    with atomic_path(hash_record(target)) as partial:
        partial.write_text(file_sha256(target) + "\n")
        os.chmod(partial, OWNER_ONLY)
    elapsed = time.perf_counter() - started
    write_text_atomic(f"{elapsed / size_kb:.6g}\n", rate_file)
    log.info("compiled %s in %.1f s", description, elapsed)
    return target


def _expected(rate_file: Path, size_kb: float) -> str:
    """``, about N s`` from the rate in ``rate_file`` (of the last compile in the language on
    this machine; the time drifts with the machine and its load), or "" before the first."""
    try:
        rate = float(rate_file.read_text())
    except (OSError, ValueError):
        return ""
    return f", about {rate * size_kb:.0f} s at the pace of the last compile here"
