"""SIGTERM as an exception: ``aipol-mj`` and the agents/ scripts end on it as on Ctrl-C.

Standard library only (the command line imports it at its start).
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator


class Terminated(BaseException):
    """SIGTERM, raised in the main thread, where the command is, so that it can keep its
    finished work (a BaseException, as KeyboardInterrupt is, so that an ``except Exception``
    does not swallow it)."""


@contextlib.contextmanager
def sigterm_raises() -> Iterator[None]:
    """Within the block, SIGTERM raises `Terminated` (outside the main thread: left as is)."""

    def terminate(signum, frame):
        raise Terminated

    try:
        previous = signal.signal(signal.SIGTERM, terminate)
    except ValueError:  # not the main thread: leave SIGTERM as it is
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
