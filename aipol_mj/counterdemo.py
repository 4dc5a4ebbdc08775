"""Counter-demonstrations, random-controller trajectories, and the state features of U.

A counter-demonstration (CD, paper Def. 1) starts in a good state (the task's ``'target'``
start) and follows a trivial controller that lets the state drift away from it, so that its
states come in decreasing order of value. Both the CDs and the random trajectories of the
model-free variant are episodes of the task's own environment, run here step by step.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import mujoco
import numpy as np
from dm_control.rl import control

from aipol_mj.config import CONTROLLERS
from aipol_mj.model import TransitionModel
from aipol_mj.suite.common import flatten_observation

_INTEGRATION = int(mujoco.mjtState.mjSTATE_INTEGRATION)


@dataclasses.dataclass(frozen=True)
class CounterDemonstration:
    """One controller episode.

    Attributes:
      observations: (T, obs_dim) flat observations, the start first.
      states: (T, nstate) MuJoCo integration states (``mjSTATE_INTEGRATION``) of those steps;
        ``aipol_mj.model.TransitionModel.set_state`` puts an env back in any of them. None
        for traces rolled out in one batch by `random_trajectories`.
      actions: (T - 1,) indices into ``task.actions`` taken between consecutive states.
      terminated: Whether the episode ended by the task's termination before the requested
        length (the bicycle fell, the car reached its goal).
    """

    observations: np.ndarray
    states: np.ndarray | None
    actions: np.ndarray
    terminated: bool

    def __len__(self) -> int:
        return len(self.observations)


def task_actions(env: control.Environment) -> np.ndarray:
    """``env.task.actions`` as a (n_actions, action_dim) array, or a ValueError."""
    actions = getattr(env.task, "actions", None)
    if actions is None:
        raise ValueError(
            f"Task {type(env.task).__name__} has no discrete action set 'actions'; AIPoL needs "
            "task.actions of shape (n_actions, action_dim)."
        )
    actions = np.asarray(actions, dtype=float)
    if actions.ndim != 2 or len(actions) < 2:
        raise ValueError(
            f"task.actions must have shape (n_actions >= 2, action_dim), got {actions.shape}."
        )
    return actions


def neutral_action(actions: np.ndarray) -> int:
    """Index of the all-zero row of ``actions`` (no torque, no push), or a ValueError."""
    zero = np.flatnonzero(np.all(actions == 0.0, axis=1))
    if not zero.size:
        raise ValueError(
            "The 'neutral' controller needs an all-zero row in task.actions; this task has "
            f"{actions.tolist()}. Use the 'random' controller."
        )
    return int(zero[0])


def check_start(env: control.Environment, start: str) -> None:
    starts = getattr(env.task, "STARTS", None)
    if starts is None or not hasattr(env.task, "start"):
        raise ValueError(
            f"Task {type(env.task).__name__} has no named starts (task.STARTS, task.start); "
            f"cannot reset it to start {start!r}."
        )
    if start not in starts:
        raise ValueError(
            f"Task {type(env.task).__name__} has no start {start!r}; valid: "
            f"{', '.join(map(repr, starts))}."
        )


def flat_observation(env: control.Environment) -> np.ndarray:
    """The flat observation of the env's current physics (dm_control's key order)."""
    task, physics = env.task, env.physics
    if hasattr(task, "flat_observation"):
        return np.array(task.flat_observation(physics), dtype=float)
    return flatten_observation(task.get_observation(physics))


def _integration_state(env: control.Environment) -> np.ndarray:
    model, data = env.physics.model.ptr, env.physics.data.ptr
    state = np.empty(mujoco.mj_stateSize(model, _INTEGRATION))
    mujoco.mj_getState(model, data, state, _INTEGRATION)
    return state


def seed_task(env: control.Environment, seed: int) -> None:
    """Reseeds the task's generator (starts, task noise) so that ``seed`` decides them."""
    random = getattr(env.task, "random", None)
    if random is not None and hasattr(random, "seed"):
        random.seed(int(seed) % 2**32)


