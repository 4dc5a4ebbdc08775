"""Screens and confirms AIPoL recipes on dm_control's goal tasks, beside the controls.

    python agents/goal_tasks_screen.py run point_mass/easy --variants first greedy2 --seeds 0-9
    python agents/goal_tasks_screen.py run reacher/easy reacher/hard --variants balance \
        --seeds 1000-1009
    python agents/goal_tasks_screen.py table [--task reacher/easy]
    python agents/goal_tasks_screen.py export            # the store -> docs/goal_tasks_runs.jsonl

A run is one training with its own seed and one episode from dm_control's own start (1,000
steps unless ``--steps`` cuts it), scored by dm_control's own return, with the episode record
of ``aipol_mj.experiments.evaluation.run_episode`` (``decision_mean_us``: the cost of a
decision per control step, amortised over the episode). Every variant runs beside its two
controls (``--no-control`` skips them): the same planner on a constant U with its ties going
to the neutral action (``neutral``), and with its ties ordered at random (``random``,
``set_pseudo_value(constant, ties="random", seed=seed)``).

The runs are a sweep (``aipol_mj.experiments.sweep``) in a SQLite store (default
``runs/goal_tasks.sqlite``), keyed by the run's whole config: a stopped screen resumes where it
stopped, and a variant whose fields change is a new one. ``export`` writes every stored run as
one JSON line; ``docs/goal_tasks.md`` keeps the tables.

The variants are field dicts over the goal tasks' first configs (pinned in `FIRST`, so that a
variant keeps its meaning as the recipes in ``dm_control_defaults`` change); ``recipe`` is
``AIPoLConfig.for_domain`` as it is now.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from aipol_mj.experiments.screens import (
    dispatch,
    export_runs,
    play_variant,
    refuse_unknown,
    screen_parser,
)
from aipol_mj.experiments.scripts import run_script
from aipol_mj.scripts import parse_seeds

#: The first configs of the goal tasks (dm_control_defaults' ``_GOAL``, before this screen).
_GOAL = dict(n_cds=10, cd_length=200, cd_start="target", cd_controller="random", u_C=1.0,
             planner="sampling")
FIRST: dict[str, dict] = {
    "point_mass/easy": dict(_GOAL, u_features="quadratic", cd_mirror=True),
    "reacher/easy": dict(_GOAL, u_gamma=5.0),
    "reacher/hard": dict(_GOAL, u_gamma=5.0),
    "ball_in_cup/catch": dict(_GOAL, u_features="quadratic"),
    "cartpole/swingup": {},  # the recipe as it is: its re-measure
}
#: Fields that leave the sampling planner for the greedy one (Eq. 5-6 with a look-ahead).
_GREEDY = dict(planner="greedy")
_NEAR = dict(planner="greedy", lookahead=2, hold=2, tail=30, tail_top=1)
#: A balance-like recipe (cartpole/balance's: mirrored CDs, 2-step look-ahead, neutral tail).
_BALANCE = dict(cd_start="target", cd_mirror=True, u_features="quadratic", u_C=1.0,
                lookahead=2, hold=2, tail=30, tail_top=1, n_cds=20, cd_length=120,
                cd_controller="random")
_SWING = dict(n_cds=20, cd_length=300, cd_start="target", cd_controller="neutral",
              cd_mirror=True, cd_damping=0.02, cd_slide_damping=0.2, planner="sampling",
              planner_options={"segments": 12}, u_features="rbf", u_gamma=30.0, u_C=1.0)

#: suite.load's own arguments (AIPoLTask's) that a variant's task_kwargs may hold.
_READY = ("symmetries", "features", "bounds")
#: The bases a variant is made from: a task's FIRST config, or one of these field dicts.
BASES: dict[str, dict] = {"balance": _BALANCE, "swing": _SWING}

#: name -> (base: 'first', a name of BASES, or None for the recipe of today; fields over the
#: base; task_kwargs)
VARIANTS: dict[str, tuple[str | None, dict, dict]] = {
    "first": ("first", {}, {}),
    "recipe": (None, {}, {}),
    # Planners, from the first config.
    "greedy1": ("first", _GREEDY, {}),
    "greedy2": ("first", dict(_GREEDY, lookahead=2), {}),
    "greedy2_tail": ("first", _NEAR, {}),
    "seg12": ("first", dict(planner_options={"segments": 12}), {}),
    "seg8x3": ("first", dict(planner_options={"segments": 8, "segment_steps": 3,
                                              "replan": 3}), {}),
    # Whole recipes of the cart-pole: its balance (greedy, 2-step look-ahead, neutral tail,
    # 20 random mirrored CDs of 120, quadratic U), its swing-up's sampling part.
    "balance": ("balance", {}, {}),
    "swing": ("swing", {}, {}),
}


def add_variant(name: str, base: str, task_kwargs: dict | None = None, **overrides) -> None:
    """A variant of ``base`` (a variant's name) with ``overrides`` (planner_options add)."""
    root, fields, kwargs = VARIANTS[base]
    options = {**fields.get("planner_options", {}), **overrides.pop("planner_options", {})}
    merged = {**fields, **overrides}
    if options:
        merged["planner_options"] = options
    VARIANTS[name] = (root, merged, {**kwargs, **(task_kwargs or {})})


# One change at a time from the balance recipe.
add_variant("balance_hold1", "balance", hold=1)
add_variant("balance_tail60", "balance", tail=60)
add_variant("balance_tail0", "balance", tail=0, tail_top=0)
add_variant("balance_neutral", "balance", cd_controller="neutral")
add_variant("balance_cds40", "balance", n_cds=40)
add_variant("balance_len300", "balance", cd_length=300)
add_variant("balance_no_mirror", "balance", cd_mirror=False)
add_variant("balance_rbf5", "balance", u_features="rbf", u_gamma=5.0)
add_variant("balance_rbf30", "balance", u_features="rbf", u_gamma=30.0)
add_variant("balance_la1", "balance", lookahead=1, tail_top=0)
add_variant("balance_la3", "balance", lookahead=3)
add_variant("balance_la1_tail10", "balance_la1", tail=10)
add_variant("la1_len300", "balance_la1", cd_length=300)
add_variant("la1_tail20", "balance_la1", tail=20)
# Five actions (the neutral one and each actuator alone at its low and its high): 5 branches.
add_variant("la1_a5", "balance_la1", task_kwargs={"actions": "one_at_a_time"})
add_variant("la1_len600", "balance_la1", cd_length=600)
# The reacher declares no symmetry: the balance recipe unmirrored, and from there.
add_variant("nm_rbf5", "balance_no_mirror", u_features="rbf", u_gamma=5.0)
add_variant("nm_rbf20", "balance_no_mirror", u_features="rbf", u_gamma=20.0)
add_variant("nm_hold1", "balance_no_mirror", hold=1)
add_variant("nm_cds40", "balance_no_mirror", n_cds=40)
add_variant("nm_len400", "balance_no_mirror", cd_length=400)
# From nm_cds40, for the reacher's small target (hard).
add_variant("c40_hold1", "nm_cds40", hold=1)
add_variant("c40_la1", "nm_cds40", lookahead=1, tail_top=0)
add_variant("c40_cds80", "nm_cds40", n_cds=80)
# Five torque levels per actuator, all 25 combinations (finer stops on a small target).
_LEVELS = (-1.0, -0.3, 0.0, 0.3, 1.0)
_A25 = [[a, b] for a in _LEVELS for b in _LEVELS]
add_variant("c40_a25", "nm_cds40", task_kwargs={"actions": _A25})
add_variant("c40_la1_a25", "c40_la1", task_kwargs={"actions": _A25})
# Each decision followed for the 2 steps its branch held the action: half the decisions.
add_variant("la1_commit2", "balance_la1", commit=2)
add_variant("len300_commit2", "la1_len300", commit=2)
add_variant("l300c2_cds40", "len300_commit2", n_cds=40)
add_variant("l300c2_len600", "len300_commit2", cd_length=600)
add_variant("l300c2_cds80", "len300_commit2", n_cds=80)
# The reacher's mirror symmetries in what U reads (to_target, velocity): across the world's
# x axis, its y axis, and both (a half turn). The arm's angles (not read by U) keep their sign.
_REACHER_MIRRORS = [{"to_target": [1.0, -1.0], "velocity": -1.0},
                    {"to_target": [-1.0, 1.0], "velocity": -1.0},
                    {"to_target": -1.0}]
add_variant("sym", "balance", task_kwargs={"symmetries": _REACHER_MIRRORS})
# nm_cds40 as the first round ran it on the reacher: 9 actions, no symmetry declared.
add_variant("nm_cds40_a9", "nm_cds40", task_kwargs={"actions": "product", "symmetries": []})
add_variant("sym_hold1", "sym", hold=1)
add_variant("sym_la1", "sym", lookahead=1, tail_top=0)
add_variant("sym_la1_a25", "sym_la1", task_kwargs={"actions": _A25})
# From the swing-up's sampling part.
add_variant("swing_random", "swing", cd_controller="random")
add_variant("swing_undamped", "swing", cd_damping=0.0, cd_slide_damping=0.0)
add_variant("swing_quadratic", "swing", u_features="quadratic", u_gamma=None)


def variant_fields(task: str, variant: str) -> dict | None:
    """The AIPoLConfig fields of ``variant`` on ``task`` (None: the recipe of today)."""
    root, overrides, _ = VARIANTS[variant]
    if root is None:
        return None
    base = FIRST[task] if root == "first" else BASES[root]
    fields = {**base, **overrides}
    fields = {k: v for k, v in fields.items() if v is not None}
    options = {**base.get("planner_options", {}), **overrides.get("planner_options", {})}
    if options:
        fields["planner_options"] = options
    if fields.get("planner") == "greedy":
        fields.pop("planner_options", None)
    return fields


def run(job: dict, seed: int) -> dict:
    """One run of a sweep: ``job`` holds task, variant, fields (None: the recipe), task_kwargs,
    control ('none', 'neutral', 'random') and max_steps (None: the whole episode)."""
    from aipol_mj import suite

    domain, task = job["task"].split("/")
    # The AIPoLTask arguments of suite.load (a variant's symmetries, ...) beside the factory's.
    kwargs = dict(job["task_kwargs"])
    ready = {name: kwargs.pop(name) for name in _READY if name in kwargs}
    env = suite.load(f"dm_control/{domain}", task, task_kwargs={**kwargs, "random": seed},
                     **ready)
    return play_variant(env, domain, task, job["fields"], seed, job["control"],
                        max_steps=job["max_steps"])


def jobs(task: str, variants: list[str], controls: list[str], steps: int | None) -> list[dict]:
    out = []
    for variant in variants:
        fields = variant_fields(task, variant)
        task_kwargs = VARIANTS[variant][2]
        for control in controls:
            out.append(dict(task=task, variant=variant, fields=fields, task_kwargs=task_kwargs,
                            control=control, max_steps=steps))
    return out


EXPERIMENT = "goal_tasks"


def screen(args: argparse.Namespace) -> None:
    from aipol_mj.experiments.sweep import Experiment, run_sweep

    controls = ["none"] if args.no_control else ["none", "neutral", "random"]
    grid = [job for task in args.task for job in jobs(task, args.variants, controls, args.steps)]
    experiment = Experiment(EXPERIMENT, run, grid=grid, seeds=parse_seeds(args.seeds))
    report = run_sweep(experiment, args.store, workers=args.workers, progress=False)
    print(report, flush=True)
    for line in report.errors:
        print(line, flush=True)
    table(args, only=[(t, v) for t in args.task for v in args.variants])


def stored(path: Path) -> list[dict]:
    from aipol_mj.experiments.store import finished_runs

    return finished_runs(path, EXPERIMENT)


def table(args: argparse.Namespace, only=None) -> None:
    groups: dict[tuple, list] = defaultdict(list)
    for r in stored(args.store):
        if args.task and r["task"] not in args.task and only is None:
            continue
        if only is not None and (r["task"], r["variant"]) not in only:
            continue
        block = r["seed"] // 1000  # the screen (0-999), each confirmation's thousand
        groups[(r["task"], r["variant"], block, r["max_steps"], r["control"])].append(r)
    print(f"{'task':<18} {'variant':<22} {'seeds':<13} {'U':<8} {'mean':>6} {'median':>6} "
          f"{'min':>6} {'>=900':>5} {'>=800':>5} {'dec ms':>6} {'cpu ms':>6} {'train s':>7}")
    for (task, variant, _, steps, control), rs in sorted(groups.items()):
        rs.sort(key=lambda r: r["seed"])
        returns = np.array([r["return"] for r in rs])
        seeds = f"{rs[0]['seed']}-{rs[-1]['seed']}({len(rs)})"
        name = variant if steps is None else f"{variant}@{steps}"
        print(f"{task:<18} {name:<22} {seeds:<13} {control:<8} {returns.mean():6.0f} "
              f"{np.median(returns):6.0f} {returns.min():6.0f} {np.mean(returns >= 900):5.1f} "
              f"{np.mean(returns >= 800):5.1f} "
              f"{np.mean([r['decision_mean_us'] for r in rs]) / 1e3:6.2f} "
              f"{np.mean([r.get('decision_cpu_us', np.nan) for r in rs]) / 1e3:6.2f} "
              f"{np.median([r['train_s'] for r in rs]):7.1f}")


def _run_key(record: dict) -> tuple:
    return (record["task"], record["variant"], record["control"], record["seed"],
            record["max_steps"])


def export(args: argparse.Namespace) -> None:
    """The store's runs, over the lines already in the JSONL (the runs of an earlier store
    stay, unless the store holds the same run)."""
    merged = {}
    if args.jsonl.exists():
        for line in args.jsonl.read_text().splitlines():
            if line.strip():
                record = json.loads(line)
                merged[_run_key(record)] = record
    merged.update({_run_key(r): r for r in stored(args.store)})
    export_runs(merged.values(), args.jsonl,
                key=lambda r: (r["task"], r["variant"], r["control"], r["seed"]))


def main(argv=None) -> int:
    parser = screen_parser(__doc__, "runs/goal_tasks.sqlite", "docs/goal_tasks_runs.jsonl")
    parser.add_argument("task", nargs="*", help=f"tasks: {', '.join(FIRST)}")
    parser.add_argument("--variants", nargs="+", default=["first"])
    parser.add_argument("--steps", type=int, default=None, help="cut each episode (default: none)")
    parser.add_argument("--no-control", action="store_true")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_intermixed_args(argv)  # the tasks may follow the options
    if args.command == "run":
        if not args.task:
            parser.error("run needs a task")
        refuse_unknown(parser, "tasks", args.task, FIRST)
        refuse_unknown(parser, "variants", args.variants, VARIANTS)
    return dispatch(args, run=screen, table=table, export=export)


if __name__ == "__main__":
    sys.exit(run_script(main))
