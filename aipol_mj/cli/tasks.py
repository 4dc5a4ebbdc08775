"""``aipol-mj tasks``, ``video`` and ``tour``: the suite's tasks, listed and rendered."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from aipol_mj import catalog
from aipol_mj.catalog import REFERENCE_TASK, all_tasks
from aipol_mj.cli._common import (
    NAMED_POLICIES,
    POSITIVE,
    SEED,
    TASK_SYNTAX,
    VIDEO_EXTENSIONS,
    add_task_arguments,
    positive_seconds,
    render,
    resolve_task,
    suite,
    validate_output_file,
    validate_output_folder,
)
from aipol_mj.cli.evaluate import load_agent
from aipol_mj.scripts import lazy_function

has_mjcf = lazy_function("aipol_mj.suite.environment", "has_mjcf")
task_facts = lazy_function("aipol_mj.suite.environment", "task_facts")


def add_video_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "video",
        usage="%(prog)s DOMAIN [TASK] [--policy random|neutral] --out PATH [options]\n"
        "       %(prog)s [DOMAIN [TASK]] --agent FILE --out PATH [options]",
        help="render an episode of a task to a video file (MP4, WebM, GIF, ...): a named "
        "policy, or a trained agent (--agent)",
        description="Renders one episode off-screen; each frame is labelled with the task, the "
        "simulated time, the return so far and the task's own measure (up, goal reached, "
        f"fallen). {TASK_SYNTAX} With --agent, DOMAIN [TASK] may be left out: the agent file "
        "names its task. The reference bicycle (equations) has nothing to render.",
    )
    add_task_arguments(parser, required=False)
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
        "--seconds", type=positive_seconds, default=None,
        help="simulated seconds (default: the whole episode)",
    )
    parser.add_argument("--camera", default=None, help="MJCF camera name (default: the first)")
    parser.add_argument("--width", type=POSITIVE, default=320, help="pixels, even")
    parser.add_argument("--height", type=POSITIVE, default=240, help="pixels, even")
    parser.add_argument("--seed", type=SEED, default=0)
    parser.add_argument("--no-label", action="store_true", help="frames without the text label")
    parser.set_defaults(run=_run_video)


def _run_video(args: argparse.Namespace) -> int:
    resolve_task(args, agent_names_it=args.agent is not None)
    if args.agent is not None:  # the file's task, with the arguments it was trained with
        agent = load_agent(args, {}, ("--out", args.out))
        env, policy, who = agent.env, agent.policy, f"AIPoL ({args.agent.name})"
    else:
        env = suite.load(args.domain, args.task, task_kwargs={"random": args.seed})
        policy, who = render.named_policy(env, args.policy, seed=args.seed), args.policy
    # Before any frame: the reference bicycle's physics is its equations, with no MJCF model.
    if not has_mjcf(env):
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


def add_tasks_parser(subparsers) -> None:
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


def add_tour_parser(subparsers) -> None:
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
        "--seconds", type=positive_seconds, default=10.0, help="simulated seconds per task"
    )
    parser.add_argument("--seed", type=SEED, default=0, help="seed of the tasks and policies")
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
    envs = {(domain, task): suite.load(domain, task, task_kwargs={"random": args.seed})
            for domain, task, _ in all_tasks()}
    longest = max(env.control_timestep() for env in envs.values())
    if args.seconds < longest:  # before any rendering: a video holds one control step at least
        raise ValueError(
            f"--seconds must be >= {longest:g} (the longest control step of the tasks), "
            f"got {args.seconds:g}."
        )
    from tqdm import tqdm

    summary = {}
    tasks = all_tasks()
    bar = tqdm(tasks, desc="tour", unit="task", disable=args.no_progress)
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

