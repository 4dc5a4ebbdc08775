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
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from dm_control.rl import control
from threadpoolctl import threadpool_limits

from aipol_mj.aipol import persistence
from aipol_mj.aipol.acting import Acting
from aipol_mj.aipol.cd import stage as cd_stage
from aipol_mj.aipol.cd.counterdemo import observation_symmetries
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.aipol.memory import check_env_sizes
from aipol_mj.aipol.planning.greedy import noise_draws
from aipol_mj.aipol.value import q as q_stage
from aipol_mj.aipol.value import u as u_stage
from aipol_mj.aipol.value.features import StateFeatures
from aipol_mj.aipol.value.pseudo_q import action_features
from aipol_mj.suite import protocol
from aipol_mj.suite.environment import dm_environment, task_actions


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
    check_env_sizes(config, env)
    return int(seed)


class AIPoL(Acting):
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
        return persistence.save_agent(self, path)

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
        return persistence.load_agent(cls, path, env, task_kwargs)
