"""Compiled NLP functions, cached on disk.

CasADi can emit C code for the functions a solver evaluates (objective, constraints and
their derivatives, the warm-start and check helpers). Compiled once with the system C
compiler and loaded from a shared library, they evaluate several times faster than CasADi's
virtual machine. The library is cached under ``$EMATO_CACHE`` (default
``~/.cache/emato_sumo``), keyed by a hash of the functions' serialisation, so each distinct
problem is compiled once per machine (about 14 s here) and a cached one costs no code
generation. Set ``EMATO_COMPILE=0`` to skip compilation (the solver then uses the
uncompiled functions).
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from emato_sumo.io import atomic_path, cache_dir

log = logging.getLogger(__name__)

COMPILER_FLAGS = ("-O2", "-fPIC", "-shared")


def library_dir() -> Path:
    """Folder of the compiled libraries."""
    return cache_dir("nlp")


def compilation_enabled() -> bool:
    """False when ``EMATO_COMPILE=0`` or no C compiler is on the PATH."""
    return os.environ.get("EMATO_COMPILE", "1") != "0" and shutil.which("gcc") is not None


def compiled_functions(functions: list[ca.Function]) -> list[ca.Function]:
    """``functions`` compiled into one cached library and loaded from it, or unchanged
    when compilation is disabled or fails."""
    if not compilation_enabled():
        return functions
    library = _library(functions)
    return functions if library is None else [ca.external(f.name(), str(library)) for f in functions]


def library_key(functions: list[ca.Function]) -> str:
    """Cache key of the library of ``functions``: a hash of their serialisation (which
    determines the generated C), the compiler flags and CasADi's version (its code generator)."""
    digest = hashlib.sha256()
    for function in functions:
        digest.update(function.serialize().encode())
    digest.update((" ".join(COMPILER_FLAGS) + ca.__version__).encode())
    return digest.hexdigest()[:20]


def _library(functions: list[ca.Function]) -> Path | None:
    """The cached shared library of ``functions``, generated and compiled on a cache miss;
    ``None`` when the compiler fails."""
    target = library_dir() / f"nlp_{library_key(functions)}.so"
    if target.is_file():
        return target
    with tempfile.TemporaryDirectory(prefix="emato_cg_") as work:
        source = Path(work) / "nlp.c"
        generator = ca.CodeGenerator(source.name, {"with_header": False})
        for function in functions:
            generator.add(function)
        generator.generate(f"{work}{os.sep}")  # the prefix: the folder the C file goes to
        log.info("compiling NLP functions (%d kB of C) to %s", source.stat().st_size // 1024, target)
        try:
            with atomic_path(target) as partial:
                subprocess.run(["gcc", *COMPILER_FLAGS, str(source), "-o", str(partial)], capture_output=True, text=True, check=True)
        except subprocess.CalledProcessError as exc:
            log.warning("compiling the NLP functions failed, using them uncompiled: %s", exc.stderr.strip()[:500])
            return None
        return target
