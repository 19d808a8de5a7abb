"""Compiled NLP functions, cached on disk.

CasADi can emit C code for the functions a solver evaluates (objective, constraints and
their derivatives, the warm-start and check helpers). Compiled once with the system C
compiler and loaded from a shared library, they evaluate several times faster than CasADi's
virtual machine. The library is cached by :mod:`emato_sumo.core.native` (its folder, hash
records, lock and fallback), keyed by a hash of the functions' serialisation and the CPU they
are built for (:attr:`~emato_sumo.core.native.Compiler.build_key`), so each distinct
problem is compiled once per machine and a cached one costs no code generation. Whether to
compile at all is the solver settings' ``compiled``. The package's own C sources (the SQP's
``L D L'`` step, :mod:`emato_sumo.planning.solver.kkt_step`) are compiled by the same
:data:`C_COMPILER` into the same cache (:func:`~emato_sumo.core.native.compiled_source`).
When the library cannot be compiled or loaded a warning says so and the NLP functions run
uncompiled.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import casadi as ca

from emato_sumo.core.native import Compiler, cached_library

UNCOMPILED = "runs uncompiled (several times slower)"  # what happens to NLP functions without their library
# -march=native: the CPU's own instructions (the SQP's median solve about 12 % faster than -O2's,
# issue 28); -ffp-contract=off: no fused multiply-adds, so every result stays bit-identical to -O2's.
C_COMPILER = Compiler("C", "gcc", ("-O3", "-march=native", "-ffp-contract=off", "-fPIC", "-shared"))


def compiled_functions(functions: list[ca.Function], description: str) -> list[ca.Function]:
    """``functions`` compiled into one cached library and loaded from it, or unchanged when no
    C compiler is on the PATH or compiling fails; ``description`` names them in the log
    (e.g. ``"the EMATO-R problem for truck, N = 50"``)."""
    loaded = cached_library(f"nlp_{library_key(functions)}", lambda folder: _generated_source(functions, folder), description,
                            lambda library: [ca.external(f.name(), str(library)) for f in functions], UNCOMPILED, C_COMPILER)
    return functions if loaded is None else loaded


def library_key(functions: list[ca.Function]) -> str:
    """Cache key of the library of ``functions``: a hash of their serialisation (which
    determines the generated C), the compiler's build key (flags and CPU) and CasADi's version
    (its code generator)."""
    digest = hashlib.sha256()
    for function in functions:
        digest.update(function.serialize().encode())
    digest.update((C_COMPILER.build_key + ca.__version__).encode())
    return digest.hexdigest()[:20]


def _generated_source(functions: list[ca.Function], folder: Path) -> Path:
    """The C code of ``functions``, generated into ``folder``."""
    generator = ca.CodeGenerator("nlp.c", {"with_header": False})
    for function in functions:
        generator.add(function)
    generator.generate(f"{folder}{os.sep}")  # the prefix: the folder the C file goes to
    return folder / "nlp.c"
