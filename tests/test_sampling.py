"""The receding-horizon sampling planner on U (aipol_mj.aipol.planning.sampling)."""

import os

import numpy as np
import pytest

from aipol_mj import suite
from aipol_mj.aipol import AIPoL, AIPoLConfig
from aipol_mj.aipol.planning.sampling import SamplingPolicy
from aipol_mj.aipol.value.features import StateFeatures
from aipol_mj.model import TransitionModel

# The car's flat observation is (position, velocity); U below reads the velocity.
_VELOCITY = StateFeatures(np.array([1]), np.array([-1.0]), np.array([1.0]), scaled=False)
BACKWARD, NEUTRAL, FORWARD = 0, 1, 2


def _speed(rows):
    return rows[:, 0]


@pytest.fixture
def car():
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    env.reset()
    return env, TransitionModel(env, nthread=1)


def _episode(env, model, policy, steps=30):
    env.reset()
    actions = []
    for _ in range(steps):
        action = policy(model.get_state())
        actions.append(action)
        env.step(env.task.actions[action])
    return actions


def test_scores_rank_the_sequence_that_ends_faster(car):
    env, model = car
    policy = SamplingPolicy(model, _speed, _VELOCITY, segments=2, segment_steps=3)
    forward, backward = np.full((1, 6), FORWARD), np.full((1, 6), BACKWARD)
    scores = policy.scores(model.get_state(), np.concatenate([backward, forward]))
    assert scores[1] > scores[0]
    slower = SamplingPolicy(model, lambda rows: -rows[:, 0], _VELOCITY, segments=2,
                            segment_steps=3)
    scores = slower.scores(model.get_state(), np.concatenate([backward, forward]))
    assert scores[0] > scores[1]


def test_along_adds_the_mean_u_at_the_segment_ends_read_alone():
    # dm_control's acrobot reads its observations back from the states: with along, the
    # planner reads the segment ends only, and scores as from the whole prediction.
    env = suite.load("dm_control/acrobot", "swingup", task_kwargs={"random": 0})
    env.reset()
    model = TransitionModel(env, nthread=1)
    features = StateFeatures(np.arange(6), -np.ones(6), np.ones(6), scaled=False)
    def height(rows):
        return rows[:, 2] + rows[:, 3]  # the two links' vertical components
    policy = SamplingPolicy(model, height, features, segments=3, segment_steps=4, along=2.0)
    candidates = np.random.default_rng(0).integers(0, 3, size=(5, 12))
    state = model.get_state()
    full = model.predict(state, candidates).observations
    ends = full[:, 3::4]
    expected = height(full[:, -1]) + 2.0 * height(ends.reshape(-1, 6)).reshape(5, 3).mean(axis=1)
    assert np.allclose(policy.scores(state, candidates), expected)
    end_only = SamplingPolicy(model, height, features, segments=3, segment_steps=4)
    assert np.allclose(end_only.scores(state, candidates), height(full[:, -1]))
    assert not np.allclose(expected, height(full[:, -1]))


def test_a_sequence_that_ends_in_the_region_outscores_a_better_u(car):
    env, model = car
    # U prefers speed forward; the region is the states moving backward.
    policy = SamplingPolicy(model, _speed, _VELOCITY, segments=2, segment_steps=3,
                            region=lambda observations: observations[:, 1] < 0)
    forward, backward = np.full((1, 6), FORWARD), np.full((1, 6), BACKWARD)
    scores = policy.scores(model.get_state(), np.concatenate([forward, backward]))
    assert scores[1] > scores[0]
    outside = SamplingPolicy(model, _speed, _VELOCITY, segments=2, segment_steps=3,
                             region=lambda observations: np.zeros(len(observations), bool))
    scores = outside.scores(model.get_state(), np.concatenate([forward, backward]))
    assert scores[0] > scores[1]


def test_the_plan_is_the_best_candidate(car):
    env, model = car
    policy = SamplingPolicy(model, _speed, _VELOCITY, sequences=30, segments=2, segment_steps=3,
                            replan=3)
    assert policy(model.get_state()) == FORWARD
    assert policy.plan.tolist() == [FORWARD] * 6


def test_same_seed_same_actions_and_a_new_episode_restarts(car):
    env, model = car
    def make(seed):
        return SamplingPolicy(model, _speed, _VELOCITY, sequences=8, segments=3,
                              segment_steps=4, replan=4, mutations=4, seed=seed)

    first = make(0)
    actions = _episode(env, model, first)
    assert _episode(env, model, make(0)) == actions
    # The same policy again: the reset's time 0 restarts its plan and its generator.
    assert _episode(env, model, first) == actions
    assert first.replans == 30 // 4 + 1


