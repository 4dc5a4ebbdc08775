"""The ranking constraints of the pseudo Q-value (paper Sec. 3.3, Alg. 2).

From random-controller traces (s, a, s'), the state-action pair (s_i, a_i) should rank above
(s_j, a_j) when U(s'_i) > U(s'_j) (Def. 5), a constraint kept only between nearby states
(Eq. 12) whose own action brought the larger improvement of U (Eq. 13).

Eq. 13 as printed reads U(s_1) - U(s'_1) > U(s_2) - U(s'_2), a larger *decrease*; the sentence
that introduces it asks for "a higher value improvement", and the bicycle's form in Sec. 4.3
is U(s''_1) - U(s_1) > U(s''_2) - U(s_2). This module implements that stated meaning:
U(s'_1) - U(s_1) > U(s'_2) - U(s_2).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from aipol_mj.aipol.cd.counterdemo import CounterDemonstration
from aipol_mj.aipol.value.features import StateFeatures
from aipol_mj.ranking.protocol import Scorer
from aipol_mj.suite import protocol


class Triplets(NamedTuple):
    """Traces (s, a, s^(h)): ``h`` = 1 gives (s, a, s'), ``h`` = 2 gives (s, a, s'')."""

    observations: np.ndarray  # (m, obs_dim) s
    actions: np.ndarray  # (m,) the action index taken in s; (m, k) a sequence of k
    next_observations: np.ndarray  # (m, obs_dim) the state h steps later (or the last one)
    next_goal: np.ndarray  # (m,) whether the episode reached its goal by then
    next_failed: np.ndarray  # (m,) whether it failed by then


def triplets(
    episodes: list[CounterDemonstration], horizon: int = 1, task=None, stride: int = 1,
    sequence: int = 1, spacing: int = 1, memory: int = 0,
) -> Triplets:
    """Every (s_t, a_t, s_{t+horizon}) of the episodes, for t a multiple of ``stride``.

    In an episode that terminated, the states less than ``horizon`` steps before its end
    pair with the terminal state. ``task`` (its ``goal_reached``, if any, and ``failed``)
    marks the terminal ones. With ``sequence`` k > 1 the action is the sequence
    (a_t, a_{t+spacing}, ..., a_{t+(k-1) spacing}), (m, k); where the episode ended before
    one of them, its last action stands in (the fall came before it mattered). With
    ``memory`` m > 0, t runs from m, and the m actions before t come first in each row,
    (a_{t-m}, ..., a_{t-1}, then the sequence).
    """
    observations, actions, later, goal, failed = [], [], [], [], []
    for episode in episodes:
        last = len(episode) - 1
        count = last if episode.terminated else last - horizon + 1
        if count <= 0:
            continue
        now = np.arange(memory, count, stride)
        if not len(now):
            continue
        ahead = np.minimum(now + horizon, last)
        observations.append(episode.observations[now])
        if sequence == 1 and not memory:
            actions.append(episode.actions[now])
        else:
            steps = np.concatenate([np.arange(-memory, 0), spacing * np.arange(sequence)])
            steps = np.minimum(now[:, None] + steps, len(episode.actions) - 1)
            actions.append(episode.actions[steps])
        next_obs = episode.observations[ahead]
        later.append(next_obs)
        nothing = np.zeros(len(now), dtype=bool)
        if task is not None and episode.terminated:
            goal.append(protocol.goal_reached(task, next_obs))
            failed.append(np.asarray(task.failed(next_obs), dtype=bool))
        else:
            goal.append(nothing)
            failed.append(nothing.copy())
    if not observations:
        raise ValueError(f"No episode is longer than the horizon {horizon}; no triplet.")
    parts = (observations, actions, later, goal, failed)
    return Triplets(*(np.concatenate(part) for part in parts))


def mirrored_actions(actions: np.ndarray) -> np.ndarray:
    """For each action index, the index of its mirror image: the action negated.

    A mirror of the state (``task.observation_symmetry()``: the bicycle's left-right one, the
    pendulum's about the vertical) turns each actuator the other way, so the mirror of a
    steer to the left is the same steer to the right. A ValueError if an action's negation
    is not in the set.
    """
    actions = np.asarray(actions, dtype=float)
    close = np.all(np.isclose(actions[:, None, :], -actions[None, :, :]), axis=-1)
    missing = np.flatnonzero(~close.any(axis=1))
    if len(missing):
        raise ValueError(
            f"Actions {actions[missing].tolist()} have no mirror image (their negation) in the "
            "action set; q_mirror needs a set closed under negation."
        )
    return close.argmax(axis=1).astype(np.intp)


class QConstraints(NamedTuple):
    """The learning-to-rank problem of Q (Pb. 9).

    ``pairs[c] = (i, j)`` means Q(s_i, a_i) > Q(s_j, a_j), indices into ``observations`` and
    ``actions``; ``available`` counts the constraints that passed Eq. 12 and 13 before the
    sampling down to the requested number.
    """

    observations: np.ndarray
    actions: np.ndarray
    pairs: np.ndarray
    available: int


def q_constraints(
    traces: Triplets,
    value: Scorer,
    features: StateFeatures,
    eta: float,
    n_constraints: int,
    rng: np.random.Generator,
) -> QConstraints:
    """Samples ``n_constraints`` ranking constraints of Q from ``traces`` (Def. 5).

    A pair (i, j) is a candidate when ||s_i - s_j|| < eta * diameter in feature space
    (Eq. 12), and becomes the constraint (s_i, a_i) > (s_j, a_j) when U(s'_i) > U(s'_j) and
    U(s'_i) - U(s_i) > U(s'_j) - U(s_j) (Eq. 13, in its stated meaning; see the module doc).
    As in pi_U, a successor that reached the goal counts above every other and one that
    failed below every other: U(s') is replaced there by a value beyond all of U's.
    Fewer constraints than requested are returned when fewer pass.
    """
    state_features = features(traces.observations)
    u_now = value(state_features)
    u_next = value(features(traces.next_observations))
    finite = np.concatenate([u_now, u_next])
    beyond = float(finite.max() - finite.min()) + 1.0
    u_next = np.where(traces.next_goal, finite.max() + beyond, u_next)
    u_next = np.where(traces.next_failed, finite.min() - beyond, u_next)
    improvement = u_next - u_now
    # Eq. 12
    tree = cKDTree(state_features)
    pairs = tree.query_pairs(eta * features.diameter, output_type="ndarray")
    if len(pairs):
        first, second = pairs[:, 0], pairs[:, 1]
        swap = u_next[second] > u_next[first]
        higher = np.where(swap, second, first)
        lower = np.where(swap, first, second)
        keep = (u_next[higher] > u_next[lower]) & (improvement[higher] > improvement[lower])
        pairs = np.stack([higher[keep], lower[keep]], axis=1)  # Eq. 13
    available = len(pairs)
    if available > n_constraints:
        pairs = pairs[_spread_sample(pairs, len(u_now), n_constraints, rng)]
    # Keep only the traces the constraints use, renumbered.
    used, inverse = np.unique(pairs, return_inverse=True)
    return QConstraints(
        traces.observations[used],
        traces.actions[used],
        inverse.reshape(pairs.shape).astype(np.intp),
        available,
    )


def _spread_sample(
    pairs: np.ndarray, n_traces: int, count: int, rng: np.random.Generator
) -> np.ndarray:
    """Indices of ``count`` pairs drawn without replacement, each about as likely as drawing
    a trace uniformly and then one of its pairs.

    Drawing pairs uniformly would weigh each region by the square of its trace density, and
    random-controller traces crowd where the dynamics pull them (the mountain car's valley),
    leaving the rest of the state space with almost no constraint.
    """
    degree = np.bincount(pairs.ravel(), minlength=n_traces).astype(float)
    weight = 1.0 / degree[pairs[:, 0]] + 1.0 / degree[pairs[:, 1]]
    # Weighted sampling without replacement (Efraimidis & Spirakis, 2006): the largest keys.
    keys = np.log(rng.random(len(pairs))) / weight
    return np.sort(np.argpartition(-keys, count - 1)[:count])


def mirror_constraints(
    constraints: QConstraints, signs: np.ndarray, actions: np.ndarray
) -> QConstraints:
    """The constraints and their mirror images together: each (s_i, a_i) > (s_j, a_j) also as
    (M s_i, a~_i) > (M s_j, a~_j), M the state symmetry ``signs`` (on flat observations) and
    a~ the mirrored action (`mirrored_actions`), so that Q's problem is exactly symmetric,
    state and action mirrored together. ``available`` counts the unmirrored ones."""
    signs = np.asarray(signs, dtype=float)
    mirror = mirrored_actions(actions)
    n = len(constraints.observations)
    return QConstraints(
        np.concatenate([constraints.observations, constraints.observations * signs]),
        np.concatenate([constraints.actions, mirror[constraints.actions]]),
        np.concatenate([constraints.pairs, constraints.pairs + n]),
        constraints.available,
    )


def action_features(actions: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Each action scaled to [0, 1] by the action spec's bounds, the action part of Q's rows.

    Scaled action vectors keep the order of the actions (backward < neutral < forward), so
    that a Gaussian kernel sees neighbouring actions as similar.
    """
    low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    width = np.where(high > low, high - low, 1.0)
    return (np.asarray(actions, dtype=float) - low) / width


def q_rows(
    features: StateFeatures, observations: np.ndarray, actions: np.ndarray, action_rows: np.ndarray
) -> np.ndarray:
    """(m, dim + k * action_dim) the (state, action) feature rows of Q: ``actions`` (m,)
    indices, or (m, k) sequences of them, each action's row side by side."""
    actions = np.asarray(actions)
    return np.hstack([features(observations), action_rows[actions].reshape(len(actions), -1)])
