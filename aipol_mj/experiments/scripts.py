"""The entry point of the ``agents/`` scripts: Ctrl-C and SIGTERM end them as they end
``aipol-mj``, with one line on stderr and no traceback::

    if __name__ == "__main__":
        sys.exit(run_script(main))

Ctrl-C exits with status 130 (``<script>: interrupted``), SIGTERM with 143
(``<script>: terminated``). Both are raised where the script is, so that its ``finally``
blocks run: a sweep stops its workers, an atomic write removes its temporary file.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable
from pathlib import Path

from aipol_mj.signals import Terminated, sigterm_raises

INTERRUPTED = 128 + signal.SIGINT
TERMINATED = 128 + signal.SIGTERM
__all__ = ["INTERRUPTED", "TERMINATED", "Terminated", "run_script"]


def run_script(main: Callable[[], int | None], name: str | None = None) -> int:
    """Runs ``main()`` and returns its exit status (None: 0), or 130 after Ctrl-C and 143
    after SIGTERM, each with one line on stderr naming the script (``name``, default
    ``sys.argv[0]``'s file name)."""
    name = name if name is not None else Path(sys.argv[0]).name
    try:
        with sigterm_raises():
            status = main()
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return INTERRUPTED
    except Terminated:
        print(f"{name}: terminated", file=sys.stderr)
        return TERMINATED
    return 0 if status is None else status
