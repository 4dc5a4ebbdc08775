"""Where the reacher's U peaks: per seed, one training of a goal-task screen variant, its
episode's closest and last fingertip distances, and the argmax of U over ``to_target`` at
rest (an 81 x 81 grid of +-0.1 m, the arm as it ends the episode).

    python agents/reacher_u_peak.py reacher/hard nm_cds40 1000-1003

A U whose peak lies off the target by more than the target's radius (0.025 m for the
fingertip's centre on the hard task) stops the arm short of it (docs/goal_tasks.md).
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

from aipol_mj.experiments.scripts import run_script
from aipol_mj.scripts import parse_seeds


def peak(task: str, variant: str, seed: int) -> str:
    """One line: the episode's return, distances and U's argmax for ``seed``."""
    import goal_tasks_screen as screen

    from aipol_mj import suite
    from aipol_mj.aipol import AIPoL, AIPoLConfig
    from aipol_mj.suite.environment import seed_task

    domain, name = task.split("/")
    kwargs = dict(screen.VARIANTS[variant][2])
    ready = {key: kwargs.pop(key) for key in screen._READY if key in kwargs}
    env = suite.load(f"dm_control/{domain}", name, task_kwargs={**kwargs, "random": seed},
                     **ready)
    agent = AIPoL(AIPoLConfig.from_record(screen.variant_fields(task, variant)))
    agent.fit(env, seed=seed).bind(env)
    seed_task(env, seed)
    step, total, distances = env.reset(), 0.0, []
    while not step.last():
        step = env.step(agent.actions_[agent.act_now()])
        total += step.reward
        distances.append(np.linalg.norm(step.observation["to_target"]))
    grid = np.linspace(-0.1, 0.1, 81)
    x, y = (axis.ravel() for axis in np.meshgrid(grid, grid))
    rows = np.zeros((x.size, 6))
    rows[:, :2], rows[:, 2], rows[:, 3] = env.physics.position(), x, y
    best = int(np.argmax(agent.pseudo_value(rows)))
    return (f"seed {seed}: return {total:.0f}, closest {min(distances):.3f} m, last "
            f"{distances[-1]:.3f} m; U's peak at to_target ({x[best]:.3f}, {y[best]:.3f})")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 3:
        print(__doc__)
        return 2
    warnings.filterwarnings("ignore", module="aipol_mj")
    sys.path.insert(0, str(Path(__file__).parent))
    for seed in parse_seeds(argv[2]):
        print(peak(argv[0], argv[1], seed), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
