"""The callback type passed from the command line down to the co-simulation loop, in a module
of its own: the sweep, the runs and the kinds pass it on without importing the loop for it."""

from __future__ import annotations

from collections.abc import Callable

Progress = Callable[[int], None]
"""Called by the loop after every step with the step's index ``k`` (0, 1, ...)."""
