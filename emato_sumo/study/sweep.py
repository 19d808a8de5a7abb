"""Running studies: every run of one or more scenario files, resumable, failures isolated.

Each run executes in a worker (this process, local worker processes of
:mod:`emato_sumo.study.pool` or a Dask cluster) into a scratch folder of its own and hands its
files back; this process alone writes the results folder ``<out>/<scenario>/<run id>/``: it
builds the run's folder in a hidden scratch folder beside it and swaps it in as one step
(:func:`~emato_sumo.core.io.replace_folder`), so a run folder is always one run's complete
output and a rerun that fails or is killed leaves the earlier results in place. A run is
skipped when its folder holds a ``summary.csv`` and a ``scenario.yaml`` that records the same
:func:`~emato_sumo.study.run_ids.scenario_hash` (``force`` reruns it); a folder holding the
results of a different hash is never replaced without ``force`` (an input error before any run
starts). A run that raises gets an ``error.txt`` with the traceback in its folder (or, when the
folder holds earlier results, which stay, a ``rerun_error.txt`` beside them) and the others go
on; a run that meets an input error (a message naming the file and key) writes nothing. The
sweep's ``<out>/<scenario>/summary.csv`` lists the complete run folders of its runs, in sweep
order: it is rebuilt from the folders at the start and after every finished run (a kill between
a run's swap and the rebuild leaves it one run short until the next sweep starts).

One sweep at a time writes into a scenario folder: a sweep holds the folder's lock
(:func:`~emato_sumo.core.io.folder_lock`) from before it looks at the folder until its last run
is written, and a second sweep into the same folder waits for it (saying so), then skips the runs
the first one finished. A full disk stops the sweep with :class:`~emato_sumo.core.io.DiskFull`
(the folder, the space needed and free); nothing half-written is left.

libsumo is one simulation per process, so runs execute in separate processes (a worker
runs one run at a time) or, with one job, one after another in this process.

A *study file* lists scenario files (``studies: [png_900m.yaml, {file: frenet_3lane.yaml,
set: [output.traffic=true]}, ...]``, relative to the study file); :func:`emato_sumo.study.studies.load_study`
loads them all and :func:`run_sweep` runs their runs in one pool.
"""

from __future__ import annotations

import io as bytes_io
import logging
import os
import signal
import threading
import traceback
import uuid
from collections.abc import Iterator, Sequence
from contextlib import ExitStack, closing, contextmanager
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Literal

import pandas as pd
import yaml

from emato_sumo.core.callbacks import Progress
from emato_sumo.core.csvtext import csv_text
from emato_sumo.core.io import (
    disk_full_as_error,
    folder_lock,
    remove_partials,
    remove_stale_scratch,
    replace_folder,
    scratch_dir,
    write_bytes_atomic,
    write_text_atomic,
)
from emato_sumo.core.phases import LOG_FORMAT
from emato_sumo.errors import InputError
from emato_sumo.study import outputs
from emato_sumo.study.outputs import ERROR_FILE, RERUN_ERROR_FILE, SCENARIO_FILE, SUMMARY_FILE, check_output_folders, results_root
from emato_sumo.study.pool import run_in_processes
from emato_sumo.study.run import execute
from emato_sumo.study.scenario import Run, ScenarioFile

Executor = Literal["local", "dask"]

log = logging.getLogger(__name__)
_SUMO_LOCK = threading.Lock()  # one simulation at a time per process (a Dask worker may run tasks in threads)


# -- what a run hands back -------------------------------------------------------------------


