"""Screens and confirms AIPoL recipes on dm_control's acrobot swing-up, beside the controls.

    python agents/acrobot_screen.py run --variants before len1000 --seeds 0-9
    python agents/acrobot_screen.py run --variants before len1000 --seeds 6000-6019 --control
    python agents/acrobot_screen.py table
    python agents/acrobot_screen.py export        # the store -> docs/acrobot_runs.jsonl

A run is one training with its own seed and one episode from dm_control's own start (1,000
steps), scored by dm_control's return, with `aipol_mj.experiments.evaluation.run_episode`'s
record (``decision_cpu_us``: CPU time of the episode per control step, the cost on one core
whatever else the machine runs). ``--control`` adds the two constant-U controls of each
variant (the same planner on a constant U, its ties to the neutral action, ``neutral``, and
ordered at random, ``random``). The runs are a sweep (``aipol_mj.experiments.sweep``) in
``runs/acrobot.sqlite``, keyed by the run's whole config, so a stopped screen resumes.

The variants are field dicts over the acrobot's recipe as it was before this screen
(`BEFORE`, pinned so that a variant keeps its meaning as ``dm_control_defaults`` changes);
``recipe`` is ``AIPoLConfig.for_domain`` as it is now. ``docs/acrobot.md`` keeps the tables.
"""

from __future__ import annotations

import argparse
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

TASK = "acrobot/swingup"
#: The acrobot's recipe before this screen (dm_control_defaults' _SWING, 10-step segments).
BEFORE = dict(n_cds=20, cd_length=300, cd_start="target", cd_controller="neutral",
              cd_mirror=True, cd_damping=0.02, cd_slide_damping=0.2, planner="sampling",
              u_features="quadratic", u_C=1.0,
              planner_options={"segments": 12, "segment_steps": 10})

#: name -> fields over BEFORE (planner_options add to BEFORE's); None: the recipe of today.
VARIANTS: dict[str, dict | None] = {"before": {}, "recipe": None}


def add_variant(name: str, base: str, **overrides) -> None:
    """A variant of ``base`` (a variant's name) with ``overrides`` (planner_options add)."""
    fields = dict(VARIANTS[base])
    options = {**fields.get("planner_options", {}), **overrides.pop("planner_options", {})}
    fields.update(overrides)
    if options:
        fields["planner_options"] = options
    VARIANTS[name] = fields


# The CDs down to the bottom: the recipe's end 0.25-0.6 of upright's energy above hanging at
# rest, and the starts below that are the trainings that fail (agents/acrobot_diagnosis.py).
add_variant("len1000", "before", cd_length=1000)
add_variant("len600", "before", cd_length=600)
add_variant("d10", "before", cd_damping=0.1)
add_variant("d05", "before", cd_damping=0.05)
add_variant("d20", "before", cd_damping=0.2)
add_variant("d40", "before", cd_damping=0.4)
add_variant("d80", "before", cd_damping=0.8)
# From d20, the planner reading U along the plan too (agents/acrobot_diagnosis.py: the mean
# over a swing pumps where one instant's U does not).
add_variant("d20_along10", "d20", planner_options=dict(along=10.0))
add_variant("d20_along1", "d20", planner_options=dict(along=1.0))
# From d20, the CDs (the planner as the controls').
add_variant("d20_cds40", "d20", n_cds=40)
add_variant("d20_len600", "d20", cd_length=600)
# The greedy planner (Eq. 5-6) after a neutral tail, as the pendulum's: even -|E - E_up| read
# at the end of the sampling planner's 1.2 s pumps too slowly from the bottom, where the
# elbow's torque must follow its velocity's sign (agents/acrobot_diagnosis.py).
_GREEDY = dict(planner="greedy", lookahead=2, hold=2, tail=30, tail_top=1)
add_variant("greedy", "before", **_GREEDY)
# The CDs reach the bottom in len1000 and U ranks the energy there (rho 0.90 below 0.3 x
# upright's), but 12 % of the states (spinning) score above upright: a Gaussian-kernel U
# (the cart-pole swing-up's), floored away from the CDs, peaks where the CDs start.
add_variant("len1000_rbf", "len1000", u_features="rbf", u_gamma=30.0)
add_variant("len1000_rbf_unknown3", "len1000_rbf", u_unknown=3.0)
# U read along the plan too (the mean at the segment ends, weighted 10): one instant's U
# favours the end that is highest then, the mean over a swing its energy; from seed 4's
# start len1000's U so pumps to 1.45 x upright's energy (0.53 at the end alone).
add_variant("len1000_along10", "len1000", planner_options=dict(along=10.0))
# It pumps but does not hold the top (len1000's U scores spinning states above upright):
# near the goal, d10's agent (the recipe's 300-state CDs with damping 0.1: 400-529 from the
# starts of seeds 0-3) takes over, where its U is at least its CDs' 100 steps from the top.
add_variant("along10_near100", "len1000_along10", near_goal=dict(BEFORE, cd_damping=0.1),
            near_goal_steps=100)
