"""Scenario files and what runs them: validation, run ids, studies, sweeps (parallel,
resumable, Dask) and their progress, one run's outputs. Imports kinds and everything below them.
"""
