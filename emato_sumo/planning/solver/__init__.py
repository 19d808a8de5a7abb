"""The NLP and its solvers: the CasADi problem, the SQP with its active-set and LDL' steps,
the compiled functions' cache. Imports planning.types and planning.weights, world and core.
"""