def run_controller(
    env: control.Environment,
    start: str,
    choose_action: Callable[[], int],
    length: int,
) -> CounterDemonstration:
    """Resets ``env`` to ``start`` and follows ``choose_action`` for up to ``length`` states.

    The physics is stepped as ``env.step`` does (task.before_step, physics.step, after_step),
    without the env's time limit, so a CD may be longer than an episode.
    """
    check_start(env, start)
    task, physics = env.task, env.physics
    actions = task_actions(env)
    n_sub_steps = int(round(env.control_timestep() / physics.timestep()))
    saved_start = task.start
    task.start = start
    try:
        env.reset()
    finally:
        task.start = saved_start
    observations, states, taken = [flat_observation(env)], [_integration_state(env)], []
    terminated = False
    while len(observations) < length and not terminated:
        index = choose_action()
        task.before_step(actions[index], physics)
        physics.step(n_sub_steps)
        task.after_step(physics)
        taken.append(index)
        observations.append(flat_observation(env))
        states.append(_integration_state(env))
        terminated = task.get_termination(physics) is not None
    return CounterDemonstration(
        np.array(observations), np.array(states), np.array(taken, dtype=np.intp), terminated
    )


def _controller(name: str, actions: np.ndarray, rng: np.random.Generator) -> Callable[[], int]:
    if name == "neutral":
        neutral = neutral_action(actions)
        return lambda: neutral
    if name == "random":
        n_actions = len(actions)
        return lambda: int(rng.integers(n_actions))
    raise ValueError(f"Unknown controller {name!r}; valid: {', '.join(map(repr, CONTROLLERS))}.")


def counter_demonstrations(
    env: control.Environment,
    n: int,
    length: int,
    start: str = "target",
    controller: str = "neutral",
    seed: int = 0,
) -> list[CounterDemonstration]:
    """Generates ``n`` counter-demonstrations (paper Def. 1, Sec. 3.4).

    Each resets ``env`` to the task's ``start`` ('target': the goal state; 'random': a random
    state) and follows the ``controller`` ('neutral': the all-zero action; 'random': uniform
    over ``task.actions``) for ``length`` states, fewer if the episode terminates. ``seed``
    decides everything random: it reseeds the task's generator (random starts, task noise)
    and drives the random controller. The env is left wherever the last CD ended.

    Works on any dm_control task with a discrete action set ``task.actions`` and named starts
    (``task.STARTS``, ``task.start``).
    """
    for name, value, low in (("n", n, 1), ("length", length, 2)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}.")
    actions = task_actions(env)
    check_start(env, start)
    rng = np.random.default_rng(seed)
    choose = _controller(controller, actions, rng)
    seed_task(env, int(rng.integers(2**31)))
    return [run_controller(env, start, choose, int(length)) for _ in range(int(n))]


