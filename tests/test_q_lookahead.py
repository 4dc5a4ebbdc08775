"""Q beyond one step (model-free): action sequences, held actions, remembered actions.

Alg. 2's Q ranks (s, a); ``q.sequence`` ranks (s, a_1, a_2), ``q.hold`` holds each random
action of a trace for several steps, ``q.memory`` adds the actions taken before s to Q's rows.
"""

import warnings

import numpy as np
import pytest

from aipol_mj import suite
from aipol_mj.aipol import AIPoL
from aipol_mj.aipol.cd.counterdemo import CounterDemonstration
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.aipol.value.features import StateFeatures
from aipol_mj.aipol.value.options import QOptions
from aipol_mj.aipol.value.pseudo_q import (
    QConstraints,
    mirror_constraints,
    q_rows,
    triplets,
)
from aipol_mj.aipol.value.q import QGreedyPolicy
from aipol_mj.aipol.value.traces import random_trajectories, step_plan
from aipol_mj.model import model_for

# Options ------------------------------------------------------------------------------------


def test_the_defaults_are_alg_2s_q():
    options = QOptions()
    assert (options.sequence, options.hold, options.commit, options.memory) == (False, 1,
                                                                              False, 0)
    assert options.period == options.horizon + options.tail


def test_the_new_options_refuse_what_they_cannot_mean():
    with pytest.raises(ValueError, match="q.sequence=True with q.horizon=1"):
        QOptions(sequence=True)
    with pytest.raises(ValueError, match="q.commit=True with q.hold=1"):
        QOptions(commit=True)
    with pytest.raises(ValueError, match="q.hold"):
        QOptions(hold=0)
    with pytest.raises(ValueError, match="q.memory"):
        QOptions(memory=-1)
    # A period of 2 remembered + 2 x 3 held + 4 neutral steps needs episodes of 13 states.
    with pytest.raises(ValueError, match="q_episode_length must be an integer >= 13"):
        QOptions(memory=2, horizon=2, hold=3, tail=4, episode_length=12)
    assert QOptions(memory=2, horizon=2, hold=3, tail=4, episode_length=13).period == 12


def test_the_flat_names_reach_the_nested_options_and_back():
    config = AIPoLConfig.for_domain("bicycle", model_free=True, q_horizon=2, q_sequence=True,
                                    q_hold=2, q_commit=True, q_memory=3)
    q = config.q
    assert (q.sequence, q.hold, q.commit, q.memory) == (True, 2, True, 3)
    flat = config.to_flat()
    assert (flat["q_sequence"], flat["q_hold"], flat["q_commit"], flat["q_memory"]) == (
        True, 2, True, 3)
    assert AIPoLConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match="q_memory"):  # a model-based agent learns no Q
        AIPoLConfig.for_domain("bicycle", q_memory=2)


# Traces -------------------------------------------------------------------------------------


def test_the_step_plan_holds_and_coasts():
    # 1 remembered step, 2 actions held 2 steps each, 3 neutral: a period of 8.
    source, coasting = step_plan(10, decide=2, coast=3, hold=2, lead=1)
    assert source.tolist() == [0, 1, 1, 3, 3, 5, 6, 7, 8, 9]
    assert coasting.tolist() == [False] * 5 + [True] * 3 + [False] * 2
    # Alg. 2's plan draws at every step.
    source, coasting = step_plan(5)
    assert source.tolist() == list(range(5)) and not coasting.any()


@pytest.fixture(scope="module")
def bicycle():
    return suite.load("bicycle", "balance", task_kwargs={"random": 0})


@pytest.mark.parametrize("batched", [True, False])
def test_the_traces_follow_the_plan_and_replay(bicycle, batched):
    model = model_for(bicycle) if batched else None
    plan = dict(decide=2, coast=3, hold=2, lead=1)
    episodes = random_trajectories(bicycle, 400, 50, "random", 3, model, **plan)
    again = random_trajectories(bicycle, 400, 50, "random", 3, model, **plan)
    neutral = 4  # the MuJoCo bicycle's all-zero action
    source, coasting = step_plan(49, **plan)
    assert len(episodes) == len(again)
    for episode, twin in zip(episodes, again, strict=True):
        assert np.array_equal(episode.actions, twin.actions)
        assert np.array_equal(episode.observations, twin.observations)
        n = len(episode.actions)
        assert np.all(episode.actions[:n][coasting[:n]] == neutral)
        assert np.array_equal(episode.actions, episode.actions[source[:n]])
    assert len({int(a) for e in episodes for a in e.actions}) == 5


def _episode(length, terminated=False):
    observations = np.arange(length, dtype=float)[:, None] * np.ones((1, 2))
    return CounterDemonstration(observations, None, np.arange(length - 1) % 5, terminated)


def test_triplets_hold_the_remembered_actions_then_the_sequence():
    # memory 1, two actions held 2 steps each, 2 neutral: the period is 7, s at 1, 8, ...
    traces = triplets([_episode(16)], horizon=6, stride=7, sequence=2, spacing=2, memory=1)
    assert traces.observations[:, 0].tolist() == [1.0, 8.0]
    assert traces.next_observations[:, 0].tolist() == [7.0, 14.0]
    actions = np.arange(15) % 5
    assert traces.actions.tolist() == [[actions[0], actions[1], actions[3]],
                                       [actions[7], actions[8], actions[10]]]
    # An episode that fell before the second action: its last action stands in.
    fell = triplets([_episode(3, terminated=True)], horizon=6, stride=7, sequence=2, spacing=2)
    assert fell.actions.tolist() == [[0, 1]]


