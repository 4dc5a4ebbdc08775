"""pi_U through a transition model, pi_Q, and the fast kernel scorer."""

import numpy as np
import pytest

from aipol_mj import suite
from aipol_mj.aipol.planning.greedy import ValueGreedyPolicy, action_sequences
from aipol_mj.aipol.value.features import StateFeatures
from aipol_mj.aipol.value.q import QGreedyPolicy
from aipol_mj.model import Prediction, TransitionModel
from aipol_mj.ranking import KernelScorer, RankSVM

_IDENTITY = StateFeatures(np.array([0]), np.array([0.0]), np.array([1.0]))


class ScriptedModel:
    """A transition model whose branches end where a table says; it records its calls."""

    def __init__(self, n_actions, final_value, failed=None, goal=None):
        self.n_actions = n_actions
        self.final_value, self.failed, self.goal = final_value, failed, goal
        self.calls = []

    def predict(self, state, sequences, noise=None):
        self.calls.append((np.array(sequences), noise))
        batch, horizon = sequences.shape
        observations = np.zeros((batch, horizon, 1))
        observations[:, -1, 0] = self.final_value(sequences, noise)
        flags = [np.zeros((batch, horizon), bool) for _ in range(2)]
        for flag, rule in zip(flags, (self.goal, self.failed), strict=True):
            if rule is not None:
                flag[:, -1] = rule(sequences)
        return Prediction(observations, flags[0], flags[1])

    def branches(self, sequences, noise=None, final_only=False):
        """Prepared branches, as `TransitionModel.branches`: each predict is one recorded call."""
        model = self

        class _Branches:
            def predict(self, state, rows=None):
                chosen = sequences if rows is None else sequences[rows]
                drawn = None if noise is None or rows is None else noise[rows]
                prediction = model.predict(state, chosen, noise if rows is None else drawn)
                if final_only:
                    return Prediction(*(field[:, -1:] for field in prediction))
                return prediction

        return _Branches()


def _identity_value(rows):
    return rows[:, 0]


def test_one_step_takes_the_best_successor_in_one_batched_call():
    model = ScriptedModel(3, lambda seq, _: np.array([0.2, 0.9, 0.5])[seq[:, 0]])
    policy = ValueGreedyPolicy(model, _identity_value, _IDENTITY)
    assert policy(np.zeros(1)) == 1
    assert len(model.calls) == 1 and model.calls[0][0].tolist() == [[0], [1], [2]]


def test_lookahead_maximises_over_continuations():
    # Action 0 leads nowhere good unless followed by action 2, which is the best of all.
    table = np.array([[0.1, 0.1, 0.95], [0.6, 0.6, 0.6], [0.5, 0.7, 0.5]])
    model = ScriptedModel(3, lambda seq, _: table[seq[:, 0], seq[:, 1]])
    policy = ValueGreedyPolicy(model, _identity_value, _IDENTITY, lookahead=2)
    assert policy(np.zeros(1)) == 0
    assert np.allclose(np.argsort(policy.action_scores(np.zeros(1))), [1, 2, 0])
    assert model.calls[-1][0].shape == (9, 2)


def test_hold_repeats_each_action_and_picks_the_best_held_branch():
    # U of a branch: the number of steps spent on action 2, minus a penalty for action 0.
    def held_value(seq, _):
        return (seq == 2).sum(axis=1) - 3.0 * (seq == 0).sum(axis=1)

    model = ScriptedModel(3, held_value)
    policy = ValueGreedyPolicy(model, _identity_value, _IDENTITY, hold=4)
    assert policy(np.zeros(1)) == 2
    assert model.calls[-1][0].tolist() == [[0] * 4, [1] * 4, [2] * 4]
    assert np.allclose(policy.action_scores(np.zeros(1)), [-12.0, 0.0, 4.0])
    # Composed with two decisions: |A|^2 branches of 2 x L steps, each half held.
    policy = ValueGreedyPolicy(model, _identity_value, _IDENTITY, lookahead=2, hold=3)
    assert policy(np.zeros(1)) == 2 and policy.horizon == 6
    sequences = model.calls[-1][0]
    assert sequences.shape == (9, 6) and sequences[3].tolist() == [1, 1, 1, 0, 0, 0]
    with pytest.raises(ValueError, match="noise must have shape"):
        ValueGreedyPolicy(model, _identity_value, _IDENTITY, noise=np.zeros((2, 1, 1)), hold=3)
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match="hold must be an integer >= 1"):
            ValueGreedyPolicy(model, _identity_value, _IDENTITY, hold=bad)


