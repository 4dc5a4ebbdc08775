"""The random policy's returns on a task: the control of the model-free figures.

    python agents/random_returns.py dm_control/cartpole balance --seeds 0-9

One episode per seed (the task's seed and the policy's); prints each return and the mean.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from aipol_mj import suite
from aipol_mj.experiments.scripts import run_script
from aipol_mj.scripts import parse_seeds
from aipol_mj.suite.environment import task_actions


def random_return(domain: str, task: str, seed: int) -> float:
    env = suite.load(domain, task, task_kwargs={"random": seed})
    actions, rng = task_actions(env), np.random.default_rng(seed)
    time_step, total = env.reset(), 0.0
    while not time_step.last():
        time_step = env.step(actions[int(rng.integers(len(actions)))])
        total += float(time_step.reward or 0.0)
    return total


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("domain")
    parser.add_argument("task")
    parser.add_argument("--seeds", default="0-9")
    args = parser.parse_args(argv)
    returns = [random_return(args.domain, args.task, s) for s in parse_seeds(args.seeds)]
    print(" ".join(f"{r:.0f}" for r in returns), f"mean {np.mean(returns):.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
