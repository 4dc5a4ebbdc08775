"""The ``aipol-mj`` command line.

    aipol-mj video DOMAIN TASK --policy random|neutral --out PATH [--seconds S] [--camera NAME]
    aipol-mj tour [--out DIR]
    aipol-mj reproduce [--quick] [--backend local|ray] [--address ADDR] [--out DIR]
    aipol-mj train DOMAIN [--model-free] [--seed S] --out PATH
    aipol-mj evaluate DOMAIN [--model-free] [--agent PATH] --runs N [--json PATH]

Each subcommand is a pair of functions here: ``_add_<name>_parser`` declares it, ``_run_<name>``
runs it.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path


def _add_video_parser(subparsers) -> None:
    from aipol_mj.render import NAMED_POLICIES

    parser = subparsers.add_parser("video", help="render an episode of a suite task to MP4")
    parser.add_argument("domain")
    parser.add_argument("task")
    parser.add_argument("--policy", default="random", choices=NAMED_POLICIES)
    parser.add_argument("--out", required=True, type=Path, help="MP4 file to write")
    parser.add_argument("--seconds", type=float, default=None, help="simulated seconds")
    parser.add_argument("--camera", default=None, help="MJCF camera name (default: the first)")
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--seed", type=int, default=0)
    parser.set_defaults(run=_run_video)


def _run_video(args: argparse.Namespace) -> int:
    from aipol_mj import render, suite

    env = suite.load(args.domain, args.task, task_kwargs={"random": args.seed})
    path = render.record_video(
        env,
        render.named_policy(env, args.policy, seed=args.seed),
        args.out,
        seconds=args.seconds,
        camera=args.camera if args.camera is not None else 0,
        width=args.width,
        height=args.height,
        progress=True,
    )
    print(f"wrote {path}")
    return 0


def _add_tour_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "tour", help="run a random policy on every suite task; videos and a summary"
    )
    parser.add_argument("--out", type=Path, default=Path("runs"), help="output folder")
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per task")
    parser.add_argument("--seed", type=int, default=0)
    parser.set_defaults(run=_run_tour)


def _run_tour(args: argparse.Namespace) -> int:
    from aipol_mj import render, suite

    summary = {}
    for domain, task in suite.ALL_TASKS:
        env = suite.load(domain, task, task_kwargs={"random": args.seed})
        path = args.out / f"{domain}-{task}-random.mp4"
        render.record_video(
            env, render.named_policy(env, "random", args.seed), path, seconds=args.seconds
        )
        summary[f"{domain}/{task}"] = {
            "video": str(path),
            "actions": env.task.actions.tolist(),
            "control_timestep": env.control_timestep(),
        }
        print(f"{domain}/{task}: wrote {path}")
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    return 0


def _add_reproduce_parser(subparsers) -> None:
    from aipol_mj.reproduce import add_arguments

    parser = subparsers.add_parser(
        "reproduce",
        help="run the paper's experiments (Figs. 1-4): figures, CSV tables, results.md, videos",
        description="Sweeps the paper's four experiments into OUT/results.sqlite (resumable: "
        "rerun to continue), then writes OUT/<experiment>.png and .csv, OUT/results.md (the "
        "paper's claims beside the measured values) and OUT/videos/<domain>.mp4.",
    )
    add_arguments(parser)
    parser.set_defaults(run=_run_reproduce)


def _run_reproduce(args: argparse.Namespace) -> int:
    from aipol_mj.reproduce import run_from_args

    return run_from_args(args)


def _add_train_parser(subparsers) -> None:
    from aipol_mj.commands import add_train_arguments

    parser = subparsers.add_parser(
        "train",
        help="fit an AIPoL agent on a suite task and save it (.npz)",
        description="Generates the counter-demonstrations, fits U (and Q with --model-free) "
        "with the domain's defaults (aipol_mj.config), and writes the agent file.",
    )
    add_train_arguments(parser)
    parser.set_defaults(run=_run_train)


def _run_train(args: argparse.Namespace) -> int:
    from aipol_mj.commands import run_train

    return run_train(args)


def _add_evaluate_parser(subparsers) -> None:
    from aipol_mj.commands import add_evaluate_arguments

    parser = subparsers.add_parser(
        "evaluate",
        help="N runs of AIPoL (N trainings, one episode each), or N episodes of a saved agent",
        description="Prints a summary table; --json writes {runs: [...], summary: {...}}.",
    )
    add_evaluate_arguments(parser)
    parser.set_defaults(run=_run_evaluate)


def _run_evaluate(args: argparse.Namespace) -> int:
    from aipol_mj.commands import run_evaluate

    return run_evaluate(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="aipol-mj", description="Anti Imitation-based Policy Learning on a MuJoCo suite."
    )
    subparsers = parser.add_subparsers(dest="command", required=True)
    for add in (
        _add_video_parser,
        _add_tour_parser,
        _add_reproduce_parser,
        _add_train_parser,
        _add_evaluate_parser,
    ):
        add(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except (ValueError, RuntimeError, OSError) as error:
        print(f"aipol-mj {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
