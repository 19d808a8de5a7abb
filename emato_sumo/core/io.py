"""Files the package writes: atomic writes, stale temporary files, the cache folder.

Every file is written under a temporary name in its own folder (``.<name>.<pid>.partial``,
the process id keeps concurrent writers apart) and renamed into place, so a killed process
never leaves a half-written file under the final name. Generated files reused across runs
(compiled NLP libraries, networks of custom slope profiles, converted drive cycles) live in
the cache folder ``$EMATO_CACHE`` (default ``~/.cache/emato_sumo``). Temporary folders
(SUMO's route files, a run's results before they are handed over, the C code of an NLP being
compiled) are scratch folders named after the process that made them, so that the folders of
a killed process can be found and removed (:func:`remove_stale_scratch`).
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from emato_sumo.errors import InputError

if TYPE_CHECKING:
    import pandas as pd

PARTIAL_SUFFIX = ".partial"
CACHE_ENV = "EMATO_CACHE"
SCRATCH_PREFIX = "emato_sumo_"
_SCRATCH_NAME = re.compile(rf"^{SCRATCH_PREFIX}(\d+)_")


def names_a_file(text: str) -> bool:
    """Whether a value that is a name or a file path (a vehicle, slope profile, drive cycle) is
    a path, by its form alone: it has a suffix (``car.yaml``) or a folder (``data/car``)."""
    return Path(text).suffix != "" or "/" in text or os.sep in text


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


def write_bytes_atomic(content: bytes, path: str | os.PathLike[str]) -> Path:
    """Write ``content`` to ``path`` atomically; returns the path."""
    with atomic_path(path) as partial:
        partial.write_bytes(content)
    return Path(path)


def write_csv_atomic(frame: pd.DataFrame, path: str | os.PathLike[str]) -> Path:
    """Write ``frame`` (no index) to ``path`` as CSV atomically; returns the path."""
    with atomic_path(path) as partial:
        frame.to_csv(partial, index=False)
    return Path(path)


def copy_atomic(source: str | os.PathLike[str], path: str | os.PathLike[str]) -> Path:
    """Copy ``source`` to ``path`` atomically (a copy, not a link: editing one never changes
    the other); returns the path."""
    with atomic_path(path) as partial:
        shutil.copyfile(source, partial)
    return Path(path)


def remove_partials(folder: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary files interrupted atomic writes left anywhere below ``folder``;
    returns what was removed."""
    removed = []
    for leftover in Path(folder).rglob(f".*{PARTIAL_SUFFIX}"):
        leftover.unlink(missing_ok=True)
        removed.append(leftover)
    return removed


def unwritable_reason(folder: str | os.PathLike[str]) -> str:
    """Why files cannot be written into ``folder`` (created as needed), or "" when they can:
    a file in its place or on its path, or a folder that refuses writing. Leaves nothing
    behind (a probe folder is made and removed in the nearest folder that exists)."""
    existing = Path(folder).absolute()
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        return f"{existing} is a file, not a folder"
    try:
        probe = tempfile.mkdtemp(prefix=".emato_write_test_", dir=existing)
    except OSError as exc:
        return f"cannot write into {existing}: {exc.strerror}"
    os.rmdir(probe)
    return ""


def require_writable(folder: str | os.PathLike[str], source: object = None, key: str | None = None, context: str = "") -> Path:
    """``folder`` if files can be written into it (:func:`unwritable_reason`), else an
    :class:`~emato_sumo.errors.InputError` naming ``source`` and ``key`` (the message starts
    with ``context``, when given)."""
    reason = unwritable_reason(folder)
    if reason:
        raise InputError(f"{context}: {reason}" if context else reason, source=source, key=key)
    return Path(folder)


def cache_dir(name: str) -> Path:
    """Folder ``name`` of the cache (``$EMATO_CACHE``, default ``~/.cache/emato_sumo``);
    :class:`~emato_sumo.errors.InputError` when the cache cannot be written there."""
    return _writable_cache_root(os.environ.get(CACHE_ENV, "").strip() or str(Path.home() / ".cache" / "emato_sumo")) / name


@lru_cache(maxsize=8)
def _writable_cache_root(root: str) -> Path:
    reason = unwritable_reason(root)
    if reason:
        raise InputError(f"the cache folder {root}: {reason} (set {CACHE_ENV} to a folder that can be written)", source=CACHE_ENV)
    return Path(root)


def file_sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file's content (hex), read in blocks of a megabyte."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def scratch_dir(purpose: str) -> tempfile.TemporaryDirectory:
    """A temporary folder ``$TMPDIR/emato_sumo_<pid>_<purpose>_<random>`` (use it as a
    context manager; it is removed when the block ends, also on an exception)."""
    return tempfile.TemporaryDirectory(prefix=f"{SCRATCH_PREFIX}{os.getpid()}_{purpose}_")


def _process_exists(pid: int) -> bool:
    """Whether process ``pid`` is alive. A killed process whose parent died too stays a
    zombie until it is reaped, and ``kill(pid, 0)`` still finds it: on Linux its state in
    ``/proc`` tells."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        return state not in ("Z", "X")  # zombie, dead
    except FileNotFoundError:
        return False
    except (OSError, IndexError):  # no /proc: ask the kernel
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:  # another user's process
            return True
        return True


def remove_stale_scratch() -> list[Path]:
    """Remove the scratch folders whose process no longer exists (left behind by a process
    that was killed); returns what was removed."""
    removed = []
    for folder in Path(tempfile.gettempdir()).glob(f"{SCRATCH_PREFIX}*"):
        match = _SCRATCH_NAME.match(folder.name)
        if match and folder.is_dir() and not _process_exists(int(match.group(1))):
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed
