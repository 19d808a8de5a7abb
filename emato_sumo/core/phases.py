"""The phases of a run and their times, logged for ``-v``.

:func:`timed_run` marks the start of a run; each :func:`lap` then logs, at INFO on the logger
``emato_sumo.phases``, the phase that just ended and the time since the previous lap (or the
start): ``png_900m/algorithm-CC: insert 0.21 s``. A run passes through ``build`` (its road and
network, then its planners and controllers), ``insert`` (SUMO started, the vehicles inserted),
``steps`` (the loop, with its step count) and ``write`` (the run's files); a car-following run
with several cycles builds, inserts and steps once per cycle. Outside a timed run a lap logs
nothing.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

LOG = logging.getLogger("emato_sumo.phases")
LOG_FORMAT = "%(levelname)s %(name)s: %(message)s"  # the command line's log lines (also in its worker processes)

_CURRENT: ContextVar[tuple[str, list[float]] | None] = ContextVar("emato_sumo_run_phases", default=None)


@contextmanager
def timed_run(label: str) -> Iterator[None]:
    """Time the phases of run ``label`` (``<scenario>/<run id>``) until the block ends; logs its total."""
    started = time.perf_counter()
    token = _CURRENT.set((label, [started]))
    try:
        yield
    finally:
        _CURRENT.reset(token)
    LOG.info("%s: done in %.2f s", label, time.perf_counter() - started)


def lap(phase: str, detail: str = "") -> None:
    """Log that ``phase`` of the current run ended: its time [s] since the previous lap, and ``detail``."""
    current = _CURRENT.get()
    if current is None:
        return
    label, last = current
    now = time.perf_counter()
    LOG.info("%s: %s %.2f s%s", label, phase, now - last[0], f" ({detail})" if detail else "")
    last[0] = now
