"""Local worker processes for a sweep: one task at a time per worker, a dying worker costs only
its own task, and no worker outlives the process that started it.

Each worker is a fresh interpreter (``spawn``: no inherited libsumo, threads or locks) with a
pipe of its own. The parent sends a task, the worker acknowledges it and sends back its result,
so the parent always knows which task is in which worker:

* a worker that dies with a task in it (SIGKILL, the OOM killer, a crash inside libsumo or
  CasADi) ends that task as :attr:`TaskEnd.lost` (with its exit code or signal); a fresh worker
  takes the next tasks, so no other task is affected. A task a worker received but never
  acknowledged (the worker died idle) is given to another worker, once.
* a worker ends with its parent: on Linux the kernel sends it SIGKILL when the parent dies
  (``PR_SET_PDEATHSIG``), elsewhere a thread watches the parent; a worker whose parent died
  before it could arrange that exits at once. The resource tracker of ``multiprocessing``
  exits when the last of them has (its pipe's last writer closes).
* a worker ignores SIGINT while idle; during a task SIGINT interrupts it (:attr:`TaskEnd.interrupted`),
  and once a worker has seen a SIGINT it starts no further task. When the consumer stops (an
  exception, Ctrl-C, closing the iterator), the parent sends SIGINT to the busy workers and
  waits up to :data:`STOP_TIMEOUT_S` for every worker to end (then kills it).
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import pickle
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from contextlib import suppress
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any, Generic, TypeVar

Key = TypeVar("Key")

STOP_TIMEOUT_S = 30.0  # how long stopping waits for workers to clean up before it kills them
_PR_SET_PDEATHSIG = 1
_STARTED = b"started"
_WATCH_PARENT_S = 0.5  # the parent check's interval where there is no parent-death signal


@dataclass(frozen=True)
class TaskEnd:
    """How a task ended: its function's return ``value``; or ``lost``, why the worker process
    died while it ran the task; or ``interrupted`` by SIGINT."""

    value: Any = None
    lost: str | None = None
    interrupted: bool = False


# -- in a worker -------------------------------------------------------------------------------

_in_task = False
_interrupted = False


def _on_sigint(signum: int, frame: object) -> None:
    global _interrupted
    _interrupted = True
    if _in_task:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not break the task's clean-up
        raise KeyboardInterrupt


def _end_with_parent(parent_pid: int) -> None:
    """Arrange that this process ends when its parent does (see the module's docstring)."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    else:
        def watch() -> None:
            while os.getppid() == parent_pid:
                time.sleep(_WATCH_PARENT_S)
            os._exit(1)

        threading.Thread(target=watch, daemon=True, name="watch-parent").start()
    if os.getppid() != parent_pid:  # the parent died before the signal was set up
        os._exit(1)


def _call(function: Callable[..., Any], args: tuple[Any, ...]) -> TaskEnd:
    global _in_task
    try:
        _in_task = True
        if _interrupted:
            return TaskEnd(interrupted=True)
        return TaskEnd(value=function(*args))
    except KeyboardInterrupt:
        return TaskEnd(interrupted=True)
    finally:
        _in_task = False


def _worker_main(conn: Connection, parent_pid: int) -> None:
    """A worker's loop: receive a task, acknowledge it, run it, send its :class:`TaskEnd`;
    ends on an empty message or when the parent's end of the pipe is closed."""
    _end_with_parent(parent_pid)
    signal.signal(signal.SIGINT, _on_sigint)
    try:
        while True:
            task = conn.recv_bytes()
            if task == b"":
                return
            conn.send_bytes(_STARTED)
            conn.send(_call(*pickle.loads(task)))
    except (EOFError, OSError, KeyboardInterrupt):  # the parent closed the pipe (or died), or a SIGINT between tasks
        return


# -- in the parent -----------------------------------------------------------------------------


class _Worker(Generic[Key]):
    """A worker process, its end of the pipe and the task it holds (``None`` when idle)."""

    def __init__(self, context: Any):
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_worker_main, args=(child, os.getpid()), daemon=True, name="emato_sumo-worker")
        self.process.start()
        child.close()
        self.key: Key | None = None
        self.number, self.task, self.acknowledged = -1, b"", False

    def give(self, key: Key, number: int, task: bytes) -> None:
        """Send task ``number``; a worker that died idle shows as one that died before acknowledging it."""
        self.key, self.number, self.task, self.acknowledged = key, number, task, False
        with suppress(OSError):
            self.conn.send_bytes(task)

    def receive(self) -> TaskEnd | None:
        """The task's end once it has come, ``None`` meanwhile; raises ``EOFError`` when the process died."""
        while self.conn.poll():
            message = self.conn.recv_bytes()
            if message == _STARTED:
                self.acknowledged = True
            else:
                return pickle.loads(message)
        if not self.process.is_alive():
            raise EOFError
        return None

    def death(self) -> str:
        """Why the process ended (it is waited for): the signal that killed it or its exit code."""
        self.process.join(5)
        code = self.process.exitcode
        if code is not None and code < 0:
            return f"the worker process running it died (killed by {signal.Signals(-code).name}; out of memory?)"
        return f"the worker process running it died (exit code {code})"

    def ask_to_stop(self) -> None:
        with suppress(OSError):
            self.conn.send_bytes(b"")
        self.conn.close()


