"""Cost of the sampling planner (``AIPoLConfig(planner=SamplingOptions())``) against its raw
physics.

A replan rolls out every candidate sequence (the warm start, its mutations, the random
ones; 'cem': per iteration) over the full horizon in one ``TransitionModel`` call, reads the
observations the planner needs and scores them with U; between replans the planner only reads
its plan. This script prints the median microseconds of a replan, the same per control step
(amortised over the ``replan`` option's steps), those of one bare ``mujoco.rollout`` call over the
same branches (the floor: branch-steps x substeps ``mj_step`` calls in C), the ratio, and the
mean time of a decision over a whole episode (every call of ``act_now``, a near-goal agent's
turns included: the cost per control step as the agent runs).
Targets (issue 16): <= 10 ms of planning per control step on one core at the cart-pole's
100 Hz, and <= 2x the raw physics.

    python benchmarks/sampling_planner.py [--repeats 7] [--tasks dm_control/cartpole:swingup]
    python benchmarks/sampling_planner.py --set 'planner_options={"sequences": 96}'
"""

from __future__ import annotations

import time

import mujoco
import numpy as np
from mujoco import rollout
from table import main_table
from timing import median_us

from aipol_mj import suite
from aipol_mj.aipol import AIPoL, AIPoLConfig

_INTEGRATION = int(mujoco.mjtState.mjSTATE_INTEGRATION)
_FULLPHYSICS = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
_RECIPE = dict(planner="sampling", cd_damping=0.02, cd_slide_damping=0.2)


def measure(name: str, repeats: int, steps: int = 300, **overrides) -> dict[str, float]:
    domain, task = name.split(":") if ":" in name else (name, None)
    env = suite.load(domain, task or "climb", task_kwargs={"random": 0})
    values = {**_RECIPE, **overrides}
    config = (
        AIPoLConfig.for_domain(domain, task=task, **values)
        if domain.startswith("dm_control/")
        else AIPoLConfig.for_domain(domain, **values)
    )
    agent = AIPoL(config).fit(env, seed=0)
    planner, model = agent._planner, agent._model
    # States along the agent's own episode where the sampling planner replans; the whole
    # episode's decisions (a near-goal agent's turns included) timed one by one.
    env.reset()
    states, decisions = [], []
    time_step = None
    while time_step is None or not time_step.last():
        if len(states) < steps and (planner._since is None or planner._since >= planner.replan):
            states.append(model.get_state())
        started = time.perf_counter()
        action = agent.act_now()
        decisions.append(time.perf_counter() - started)
        time_step = env.step(agent.actions_[action])
    cycle = iter(states * (repeats + 2))

    def replan():
        planner._since = planner.replan
        planner._replan(next(cycle))

    replan_us = median_us(replan, len(states), repeats)

    mj_model = env.physics.model.ptr
    branches, horizon = planner.n_branches, planner.horizon
    data = mujoco.MjData(mj_model)
    mujoco.mj_setState(mj_model, data, states[0], _INTEGRATION)
    initial = np.empty((branches, mujoco.mj_stateSize(mj_model, _FULLPHYSICS)))
    mujoco.mj_getState(mj_model, data, initial[0], _FULLPHYSICS)
    initial[:] = initial[0]
    warmstart = np.zeros((branches, mj_model.nv))
    rng = np.random.default_rng(0)
    controls = rng.choice(np.asarray(env.task.actions).ravel(), (branches, horizon))
    controls = np.repeat(controls, model.n_sub_steps, axis=1)[..., None]
    controls = np.ascontiguousarray(np.broadcast_to(controls, controls.shape[:2] + (mj_model.nu,)))
    runner, datas = rollout.Rollout(nthread=0), [mujoco.MjData(mj_model)]
    state_out = np.empty((branches, controls.shape[1], initial.shape[1]))
    bare_us = median_us(
        lambda: runner.rollout(
            [mj_model] * branches, datas, initial_state=initial, control=controls,
            initial_warmstart=warmstart, state=state_out, nstep=controls.shape[1],
            skip_checks=True,
        ),
        max(1, len(states) // 4),
        repeats,
    )
    return {
        "branches": branches,
        "branch_steps": planner.branch_steps,
        "replan_us": replan_us,
        "per_step_ms": replan_us / planner.replan / 1e3,
        "rollout_us": bare_us,
        "train_s": agent.fit_seconds_["total"],
        "episode_ms": float(np.mean(decisions)) * 1e3,
    }


def _row(name: str, m: dict) -> str:
    return (
        f"{name:<30} {m['branches']:>8} {m['branch_steps']:>8} {m['replan_us']:>10.1f} "
        f"{m['per_step_ms']:>8.3f} {m['rollout_us']:>10.1f} "
        f"{m['replan_us'] / m['rollout_us']:>9.2f} {m['train_s']:>8.2f} "
        f"{m['episode_ms']:>15.2f}"
    )


def main() -> None:
    main_table(
        __doc__, "--tasks", ["dm_control/cartpole:swingup"], None,
        'e.g. planner_options={"sequences": 96}',
        f"{'task':<30} {'branches':>8} {'br-steps':>8} {'replan us':>10} {'ms/step':>8} "
        f"{'rollout us':>10} {'/ rollout':>9} {'train s':>8} {'episode ms/step':>15}",
        measure, _row,
    )


if __name__ == "__main__":
    main()
