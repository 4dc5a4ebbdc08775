"""The ``aipol-mj`` command line, and the argument parsers of the scripts in agents/.

    aipol-mj --version                      (also: python -m aipol_mj ...)
    aipol-mj tasks [--json PATH]
    aipol-mj video DOMAIN [TASK] [--policy random|neutral] --out PATH [--seconds S]
    aipol-mj video [DOMAIN [TASK]] --agent FILE --out PATH
    aipol-mj tour [--out DIR] [--seconds S]
    aipol-mj reproduce [--quick] [--backend local|ray] [--address ADDR] [--out DIR]
    aipol-mj train DOMAIN [TASK] [--model-free] [--seed S] --out PATH
    aipol-mj evaluate DOMAIN [TASK] [--model-free] [--runs N] [--jobs J] [--json PATH]
    aipol-mj evaluate [DOMAIN [TASK]] --agent FILE [--runs N] [--json PATH]

A task is ``DOMAIN TASK`` as dm_control names it (``dm_control/cartpole swingup``) or the id
``tasks`` prints (``dm_control/cartpole/swingup``); TASK may be left out where the domain has
one (`aipol_mj.catalog`, which knows every task without loading physics: --help, --version
and ``tasks`` import no MuJoCo, dm_control, scikit-learn, matplotlib or scipy). ``--task TASK``
is the old, deprecated spelling. ``--runs`` defaults to 1.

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
import importlib
import json
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from aipol_mj import __version__, catalog
from aipol_mj.catalog import PREFIX, REFERENCE_TASK, all_tasks

if TYPE_CHECKING:
    from aipol_mj.aipol import AIPoLConfig

# A fast start: --help, --version and `tasks` answer without MuJoCo, dm_control, scikit-learn,
# matplotlib or scipy (seconds to import). The heavy modules are imported at their first use,
# inside the commands; these names keep them reachable (and patchable) as before.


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


def _lazy_function(module: str, name: str) -> Callable[..., Any]:
    """``module.name``, imported at the first call."""

    def call(*args, **kwargs):
        return getattr(importlib.import_module(module), name)(*args, **kwargs)

    call.__name__ = call.__qualname__ = name
    call.__doc__ = f"`{module}.{name}`, imported at the first call."
    return call


experiments = _lazy_module("aipol_mj.experiments")
reference = _lazy_module("aipol_mj.reference")
render = _lazy_module("aipol_mj.render")
suite = _lazy_module("aipol_mj.suite")
iter_episodes = _lazy_function("aipol_mj.experiments.evaluation", "iter_episodes")
iter_trials = _lazy_function("aipol_mj.experiments.evaluation", "iter_trials")
summarize = _lazy_function("aipol_mj.experiments.evaluation", "summarize")
check_experiments = _lazy_function("aipol_mj.reproduce", "check_experiments")
reproduce = _lazy_function("aipol_mj.reproduce", "reproduce")
# (aipol_mj.validation imports numpy, a tenth of a second that --help need not wait for.)
validate_output_file = _lazy_function("aipol_mj.validation", "validate_output_file")
validate_output_folder = _lazy_function("aipol_mj.validation", "validate_output_folder")

#: What the parsers offer, as the modules define them (`aipol_mj.experiments.EXPERIMENTS`,
#: `aipol_mj.experiments.sweep.BACKENDS`, `aipol_mj.render.NAMED_POLICIES` and `VIDEO_CODECS`;
#: tests/test_cli_syntax.py holds them equal), without importing those modules.
EXPERIMENT_NAMES = ("mountain_car_friction", "bicycle_cds", "mountain_car_maps",
                    "pendulum_sensitivity")
BACKENDS = ("local", "ray")
NAMED_POLICIES = ("random", "neutral")
VIDEO_EXTENSIONS = (".mp4", ".m4v", ".mov", ".mkv", ".avi", ".webm", ".gif")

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
        usage="%(prog)s DOMAIN [TASK] [--policy random|neutral] --out PATH [options]\n"
        "       %(prog)s [DOMAIN [TASK]] --agent FILE --out PATH [options]",
        help="render an episode of a task to a video file (MP4, WebM, GIF, ...): a named "
        "policy, or a trained agent (--agent)",
        description="Renders one episode off-screen; each frame is labelled with the task, the "
        "simulated time, the return so far and the task's own measure (up, goal reached, "
        f"fallen). {_TASK_SYNTAX} With --agent, DOMAIN [TASK] may be left out: the agent file "
        "names its task. The reference bicycle (equations) has nothing to render.",
    )
    _add_task_arguments(parser, required=False)
    parser.add_argument("--policy", default="random", choices=NAMED_POLICIES)
    parser.add_argument(
        "--agent", type=Path, default=None,
        help="an agent file of `aipol-mj train` (.npz) to act instead of --policy",
    )
    parser.add_argument(
        "--out", required=True, type=Path,
        help="video file to write; its extension names the format: "
        f"{', '.join(VIDEO_EXTENSIONS)}",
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
    _resolve_task(args, agent_names_it=args.agent is not None)
    if args.agent is not None:  # the file's task, with the arguments it was trained with
        agent = _load_agent(args, {}, ("--out", args.out))
        env, policy, who = agent.env, agent.policy, f"AIPoL ({args.agent.name})"
    else:
        env = suite.load(args.domain, args.task, task_kwargs={"random": args.seed})
        policy, who = render.named_policy(env, args.policy, seed=args.seed), args.policy
    # Before any frame: the reference bicycle's physics is its equations, with no MJCF model.
    if not hasattr(getattr(env, "physics", None), "model"):
        raise ValueError(
            f"{args.domain}/{args.task} is given by its equations and has no bodies to render; "
            "`aipol-mj video bicycle balance` renders the MuJoCo bicycle."
        )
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


def load_task(domain: str, task: str, seed: int = 0):
    """The env of a task of `all_tasks` (the reference bicycle through aipol_mj.reference)."""
    if (domain, task) == REFERENCE_TASK:
        return reference.load(random=seed)
    return suite.load(domain, task, task_kwargs={"random": seed})


def _episode_steps(env) -> float:
    # dm_control's Environment and the reference bicycle both keep their limit in steps.
    return float(getattr(env, "_step_limit", math.inf))


def task_facts(env) -> dict[str, Any]:
    """What `aipol-mj tasks` prints of an env: its actions, control step, episode length
    (`aipol_mj.catalog` holds the same of every task, for `tasks` to load none)."""
    import numpy as np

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
    for entry in catalog.TASKS:  # no env loaded: a fast answer (the facts are the envs')
        domain, task, source, facts = entry.domain, entry.task, entry.source, entry.facts()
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
        description="Plays one random-policy episode of every task `aipol-mj tasks` lists and "
        "writes OUT/<domain>-<task>-random.mp4 for each task that renders, and OUT/summary.json "
        "(each task's facts, its video and its return). Off-screen rendering dominates its "
        "cost: at the defaults it takes about 8 to 9 minutes on 2 cores, growing in "
        "proportion to --seconds. A bar counts the tasks.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--out", type=Path, default=Path("runs/tour"), help="output folder")
    parser.add_argument(
        "--seconds", type=_positive_seconds, default=10.0, help="simulated seconds per task"
    )
    parser.add_argument("--seed", type=_SEED, default=0, help="seed of the tasks and policies")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(run=_run_tour)


def _random_episode(
    env, seconds: float, seed: int, path: Path | None = None, title: str = "random"
) -> float:
    """The return of a random-policy episode of ``seconds``; with ``path``, the episode is
    rendered to that video (``title`` on its frames), its return summed from the rewards the
    video's episode got."""
    policy = render.named_policy(env, "random", seed)
    if path is not None:
        rewards = []

        class Counted:
            """``env``, its rewards kept: the video's own episode gives the return."""

            def __getattr__(self, name: str) -> Any:
                return getattr(env, name)

            def reset(self):
                rewards.clear()
                return env.reset()

            def step(self, action):
                time_step = env.step(action)
                rewards.append(float(time_step.reward or 0.0))
                return time_step

        render.record_video(
            Counted(), policy, path, seconds=seconds, label=render.episode_label(title)
        )
        return float(sum(rewards))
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
    from tqdm import tqdm

    summary = {}
    tasks = all_tasks()
    bar = tqdm(tasks, desc="tour", unit="task", disable=getattr(args, "no_progress", False))
    for domain, task, source in bar:
        env = envs[domain, task]
        name = f"{domain}/{task}"
        bar.set_postfix_str(name)
        entry: dict[str, Any] = {"source": source, **task_facts(env)}
        if (domain, task) == REFERENCE_TASK:
            entry["video"] = None
            entry["return"] = _random_episode(env, args.seconds, args.seed)
            bar.write(f"{name}: no rendering (equations); random return {entry['return']:.1f}")
        else:
            path = args.out / f"{domain.replace('/', '-')}-{task}-random.mp4"
            entry["return"] = _random_episode(env, args.seconds, args.seed, path, f"{name}, random")
            entry["video"] = str(path)
            bar.write(f"{name}: wrote {path}; random return {entry['return']:.1f}")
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
        "paper's claims beside the measured values), OUT/index.html (the same as a page) and "
        "OUT/videos/<domain>.mp4 (kept on a rerun while what makes them is unchanged). Before "
        "any run it prints the scale, the runs to do and already stored, their estimated CPU "
        "time and the output folder; work estimated above 30 CPU-minutes (the paper scale) "
        "needs --yes.",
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
        yes=getattr(args, "yes", False),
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
    "decision_mean_us": "decision cost per step (us)",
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


