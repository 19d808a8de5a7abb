"""Files the package writes: atomic writes, stale temporary files, the cache folder.

Every file is written under a temporary name in its own folder (``.<name>.<pid>.partial``,
the process id keeps concurrent writers apart) and renamed into place, so a killed process
never leaves a half-written file under the final name. Generated files reused across runs
(compiled NLP libraries, networks of custom slope profiles, converted drive cycles) live in
the cache folder ``$EMATO_CACHE`` (default ``~/.cache/emato_sumo``).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import pandas as pd

PARTIAL_SUFFIX = ".partial"
CACHE_ENV = "EMATO_CACHE"


def partial_path(path: Path) -> Path:
    """The temporary name ``path`` is written under before the rename."""
    return path.with_name(f".{path.name}.{os.getpid()}{PARTIAL_SUFFIX}")


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path to write ``path``'s content to; renamed to ``path`` when the block
    ends normally, removed when it raises. Creates the parent folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = partial_path(path)
    try:
        yield partial
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)


def write_text_atomic(text: str, path: str | os.PathLike[str]) -> Path:
    """Write ``text`` to ``path`` atomically; returns the path."""
    with atomic_path(path) as partial:
        partial.write_text(text)
    return Path(path)


def write_csv_atomic(frame: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """Write ``frame`` (no index) to ``path`` as CSV atomically; returns the path."""
    with atomic_path(path) as partial:
        frame.to_csv(partial, index=False)
    return Path(path)


def remove_partials(folder: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary files interrupted atomic writes left anywhere below ``folder``;
    returns what was removed."""
    removed = []
    for leftover in Path(folder).rglob(f".*{PARTIAL_SUFFIX}"):
        leftover.unlink(missing_ok=True)
        removed.append(leftover)
    return removed


def cache_dir(name: str) -> Path:
    """Folder ``name`` of the cache (``$EMATO_CACHE``, default ``~/.cache/emato_sumo``)."""
    return Path(os.environ.get(CACHE_ENV, Path.home() / ".cache" / "emato_sumo")) / name