def test_the_warm_start_shifts_the_last_plan(car):
    env, model = car
    policy = SamplingPolicy(model, _speed, _VELOCITY, segments=3, segment_steps=2, replan=2)
    policy.plan = np.array([0, 1, 2, 0, 1, 2])
    assert policy.shifted(2).tolist() == [2, 0, 1, 2, 2, 2]
    assert policy.shifted(0).tolist() == [0, 1, 2, 0, 1, 2]
    mutants = policy._mutants(policy.shifted(2), 20)
    changed = (mutants != policy.shifted(2)).reshape(20, 3, 2).any(axis=2)
    assert changed.any(axis=1).all()  # every mutant changes at least one segment


def test_the_nominal_is_kept_when_nothing_is_better(car):
    env, model = car
    policy = SamplingPolicy(model, lambda rows: np.zeros(len(rows)), _VELOCITY, segments=2,
                            segment_steps=3, replan=3)
    assert [policy(model.get_state()) for _ in range(3)] == [NEUTRAL] * 3


def test_cem_finds_the_best_sequence(car):
    env, model = car
    policy = SamplingPolicy(model, _speed, _VELOCITY, sequences=10, segments=2, segment_steps=3,
                            replan=3, method="cem", iterations=3)
    assert policy(model.get_state()) == FORWARD
    assert policy.n_branches == 3 * (1 + 16 + 10)


@pytest.mark.parametrize(
    "kwargs",
    [dict(sequences=0), dict(segments=0), dict(replan=49), dict(method="mppi"),
     dict(along=-1.0), dict(mutations=-1), dict(initial_action=3)],
)
def test_bad_arguments_raise(car, kwargs):
    env, model = car
    with pytest.raises(ValueError):
        SamplingPolicy(model, _speed, _VELOCITY, **kwargs)


@pytest.mark.parametrize(
    "overrides",
    [dict(planner="mppi"), dict(planner="sampling", planner_options={"method": "x"}),
     dict(planner="sampling", planner_options={"replan": 100}),
     dict(planner="sampling", planner_options={"sequences": 0}),
     dict(planner="sampling", planner_options={"along": -1.0}),
     dict(planner_options={"segments": 12}), dict(planner="sampling", lookahead=2),
     dict(planner="sampling", noise_samples=4),
     dict(cd_damping=-1.0), dict(u_unknown=float("nan")), dict(cd_cut=1)],
)
def test_config_checks_the_new_fields(overrides):
    with pytest.raises(ValueError):
        AIPoLConfig.from_flat(**overrides)


def test_the_config_takes_the_sampling_planners_options():
    options = {"segments": 12, "replan": 72}
    config = AIPoLConfig.from_flat(planner="sampling", planner_options=options)
    assert (config.planner.segments, config.planner.replan) == (12, 72)
    assert config.to_flat()["planner_options"] == options
    assert AIPoLConfig.from_dict(config.to_dict()) == config
    AIPoLConfig.from_flat(planner="sampling", planner_options={"along": 0.0, "mutations": 0})


def test_the_agent_plans_by_sampling_and_keeps_it_in_its_file(tmp_path):
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    config = AIPoLConfig.for_domain(
        "mountain_car", planner="sampling",
        planner_options={"segments": 4, "segment_steps": 5, "replan": 5},
    )
    agent = AIPoL(config).fit(env, seed=0)
    assert isinstance(agent._planner, SamplingPolicy)
    time_step, steps = env.reset(), 0
    while not time_step.last():
        time_step = env.step(agent.policy(time_step))
        steps += 1
    assert steps < 1000  # the car climbs
    loaded = AIPoL.load(agent.save(tmp_path / "car.npz"), env)
    assert loaded.config == config and isinstance(loaded._planner, SamplingPolicy)
    assert (loaded._planner.segments, loaded._planner.segment_steps, loaded._planner.replan) \
        == (4, 5, 5)
    # The same plans from the same states (a new episode reseeds both planners).
    env.reset()
    states, actions = [], []
    for _ in range(30):
        states.append(agent._model.get_state())
        actions.append(agent._planner(states[-1]))
        env.step(env.task.actions[actions[-1]])
    assert [loaded._planner(state) for state in states] == actions


@pytest.mark.skipif(not os.environ.get("AIPOL_SLOW"), reason="slow (about 30 s); AIPOL_SLOW=1")
def test_learned_u_swings_the_cartpole_up_where_a_constant_u_does_not():
    env = suite.load("dm_control/cartpole", "swingup", task_kwargs={"random": 0})
    config = AIPoLConfig.for_domain(
        "dm_control/cartpole", task="swingup", planner="sampling", cd_damping=0.02,
        cd_slide_damping=0.2,
    )
    agent = AIPoL(config).fit(env, seed=0)

    def episode_return(steps=400):
        time_step, total = env.reset(), 0.0
        for _ in range(steps):
            time_step = env.step(agent.policy(time_step))
            total += time_step.reward
        return total

    learned = episode_return()
    agent.set_pseudo_value(lambda rows: np.zeros(len(rows)))
    assert learned > 100 + episode_return()