def test_commit_follows_each_decision_for_its_steps_then_decides_again():
    # The best action changes at every decision: a call decides only every `commit` steps.
    decisions = []

    def alternating(seq, _):
        decisions.append(None)
        return (seq[:, 0] == len(decisions) % 3).astype(float)

    model = ScriptedModel(3, alternating)
    policy = ValueGreedyPolicy(model, _identity_value, _IDENTITY, hold=3, commit=3)
    actions = [policy(np.array([float(t)])) for t in range(7)]
    assert actions == [1, 1, 1, 2, 2, 2, 0] and len(model.calls) == 3
    # A state whose time does not follow the last one's (a new episode) decides anew.
    assert policy(np.array([0.0])) == 1 and len(model.calls) == 4
    policy.reset()
    assert policy(np.array([1.0])) == 2 and len(model.calls) == 5
    # commit=1: a decision every call, whatever the time says.
    policy = ValueGreedyPolicy(model, _identity_value, _IDENTITY, hold=3)
    calls = len(model.calls)
    [policy(np.array([0.0])) for _ in range(3)]
    assert len(model.calls) == calls + 3
    for bad in (0, 4, 1.5):
        with pytest.raises(ValueError, match=r"commit must be an integer in \[1, hold=3\]"):
            ValueGreedyPolicy(model, _identity_value, _IDENTITY, hold=3, commit=bad)


def test_a_tail_of_the_fixed_action_decides_by_where_the_branch_settles():
    # Action 0 looks best one step ahead, but after the tail action 1 leads higher.
    def settled_value(seq, _):
        head = np.array([0.9, 0.1, 0.5])[seq[:, 0]]
        settled = np.array([0.2, 0.8, 0.5])[seq[:, 0]]
        return np.where(seq.shape[1] > 1, settled, head)

    model = ScriptedModel(3, settled_value)
    assert ValueGreedyPolicy(model, _identity_value, _IDENTITY)(np.zeros(1)) == 0
    policy = ValueGreedyPolicy(model, _identity_value, _IDENTITY, tail=3, tail_action=2)
    assert policy(np.zeros(1)) == 1 and policy.horizon == 4 and policy.branch_steps == 12
    assert model.calls[-1][0].tolist() == [[0, 2, 2, 2], [1, 2, 2, 2], [2, 2, 2, 2]]
    # Composed with hold and two decisions.
    policy = ValueGreedyPolicy(
        model, _identity_value, _IDENTITY, lookahead=2, hold=2, tail=1, tail_action=0
    )
    assert policy(np.zeros(1)) == 1
    assert model.calls[-1][0][5].tolist() == [1, 1, 2, 2, 0]


def test_a_fall_inside_the_tail_ranks_the_branch_last():
    model = ScriptedModel(
        2, lambda seq, _: np.array([0.9, 0.1])[seq[:, 0]], failed=lambda seq: seq[:, 0] == 0
    )
    policy = ValueGreedyPolicy(model, _identity_value, _IDENTITY, tail=4, tail_action=1)
    assert policy(np.zeros(1)) == 1


def test_tail_top_tails_only_the_best_continuations():
    # U without the tail: the continuation's index; with it, the first action's own value.
    def value(seq, _):
        if seq.shape[1] == 2:
            return seq[:, 1] + 0.0
        return np.array([0.1, 0.7, 0.4])[seq[:, 0]] + 0.01 * seq[:, 1]

    model = ScriptedModel(3, value)
    policy = ValueGreedyPolicy(
        model, _identity_value, _IDENTITY, lookahead=2, tail=2, tail_action=0, tail_top=1
    )
    assert policy(np.zeros(1)) == 1
    heads, tails = model.calls[-2][0], model.calls[-1][0]
    assert heads.shape == (9, 2)
    # The best continuation of every first action is action 2, then the tail.
    assert tails.tolist() == [[0, 2, 0, 0], [1, 2, 0, 0], [2, 2, 0, 0]]
    assert np.allclose(policy.action_scores(np.zeros(1)), [0.12, 0.72, 0.42])
    assert policy.n_branches == 12 and policy.branch_steps == 9 * 2 + 3 * 4
    # tail_top covering every continuation is the full tail.
    policy = ValueGreedyPolicy(
        model, _identity_value, _IDENTITY, lookahead=2, tail=2, tail_action=0, tail_top=3
    )
    assert policy.tail_top == 0 and policy.n_branches == 9


def test_tail_options_are_checked():
    model = ScriptedModel(3, lambda seq, _: seq[:, 0] + 0.0)
    with pytest.raises(ValueError, match="tail_action"):
        ValueGreedyPolicy(model, _identity_value, _IDENTITY, tail=2)
    with pytest.raises(ValueError, match="tail_action"):
        ValueGreedyPolicy(model, _identity_value, _IDENTITY, tail=2, tail_action=3)
    for name in ("tail", "tail_top"):
        with pytest.raises(ValueError, match=f"{name} must be an integer >= 0"):
            ValueGreedyPolicy(model, _identity_value, _IDENTITY, **{name: -1})
    with pytest.raises(ValueError, match="lookahead \\* hold \\+ tail=3"):
        ValueGreedyPolicy(
            model, _identity_value, _IDENTITY, noise=np.zeros((2, 1, 1)), tail=2, tail_action=0
        )


def test_ties_go_to_the_lowest_action_index():
    model = ScriptedModel(4, lambda seq, _: np.array([0.3, 0.7, 0.7, 0.7])[seq[:, 0]])
    assert ValueGreedyPolicy(model, _identity_value, _IDENTITY)(np.zeros(1)) == 1


