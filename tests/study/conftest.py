"""Fixtures of the sweep and worker tests."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from emato_sumo.core.io import _process_exists


def _marked(mark: str) -> set[int]:
    found = set()
    for environ in Path("/proc").glob("[0-9]*/environ"):
        try:
            if mark.encode() in environ.read_bytes() and _process_exists(int(environ.parent.name)):
                found.add(int(environ.parent.name))
        except OSError:
            continue
    return found


@pytest.fixture
def marked() -> Callable[[str], set[int]]:
    """``marked(mark)``: the live processes whose environment holds ``mark`` (give it to the
    process a test starts; its children inherit it), wherever they were re-parented. Linux (/proc)."""
    if not Path("/proc/self/environ").is_file():
        pytest.skip("finds the processes in /proc")
    return _marked
