"""The ``aipol-mj`` command line (the entry point `main`; ``python -m aipol_mj.cli``).

    aipol-mj --version                      (also: python -m aipol_mj ...)
    aipol-mj tasks [--json PATH]
    aipol-mj video DOMAIN [TASK] [--policy random|neutral] --out PATH [--seconds S]
    aipol-mj video [DOMAIN [TASK]] --agent FILE --out PATH
    aipol-mj tour [--out DIR] [--seconds S]
    aipol-mj reproduce [--quick] [--backend local|ray] [--address ADDR] [--out DIR]
    aipol-mj train DOMAIN [TASK] [--model-free] [--seed S] --out PATH
    aipol-mj evaluate DOMAIN [TASK] [--model-free] [--runs N] [--jobs J] [--json PATH]
    aipol-mj evaluate [DOMAIN [TASK]] --agent FILE [--runs N] [--jobs J] [--json PATH]

A task is ``DOMAIN TASK`` as dm_control names it (``dm_control/cartpole swingup``) or the id
``tasks`` prints (``dm_control/cartpole/swingup``); TASK may be left out where the domain has
one (`aipol_mj.catalog`, which knows every task without loading physics: --help, --version
and ``tasks`` import no MuJoCo, dm_control, scikit-learn, matplotlib or scipy). ``--task TASK``
is the old, deprecated spelling. ``--runs`` defaults to 1.

One module per command group: `tasks` (``tasks``, ``video``, ``tour``), `evaluate` (``train``,
``evaluate``; `config` reads their --set and --task-kwarg), `reproduce`; `_common` holds what
they share (lazy imports, option types, the task syntax). In each, ``add_<name>_parser``
declares a subcommand and ``_run_<name>`` runs it. ``tasks`` lists every task (the suite's,
the paper's reference bicycle, dm_control's) with its actions, control step and episode
length; ``tour`` plays a random episode of each.
``train`` fits one agent and writes its ``.npz`` file. ``evaluate`` without ``--agent`` makes
N runs as in the paper (N trainings, seeds S ... S + N - 1, each followed by
one episode from the task's standard start); with ``--agent`` it plays N episodes of that one
agent (``--jobs``: in parallel, each worker loading the file once). Both print a summary
table; ``--json`` writes ``{"runs": [...], "summary": {...}}``. The scripts of agents/ build
their parsers with `aipol_mj.scripts` (the reproduction options, shared with ``reproduce``).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Sequence

from aipol_mj import __version__
from aipol_mj.cli._common import one_line, task_form
from aipol_mj.cli.config import _config, key_value  # noqa: F401  (the agent's tests read them)
from aipol_mj.cli.evaluate import add_evaluate_parser, add_train_parser
from aipol_mj.cli.reproduce import add_reproduce_parser
from aipol_mj.cli.tasks import add_tasks_parser, add_tour_parser, add_video_parser
from aipol_mj.signals import Terminated


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="aipol-mj", description="Anti Imitation-based Policy Learning on a MuJoCo suite."
    )
    parser.add_argument("--version", action="version", version=f"aipol-mj {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True)
    for add in (
        add_tasks_parser,
        add_video_parser,
        add_tour_parser,
        add_reproduce_parser,
        add_train_parser,
        add_evaluate_parser,
    ):
        add(subparsers)
    for command in subparsers.choices.values():  # for main's messages about extra arguments
        command.set_defaults(command_parser=command)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the command; exit status 2 with a one-line message for bad input (argparse's own
    for a malformed option), 130 when interrupted (Ctrl-C), 143 on SIGTERM (``evaluate``
    writes its finished runs first). Other exceptions are bugs: they propagate."""
    args, extra = build_parser().parse_known_args(argv)
    if extra:  # the command's own `error`: its name in the message, and the form to use
        hint = ""
        if "domain" in args and not all(word.startswith("-") for word in extra):
            hint = f" (the task follows the domain: {task_form(args.command)} [options])"
        args.command_parser.error(f"unrecognized arguments: {' '.join(extra)}{hint}")
    try:
        return args.run(args)
    except BrokenPipeError:  # the reader went away (`aipol-mj tasks | head`): not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (ValueError, RuntimeError, OSError) as error:
        print(f"aipol-mj {args.command}: error: {one_line(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"aipol-mj {args.command}: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print(f"aipol-mj {args.command}: terminated", file=sys.stderr)
        return 128 + signal.SIGTERM



if __name__ == "__main__":
    sys.exit(main())
