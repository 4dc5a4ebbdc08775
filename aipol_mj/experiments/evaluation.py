"""Evaluation of AIPoL agents: episodes, their metrics, and runs of independent trainings.

As in the paper, a *run* is one training with its own seed (its own CDs, its own RankSVM
draws) followed by an evaluation episode from the task's standard start; N runs mean N
trainings (`run_trials`). `evaluate` plays episodes of one fitted agent.

Metrics of an episode (a JSON-ready dict):

- ``steps``: control steps played; ``seconds``: the simulated time they span.
- ``return``: the sum of the task's rewards over the episode (dm_control's episode return; the
  headline figure of dm_control's tasks, which have no success criterion).
- ``goal_reached``, ``steps_to_goal`` (None unless reached): the task's goal (mountain car).
- ``failed``, ``steps_balanced``: the task's failure (the bicycle falls) and the steps before it.
- ``time_to_up`` (s, None if none), ``stayed_up``, ``time_first_up``: tasks with an
  up-state (pendulum). ``stayed_up``: the episode ends in a run of up states long enough for
  ``task.success`` (3), however the run began (a start up but too fast to hold may fall and
  swing up again); ``time_to_up``: the time of that run's first state; ``time_first_up``:
  the time of the first state of the first such run, kept or not.
- ``success``, by the task's criterion (``criterion``): ``'goal'`` the goal is reached;
  ``'balance'`` no failure until the episode's end; ``'swing_up'`` up and stayed up;
  ``'return'`` (dm_control's tasks and a user's `AIPoLTask`) none: ``success`` is None and the
  return is the measure.
- ``capped``: ``max_steps`` cut the episode before its end; its ``success`` is then decided
  over the steps it ran (balanced for all of them, up for good at the last); `summarize`
  counts them in ``capped``.
- ``decision_us``: median wall time of one decision, in microseconds; ``decision_mean_us``:
  their mean, the cost per control step amortised (a planner that replans every few steps
  has a small median).

Progress: with ``progress=None`` (`run_episode`, `iter_episodes`, `iter_trials`), a bar over
an episode's steps follows tqdm's convention (shown on a terminal, off otherwise); ``True``
always shows it, ``False`` never. `iter_trials` shows it only for a few serial runs
(`STEP_BAR_RUNS`), where one run is long enough to sit at 0 of N for minutes.

A run or episode whose physics diverges (``dm_control``'s ``PhysicsError``, in training or in
the episode) is kept by `evaluate` and `run_trials` as a failed record, ``{"seed": ...,
"success": False, "diverged": True, "error": ...}``, and the others go on, as a sweep stores
such a run as failed; ``summarize`` counts them in ``diverged``. `run_episode` and
`train_and_evaluate` themselves raise it, for the sweeps to store.
"""

from __future__ import annotations

import collections
import itertools
import os
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any

import numpy as np
from dm_control.rl import control
from tqdm import tqdm

from aipol_mj import suite
from aipol_mj.aipol import AIPoL
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.experiments.sweep import available_cpus, local_pool
from aipol_mj.suite import protocol
from aipol_mj.suite.dm_control_tasks import AIPoLTask
from aipol_mj.suite.environment import episode_steps, flat_observation, seed_task
from aipol_mj.validation import validate_choice

CRITERIA = ("goal", "balance", "swing_up", "return")
#: `iter_trials` and `iter_episodes` give each episode a step bar only up to this many runs.
STEP_BAR_RUNS = 3
#: The summary rows that mean something under each criterion (besides the return and timings).
CRITERION_MEASURES = {
    "goal": ("steps_to_goal", "steps"),
    "balance": ("steps_balanced",),
    "swing_up": ("time_to_up",),
    "return": ("steps",),
}


def success_criterion(task) -> str:
    """The criterion of a task: 'return' for an `AIPoLTask` (dm_control's tasks define no
    success, only a reward), 'swing_up' with an up-state, 'goal' with a goal, else 'balance'."""
    if isinstance(task, AIPoLTask):
        return "return"
    if protocol.has_up_state(task):
        return "swing_up"
    if protocol.has_goal(task):
        return "goal"
    return "balance"