# d20's CDs with 40 of them (or along 10) swing up more starts but hold the top less well
# than d20 (section 2): the first far from the goal, d20's agent near it.
_D20 = dict(BEFORE, cd_damping=0.2)
add_variant("d20_cds40_near100", "d20_cds40", near_goal=_D20, near_goal_steps=100)
add_variant("d20_along10_near100", "d20_along10", near_goal=_D20, near_goal_steps=100)


def variant_fields(variant: str) -> dict | None:
    """The AIPoLConfig fields of ``variant`` (None: the recipe of today)."""
    overrides = VARIANTS[variant]
    if overrides is None:
        return None
    fields = {**BEFORE, **overrides}
    fields["planner_options"] = {**BEFORE["planner_options"],
                                 **overrides.get("planner_options", {})}
    if fields["planner"] == "greedy":
        fields.pop("planner_options")
    return fields


def run(job: dict, seed: int) -> dict:
    """One run of the sweep: ``job`` holds variant, fields (None: the recipe) and control
    ('none', 'neutral', 'random')."""
    from aipol_mj import suite

    domain, task = TASK.split("/")
    env = suite.load(f"dm_control/{domain}", task, task_kwargs={"random": seed})
    return play_variant(env, domain, task, job["fields"], seed, job["control"])


EXPERIMENT = "acrobot"


def screen(args: argparse.Namespace) -> None:
    from aipol_mj.experiments.sweep import Experiment, run_sweep

    controls = ["none", "neutral", "random"] if args.control else ["none"]
    grid = [dict(task=TASK, variant=variant, fields=variant_fields(variant), control=control)
            for variant in args.variants for control in controls]
    experiment = Experiment(EXPERIMENT, run, grid=grid, seeds=parse_seeds(args.seeds))
    report = run_sweep(experiment, args.store, workers=1, progress=False)
    print(report, flush=True)
    for line in report.errors:
        print(line, flush=True)
    table(args, only=args.variants)


def stored(path: Path) -> list[dict]:
    from aipol_mj.experiments.store import finished_runs

    return finished_runs(path, EXPERIMENT)


def table(args: argparse.Namespace, only: list[str] | None = None) -> None:
    groups: dict[tuple, list] = defaultdict(list)
    for r in stored(args.store):
        if only is None or r["variant"] in only:
            # The screen (0-999) apart from each confirmation's thousand.
            groups[(r["variant"], r["seed"] // 1000, r["control"])].append(r)
    print(f"{'variant':<22} {'seeds':<14} {'U':<8} {'mean':>6} {'median':>6} {'min':>6} "
          f"{'>90':>5} {'cpu ms':>6} {'train s':>7}")
    for (variant, _, control), rs in sorted(groups.items()):
        rs.sort(key=lambda r: r["seed"])
        returns = np.array([r["return"] for r in rs])
        seeds = f"{rs[0]['seed']}-{rs[-1]['seed']}({len(rs)})"
        print(f"{variant:<22} {seeds:<14} {control:<8} {returns.mean():6.1f} "
              f"{np.median(returns):6.1f} {returns.min():6.1f} {np.sum(returns > 90):5d} "
              f"{np.mean([r['decision_cpu_us'] for r in rs]) / 1e3:6.2f} "
              f"{np.median([r['train_s'] for r in rs]):7.1f}")
        if args.returns:
            print("    " + ", ".join(f"{x:.1f}" for x in returns))


def export(args: argparse.Namespace) -> None:
    export_runs(stored(args.store), args.jsonl,
                key=lambda r: (r["variant"], r["control"], r["seed"]))


def main(argv=None) -> int:
    parser = screen_parser(__doc__, "runs/acrobot.sqlite", "docs/acrobot_runs.jsonl")
    parser.add_argument("--variants", nargs="+", default=["before"])
    parser.add_argument("--control", action="store_true", help="with both constant-U controls")
    parser.add_argument("--returns", action="store_true", help="table: every run's return")
    args = parser.parse_args(argv)
    if args.command == "run":
        refuse_unknown(parser, "variants", args.variants, VARIANTS)
    return dispatch(args, run=screen, table=table, export=export)


if __name__ == "__main__":
    sys.exit(run_script(main))
