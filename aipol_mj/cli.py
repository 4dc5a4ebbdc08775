"""The ``aipol-mj`` command line, and the argument parsers of the scripts in agents/.

    aipol-mj video DOMAIN TASK --policy random|neutral --out PATH [--seconds S] [--camera NAME]
    aipol-mj tour [--out DIR]
    aipol-mj reproduce [--quick] [--backend local|ray] [--address ADDR] [--out DIR]
    aipol-mj train DOMAIN [--model-free] [--seed S] --out PATH
    aipol-mj evaluate DOMAIN [--model-free] [--agent PATH] --runs N [--json PATH]

Each subcommand is a pair of functions here: ``_add_<name>_parser`` declares it, ``_run_<name>``
runs it. ``train`` fits one agent and writes its ``.npz`` file. ``evaluate`` without
``--agent`` makes N runs as in the paper (N trainings, seeds S ... S + N - 1, each followed by
one episode from the task's standard start); with ``--agent`` it plays N episodes of that one
agent. Both print a summary table; ``--json`` writes ``{"runs": [...], "summary": {...}}``.
The scripts of agents/ build their parsers with `experiment_parser` and run with
`run_experiment`.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from aipol_mj import experiments, render, suite
from aipol_mj.aipol import AIPoL, AIPoLConfig
from aipol_mj.experiments.evaluation import evaluate, run_trials
from aipol_mj.experiments.sweep import BACKENDS
from aipol_mj.render import NAMED_POLICIES
from aipol_mj.reproduce import check_experiments, reproduce
from aipol_mj.validation import validate_choice, validate_output_file, validate_output_folder

# Numeric options: argparse refuses a bad value (exit 2, one line) before any work ------------


def _integer(low: int, high: int | None = None) -> Callable[[str], int]:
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


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"expected a finite number of seconds > 0, got {text!r}")
    return value


_POSITIVE = _integer(1)
_SEED = _integer(0, 2**32 - 1)


# aipol-mj video and tour -----------------------------------------------------------------


def _add_video_parser(subparsers) -> None:
    parser = subparsers.add_parser("video", help="render an episode of a suite task to MP4")
    parser.add_argument("domain")
    parser.add_argument("task")
    parser.add_argument("--policy", default="random", choices=NAMED_POLICIES)
    parser.add_argument("--out", required=True, type=Path, help="MP4 file to write")
    parser.add_argument(
        "--seconds", type=_positive_seconds, default=None,
        help="simulated seconds (default: the whole episode)",
    )
    parser.add_argument("--camera", default=None, help="MJCF camera name (default: the first)")
    parser.add_argument("--width", type=_POSITIVE, default=320, help="pixels, even")
    parser.add_argument("--height", type=_POSITIVE, default=240, help="pixels, even")
    parser.add_argument("--seed", type=_SEED, default=0)
    parser.set_defaults(run=_run_video)


def _run_video(args: argparse.Namespace) -> int:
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
    parser.add_argument(
        "--seconds", type=_positive_seconds, default=10.0, help="simulated seconds per task"
    )
    parser.add_argument("--seed", type=_SEED, default=0)
    parser.set_defaults(run=_run_tour)


def _run_tour(args: argparse.Namespace) -> int:
    validate_output_folder(args.out)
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


# aipol-mj reproduce, and the scripts of agents/ ------------------------------------------------


def _add_reproduce_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "reproduce",
        help="run the paper's experiments (Figs. 1-4): figures, CSV tables, results.md, videos",
        description="Sweeps the paper's four experiments into OUT/results.sqlite (resumable: "
        "rerun to continue), then writes OUT/<experiment>.png and .csv, OUT/results.md (the "
        "paper's claims beside the measured values) and OUT/videos/<domain>.mp4.",
    )
    add_reproduce_arguments(parser)
    parser.set_defaults(run=_run_reproduce)


def _run_reproduce(args: argparse.Namespace) -> int:
    return run_reproduce(args)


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
        "--workers", type=_POSITIVE, default=None,
        help="local worker processes (default: one per core)",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: runs/quick or runs/paper)"
    )
    parser.add_argument(
        "--retry-failed", action="store_true", help="run again the runs stored as failed"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    if choose_experiments:
        parser.add_argument(
            "--experiments",
            default=None,
            help=f"comma-separated subset of: {', '.join(experiments.EXPERIMENTS)}",
        )
        parser.add_argument("--no-videos", action="store_true", help="skip the MP4 videos")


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


def run_reproduce(
    args: argparse.Namespace,
    experiments: Sequence[str] | None = None,
    grids: dict[str, dict[str, Any]] | None = None,
    videos: bool | None = None,
) -> int:
    """Runs `reproduce` from parsed `add_reproduce_arguments` options; prints what it wrote."""
    if experiments is None and getattr(args, "experiments", None) is not None:
        experiments = [name.strip() for name in args.experiments.split(",") if name.strip()]
        experiments = check_experiments(experiments)
    if videos is None:
        videos = not getattr(args, "no_videos", False)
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
    )
    print(report.sweep)
    for path in report.files + report.videos:
        print(f"wrote {path}")
    for warning in report.warnings:
        print(f"warning: {warning}")
    print(f"done in {report.seconds / 60:.1f} min; see {report.out / 'results.md'}")
    return 0


def experiment_parser(name: str, description: str) -> argparse.ArgumentParser:
    """The parser of an agents/ script running experiment ``name``, with the reproduction
    options; its epilog shows the paper and quick defaults. The script adds its grid options."""
    paper, quick = experiments.scale(name), experiments.scale(name, quick=True)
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
        print(f"{arg_parser.prog}: error: {_one_line(error)}", file=sys.stderr)
        return 2


# aipol-mj train and evaluate --------------------------------------------------------------------


_SUMMARY_ROWS = (
    ("steps", "steps per episode"),
    ("steps_to_goal", "steps to the goal"),
    ("steps_balanced", "steps balanced"),
    ("time_to_up", "time to the up-state (s)"),
    ("train_seconds", "training time (s)"),
    ("decision_us", "decision time (us)"),
)


def _key_value(text: str) -> tuple[str, Any]:
    """KEY=VALUE with VALUE read as JSON when it parses (numbers, true/false), else a string."""
    key, separator, value = text.partition("=")
    if not separator or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "domain",
        help="mountain_car, bicycle, pendulum or reference/bicycle (the paper's own bicycle), "
        "or dm_control/<domain> with --task",
    )
    parser.add_argument("--task", default=None, help="task of the domain (default: its only one)")
    parser.add_argument(
        "--model-free", action="store_true", help="learn Q and act by pi_Q (Alg. 2)"
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        type=_key_value,
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override an AIPoLConfig field, e.g. --set u_gamma=5 (repeatable)",
    )
    parser.add_argument(
        "--task-kwarg",
        dest="task_kwargs",
        type=_key_value,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="argument of the suite task, e.g. --task-kwarg friction=0.015 (repeatable)",
    )
    parser.add_argument("--seed", type=_SEED, default=0, help="seed (of the first run)")


def _add_train_arguments(parser: argparse.ArgumentParser) -> None:
    _add_common(parser)
    parser.add_argument("--out", required=True, type=Path, help="agent file to write (.npz)")


def _add_evaluate_arguments(parser: argparse.ArgumentParser) -> None:
    _add_common(parser)
    parser.add_argument(
        "--agent", type=Path, default=None, help="evaluate this agent file instead of training"
    )
    parser.add_argument(
        "--runs", type=_POSITIVE, required=True, help="runs (or episodes with --agent)"
    )
    parser.add_argument("--json", type=Path, default=None, help="write the records here")
    parser.add_argument(
        "--max-steps", type=_POSITIVE, default=None, help="cap on an episode's steps"
    )
    parser.add_argument("--jobs", type=_POSITIVE, default=1, help="worker processes for the runs")


def _task_name(domain: str, task: str | None) -> str:
    """The task of ``domain``: the given one, or the suite domain's only task."""
    dm_tasks = {name: [t for d, t in suite.DM_CONTROL_TASKS if d == name]
                for name, _ in suite.DM_CONTROL_TASKS}
    reference = {name: [t for d, t in suite.REFERENCE_TASKS if d == name]
                 for name, _ in suite.REFERENCE_TASKS}
    validate_choice("domain", domain, (*suite.TASKS_BY_DOMAIN, *reference, *dm_tasks))
    if domain in reference:
        return task if task is not None else reference[domain][0]
    if domain in dm_tasks:
        if task is None:
            raise ValueError(f"{domain} needs --task; valid: {', '.join(dm_tasks[domain])}.")
        return validate_choice(f"task of {domain}", task, tuple(dm_tasks[domain]))
    return task if task is not None else suite.TASKS_BY_DOMAIN[domain][0]


