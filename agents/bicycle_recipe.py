"""Screens bicycle recipes for AIPoL on both bicycles, each beside its control.

    python agents/bicycle_recipe.py [--runs 10] [--steps 3000] [--only NAME ...] [--workers 1]

A recipe is one set of AIPoL options (the CDs, the features of U, the look-ahead and its
tail), changed one thing at a time from a base; each runs on the suite's MuJoCo bicycle and
on the paper's own (``aipol_mj.reference.bicycle``), and every distinct planner also runs
with a constant U (the control: what the failure ranking of its look-ahead does alone). Runs
go through the project's sweep into ``runs/research/bicycle_recipe.sqlite`` (resumable), and
the table prints balanced runs over runs, the median steps balanced and the median decision
cost. ``aipol_mj.aipol.recipes.DEVIATIONS`` and docs/deviations.md record what this found.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.experiments import bicycle_cds
from aipol_mj.experiments.scripts import run_script
from aipol_mj.experiments.store import ResultStore
from aipol_mj.experiments.sweep import Experiment, experiment_records, run_sweep

#: Mirrored CDs of the random rider from upright until the fall, quadratic U, one-step
#: look-ahead and a 10-step neutral tail.
BASE = dict(
    n_cds=20, cd_length=1000, cd_start="target", cd_controller="random",
    u_features="quadratic", cd_mirror=True, lookahead=1, tail=10, tail_top=0,
)
_TOP_1 = dict(lookahead=2, tail_top=1)
#: Q as on main before docs/claims.md: Sec. 4.3's two random actions, Gaussian, 5,000.
_SEC_4_3_Q = dict(q_horizon=2, q_tail=10, q_features="rbf", q_mirror=False,
                  q_constraints=5000)
RECIPES: dict[str, dict] = {
    "defaults": dict(defaults=True),  # AIPoLConfig.for_domain("bicycle")
    "defaults_tail_6": dict(defaults=True, tail=6),
    "table_1": dict(paper=True),
    "table_1_gamma_1e3": dict(paper=True, u_gamma=1e3),
    "base": {},
    "tail_5": dict(tail=5),
    "tail_20": dict(tail=20),
    "lookahead_2_tail_10": dict(lookahead=2),
    "lookahead_2_tail_10_top_1": dict(lookahead=2, tail_top=1),
    "lookahead_2_tail_10_top_2": dict(lookahead=2, tail_top=2),
    "lookahead_2_no_tail": dict(lookahead=2, tail=0),
    "neutral_cds": dict(cd_controller="neutral"),
    "cds_5": dict(n_cds=5),
    "no_mirror": dict(cd_mirror=False),
    "rbf_100": dict(u_features="rbf", u_gamma=100.0),
    "rbf_100_no_mirror": dict(u_features="rbf", u_gamma=100.0, cd_mirror=False),
    # Second round, from the cheapest planner of the first that balanced every run.
    "top_1_tail_8": dict(_TOP_1, tail=8),
    "top_1_tail_5": dict(_TOP_1, tail=5),
    "top_1_tail_6": dict(_TOP_1, tail=6),
    "top_1_tail_7": dict(_TOP_1, tail=7),
    "top_1_cds_5": dict(_TOP_1, n_cds=5),
    "top_1_neutral_cds": dict(_TOP_1, cd_controller="neutral"),
    "top_1_paper_cds": dict(_TOP_1, n_cds=20, cd_length=5, cd_start="random"),
    "top_1_no_mirror": dict(_TOP_1, cd_mirror=False),
    "top_1_rbf_100": dict(_TOP_1, u_features="rbf", u_gamma=100.0),
    # Model-free (pi_Q, with the defaults' U); no control run: a constant Q is one fixed
    # action. The first four keep the Q these figures were measured with (Sec. 4.3's two-step
    # form, Gaussian kernel, 5,000 constraints); 'model_free_defaults' is today's default Q
    # (docs/claims.md, agents/claims_screen.py).
    "model_free": dict(defaults=True, model_free=True, **_SEC_4_3_Q),
    "model_free_q_gamma_10": dict(defaults=True, model_free=True, q_gamma=10.0, **_SEC_4_3_Q),
    "model_free_quadratic_q": dict(defaults=True, model_free=True,
                                   **{**_SEC_4_3_Q, "q_features": "quadratic"}),
    "model_free_no_tail": dict(defaults=True, model_free=True, q_transitions=8000,
                               **{**_SEC_4_3_Q, "q_tail": 0}),
    "model_free_defaults": dict(defaults=True, model_free=True),
}
_PLANNER = ("lookahead", "hold", "tail", "tail_top", "noise_samples")


def recipe_config(name: str) -> dict:
    overrides = dict(RECIPES[name])
    paper = overrides.pop("paper", False)
    defaults = overrides.pop("defaults", False)
    values = overrides if paper or defaults else {**BASE, **overrides}
    return AIPoLConfig.for_domain("bicycle", paper=paper, **values).to_flat()


def build(names, runs: int, steps: int, models=bicycle_cds.MODELS) -> Experiment:
    grid, planners = [], set()
    for name in names:
        agent = recipe_config(name)
        planner = tuple(agent[k] for k in _PLANNER)
        for model in models:
            grid.append({"recipe": name, "model": model, "control": False, "steps": steps,
                         "agent": agent})
            if planner not in planners and not agent["model_free"]:
                grid.append({"recipe": name, "model": model, "control": True, "steps": steps,
                             "agent": agent})
        planners.add(planner)
    return Experiment("bicycle_recipe", bicycle_cds.run, grid, list(range(runs)))


def table(records) -> list[dict]:
    rows: dict[tuple, list] = {}
    for record in records:
        c = record.config
        rows.setdefault((c["recipe"], c["model"], c["control"], c["steps"]), []).append(record)
    out = []
    for (recipe, model, control, steps), group in rows.items():
        done = [r.result for r in group if r.status == "finished"]
        balanced = [r["steps_balanced"] for r in done]
        out.append({
            "recipe": recipe, "model": model, "U": "constant" if control else "learned",
            "steps": steps, "runs": len(done), "failed_runs": len(group) - len(done),
            "balanced": sum(bool(r["success"]) and r["steps"] >= steps for r in done),
            "median_steps": float(np.median(balanced)) if balanced else None,
            "decision_us": float(np.median([r["decision_us"] for r in done])) if done else None,
            "train_s": float(np.max([r["train_seconds"] for r in done])) if done else None,
        })
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--only", nargs="+", choices=list(RECIPES), default=list(RECIPES))
    parser.add_argument("--models", nargs="+", choices=bicycle_cds.MODELS,
                        default=list(bicycle_cds.MODELS))
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--store", type=Path, default=Path("runs/research/bicycle_recipe.sqlite"))
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore", module="aipol_mj.ranking")
    experiment = build(args.only, args.runs, args.steps, args.models)
    args.store.parent.mkdir(parents=True, exist_ok=True)
    print(run_sweep(experiment, args.store, workers=args.workers), flush=True)
    print(f"{'recipe':<28} {'model':<9} {'U':<8} {'balanced':>9} {'median':>7} "
          f"{'us/dec':>7} {'train s':>7}")
    for row in table(experiment_records(ResultStore(args.store), experiment)):
        print(f"{row['recipe']:<28} {row['model']:<9} {row['U']:<8} "
              f"{row['balanced']:>4}/{row['runs']:<4} {row['median_steps'] or 0:>7.0f} "
              f"{row['decision_us'] or 0:>7.0f} {row['train_s'] or 0:>7.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
