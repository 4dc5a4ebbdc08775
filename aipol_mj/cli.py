"""The ``aipol-mj`` command line, and the argument parsers of the scripts in agents/.

    aipol-mj --version
    aipol-mj tasks [--json PATH]
    aipol-mj video DOMAIN TASK [--policy random|neutral | --agent FILE] --out PATH [--seconds S]
    aipol-mj tour [--out DIR] [--seconds S]
    aipol-mj reproduce [--quick] [--backend local|ray] [--address ADDR] [--out DIR]
    aipol-mj train DOMAIN [--model-free] [--seed S] --out PATH
    aipol-mj evaluate DOMAIN [--model-free] [--agent PATH] --runs N [--json PATH]

Each subcommand is a pair of functions here: ``_add_<name>_parser`` declares it, ``_run_<name>``
runs it. ``tasks`` lists every task (the suite's, the paper's reference bicycle, dm_control's)
with its actions, control step and episode length; ``tour`` plays a random episode of each.
``train`` fits one agent and writes its ``.npz`` file. ``evaluate`` without ``--agent`` makes
N runs as in the paper (N trainings, seeds S ... S + N - 1, each followed by
one episode from the task's standard start); with ``--agent`` it plays N episodes of that one
agent. Both print a summary table; ``--json`` writes ``{"runs": [...], "summary": {...}}``.
The scripts of agents/ build their parsers with `experiment_parser` and run with
`run_experiment`.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from aipol_mj import __version__, experiments, reference, render, suite
from aipol_mj.aipol import AIPoL, AIPoLConfig
from aipol_mj.experiments.evaluation import (
    CRITERION_MEASURES,
    iter_episodes,
    iter_trials,
    summarize,
)
from aipol_mj.experiments.sweep import BACKENDS
from aipol_mj.render import NAMED_POLICIES, VIDEO_CODECS
from aipol_mj.reproduce import check_experiments, reproduce
from aipol_mj.suite.dm_control_tasks import PREFIX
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


# aipol-mj video, tour and tasks -----------------------------------------------------------


def _add_video_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "video",
        help="render an episode of a task to a video file (MP4, WebM, GIF, ...): a named "
        "policy, or a trained agent (--agent)",
        description="Renders one episode off-screen; each frame is labelled with the task, the "
        "simulated time, the return so far and the task's own measure (up, goal reached, "
        "fallen). DOMAIN TASK as in `aipol-mj tasks` (dm_control/<domain> TASK included).",
    )
    parser.add_argument("domain")
    parser.add_argument("task")
    parser.add_argument("--policy", default="random", choices=NAMED_POLICIES)
    parser.add_argument(
        "--agent", type=Path, default=None,
        help="an agent file of `aipol-mj train` (.npz) to act instead of --policy",
    )
    parser.add_argument(
        "--out", required=True, type=Path,
        help=f"video file to write; its extension names the format: {', '.join(VIDEO_CODECS)}",
    )
    parser.add_argument(
        "--seconds", type=_positive_seconds, default=None,
        help="simulated seconds (default: the whole episode)",
    )
    parser.add_argument("--camera", default=None, help="MJCF camera name (default: the first)")
    parser.add_argument("--width", type=_POSITIVE, default=320, help="pixels, even")
    parser.add_argument("--height", type=_POSITIVE, default=240, help="pixels, even")
    parser.add_argument("--seed", type=_SEED, default=0)
    parser.add_argument("--no-label", action="store_true", help="frames without the text label")
    parser.set_defaults(run=_run_video)


def _run_video(args: argparse.Namespace) -> int:
    env = suite.load(args.domain, args.task, task_kwargs={"random": args.seed})
    if args.agent is not None:
        agent = AIPoL.load(args.agent, env=env)  # refuses an agent fitted for another task
        policy, who = agent.policy, f"AIPoL ({args.agent.name})"
    else:
        policy, who = render.named_policy(env, args.policy, seed=args.seed), args.policy
    label = None if args.no_label else render.episode_label(f"{args.domain}/{args.task}, {who}")
    path = render.record_video(
        env,
        policy,
        args.out,
        seconds=args.seconds,
        camera=args.camera if args.camera is not None else 0,
        width=args.width,
        height=args.height,
        progress=True,
        label=label,
    )
    print(f"wrote {path}")
    return 0


#: The paper's own bicycle (Randlov & Alstrom's equations), not an MJCF task.
REFERENCE_TASK = ("reference/bicycle", "balance")


def all_tasks() -> list[tuple[str, str, str]]:
    """(domain, task, where it comes from) of every task: the suite's, the paper's reference
    bicycle, and dm_control's made AIPoL-ready."""
    return (
        [(domain, task, "suite") for domain, task in suite.ALL_TASKS]
        + [(*REFERENCE_TASK, "the paper's bicycle (equations; no rendering)")]
        + [(domain, task, "dm_control") for domain, task in suite.DM_CONTROL_TASKS]
    )