def random_trajectories(
    env: control.Environment,
    n_transitions: int,
    episode_length: int,
    start: str,
    seed: int = 0,
    model: TransitionModel | None = None,
) -> list[CounterDemonstration]:
    """Random-controller episodes from ``start`` holding at least ``n_transitions`` transitions.

    These are the traces (s, a, s') of the model-free variant (paper Alg. 2). With ``model``
    (the env's `TransitionModel`) all episodes after their resets run in one batched rollout,
    which steps exactly as ``env.step`` (the task's noise drawn from its generator as well) but
    without Python in the loop; the episodes then keep observations only (``states`` None).
    """
    actions = task_actions(env)
    rng = np.random.default_rng(seed)
    seed_task(env, int(rng.integers(2**31)))
    if model is None:
        choose = _controller("random", actions, rng)
        episodes, collected = [], 0
        while collected < n_transitions:
            episode = run_controller(env, start, choose, episode_length)
            episodes.append(episode)
            collected += len(episode) - 1
        return episodes

    check_start(env, start)
    episodes, collected = [], 0
    while collected < n_transitions:
        count = -(-(n_transitions - collected) // (episode_length - 1))
        episodes.extend(_batched_random_episodes(env, model, start, count, episode_length, rng))
        collected = sum(len(episode) - 1 for episode in episodes)
    return episodes


def _batched_random_episodes(
    env: control.Environment,
    model: TransitionModel,
    start: str,
    count: int,
    length: int,
    rng: np.random.Generator,
) -> list[CounterDemonstration]:
    task, saved_start = env.task, env.task.start
    task.start = start
    starts, first = [], []
    try:
        for _ in range(count):
            env.reset()
            starts.append(model.get_state())
            first.append(flat_observation(env))
    finally:
        task.start = saved_start
    taken = rng.integers(len(task_actions(env)), size=(count, length - 1))
    noise_dim = int(getattr(task, "noise_dim", 0))
    noise = np.asarray(task.sample_noise(taken.shape), dtype=float) if noise_dim else None
    prediction = model.predict(np.array(starts), taken, noise)
    episodes = []
    for k in range(count):
        ended = np.flatnonzero(prediction.terminated[k])
        steps = int(ended[0]) + 1 if len(ended) else length - 1
        observations = np.concatenate([first[k][None], prediction.observations[k, :steps]])
        episodes.append(
            CounterDemonstration(observations, None, taken[k, :steps], bool(len(ended)))
        )
    return episodes


class StateFeatures:
    """Observation vectors to the features of the Gaussian kernel of U and Q.

    The kernel exp(-gamma ||x - x'||^2) is isotropic, so the features must make Euclidean
    distance meaningful: angles enter as (cos, sin), so that -pi and pi are the same point
    and no wrap-around jump appears (the task's ``feature_columns`` picks them and leaves the
    raw angle out); and each coordinate is scaled to [0, 1] by the task's state bounds
    (``observation_bounds``), so that no coordinate dominates by its units (a velocity in
    rad/s next to an angle in rad) and one gamma serves every coordinate. Gamma is then
    relative to a unit box, and the feature space's diameter is sqrt(dim).

    Args:
      columns: Indices of the flat observation entries to use.
      low, high: Bounds of those entries (high > low).
    """

    def __init__(self, columns: np.ndarray, low: np.ndarray, high: np.ndarray) -> None:
        self.columns = np.asarray(columns, dtype=np.intp)
        self.low = np.asarray(low, dtype=float)
        self.high = np.asarray(high, dtype=float)
        if not (self.columns.ndim == 1 and self.low.shape == self.high.shape == self.columns.shape):
            raise ValueError("columns, low and high must be 1-D arrays of one length.")
        if not np.all(self.high > self.low):
            raise ValueError(f"Feature bounds need high > low; got {self.low} and {self.high}.")
        self._scale = 1.0 / (self.high - self.low)
        # Consecutive columns read as a slice: a view, not a gather, on every decision.
        first = int(self.columns[0]) if len(self.columns) else 0
        consecutive = np.array_equal(self.columns, np.arange(first, first + len(self.columns)))
        self._select = slice(first, first + len(self.columns)) if consecutive else self.columns

    @classmethod
    def for_task(cls, task, observations: np.ndarray | None = None) -> StateFeatures:
        """The features of a task: its ``feature_columns`` and ``observation_bounds``.

        A task without ``observation_bounds`` is scaled by the range of ``observations``.
        """
        if hasattr(task, "observation_bounds"):
            low, high = task.observation_bounds()
        elif observations is not None:
            low, high = np.min(observations, axis=0), np.max(observations, axis=0)
            high = np.where(high > low, high, low + 1.0)
        else:
            raise ValueError(
                f"Task {type(task).__name__} has no observation_bounds(); pass observations "
                "to scale by."
            )
        low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        if hasattr(task, "feature_columns"):
            columns = np.asarray(task.feature_columns(), dtype=np.intp)
        else:
            columns = np.arange(len(low))
        return cls(columns, low[columns], high[columns])

    @property
    def dim(self) -> int:
        return len(self.columns)

    @property
    def diameter(self) -> float:
        """Diameter of the scaled feature box, the unit of Eq. 12's eta."""
        return float(np.sqrt(self.dim))

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """Features (..., dim) of flat observations (..., obs_dim)."""
        return (observations[..., self._select] - self.low) * self._scale
