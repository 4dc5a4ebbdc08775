"""Validates the reward-free criterion (`aipol_mj.aipol.selection.goal_score`) against the
true returns, and measures what choosing by it gives.

    python agents/selection_screen.py run cartpole/balance point_mass/easy --seeds 0-2
    python agents/selection_screen.py table [--tries 3]
    python agents/selection_screen.py export          # the store -> docs/selection_runs.jsonl

A run is one candidate config (`selection.candidates`: the screened recipes of the dm_control
tasks, `selection.derived` for the task) fitted on one task with one seed, then scored twice:
by `goal_score` (its own episodes, from starts drawn from the run's seed, the reward unread)
and by dm_control's return of one episode from the task's own start for that seed (as
``agents/goal_tasks_screen.py`` plays it). A candidate that cannot fit the task is stored with
its error. The runs are a sweep in a SQLite store (default ``runs/selection.sqlite``).

``table`` prints, per task, each candidate's mean score and return, the rank correlation
(Spearman) of score and return over every run of the task, and what the selection returns:
per seed, the return of the candidate of highest score, among all candidates and among all
but the task's own recipe (as for a task nobody screened; a recipe shared by several tasks
is named by the first); with ``--tries k``, the same over
blocks of k seeds of each candidate (a best-of-k refit).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from aipol_mj.experiments.screens import dispatch, export_runs, refuse_unknown, screen_parser
from aipol_mj.experiments.scripts import run_script
from aipol_mj.scripts import parse_seeds

EXPERIMENT = "selection"
#: The candidate name of a run of the selection itself (`run_selected`).
SELECT = "select"
#: The fingerprint of the first candidate set (before the goal tasks' second round), whose
#: first selection runs were stored before the key held it.
FIRST_SET = "5832dce8e2969023"
#: The settling rule's key in a selection run (`selection.settled` and the cost order as
#: this commit has them), so that runs of an earlier rule stay apart.
SETTLE = "last quarter within r, rise <= r/10; 20 model steps per CD state"
#: The same rule once a candidate's episodes stop at its first that does not settle, and its
#: cost counts that first episode alone.
SETTLE_EACH = SETTLE + "; episodes stop at the first unsettled, cost of one"
#: Neighbourhoods the criterion's episodes are also scored for (``table --radius``).
RADII = (0.05, 0.1, 0.2, 0.3)
#: The candidate name of the task's own screened recipe (`AIPoLConfig.for_domain`, with the
#: task's arguments and their task rules).
RECIPE = "recipe"
DM_CONTROL = ("cartpole/balance", "cartpole/swingup", "pendulum/swingup", "acrobot/swingup",
              "point_mass/easy", "reacher/easy", "reacher/hard", "ball_in_cup/catch",
              "cartpole/swingup_sparse")
#: The suite's own tasks: (domain, task, task arguments) of each name.
SUITE = {
    "suite/mountain_car": ("mountain_car", "climb", {}),
    "suite/mountain_car/frictionless": ("mountain_car", "climb", {"friction": 0.0}),
    "suite/pendulum": ("pendulum", "swingup", {}),
    "suite/pendulum/uniform": ("pendulum", "swingup", {"start": "uniform"}),
    "suite/bicycle": ("bicycle", "balance", {}),
    "reference/bicycle": ("reference/bicycle", "balance", {}),
}
TASKS = (*DM_CONTROL, *SUITE)


def load_task(name: str, seed: int):
    """The env of a task name of `TASKS` seeded by ``seed``, and its recipe's config."""
    from aipol_mj import suite
    from aipol_mj.aipol import AIPoLConfig

    if name in SUITE:
        domain, task, kwargs = SUITE[name]
        env = suite.load(domain, task, task_kwargs={**kwargs, "random": seed})
        return env, AIPoLConfig.for_domain(domain, task_kwargs=kwargs)
    domain, task = name.split("/")
    env = suite.load(f"dm_control/{domain}", task, task_kwargs={"random": seed})
    return env, AIPoLConfig.for_domain(f"dm_control/{domain}", task=task)