def _add_common(parser: argparse.ArgumentParser, seed_help: str, required: bool) -> None:
    _add_task_arguments(parser, required)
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
        "defaults read it too (the bicycle's speed); the task's seed is --seed",
    )
    parser.add_argument("--seed", type=_SEED, default=0, help=seed_help)


def _add_train_arguments(parser: argparse.ArgumentParser) -> None:
    _add_common(parser, "seed of the training (its CDs, RankSVM draws) and of the env",
                required=True)
    parser.add_argument("--out", required=True, type=Path, help="agent file to write (.npz)")


def _add_evaluate_arguments(parser: argparse.ArgumentParser) -> None:
    _add_common(
        parser, "seed of the first run (or episode); the others take the next seeds",
        required=False,
    )
    parser.add_argument(
        "--agent", type=Path, default=None,
        help="evaluate this agent file instead of training; DOMAIN [TASK] may then be left "
        "out (the file names its task)",
    )
    parser.add_argument(
        "--runs", type=_POSITIVE, default=1,
        help="runs (one training and one episode each), or episodes of --agent (default: 1)",
    )
    parser.add_argument("--json", type=Path, default=None, help="write the records here")
    parser.add_argument(
        "--max-steps", type=_POSITIVE, default=None,
        help="cap on an episode's steps; a capped episode is marked \"capped\", its success "
        "decided over the steps it ran",
    )
    parser.add_argument(
        "--jobs", type=_POSITIVE, default=1,
        help="worker processes for the runs (trainings); not with --agent, whose episodes play "
        "in one process",
    )


