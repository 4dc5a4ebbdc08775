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

The model-based agent plans from the physics of the env it is bound to (the env it was
fitted on, or ``agent.bind(env)``), so it must act in that env; the model-free agent needs
only observations.
"""

from __future__ import annotations

import contextlib
import time
import warnings
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from dm_control.rl import control
from threadpoolctl import threadpool_limits

from aipol_mj.aipol import dissipation, persistence
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.aipol.counterdemo import (
    CounterDemonstration,
    cd_ranks,
    counter_demonstrations,
    observation_symmetry,
)
from aipol_mj.aipol.feature_maps import MappedScorer, feature_map, ranker_kernel
from aipol_mj.aipol.features import StateFeatures
from aipol_mj.aipol.policies import QGreedyPolicy, ValueGreedyPolicy, noise_draws
from aipol_mj.aipol.pseudo_q import action_features, q_constraints, q_rows, triplets
from aipol_mj.aipol.sampling import SamplingPolicy
from aipol_mj.aipol.traces import random_trajectories
from aipol_mj.model import TransitionModel, model_for
from aipol_mj.ranking import KernelScorer, RankSVM
from aipol_mj.suite.common import flatten_observation
from aipol_mj.suite.environment import flat_observation, neutral_action, task_actions


class AIPoL:
    """An AIPoL agent, model-based (pi_U) or model-free (pi_Q, ``config.model_free``).

    Args:
      config: Hyper-parameters; `AIPoLConfig.for_domain` gives a suite domain's.

    Attributes after `fit`:
      u_: The RankSVM of the pseudo-value U, on `features_`.
      q_: The RankSVM of the pseudo Q-value (model-free only), on (state, action) rows.
      features_: The observation-to-feature map (`StateFeatures`).
      counter_demonstrations_: The CDs U was fitted on.
      q_constraints_available_: Constraints that passed Eq. 12-13 (model-free only).
      fit_seconds_: Wall time of each stage of `fit`.
    """

    def __init__(self, config: AIPoLConfig | None = None) -> None:
        self.config = config if config is not None else AIPoLConfig()
        self._env: control.Environment | None = None
        self._model: TransitionModel | None = None
        self._planner: ValueGreedyPolicy | None = None

    @classmethod
    def for_domain(cls, domain: str, model_free: bool = False, **overrides: Any) -> AIPoL:
        """An agent with ``AIPoLConfig.for_domain(domain, model_free=..., **overrides)``."""
        return cls(AIPoLConfig.for_domain(domain, model_free=model_free, **overrides))

    # Learning ------------------------------------------------------------------------------

    def fit(self, env: control.Environment, seed: int = 0) -> AIPoL:
        """Learns U (and Q if model-free) on ``env``; ``seed`` decides everything random.

        Generates the CDs, fits U on them (Alg. 1), and either binds the greedy policy to
        ``env``'s transition model or, model-free, collects random-controller traces, builds
        Q's constraints and fits Q (Alg. 2). Resets ``env`` several times; returns self.
        """
        # The kernel matrices here are at most a few hundred rows: one BLAS thread is as fast
        # as several on an idle machine and many times faster on a busy one.
        with threadpool_limits(limits=1):
            return self._fit(env, seed)

    def _fit(self, env: control.Environment, seed: int) -> AIPoL:
        cfg = self.config
        cd_seed, u_seed, trace_seed, q_seed, noise_seed = (
            int(s) for s in np.random.SeedSequence(seed).generate_state(5)
        )
        self.fit_seconds_ = {}
        started = time.perf_counter()
        self.actions_ = task_actions(env)
        spec = env.action_spec()
        self.action_features_ = action_features(self.actions_, spec.minimum, spec.maximum)

        with self._timed("counter_demonstrations"):
            self.counter_demonstrations_ = counter_demonstrations(
                dissipation.cd_environment(env, cfg), cfg.n_cds, cfg.cd_length, cfg.cd_start,
                cfg.cd_controller, seed=cd_seed,
            )
            if cfg.cd_cut:
                self.counter_demonstrations_ = dissipation.informative_parts(
                    env, self.counter_demonstrations_
                )
        with self._timed("u"):
            self._fit_u(env, u_seed)
        self.noise_ = None
        if cfg.model_free:
            with self._timed("q"):
                self._fit_q(env, trace_seed, q_seed)
        else:
            self.noise_ = noise_draws(
                env, cfg.noise_samples, cfg.lookahead * cfg.hold + cfg.tail, noise_seed
            )
        self.fit_seconds_["total"] = time.perf_counter() - started

        self.task_signature_ = persistence.task_signature(env)
        self._build_policy()
        self.bind(env)
        return self

    @contextlib.contextmanager
    def _timed(self, stage: str) -> Iterator[None]:
        started = time.perf_counter()
        yield
        self.fit_seconds_[stage] = time.perf_counter() - started

    def _fit_u(self, env: control.Environment, u_seed: int) -> None:
        """U by RankSVM on the CD states, ranked by Eq. 3 (Alg. 1; Eq. 4)."""
        cfg = self.config
        demonstrations = [cd.observations for cd in self.counter_demonstrations_]
        if cfg.cd_mirror:  # each CD again, mirrored by the task's symmetry
            signs = observation_symmetry(env.task)
            demonstrations += [observations * signs for observations in demonstrations]
        observations = np.concatenate(demonstrations)
        self.features_ = StateFeatures.for_task(env.task, observations, cfg.feature_units)
        ranks, groups = cd_ranks(demonstrations, cfg.cd_ranking)
        rows = self.features_(observations)
        mapping = feature_map(cfg.u_features, self.features_.dim)
        self.u_ = RankSVM(
            C=cfg.u_C, gamma=cfg.u_gamma, kernel=ranker_kernel(cfg.u_features),
            random_state=u_seed,
        ).fit(rows if mapping is None else mapping(rows), ranks, groups)

    def _fit_q(self, env: control.Environment, trace_seed: int, q_seed: int) -> None:
        """Q from random-controller traces: Eq. 9-13 constraints, then RankSVM (Alg. 2)."""
        cfg = self.config
        try:
            model = model_for(env)
        except ValueError:  # a task without the suite's model surface: step the env itself
            model = None
        # With a tail, each trace is q_horizon random actions then the tail's neutral ones,
        # and Eq. 13 reads U at its end.
        period = cfg.q_horizon + cfg.tail
        episodes = random_trajectories(
            env, cfg.q_transitions, cfg.q_episode_length, cfg.q_start, trace_seed, model,
            decide=cfg.q_horizon, coast=cfg.tail,
        )
        if model is not None:
            model.close()
        traces = triplets(episodes, period, env.task, stride=period if cfg.tail else 1)
        u = self._u_value()
        constraints = q_constraints(
            traces, u, self.features_, cfg.eta, cfg.q_constraints, np.random.default_rng(q_seed)
        )
        if not len(constraints.pairs):
            raise ValueError(
                f"No Q constraint passed Eq. 12-13 among {len(traces.actions)} traces; raise "
                f"eta (now {cfg.eta}) or q_transitions (now {cfg.q_transitions})."
            )
        self.q_constraints_available_ = constraints.available
        if constraints.available < cfg.q_constraints:
            warnings.warn(
                f"Only {constraints.available} of the {cfg.q_constraints} Q constraints asked "
                f"for passed Eq. 12-13; Q is fitted on those. Raise q_transitions (now "
                f"{cfg.q_transitions}) or eta (now {cfg.eta}) for more.",
                stacklevel=3,
            )
        rows = q_rows(
            self.features_, constraints.observations, constraints.actions, self.action_features_
        )
        mapping = feature_map(cfg.q_features, rows.shape[1])
        self.q_ = RankSVM(
            C=cfg.q_C, gamma=cfg.q_gamma, kernel=ranker_kernel(cfg.q_features),
            random_state=q_seed,
        ).fit_pairs(rows if mapping is None else mapping(rows), constraints.pairs)

    def _u_value(self):
        """U on feature rows: the fitted ranker after the config's feature map."""
        mapping = feature_map(self.config.u_features, self.features_.dim)
        scorer = KernelScorer(self.u_)
        return scorer if mapping is None else MappedScorer(mapping, scorer)

    def _q_value(self):
        """Q on (state, action) rows: the fitted ranker after the config's feature map."""
        dim = self.features_.dim + self.action_features_.shape[1]
        mapping = feature_map(self.config.q_features, dim)
        scorer = KernelScorer(self.q_)
        return scorer if mapping is None else MappedScorer(mapping, scorer)

    def _build_policy(self) -> None:
        self._u_scorer = self._u_value()
        if self.config.u_unknown:
            known = np.concatenate([cd.observations for cd in self.counter_demonstrations_])
            self._u_scorer = dissipation.KnownRegionScorer(
                self._u_scorer, self.features_(known), self.config.u_unknown
            )
        if self.config.model_free:
            self._q_policy = QGreedyPolicy(
                self._q_value(), self.features_, self.action_features_
            )

    # Acting --------------------------------------------------------------------------------

    def bind(self, env: control.Environment) -> AIPoL:
        """Acts in ``env`` from now on (a dm_control env, or a gymnasium ``SuiteEnv``).

        The model-based policy plans through ``env``'s transition model. Raises a
        ValueError if ``env`` is not the task the agent was fitted for.
        """
        self._check_fitted()
        env = getattr(env, "dm_env", env)
        persistence.check_compatible(self.task_signature_, persistence.task_signature(env))
        self._env = env
        if not self.config.model_free:
            if self._model is not None:
                self._model.close()
            self._model = model_for(env, nthread=1)
            cfg = self.config
            if cfg.planner == "sampling":
                self._planner = SamplingPolicy.from_config(
                    self._model, self._u_scorer, self.features_, cfg
                )
                return self
            self._planner = ValueGreedyPolicy(
                self._model,
                self._u_scorer,
                self.features_,
                cfg.lookahead,
                self.noise_,
                hold=cfg.hold,
                tail=cfg.tail,
                tail_action=neutral_action(self.actions_) if cfg.tail else None,
                tail_top=cfg.tail_top,
            )
        return self

    def set_pseudo_value(self, value) -> AIPoL:
        """Plans with ``value`` (feature rows (B, dim) -> (B,)) in place of the fitted U.

        For control experiments: a constant ``value`` leaves pi_U only the failure ranking of
        its look-ahead, so comparing with it shows what the learned U itself contributes.
        """
        self._check_fitted()
        if self.config.model_free:
            raise ValueError("A model-free agent acts by Q; set_pseudo_value is for pi_U.")
        self._u_scorer = value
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

    def pseudo_value(self, observations: np.ndarray) -> np.ndarray:
        """U of flat observations (..., obs_dim), shape (...)."""
        self._check_fitted()
        observations = np.asarray(observations, dtype=float)
        features = self.features_(observations.reshape(-1, observations.shape[-1]))
        return self._u_scorer(features).reshape(observations.shape[:-1])

    def q_value(self, observations: np.ndarray) -> np.ndarray:
        """Q(s, a) of flat observations (..., obs_dim) for every action: (..., n_actions)."""
        self._check_fitted()
        if not self.config.model_free:
            raise ValueError("A model-based agent has no Q; fit with config.model_free=True.")
        observations = np.asarray(observations, dtype=float)
        flat = observations.reshape(-1, observations.shape[-1])
        n_actions = len(self.actions_)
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
        return self._planner(self._model.get_state())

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
        observation = flatten_observation(observation)
        if self.config.model_free:
            return self._q_policy(observation)
        if state is not None:
            self._bound_env()
            return self._planner(np.asarray(state, dtype=float))
        current = flat_observation(self._bound_env())
        if current.shape != observation.shape or not np.allclose(current, observation):
            raise ValueError(
                "The model-based agent plans from the physics of its bound env, which does not "
                "show this observation; call agent.bind(env) with the env that produced it, or "
                "pass state=TransitionModel(env).get_state()."
            )
        return self._planner(self._model.get_state())

    def policy(self, time_step) -> np.ndarray:
        """A dm_control policy: ``time_step`` -> action (a row of ``task.actions``)."""
        return self.actions_[self.act(time_step.observation)]

    __call__ = policy

    def _bound_env(self) -> control.Environment:
        self._check_fitted()
        if self._env is None:
            raise ValueError("The agent is bound to no env; call agent.bind(env) first.")
        return self._env

    def _check_fitted(self) -> None:
        if not hasattr(self, "u_"):
            raise RuntimeError("This AIPoL agent is not fitted yet; call fit(env, seed) first.")

    # Persistence ---------------------------------------------------------------------------

    def save(self, path: str | Path) -> Path:
        """Writes the fitted agent to an ``.npz`` file (no pickles); returns its path."""
        self._check_fitted()
        arrays = {
            "actions": self.actions_,
            "action_features": self.action_features_,
            "feature_columns": self.features_.columns,
            "feature_low": self.features_.low,
            "feature_high": self.features_.high,
            "feature_angles": self.features_.angles,
            "cd_observations": np.concatenate(
                [cd.observations for cd in self.counter_demonstrations_]
            ),
            "cd_lengths": np.array([len(cd) for cd in self.counter_demonstrations_]),
        }
        if self.noise_ is not None:
            arrays["noise"] = self.noise_
        rankers = {"u": self.u_}
        if self.config.model_free:
            rankers["q"] = self.q_
        metadata = {
            "config": self.config.to_dict(),
            "task": self.task_signature_,
            "fit_seconds": self.fit_seconds_,
            "q_constraints_available": getattr(self, "q_constraints_available_", None),
        }
        return persistence.write(path, metadata, arrays, rankers)

    @classmethod
    def load(cls, path: str | Path, env: control.Environment | None = None) -> AIPoL:
        """Reads an agent written by `save`, and binds it to ``env``.

        Without ``env``, a suite task's env is built with ``aipol_mj.suite.load`` (default
        task arguments). Raises a ValueError for a file that is not a readable AIPoL file
        (truncated, altered) or that was made for another task than ``env``'s.
        """
        metadata, arrays, rankers = persistence.read(path)
        agent = cls(AIPoLConfig.from_dict(metadata["config"]))
        agent.task_signature_ = metadata["task"]
        agent.fit_seconds_ = metadata["fit_seconds"]
        if metadata["q_constraints_available"] is not None:
            agent.q_constraints_available_ = int(metadata["q_constraints_available"])
        agent.actions_ = arrays["actions"]
        agent.action_features_ = arrays["action_features"]
        agent.features_ = StateFeatures(
            arrays["feature_columns"],
            arrays["feature_low"],
            arrays["feature_high"],
            arrays.get("feature_angles"),
            scaled=agent.config.feature_units == "scaled",
        )
        agent.noise_ = arrays.get("noise")
        lengths = arrays["cd_lengths"]
        agent.counter_demonstrations_ = [
            CounterDemonstration(obs, np.empty((len(obs), 0)), np.empty(0, np.intp), False)
            for obs in np.split(arrays["cd_observations"], np.cumsum(lengths)[:-1])
        ]
        agent.u_ = rankers["u"]
        if agent.config.model_free:
            agent.q_ = rankers["q"]
        agent._build_policy()
        if env is None:
            env = persistence.load_env(agent.task_signature_, path)
        return agent.bind(env)


