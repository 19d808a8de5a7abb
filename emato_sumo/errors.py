"""Errors raised on bad user input.

Every message names where the input came from (a file, a command-line option), the
key inside it and what is allowed, so that a user can fix the input without reading code.
"""

from __future__ import annotations


class InputError(ValueError):
    """Invalid user input (scenario file, vehicle file, drive cycle, slope profile).

    Parameters
    ----------
    message:
        What is wrong and what is allowed.
    source:
        Where the input came from: a file path or e.g. ``"--set"``.
    key:
        The key path inside the source (``"acc.d_min_m"``, ``"column speed"``).
    """

    def __init__(self, message: str, *, source: object | None = None, key: str | None = None):
        self.source = None if source is None else str(source)
        self.key = key
        self.reason = message
        parts = [p for p in (self.source, key) if p]
        super().__init__(": ".join(parts + [message]))
