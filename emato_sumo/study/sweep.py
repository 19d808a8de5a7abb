"""Running studies: every run of one or more scenario files, resumable, failures isolated.

Each run executes in a worker (this process, a local process pool or a Dask cluster) into a
scratch folder of its own and hands its files back; this process alone writes the results
folder ``<out>/<scenario>/<run id>/``, each file atomically and ``summary.csv`` last, so a
run folder that holds a ``summary.csv`` is complete. A run is skipped when its folder holds
a ``summary.csv`` and a ``scenario.yaml`` that records the same
:func:`~emato_sumo.study.run_ids.scenario_hash` (``force`` reruns it). A run that raises gets an
``error.txt`` with the traceback in its folder and the others go on; a run that meets an
input error (a message naming the file and key) writes nothing. After every finished run
the sweep's ``<out>/<scenario>/summary.csv`` is rewritten with the rows of all finished
runs, in sweep order.

libsumo is one simulation per process, so runs execute in separate processes (a worker
runs one run at a time) or, with one job, one after another in this process.

A *study file* lists scenario files (``studies: [png_900m.yaml, {file: frenet_3lane.yaml,
set: [output.traffic=true]}, ...]``, relative to the study file); :func:`emato_sumo.study.studies.load_study`
loads them all and :func:`run_sweep` runs their runs in one pool.
"""

from __future__ import annotations

import io as bytes_io
import logging
import multiprocessing
import os
import signal
import threading
import traceback
import uuid
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import closing, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import pandas as pd
import yaml

from emato_sumo.core.callbacks import Progress
from emato_sumo.core.io import (
    remove_partials,
    remove_stale_scratch,
    scratch_dir,
    write_bytes_atomic,
    write_csv_atomic,
    write_text_atomic,
)
from emato_sumo.core.phases import LOG_FORMAT
from emato_sumo.errors import InputError
from emato_sumo.study import outputs
from emato_sumo.study.outputs import ERROR_FILE, SCENARIO_FILE, SUMMARY_FILE, TIMESERIES_FILE, check_output_folders, results_root
from emato_sumo.study.run import execute
from emato_sumo.study.scenario import Run, ScenarioFile

Executor = Literal["local", "dask"]

_SUMO_LOCK = threading.Lock()  # one simulation at a time per process (a Dask worker may run tasks in threads)


# -- what a run hands back -------------------------------------------------------------------


@dataclass(frozen=True)
class RunOutcome:
    """What a worker returns for one run: the run folder's files (name -> content), or the
    traceback of the exception it raised, or an input error's message."""

    files: dict[str, bytes] = field(default_factory=dict)
    error: str | None = None
    input_error: str | None = None
    interrupted: bool = False


def execute_task(run: Run, scenario_name: str, gui: bool = False, progress: Progress | None = None) -> RunOutcome:
    """Execute one run into a scratch folder and return its files (or its failure).

    Exceptions other than :class:`KeyboardInterrupt` and :class:`SystemExit` are caught and
    returned; the scratch folder is removed in every case.
    """
    remove_stale_scratch()
    with _SUMO_LOCK, scratch_dir("run") as scratch:
        try:
            execute(run, scenario_name, Path(scratch), gui, progress)
        except InputError as exc:
            return RunOutcome(input_error=str(exc))
        except Exception:
            return RunOutcome(error=traceback.format_exc())
        folder = outputs.run_dir(scratch, scenario_name, run.run_id)
        return RunOutcome(files={p.name: p.read_bytes() for p in sorted(folder.iterdir())})


# -- the plan ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlannedRun:
    """A run of a sweep and where its results go."""

    scenario_file: ScenarioFile
    run: Run
    root: Path

    @property
    def name(self) -> str:
        """The scenario (sweep) name: the results folder under the root."""
        return self.scenario_file.base.name

    @property
    def run_dir(self) -> Path:
        """The run's results folder."""
        return outputs.run_dir(self.root, self.name, self.run.run_id)

    @property
    def label(self) -> str:
        """``<scenario>/<run id>``."""
        return f"{self.name}/{self.run.run_id}"


