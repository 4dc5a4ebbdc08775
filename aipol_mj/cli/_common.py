"""What the commands of ``aipol-mj`` share: lazy imports, option types, the task syntax.

A fast start: --help, --version and `tasks` answer without MuJoCo, dm_control, scikit-learn,
matplotlib or scipy (seconds to import). The heavy modules are imported at their first use,
inside the commands; the names below keep them reachable (and patchable).
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
from typing import Any

from aipol_mj import catalog
from aipol_mj.scripts import integer, lazy_function, one_line  # noqa: F401  (re-exported)


class _LazyModule:
    """A module imported the ordinary way at the first access to one of its attributes.

    (importlib's LazyLoader would put a half-made package in ``sys.modules``, under which a
    submodule imported elsewhere could run twice and give two copies of its classes.)
    """

    def __init__(self, name: str) -> None:
        self._name = name

    def __getattr__(self, attribute: str) -> Any:
        return getattr(importlib.import_module(self._name), attribute)

    def __repr__(self) -> str:
        return f"<{self._name}, imported at its first use>"


def _lazy_module(name: str) -> Any:
    """``name``, imported at the first access to one of its attributes."""
    return sys.modules.get(name) or _LazyModule(name)



render = _lazy_module("aipol_mj.render")
suite = _lazy_module("aipol_mj.suite")
# (aipol_mj.validation imports numpy, a tenth of a second that --help need not wait for.)
validate_output_file = lazy_function("aipol_mj.validation", "validate_output_file")
validate_output_folder = lazy_function("aipol_mj.validation", "validate_output_folder")

#: What the parsers offer, as the modules define them (`aipol_mj.render.NAMED_POLICIES` and
#: `VIDEO_CODECS`; tests/test_cli_syntax.py holds them equal), without importing them.
NAMED_POLICIES = ("random", "neutral")
VIDEO_EXTENSIONS = (".mp4", ".m4v", ".mov", ".mkv", ".avi", ".webm", ".gif")

# Numeric options: argparse refuses a bad value (exit 2, one line) before any work ------------


def positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"expected a finite number of seconds > 0, got {text!r}")
    return value



POSITIVE = integer(1)
SEED = integer(0, 2**32 - 1)


# The task of a command: DOMAIN [TASK] ------------------------------------------------------


#: How the commands name a task, for their --help.
TASK_SYNTAX = (
    "DOMAIN [TASK] as dm_control names them (dm_control/cartpole swingup), or the id that "
    "`aipol-mj tasks` prints (dm_control/cartpole/swingup); TASK may be left out where DOMAIN "
    "has one task."
)


def add_task_arguments(parser: argparse.ArgumentParser, required: bool) -> None:
    """The DOMAIN [TASK] positionals of train, evaluate and video (optional with --agent)."""
    domains = ", ".join(catalog.TASKS_BY_DOMAIN)
    parser.add_argument(
        "domain", metavar="DOMAIN", nargs=None if required else "?", default=None,
        help=f"{domains}; or a task id of `aipol-mj tasks` (mountain_car/climb)",
    )
    parser.add_argument(
        "task", metavar="TASK", nargs="?", default=None,
        help="task of the domain (default: its only one)",
    )
    # The old spelling, DOMAIN --task TASK: still read, with a warning showing the new one.
    parser.add_argument("--task", dest="task_option", default=None, help=argparse.SUPPRESS)


def task_form(command: str) -> str:
    return f"aipol-mj {command} DOMAIN [TASK]"


def resolve_task(args: argparse.Namespace, agent_names_it: bool = False) -> None:
    """Sets ``args.domain`` and ``args.task`` to the task the command names (see
    `aipol_mj.catalog.resolve`), or leaves both None when DOMAIN is left out and
    ``agent_names_it`` (the agent file's task is used). A one-line ValueError otherwise."""
    command, option = args.command, args.task_option
    if option is not None:
        if args.task is not None and args.task != option:
            raise ValueError(f"TASK {args.task} and --task {option} disagree; give the task "
                             f"once ({task_form(command)}).")
        args.task, args.task_option = option, None
        print(f"aipol-mj {command}: warning: --task is deprecated; write "
              f"aipol-mj {command} {args.domain} {option}", file=sys.stderr)
    if args.domain is None:
        if agent_names_it:
            return
        raise ValueError(f"name the task: {task_form(command)} (or --agent FILE), "
                         "as `aipol-mj tasks` lists them.")
    args.domain, args.task = catalog.resolve(args.domain, args.task, task_form(command))


def plural(count: int, noun: str) -> str:
    """'1 run', '2 runs'."""
    return f"{count} {noun}" + ("" if count == 1 else "s")
