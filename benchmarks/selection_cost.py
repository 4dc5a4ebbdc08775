"""Cost of the reward-free default (`aipol_mj.aipol.for_task`) against one plain training.

For each task and seed, in one process and interleaved (so the ratio compares like with
like on a shared machine): the CPU seconds of fitting the task's own screened recipe once,
and of ``for_task(env, seed)``, which fits the declared candidates cheapest first and plays
each in the model until one settles at the goal. Printed: the medians over the seeds, their
ratio (the issue's target: at most 10), the candidates fitted and the model steps the
criterion's episodes simulated (medians).

    python benchmarks/selection_cost.py [--repeats 3] [--tasks pendulum dm_control/cartpole:balance]
"""

from __future__ import annotations

import statistics
import time

from table import main_table

from aipol_mj import suite
from aipol_mj.aipol import AIPoL, AIPoLConfig, for_task

#: name -> (domain, task, task arguments)
TASKS = {
    "mountain_car": ("mountain_car", "climb", {}),
    "pendulum": ("pendulum", "swingup", {}),
    "pendulum:uniform": ("pendulum", "swingup", {"start": "uniform"}),
    "bicycle": ("bicycle", "balance", {}),
    **{f"{domain}:{task}": (domain, task, {}) for domain, task in suite.DM_CONTROL_TASKS},
}


def measure(name: str, repeats: int, **overrides) -> dict[str, float]:
    """Medians over seeds 0..repeats-1 of the own recipe's training and of `for_task`."""
    if overrides:
        raise SystemExit("selection_cost takes no --set: the candidates are the declared "
                         "recipes.")
    domain, task, kwargs = TASKS[name]
    recipe = AIPoLConfig.for_domain(
        domain, task_kwargs=kwargs, **({"task": task} if domain.startswith("dm_control/")
                                       else {}))
    own, chosen, tried, steps = [], [], [], []
    for seed in range(repeats):
        env = suite.load(domain, task, task_kwargs={**kwargs, "random": seed})
        started = time.process_time()
        AIPoL(recipe).fit(env, seed=seed)
        own.append(time.process_time() - started)
        started = time.process_time()
        agent = for_task(env, seed=seed)
        chosen.append(time.process_time() - started)
        scores = [score for _, _, score in agent.selection_.scores if not isinstance(score, str)]
        tried.append(len(agent.selection_.scores))
        steps.append(sum(score.model_steps for score in scores))
    return {"own_s": statistics.median(own), "select_s": statistics.median(chosen),
            "tried": statistics.median(tried), "model_steps": statistics.median(steps)}


def _row(name: str, m: dict) -> str:
    return (f"{name:<34} {m['own_s']:>9.2f} {m['select_s']:>10.2f} "
            f"{m['select_s'] / m['own_s']:>8.1f} {m['tried']:>6.0f} {m['model_steps']:>12.3g}")


def main() -> None:
    main_table(
        __doc__, "--tasks", ["pendulum", "dm_control/point_mass:easy"], list(TASKS),
        "none (the candidates are the declared recipes)",
        f"{'task':<34} {'recipe s':>9} {'default s':>10} {'ratio':>8} {'tried':>6} "
        f"{'model steps':>12}",
        measure, _row,
    )


if __name__ == "__main__":
    main()
