"""The ranking constraints of the pseudo Q-value: Def. 5 filtered by Eq. 12 and Eq. 13."""

import dataclasses

import numpy as np
import pytest

from aipol_mj.aipol.cd.counterdemo import CounterDemonstration
from aipol_mj.aipol.value.features import StateFeatures
from aipol_mj.aipol.value.pseudo_q import (
    Triplets,
    action_features,
    mirror_constraints,
    mirrored_actions,
    q_constraints,
    q_rows,
    triplets,
)

_FEATURES = StateFeatures(np.array([0, 1]), np.zeros(2), np.ones(2))


def _value(rows):
    return rows[:, 0] + 0.1 * rows[:, 1]


def _random_traces(n, seed=0):
    rng = np.random.default_rng(seed)
    states = rng.random((n, 2))
    later = np.clip(states + rng.normal(0, 0.05, (n, 2)), 0, 1)
    none = np.zeros(n, bool)
    return Triplets(states, rng.integers(0, 3, n), later, none, none)


def test_every_constraint_obeys_def_5_eq_12_and_eq_13():
    traces = _random_traces(400)
    eta = 0.1
    constraints = q_constraints(traces, _value, _FEATURES, eta, 300, np.random.default_rng(0))
    assert len(constraints.pairs) == 300 < constraints.available
    # Map the renumbered rows back to the traces they came from.
    index = {tuple(s): k for k, s in enumerate(traces.observations)}
    rows = np.array([index[tuple(s)] for s in constraints.observations])
    assert np.array_equal(traces.actions[rows], constraints.actions)
    hi, lo = rows[constraints.pairs[:, 0]], rows[constraints.pairs[:, 1]]
    u, u_next = _value(traces.observations), _value(traces.next_observations)
    distance = np.linalg.norm(traces.observations[hi] - traces.observations[lo], axis=1)
    assert np.all(distance < eta * np.sqrt(2))  # Eq. 12, eta a fraction of the diameter
    assert np.all(u_next[hi] > u_next[lo])  # Def. 5
    assert np.all(u_next[hi] - u[hi] > u_next[lo] - u[lo])  # Eq. 13, the larger improvement


def test_all_constraints_are_kept_when_fewer_pass_than_asked():
    traces = _random_traces(60)
    constraints = q_constraints(traces, _value, _FEATURES, 0.3, 10**6, np.random.default_rng(0))
    assert len(constraints.pairs) == constraints.available > 0


def test_the_draw_spreads_over_the_state_space():
    # 900 traces crowd one corner, 100 spread over the rest.
    rng = np.random.default_rng(1)
    crowd = rng.random((900, 2)) * 0.1
    spread = 0.2 + rng.random((100, 2)) * 0.8
    states = np.concatenate([crowd, spread])
    later = states + rng.normal(0, 0.02, states.shape)
    none = np.zeros(1000, bool)
    traces = Triplets(states, rng.integers(0, 3, 1000), later, none, none)
    constraints = q_constraints(traces, _value, _FEATURES, 0.2, 400, np.random.default_rng(0))
    outside = np.mean(constraints.observations[constraints.pairs[:, 0], 0] > 0.15)
    # Uniform over pairs would put ~1 % of them outside the crowd; per trace, ~10 %.
    assert outside > 0.05


def test_a_successor_in_the_goal_ranks_first_and_a_fall_last():
    states = np.array([[0.5, 0.5], [0.51, 0.5], [0.52, 0.5]])
    later = np.array([[0.1, 0.5], [0.9, 0.5], [0.5, 0.5]])  # U says: 1 best, 0 worst
    goal = np.array([True, False, False])
    failed = np.array([False, True, False])
    traces = Triplets(states, np.array([0, 1, 2]), later, goal, failed)
    constraints = q_constraints(traces, _value, _FEATURES, 0.5, 10, np.random.default_rng(0))
    order = {tuple(p) for p in constraints.actions[constraints.pairs].tolist()}
    assert (0, 1) in order and (2, 1) in order and (1, 0) not in order


