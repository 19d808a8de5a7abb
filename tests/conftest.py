"""Test-suite settings."""

import os

# Compiling an NLP problem takes ~15 s; the tests solve the same problems uncompiled
# (identical results): EMATO_COMPILE=0 is the machine-wide default of SolverSettings.compiled,
# which tests/planning/test_nlp.py::test_compiled_functions_give_the_same_solution overrides.
os.environ.setdefault("EMATO_COMPILE", "0")