def run(job: dict, seed: int) -> dict:
    """One run: ``job`` holds task, candidate, criterion (GoalCriterion's fields)."""
    from aipol_mj.aipol import AIPoL, AIPoLConfig
    from aipol_mj.aipol.selection import GoalCriterion, derived, goal_score, proximity
    from aipol_mj.experiments.evaluation import run_episode

    env, recipe = load_task(job["task"], seed)
    if job["candidate"] == SELECT:
        return run_selected(env, job, seed)
    config = derived(AIPoLConfig.from_dict(job["config"]), env)
    started = time.perf_counter()
    try:
        agent = AIPoL(config).fit(env, seed=seed)
    except ValueError as error:
        return {"error": str(error), "seed": seed}
    trained = time.perf_counter()
    score_seed = int(np.random.SeedSequence([seed, 1]).generate_state(1)[0])
    score = goal_score(agent, env, GoalCriterion(**job["criterion"]), score_seed)
    cpu = time.process_time()
    record = run_episode(agent, env, seed, max_steps=job.get("max_steps"))
    record["decision_cpu_us"] = (time.process_time() - cpu) / record["steps"] * 1e6
    record.update(seed=seed, train_s=trained - started, score=score.score, near=score.near,
                  first_near=score.first_near, score_model_steps=score.model_steps,
                  score_s=score.seconds)
    for radius in RADII:  # the same episodes scored for other neighbourhoods
        record[f"score_r{radius}"], record[f"near_r{radius}"], _ = proximity(
            score.distances, radius)
    return record


def run_selected(env, job: dict, seed: int) -> dict:
    """The selection itself (`selection.select` over every candidate, ``job['tries']`` fits
    each), then the chosen agent's episode from the task's own start for ``seed``."""
    from aipol_mj.aipol.selection import GoalCriterion, candidates, select
    from aipol_mj.experiments.evaluation import run_episode

    names = list(candidates())
    started = time.perf_counter()
    chosen = select(list(candidates().values()), env, seed=seed, tries=job["tries"],
                    criterion=GoalCriterion(**job["criterion"]),
                    settle=bool(job.get("settle", False)))
    selected = time.perf_counter() - started
    cpu = time.process_time()
    record = run_episode(chosen.agent, env, seed, max_steps=job.get("max_steps"))
    record["decision_cpu_us"] = (time.process_time() - cpu) / record["steps"] * 1e6
    fitted = [(names[i], r) for i, _, r in chosen.scores if not isinstance(r, str)]
    record.update(
        seed=seed, chosen=names[chosen.index], select_s=selected, fit_s=chosen.fit_seconds,
        tried=[names[i] for i, _, _ in chosen.scores],
        scores={name: r.score for name, r in fitted},
        select_model_steps=sum(r.model_steps for _, r in fitted),
    )
    if job.get("controls"):
        record.update(controls(chosen.agent, env, seed, job.get("max_steps")))
    return record


def controls(agent, env, seed: int, max_steps: int | None) -> dict:
    """The chosen agent's planner on a constant U, ties to the neutral action and at random:
    each one's return, success and steps to the goal on the same start."""
    from aipol_mj.experiments.evaluation import constant_pseudo_value, run_episode

    out = {}
    for ties in ("neutral", "random"):
        agent.set_pseudo_value(constant_pseudo_value, ties=ties, seed=seed)
        played = run_episode(agent, env, seed, max_steps=max_steps)
        out[f"control_{ties}"] = {key: played.get(key) for key in
                                  ("return", "success", "steps_to_goal", "steps_balanced")}
    return out


def screen(args: argparse.Namespace) -> None:
    from aipol_mj.aipol.selection import candidates
    from aipol_mj.experiments.sweep import Experiment, run_sweep

    names = args.candidates or candidates()
    # A run is keyed by what it fits, so that a recipe changed later is a new run: the
    # candidate's config, or the whole candidate set's fingerprint for the selection.
    every = {name: config.to_dict() for name, config in candidates().items()}
    fingerprint = hashlib.sha256(json.dumps(every, sort_keys=True).encode()).hexdigest()[:16]
    capped = {"max_steps": args.steps} if args.steps else {}
    settle = SETTLE_EACH if args.settle else False
    grid = []
    for task in args.task:
        every[RECIPE] = load_task(task, 0)[1].to_dict()
        grid += [dict(task=task, candidate=name, criterion=criterion(args)) | capped
                 | ({"tries": args.tries, "candidates": fingerprint, "settle": settle,
                     "controls": args.controls} if name == SELECT
                    else {"config": every[name]})
                 for name in names]
    experiment = Experiment(EXPERIMENT, run, grid=grid, seeds=parse_seeds(args.seeds))
    report = run_sweep(experiment, args.store, workers=args.workers, progress=False)
    print(report, flush=True)
    for line in report.errors:
        print(line, flush=True)


def criterion(args: argparse.Namespace) -> dict:
    """The GoalCriterion fields of the arguments (--score-steps 0: the whole episode)."""
    return dict(episodes=args.episodes, steps=args.score_steps or None, radius=args.radius,
                within=args.within, start_draws=args.start_draws)