def _config(args: argparse.Namespace) -> AIPoLConfig:
    overrides = dict(args.overrides)
    if "model_free" in overrides:
        raise ValueError("--set model_free is not a field to set; use --model-free.")
    task = args.task if args.domain.startswith("dm_control/") else None
    return AIPoLConfig.for_domain(
        args.domain, model_free=args.model_free, task=task, **overrides
    )


def _agent_path(path: Path) -> Path:
    """Where `AIPoL.save` writes ``path``: ``.npz`` appended when missing."""
    if path.is_dir():
        raise ValueError(f"--out {path} is a folder; give the agent file, such as "
                         f"{path / 'agent.npz'}.")
    return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")


def _run_train(args: argparse.Namespace) -> int:
    task = _task_name(args.domain, args.task)
    validate_output_file(_agent_path(args.out), "agent file")
    config = _config(args)
    env = suite.load(args.domain, task, task_kwargs={**dict(args.task_kwargs), "random": args.seed})
    agent = AIPoL(config).fit(env, seed=args.seed)
    path = agent.save(args.out)
    kind = "model-free (pi_Q)" if config.model_free else "model-based (pi_U)"
    print(f"AIPoL {kind} on {args.domain}/{task}, seed {args.seed}")
    for stage, seconds in agent.fit_seconds_.items():
        print(f"  {stage:<24} {seconds:8.3f} s")
    if config.model_free:
        print(f"  Q constraints: {config.q_constraints} of {agent.q_constraints_available_}")
    print(f"wrote {path}")
    return 0


