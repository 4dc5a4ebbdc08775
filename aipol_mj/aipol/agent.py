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
The ranker (``config.ranker``) and the planner (``config.planner``) are chosen by name from
``aipol_mj.ranking.RANKERS`` and ``aipol_mj.aipol.planners.PLANNERS``.

The model-based agent plans from the physics of the env it is bound to (the env it was
fitted on, or ``agent.bind(env)``), so it must act in that env; the model-free agent needs
only observations.
"""

from __future__ import annotations

import contextlib
import numbers
import os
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
    cd_ranks,
    cds_from_arrays,
    cds_to_arrays,
    check_spread,
    counter_demonstrations,
    observation_symmetries,
    observation_symmetry,
)
from aipol_mj.aipol.feature_maps import MappedScorer, feature_map, ranker_kernel
from aipol_mj.aipol.features import StateFeatures
from aipol_mj.aipol.near_goal import NearGoalSwitch, near_goal_region, near_goal_threshold
from aipol_mj.aipol.planners import Planner, build_planner, noise_horizon
from aipol_mj.aipol.policies import QGreedyPolicy, noise_draws
from aipol_mj.aipol.pseudo_q import (
    action_features,
    mirror_constraints,
    q_constraints,
    q_rows,
    triplets,
)
from aipol_mj.aipol.traces import random_trajectories
from aipol_mj.model import TransitionModel, model_for
from aipol_mj.ranking import MeanScorer, Ranker, Scorer, ranker_class
from aipol_mj.suite import protocol
from aipol_mj.suite.common import flatten_observation
from aipol_mj.suite.environment import (
    dm_environment,
    flat_observation,
    n_sub_steps,
    task_actions,
)
from aipol_mj.validation import validate_choice

#: Fitted arrays saved as they are: file name -> attribute (None where absent).
_ARRAYS = {"actions": "actions_", "action_features": "action_features_", "noise": "noise_",
           "u_scales": "u_scales_"}
_NEAR = "near_goal/"  # prefix of the near-goal agent's arrays in the file


def _u_ranker_names(count: int) -> list[str]:
    """The file's names of U's rankers (``u_ensemble`` of them): 'u', then 'u_1', ..."""
    return ["u"] + [f"u_{k}" for k in range(1, count)]


def _check_before_work(config: AIPoLConfig, env: control.Environment, seed: Any) -> int:
    """The seed as an int, once the seed, the task protocol and the memory needed are fine."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}.")
    protocol.check_task(env.task)
    near = config.near_goal_config()
    if config.cd_mirror or (config.model_free and config.q_mirror) or (
        near is not None and near.cd_mirror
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


class RandomTies:
    """``value`` plus a uniform jitter in [0, 1e-9): tied scores ordered at random."""

    def __init__(self, value, seed: int = 0) -> None:
        self.value = value
        self.rng = np.random.default_rng(seed)

    def __call__(self, rows: np.ndarray) -> np.ndarray:
        scores = np.asarray(self.value(rows), dtype=float)
        return scores + 1e-9 * self.rng.random(scores.shape)


class AIPoL:
    """An AIPoL agent, model-based (pi_U) or model-free (pi_Q, ``config.model_free``).

    Args:
      config: Hyper-parameters; `AIPoLConfig.for_domain` gives a suite domain's.

    Attributes after `fit`:
      u_: The ranker of the pseudo-value U (``config.ranker``), on `features_`: the first of
        `u_members_`, the ``config.u_ensemble`` rankers whose mean is U.
      q_: The ranker of the pseudo Q-value (model-free only), on (state, action) rows.
      features_: The observation-to-feature map (`StateFeatures`).
      counter_demonstrations_: The CDs U was fitted on.
      q_constraints_available_: Constraints that passed Eq. 12-13 (model-free only).
      fit_seconds_: Wall time of each stage of `fit`.
      near_goal_: The near-goal agent (``config.near_goal``, `aipol_mj.aipol.near_goal`), or
        None.
    """

    def __init__(self, config: AIPoLConfig | None = None) -> None:
        self.config = config if config is not None else AIPoLConfig()
        self._env: control.Environment | None = None
        self._model: TransitionModel | None = None
        self._planner: Planner | None = None
        self._switch: NearGoalSwitch | None = None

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
            # The CDs may run in a damped copy of the physics (issue 16); pi_U plans in env's.
            self.counter_demonstrations_ = counter_demonstrations(
                dissipation.cd_environment(env, cfg), cfg.n_cds * cfg.u_ensemble, cfg.cd_length,
                cfg.cd_start, cfg.cd_controller, seed=cd_seed,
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
            self.noise_ = noise_draws(env, cfg.noise_samples, noise_horizon(cfg), noise_seed)
        self.near_goal_ = None
        if cfg.near_goal is not None:
            with self._timed("near_goal"):
                self.near_goal_ = AIPoL(cfg.near_goal_config()).fit(env, seed=near_seed)
        self.fit_seconds_["total"] = time.perf_counter() - started

        self.task_signature_ = persistence.task_signature(env)
        self._build_policy(env.task)
        self.bind(env)
        return self

    @contextlib.contextmanager
    def _timed(self, stage: str) -> Iterator[None]:
        started = time.perf_counter()
        yield
        self.fit_seconds_[stage] = time.perf_counter() - started

    def _ranker(self, part: str, seed: int) -> Ranker:
        """An unfitted ranker of U (``part`` 'u') or Q ('q') with the config's parameters."""
        cfg = self.config
        return ranker_class(cfg.ranker)(
            C=getattr(cfg, f"{part}_C"), gamma=getattr(cfg, f"{part}_gamma"),
            kernel=ranker_kernel(getattr(cfg, f"{part}_features")), random_state=seed,
        )

    def _mapped(self, part: str, rows: np.ndarray) -> np.ndarray:
        mapping = feature_map(getattr(self.config, f"{part}_features"), rows.shape[1])
        return rows if mapping is None else mapping(rows)

    def _fit_u(self, env: control.Environment, u_seed: int) -> None:
        """U by the ranker on the CD states, ranked by Eq. 3 (Alg. 1; Eq. 4); with
        ``u_ensemble`` > 1, one ranker per ``n_cds`` CDs."""
        cfg = self.config
        members = self._member_cds(env)
        self.features_ = StateFeatures.for_task(
            env.task, np.concatenate([np.concatenate(cds) for cds in members]), cfg.feature_units
        )
        # The first ranker keeps the seed of the one ranker of u_ensemble=1.
        seeds = [u_seed] + [int(s) for s in np.random.SeedSequence(u_seed).generate_state(
            len(members) - 1)]
        self.u_members_, scales = [], []
        for demonstrations, seed in zip(members, seeds, strict=True):
            check_spread(demonstrations, self.features_)
            ranks, groups = cd_ranks(demonstrations, cfg.cd_ranking)
            rows = self._mapped("u", self.features_(np.concatenate(demonstrations)))
            ranker = self._ranker("u", seed).fit(rows, ranks, groups)
            self.u_members_.append(ranker)
            if len(members) > 1:  # one ranker's scores need no common unit
                scales.append(float(np.std(ranker.scorer()(rows))) or 1.0)
        self.u_ = self.u_members_[0]
        self.u_scales_ = np.array(scales) if scales else None

    def _member_cds(self, env: control.Environment) -> list[list[np.ndarray]]:
        """The CD observations of each of U's rankers, each CD mirrored after them with
        ``cd_mirror`` (the task's state symmetry)."""
        cfg = self.config
        observations = [cd.observations for cd in self.counter_demonstrations_]
        mirrors = observation_symmetries(env.task) if cfg.cd_mirror else ()
        members = []
        for first in range(0, len(observations), cfg.n_cds):
            demonstrations = observations[first:first + cfg.n_cds]
            demonstrations = demonstrations + [cd * signs for signs in mirrors
                                               for cd in demonstrations]
            members.append(demonstrations)
        return members

    def _fit_q(self, env: control.Environment, trace_seed: int, q_seed: int) -> None:
        """Q from random-controller traces: Eq. 9-13 constraints, then the ranker (Alg. 2)."""
        cfg = self.config
        try:
            model = model_for(env)
        except ValueError:  # a task without the suite's model surface: step the env itself
            model = None
        # With q_tail, each trace is q_horizon random actions then q_tail neutral ones, and
        # Eq. 13 reads U at its end.
        period = cfg.q_horizon + cfg.q_tail
        episodes = random_trajectories(
            env, cfg.q_transitions, cfg.q_episode_length, cfg.q_start, trace_seed, model,
            decide=cfg.q_horizon, coast=cfg.q_tail,
        )
        if model is not None:
            model.close()
        traces = triplets(episodes, period, env.task, stride=period if cfg.q_tail else 1)
        constraints = q_constraints(
            traces, self._value("u"), self.features_, cfg.eta, cfg.q_constraints,
            np.random.default_rng(q_seed),
        )
        if not len(constraints.pairs):
            raise ValueError(
                f"No Q constraint passed Eq. 12-13 among {len(traces.actions)} traces; raise "
                f"eta (now {cfg.eta}) or q_transitions (now {cfg.q_transitions})."
            )
        if cfg.q_mirror:
            signs = observation_symmetry(env.task)
            constraints = mirror_constraints(constraints, signs, self.actions_)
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
        self.q_ = self._ranker("q", q_seed).fit_pairs(self._mapped("q", rows), constraints.pairs)

    def _value(self, part: str) -> Scorer:
        """U (``part`` 'u', on state rows) or Q ('q', on (state, action) rows): the fitted
        ranker's scorer after the config's feature map; U with ``u_ensemble`` > 1 is the mean
        of its rankers, each in units of its scores' spread on its own CD states."""
        dim = self.features_.dim + (self.action_features_.shape[1] if part == "q" else 0)
        mapping = feature_map(getattr(self.config, f"{part}_features"), dim)
        if part == "u" and len(self.u_members_) > 1:
            scorer = MeanScorer([ranker.scorer() for ranker in self.u_members_], self.u_scales_)
        else:
            scorer = getattr(self, f"{part}_").scorer()
        return scorer if mapping is None else MappedScorer(mapping, scorer)

    def _build_policy(self, task) -> None:
        """The scorers the agent acts on, from its fitted rankers and CDs (``task``: the task
        they were fitted on, for its mirror symmetry)."""
        self._u_scorer = self._value("u")
        self._pseudo_value = None  # set_pseudo_value's replacement of U, if any
        if self.config.u_unknown:
            # The CD feature rows come from the CDs themselves, so a loaded agent rebuilds it.
            self._u_scorer = dissipation.KnownRegionScorer(
                self._u_scorer, self.features_(self._known_observations(task)),
                self.config.u_unknown,
            )
        self._fitted_u_scorer = self._u_scorer
        if self.config.model_free:
            self._q_policy = QGreedyPolicy(self._value("q"), self.features_, self.action_features_)
        if getattr(self, "near_goal_", None) is not None:  # built already (fit, load)
            self._set_near_region()

    def _known_observations(self, task) -> np.ndarray:
        """The CD states U was fitted on: with ``cd_mirror``, their mirror images too (U is
        as known at a state's mirror as at the state)."""
        observations = [cd.observations for cd in self.counter_demonstrations_]
        mirrors = observation_symmetries(task) if self.config.cd_mirror else ()
        return np.concatenate(observations + [o * signs for signs in mirrors
                                              for o in observations])

    def _set_near_region(self) -> None:
        """Where the near-goal agent acts: its U (the one it plans on) at least the threshold
        its CDs give."""
        near = self.near_goal_
        scorer, features = near._u_scorer, near.features_

        def value(observations):
            return scorer(features(observations))

        self._near_threshold = near_goal_threshold(
            value, near.counter_demonstrations_, self.config.near_goal_steps
        )
        self._near_region = near_goal_region(value, self._near_threshold)

    # Acting --------------------------------------------------------------------------------

    def bind(self, env: control.Environment) -> AIPoL:
        """Acts in ``env`` from now on (a dm_control env, or a gymnasium ``SuiteEnv``).

        The model-based policy plans through ``env``'s transition model, with the planner
        ``config.planner`` (`aipol_mj.aipol.planners`). Raises a ValueError if ``env`` is not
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
            near = getattr(self, "near_goal_", None)
            region = None if near is None else self._near_region
            self._planner = build_planner(
                self.config, self._model, self._u_scorer, self.features_, self.actions_,
                self.noise_, region,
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
        if getattr(self, "near_goal_", None) is not None:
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
        """``observations`` as a float array (..., obs_dim), or a ValueError naming the shape
        expected (and refusing NaN and infinities, which no scorer ranks)."""
        obs_dim = sum(size for _, size in self.task_signature_["observation_layout"])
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
        if not hasattr(self, "u_"):
            raise RuntimeError("This AIPoL agent is not fitted yet; call fit(env, seed) first.")

    # Persistence ---------------------------------------------------------------------------

    def _fitted_arrays(self) -> dict[str, np.ndarray]:
        """Every fitted array, by its name in the file: `_ARRAYS`, then the parts' own, then
        the near-goal agent's under ``near_goal/``."""
        arrays = {name: getattr(self, attribute) for name, attribute in _ARRAYS.items()}
        parts = {"feature": self.features_.to_arrays(),
                 "cd": cds_to_arrays(self.counter_demonstrations_)}
        arrays.update({f"{part}_{k}": v for part, named in parts.items() for k, v in named.items()})
        near = getattr(self, "near_goal_", None)
        if near is not None:
            arrays.update({_NEAR + k: v for k, v in near._fitted_arrays().items()})
        return {name: value for name, value in arrays.items() if value is not None}

    def _rankers(self) -> dict[str, Ranker]:
        """The fitted rankers by their name in the file (the near-goal agent's U: 'near_u')."""
        rankers = dict(zip(_u_ranker_names(len(self.u_members_)), self.u_members_, strict=True))
        if hasattr(self, "q_"):
            rankers["q"] = self.q_
        if getattr(self, "near_goal_", None) is not None:
            # Every ranker of the near-goal agent's U ('near_u', 'near_u_1', ...).
            rankers.update({f"near_{name}": ranker
                            for name, ranker in self.near_goal_._rankers().items()})
        return rankers

    def save(self, path: str | Path) -> Path:
        """Writes the fitted agent to an ``.npz`` file (no pickles); returns its path.

        Refuses (a ValueError) an agent acting on a U given to `set_pseudo_value`: the file
        holds what `fit` learned, so it would reload as another agent.
        """
        self._check_fitted()
        if getattr(self, "_pseudo_value", None) is not None:
            raise ValueError(
                "This agent acts on a U given to set_pseudo_value, which an agent file cannot "
                "hold (it keeps the fitted U); call set_pseudo_value(None) to save the fitted "
                "agent."
            )
        metadata = {
            "config": self.config.to_dict(),
            "task": self.task_signature_,
            "fit_seconds": self.fit_seconds_,
            "q_constraints_available": getattr(self, "q_constraints_available_", None),
        }
        return persistence.write(path, metadata, self._fitted_arrays(), self._rankers())

    @classmethod
    def _restore(
        cls, path, config: AIPoLConfig, task: dict, arrays: dict[str, np.ndarray], rankers: dict,
        prefix: str = "",
    ) -> AIPoL:
        """An agent of ``config`` from a file's arrays and rankers (not yet bound); ``prefix``:
        that of the rankers' names in the file (the near-goal agent's 'near_')."""
        agent = cls(config)
        agent.task_signature_ = task
        for name, attribute in _ARRAYS.items():
            setattr(agent, attribute, arrays.get(name))
        parts = {part: {k[len(part) + 1:]: v for k, v in arrays.items()
                        if k.startswith(f"{part}_")} for part in ("feature", "cd")}
        obs_dim = sum(size for _, size in task["observation_layout"])
        agent.features_ = persistence.checked(
            path, StateFeatures.from_arrays, parts["feature"], obs_dim,
            config.feature_units == "scaled",
        )
        agent.counter_demonstrations_ = persistence.checked(
            path, cds_from_arrays, parts["cd"], obs_dim
        )
        names = _u_ranker_names(config.u_ensemble)
        scales = agent.u_scales_
        if any(name not in rankers for name in names) or (config.u_ensemble > 1) != (
            scales is not None and scales.shape == (config.u_ensemble,)
        ):
            raise ValueError(f"{path} is an incomplete AIPoL agent file: u_ensemble="
                             f"{config.u_ensemble} needs the rankers "
                             f"{[prefix + name for name in names]} and, above 1, "
                             "the array 'u_scales' of that length.")
        agent.u_members_ = [rankers[name] for name in names]
        agent.u_ = agent.u_members_[0]
        if config.model_free:
            agent.q_ = rankers["q"]
        return agent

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
        agent = cls._restore(path, config, metadata["task"], arrays, rankers)
        agent.fit_seconds_ = metadata["fit_seconds"]
        if metadata["q_constraints_available"] is not None:
            agent.q_constraints_available_ = int(metadata["q_constraints_available"])
        agent.near_goal_ = None
        if config.near_goal is not None:
            if "near_u" not in rankers:
                raise ValueError(f"{path} is an incomplete AIPoL agent file: a near-goal config "
                                 "without the ranker 'near_u'.")
            near_arrays = {k[len(_NEAR):]: v for k, v in arrays.items() if k.startswith(_NEAR)}
            near_rankers = {k[len("near_"):]: v for k, v in rankers.items()
                            if k.startswith("near_")}
            agent.near_goal_ = cls._restore(
                path, config.near_goal_config(), metadata["task"], near_arrays, near_rankers,
                prefix="near_",
            )
            agent.near_goal_.fit_seconds_ = {}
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
        if agent.near_goal_ is not None:
            agent.near_goal_._build_policy(env.task)
        agent._build_policy(env.task)
        return agent.bind(env)