def stored(path: Path) -> list[dict]:
    """The store's runs; a run stored before the criterion had ``within`` settled only
    within r at every step, and one before ``start_draws`` played its first starts drawn."""
    from aipol_mj.experiments.store import finished_runs

    runs = finished_runs(path, EXPERIMENT)
    for r in runs:
        r["criterion"].setdefault("within", 1.0)
        r["criterion"].setdefault("start_draws", 0)
    return runs


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation (average ranks for ties)."""
    from scipy.stats import spearmanr

    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return float("nan")
    return float(spearmanr(x, y).statistic)


def chosen_returns(runs: list[dict], names: list[str], tries: int) -> list[float]:
    """Per block of ``tries`` seeds: the return of the run of highest score among ``names``."""
    by_seed = defaultdict(dict)
    for r in runs:
        by_seed[r["seed"]][r["candidate"]] = r
    seeds = sorted(by_seed)
    out = []
    for start in range(0, len(seeds) - tries + 1, tries):
        block = [by_seed[s][n] for s in seeds[start:start + tries] for n in names
                 if n in by_seed[s] and "error" not in by_seed[s][n]]
        if block:
            out.append(max(block, key=lambda r: r["score"])["return"])
    return out


def own_recipe_names(task: str) -> set[str]:
    """The candidates that are ``task``'s own screened recipe (whatever their name)."""
    from aipol_mj.aipol.selection import candidates

    own = load_task(task, 0)[1]
    return {key for key, config in candidates().items() if config == own} | {RECIPE}


def outcome(label: str, records: list[dict]) -> str:
    """One line of what ``records`` (episode records) returned and reached."""
    returns = np.array([r["return"] for r in records])
    line = (f"{label}: mean return {returns.mean():.1f}, median {np.median(returns):.1f}, "
            f"min {returns.min():.1f} ({len(records)} runs)")
    if any(r.get("success") is not None for r in records):
        line += f"; success {sum(bool(r.get('success')) for r in records)}/{len(records)}"
    steps = [r["steps_to_goal"] for r in records if r.get("steps_to_goal") is not None]
    if steps:
        line += f"; steps to the goal: mean {np.mean(steps):.1f}"
    ups = [r["time_to_up"] for r in records if r.get("time_to_up") is not None]
    if ups:
        line += f"; time to up: mean {np.mean(ups):.2f} s"
    return line


def table(args: argparse.Namespace) -> None:
    every = [r for r in stored(args.store) if not args.task or r["task"] in args.task]
    runs = [r for r in every if r["criterion"] == criterion(args)]
    selected = [r for r in runs if r["candidate"] == SELECT]
    confirming = {r["seed"] for r in selected}
    # A recipe's own episode does not depend on the criterion that scored it: one run per
    # task, candidate and seed, whatever its criterion.
    own_runs = list({(r["task"], r["candidate"], r["seed"]): r for r in every
                     if r["candidate"] != SELECT and r["seed"] in confirming}.values())
    # The screen's tables: the runs on seeds no selection was confirmed on.
    runs = [r for r in runs if r["candidate"] != SELECT and r["seed"] not in confirming]
    if args.score_radius is not None:  # the same episodes, ranked for another neighbourhood
        for r in runs:
            if "error" not in r:
                r["score"], r["near"] = r[f"score_r{args.score_radius}"], r[
                    f"near_r{args.score_radius}"]
    by_task = defaultdict(list)
    for r in runs:
        by_task[r["task"]].append(r)
    every_x, every_y = [], []
    for task, rs in sorted(by_task.items()):
        print(f"\n{task}")
        print(f"  {'candidate':<18} {'runs':>4} {'score':>6} {'near':>5} {'return':>7} "
              f"{'min':>6} {'score s':>7} {'cpu ms':>6}")
        names = sorted({r["candidate"] for r in rs})
        for name in names:
            mine = [r for r in rs if r["candidate"] == name]
            ok = [r for r in mine if "error" not in r]
            if not ok:
                print(f"  {name:<18} cannot fit: {mine[0]['error'][:60]}")
                continue
            returns = np.array([r["return"] for r in ok])
            print(f"  {name:<18} {len(ok):>4} {np.mean([r['score'] for r in ok]):6.3f} "
                  f"{np.mean([r['near'] for r in ok]):5.2f} {returns.mean():7.1f} "
                  f"{returns.min():6.1f} {np.median([r['score_s'] for r in ok]):7.1f} "
                  f"{np.mean([r['decision_cpu_us'] for r in ok]) / 1e3:6.2f}")
        ok = [r for r in rs if "error" not in r]
        x = np.array([r["score"] for r in ok])
        y = np.array([r["return"] for r in ok])
        every_x.append(x)
        every_y.append(y)
        others = [n for n in names if n not in own_recipe_names(task)]
        chosen = chosen_returns(rs, names, args.tries)
        held_out = chosen_returns(rs, others, args.tries)
        print(f"  Spearman(score, return) over {len(ok)} runs: {spearman(x, y):.2f}; chosen "
              f"(best of {args.tries} per candidate): mean return {np.mean(chosen):.1f} over "
              f"{len(chosen)}; own recipe left out: {np.mean(held_out):.1f}")
    for r in selected:  # runs stored before the key held the set: the first set's
        r.setdefault("candidates", FIRST_SET)
        r.setdefault("settle", False)
    sets = {(r["task"], r["candidates"], r["settle"]): None for r in selected}
    for task, fingerprint, settle in sorted(sets):
        rs = sorted((r for r in selected if (r["task"], r["candidates"], r["settle"])
                     == (task, fingerprint, settle)), key=lambda r: r["seed"])
        seeds_run = {r["seed"] for r in rs}
        own = [r for r in own_runs if r["task"] == task and "error" not in r
               and r["candidate"] in own_recipe_names(task) and r["seed"] in seeds_run]
        print(f"\n{task}: the selection (candidate set {fingerprint}, settle {settle}), seeds "
              f"{','.join(str(r['seed']) for r in rs)}")
        print("  " + outcome("selection", rs))
        if own:
            print("  " + outcome("own recipe", own))
        for ties in ("neutral", "random"):
            played = [r[f"control_{ties}"] for r in rs if f"control_{ties}" in r]
            if played:
                print("  " + outcome(f"control ({ties} ties)", played))
        ratio = (np.median([r["select_s"] for r in rs]) / np.median([r["train_s"] for r in own])
                 if own else np.nan)
        counts = defaultdict(int)
        for r in rs:
            counts[r["chosen"]] += 1
        print(f"  chosen {dict(sorted(counts.items()))}; tried (median) "
              f"{np.median([len(r.get('tried', r['scores'])) for r in rs]):.0f}; selection "
              f"{np.median([r['select_s'] for r in rs]):.1f} s (fits "
              f"{np.median([r['fit_s'] for r in rs]):.1f} s; {ratio:.1f} x the own recipe's "
              f"training), {np.median([r['select_model_steps'] for r in rs]):.2g} model steps")
    if every_x:
        pooled = spearman(np.concatenate(every_x), np.concatenate(every_y))
        within = np.nanmean([spearman(x, y) for x, y in zip(every_x, every_y, strict=True)])
        print(f"\nall tasks: Spearman {pooled:.2f}; mean within-task {within:.2f}")