def run_episode(
    agent,
    env: control.Environment,
    seed: int,
    criterion: str | None = None,
    max_steps: int | None = None,
    progress: bool | None = False,
) -> dict[str, Any]:
    """Plays one episode of ``agent`` in ``env`` from a reset seeded by ``seed``.

    ``progress``: a bar over the episode's steps (None: tqdm's rule, shown on a terminal).
    """
    criterion = success_criterion(env.task) if criterion is None else criterion
    validate_choice("criterion", criterion, CRITERIA)
    _check_max_steps(max_steps)
    if agent.env is not env:
        agent.bind(env)
    task, actions = env.task, agent.actions_
    seed_task(env, seed)
    time_step = env.reset()
    begin = getattr(agent, "begin_episode", None)  # pi_Q's kept and remembered actions
    if begin is not None:
        begin()
    observations, decisions, successes, streaks = [flat_observation(env)], [], [], []
    limit = np.inf if max_steps is None else max_steps
    clock = time.perf_counter
    episode_return = 0.0
    bar = None
    if progress is not False:
        steps = episode_steps(env)
        total = min(np.inf if steps is None else steps, limit)
        bar = tqdm(total=None if np.isinf(total) else int(total), desc="episode", unit="step",
                   leave=False, disable=None if progress is None else False)
    try:
        while not time_step.last() and len(decisions) < limit:
            started = clock()
            index = agent.act_now()
            decisions.append(clock() - started)
            time_step = env.step(actions[index])
            episode_return += float(time_step.reward or 0.0)
            observations.append(flat_observation(env))
            if criterion == "swing_up":
                successes.append(bool(protocol.success(task)))
                streaks.append(protocol.steps_up(task))
            if bar is not None:
                bar.update()
    finally:
        if bar is not None:
            bar.close()
    record = _metrics(
        task, np.array(observations), decisions, successes, streaks, criterion,
        env.control_timestep(),
    )
    record["return"] = episode_return
    record["criterion"] = criterion
    # Cut by max_steps before its end: its success is decided over the steps it ran (a
    # bicycle balanced for all of them), which the record says beside it.
    record["capped"] = not time_step.last()
    return record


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
    failures = np.flatnonzero(protocol.failed(task, after))
    goals = np.flatnonzero(protocol.goal_reached(task, after))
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
        "decision_mean_us": float(np.mean(decisions) * 1e6) if decisions else None,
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
        record["stayed_up"] = bool(first is not None and final >= protocol.up_steps(task))
        if record["stayed_up"]:
            record["time_to_up"] = (len(observations) - final) * dt
        record["success"] = record["stayed_up"]
    elif criterion == "goal":
        record["success"] = bool(goal_reached)
    elif criterion == "balance":
        record["success"] = not record["failed"]
    else:
        record["success"] = None
    return record


_NOT_STATS = ("success", "seed", "diverged", "error", "criterion", "capped")


