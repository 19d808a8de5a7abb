"""Messages a user must see without ``-v``: the INFO lines of long preparations.

The first EMATO run on a machine compiles its NLP to C (it takes a while); the cache of
compiled libraries logs what it compiles, where it caches it and how long it took, at INFO on
the logger ``emato_sumo.core.native``. :func:`announcements` prints those lines on stderr while a
run executes, whatever the logging level, above a progress bar when one is shown.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Iterator
from contextlib import contextmanager

ANNOUNCED_LOGGERS = ("emato_sumo.core.native",)  # their INFO messages reach the console without -v


class _ConsoleHandler(logging.Handler):
    """Writes messages as plain lines to stderr, above a tqdm bar when one is shown."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            from tqdm import tqdm

            tqdm.write(self.format(record), file=sys.stderr)
        except Exception:  # logging must never break the run
            self.handleError(record)


@contextmanager
def announcements(loggers: tuple[str, ...] = ANNOUNCED_LOGGERS) -> Iterator[None]:
    """While the block runs, the INFO messages of ``loggers`` are printed on stderr (once, also
    with ``-v``); the loggers' settings are restored afterwards."""
    handler = _ConsoleHandler(logging.INFO)
    handler.setFormatter(logging.Formatter("%(message)s"))
    saved = []
    for name in loggers:
        logger = logging.getLogger(name)
        saved.append((logger, logger.level, logger.propagate))
        logger.setLevel(logging.INFO)
        logger.propagate = False
        logger.addHandler(handler)
    try:
        yield
    finally:
        for logger, level, propagate in saved:
            logger.removeHandler(handler)
            logger.setLevel(level)
            logger.propagate = propagate
