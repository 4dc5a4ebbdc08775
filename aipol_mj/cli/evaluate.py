"""``aipol-mj train`` and ``evaluate``: fit an agent, or N runs (or N episodes of a file)."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

from aipol_mj.cli._common import (
    POSITIVE,
    SEED,
    TASK_SYNTAX,
    add_task_arguments,
    lazy_function,
    plural,
    resolve_task,
    suite,
    validate_output_file,
)
from aipol_mj.cli.config import _config, _task_kwargs, key_value
from aipol_mj.signals import Terminated, sigterm_raises

iter_agent_episodes = lazy_function("aipol_mj.experiments.evaluation", "iter_agent_episodes")
iter_trials = lazy_function("aipol_mj.experiments.evaluation", "iter_trials")
summarize = lazy_function("aipol_mj.experiments.evaluation", "summarize")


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


def _add_common(parser: argparse.ArgumentParser, seed_help: str, required: bool) -> None:
    add_task_arguments(parser, required)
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
    parser.add_argument("--seed", type=SEED, default=0, help=seed_help)


def _add_train_arguments(parser: argparse.ArgumentParser) -> None:
    _add_common(parser, "seed of the training (its CDs, RankSVM draws) and of the env",
                required=True)
    parser.add_argument("--out", required=True, type=Path, help="agent file to write (.npz)")
    parser.add_argument(
        "--select", type=POSITIVE, default=None, metavar="TRIES",
        help="fit the candidate recipes (aipol_mj.aipol.selection.candidates) TRIES times "
        "each, cheapest first, until one settles at the goal, and keep the agent that a "
        "reward-free criterion scores best (a played episode's closeness to the goal "
        "state; the reward is never read)",
    )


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
        "--runs", type=POSITIVE, default=1,
        help="runs (one training and one episode each), or episodes of --agent (default: 1)",
    )
    parser.add_argument("--json", type=Path, default=None, help="write the records here")
    parser.add_argument(
        "--max-steps", type=POSITIVE, default=None,
        help="cap on an episode's steps; a capped episode is marked \"capped\", its success "
        "decided over the steps it ran",
    )
    parser.add_argument(
        "--jobs", type=POSITIVE, default=1,
        help="worker processes for the runs (trainings), or for the episodes of --agent (each "
        "loads the file once); the records do not depend on it",
    )


def _agent_path(path: Path) -> Path:
    """Where `AIPoL.save` writes ``path``: ``.npz`` appended when missing."""
    if path.is_dir():
        raise ValueError(f"--out {path} is a folder; give the agent file, such as "
                         f"{path / 'agent.npz'}.")
    return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")


def _run_train(args: argparse.Namespace) -> int:
    from aipol_mj.aipol import AIPoL

    resolve_task(args)
    task = args.task
    # Every argument (task, config, task arguments) is checked before --out's folder is made.
    if args.select is not None and (args.model_free or args.overrides):
        raise ValueError("--select chooses among the candidate recipes as they are; drop "
                         "--model-free and --set (or train one config without --select).")
    config = _config(args)
    env = suite.load(args.domain, task, task_kwargs={**_task_kwargs(args), "random": args.seed})
    validate_output_file(_agent_path(args.out), "agent file")
    if args.select is None:
        agent = AIPoL(config).fit(env, seed=args.seed)
    else:
        agent = _selected(env, args.seed, args.select)
        config = agent.config
    path = agent.save(args.out)
    kind = "model-free (pi_Q)" if config.model_free else "model-based (pi_U)"
    print(f"AIPoL {kind} on {args.domain}/{task}, seed {args.seed}")
    for stage, seconds in agent.fit_seconds_.items():
        print(f"  {stage:<24} {seconds:8.3f} s")
    if config.model_free:
        print(f"  Q constraints: {config.q.constraints} of {agent.q_constraints_available_}")
    print(f"wrote {path}")
    return 0


def _selected(env, seed: int, tries: int) -> Any:
    """The agent `selection.select` keeps among the candidates, its choice printed."""
    from aipol_mj.aipol import selection

    candidates = selection.candidates()
    names = list(candidates)
    chosen = selection.select(list(candidates.values()), env, seed=seed, tries=tries)
    print(f"{'candidate':<20} {'fit seed':>10} {'score':>6} {'near':>5} {'first near':>10} "
          f"{'settled':>7}")
    for index, fit_seed, result in chosen.scores:  # in the order tried, cheapest first
        if isinstance(result, str):
            print(f"{names[index]:<20} {fit_seed:>10} cannot fit: {result.split(':')[0]}")
        else:
            print(f"{names[index]:<20} {fit_seed:>10} {result.score:6.3f} {result.near:5.2f} "
                  f"{result.first_near:10.0f} {result.settled:7.2f}")
    print(f"chosen: {names[chosen.index]} (fit seed {chosen.seed}; {len(chosen.scores)} of "
          f"{len(names)} candidates tried)")
    return chosen.agent


def _write_json(path: Path, document: dict) -> None:
    """Writes ``document`` to ``path`` and flushes it to the disk: a full disk or a device
    such as /dev/full fails here, not silently later."""
    with open(path, "w") as stream:
        stream.write(json.dumps(document, indent=2))
        stream.flush()
        os.fsync(stream.fileno())


def load_agent(args: argparse.Namespace, task_kwargs: dict[str, Any],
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
    resolve_task(args, agent_names_it=args.agent is not None)
    task = args.task
    task_kwargs = _task_kwargs(args)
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
        what, unit = f"{plural(args.runs, 'run')} (one training and one episode each)", "run"
    else:
        agent = load_agent(args, task_kwargs, ("--json", args.json))
        task = args.task
        if args.model_free != agent.config.model_free or args.overrides:
            raise ValueError(
                f"{args.agent} holds a {'model-free' if agent.config.model_free else 'model-based'}"
                " agent with its own config; drop --model-free/--set or train a new one."
            )
        records = iter_agent_episodes(
            args.agent, args.runs, seed=args.seed,
            task_kwargs={**task_kwargs, "random": args.seed}, max_steps=args.max_steps,
            n_jobs=args.jobs, step_progress=None, agent=agent,
        )
        what, unit = f"{plural(args.runs, 'episode')} of {args.agent}", "episode"
    if args.json is not None:  # what a killed command leaves: no run finished yet
        try:
            _write_json(args.json, {"runs": [], "summary": summarize([]), "interrupted": True})
        except OSError as error:
            raise ValueError(
                f"Cannot write the --json file {args.json}: "
                f"{error.strerror or type(error).__name__}."
            ) from None
    finished = _collect(args, records, unit)
    result = {"runs": finished, "summary": summarize(finished)}
    print(f"AIPoL on {args.domain}/{task}: {what}, {time.perf_counter() - started:.1f} s")
    print(format_summary(result["summary"]))
    if args.json is not None:
        _write_json(args.json, result)
        print(f"wrote {args.json}")
    return 0


def _collect(args: argparse.Namespace, records, unit: str) -> list[dict[str, Any]]:
    """The records of the runs, with a progress bar; on Ctrl-C or SIGTERM the runs in flight
    stop and the finished ones are written to ``--json`` before the interrupt goes on."""
    from tqdm import tqdm

    finished: list[dict[str, Any]] = []
    try:
        with sigterm_raises():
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
    return finished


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


def add_train_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "train",
        usage="%(prog)s DOMAIN [TASK] --out PATH [options]",
        help="fit an AIPoL agent on a suite task and save it (.npz)",
        description="Generates the counter-demonstrations, fits U (and Q with --model-free) "
        "with the domain's defaults (aipol_mj.aipol.config), and writes the agent file. "
        f"{TASK_SYNTAX} Every argument is checked before --out's folder is made.",
    )
    _add_train_arguments(parser)
    parser.set_defaults(run=_run_train)


def add_evaluate_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "evaluate",
        usage="%(prog)s DOMAIN [TASK] [--runs N] [options]\n"
        "       %(prog)s [DOMAIN [TASK]] --agent FILE [--runs N] [options]",
        help="N runs of AIPoL (N trainings, one episode each), or N episodes of a saved agent",
        description="Prints a summary table; --json writes {runs: [...], summary: {...}}. "
        f"{TASK_SYNTAX} With --agent, DOMAIN [TASK] may be left out: the file names its task.",
    )
    _add_evaluate_arguments(parser)
    parser.set_defaults(run=_run_evaluate)