def load_task(domain: str, task: str, seed: int = 0):
    """The env of a task of `all_tasks` (the reference bicycle through aipol_mj.reference)."""
    if (domain, task) == REFERENCE_TASK:
        return reference.load(random=seed)
    return suite.load(domain, task, task_kwargs={"random": seed})


def _episode_steps(env) -> float:
    # dm_control's Environment and the reference bicycle both keep their limit in steps.
    return float(getattr(env, "_step_limit", math.inf))


def task_facts(env) -> dict[str, Any]:
    """What `aipol-mj tasks` prints of an env: its actions, control step, episode length."""
    dt = float(env.control_timestep())
    steps = _episode_steps(env)
    actions = np.asarray(env.task.actions)
    names = list(getattr(env.task, "ACTION_NAMES", ()) or [])
    return {
        "actions": actions.tolist(),
        "action_names": names if len(names) == len(actions) else None,
        "control_timestep": dt,
        "episode_steps": int(steps) if math.isfinite(steps) else None,
        "episode_seconds": steps * dt if math.isfinite(steps) else None,
    }


def _add_tasks_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "tasks",
        help="list every task: the suite's, the paper's bicycle, dm_control's",
        description="Each task with its discrete actions, its control step and its episode "
        "length; --json writes the same as data.",
    )
    parser.add_argument("--json", type=Path, default=None, help="write the list here as JSON")
    parser.set_defaults(run=_run_tasks)


def _actions_text(facts: dict[str, Any]) -> str:
    actions = facts["actions"]
    if facts["action_names"]:
        return f"{len(actions)}: " + ", ".join(facts["action_names"])
    rows = ["(" + ", ".join(f"{v:g}" for v in row) + ")" for row in actions]
    text = ", ".join(rows) if len(rows) <= 3 else ", ".join(rows[:2]) + ", ..."
    return f"{len(actions)}: {text}"


def _run_tasks(args: argparse.Namespace) -> int:
    if args.json is not None:
        validate_output_file(args.json, "--json file")
    listing, rows = {}, []
    for domain, task, source in all_tasks():
        facts = task_facts(load_task(domain, task))
        listing[f"{domain}/{task}"] = {"source": source, **facts}
        steps = facts["episode_steps"]
        episode = (
            f"{steps:,} steps ({facts['episode_seconds']:g} s)" if steps is not None else "no limit"
        )
        where = "reference" if domain == REFERENCE_TASK[0] else source
        rows.append((f"{domain}/{task}", where, facts, episode))
    width = max(len(name) for name, *_ in rows)
    print(f"{'task':<{width}} {'from':<12} {'control step':>12} {'episode':>22}  actions")
    for name, where, facts, episode in rows:
        print(
            f"{name:<{width}} {where:<12} {facts['control_timestep']:>10g} s "
            f"{episode:>22}  {_actions_text(facts)}"
        )
    print("reference: the paper's bicycle, Randlov & Alstrom's equations (aipol_mj.reference); "
          "no rendering")
    if args.json is not None:
        args.json.write_text(json.dumps(listing, indent=2))
        print(f"wrote {args.json}")
    return 0


def _add_tour_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "tour",
        help="run a random policy on every task (as `aipol-mj tasks` lists); videos and a summary",
    )
    parser.add_argument("--out", type=Path, default=Path("runs/tour"), help="output folder")
    parser.add_argument(
        "--seconds", type=_positive_seconds, default=10.0, help="simulated seconds per task"
    )
    parser.add_argument("--seed", type=_SEED, default=0)
    parser.set_defaults(run=_run_tour)


