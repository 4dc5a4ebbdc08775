"""SARSA(lambda) with tile coding, the mountain car baseline of the paper (Sec. 4.2; Sutton 1996).

The paper's setting: lambda = .9, epsilon = 0, 9 x 9 tile coding over (position, velocity),
"alpha = .05/10m", 100 learning episodes, an episode ending at the goal or after 1,000 steps.
We read the step size as Sutton's (1996): m = 10 tilings of 9 x 9 tiles, and a step of 0.5 on
the estimate Q(s, a) (a sum over the m active tiles), divided over the tilings: 0.05 per weight.
``SarsaConfig.step_size`` is that 0.5; the per-weight step is ``step_size / n_tilings``.

Rewards. The suite follows dm_control (reward 1 in the goal, 0 elsewhere); SARSA here, as in
Sutton (1996), receives -1 on every step, the one that reaches the goal included, with no
discount, so -Q estimates the steps left. An episode that ends in the goal (discount 0) does not
bootstrap; one cut by the time limit does, since that state is not terminal. With Q starting at
0 and epsilon = 0, the optimism of the initial values is what drives exploration; ties between
greedy actions are broken at random by the agent's seeded generator.

Traces are replacing traces that also clear the other actions' traces of the visited tiles, as
in Sutton (1996). Every step is numpy over arrays (tiles of all tilings, all actions at once).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from dm_control.rl import control

from aipol_mj import params
from aipol_mj.baselines.tile_coding import TileCoder
from aipol_mj.suite.common import flatten_observation


@dataclasses.dataclass(frozen=True)
class SarsaConfig:
    """Hyper-parameters of SARSA(lambda); the defaults are the paper's (Sec. 4.2)."""

    #: Trace decay lambda.
    trace_decay: float = 0.9
    #: Probability of a uniformly random action (0: greedy, exploration by optimism).
    epsilon: float = 0.0
    #: Step on the estimate Q(s, a); each of the n_tilings active weights moves step_size / m.
    step_size: float = 0.5
    #: Number of offset tilings m.
    n_tilings: int = 10
    #: Tiles per feature dimension in one tiling (9 x 9 over position, velocity).
    tiles: int = 9
    #: Discount gamma of the derived reward.
    discount: float = 1.0
    #: Reward of every step (Sutton's -1 until the goal).
    step_reward: float = -1.0
    #: Learning episodes.
    episodes: int = 100
    #: Steps after which an episode stops (the env's own time limit may stop it earlier).
    max_steps: int = 1000

    def __post_init__(self) -> None:
        # Numpy scalars as the Python ones they equal, so that `save`'s JSON holds them.
        for field in dataclasses.fields(self):
            object.__setattr__(self, field.name, params.plain(getattr(self, field.name)))
        params.check_table(CONSTRAINTS, vars(self))


#: One constraint per field of `SarsaConfig`: finite real numbers, integers (not bools).
CONSTRAINTS = {
    "trace_decay": params.Real(0.0, 1.0, closed=True),
    "epsilon": params.Real(0.0, 1.0, closed=True),
    "step_size": params.Real(0.0),
    "n_tilings": params.Integer(1),
    "tiles": params.Integer(1),
    "discount": params.Real(0.0, 1.0, closed=True),
    "step_reward": params.Real(None),
    "episodes": params.Integer(0),
    "max_steps": params.Integer(1),
}


