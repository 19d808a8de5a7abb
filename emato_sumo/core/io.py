"""Files the package writes: atomic writes, stale temporary files, the cache folder.

Every file is written under a temporary name in its own folder (``.<name>.<pid>.partial``,
the process id keeps concurrent writers apart) and renamed into place, so a killed process
never leaves a half-written file under the final name. Generated files reused across runs
(compiled NLP libraries, networks of custom slope profiles, converted drive cycles) live in
the cache folder ``$EMATO_CACHE`` (default ``~/.cache/emato_sumo``). Temporary folders
(SUMO's route files, a run's results before they are handed over, the C code of an NLP being
compiled, a run folder being built beside the one it replaces) are scratch folders named after
the process that made them, so that the folders (and ``.partial`` files) of a killed process can
be found and removed (:func:`remove_stale_scratch`, :func:`remove_partials`) without touching
those of a process that is still writing. :func:`replace_folder` swaps a complete folder in as
one step; :func:`folder_lock` keeps two processes out of one folder; a write that fails for lack
of space becomes :class:`DiskFull` (:func:`disk_full_as_error`).
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import hashlib
import os
import re
import shutil
import tempfile
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager, suppress
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from emato_sumo.errors import InputError

if TYPE_CHECKING:
    import pandas as pd

PARTIAL_SUFFIX = ".partial"
CACHE_ENV = "EMATO_CACHE"
SCRATCH_PREFIX = "emato_sumo_"
_SCRATCH_NAME = re.compile(rf"^\.?{SCRATCH_PREFIX}(\d+)_")  # hidden (a leading dot) inside a results folder
_PARTIAL_NAME = re.compile(rf"\.(\d+){re.escape(PARTIAL_SUFFIX)}$")
LOCK_FILE = ".emato_sumo.lock"
_NO_SPACE = (errno.ENOSPC, errno.EDQUOT)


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
    """Write ``frame`` (no index) to ``path`` as CSV atomically (UTF-8, the bytes of pandas'
    ``to_csv``, :mod:`emato_sumo.core.csvtext`); returns the path."""
    # pandas, only where a frame is written
    from emato_sumo.core.csvtext import write_csv

    with atomic_path(path) as partial, open(partial, "w", encoding="utf-8", newline="") as handle:
        write_csv(frame, handle)
    return Path(path)


def copy_atomic(source: str | os.PathLike[str], path: str | os.PathLike[str]) -> Path:
    """Copy ``source`` to ``path`` atomically (a copy, not a link: editing one never changes
    the other); returns the path."""
    with atomic_path(path) as partial:
        shutil.copyfile(source, partial)
    return Path(path)


def remove_partials(folder: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary files that interrupted atomic writes of processes that no longer
    exist left anywhere below ``folder`` (a live process's files are its writes in progress);
    returns what was removed."""
    removed = []
    for leftover in Path(folder).rglob(f".*{PARTIAL_SUFFIX}"):
        match = _PARTIAL_NAME.search(leftover.name)
        if match and not _process_exists(int(match.group(1))):
            leftover.unlink(missing_ok=True)
            removed.append(leftover)
    return removed


def unwritable_reason(folder: str | os.PathLike[str]) -> str:
    """Why files cannot be written into ``folder`` (created as needed), or "" when they can:
    a file in its place or on its path, or a folder that refuses writing. Leaves nothing
    behind (a probe folder is made and removed in the nearest folder that exists)."""
    existing = Path(folder).absolute()
    while not existing.exists() and existing != existing.parent:
        if existing.is_symlink():
            return f"{existing} is a symbolic link to {os.readlink(existing)}, which does not exist"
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


def scratch_dir(purpose: str, parent: str | os.PathLike[str] | None = None) -> AbstractContextManager[str]:
    """A temporary folder ``$TMPDIR/emato_sumo_<pid>_<purpose>_<random>`` (private to the
    user), or the hidden ``<parent>/.emato_sumo_<pid>_<purpose>_<random>`` (with the mode a
    folder made there gets, as it is to become one). Use it as a context manager: the folder
    is removed when the block ends, also on an exception, and also when it was renamed away."""
    prefix = f"{SCRATCH_PREFIX}{os.getpid()}_{purpose}_"
    if parent is None:
        return tempfile.TemporaryDirectory(prefix=prefix)
    return _folder_beside(Path(parent) / f".{prefix}{uuid.uuid4().hex[:8]}")


@contextmanager
def _folder_beside(path: Path) -> Iterator[str]:
    path.mkdir()
    try:
        yield str(path)
    finally:
        shutil.rmtree(path, ignore_errors=True)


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