def _run_evaluate(args: argparse.Namespace) -> int:
    task = _task_name(args.domain, args.task)
    if args.json is not None:  # before the runs: an unwritable path must cost no work
        validate_output_file(args.json, "--json file")
    task_kwargs = dict(args.task_kwargs)
    started = time.perf_counter()
    if args.agent is None:
        result = run_trials(
            args.domain, task, _config(args), args.runs, seed=args.seed,
            task_kwargs=task_kwargs, max_steps=args.max_steps, n_jobs=args.jobs, progress=True,
        )
        what = f"{args.runs} runs (one training and one episode each)"
    else:
        env = suite.load(args.domain, task, task_kwargs={**task_kwargs, "random": args.seed})
        agent = AIPoL.load(args.agent, env=env)
        if args.model_free != agent.config.model_free or args.overrides:
            raise ValueError(
                f"{args.agent} holds a {'model-free' if agent.config.model_free else 'model-based'}"
                " agent with its own config; drop --model-free/--set or train a new one."
            )
        result = evaluate(
            agent, env, args.runs, seed=args.seed, max_steps=args.max_steps, progress=True
        )
        result = {"runs": result["episodes"], "summary": result["summary"]}
        what = f"{args.runs} episodes of {args.agent}"
    print(f"AIPoL on {args.domain}/{task}: {what}, {time.perf_counter() - started:.1f} s")
    print(format_summary(result["summary"]))
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2))
        print(f"wrote {args.json}")
    return 0


def format_summary(summary: dict[str, Any]) -> str:
    """The summary of `aipol_mj.experiments.evaluation.summarize` as a text table."""
    lines = [f"{'successes':<28} {summary['successes']} / {summary['runs']}"]
    if summary.get("diverged"):
        lines.append(f"{'diverged (failed runs)':<28} {summary['diverged']} / {summary['runs']}")
    lines.append(f"{'':<28} {'mean':>10} {'median':>10} {'min':>10} {'max':>10}")
    for key, label in _SUMMARY_ROWS:
        stats = summary.get(key)
        if stats:
            values = " ".join(f"{stats[s]:10.4g}" for s in ("mean", "median", "min", "max"))
            lines.append(f"{label:<28} {values}")
    return "\n".join(lines)


# The command ---------------------------------------------------------------------------------


def _add_train_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "train",
        help="fit an AIPoL agent on a suite task and save it (.npz)",
        description="Generates the counter-demonstrations, fits U (and Q with --model-free) "
        "with the domain's defaults (aipol_mj.aipol.config), and writes the agent file.",
    )
    _add_train_arguments(parser)
    parser.set_defaults(run=_run_train)


def _add_evaluate_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "evaluate",
        help="N runs of AIPoL (N trainings, one episode each), or N episodes of a saved agent",
        description="Prints a summary table; --json writes {runs: [...], summary: {...}}.",
    )
    _add_evaluate_arguments(parser)
    parser.set_defaults(run=_run_evaluate)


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
    """Runs the command; exit status 2 with a one-line message for bad input (argparse's own
    for a malformed option), 130 when interrupted. Other exceptions are bugs: they propagate."""
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except (ValueError, RuntimeError, OSError) as error:
        print(f"aipol-mj {args.command}: error: {_one_line(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"aipol-mj {args.command}: interrupted", file=sys.stderr)
        return 130


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split()) or type(error).__name__


if __name__ == "__main__":
    sys.exit(main())