def _random_episode(env, seconds: float, seed: int) -> float:
    """The return of a random-policy episode of ``seconds`` (for a task with no rendering)."""
    policy = render.named_policy(env, "random", seed)
    time_step, total = env.reset(), 0.0
    for _ in range(max(1, int(round(seconds / env.control_timestep())))):
        if time_step.last():
            break
        time_step = env.step(policy(time_step))
        total += float(time_step.reward or 0.0)
    return total


def _run_tour(args: argparse.Namespace) -> int:
    validate_output_folder(args.out)
    envs = {(domain, task): load_task(domain, task, args.seed) for domain, task, _ in all_tasks()}
    longest = max(env.control_timestep() for env in envs.values())
    if args.seconds < longest:  # before any rendering: a video holds one control step at least
        raise ValueError(
            f"--seconds must be >= {longest:g} (the longest control step of the tasks), "
            f"got {args.seconds:g}."
        )
    summary = {}
    for domain, task, source in all_tasks():
        env = envs[domain, task]
        name = f"{domain}/{task}"
        entry: dict[str, Any] = {"source": source, **task_facts(env)}
        if (domain, task) == REFERENCE_TASK:
            entry["video"] = None
            entry["return"] = _random_episode(env, args.seconds, args.seed)
            print(f"{name}: no rendering (equations); random return {entry['return']:.1f}")
        else:
            path = args.out / f"{domain.replace('/', '-')}-{task}-random.mp4"
            render.record_video(
                env, render.named_policy(env, "random", args.seed), path, seconds=args.seconds,
                label=render.episode_label(f"{name}, random"),
            )
            entry["video"] = str(path)
            print(f"{name}: wrote {path}")
        summary[name] = entry
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"wrote {args.out / 'summary.json'}")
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
    for path in report.files:
        print(f"wrote {path}")
    for path in report.videos:  # found already there when the videos were skipped
        print(f"{'wrote' if videos else 'kept'} {path}")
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


_SUMMARY_LABELS = {
    "return": "return (sum of rewards)",
    "steps": "steps per episode",
    "steps_to_goal": "steps to the goal",
    "steps_balanced": "steps balanced",
    "time_to_up": "time to the up-state (s)",
    "train_seconds": "training time (s)",
    "decision_us": "decision time (us)",
}


def key_value(text: str) -> tuple[str, Any]:
    """KEY=VALUE with VALUE read as JSON when it parses (numbers, true/false), else a string."""
    key, separator, value = text.partition("=")
    if not separator or not key:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def _add_common(parser: argparse.ArgumentParser, seed_help: str) -> None:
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
        type=key_value,
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="override an AIPoLConfig field, e.g. --set u_gamma=5 (repeatable)",
    )
    parser.add_argument(
        "--task-kwarg",
        dest="task_kwargs",
        type=key_value,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="argument of the suite task, e.g. --task-kwarg friction=0.015 (repeatable); the "
        "defaults read it too (the bicycle's speed)",
    )
    parser.add_argument("--seed", type=_SEED, default=0, help=seed_help)


def _add_train_arguments(parser: argparse.ArgumentParser) -> None:
    _add_common(parser, "seed of the training (its CDs, RankSVM draws) and of the env")
    parser.add_argument("--out", required=True, type=Path, help="agent file to write (.npz)")


