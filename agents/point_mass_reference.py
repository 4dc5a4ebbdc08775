"""A reference return for dm_control's point_mass/easy: per seed, the best of 16 saturated PD
controllers on the mass's position error (no learning; dm_control's own start and reward).

    python agents/point_mass_reference.py 3000-3009

The return is set by the time to reach the target (the motors move the mass at most about
0.1 m/s), so this says how far a start allows a return of 900 (docs/goal_tasks.md).
"""

from __future__ import annotations

import sys

import numpy as np

from aipol_mj.experiments.scripts import run_script
from aipol_mj.scripts import parse_seeds

GAINS = [(k, c) for k in (20, 50, 100, 300) for c in (0.0, 1.0, 3.0, 10.0)]


def episode_return(seed: int, k: float, c: float) -> float:
    """dm_control's return of u = clip(k (target - x) - c v, -1, 1) from seed's start."""
    from dm_control import suite

    env = suite.load("point_mass", "easy", task_kwargs={"random": seed})
    step, total = env.reset(), 0.0
    while not step.last():
        xpos = env.physics.named.data.geom_xpos
        error = xpos["target", :2] - xpos["pointmass", :2]
        step = env.step(np.clip(k * error - c * env.physics.velocity(), -1.0, 1.0))
        total += step.reward
    return total


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    best = []
    for seed in parse_seeds(argv[0] if argv else "3000-3009"):
        returns = [episode_return(seed, k, c) for k, c in GAINS]
        best.append(max(returns))
        print(seed, round(best[-1]), GAINS[int(np.argmax(returns))], flush=True)
    print("mean of the per-seed best:", round(float(np.mean(best))))
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
