"""The AIPoL agent: Anti Imitation-based Policy Learning (Sebag et al., ECML-PKDD 2016).

From counter-demonstrations (CDs: the task started in its good state and left to a trivial
controller, so that it drifts away) a RankSVM learns a pseudo-value U ranking earlier CD
states above later ones (Eq. 3-4). With the known transition model the policy is greedy on
U through the model (pi_U, Eq. 5-6, with look-ahead); without it, random-controller traces
and U give ranking constraints on state-action pairs, a second RankSVM learns a pseudo
Q-value, and the policy is greedy on Q (pi_Q, Alg. 2)::

    from aipol_mj import suite
    from aipol_mj.aipol import AIPoL

    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    agent = AIPoL.for_domain("mountain_car").fit(env, seed=0)
    time_step = env.reset()
    while not time_step.last():
        time_step = env.step(agent.policy(time_step))

``agent.policy`` is a dm_control policy (``dm_control.viewer.launch(env, agent.policy)``),
``agent.act(observation)`` returns an action index for gymnasium loops, and
``agent.save(path)`` / ``AIPoL.load(path)`` keep a fitted agent in an ``.npz`` file.
The ranker (``config.u.ranker``) and the planner (``config.planner``) are chosen by name from
``aipol_mj.ranking.RANKERS`` and ``aipol_mj.aipol.planning.registry.PLANNERS``; the CDs
by their generator's, ``aipol_mj.aipol.cd.generators.CD_GENERATORS``.

The model-based agent plans from the physics of the env it is bound to (the env it was
fitted on, or ``agent.bind(env)``), so it must act in that env; the model-free agent needs
only observations.
"""

from __future__ import annotations

import contextlib
import numbers
import os
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from dm_control.rl import control
from threadpoolctl import threadpool_limits

from aipol_mj.aipol import persistence
from aipol_mj.aipol.cd import stage as cd_stage
from aipol_mj.aipol.cd.counterdemo import observation_symmetries
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.aipol.planning.greedy import noise_draws
from aipol_mj.aipol.planning.near_goal import NearGoalSwitch, near_goal_region, near_goal_threshold
from aipol_mj.aipol.planning.registry import Planner, build_planner
from aipol_mj.aipol.value import q as q_stage
from aipol_mj.aipol.value import u as u_stage
from aipol_mj.aipol.value.features import StateFeatures
from aipol_mj.aipol.value.pseudo_q import action_features, q_rows
from aipol_mj.model import TransitionModel, model_for
from aipol_mj.ranking import Scorer
from aipol_mj.suite import protocol
from aipol_mj.suite.common import flatten_observation
from aipol_mj.suite.environment import dm_environment, flat_observation, n_sub_steps, task_actions
from aipol_mj.validation import validate_choice


def _check_before_work(config: AIPoLConfig, env: control.Environment, seed: Any) -> int:
    """The seed as an int, once the seed, the task protocol and the memory needed are fine."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}.")
    protocol.check_task(env.task)
    near = config.near_goal_config()
    if config.cd.mirror or (config.model_free and config.q.mirror) or (
        near is not None and near.cd.mirror
    ):
        observation_symmetries(env.task)  # before the CDs: a ValueError naming the fix
    _check_sizes(config, env)
    return int(seed)


def _check_sizes(config: AIPoLConfig, env: control.Environment) -> None:
    """A ValueError naming the fields whose arrays would not fit in memory on ``env``'s task."""
    config.check_task_sizes(
        len(flat_observation(env)), len(env.task.actions), protocol.noise_dim(env.task),
        memory=_memory_limit(), sub_steps=n_sub_steps(env),
    )


def _memory_limit() -> int:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not POSIX: assume 64 GiB
        return 64 << 30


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