def _add_evaluate_arguments(parser: argparse.ArgumentParser) -> None:
    _add_common(
        parser, "seed of the first run (or episode); the others take the next seeds"
    )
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
    task = args.task if args.domain.startswith(PREFIX) else None
    return AIPoLConfig.for_domain(
        args.domain, model_free=args.model_free, task=task,
        task_kwargs=dict(args.task_kwargs), **overrides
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


class Terminated(BaseException):
    """SIGTERM, raised where the command is, so that it can keep its finished work."""


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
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


def _write_json(path: Path, document: dict) -> None:
    """Writes ``document`` to ``path`` and flushes it to the disk: a full disk or a device
    such as /dev/full fails here, not silently later."""
    with open(path, "w") as stream:
        stream.write(json.dumps(document, indent=2))
        stream.flush()
        os.fsync(stream.fileno())


def _run_evaluate(args: argparse.Namespace) -> int:
    task = _task_name(args.domain, args.task)
    task_kwargs = dict(args.task_kwargs)
    started = time.perf_counter()
    # Everything is checked before the runs: bad seeds, an unwritable or full --json path.
    if args.json is not None:
        validate_output_file(args.json, "--json file")
    if args.agent is None:
        records = iter_trials(
            args.domain, task, _config(args), args.runs, seed=args.seed,
            task_kwargs=task_kwargs, max_steps=args.max_steps, n_jobs=args.jobs,
        )
        what, unit = f"{_plural(args.runs, 'run')} (one training and one episode each)", "run"
    else:
        env = suite.load(args.domain, task, task_kwargs={**task_kwargs, "random": args.seed})
        agent = AIPoL.load(args.agent, env=env)
        if args.model_free != agent.config.model_free or args.overrides:
            raise ValueError(
                f"{args.agent} holds a {'model-free' if agent.config.model_free else 'model-based'}"
                " agent with its own config; drop --model-free/--set or train a new one."
            )
        records = iter_episodes(agent, env, args.runs, seed=args.seed, max_steps=args.max_steps)
        what, unit = f"{_plural(args.runs, 'episode')} of {args.agent}", "episode"
    if args.json is not None:  # what a killed command leaves: no run finished yet
        try:
            _write_json(args.json, {"runs": [], "summary": summarize([]), "interrupted": True})
        except OSError as error:
            raise ValueError(
                f"Cannot write the --json file {args.json}: "
                f"{error.strerror or type(error).__name__}."
            ) from None
    finished: list[dict[str, Any]] = []
    try:
        with _sigterm_raises():
            for record in tqdm(records, total=args.runs, desc=f"{args.domain} {unit}s", unit=unit):
                finished.append(record)
    except (KeyboardInterrupt, Terminated):
        records.close()  # stops the runs in flight
        if args.json is not None:
            partial = {"runs": finished, "summary": summarize(finished), "interrupted": True}
            _write_json(args.json, partial)
            print(f"interrupted: wrote the {len(finished)} finished {unit}s to {args.json}",
                  file=sys.stderr)
        raise
    result = {"runs": finished, "summary": summarize(finished)}
    print(f"AIPoL on {args.domain}/{task}: {what}, {time.perf_counter() - started:.1f} s")
    print(format_summary(result["summary"]))
    if args.json is not None:
        _write_json(args.json, result)
        print(f"wrote {args.json}")
    return 0


def format_summary(summary: dict[str, Any]) -> str:
    """The summary of `aipol_mj.experiments.evaluation.summarize` as a text table.

    Its rows are the measures that mean something for the task's success criterion
    (`CRITERION_MEASURES`), the episode return (first, the headline of dm_control's tasks,
    which have no success criterion) and the timings.
    """
    runs = summary["runs"]
    lines = []
    if summary.get("successes") is not None:
        lines.append(f"{'successes':<28} {summary['successes']} / {runs}")
    if summary.get("diverged"):
        lines.append(f"{'diverged (failed runs)':<28} {summary['diverged']} / {runs}")
    lines.append(f"{'':<28} {'mean':>10} {'median':>10} {'min':>10} {'max':>10}")
    criterion = summary.get("criterion")
    measures = CRITERION_MEASURES.get(criterion, tuple(_SUMMARY_LABELS))
    keys = dict.fromkeys(("return", *measures, "train_seconds", "decision_us"))
    for key in keys:
        stats = summary.get(key)
        if stats:
            values = " ".join(f"{stats[s]:10.4g}" for s in ("mean", "median", "min", "max"))
            lines.append(f"{_SUMMARY_LABELS[key]:<28} {values}")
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
    parser.add_argument("--version", action="version", version=f"aipol-mj {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True)
    for add in (
        _add_tasks_parser,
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
    for a malformed option), 130 when interrupted (Ctrl-C), 143 on SIGTERM (``evaluate``
    writes its finished runs first). Other exceptions are bugs: they propagate."""
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except BrokenPipeError:  # the reader went away (`aipol-mj tasks | head`): not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (ValueError, RuntimeError, OSError) as error:
        print(f"aipol-mj {args.command}: error: {_one_line(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"aipol-mj {args.command}: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print(f"aipol-mj {args.command}: terminated", file=sys.stderr)
        return 128 + signal.SIGTERM


def _plural(count: int, noun: str) -> str:
    """'1 run', '2 runs'."""
    return f"{count} {noun}" + ("" if count == 1 else "s")


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split()) or type(error).__name__


if __name__ == "__main__":
    sys.exit(main())