def test_a_failing_branch_scores_below_every_other_and_a_goal_above():
    values = np.array([0.99, 0.1, 0.5])
    model = ScriptedModel(
        3, lambda seq, _: values[seq[:, 0]], failed=lambda seq: seq[:, 0] == 0
    )
    assert ValueGreedyPolicy(model, _identity_value, _IDENTITY)(np.zeros(1)) == 2
    model = ScriptedModel(3, lambda seq, _: values[seq[:, 0]], goal=lambda seq: seq[:, 0] == 1)
    assert ValueGreedyPolicy(model, _identity_value, _IDENTITY)(np.zeros(1)) == 1
    # With two steps, one failing continuation does not condemn a first action (max over a').
    model = ScriptedModel(
        2, lambda seq, _: np.where(seq[:, 0] == 0, 0.9, 0.2), failed=lambda seq: seq[:, 1] == 0
    )
    assert ValueGreedyPolicy(model, _identity_value, _IDENTITY, lookahead=2)(np.zeros(1)) == 0


def test_noise_draws_are_averaged_and_fewer_failures_win():
    draws = np.array([[[-1.0]], [[1.0]], [[3.0]]])  # k = 3 draws, lookahead 1

    def value(seq, noise):
        # Action 0: U = 0.5 + noise (mean 1.5); action 1: U = 1.2 whatever the noise.
        return np.where(seq[:, 0] == 0, 0.5 + noise[:, 0, 0], 1.2)

    model = ScriptedModel(2, value)
    policy = ValueGreedyPolicy(model, _identity_value, _IDENTITY, noise=draws)
    assert policy.n_branches == 6 and policy(np.zeros(1)) == 0  # E U: 1.5 > 1.2
    # Now action 0 fails under one draw of three: it loses to one that never fails.
    model = ScriptedModel(2, value, failed=lambda seq: np.tile([True, False, False], 2) & (
        seq[:, 0] == 0))
    assert ValueGreedyPolicy(model, _identity_value, _IDENTITY, noise=draws)(np.zeros(1)) == 1
    with pytest.raises(ValueError, match="noise must have shape"):
        ValueGreedyPolicy(model, _identity_value, _IDENTITY, lookahead=2, noise=draws)


def test_action_sequences_enumerate_all_in_order():
    assert action_sequences(2, 2).tolist() == [[0, 0], [0, 1], [1, 0], [1, 1]]
    assert action_sequences(5, 2).shape == (25, 2)


def test_value_greedy_on_the_real_model_equals_brute_force():
    env = suite.load("pendulum", "swingup", task_kwargs={"random": 0})
    env.reset()
    for _ in range(7):
        env.step(env.task.actions[2])
    model = TransitionModel(env)
    features = StateFeatures.for_task(env.task)

    def energy(rows):  # a stand-in U: the pole's energy, upright at rest the highest
        cos = rows[:, 0] * 2 - 1
        velocity = rows[:, 2] * 20 - 10
        return cos + 0.05 * velocity**2

    policy = ValueGreedyPolicy(model, energy, features, lookahead=2)
    state = model.get_state()
    best = max(
        range(3),
        key=lambda a: max(
            energy(features(model.predict(state, np.array([[a, b]])).observations[:, -1]))[0]
            for b in range(3)
        ),
    )
    assert policy(state) == best
    # With a tail of the neutral action (index 1), two-stage or not.
    tailed = np.array([[[a, b, 1, 1] for b in range(3)] for a in range(3)]).reshape(9, 4)
    brute = energy(features(model.predict(state, tailed).observations[:, -1])).reshape(3, 3)
    policy = ValueGreedyPolicy(model, energy, features, lookahead=2, tail=2, tail_action=1)
    assert np.allclose(policy.action_scores(state), brute.max(axis=1))
    heads = energy(
        features(model.predict(state, tailed[:, :2]).observations[:, -1])
    ).reshape(3, 3)
    policy = ValueGreedyPolicy(
        model, energy, features, lookahead=2, tail=2, tail_action=1, tail_top=1
    )
    expected = brute[np.arange(3), heads.argmax(axis=1)]
    assert np.allclose(policy.action_scores(state), expected)


def test_kernel_scorer_equals_decision_function():
    rng = np.random.default_rng(0)
    X = rng.random((60, 3))
    for kernel in ("rbf", "linear"):
        ranker = RankSVM(C=10.0, gamma=3.0, kernel=kernel, random_state=0).fit(X, X.sum(axis=1))
        rows = rng.random((9, 3))
        assert np.allclose(KernelScorer(ranker)(rows), ranker.decision_function(rows), atol=1e-10)


def test_q_policy_takes_the_best_action():
    action_rows = np.array([[0.0], [0.5], [1.0]])

    def q(rows):  # prefers the action closest to the state feature
        return -np.abs(rows[:, 1] - rows[:, 0])

    policy = QGreedyPolicy(q, _IDENTITY, action_rows)
    assert [policy(np.array([x])) for x in (0.1, 0.45, 0.9)] == [0, 1, 2]
