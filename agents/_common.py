"""What the evaluation scripts of agents/ share: the command line and the run.

Each script adds the options of its grid, then hands them to `run`, which runs the sweep
(``aipol_mj.reproduce``) on its one experiment and writes its CSV and PNG figure.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from aipol_mj import experiments
from aipol_mj.reproduce import add_arguments, run_from_args


def parser(name: str, description: str) -> argparse.ArgumentParser:
    """A parser with the shared options; its epilog shows the paper and quick defaults."""
    paper, quick = experiments.scale(name), experiments.scale(name, quick=True)
    epilog = (
        f"Paper scale: {paper}. Quick: {quick}. The agents' hyper-parameters are the Table 1 "
        "defaults of aipol_mj.config.AIPoLConfig.for_domain (and SarsaConfig)."
    )
    result = argparse.ArgumentParser(description=description, epilog=epilog)
    add_arguments(result, choose_experiments=False)
    return result


def run(
    name: str,
    arg_parser: argparse.ArgumentParser,
    grid_of: Callable[[argparse.Namespace], dict],
    argv: Sequence[str] | None = None,
) -> int:
    """Parses ``argv``, runs experiment ``name`` with the grid ``grid_of(args)``; an exit code."""
    args = arg_parser.parse_args(argv)
    if args.out is None:
        args.out = Path("runs") / ("quick" if args.quick else "paper") / name
    try:
        grid = {k: v for k, v in grid_of(args).items() if v is not None}
        return run_from_args(args, experiments=[name], grids={name: grid}, videos=False)
    except (ValueError, RuntimeError, OSError) as error:
        print(f"{arg_parser.prog}: error: {error}", file=sys.stderr)
        return 2
