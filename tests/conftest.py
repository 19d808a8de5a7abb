"""Test-suite settings."""

import os

# Compiling NLP functions takes ~12 s per problem; tests solve the same problems uncompiled
# (identical results) except tests/test_nlp.py::test_compiled_functions_give_the_same_solution.
os.environ.setdefault("EMATO_COMPILE", "0")
