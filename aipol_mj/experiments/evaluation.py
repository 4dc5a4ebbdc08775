"""Evaluation of AIPoL agents: episodes, their metrics, and runs of independent trainings.

As in the paper, a *run* is one training with its own seed (its own CDs, its own RankSVM
draws) followed by an evaluation episode from the task's standard start; N runs mean N
trainings (`run_trials`). `evaluate` plays episodes of one fitted agent.

Metrics of an episode (a JSON-ready dict):

- ``steps``: control steps played; ``seconds``: the simulated time they span.
- ``goal_reached``, ``steps_to_goal`` (None unless reached): the task's goal (mountain car).
- ``failed``, ``steps_balanced``: the task's failure (the bicycle falls) and the steps before it.
- ``time_to_up`` (s, None if none), ``stayed_up``, ``time_first_up``: tasks with an
  up-state (pendulum). ``stayed_up``: the episode ends in a run of up states long enough for
  ``task.success`` (3), however the run began (a start up but too fast to hold may fall and
  swing up again); ``time_to_up``: the time of that run's first state; ``time_first_up``:
  the time of the first state of the first such run, kept or not.
- ``success``, by the task's criterion (``criterion``): ``'goal'`` the goal is reached;
  ``'balance'`` no failure until the episode's end; ``'swing_up'`` up and stayed up.
- ``decision_us``: median wall time of one decision of the agent, in microseconds.

A run or episode whose physics diverges (``dm_control``'s ``PhysicsError``, in training or in
the episode) is kept by `evaluate` and `run_trials` as a failed record, ``{"seed": ...,
"success": False, "diverged": True, "error": ...}``, and the others go on, as a sweep stores
such a run as failed; ``summarize`` counts them in ``diverged``. `run_episode` and
`train_and_evaluate` themselves raise it, for the sweeps to store.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import Any

import numpy as np
from dm_control.rl import control
from tqdm import tqdm

from aipol_mj import suite
from aipol_mj.aipol import AIPoL
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.experiments.sweep import local_pool
from aipol_mj.suite.common import DiscreteActionTask
from aipol_mj.suite.environment import flat_observation, seed_task
from aipol_mj.validation import validate_choice

CRITERIA = ("goal", "balance", "swing_up")


def success_criterion(task) -> str:
    """The criterion of a task: 'swing_up' with an up-state, 'goal' with a goal, else 'balance'."""
    if hasattr(task, "up") and hasattr(task, "success"):
        return "swing_up"
    goal = getattr(type(task), "goal_reached", None)
    if goal is not None and goal is not DiscreteActionTask.goal_reached:
        return "goal"
    return "balance"


def run_episode(
    agent,
    env: control.Environment,
    seed: int,
    criterion: str | None = None,
    max_steps: int | None = None,
) -> dict[str, Any]:
    """Plays one episode of ``agent`` in ``env`` from a reset seeded by ``seed``."""
    criterion = success_criterion(env.task) if criterion is None else criterion
    validate_choice("criterion", criterion, CRITERIA)
    _check_max_steps(max_steps)
    if agent.env is not env:
        agent.bind(env)
    task, actions = env.task, agent.actions_
    seed_task(env, seed)
    time_step = env.reset()
    observations, decisions, successes, streaks = [flat_observation(env)], [], [], []
    limit = np.inf if max_steps is None else max_steps
    clock = time.perf_counter
    while not time_step.last() and len(decisions) < limit:
        started = clock()
        index = agent.act_now()
        decisions.append(clock() - started)
        time_step = env.step(actions[index])
        observations.append(flat_observation(env))
        if criterion == "swing_up":
            successes.append(bool(task.success))
            streaks.append(int(task.steps_up))
    return _metrics(
        task, np.array(observations), decisions, successes, streaks, criterion,
        env.control_timestep(),
    )


def _check_max_steps(max_steps: Any) -> None:
    if max_steps is not None and (
        isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1
    ):
        raise ValueError(f"max_steps must be None (no cap) or an integer >= 1, got {max_steps!r}.")


def _diverged(seed: int, error: control.PhysicsError) -> dict[str, Any]:
    """The record of a run or episode whose physics diverged."""
    text = " ".join(str(error).split()) or type(error).__name__
    return {"seed": seed, "success": False, "diverged": True, "error": text}


def _metrics(task, observations, decisions, successes, streaks, criterion, dt):
    steps = len(observations) - 1
    after = observations[1:]
    failures = np.flatnonzero(task.failed(after)) if hasattr(task, "failed") else np.empty(0)
    goals = np.flatnonzero(task.goal_reached(after)) if hasattr(task, "goal_reached") else []
    goal_reached = len(goals) > 0
    record: dict[str, Any] = {
        "steps": steps,
        "seconds": steps * dt,
        "goal_reached": bool(goal_reached),
        "steps_to_goal": int(goals[0] + 1) if goal_reached else None,
        "failed": bool(len(failures)),
        "steps_balanced": int(failures[0]) if len(failures) else steps,
        "time_to_up": None,
        "stayed_up": None,
        "decision_us": float(np.median(decisions) * 1e6) if decisions else None,
    }
    if criterion == "swing_up":
        record["time_first_up"] = None
        first = next((k for k, done in enumerate(successes) if done), None)
        if first is not None:
            # Observation index of the first state of the first successful up run (0: the
            # start); the streak after step k counts observations k + 1 - streak + 1 .. k + 1.
            record["time_first_up"] = (first + 2 - streaks[first]) * dt
        # The up run the episode ends in: the streak after the last step.
        final = streaks[-1] if streaks else 0
        record["stayed_up"] = bool(first is not None and final >= getattr(task, "up_steps", 1))
        if record["stayed_up"]:
            record["time_to_up"] = (len(observations) - final) * dt
        record["success"] = record["stayed_up"]
    elif criterion == "goal":
        record["success"] = bool(goal_reached)
    else:
        record["success"] = not record["failed"]
    return record


_NOT_STATS = ("success", "seed", "diverged", "error")


def summarize(records: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """Counts and statistics over episode records (means over those where a value exists)."""
    records = list(records)
    summary: dict[str, Any] = {
        "runs": len(records),
        "successes": int(sum(r["success"] for r in records)),
    }
    summary["success_rate"] = summary["successes"] / len(records) if records else None
    summary["diverged"] = int(sum(bool(r.get("diverged")) for r in records))
    # Keys of every record, in order of appearance: a diverged record has only a few.
    keys = [k for k in dict.fromkeys(k for r in records for k in r) if k not in _NOT_STATS]
    for key in keys:
        values = [r[key] for r in records if isinstance(r.get(key), (int, float))]
        values = [float(v) for v in values if not isinstance(v, bool)]
        if values:
            summary[key] = {
                "mean": float(np.mean(values)),
                "median": float(np.median(values)),
                "min": float(np.min(values)),
                "max": float(np.max(values)),
                "count": len(values),
            }
    return summary


def evaluate(
    agent,
    env: control.Environment,
    episodes: int = 1,
    seed: int = 0,
    criterion: str | None = None,
    max_steps: int | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Plays ``episodes`` episodes (seeds ``seed``, ``seed + 1``, ...) of a fitted agent.

    Returns ``{"episodes": [metrics, ...], "summary": summarize(...)}``.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}.")
    if criterion is not None:
        validate_choice("criterion", criterion, CRITERIA)
    _check_max_steps(max_steps)
    records = []
    indices: Iterable[int] = range(episodes)
    if progress:
        indices = tqdm(indices, desc="episodes", unit="episode")
    for k in indices:
        try:
            record = run_episode(agent, env, seed + k, criterion, max_steps)
        except control.PhysicsError as error:
            record = _diverged(seed + k, error)
        record["seed"] = seed + k
        records.append(record)
    return {"episodes": records, "summary": summarize(records)}


def train_and_evaluate(
    domain: str,
    task: str,
    config: AIPoLConfig,
    seed: int,
    task_kwargs: dict | None = None,
    max_steps: int | None = None,
) -> dict[str, Any]:
    """One run: a fresh env and agent trained with ``seed``, then one evaluation episode."""
    env = suite.load(domain, task, task_kwargs={**(task_kwargs or {}), "random": seed})
    return fit_and_evaluate(env, config, seed, max_steps)


def constant_pseudo_value(rows: np.ndarray) -> np.ndarray:
    """A constant U over feature rows: the control of an experiment (``set_pseudo_value``)
    leaves the planner only its look-ahead's failure ranking."""
    return np.zeros(len(rows))