def test_q_rows_put_each_action_side_by_side():
    features = StateFeatures(np.array([0, 1]), np.zeros(2), np.ones(2))
    action_rows = np.array([[0.0], [0.5], [1.0]])
    rows = q_rows(features, np.zeros((2, 2)), np.array([[0, 2], [1, 1]]), action_rows)
    assert rows.shape == (2, 4)
    assert rows[:, 2:].tolist() == [[0.0, 1.0], [0.5, 0.5]]


def test_mirrored_sequences_mirror_every_action():
    actions = np.array([[-1.0], [1.0], [0.0]])  # 0 and 1 mirror each other, 2 itself
    constraints = QConstraints(np.array([[1.0, 2.0], [3.0, 4.0]]), np.array([[0, 2], [1, 0]]),
                               np.array([[0, 1]]), 1)
    both = mirror_constraints(constraints, np.array([-1.0, 1.0]), actions)
    assert both.actions.tolist() == [[0, 2], [1, 0], [1, 2], [0, 1]]
    assert both.pairs.tolist() == [[0, 1], [2, 3]]
    assert both.available == 1


# pi_Q ---------------------------------------------------------------------------------------


class _Table:
    """Q(s, a_1, a_2) of rows [s, a_1, a_2]: a table of the two actions, s ignored."""

    def __init__(self, table):
        self.table = np.asarray(table, dtype=float)

    def __call__(self, rows):
        return self.table[rows[:, -2].astype(int), rows[:, -1].astype(int)]


_ONE = StateFeatures(np.array([0]), np.zeros(1), np.ones(1))
_INDEX_ROWS = np.arange(3, dtype=float)[:, None]  # each action's row is its index


def test_pi_q_of_pairs_acts_the_first_of_the_best_pair():
    # The best pair is (2, 0), though action 1's continuations are better on average.
    table = [[0, 0, 0], [5, 5, 5], [9, 0, 0]]
    policy = QGreedyPolicy(_Table(table), _ONE, _INDEX_ROWS, sequence=2)
    assert policy(np.zeros(1)) == 2
    assert policy.action_scores(np.zeros(1)).tolist() == [0, 5, 9]
    assert policy.batch_scores(np.zeros((4, 1))).shape == (4, 3)


def test_pi_q_commits_for_as_many_steps_and_reset_decides_again():
    calls = []

    def scores(rows):
        calls.append(1)
        return -np.abs(rows[:, -1] - len(calls) % 3)  # the best action moves at each call

    policy = QGreedyPolicy(scores, _ONE, _INDEX_ROWS, commit=3)
    actions = [policy(np.zeros(1)) for _ in range(6)]
    assert len(calls) == 2 and actions == [1, 1, 1, 2, 2, 2]
    policy.reset()
    assert policy(np.zeros(1)) == 0 and len(calls) == 3


def test_pi_q_remembers_its_own_actions():
    seen = []

    def scores(rows):
        seen.append(rows[0, 1:3].tolist())  # the two remembered actions
        return rows[:, -1]  # always the last action

    policy = QGreedyPolicy(scores, _ONE, _INDEX_ROWS, memory=2, neutral=1)
    for _ in range(3):
        assert policy(np.zeros(1)) == 2
    assert seen == [[1, 1], [1, 2], [2, 2]]
    policy.reset()
    policy(np.zeros(1))
    assert seen[-1] == [1, 1]


# The agent ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def pairs_agent(bicycle):
    config = AIPoLConfig.for_domain(
        "bicycle", model_free=True, n_cds=4, q_horizon=2, q_tail=10, q_sequence=True,
        q_memory=1, q_transitions=6000, q_constraints=800)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return AIPoL(config).fit(bicycle, seed=0)


def test_the_pairs_agent_counts_its_constraints(pairs_agent):
    assert pairs_agent.q_constraints_available_ > 0
    # Q's rows: the state, the remembered action and the pair, each action two features.
    q = pairs_agent.config.q
    assert (q.memory + 2) * pairs_agent.action_features_.shape[1] == 6


def test_a_saved_pairs_agent_acts_as_it_did(pairs_agent, tmp_path):
    path = pairs_agent.save(tmp_path / "pairs.npz")
    loaded = AIPoL.load(path)
    assert loaded.config == pairs_agent.config
    rng = np.random.default_rng(0)
    observations = rng.normal(0, 0.05, (20, 6))
    observations[:, 4] = 2.78
    assert np.allclose(loaded.q_value(observations), pairs_agent.q_value(observations))
    pairs_agent.begin_episode()
    loaded.begin_episode()
    assert [loaded.act(o) for o in observations] == [pairs_agent.act(o) for o in observations]


def test_the_pairs_agent_replays_with_its_seed(pairs_agent, bicycle):
    config = pairs_agent.config
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        twin = AIPoL(config).fit(bicycle, seed=0)
    assert twin.q_constraints_available_ == pairs_agent.q_constraints_available_
    observations = np.zeros((5, 6))
    observations[:, 4] = 2.78
    assert np.allclose(twin.q_value(observations), pairs_agent.q_value(observations))


def test_dm_control_tasks_take_their_own_starts_model_free():
    env = suite.load("dm_control/cartpole", "balance", task_kwargs={"random": 0})
    config = AIPoLConfig.for_domain("dm_control/cartpole", task="balance", model_free=True)
    assert config.q.start == "default" and config.q.start in env.task.STARTS
    # The model-based recipe is untouched.
    assert AIPoLConfig.for_domain("dm_control/cartpole", task="balance").q is None