@dataclass(frozen=True)
class RunFailure:
    """A run that did not finish: its message (the exception's last line, or the input
    error), and the ``error.txt`` holding the traceback (``None`` for input errors)."""

    scenario_name: str
    run_id: str
    message: str
    error_file: Path | None

    @property
    def input_error(self) -> bool:
        return self.error_file is None


@dataclass(frozen=True)
class SweepResult:
    """The summary rows of every finished run (in sweep order), the failed runs, and the
    labels (``<scenario>/<run id>``) of the runs skipped as already finished and executed."""

    summary: pd.DataFrame
    failures: tuple[RunFailure, ...]
    skipped: tuple[str, ...]
    executed: tuple[str, ...]

    def raise_failures(self) -> SweepResult:
        """This result, or :class:`SweepFailed` when a run failed."""
        if self.failures:
            raise SweepFailed(self.failures)
        return self


class SweepFailed(RuntimeError):
    """Runs of a sweep failed (``failures``: their ids, messages and error files)."""

    def __init__(self, failures: tuple[RunFailure, ...]):
        self.failures = failures
        super().__init__("; ".join(f"{f.scenario_name}/{f.run_id}: {f.message}" for f in failures))


class SweepListener:
    """What a sweep reports while it runs (the command line's progress display subclasses it)."""

    def planned(self, pending: Sequence[PlannedRun], skipped: Sequence[PlannedRun], workers: str) -> None:
        """Before the first run: the runs to execute, those skipped, and where they run."""

    def run_progress(self, item: PlannedRun) -> Progress | None:
        """A per-step callback for a run executed in this process (``close()`` is called after it, if it has one)."""
        return None

    def finished(self, item: PlannedRun, summary: pd.DataFrame | None, failure: RunFailure | None) -> None:
        """After each run: its summary rows, or its failure."""

    def close(self) -> None:
        """After the last run (also when the sweep is interrupted)."""


def plan(files: Sequence[ScenarioFile], out_root: str | Path | None = None) -> list[PlannedRun]:
    """Every run of ``files`` with its results folder (``out_root``, default each file's ``output.dir``)."""
    return [PlannedRun(f, run, results_root(f, out_root)) for f in files for run in f.runs]


def is_finished(item: PlannedRun) -> bool:
    """Whether the run's folder holds a ``summary.csv`` written for the same resolved scenario
    (its ``scenario.yaml`` records the run's :attr:`~emato_sumo.study.scenario.Run.scenario_hash`)."""
    summary, resolved = item.run_dir / SUMMARY_FILE, item.run_dir / SCENARIO_FILE
    if not (summary.is_file() and resolved.is_file()):
        return False
    try:
        recorded = yaml.safe_load(resolved.read_text())["run"]["scenario_hash"]
    except (yaml.YAMLError, KeyError, TypeError):
        return False
    return recorded == item.run.scenario_hash


# -- executors ---------------------------------------------------------------------------------


def _one_by_one(items: Sequence[PlannedRun], gui: bool, listener: SweepListener) -> Iterator[tuple[PlannedRun, RunOutcome]]:
    for item in items:
        progress = listener.run_progress(item)
        try:
            yield item, execute_task(item.run, item.name, gui, progress)
        finally:
            if hasattr(progress, "close"):
                progress.close()


_worker_stop: Any = None  # the pool's "stop" event, in a worker process


def _interrupt_once(signum: int, frame: object) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not break the clean-up
    raise KeyboardInterrupt


def _init_worker(stop: Any, pids: Any, log_level: int) -> None:
    """A pool worker ignores SIGINT while idle (the parent decides when the sweep stops) and
    logs at the parent's level (``-v``: each run's phases)."""
    global _worker_stop
    _worker_stop = stop
    logging.basicConfig(level=log_level, format=LOG_FORMAT)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    pids.put(os.getpid())