def fit_and_evaluate(
    env: control.Environment,
    config: AIPoLConfig,
    seed: int,
    max_steps: int | None = None,
    control_u: bool = False,
) -> dict[str, Any]:
    """Trains an agent on ``env`` with ``seed`` and plays one episode; its record.

    With ``control_u`` the planner acts on a constant U (`constant_pseudo_value`) instead of
    the learned one: the control that shows what U itself contributes.
    """
    agent = AIPoL(config).fit(env, seed=seed)
    if control_u:
        agent.set_pseudo_value(constant_pseudo_value)
    record = run_episode(agent, env, seed, max_steps=max_steps)
    record["seed"] = seed
    record["train_seconds"] = agent.fit_seconds_["total"]
    if config.model_free:
        record["q_constraints_available"] = agent.q_constraints_available_
    return record


def _trial(domain, task, config, seed, task_kwargs, max_steps) -> dict[str, Any]:
    """`train_and_evaluate`, with a divergence kept as a failed run (module-level: picklable)."""
    try:
        return train_and_evaluate(domain, task, config, seed, task_kwargs, max_steps)
    except control.PhysicsError as error:
        return _diverged(seed, error)


def run_trials(
    domain: str,
    task: str,
    config: AIPoLConfig,
    runs: int,
    seed: int = 0,
    task_kwargs: dict | None = None,
    max_steps: int | None = None,
    n_jobs: int = 1,
    progress: bool = False,
) -> dict[str, Any]:
    """``runs`` independent runs (seeds ``seed`` ... ``seed + runs - 1``) of `train_and_evaluate`.

    ``n_jobs`` > 1 spreads the runs over processes (joblib); the records do not depend on it.
    Returns ``{"runs": [record, ...], "summary": summarize(...)}``.
    """
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ValueError(f"runs must be an integer >= 1, got {runs!r}.")
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
        raise ValueError(f"n_jobs must be an integer >= 1, got {n_jobs!r}.")
    _check_max_steps(max_steps)
    # The env's arguments are checked once here, not in every worker after its training.
    suite.load(domain, task, task_kwargs={**(task_kwargs or {}), "random": seed})
    seeds = range(seed, seed + runs)
    arguments = [(domain, task, config, s, task_kwargs, max_steps) for s in seeds]
    if n_jobs == 1:
        results: Iterable = (_trial(*a) for a in arguments)
    else:
        results = local_pool(n_jobs).map(_trial, *zip(*arguments, strict=True))
    if progress:
        results = tqdm(results, total=runs, desc=f"{domain} runs", unit="run")
    records = list(results)
    return {"runs": records, "summary": summarize(records)}