def summarize(records: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """Counts and statistics over episode records (means over those where a value exists).

    ``criterion`` is that of the episodes; ``successes`` and ``success_rate`` are None when it
    defines no success (``'return'``), a diverged run counting as no success otherwise.
    """
    records = list(records)
    criteria = [r["criterion"] for r in records if r.get("criterion")]
    criterion = criteria[0] if criteria else None
    summary: dict[str, Any] = {"runs": len(records), "criterion": criterion}
    if criterion == "return":
        summary["successes"] = summary["success_rate"] = None
    else:
        summary["successes"] = int(sum(bool(r["success"]) for r in records))
        summary["success_rate"] = summary["successes"] / len(records) if records else None
    summary["diverged"] = int(sum(bool(r.get("diverged")) for r in records))
    summary["capped"] = int(sum(bool(r.get("capped")) for r in records))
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
    records: Iterable[dict[str, Any]] = iter_episodes(
        agent, env, episodes, seed, criterion, max_steps
    )
    if progress:
        records = tqdm(records, total=episodes, desc="episodes", unit="episode")
    records = list(records)
    return {"episodes": records, "summary": summarize(records)}


def iter_episodes(
    agent,
    env: control.Environment,
    episodes: int = 1,
    seed: int = 0,
    criterion: str | None = None,
    max_steps: int | None = None,
    step_progress: bool | None = False,
) -> Iterator[dict[str, Any]]:
    """The episode records of `evaluate`, one at a time as each ends (arguments checked at
    the call): a caller keeps the finished ones if it is interrupted. ``step_progress``: a
    bar over each episode's steps (`run_episode`'s ``progress``; None shows it on a terminal
    for at most `STEP_BAR_RUNS` episodes)."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}.")
    _check_seeds(seed, episodes, "episodes")
    if criterion is not None:
        validate_choice("criterion", criterion, CRITERIA)
    _check_max_steps(max_steps)

    steps_bar = False if step_progress is None and episodes > STEP_BAR_RUNS else step_progress

    def records() -> Iterator[dict[str, Any]]:
        for k in range(episodes):
            try:
                record = run_episode(agent, env, seed + k, criterion, max_steps, steps_bar)
            except control.PhysicsError as error:
                record = _diverged(seed + k, error)
            record["seed"] = seed + k
            yield record

    return records()


_MAX_SEED = 2**32 - 1  # dm_control's RandomState seeds


def _check_seeds(seed: Any, count: int, what: str) -> None:
    """Refuses, before any work, a first seed whose last run's seed would not be valid."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= _MAX_SEED:
        raise ValueError(f"seed must be an integer in [0, 2**32 - 1], got {seed!r}.")
    if seed + count - 1 > _MAX_SEED:
        raise ValueError(
            f"seed {seed} and {count} {what} would reach seed {seed + count - 1}; seeds must lie "
            f"in [0, 2**32 - 1], so the first seed must be at most {_MAX_SEED - count + 1}."
        )


def train_and_evaluate(
    domain: str,
    task: str,
    config: AIPoLConfig,
    seed: int,
    task_kwargs: dict | None = None,
    max_steps: int | None = None,
    progress: bool | None = False,
) -> dict[str, Any]:
    """One run: a fresh env and agent trained with ``seed``, then one evaluation episode
    (``progress``: its step bar, as in `run_episode`)."""
    env = suite.load(domain, task, task_kwargs={**(task_kwargs or {}), "random": seed})
    return fit_and_evaluate(env, config, seed, max_steps, progress=progress)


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
    progress: bool | None = False,
    measures: Callable[[AIPoL], dict[str, Any]] | None = None,
    ties: str = "neutral",
) -> dict[str, Any]:
    """Trains an agent on ``env`` with ``seed`` and plays one episode; its record.

    The one loop of a run (train, then one episode from the task's standard start): the
    sweeps, `run_trials` and the agents/ scripts all play their runs here. With ``control_u``
    the planner acts on a constant U (`constant_pseudo_value`, its ties to ``ties``:
    'neutral' or 'random', seeded by ``seed``) instead of the learned one: the control that
    shows what U itself contributes. ``measures(agent)``: more fields of the record, read
    from the trained agent after its episode (e.g. the environment steps it used,
    `environment_steps`). The record's ``decision_cpu_us`` is the episode's CPU time per
    control step: the cost on one core, whatever else the machine runs.
    """
    agent = AIPoL(config).fit(env, seed=seed)
    if control_u:
        agent.set_pseudo_value(constant_pseudo_value, ties=ties, seed=seed)
    cpu = time.process_time()
    record = run_episode(agent, env, seed, max_steps=max_steps, progress=progress)
    record["decision_cpu_us"] = (time.process_time() - cpu) / max(record["steps"], 1) * 1e6
    record["seed"] = seed
    record["train_seconds"] = agent.fit_seconds_["total"]
    if config.model_free:
        record["q_constraints_available"] = agent.q_constraints_available_
    if measures is not None:
        record.update(measures(agent))
    return record


def environment_steps(agent) -> dict[str, int]:
    """The environment steps a model-based run used: ``cd_steps``, those of its
    counter-demonstrations, and ``model_steps``, the control steps its decisions simulated
    through the model (``TransitionModel.predicted_steps``); a near-goal agent's count too."""
    agents = [agent] + ([agent.near_goal_] if agent.near_goal_ is not None else [])
    return {
        "cd_steps": sum(len(cd) - 1 for a in agents for cd in a.counter_demonstrations_),
        "model_steps": sum(a.transition_model.predicted_steps for a in agents),
    }


def _trial(domain, task, config, seed, task_kwargs, max_steps, progress=False) -> dict[str, Any]:
    """`train_and_evaluate`, with a divergence kept as a failed run (module-level: picklable)."""
    try:
        bar = {} if progress is False else {"progress": progress}  # no bar: the plain call
        return train_and_evaluate(domain, task, config, seed, task_kwargs, max_steps, **bar)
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
    records: Iterable[dict[str, Any]] = iter_trials(
        domain, task, config, runs, seed, task_kwargs, max_steps, n_jobs
    )
    if progress:
        records = tqdm(records, total=runs, desc=f"{domain} runs", unit="run")
    records = list(records)
    return {"runs": records, "summary": summarize(records)}