class AIPoL:
    """An AIPoL agent, model-based (pi_U) or model-free (pi_Q, ``config.q``): the pipeline
    cd -> u -> (q | plan), then acting. Each stage's work is its package's.

    Args:
      config: Hyper-parameters; `AIPoLConfig.for_domain` gives a suite domain's.

    Attributes after `fit`:
      u_: The first of `u_members_`, the ``config.u.ensemble`` rankers whose mean is U.
      q_: The ranker of the pseudo Q-value (model-free), or None.
      features_: The observation-to-feature map (`StateFeatures`).
      counter_demonstrations_: The CDs U was fitted on.
      q_constraints_available_: Constraints that passed Eq. 12-13 (model-free only).
      fit_seconds_: Wall time of each stage of `fit`.
      near_goal_: The near-goal agent (``config.near_goal``), or None: declared with the
        config, fitted, saved and loaded with this one.
    """

    def __init__(self, config: AIPoLConfig | None = None) -> None:
        self.config = config if config is not None else AIPoLConfig()
        near = self.config.near_goal_config()
        self.near_goal_: AIPoL | None = None if near is None else AIPoL(near)
        self.q_ = None
        self._env: control.Environment | None = None
        self._model: TransitionModel | None = None
        self._planner: Planner | None = None
        self._switch: NearGoalSwitch | None = None
        self._pseudo_value: Scorer | None = None  # set_pseudo_value's replacement of U
        self._fitted = False

    @classmethod
    def for_domain(cls, domain: str, model_free: bool = False, **overrides: Any) -> AIPoL:
        """An agent with ``AIPoLConfig.for_domain(domain, model_free=..., **overrides)``."""
        return cls(AIPoLConfig.for_domain(domain, model_free=model_free, **overrides))

    # Learning ------------------------------------------------------------------------------

    def fit(self, env: control.Environment, seed: int = 0) -> AIPoL:
        """Learns U (and Q if model-free) on ``env``; ``seed`` decides everything random.

        Generates the CDs, fits U on them (Alg. 1), and either binds the planner to
        ``env``'s transition model or, model-free, collects random-controller traces, builds
        Q's constraints and fits Q (Alg. 2). Resets ``env`` several times; returns self.
        Refuses, before any work, a task that lacks the task protocol
        (`aipol_mj.suite.protocol`), a bad seed, and a config whose memory is absurd.
        """
        env = dm_environment(env)
        seed = _check_before_work(self.config, env, seed)
        # The kernel matrices here are at most a few hundred rows: one BLAS thread is as fast
        # as several on an idle machine and many times faster on a busy one.
        with threadpool_limits(limits=1):
            return self._fit(env, seed)

    def _fit(self, env: control.Environment, seed: int) -> AIPoL:
        cfg = self.config
        # generate_state(6) begins with generate_state(5): the near-goal agent's seed is new,
        # the others are what they were before it, so earlier runs replay unchanged.
        cd_seed, u_seed, trace_seed, q_seed, noise_seed, near_seed = (
            int(s) for s in np.random.SeedSequence(seed).generate_state(6)
        )
        self.fit_seconds_ = {}
        started = time.perf_counter()
        self.actions_ = task_actions(env)
        spec = env.action_spec()
        self.action_features_ = action_features(self.actions_, spec.minimum, spec.maximum)
        with self._timed("counter_demonstrations"):
            self.counter_demonstrations_ = cd_stage.generate(
                env, cfg.cd, cfg.cd.n_cds * cfg.u.ensemble, cd_seed)
        with self._timed("u"):
            members = cd_stage.members(self.counter_demonstrations_, cfg.cd, env.task)
            self.features_ = StateFeatures.for_task(
                env.task, np.concatenate([np.concatenate(cds) for cds in members]), cfg.u.units)
            self.u_members_, self.u_scales_ = u_stage.fit_u(
                members, self.features_, cfg.cd.ranking, cfg.u, u_seed)
            self.u_ = self.u_members_[0]
        self.noise_ = None
        if cfg.model_free:
            with self._timed("q"):
                self.q_, self.q_constraints_available_ = q_stage.fit_q(
                    env, cfg.q, self._fitted_u(), self.features_, self.actions_,
                    self.action_features_, trace_seed, q_seed)
        else:
            self.noise_ = noise_draws(env, cfg.planner.noise_samples, cfg.planner.horizon(),
                                      noise_seed)
        if self.near_goal_ is not None:
            with self._timed("near_goal"):
                self.near_goal_.fit(env, seed=near_seed)
        self.fit_seconds_["total"] = time.perf_counter() - started
        self.task_signature_ = persistence.task_signature(env)
        self._fitted = True
        self._build_policy(env.task)
        return self.bind(env)

    @contextlib.contextmanager
    def _timed(self, stage: str) -> Iterator[None]:
        started = time.perf_counter()
        yield
        self.fit_seconds_[stage] = time.perf_counter() - started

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
            dim = self.features_.dim + self.action_features_.shape[1]
            self._q_policy = q_stage.QGreedyPolicy(
                q_stage.q_value(cfg.q, dim, self.q_), self.features_, self.action_features_)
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

    # Acting --------------------------------------------------------------------------------

    def bind(self, env: control.Environment) -> AIPoL:
        """Acts in ``env`` from now on (a dm_control env, or a gymnasium ``SuiteEnv``).

        The model-based policy plans through ``env``'s transition model, with the planner
        ``config.planner`` (`aipol_mj.aipol.planning.registry`). Raises a ValueError if ``env`` is not
        the task the agent was fitted for.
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
    ) -> AIPoL:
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
        """Q(s, a) of flat observations (..., obs_dim) for every action: (..., n_actions).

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
        rows = q_rows(
            self.features_,
            np.repeat(flat, n_actions, axis=0),
            np.tile(np.arange(n_actions), len(flat)),
            self.action_features_,
        )
        scores = self._q_policy.q(rows)
        return scores.reshape(observations.shape[:-1] + (n_actions,))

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
        return self.actions_[self.act(time_step.observation)]

    __call__ = policy

    def _bound_env(self) -> control.Environment:
        self._check_fitted()
        if self._env is None:
            raise ValueError("The agent is bound to no env; call agent.bind(env) first.")
        return dm_environment(self._env)

    def _check_fitted(self) -> None:
        if not self._fitted:
            raise RuntimeError("This AIPoL agent is not fitted yet; call fit(env, seed) first.")

    # Persistence (the file layout: aipol_mj.aipol.persistence) -----------------------------

    def save(self, path: str | Path) -> Path:
        """Writes the fitted agent to an ``.npz`` file (no pickles); returns its path.

        Refuses (a ValueError) an agent acting on a U given to `set_pseudo_value`: the file
        holds what `fit` learned, so it would reload as another agent.
        """
        self._check_fitted()
        if self._pseudo_value is not None:
            raise ValueError(
                "This agent acts on a U given to set_pseudo_value, which an agent file cannot "
                "hold (it keeps the fitted U); call set_pseudo_value(None) to save the fitted "
                "agent."
            )
        metadata = {
            "config": self.config.to_dict(),
            "task": self.task_signature_,
            "fit_seconds": self.fit_seconds_,
            "q_constraints_available": vars(self).get("q_constraints_available_"),
        }
        return persistence.write(path, metadata, persistence.agent_arrays(self),
                                 persistence.agent_rankers(self))

    @classmethod
    def load(
        cls,
        path: str | Path,
        env: control.Environment | None = None,
        task_kwargs: Mapping[str, Any] | None = None,
    ) -> AIPoL:
        """Reads an agent written by `save`, and binds it to ``env``.

        Without ``env``, the file's suite task is built with ``aipol_mj.suite.load`` and the
        task arguments the agent was fitted with (friction, speed, action set, time limit,
        start; a file written before they were recorded: the defaults), updated by
        ``task_kwargs`` (``random``, or an episode setting such as ``start``). Raises a
        ValueError for a file that is not a readable AIPoL file (truncated, altered,
        inconsistent), or that was made for another task than ``env``'s (its class, or a
        task argument such as the friction: the message names the file's value and the
        env's).
        """
        if env is not None and task_kwargs is not None:
            raise ValueError("Give AIPoL.load an env or the task_kwargs to build one, not both.")
        metadata, arrays, rankers = persistence.read(path)
        config = persistence.checked(path, AIPoLConfig.from_saved, metadata["config"])
        agent = persistence.restore(cls(config), path, metadata["task"], arrays, rankers)
        agent.fit_seconds_ = metadata["fit_seconds"]
        if metadata["q_constraints_available"] is not None:
            agent.q_constraints_available_ = int(metadata["q_constraints_available"])
        if env is None:
            env = persistence.load_env(agent.task_signature_, path, dict(task_kwargs or {}))
        env = dm_environment(env)
        # The env's task first: the policy reads its symmetry (cd_mirror).
        protocol.check_task(env.task)
        persistence.check_compatible(agent.task_signature_, persistence.task_signature(env), path)
        # A file written before the planner's arrays were estimated: refused here, not mid-act.
        try:
            _check_sizes(config, env)
        except ValueError as error:
            raise ValueError(f"{path} holds an agent this machine cannot run: {error}") from None
        agent._fitted = True
        if agent.near_goal_ is not None:
            agent.near_goal_._fitted = True
        agent._build_policy(env.task)
        return agent.bind(env)