def _stop(workers: list[_Worker[Any]]) -> None:
    """End every worker: SIGINT to the busy ones, the end of the pipe to all; kills those
    still running after :data:`STOP_TIMEOUT_S`."""
    for worker in workers:
        if worker.key is not None and worker.process.pid is not None:
            with suppress(ProcessLookupError):
                os.kill(worker.process.pid, signal.SIGINT)
        worker.ask_to_stop()
    deadline = time.monotonic() + STOP_TIMEOUT_S
    for worker in workers:
        worker.process.join(max(0.0, deadline - time.monotonic()))
        if worker.process.exitcode is None:
            worker.process.kill()
            worker.process.join()


def run_in_processes(tasks: Iterable[tuple[Key, Callable[..., Any], tuple[Any, ...]]], jobs: int,
                     started: Callable[[Key], None] = lambda key: None) -> Iterator[tuple[Key, TaskEnd]]:
    """Run ``function(*args)`` of every ``(key, function, args)`` in up to ``jobs`` worker
    processes; yields ``(key, TaskEnd)`` as tasks end, in that order. ``function`` must be
    importable by name (a module-level function); ``started(key)`` is called as a task is
    sent to a worker."""
    context = multiprocessing.get_context("spawn")
    queue = deque((key, number, pickle.dumps((function, args))) for number, (key, function, args) in enumerate(tasks))
    retried: set[int] = set()  # tasks given again after a worker died before it acknowledged them
    workers: list[_Worker[Key]] = []
    try:
        while queue or any(w.key is not None for w in workers):
            for worker in [w for w in workers if w.key is None] + [None] * (jobs - len(workers)):
                if not queue:
                    break
                if worker is None:
                    worker = _Worker(context)
                    workers.append(worker)
                key, number, task = queue.popleft()
                worker.give(key, number, task)
                started(key)
            busy = [w for w in workers if w.key is not None]
            wait([w.conn for w in busy] + [w.process.sentinel for w in busy])
            for worker in busy:
                try:
                    end = worker.receive()
                except (EOFError, OSError):
                    workers.remove(worker)
                    worker.ask_to_stop()
                    reason = worker.death()
                    if not worker.acknowledged and worker.number not in retried:
                        retried.add(worker.number)
                        queue.appendleft((worker.key, worker.number, worker.task))
                        continue
                    end = TaskEnd(lost=reason)
                if end is not None:
                    key, worker.key = worker.key, None
                    yield key, end
    finally:
        _stop(workers)