@dataclass(frozen=True)
class RunOutcome:
    """What a worker returns for one run: the run folder's files (name -> content), or the
    traceback of the exception it raised, or an input error's message."""

    files: dict[str, bytes] = field(default_factory=dict)
    error: str | None = None
    input_error: str | None = None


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


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) stopped a sweep: ``stopped`` runs were under way (they wrote
    nothing), ``not_started`` never started, ``finished`` are complete in their folders."""

    def __init__(self, stopped: int, not_started: int, finished: int):
        self.stopped, self.not_started, self.finished = stopped, not_started, finished
        super().__init__(stopped, not_started, finished)

    def __str__(self) -> str:
        later = f", {self.not_started} not started" if self.not_started else ""
        return (f"stopped {self.stopped} unfinished run(s), which wrote nothing{later}; the {self.finished} finished "
                "run(s) are in place: run the same command again to resume")


class SweepListener:
    """What a sweep reports while it runs (the command line's progress display subclasses it)."""

    def waiting(self, folder: Path, holder: int | None) -> None:
        """Another sweep (process ``holder``, when known) writes into ``folder``: this one waits for it to end."""
        log.warning("%s", waiting_message(folder, holder))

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


def waiting_message(folder: Path, holder: int | None) -> str:
    """What a sweep says while it waits for another one writing into ``folder``."""
    who = f" (process {holder})" if holder is not None else ""
    return f"another sweep{who} is writing into {folder}: waiting for it to finish (Ctrl-C stops waiting)"


_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def recorded_hash(run_dir: Path) -> str | None:
    """The :func:`~emato_sumo.study.run_ids.scenario_hash` the complete results in ``run_dir``
    were computed for: ``None`` when the folder holds no ``summary.csv``, ``""`` when it holds
    one without a readable record in its ``scenario.yaml``."""
    if not (run_dir / SUMMARY_FILE).is_file():
        return None
    try:
        recorded = yaml.load((run_dir / SCENARIO_FILE).read_text(), Loader=_YAML_LOADER)["run"]["scenario_hash"]
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return ""
    return recorded if isinstance(recorded, str) else ""


def is_finished(item: PlannedRun) -> bool:
    """Whether the run's folder holds a ``summary.csv`` written for the same resolved scenario
    (its ``scenario.yaml`` records the run's :attr:`~emato_sumo.study.scenario.Run.scenario_hash`)."""
    return recorded_hash(item.run_dir) == item.run.scenario_hash


# -- executors: each yields (run, outcome) as runs end and adds a run's label to started as it begins --


def _one_by_one(items: Sequence[PlannedRun], gui: bool, listener: SweepListener, started: set[str]) -> Iterator[tuple[PlannedRun, RunOutcome]]:
    for item in items:
        progress = listener.run_progress(item)
        started.add(item.label)
        try:
            yield item, execute_task(item.run, item.name, gui, progress)
        finally:
            if hasattr(progress, "close"):
                progress.close()


def _task_at_level(log_level: int, run: Run, scenario_name: str) -> RunOutcome:
    """:func:`execute_task` in a worker process that logs at the parent's level (``-v``: each run's phases)."""
    logging.basicConfig(level=log_level, format=LOG_FORMAT)
    return execute_task(run, scenario_name)


def _local_workers(items: Sequence[PlannedRun], jobs: int, started: set[str]) -> Iterator[tuple[PlannedRun, RunOutcome]]:
    """The runs in ``jobs`` worker processes (:func:`~emato_sumo.study.pool.run_in_processes`):
    a run whose worker died fails with the reason, the others go on in fresh workers."""
    level = logging.getLogger().getEffectiveLevel()
    tasks = [(item, _task_at_level, (level, item.run, item.name)) for item in items]
    for item, end in run_in_processes(tasks, jobs, lambda item: started.add(item.label)):
        if end.interrupted:
            raise KeyboardInterrupt
        yield item, end.value if end.lost is None else RunOutcome(error=f"{end.lost}\n")


def _dask(items: Sequence[PlannedRun], scheduler: str, started: set[str]) -> Iterator[tuple[PlannedRun, RunOutcome]]:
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
        started.update(item.label for item in items)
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
    """Write a run's outcome into its folder; returns its summary rows or its failure.

    The new folder is built beside the run folder and swapped in whole; a failure beside a
    folder holding complete earlier results leaves them and writes ``rerun_error.txt``."""
    run_dir = item.run_dir
    if outcome.input_error is not None:
        return None, RunFailure(item.name, item.run.run_id, outcome.input_error, None)
    if outcome.error is not None and recorded_hash(run_dir) is not None:
        with disk_full_as_error(run_dir, len(outcome.error.encode())):
            path = write_text_atomic(outcome.error, run_dir / RERUN_ERROR_FILE)
        return None, RunFailure(item.name, item.run.run_id, f"{_last_line(outcome.error)} (the earlier results stay in place)", path)
    files = outcome.files if outcome.error is None else {ERROR_FILE: outcome.error.encode()}
    with disk_full_as_error(run_dir, sum(map(len, files.values()))), scratch_dir("install", run_dir.parent) as new:
        for name in sorted(files, key=lambda name: name == SUMMARY_FILE):  # the summary last, and removed first (below):
            (Path(new) / name).write_bytes(files[name])  # a folder left by a kill is never taken for a complete run
        replace_folder(new, run_dir)
        (Path(new) / SUMMARY_FILE).unlink(missing_ok=True)  # the earlier folder, swapped out
    if outcome.error is not None:
        return None, RunFailure(item.name, item.run.run_id, _last_line(outcome.error), run_dir / ERROR_FILE)
    return pd.read_csv(bytes_io.BytesIO(files[SUMMARY_FILE])), None


def _rows(items: Sequence[PlannedRun], finished_only: bool = True) -> list[pd.DataFrame]:
    """The summaries in the run folders of ``items``, in their order: those finished for this
    scenario (:func:`is_finished`), or with ``finished_only=False`` every complete one (also
    results of an earlier scenario that a failed ``--force`` rerun left in place)."""
    return [pd.read_csv(item.run_dir / SUMMARY_FILE) for item in items
            if (is_finished(item) if finished_only else recorded_hash(item.run_dir) is not None)]


def _write_sweep_summary(scenario_file: ScenarioFile, items: Sequence[PlannedRun]) -> None:
    """Rebuild ``<root>/<scenario>/summary.csv`` of ``scenario_file`` from its complete run
    folders (multi-run files only; removed when there is none)."""
    if len(scenario_file.runs) < 2:
        return
    own = [item for item in items if item.scenario_file is scenario_file]
    table = outputs.scenario_dir(own[0].root, own[0].name) / SUMMARY_FILE
    frames = _rows(own, finished_only=False)
    if not frames:
        table.unlink(missing_ok=True)
        return
    content = csv_text(pd.concat(frames, ignore_index=True)).encode()
    with disk_full_as_error(table.parent, len(content)):
        write_bytes_atomic(content, table)


def _pending(items: Sequence[PlannedRun], force: bool) -> tuple[list[PlannedRun], list[PlannedRun]]:
    """The runs to execute and those skipped as finished. Without ``force``, run folders that
    hold the results of a different resolved scenario are an :class:`InputError` naming them,
    both hashes and the ways out."""
    pending, skipped, foreign = [], [], []
    for item in items:
        recorded = recorded_hash(item.run_dir)
        if recorded == item.run.scenario_hash and not force:
            skipped.append(item)
            continue
        pending.append(item)
        if recorded is not None and recorded != item.run.scenario_hash:
            foreign.append((item, recorded))
    if foreign and not force:
        shown = "; ".join(f"{item.label} (recorded {recorded[:12] or 'none'}, this run {item.run.scenario_hash[:12]})"
                          for item, recorded in foreign[:3])
        more = f"; and {len(foreign) - 3} more" if len(foreign) > 3 else ""
        raise InputError(f"{len(foreign)} run folder(s) under {foreign[0][0].root} hold the results of a different resolved scenario "
                         f"(a value that is not swept, or a file the scenario names, changed; scenario_hash in their scenario.yaml): "
                         f"{shown}{more}. Nothing was run: --force (force=True) replaces them, or choose another --out to keep both")
    return pending, skipped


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
    Ctrl-C (or SIGTERM) stops every run at once and raises :class:`SweepInterrupted` (a
    :class:`KeyboardInterrupt`); finished runs stay, nothing half-written is left. Raises
    :class:`InputError` before any run starts when a run folder holds the results of a
    different resolved scenario (unless ``force``), :class:`~emato_sumo.core.io.DiskFull` when
    the results cannot be written for lack of space (the sweep stops).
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
    started: set[str] = set()
    ended: set[str] = set()
    failures, executed = [], []
    with ExitStack() as locks:
        for folder in sorted({outputs.scenario_dir(item.root, item.name).resolve() for item in items}):  # one lock per folder
            with disk_full_as_error(folder):
                locks.enter_context(folder_lock(folder, partial(listener.waiting, folder)))
            remove_partials(folder)
            remove_stale_scratch(folder)
        remove_stale_scratch()
        pending, skipped = _pending(items, force)
        for loaded in files:
            _write_sweep_summary(loaded, items)
        if executor == "dask":
            outcomes, where = _dask(pending, scheduler, started), f"Dask scheduler {scheduler}"
        elif jobs == 1 or len(pending) <= 1 or gui:
            outcomes, where = _one_by_one(pending, gui, listener, started), "this process"
        else:
            workers = min(jobs, len(pending))
            outcomes, where = _local_workers(pending, workers, started), f"{workers} worker processes"
        listener.planned(pending, skipped, where)
        try:
            with _terminate_as_interrupt(), closing(outcomes):
                for item, outcome in outcomes:
                    ended.add(item.label)
                    summary, failure = _install(item, outcome)
                    if summary is not None:
                        executed.append(item.label)
                        _write_sweep_summary(item.scenario_file, items)
                    else:
                        failures.append(failure)
                    listener.finished(item, summary, failure)
        except KeyboardInterrupt:
            raise SweepInterrupted(len(started - ended), len(pending) - len(started), len(skipped) + len(executed)) from None
        finally:
            listener.close()
        frames = _rows(items)
    summary = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    return SweepResult(summary, tuple(failures), tuple(item.label for item in skipped), tuple(executed))
