"""The command-line pieces of a reproduction run, shared by ``aipol-mj reproduce`` and the
scripts of agents/ (one paper experiment each).

    parser = experiment_parser("mountain_car_friction", __doc__)
    parser.add_argument("--frictions", default=None)
    run_experiment("mountain_car_friction", parser,
                   lambda args: {"friction": parse_list(args.frictions)})

`add_reproduce_arguments` declares the options of a run (scale, backend, output),
`run_reproduce` runs `aipol_mj.reproduce.reproduce` from them and prints what it wrote.
Light to import (argparse only): ``aipol-mj --help`` builds its parsers from here; the
experiments and the reproduction are imported at their first use.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any


def lazy_function(module: str, name: str) -> Callable[..., Any]:
    """``module.name``, imported at the first call."""

    def call(*args, **kwargs):
        return getattr(importlib.import_module(module), name)(*args, **kwargs)

    call.__name__ = call.__qualname__ = name
    call.__doc__ = f"`{module}.{name}`, imported at the first call."
    return call


check_experiments = lazy_function("aipol_mj.reproduce", "check_experiments")
reproduce = lazy_function("aipol_mj.reproduce", "reproduce")
scale = lazy_function("aipol_mj.experiments", "scale")

#: What the parsers offer, as the modules define them (`aipol_mj.experiments.EXPERIMENTS`,
#: `aipol_mj.experiments.sweep.BACKENDS`; tests/test_cli_syntax.py holds them equal), without
#: importing those modules.
EXPERIMENT_NAMES = ("mountain_car_friction", "bicycle_cds", "mountain_car_maps",
                    "pendulum_sensitivity")
BACKENDS = ("local", "ray")


def integer(low: int, high: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer in [low, high] (argparse refuses others, one line)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < low or (high is not None and value > high):
            valid = f">= {low}" if high is None else f"in [{low}, {high}]"
            raise argparse.ArgumentTypeError(f"expected an integer {valid}, got {text!r}")
        return value

    parse.__name__ = "integer"  # argparse names the type in its messages
    return parse


POSITIVE = integer(1)


def one_line(error: BaseException) -> str:
    """An error's message on one line (its type's name when it has none)."""
    return " ".join(str(error).split()) or type(error).__name__


def add_reproduce_arguments(
    parser: argparse.ArgumentParser, choose_experiments: bool = True
) -> None:
    """Adds the options of a reproduction run (scale, backend, output) to ``parser``."""
    parser.add_argument(
        "--quick",
        action="store_true",
        help="reduced scale, a few minutes on a laptop (default: paper scale)",
    )
    parser.add_argument(
        "--backend",
        default="local",
        choices=BACKENDS,
        help="local processes (default) or a Ray cluster",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="Ray cluster address ('auto' on a cluster node, ray://HEAD:10001); "
        "default: a local Ray",
    )
    parser.add_argument(
        "--workers", type=POSITIVE, default=None,
        help="local worker processes (default: one per core)",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: runs/quick or runs/paper)"
    )
    parser.add_argument(
        "--retry-failed", action="store_true", help="run again the runs stored as failed"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--yes", action="store_true",
        help="start work estimated above 30 CPU-minutes (the paper scale: about 85 CPU-hours); "
        "without it such a call prints the estimate and exits with status 2",
    )
    if choose_experiments:
        parser.add_argument(
            "--experiments",
            default=None,
            help=f"comma-separated subset of: {', '.join(EXPERIMENT_NAMES)}",
        )
        parser.add_argument("--no-videos", action="store_true", help="skip the MP4 videos")
    else:  # one experiment, the script's own: no videos
        parser.set_defaults(experiments=None, no_videos=True)


def parse_list(text: str | None, kind: type = float) -> tuple | None:
    """A comma-separated command-line list as a tuple of ``kind``; None stays None.

    Raises a ValueError naming the bad item (the builders then check ranges and repeats).
    """
    if text is None:
        return None
    items = [item.strip() for item in text.split(",") if item.strip()]
    values = []
    for item in items:
        try:
            values.append(
                kind(float(item)) if kind is int and float(item).is_integer() else kind(item)
            )
        except ValueError:
            what = "an integer" if kind is int else "a number"
            raise ValueError(f"{item!r} in {text!r} is not {what}.") from None
    return tuple(values)


def parse_seeds(text: str) -> list[int]:
    """The seeds of a screen's ``--seeds``: comma-separated seeds or ranges, ``0-9,1000-1009,5``."""
    seeds: list[int] = []
    for part in text.split(","):
        low, _, high = part.partition("-")
        seeds += range(int(low), int(high or low) + 1)
    return seeds


def run_reproduce(
    args: argparse.Namespace,
    experiments: Sequence[str] | None = None,
    grids: dict[str, dict[str, Any]] | None = None,
    videos: bool | None = None,
) -> int:
    """Runs `reproduce` from parsed `add_reproduce_arguments` options; prints what it wrote."""
    if experiments is None and args.experiments is not None:
        experiments = [name.strip() for name in args.experiments.split(",") if name.strip()]
        experiments = check_experiments(experiments)
    if videos is None:
        videos = not args.no_videos
    out = args.out if args.out is not None else Path("runs") / ("quick" if args.quick else "paper")
    report = reproduce(
        out,
        quick=args.quick,
        backend=args.backend,
        address=args.address,
        workers=args.workers,
        experiments=experiments,
        grids=grids,
        videos=videos,
        retry_failed=args.retry_failed,
        progress=not args.no_progress,
        yes=args.yes,
        announce=lambda line: print(line, flush=True),
    )
    print(report.sweep)
    for path in report.files:
        print(f"wrote {path}")
    for path in report.videos:  # found already there when the videos were skipped
        print(f"{'wrote' if videos else 'kept'} {path}")
    for warning in report.warnings:
        print(f"warning: {warning}")
    print(f"done in {report.seconds / 60:.1f} min; open {report.out / 'index.html'} (the same "
          f"report as text: {report.out / 'results.md'})")
    return 0


def experiment_parser(name: str, description: str) -> argparse.ArgumentParser:
    """The parser of an agents/ script running experiment ``name``, with the reproduction
    options; its epilog shows the paper and quick defaults. The script adds its grid options."""
    paper, quick = scale(name), scale(name, quick=True)
    epilog = (
        f"Paper scale: {paper}. Quick: {quick}. The agents' hyper-parameters are the Table 1 "
        "defaults of aipol_mj.aipol.AIPoLConfig.for_domain (and SarsaConfig)."
    )
    result = argparse.ArgumentParser(description=description, epilog=epilog)
    add_reproduce_arguments(result, choose_experiments=False)
    return result


def run_experiment(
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
        return run_reproduce(args, experiments=[name], grids={name: grid}, videos=False)
    except (ValueError, RuntimeError, OSError) as error:
        print(f"{arg_parser.prog}: error: {one_line(error)}", file=sys.stderr)
        return 2
