"""How a fitted AIPoL agent acts: `Acting`, the half of `aipol_mj.aipol.agent.AIPoL` that
binds its fitted parts to an env and decides.

From the fitted rankers and CDs it builds the scorers the agent acts on (U, with its known
region; Q; the near-goal agent's region), binds the planner (`aipol_mj.aipol.planning.
registry`) to an env's transition model, and answers ``act``, ``policy``, ``pseudo_value``
and ``q_value``; `set_pseudo_value` replaces U for control experiments. It reads the fitted
attributes `AIPoL.fit` (or `AIPoL.load`) sets, and nothing of how they were learned.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from dm_control.rl import control

from aipol_mj.aipol import persistence
from aipol_mj.aipol.cd import stage as cd_stage
from aipol_mj.aipol.planning.near_goal import NearGoalSwitch, near_goal_region, near_goal_threshold
from aipol_mj.aipol.planning.registry import Planner, build_planner
from aipol_mj.aipol.value import q as q_stage
from aipol_mj.aipol.value import u as u_stage
from aipol_mj.model import TransitionModel, model_for
from aipol_mj.ranking import Scorer
from aipol_mj.suite import protocol
from aipol_mj.suite.common import flatten_observation
from aipol_mj.suite.environment import dm_environment, flat_observation, neutral_action
from aipol_mj.validation import validate_choice


def _flat_observations(observations: Any, obs_dim: int) -> np.ndarray:
    """``observations`` as a float array (..., obs_dim), or a ValueError naming the shape
    expected (and refusing NaN and infinities, which no scorer ranks)."""
    expected = f"flat observations of shape (..., {obs_dim})"
    try:
        array = np.asarray(observations, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"observations must be {expected} of numbers, got "
                         f"{type(observations).__name__}.") from None
    if array.ndim == 0 or array.shape[-1] != obs_dim:
        raise ValueError(f"observations must be {expected}, got shape {array.shape}.")
    if not np.isfinite(array).all():
        raise ValueError(f"observations must be finite {expected}; got NaN or infinity.")
    return array


class RandomTies:
    """``value`` plus a uniform jitter in [0, 1e-9): tied scores ordered at random."""

    def __init__(self, value, seed: int = 0) -> None:
        self.value = value
        self.rng = np.random.default_rng(seed)

    def __call__(self, rows: np.ndarray) -> np.ndarray:
        scores = np.asarray(self.value(rows), dtype=float)
        return scores + 1e-9 * self.rng.random(scores.shape)


class Acting:
    """Binding and acting, over the fitted attributes of an agent (``config``, ``features_``,
    ``actions_``, ``action_features_``, ``noise_``, ``u_members_``, ``u_scales_``, ``q_``,
    ``counter_demonstrations_``, ``task_signature_``, ``near_goal_``)."""

    _env: control.Environment | None = None
    _model: TransitionModel | None = None
    _planner: Planner | None = None
    _switch: NearGoalSwitch | None = None
    _pseudo_value: Scorer | None = None  # set_pseudo_value's replacement of U

    def _check_fitted(self) -> None:
        if not self._fitted:
            raise RuntimeError("This AIPoL agent is not fitted yet; call fit(env, seed) first.")

    def _fitted_u(self) -> Scorer:
        return u_stage.u_value(self.config.u, self.features_.dim, self.u_members_,
                               self.u_scales_)

    def _build_policy(self, task) -> None:
        """The scorers the agent acts on, from its fitted rankers and CDs (``task``: the task
        they were fitted on, for its mirror symmetry)."""
        cfg = self.config
        known = cd_stage.known_observations(self.counter_demonstrations_, cfg.cd, task) if (
            cfg.u.unknown) else None
        # The CD feature rows come from the CDs themselves, so a loaded agent rebuilds it.
        self._fitted_u_scorer = u_stage.known_region(
            self._fitted_u(), cfg.u, None if known is None else self.features_(known))
        self._u_scorer = self._fitted_u_scorer
        self._pseudo_value = None
        if cfg.model_free:
            sequence = q_stage.sequence_length(cfg.q)
            width = (cfg.q.memory + sequence) * self.action_features_.shape[1]
            self._q_policy = q_stage.QGreedyPolicy(
                q_stage.q_value(cfg.q, self.features_.dim + width, self.q_), self.features_,
                self.action_features_, sequence, cfg.q.hold if cfg.q.commit else 1,
                cfg.q.memory, neutral_action(self.actions_) if cfg.q.memory else 0)
        if self.near_goal_ is not None:
            self.near_goal_._build_policy(task)
            self._set_near_region()

    def _set_near_region(self) -> None:
        """Where the near-goal agent acts: its U (the one it plans on) at least the threshold
        its CDs give."""
        near = self.near_goal_
        scorer, features = near._u_scorer, near.features_

        def value(observations):
            return scorer(features(observations))

        self._near_threshold = near_goal_threshold(
            value, near.counter_demonstrations_, self.config.near_goal.steps)
        self._near_region = near_goal_region(value, self._near_threshold)

    def bind(self, env: control.Environment) -> Acting:
        """Acts in ``env`` from now on (a dm_control env, or a gymnasium ``SuiteEnv``).

        The model-based policy plans through ``env``'s transition model, with the planner
        ``config.planner`` (`aipol_mj.aipol.planning.registry`). Raises a ValueError if
        ``env`` is not the task the agent was fitted for.
        """
        self._check_fitted()
        env = dm_environment(env)
        protocol.check_task(env.task)
        persistence.check_compatible(self.task_signature_, persistence.task_signature(env))
        self._env = env
        if not self.config.model_free:
            if self._model is not None:
                self._model.close()
            self._model = model_for(env, nthread=1)
            near = self.near_goal_
            region = None if near is None else self._near_region
            self._planner = build_planner(
                self.config.planner, self._model, self._u_scorer, self.features_,
                self.actions_, self.noise_, region,
            )
            if near is not None:
                if near.env is not env:  # fit already bound it to this env
                    near.bind(env)
                self._switch = NearGoalSwitch(self._planner, near._planner, region)
        return self

    def set_pseudo_value(
        self, value: Scorer | None, ties: str = "neutral", seed: int = 0,
        keep_region: bool = False,
    ) -> Acting:
        """Acts on ``value`` (feature rows (B, dim) -> (B,)) in place of the fitted U; None
        goes back to the fitted U.

        ``value`` replaces every U the agent reads: the one it plans on, `pseudo_value`'s,
        and with a near-goal agent that agent's U and the region where it acts (its
        threshold recomputed on ``value``; ``keep_region=True`` leaves the region where it
        is). For control experiments: a constant ``value`` leaves pi_U only the failure
        ranking of its look-ahead, so comparing with it shows what the learned U itself
        contributes. ``ties`` says where the planner's ties go: ``'neutral'`` (the planners'
        own rule: the neutral action), or ``'random'``: ``value`` plus a jitter below 1e-9
        drawn by a generator seeded with ``seed``, so that tied scores are ordered at random
        (the constant-U control reported both ways). An agent acting on a replaced U cannot
        be saved (`save` refuses): the file would hold the fitted U, not this one.
        """
        self._check_fitted()
        if self.config.model_free:
            raise ValueError("A model-free agent acts by Q; set_pseudo_value is for pi_U.")
        if value is not None and not callable(value):
            raise ValueError(f"value must be a callable on feature rows (B, {self.features_.dim})"
                             f" -> (B,), or None for the fitted U; got {type(value).__name__}.")
        validate_choice("ties", ties, ("neutral", "random"))
        if value is not None and ties == "random":
            value = RandomTies(value, seed)
        self._pseudo_value = value
        self._u_scorer = self._fitted_u_scorer if value is None else value
        if self.near_goal_ is not None:
            self.near_goal_.set_pseudo_value(value)
            if not keep_region:
                self._set_near_region()
        if self._env is not None:
            self.bind(self._env)
        return self

    @property
    def env(self) -> control.Environment | None:
        """The env the agent acts in (see `bind`)."""
        return self._env

    @property
    def transition_model(self) -> TransitionModel | None:
        """The model pi_U plans through (None for a model-free or unbound agent); its
        ``predicted_steps`` counts the control steps the agent's decisions have simulated."""
        return self._model

    def _observations(self, observations: Any) -> np.ndarray:
        obs_dim = sum(size for _, size in self.task_signature_["observation_layout"])
        return _flat_observations(observations, obs_dim)

    def pseudo_value(self, observations: np.ndarray) -> np.ndarray:
        """U of flat observations (..., obs_dim), shape (...): the U the agent acts on.

        A ValueError for another shape, or for NaN or infinite entries.
        """
        self._check_fitted()
        observations = self._observations(observations)
        if observations.size == 0:
            return np.zeros(observations.shape[:-1])
        features = self.features_(observations.reshape(-1, observations.shape[-1]))
        return np.asarray(self._u_scorer(features), dtype=float).reshape(observations.shape[:-1])

    def q_value(self, observations: np.ndarray) -> np.ndarray:
        """Q(s, a) of flat observations (..., obs_dim) for every action: (..., n_actions);
        with ``q.sequence``, each first action's Q under its best continuation.

        A ValueError for another shape, or for NaN or infinite entries.
        """
        self._check_fitted()
        if not self.config.model_free:
            raise ValueError("A model-based agent has no Q; fit with config.model_free=True.")
        observations = self._observations(observations)
        n_actions = len(self.actions_)
        if observations.size == 0:
            return np.zeros(observations.shape[:-1] + (n_actions,))
        flat = observations.reshape(-1, observations.shape[-1])
        scores = self._q_policy.batch_scores(flat)
        return scores.reshape(observations.shape[:-1] + (n_actions,))

    def begin_episode(self) -> None:
        """Forgets what the last episode left: the action pi_Q keeps (``q.commit``)."""
        if self.config.model_free:
            self._q_policy.reset()

    def act_now(self) -> int:
        """The action index for the bound env's current state."""
        if self.config.model_free:
            return self._q_policy(flat_observation(self._bound_env()))
        self._bound_env()
        return self._decide(self._model.get_state())

    def _decide(self, state: np.ndarray, observation: np.ndarray | None = None) -> int:
        """pi_U: the planner, or with a near-goal agent the `NearGoalSwitch` of both; only
        the switch reads the observation (the bound env's when not given)."""
        if self._switch is None:
            return self._planner(state)
        if observation is None:
            observation = flat_observation(self._bound_env())
        return self._switch(state, observation)

    def act(
        self,
        observation: Mapping[str, np.ndarray] | np.ndarray,
        state: np.ndarray | None = None,
    ) -> int:
        """The action index for ``observation`` (flat vector or dm_control dict).

        Model-free: pi_Q(observation). Model-based: pi_U from ``state`` (a
        ``TransitionModel.get_state()`` vector) if given, else from the bound env's current
        physics, which must show ``observation`` (a ValueError says otherwise).
        """
        self._check_fitted()
        observation = self._observations(flatten_observation(observation))
        if self.config.model_free:
            return self._q_policy(observation)
        if state is not None:
            self._bound_env()
            return self._decide(np.asarray(state, dtype=float), observation)
        current = flat_observation(self._bound_env())
        if current.shape != observation.shape or not np.allclose(current, observation):
            raise ValueError(
                "The model-based agent plans from the physics of its bound env, which does not "
                "show this observation; call agent.bind(env) with the env that produced it, or "
                "pass state=TransitionModel(env).get_state()."
            )
        return self.act_now()

    def policy(self, time_step) -> np.ndarray:
        """A dm_control policy: ``time_step`` -> action (a row of ``task.actions``)."""
        if time_step.first():
            self.begin_episode()
        return self.actions_[self.act(time_step.observation)]

    __call__ = policy

    def _bound_env(self) -> control.Environment:
        self._check_fitted()
        if self._env is None:
            raise ValueError("The agent is bound to no env; call agent.bind(env) first.")
        return dm_environment(self._env)
