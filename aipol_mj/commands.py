"""The ``aipol-mj train`` and ``aipol-mj evaluate`` commands (declared in ``aipol_mj.cli``).

    aipol-mj train DOMAIN [--model-free] [--seed S] --out PATH
    aipol-mj evaluate DOMAIN [--model-free] [--agent PATH] --runs N [--json PATH]

``train`` fits one agent and writes its ``.npz`` file. ``evaluate`` without ``--agent`` makes N
runs as in the paper (N trainings, seeds S ... S + N - 1, each followed by one episode from the
task's standard start); with ``--agent`` it plays N episodes of that one agent. Both print a
summary table; ``--json`` writes ``{"runs": [...], "summary": {...}}``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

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
    parser.add_argument("domain", help="mountain_car, bicycle or pendulum")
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
    parser.add_argument("--seed", type=int, default=0, help="seed (of the first run)")


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    _add_common(parser)
    parser.add_argument("--out", required=True, type=Path, help="agent file to write (.npz)")


def add_evaluate_arguments(parser: argparse.ArgumentParser) -> None:
    _add_common(parser)
    parser.add_argument(
        "--agent", type=Path, default=None, help="evaluate this agent file instead of training"
    )
    parser.add_argument("--runs", type=int, required=True, help="runs (or episodes with --agent)")
    parser.add_argument("--json", type=Path, default=None, help="write the records here")
    parser.add_argument("--max-steps", type=int, default=None, help="cap on an episode's steps")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes for the runs")


def _task_name(domain: str, task: str | None) -> str:
    from aipol_mj import suite

    if domain not in suite.TASKS_BY_DOMAIN:
        raise ValueError(
            f"Unknown domain {domain!r}; valid: {', '.join(map(repr, suite.TASKS_BY_DOMAIN))}."
        )
    return task if task is not None else suite.TASKS_BY_DOMAIN[domain][0]


def _config(args: argparse.Namespace):
    from aipol_mj.config import AIPoLConfig

    return AIPoLConfig.for_domain(args.domain, model_free=args.model_free, **dict(args.overrides))


def run_train(args: argparse.Namespace) -> int:
    from aipol_mj import suite
    from aipol_mj.aipol import AIPoL

    task = _task_name(args.domain, args.task)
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


def run_evaluate(args: argparse.Namespace) -> int:
    from aipol_mj import suite
    from aipol_mj.evaluation import evaluate, run_trials

    if args.runs < 1:
        raise ValueError(f"--runs must be at least 1, got {args.runs}.")
    task = _task_name(args.domain, args.task)
    task_kwargs = dict(args.task_kwargs)
    started = time.perf_counter()
    if args.agent is None:
        result = run_trials(
            args.domain, task, _config(args), args.runs, seed=args.seed,
            task_kwargs=task_kwargs, max_steps=args.max_steps, n_jobs=args.jobs, progress=True,
        )
        what = f"{args.runs} runs (one training and one episode each)"
    else:
        from aipol_mj.aipol import AIPoL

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
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
        print(f"wrote {args.json}")
    return 0


def format_summary(summary: dict[str, Any]) -> str:
    """The summary of `aipol_mj.evaluation.summarize` as a text table."""
    lines = [
        f"{'successes':<28} {summary['successes']} / {summary['runs']}",
        f"{'':<28} {'mean':>10} {'median':>10} {'min':>10} {'max':>10}",
    ]
    for key, label in _SUMMARY_ROWS:
        stats = summary.get(key)
        if stats:
            values = " ".join(f"{stats[s]:10.4g}" for s in ("mean", "median", "min", "max"))
            lines.append(f"{label:<28} {values}")
    return "\n".join(lines)
