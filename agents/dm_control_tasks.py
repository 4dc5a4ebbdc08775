"""AIPoL on dm_control's own control tasks: returns, environment steps and wall time per run.

    python agents/dm_control_tasks.py                     # 10 runs per task
    python agents/dm_control_tasks.py --runs 3 --tasks dm_control/pendulum:swingup
    python agents/dm_control_tasks.py --json runs/dm_control.json

A run is one training with its own seed (counter-demonstrations from the task's target start,
U by RankSVM) followed by one episode from dm_control's own start, scored by dm_control's own
reward (the episode return, 1,000 steps of reward in [0, 1]). The environment steps a run
uses are those of its counter-demonstrations plus the control steps its decisions simulate
through the model (``TransitionModel.predicted_steps``). Each task runs once more with a
constant U through the same planner (the control: what the planner does without U).
The agents' hyper-parameters are ``AIPoLConfig.for_domain(domain, task=task)``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from aipol_mj import suite
from aipol_mj.aipol import AIPoLConfig
from aipol_mj.experiments.evaluation import environment_steps, fit_and_evaluate
from aipol_mj.experiments.scripts import run_script


def run(domain: str, task: str, seed: int, constant_u: bool = False) -> dict:
    """One training and one episode (`fit_and_evaluate`); the record of its return, steps
    and times."""
    env = suite.load(domain, task, task_kwargs={"random": seed})
    config = AIPoLConfig.for_domain(domain, task=task)
    record = fit_and_evaluate(env, config, seed, control_u=constant_u,
                              measures=environment_steps)
    return {
        "seed": seed,
        "return": record["return"],
        "cd_steps": record["cd_steps"],
        "model_steps": record["model_steps"],
        "train_s": record["train_seconds"],
        "episode_s": record["steps"] * record["decision_mean_us"] * 1e-6,
        "decision_ms": record["decision_mean_us"] * 1e-3,
    }


def summary(records: list[dict]) -> dict:
    returns = np.array([r["return"] for r in records])
    return {
        "runs": len(records),
        "return_mean": float(returns.mean()),
        "return_std": float(returns.std()),
        "return_min": float(returns.min()),
        "env_steps_median": float(np.median([r["cd_steps"] + r["model_steps"] for r in records])),
        "train_s_median": float(np.median([r["train_s"] for r in records])),
        "decision_ms_median": float(np.median([r["decision_ms"] for r in records])),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    names = [f"{d}:{t}" for d, t in suite.DM_CONTROL_TASKS]
    parser.add_argument("--tasks", nargs="+", default=names, choices=names)
    parser.add_argument("--runs", type=int, default=10, help="runs (trainings) per task")
    parser.add_argument("--json", type=Path, default=None, help="write every record here")
    args = parser.parse_args(argv)
    if args.runs < 1:
        parser.error("--runs must be at least 1")
    report = {}
    header = (
        f"{'task':<28} {'return':>16} {'min':>7} {'control':>8} {'env steps':>10} "
        f"{'train s':>8} {'decision ms':>12}"
    )
    print(header, flush=True)
    for name in args.tasks:
        domain, task = name.split(":")
        records = [run(domain, task, seed) for seed in range(args.runs)]
        control = run(domain, task, 0, constant_u=True)
        stats = summary(records)
        report[name] = {"runs": records, "summary": stats, "constant_u": control}
        print(
            f"{domain + '/' + task:<28} "
            f"{stats['return_mean']:>8.1f} ± {stats['return_std']:<5.1f} "
            f"{stats['return_min']:>7.1f} {control['return']:>8.1f} "
            f"{stats['env_steps_median']:>10.3g} {stats['train_s_median']:>8.2f} "
            f"{stats['decision_ms_median']:>12.2f}",
            flush=True,
        )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