def iter_trials(
    domain: str,
    task: str,
    config: AIPoLConfig,
    runs: int,
    seed: int = 0,
    task_kwargs: dict | None = None,
    max_steps: int | None = None,
    n_jobs: int = 1,
    step_progress: bool | None = False,
) -> Iterator[dict[str, Any]]:
    """The records of `run_trials`, in seed order, one at a time as the runs end.

    ``step_progress``: a bar over each run's episode steps in serial runs (`run_episode`'s
    ``progress``; None shows it on a terminal, for at most `STEP_BAR_RUNS` runs); workers of
    parallel runs show none.

    Arguments are checked at the call, before any run. Runs are started as they are needed
    (at most two per process in flight), so that any number of runs costs memory only for the
    records kept; ``n_jobs`` is bounded by the runs and by the CPUs (`available_cpus`).
    Closing the iterator early (an interrupted caller) stops the processes' runs.
    """
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ValueError(f"runs must be an integer >= 1, got {runs!r}.")
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
        raise ValueError(f"n_jobs must be an integer >= 1, got {n_jobs!r}.")
    _check_seeds(seed, runs, "runs")
    _check_max_steps(max_steps)
    # The env's arguments are checked once here, not in every worker after its training.
    suite.load(domain, task, task_kwargs={**(task_kwargs or {}), "random": seed})
    n_jobs = min(n_jobs, runs, available_cpus())
    seeds = iter(range(seed, seed + runs))

    steps_bar = False if step_progress is None and runs > STEP_BAR_RUNS else step_progress

    def serial() -> Iterator[dict[str, Any]]:
        for s in seeds:
            yield _trial(domain, task, config, s, task_kwargs, max_steps, steps_bar)

    if n_jobs == 1:
        return serial()
    return _in_parallel(_trial, ((domain, task, config, s, task_kwargs, max_steps) for s in seeds),
                        n_jobs)


def _in_parallel(work, calls: Iterator[tuple], n_jobs: int) -> Iterator[dict[str, Any]]:
    """``work(*call)`` of each call on `local_pool`'s ``n_jobs`` processes, the results in
    the calls' order, one at a time as they end. Calls are submitted as they are needed (at
    most two per process in flight); closing the iterator early stops the calls in flight."""
    pool = local_pool(n_jobs)
    in_flight: collections.deque = collections.deque()

    def submit(count: int) -> None:
        for call in itertools.islice(calls, count):
            in_flight.append(pool.submit(work, *call))

    submit(2 * n_jobs)
    finished = False
    try:
        while in_flight:
            record = in_flight.popleft().result()
            submit(1)
            yield record
        finished = True
    finally:
        if not finished:  # interrupted: stop the calls in flight too
            pool.shutdown(wait=False, kill_workers=True)


#: The agent file a worker process of `iter_agent_episodes` has loaded: (key, agent).
_LOADED: dict[str, tuple[tuple, Any]] = {}


def _agent_episode(path: str, task_kwargs: dict, seed: int, criterion: str | None,
                   max_steps: int | None) -> dict[str, Any]:
    """One episode of the agent file ``path`` (loaded once per process), as `iter_episodes`
    records it (module-level: picklable)."""
    stat = os.stat(path)
    key = (path, stat.st_mtime_ns, stat.st_size, repr(sorted(task_kwargs.items())))
    loaded = _LOADED.get("agent")
    if loaded is None or loaded[0] != key:
        _LOADED["agent"] = loaded = (key, AIPoL.load(path, task_kwargs=task_kwargs))
    agent = loaded[1]
    return next(iter_episodes(agent, agent.env, 1, seed, criterion, max_steps))


def iter_agent_episodes(
    path: str | os.PathLike,
    episodes: int = 1,
    seed: int = 0,
    task_kwargs: dict | None = None,
    criterion: str | None = None,
    max_steps: int | None = None,
    n_jobs: int = 1,
    step_progress: bool | None = False,
    agent=None,
) -> Iterator[dict[str, Any]]:
    """The records of `iter_episodes` for the agent file ``path`` (`AIPoL.load` with
    ``task_kwargs``), episodes ``seed`` ... ``seed + episodes - 1``, in order as they end.

    ``n_jobs`` > 1 plays them on processes (the machinery of `iter_trials`): each loads the
    file once and plays its share of the episodes; the records equal the serial ones (an
    episode's decisions depend only on its seed), their timings aside. Serial episodes play
    ``agent`` when given (the file's agent, loaded already), else the file's.
    """
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
        raise ValueError(f"n_jobs must be an integer >= 1, got {n_jobs!r}.")
    # The arguments are checked here, before any work (as `iter_episodes` does).
    iter_episodes(agent, None, episodes, seed, criterion, max_steps)
    task_kwargs = dict(task_kwargs or {})
    n_jobs = min(n_jobs, episodes, available_cpus())
    if n_jobs == 1:
        agent = AIPoL.load(path, task_kwargs=task_kwargs) if agent is None else agent
        return iter_episodes(agent, agent.env, episodes, seed, criterion, max_steps,
                             step_progress)
    calls = ((os.fspath(path), task_kwargs, s, criterion, max_steps)
             for s in range(seed, seed + episodes))
    return _in_parallel(_agent_episode, calls, n_jobs)