def _pool_task(run: Run, scenario_name: str) -> RunOutcome:
    """A run in a pool worker: skipped once the sweep stops; SIGINT interrupts it."""
    if _worker_stop.is_set():
        return RunOutcome(interrupted=True)
    signal.signal(signal.SIGINT, _interrupt_once)
    try:
        return execute_task(run, scenario_name)
    except KeyboardInterrupt:
        return RunOutcome(interrupted=True)
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _process_pool(items: Sequence[PlannedRun], jobs: int) -> Iterator[tuple[PlannedRun, RunOutcome]]:
    context = multiprocessing.get_context("spawn")  # a fresh interpreter: no inherited libsumo, threads or locks
    stop, pids = context.Event(), context.SimpleQueue()
    pool = ProcessPoolExecutor(jobs, mp_context=context, initializer=_init_worker,
                               initargs=(stop, pids, logging.getLogger().getEffectiveLevel()))
    try:
        futures = {pool.submit(_pool_task, item.run, item.name): item for item in items}
        for future in as_completed(futures):
            item = futures[future]
            try:
                yield item, future.result()
            except Exception as exc:  # the worker process died (BrokenProcessPool)
                yield item, RunOutcome(error=f"the worker process running it died: {exc!r}\n")
    except BaseException:
        stop.set()
        while not pids.empty():
            try:
                os.kill(pids.get(), signal.SIGINT)
            except ProcessLookupError:
                pass
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _dask(items: Sequence[PlannedRun], scheduler: str) -> Iterator[tuple[PlannedRun, RunOutcome]]:
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise InputError("needs dask.distributed: pip install 'emato_sumo[dask]'", source="--executor dask") from None
    try:
        client = Client(scheduler, timeout="20s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"cannot reach the Dask scheduler {scheduler}: {exc}", source="--scheduler") from None
    with client:
        futures = {client.submit(execute_task, item.run, item.name, key=f"emato_sumo-{item.label}-{uuid.uuid4().hex[:8]}"): item
                   for item in items}
        try:
            for future in dask_completed(futures):
                item = futures[future]
                try:
                    yield item, future.result()
                except Exception as exc:  # e.g. KilledWorker: the task's workers died
                    yield item, RunOutcome(error=f"the Dask task failed: {exc!r}\n")
        except BaseException:
            client.cancel(list(futures))
            raise


@contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """In the main thread, SIGTERM stops the sweep the way Ctrl-C does (clean-up included)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


# -- installing results ------------------------------------------------------------------------


def _last_line(text: str) -> str:
    lines = [line for line in text.strip().splitlines() if line.strip()]
    return lines[-1] if lines else "unknown error"


def _install(item: PlannedRun, outcome: RunOutcome) -> tuple[pd.DataFrame | None, RunFailure | None]:
    """Write a run's outcome into its folder; returns its summary rows or its failure."""
    run_dir = item.run_dir
    if outcome.input_error is not None:
        return None, RunFailure(item.name, item.run.run_id, outcome.input_error, None)
    (run_dir / SUMMARY_FILE).unlink(missing_ok=True)  # from now on the folder is not finished
    if outcome.error is not None:
        path = write_text_atomic(outcome.error, run_dir / ERROR_FILE)
        return None, RunFailure(item.name, item.run.run_id, _last_line(outcome.error), path)
    for name, content in outcome.files.items():
        if name != SUMMARY_FILE:
            write_bytes_atomic(content, run_dir / name)
    for stale in (TIMESERIES_FILE, ERROR_FILE):
        if stale not in outcome.files:
            (run_dir / stale).unlink(missing_ok=True)
    write_bytes_atomic(outcome.files[SUMMARY_FILE], run_dir / SUMMARY_FILE)
    return pd.read_csv(bytes_io.BytesIO(outcome.files[SUMMARY_FILE])), None


def _finished(items: Sequence[PlannedRun], summaries: dict[str, pd.DataFrame]) -> list[pd.DataFrame]:
    """The summaries of the finished ones of ``items``, in their order."""
    return [summaries[item.label] for item in items if item.label in summaries]


def _write_sweep_summary(scenario_file: ScenarioFile, items: Sequence[PlannedRun], summaries: dict[str, pd.DataFrame]) -> None:
    """Rewrite ``<root>/<scenario>/summary.csv`` of ``scenario_file`` from its finished runs (multi-run files only)."""
    if len(scenario_file.runs) < 2:
        return
    own = [item for item in items if item.scenario_file is scenario_file]
    frames = _finished(own, summaries)
    if frames:
        write_csv_atomic(pd.concat(frames, ignore_index=True), outputs.scenario_dir(own[0].root, own[0].name) / SUMMARY_FILE)


def default_jobs() -> int:
    """The number of cores this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def run_sweep(
    files: ScenarioFile | Sequence[ScenarioFile],
    out_root: str | Path | None = None,
    *,
    jobs: int | None = None,
    executor: Executor = "local",
    scheduler: str | None = None,
    force: bool = False,
    gui: bool = False,
    listener: SweepListener | None = None,
) -> SweepResult:
    """Run every run of ``files`` that is not finished yet; returns the summary rows and failures.

    ``jobs``: local worker processes (default: the cores available); with one job, one
    pending run or ``gui`` the runs execute one after another in this process.
    ``executor="dask"`` sends one task per run to the Dask scheduler at ``scheduler``
    (``tcp://host:port``); its workers need the package and the files the scenarios name,
    and return the results, which this process writes. ``force`` reruns finished runs.
    Ctrl-C (or SIGTERM) stops every run at once and raises :class:`KeyboardInterrupt`;
    finished runs stay, nothing half-written is left.
    """
    files = (files,) if isinstance(files, ScenarioFile) else tuple(files)
    listener = listener or SweepListener()
    jobs = default_jobs() if jobs is None else jobs
    if jobs < 1:
        raise InputError(f"must be at least 1, got {jobs}", source="--jobs")
    if executor == "dask" and not scheduler:
        raise InputError("the Dask executor needs the scheduler's address (tcp://HOST:PORT)", source="--scheduler")
    for loaded in files:
        check_output_folders(loaded, out_root)
    items = plan(files, out_root)
    for folder in {outputs.scenario_dir(item.root, item.name) for item in items}:
        if folder.is_dir():
            remove_partials(folder)
    remove_stale_scratch()
    summaries: dict[str, pd.DataFrame] = {}
    pending, skipped = [], []
    for item in items:
        if not force and is_finished(item):
            summaries[item.label] = pd.read_csv(item.run_dir / SUMMARY_FILE)
            skipped.append(item)
        else:
            pending.append(item)
    if executor == "dask":
        outcomes, where = _dask(pending, scheduler), f"Dask scheduler {scheduler}"
    elif jobs == 1 or len(pending) <= 1 or gui:
        outcomes, where = _one_by_one(pending, gui, listener), "this process"
    else:
        workers = min(jobs, len(pending))
        outcomes, where = _process_pool(pending, workers), f"{workers} worker processes"
    failures, executed = [], []
    listener.planned(pending, skipped, where)
    try:
        with _terminate_as_interrupt(), closing(outcomes):
            for item, outcome in outcomes:
                if outcome.interrupted:
                    raise KeyboardInterrupt
                summary, failure = _install(item, outcome)
                if summary is not None:
                    summaries[item.label] = summary
                    executed.append(item.label)
                    _write_sweep_summary(item.scenario_file, items, summaries)
                else:
                    failures.append(failure)
                listener.finished(item, summary, failure)
    finally:
        listener.close()
    frames = _finished(items, summaries)
    summary = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    return SweepResult(summary, tuple(failures), tuple(item.label for item in skipped), tuple(executed))