def test_triplets_pair_states_horizon_steps_apart():
    observations = np.arange(12.0).reshape(6, 2)
    episode = CounterDemonstration(observations, np.zeros((6, 0)), np.arange(5), False)
    one = triplets([episode], 1)
    assert np.array_equal(one.next_observations, observations[1:])
    two = triplets([episode], 2)
    assert np.array_equal(two.observations, observations[:4])
    assert np.array_equal(two.next_observations, observations[2:])
    # In an episode that ended by termination, the last state before it pairs with the end.
    ended = dataclasses.replace(episode, terminated=True)
    assert np.array_equal(triplets([ended], 2).next_observations[-1], observations[-1])
    with pytest.raises(ValueError, match="no triplet"):
        triplets([CounterDemonstration(observations[:1], None, np.arange(0), False)], 1)


def test_action_rows_scale_actions_to_the_unit_box():
    actions = np.array([[-2.0, 0.0], [2.0, 0.0], [0.0, -0.02], [0.0, 0.02], [0.0, 0.0]])
    rows = action_features(actions, [-2.0, -0.02], [2.0, 0.02])
    assert np.allclose(rows, [[0, 0.5], [1, 0.5], [0.5, 0], [0.5, 1], [0.5, 0.5]])
    states = np.array([[0.2, 0.4], [0.6, 0.8]])
    assert np.allclose(q_rows(_FEATURES, states, np.array([4, 1]), rows),
                       [[0.2, 0.4, 0.5, 0.5], [0.6, 0.8, 1.0, 0.5]])


def test_traces_with_a_neutral_tail_pair_each_decision_with_the_state_after_it():
    from aipol_mj import reference
    from aipol_mj.aipol.value.traces import random_trajectories
    from aipol_mj.model import model_for

    env = reference.load(random=0)
    for model in (None, model_for(env)):
        episodes = random_trajectories(env, 300, 40, "target", seed=1, model=model,
                                       decide=2, coast=3)
        for episode in episodes:
            steps = np.arange(len(episode.actions))
            assert np.all(episode.actions[steps % 5 >= 2] == 4)  # the neutral action
        traces = triplets(episodes, 5, env.task, stride=5)
        first = episodes[0]
        assert np.array_equal(traces.observations[0], first.observations[0])
        assert np.array_equal(traces.next_observations[1], first.observations[10])
        assert traces.actions[1] == first.actions[5]


_BICYCLE_ACTIONS = np.array([[-2.0, 0.0], [2.0, 0.0], [0.0, -0.02], [0.0, 0.02], [0.0, 0.0]])


def test_the_mirror_of_a_steer_or_a_lean_is_the_same_to_the_other_side():
    assert mirrored_actions(_BICYCLE_ACTIONS).tolist() == [1, 0, 3, 2, 4]
    with pytest.raises(ValueError, match="no mirror image"):
        mirrored_actions(np.array([[0.0], [1.0]]))  # a one-sided set


def test_mirrored_constraints_mirror_the_state_and_the_action_together():
    traces = _random_traces(300)
    constraints = q_constraints(traces, _value, _FEATURES, 0.1, 50, np.random.default_rng(0))
    actions = np.array([[-1.0], [0.0], [1.0]])
    both = mirror_constraints(constraints, np.array([1.0, -1.0]), actions)
    n = len(constraints.observations)
    assert len(both.pairs) == 100 and both.available == constraints.available
    np.testing.assert_array_equal(both.pairs[50:], constraints.pairs + n)
    np.testing.assert_array_equal(both.observations[n:, 1], -constraints.observations[:, 1])
    np.testing.assert_array_equal(both.observations[n:, 0], constraints.observations[:, 0])
    assert both.actions[n:].tolist() == (2 - constraints.actions).tolist()
