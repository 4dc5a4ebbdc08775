"""Cost of one pi_U decision against the raw physics of its look-ahead branches.

A decision of the model-based agent predicts every branch (|A|^lookahead sequences x k noise
draws, each lookahead x hold + tail control steps; with ``tail_top`` a second, smaller batch)
and scores them with U. Its floor is the physics those branches need: branch-steps x substeps
``mj_step`` calls. This script
prints, per domain and in one process (so the ratios compare like with like), the median
microseconds of a decision, of the same number of bare ``mj_step`` calls, and of one bare
``mujoco.rollout`` call over the same branches, and the ratios.

    python benchmarks/decision_cost.py [--repeats 7] [--domains mountain_car pendulum bicycle]
    python benchmarks/decision_cost.py --domains dm_control/cartpole:balance
    python benchmarks/decision_cost.py --domains bicycle --set lookahead=2 tail=10 tail_top=1
"""

from __future__ import annotations

import mujoco
import numpy as np
from mujoco import rollout
from table import main_table
from timing import median_us

from aipol_mj import suite
from aipol_mj.aipol import AIPoL

TASKS = {
    "mountain_car": ("mountain_car", "climb"),
    "pendulum": ("pendulum", "swingup"),
    "bicycle": ("bicycle", "balance"),
    **{f"{domain}:{task}": (domain, task) for domain, task in suite.DM_CONTROL_TASKS},
}
_INTEGRATION = int(mujoco.mjtState.mjSTATE_INTEGRATION)
_FULLPHYSICS = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)


def measure(name: str, repeats: int, calls: int = 200, **overrides) -> dict[str, float]:
    """Median costs of a decision of the defaults of ``TASKS[name]`` with ``overrides``."""
    domain, task = TASKS[name]
    env = suite.load(domain, task, task_kwargs={"random": 0})
    if domain.startswith("dm_control/"):
        overrides["task"] = task
    agent = AIPoL.for_domain(domain, **overrides).fit(env, seed=0)
    planner, model = agent._planner, agent._model
    # States along the agent's own episode, so that the decisions are the ones it makes.
    env.reset()
    states = []
    for _ in range(calls):
        states.append(model.get_state())
        time_step = env.step(agent.actions_[agent.act_now()])
        if time_step.last():
            env.reset()
    cycle = iter(states * (repeats + 2))

    decision = median_us(lambda: planner(next(cycle)), calls, repeats)

    horizon = planner.horizon
    # The bare rollout: as many branches of the full horizon as the decision's branch-steps.
    branches = max(1, round(planner.branch_steps / horizon))
    physics_steps = planner.branch_steps * model.n_sub_steps
    mj_model = env.physics.model.ptr
    data = mujoco.MjData(mj_model)
    mujoco.mj_setState(mj_model, data, states[0], _INTEGRATION)

    def mj_steps():
        for _ in range(physics_steps):
            mujoco.mj_step(mj_model, data)

    bare_steps = median_us(mj_steps, max(1, calls // 10), repeats)
    mujoco.mj_setState(mj_model, data, states[0], _INTEGRATION)

    initial = np.empty((branches, mujoco.mj_stateSize(mj_model, _FULLPHYSICS)))
    mujoco.mj_getState(mj_model, data, initial[0], _FULLPHYSICS)
    initial[:] = initial[0]
    warmstart = np.zeros((branches, mj_model.nv))
    controls = np.zeros((branches, horizon * model.n_sub_steps, mj_model.nu))
    runner, datas = rollout.Rollout(nthread=0), [mujoco.MjData(mj_model)]
    state_out = np.empty((branches, controls.shape[1], initial.shape[1]))
    sensors_out = np.empty((branches, controls.shape[1], mj_model.nsensordata))
    bare_rollout = median_us(
        lambda: runner.rollout(
            [mj_model] * branches, datas, initial_state=initial, control=controls,
            initial_warmstart=warmstart, state=state_out, sensordata=sensors_out,
            nstep=controls.shape[1], skip_checks=True,
        ),
        calls,
        repeats,
    )
    return {
        "branches": planner.n_branches,
        "branch_steps": planner.branch_steps,
        "physics_steps": physics_steps,
        "decision_us": decision,
        "mj_step_us": bare_steps,
        "rollout_us": bare_rollout,
    }


def _row(domain: str, m: dict) -> str:
    return (
        f"{domain:<28} {m['branches']:>8} {m['physics_steps']:>8} "
        f"{m['decision_us']:>12.1f} {m['mj_step_us']:>11.1f} {m['rollout_us']:>11.1f} "
        f"{m['decision_us'] / m['mj_step_us']:>10.2f} "
        f"{m['decision_us'] / m['rollout_us']:>10.2f}"
    )


def main() -> None:
    main_table(
        __doc__, "--domains", ["mountain_car", "pendulum", "bicycle"], list(TASKS),
        "e.g. lookahead=2 tail=10",
        f"{'domain':<28} {'branches':>8} {'mj_steps':>8} {'decision us':>12} "
        f"{'mj_step us':>11} {'rollout us':>11} {'/ mj_step':>10} {'/ rollout':>10}",
        measure, _row,
    )


if __name__ == "__main__":
    main()