def export(args: argparse.Namespace) -> None:
    export_runs(stored(args.store), args.jsonl,
                key=lambda r: (r["task"], r["candidate"], r["seed"]))


def main(argv=None) -> int:
    parser = screen_parser(__doc__, "runs/selection.sqlite", "docs/selection_runs.jsonl",
                           seeds="0-2")
    parser.add_argument("task", nargs="*", help=f"tasks: {', '.join(TASKS)}")
    parser.add_argument("--candidates", nargs="+", default=None,
                        help="candidate names (default: every one of selection.candidates; "
                        f"{RECIPE!r}: the task's own recipe; {SELECT!r}: the selection)")
    parser.add_argument("--episodes", type=int, default=8,
                        help="the criterion's episodes (the most, with --start-draws)")
    parser.add_argument("--start-draws", type=int, default=64,
                        help="starts drawn to choose the episodes' from (0: the first drawn)")
    parser.add_argument("--score-steps", type=int, default=1000,
                        help="the criterion's steps per episode (0: the whole episode)")
    parser.add_argument("--radius", type=float, default=0.1, help="the criterion's radius")
    parser.add_argument("--within", type=float, default=0.95,
                        help="the fraction of an episode's last quarter within the radius "
                        "for it to settle")
    parser.add_argument("--score-radius", type=float, default=None, choices=RADII,
                        help="table: rank by the score for this radius instead")
    parser.add_argument("--tries", type=int, default=1,
                        help="table: best of k seeds; run --candidates select: fits each")
    parser.add_argument("--settle", action=argparse.BooleanOptionalAction, default=True,
                        help="run --candidates select: stop at the first candidate that "
                        "settles at the goal (select's settle)")
    parser.add_argument("--controls", action="store_true",
                        help="run --candidates select: play the chosen planner on a constant "
                        "U too (ties neutral and random)")
    parser.add_argument("--steps", type=int, default=0,
                        help="cut each scored episode to this many steps (0: the whole)")
    parser.add_argument("--workers", type=int, default=1)
    args = parser.parse_intermixed_args(argv)  # the tasks may follow the options
    if args.command == "run":
        if not args.task:
            parser.error(f"run needs tasks among {', '.join(TASKS)}")
        refuse_unknown(parser, "tasks", args.task, TASKS)
    return dispatch(args, run=screen, table=table, export=export)


if __name__ == "__main__":
    sys.exit(run_script(main))
