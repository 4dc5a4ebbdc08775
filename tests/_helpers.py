"""Helpers shared by the test modules (imported as ``_helpers``: pytest puts tests/ on the path)."""

import contextlib
import io

from aipol_mj import cli


def run_cli(argv: list[str]) -> tuple[int | str | None, str]:
    """(exit status, stderr) of ``aipol-mj argv``, its stdout swallowed."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = cli.main(argv)
        except SystemExit as exit_:
            code = exit_.code
    return code, err.getvalue()