#: How the commands name a task, for their --help.
_TASK_SYNTAX = (
    "DOMAIN [TASK] as dm_control names them (dm_control/cartpole swingup), or the id that "
    "`aipol-mj tasks` prints (dm_control/cartpole/swingup); TASK may be left out where DOMAIN "
    "has one task."
)


def _add_task_arguments(parser: argparse.ArgumentParser, required: bool) -> None:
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


def _task_form(command: str) -> str:
    return f"aipol-mj {command} DOMAIN [TASK]"


def _resolve_task(args: argparse.Namespace, agent_names_it: bool = False) -> None:
    """Sets ``args.domain`` and ``args.task`` to the task the command names (see
    `aipol_mj.catalog.resolve`), or leaves both None when DOMAIN is left out and
    ``agent_names_it`` (the agent file's task is used). A one-line ValueError otherwise."""
    command = getattr(args, "command", None) or "train"
    option = getattr(args, "task_option", None)
    if option is not None:
        if args.task is not None and args.task != option:
            raise ValueError(f"TASK {args.task} and --task {option} disagree; give the task "
                             f"once ({_task_form(command)}).")
        args.task, args.task_option = option, None
        print(f"aipol-mj {command}: warning: --task is deprecated; write "
              f"aipol-mj {command} {args.domain} {option}", file=sys.stderr)
    if args.domain is None:
        if agent_names_it:
            return
        raise ValueError(f"name the task: {_task_form(command)} (or --agent FILE), "
                         "as `aipol-mj tasks` lists them.")
    args.domain, args.task = catalog.resolve(args.domain, args.task, _task_form(command))