def remove_stale_scratch(parent: str | os.PathLike[str] | None = None) -> list[Path]:
    """Remove the scratch folders (in ``$TMPDIR``, or the hidden ones in ``parent``) whose
    process no longer exists (left behind by a process that was killed); returns what was removed."""
    removed = []
    pattern = f"{SCRATCH_PREFIX}*" if parent is None else f".{SCRATCH_PREFIX}*"
    for folder in Path(tempfile.gettempdir() if parent is None else parent).glob(pattern):
        match = _SCRATCH_NAME.match(folder.name)
        if match and folder.is_dir() and not _process_exists(int(match.group(1))):
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed


_RENAME_EXCHANGE = 2  # renameat2's flag (Linux 3.15+): swap two paths in one step
_AT_FDCWD = -100
_libc_renameat2 = getattr(ctypes.CDLL(None, use_errno=True), "renameat2", None)


def replace_folder(new: str | os.PathLike[str], target: str | os.PathLike[str]) -> None:
    """Put the folder ``new`` in the place of ``target`` as one step: a rename when ``target``
    does not exist, else (on Linux) an atomic exchange, after which ``new`` names the old
    folder (remove it). Where the kernel or file system has no exchange, ``target`` is renamed
    to ``new``'s sibling ``<new>.old`` and ``new`` into its place, two renames microseconds apart."""
    new, target = os.fsencode(new), os.fsencode(target)
    if not os.path.lexists(target):
        os.rename(new, target)
        return
    if _libc_renameat2 is not None and _libc_renameat2(_AT_FDCWD, new, _AT_FDCWD, target, _RENAME_EXCHANGE) == 0:
        return
    code = ctypes.get_errno() if _libc_renameat2 is not None else errno.ENOSYS
    if code not in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        raise OSError(code, os.strerror(code), os.fsdecode(target))
    aside = new + b".old"
    os.rename(target, aside)
    os.rename(new, target)
    os.rename(aside, new)


class DiskFull(OSError):
    """A write failed because the file system holding ``folder`` is full (or over quota);
    the message names the folder, the space needed and the space free (one line)."""

    def __init__(self, folder: Path, needed_bytes: int | None = None):
        existing = folder
        while not existing.exists() and existing != existing.parent:
            existing = existing.parent
        free = shutil.disk_usage(existing).free
        needed = f"about {_megabytes(needed_bytes)} needed, " if needed_bytes is not None else ""
        super().__init__(errno.ENOSPC, f"no space left under {folder}: {needed}{_megabytes(free)} free")
        self.folder, self.needed_bytes, self.free_bytes = folder, needed_bytes, free

    def __str__(self) -> str:
        return self.strerror


def _megabytes(size: int) -> str:
    return f"{size / 1e6:.2f} MB"


@contextmanager
def disk_full_as_error(folder: str | os.PathLike[str], needed_bytes: int | None = None) -> Iterator[None]:
    """Turn an ``OSError`` of a full disk (``ENOSPC``, ``EDQUOT``) inside the block into
    :class:`DiskFull` naming ``folder`` and ``needed_bytes`` (what the block writes, when known)."""
    try:
        yield
    except OSError as exc:
        if isinstance(exc, DiskFull) or exc.errno not in _NO_SPACE:
            raise
        raise DiskFull(Path(folder), needed_bytes) from None


@contextmanager
def folder_lock(folder: str | os.PathLike[str], on_wait: Callable[[int | None], None] = lambda pid: None,
                poll_s: float = 0.2) -> Iterator[None]:
    """Hold an exclusive lock on ``folder`` (created as needed) for the block: an ``flock`` on
    its :data:`LOCK_FILE`, released when the block ends or the process dies. While another
    process holds it, ``on_wait(pid)`` is called once (its process id, when it could be read)
    and the lock is tried again every ``poll_s`` seconds (Ctrl-C stops the wait). The lock file
    is removed when the lock is released, and so are the folders the lock created, if empty."""
    folder = Path(folder).absolute()
    created = [p for p in (folder, *folder.parents) if not p.exists()]
    path, told = folder / LOCK_FILE, False
    while True:
        folder.mkdir(parents=True, exist_ok=True)
        try:
            handle = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except FileNotFoundError:  # the folder was removed by the holder releasing it: again
            continue
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if not told:
                holder = os.read(handle, 32).decode(errors="replace").strip()
                on_wait(int(holder) if holder.isdigit() else None)
                told = True
            os.close(handle)
            time.sleep(poll_s)
            continue
        try:
            same = os.stat(path).st_ino == os.fstat(handle).st_ino
        except FileNotFoundError:
            same = False
        if same:  # not a lock file its holder removed while this process waited for it
            break
        os.close(handle)
    try:
        with suppress(OSError):  # the process id is for the message of a waiting process; a full disk leaves it out
            os.ftruncate(handle, 0)
            os.write(handle, str(os.getpid()).encode())
        yield
    finally:
        path.unlink(missing_ok=True)
        os.close(handle)
        for empty in created:
            with suppress(OSError):
                empty.rmdir()
