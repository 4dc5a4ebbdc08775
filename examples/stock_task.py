"""A stock dm_control task made AIPoL-ready in one call, trained, and played beside its control.

dm_control's own reacher (``dm_control.suite.load``), its goal given as a function that puts
the fingertip on the episode's target; bounds estimated from random rollouts; U reads the
goal-relative entries only (``to_target``, ``velocity``), so where the target sits each
episode does not leak into U; the recipe chosen among the declared candidates without the
reward (`for_task`). No subclass, no hyper-parameter::

    python examples/stock_task.py --steps 1000 --seed 0
"""

import argparse  # noqa: I001  (aipol_mj before dm_control, and 25 lines)
import aipol_mj  # noqa: F401  (first: off-screen rendering before dm_control loads)
from dm_control import suite as dm_suite
from aipol_mj.aipol import for_task
from aipol_mj.aipol.selection import candidates
from aipol_mj.experiments.evaluation import constant_pseudo_value, run_episode
from aipol_mj.suite.dm_control_tasks import AIPoLTask, reacher_on_target

def main(argv=None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=1000, help="control steps to play")
    args = parser.parse_args(argv)
    stock = dm_suite.load("reacher", "easy", task_kwargs={"random": args.seed})
    env = AIPoLTask.from_env(stock, target=reacher_on_target, features=("to_target", "velocity"))
    print("bounds estimated:", env.task.estimated_bounds)
    agent = for_task(env, seed=args.seed)  # a recipe chosen without the reward
    print("chosen:", list(candidates())[agent.selection_.index], "of", len(candidates()))
    returns = {"aipol": run_episode(agent, env, args.seed, max_steps=args.steps)["return"]}
    agent.set_pseudo_value(constant_pseudo_value)  # the control: the same planner, U constant
    returns["control"] = run_episode(agent, env, args.seed, max_steps=args.steps)["return"]
    print(f"AIPoL: return {returns['aipol']:.0f}; control (constant U): {returns['control']:.0f}")
    return returns


if __name__ == "__main__":
    main()