def _task_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The --task-kwarg arguments; ``random`` is refused: --seed seeds the task."""
    task_kwargs = dict(args.task_kwargs)
    if "random" in task_kwargs:
        raise ValueError(
            f"--task-kwarg random={task_kwargs['random']} is not a task argument to set: the "
            "task's random state is seeded by --seed (use --seed N)."
        )
    return task_kwargs


def _config(args: argparse.Namespace) -> AIPoLConfig:
    from aipol_mj.aipol import AIPoLConfig

    overrides = dict(args.overrides)
    if "model_free" in overrides:
        raise ValueError("--set model_free is not a field to set; use --model-free.")
    _resolve_task(args)
    task = args.task if args.domain.startswith(PREFIX) else None
    return AIPoLConfig.for_domain(
        args.domain, model_free=args.model_free, task=task,
        task_kwargs=_task_kwargs(args), **overrides
    )


def _agent_path(path: Path) -> Path:
    """Where `AIPoL.save` writes ``path``: ``.npz`` appended when missing."""
    if path.is_dir():
        raise ValueError(f"--out {path} is a folder; give the agent file, such as "
                         f"{path / 'agent.npz'}.")
    return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")


def _run_train(args: argparse.Namespace) -> int:
    from aipol_mj.aipol import AIPoL

    _resolve_task(args)
    task = args.task
    # Every argument (task, config, task arguments) is checked before --out's folder is made.
    config = _config(args)
    env = suite.load(args.domain, task, task_kwargs={**_task_kwargs(args), "random": args.seed})
    validate_output_file(_agent_path(args.out), "agent file")
    agent = AIPoL(config).fit(env, seed=args.seed)
    path = agent.save(args.out)
    kind = "model-free (pi_Q)" if config.model_free else "model-based (pi_U)"
    print(f"AIPoL {kind} on {args.domain}/{task}, seed {args.seed}")
    for stage, seconds in agent.fit_seconds_.items():
        print(f"  {stage:<24} {seconds:8.3f} s")
    if config.model_free:
        print(f"  Q constraints: {config.q.constraints} of {agent.q_constraints_available_}")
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


def _load_agent(args: argparse.Namespace, task_kwargs: dict[str, Any],
                output: tuple[str, Path | None]) -> Any:
    """The `AIPoL` agent of ``--agent`` in its file's task: the task arguments
    it was trained with, updated by ``task_kwargs`` (one that changes the task is refused),
    seeded by ``--seed``. Sets ``args.domain`` and ``args.task`` to the file's task; DOMAIN
    [TASK], if given, must name it. Refuses first an ``output`` (option, path) that is the
    agent file itself (after links), which writing would destroy."""
    option, path = output
    with contextlib.suppress(OSError):  # a path not there yet is not the agent file
        if path is not None and os.path.samefile(path, args.agent):
            raise ValueError(f"{option} {path} is the agent file {args.agent}; writing it "
                             "would destroy the agent: give another path.")
    from aipol_mj.aipol import AIPoL

    agent = AIPoL.load(args.agent, task_kwargs={**task_kwargs, "random": args.seed})
    domain, task = agent.task_signature_["domain"], agent.task_signature_["task"]
    if args.domain is not None and (args.domain, args.task) != (domain, task):
        raise ValueError(f"{args.agent} holds an agent fitted for another task: {domain}/{task} "
                         f"in the file, {args.domain}/{args.task} on the command line; leave "
                         "DOMAIN [TASK] out (the file names its task).")
    args.domain, args.task = domain, task
    return agent


def _run_evaluate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    _resolve_task(args, agent_names_it=args.agent is not None)
    task = args.task
    task_kwargs = _task_kwargs(args)
    if args.agent is not None and args.jobs > 1:
        raise ValueError(
            f"--jobs {args.jobs} spreads trainings over processes (evaluate without --agent); "
            "the episodes of one agent file play in one process: drop --jobs."
        )
    started = time.perf_counter()
    # Everything is checked before the runs: bad seeds, an unwritable or full --json path;
    # the config and the task's arguments before --json's folder is made.
    if args.agent is None:
        config = _config(args)
        suite.load(args.domain, task, task_kwargs={**task_kwargs, "random": args.seed})
    if args.json is not None:
        validate_output_file(args.json, "--json file")
    if args.agent is None:
        records = iter_trials(
            args.domain, task, config, args.runs, seed=args.seed,
            task_kwargs=task_kwargs, max_steps=args.max_steps, n_jobs=args.jobs,
            step_progress=None,  # a bar over a long episode's steps, on a terminal
        )
        what, unit = f"{_plural(args.runs, 'run')} (one training and one episode each)", "run"
    else:
        agent = _load_agent(args, task_kwargs, ("--json", args.json))
        env, task = agent.env, args.task
        if args.model_free != agent.config.model_free or args.overrides:
            raise ValueError(
                f"{args.agent} holds a {'model-free' if agent.config.model_free else 'model-based'}"
                " agent with its own config; drop --model-free/--set or train a new one."
            )
        records = iter_episodes(agent, env, args.runs, seed=args.seed, max_steps=args.max_steps,
                                step_progress=None)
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
    from aipol_mj.experiments.evaluation import CRITERION_MEASURES

    runs = summary["runs"]
    lines = []
    if summary.get("successes") is not None:
        lines.append(f"{'successes':<28} {summary['successes']} / {runs}")
    if summary.get("capped"):
        lines.append(f"capped by --max-steps (success over the steps run)  "
                     f"{summary['capped']} / {runs}")
    if summary.get("diverged"):
        lines.append(f"{'diverged (failed runs)':<28} {summary['diverged']} / {runs}")
    lines.append(f"{'':<28} {'mean':>10} {'median':>10} {'min':>10} {'max':>10}")
    criterion = summary.get("criterion")
    measures = CRITERION_MEASURES.get(criterion, tuple(_SUMMARY_LABELS))
    keys = dict.fromkeys(("return", *measures, "train_seconds", "decision_us", "decision_mean_us"))
    for key in keys:
        stats = summary.get(key)
        if stats:
            values = " ".join(_cell(stats[s]) for s in ("mean", "median", "min", "max"))
            lines.append(f"{_SUMMARY_LABELS[key]:<28} {values}")
    return "\n".join(lines)


def _cell(value: float) -> str:
    """A table cell, 10 wide: a whole number or one of 10,000 and more as an integer with
    thousands separators (30,000 steps, never 3e+04), others to 4 significant digits."""
    if math.isfinite(value) and (float(value).is_integer() or abs(value) >= 1e4):
        return f"{round(value):>10,}"
    return f"{value:10.4g}"


# The command ---------------------------------------------------------------------------------


def _add_train_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "train",
        usage="%(prog)s DOMAIN [TASK] --out PATH [options]",
        help="fit an AIPoL agent on a suite task and save it (.npz)",
        description="Generates the counter-demonstrations, fits U (and Q with --model-free) "
        "with the domain's defaults (aipol_mj.aipol.config), and writes the agent file. "
        f"{_TASK_SYNTAX} Every argument is checked before --out's folder is made.",
    )
    _add_train_arguments(parser)
    parser.set_defaults(run=_run_train)


def _add_evaluate_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "evaluate",
        usage="%(prog)s DOMAIN [TASK] [--runs N] [options]\n"
        "       %(prog)s [DOMAIN [TASK]] --agent FILE [--runs N] [options]",
        help="N runs of AIPoL (N trainings, one episode each), or N episodes of a saved agent",
        description="Prints a summary table; --json writes {runs: [...], summary: {...}}. "
        f"{_TASK_SYNTAX} With --agent, DOMAIN [TASK] may be left out: the file names its task.",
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
            hint = f" (the task follows the domain: {_task_form(args.command)} [options])"
        args.command_parser.error(f"unrecognized arguments: {' '.join(extra)}{hint}")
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
