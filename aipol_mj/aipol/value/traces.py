"""Random-controller traces (s, a, s') of the model-free variant (paper Alg. 2, Sec. 3.3).

The traces are episodes of the random controller from the task's ``q_start``; with the env's
transition model they run in one batched rollout instead of step by step.
"""

from __future__ import annotations

import itertools

import numpy as np
from dm_control.rl import control

from aipol_mj.aipol.cd.counterdemo import CounterDemonstration, make_controller, run_controller
from aipol_mj.model import TransitionModel
from aipol_mj.suite import protocol
from aipol_mj.suite.environment import (
    check_start,
    flat_observation,
    neutral_action,
    seed_task,
    started_from,
    task_actions,
)


def trace_length(episode_length: int, n_transitions: int, period: int = 1) -> int:
    """The length of the episodes to collect: ``episode_length``, cut to the ``n_transitions``
    asked for (but holding one triplet of ``period`` steps), so that a huge ``episode_length``
    costs no more than the transitions asked for."""
    return min(episode_length, max(n_transitions, period) + 1)


def step_plan(steps: int, decide: int = 1, coast: int = 0, hold: int = 1,
              lead: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(source, coasting) of the first ``steps`` steps of the random controller's periods.

    A period is ``lead`` random steps, ``decide`` random actions each held ``hold`` steps,
    then ``coast`` neutral ones. ``source[t]`` is the step whose random draw step t takes
    (t itself, or the first step of its held option); ``coasting[t]`` marks the neutral ones.
    """
    t = np.arange(steps)
    phase = t % (lead + decide * hold + coast)
    inner = phase - lead
    held = (inner >= 0) & (inner < decide * hold)
    return t - np.where(held, inner % hold, 0), phase >= lead + decide * hold


def random_trajectories(
    env: control.Environment,
    n_transitions: int,
    episode_length: int,
    start: str,
    seed: int = 0,
    model: TransitionModel | None = None,
    decide: int = 1,
    coast: int = 0,
    hold: int = 1,
    lead: int = 0,
) -> list[CounterDemonstration]:
    """Random-controller episodes from ``start`` holding at least ``n_transitions`` transitions.

    These are the traces (s, a, s') of the model-free variant (paper Alg. 2). With ``model``
    (the env's `TransitionModel`) all episodes after their resets run in one batched rollout,
    which steps exactly as ``env.step`` (the task's noise drawn from its generator as well) but
    without Python in the loop; the episodes then keep observations only (``states`` None).
    With ``coast`` > 0 the controller repeats ``decide`` random actions, then ``coast``
    neutral ones (the model-free form of a look-ahead tail); with ``hold`` > 1 each of those
    random actions is held ``hold`` steps, and ``lead`` > 0 random single steps come first in
    each period (`step_plan`).
    """
    actions = task_actions(env)
    rng = np.random.default_rng(seed)
    seed_task(env, int(rng.integers(2**31)))
    period = lead + decide * hold + coast
    neutral = neutral_action(actions) if coast else -1
    source, coasting = step_plan(period, decide, coast, hold, lead)
    if model is None:
        random_action = make_controller("random", actions, rng)
        episodes, collected = [], 0
        while collected < n_transitions:
            steps, drawn = itertools.count(), [neutral]

            def choose(steps=steps, drawn=drawn):
                phase = next(steps) % period
                if coasting[phase]:
                    return neutral
                if source[phase] == phase:
                    drawn[0] = random_action()
                return drawn[0]

            length = trace_length(episode_length, n_transitions, period)
            episode = run_controller(env, start, choose, length)
            episodes.append(episode)
            collected += len(episode) - 1
        return episodes

    check_start(env, start)
    episodes, collected = [], 0
    while collected < n_transitions:
        length = trace_length(episode_length, n_transitions, period)
        count = -(-(n_transitions - collected) // (length - 1))
        episodes.extend(
            _batched_random_episodes(env, model, start, count, length, rng, neutral,
                                     (decide, coast, hold, lead))
        )
        collected = sum(len(episode) - 1 for episode in episodes)
    return episodes


def _batched_random_episodes(
    env: control.Environment,
    model: TransitionModel,
    start: str,
    count: int,
    length: int,
    rng: np.random.Generator,
    neutral: int = -1,
    plan: tuple[int, int, int, int] = (1, 0, 1, 0),
) -> list[CounterDemonstration]:
    task = env.task
    starts, first = [], []
    with started_from(env, start):
        for _ in range(count):
            env.reset()
            starts.append(model.get_state())
            first.append(flat_observation(env))
    taken = rng.integers(len(task_actions(env)), size=(count, length - 1))
    source, coasting = step_plan(length - 1, *plan)  # plan: (decide, coast, hold, lead)
    taken = taken[:, source]
    taken[:, coasting] = neutral
    noisy = protocol.noise_dim(task)
    noise = np.asarray(task.sample_noise(taken.shape), dtype=float) if noisy else None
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