class SarsaLambda:
    """SARSA(lambda) on a tile code of the task's state features.

    ``fit(env)`` learns for ``config.episodes`` episodes on a suite environment and records
    ``steps_per_episode_`` and ``reached_goal_``; afterwards ``q_values``, ``state_value`` and
    ``greedy_actions`` read the learned function on any flat observations, ``act`` plays
    greedily on one observation, ``act_now`` on the bound env's current state (`bind`), and
    ``policy`` is a dm_control policy (``time_step`` -> action).

    Args:
      config: Hyper-parameters (the paper's by default).
      seed: Seeds tie-breaking and epsilon-exploration; the env's starts are seeded by the env.
    """

    def __init__(self, config: SarsaConfig | None = None, seed: int | None = None) -> None:
        self.config = config if config is not None else SarsaConfig()
        self.seed = seed
        self.weights_: np.ndarray | None = None  # set by fit (or load)
        self._env: control.Environment | None = None  # see bind

    # Learning ------------------------------------------------------------------------------

    def fit(self, env: control.Environment) -> SarsaLambda:
        """Runs ``config.episodes`` learning episodes on ``env``; returns self."""
        cfg = self.config
        task = env.task
        low, high = task.observation_bounds()
        self.feature_columns_ = np.asarray(task.feature_columns(), dtype=np.intp)
        self.coder_ = TileCoder(
            low[self.feature_columns_], high[self.feature_columns_], cfg.tiles, cfg.n_tilings
        )
        self.actions_ = np.asarray(task.actions, dtype=float)
        n_actions = len(self.actions_)
        self.weights_ = np.zeros((n_actions, self.coder_.n_features))
        self._rng = np.random.default_rng(self.seed)
        traces = np.zeros_like(self.weights_)
        weight_step = cfg.step_size / cfg.n_tilings
        decay = cfg.discount * cfg.trace_decay
        steps, reached = [], []
        for _ in range(cfg.episodes):
            time_step = env.reset()
            traces[:] = 0.0
            tiles = self._tiles(time_step.observation)
            q = self.weights_[:, tiles].sum(axis=1)
            action = self._choose(q)
            n_steps = 0
            while True:
                traces *= decay
                traces[:, tiles] = 0.0
                traces[action, tiles] = 1.0
                time_step = env.step(self.actions_[action])
                n_steps += 1
                next_tiles = self._tiles(time_step.observation)
                next_q = self.weights_[:, next_tiles].sum(axis=1)
                next_action = self._choose(next_q)
                # time_step.discount is 0 in the goal (no bootstrap), 1 elsewhere.
                target = cfg.step_reward + cfg.discount * time_step.discount * next_q[next_action]
                self.weights_ += (weight_step * (target - q[action])) * traces
                if time_step.last() or n_steps >= cfg.max_steps:
                    break
                tiles, action = next_tiles, next_action
                q = self.weights_[:, tiles].sum(axis=1)
            steps.append(n_steps)
            obs = flatten_observation(time_step.observation)
            reached.append(bool(task.goal_reached(obs)))
        self.steps_per_episode_ = np.asarray(steps, dtype=int)
        self.reached_goal_ = np.asarray(reached, dtype=bool)
        self._env = env
        return self

    def _tiles(self, observation) -> np.ndarray:
        return self.coder_.active_tiles(flatten_observation(observation)[self.feature_columns_])

    def _choose(self, q: np.ndarray) -> int:
        if self.config.epsilon > 0 and self._rng.random() < self.config.epsilon:
            return int(self._rng.integers(len(q)))
        best = np.flatnonzero(q == q.max())
        return int(best[0] if len(best) == 1 else self._rng.choice(best))

    # The learned function ------------------------------------------------------------------

    def q_values(self, observations: np.ndarray) -> np.ndarray:
        """Q(s, a) of flat observations (..., obs_dim): shape (..., n_actions)."""
        self._check_fitted()
        observations = np.asarray(observations, dtype=float)
        tiles = self.coder_.active_tiles(observations[..., self.feature_columns_])
        # weights_[:, tiles] is (n_actions, ..., n_tilings); sum the tilings, actions last.
        return np.moveaxis(self.weights_[:, tiles].sum(axis=-1), 0, -1)

    def state_value(self, observations: np.ndarray) -> np.ndarray:
        """max_a Q(s, a), SARSA's estimate of V*(s) (minus the steps to the goal)."""
        return self.q_values(observations).max(axis=-1)

    def greedy_actions(self, observations: np.ndarray) -> np.ndarray:
        """Greedy action indices of flat observations (..., obs_dim), first best on ties."""
        return self.q_values(observations).argmax(axis=-1)

    def act(self, observation: Mapping[str, np.ndarray] | np.ndarray) -> int:
        """The greedy action index for one observation (dict or flat), first best on ties."""
        return int(self.greedy_actions(flatten_observation(observation)))

    def bind(self, env: control.Environment) -> SarsaLambda:
        """Acts in ``env`` from now on (`act_now`); `fit` binds the env it learned on."""
        self._check_fitted()
        self._env = env
        return self

    @property
    def env(self) -> control.Environment | None:
        """The env `act_now` reads (see `bind`)."""
        return self._env

    def act_now(self) -> int:
        """The greedy action index for the bound env's current observation."""
        if self.env is None:
            raise ValueError("The agent is bound to no env; call agent.bind(env) first.")
        return self.act(self.env.task.get_observation(self.env.physics))

    def policy(self, time_step) -> np.ndarray:
        """A dm_control policy: ``time_step`` -> action (a row of ``task.actions``)."""
        return self.actions_[self.act(time_step.observation)]

    # Persistence ---------------------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        """Writes the learned function and its config to an ``.npz`` file (no pickles)."""
        self._check_fitted()
        np.savez(
            path,
            config_json=np.array(json.dumps(dataclasses.asdict(self.config))),
            weights=self.weights_,
            feature_columns=self.feature_columns_,
            low=self.coder_.low,
            high=self.coder_.high,
            actions=self.actions_,
            steps_per_episode=self.steps_per_episode_,
            reached_goal=self.reached_goal_,
        )

    @classmethod
    def load(cls, path: str | Path) -> SarsaLambda:
        """Reads an agent written by `save`."""
        with np.load(path, allow_pickle=False) as data:
            config = SarsaConfig(**json.loads(str(data["config_json"])))
            agent = cls(config)
            agent.weights_ = data["weights"]
            agent.feature_columns_ = data["feature_columns"]
            agent.coder_ = TileCoder(data["low"], data["high"], config.tiles, config.n_tilings)
            agent.actions_ = data["actions"]
            agent.steps_per_episode_ = data["steps_per_episode"]
            agent.reached_goal_ = data["reached_goal"]
        if agent.weights_.shape != (len(agent.actions_), agent.coder_.n_features):
            raise ValueError(f"{path}: weights do not match the stored tile code and actions.")
        return agent

    def _check_fitted(self) -> None:
        if self.weights_ is None:
            raise RuntimeError("This SarsaLambda is not fitted yet; call fit(env) first.")
