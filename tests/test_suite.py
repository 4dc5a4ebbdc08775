"""Checks that every task of the suite passes, in the manner of dm_control's suite tests."""

import numpy as np
import pytest
from dm_control.rl import control

from aipol_mj import suite

# Starts that put the system in one fixed state; every other start is drawn at random.
_FIXED_STARTS = {
    ("mountain_car", "climb"): {"target"},
    ("pendulum", "swingup"): {"default"},
    ("bicycle", "balance"): {"default", "target"},
}


def _flat(observation) -> np.ndarray:
    return np.concatenate([np.ravel(v) for v in observation.values()])


def _rollout(env, seed: int, steps: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    time_step = env.reset()
    observations = [_flat(time_step.observation)]
    for _ in range(steps):
        time_step = env.step(env.task.actions[rng.integers(len(env.task.actions))])
        observations.append(_flat(time_step.observation))
        if time_step.last():
            break
    return np.array(observations)


@pytest.fixture(params=suite.ALL_TASKS, ids="/".join)
def domain_task(request):
    return request.param


def test_registry_is_consistent():
    assert set(suite.BENCHMARKING) <= set(suite.ALL_TASKS)
    assert {(d, t) for d, tasks in suite.TASKS_BY_DOMAIN.items() for t in tasks} == set(
        suite.ALL_TASKS
    )
    assert {"mountain_car", "pendulum"} <= set(suite.TASKS_BY_DOMAIN)


def test_unknown_names_raise_and_name_the_valid_ones():
    with pytest.raises(ValueError, match="mountain_car"):
        suite.load("cartpole", "swingup")
    with pytest.raises(ValueError, match="climb"):
        suite.load("mountain_car", "swingup")
    with pytest.raises(ValueError, match="friction"):
        suite.load("mountain_car", "climb", task_kwargs={"frction": 0.01})


def test_load_returns_a_dm_control_environment(domain_task):
    env = suite.load(*domain_task, task_kwargs={"random": 0})
    assert isinstance(env, control.Environment)
    actions = env.task.actions
    spec = env.action_spec()
    assert actions.ndim == 2 and actions.shape[1:] == spec.shape
    assert np.all(actions >= spec.minimum) and np.all(actions <= spec.maximum)
    assert len(actions) >= 3


def test_observations_match_spec_and_are_finite(domain_task):
    env = suite.load(*domain_task, task_kwargs={"random": 0})
    spec = env.observation_spec()
    time_step = env.reset()
    for _ in range(50):
        assert list(time_step.observation) == list(spec)
        for key, value in time_step.observation.items():
            spec[key].validate(value)
            assert np.all(np.isfinite(value)), key
        time_step = env.step(env.task.actions[0])


def test_same_seed_same_trajectory(domain_task):
    first = _rollout(suite.load(*domain_task, task_kwargs={"random": 3}), seed=1, steps=200)
    second = _rollout(suite.load(*domain_task, task_kwargs={"random": 3}), seed=1, steps=200)
    np.testing.assert_array_equal(first, second)


def test_random_starts_differ_and_fixed_starts_repeat(domain_task):
    env_class_starts = suite.load(*domain_task).task.STARTS
    fixed = _FIXED_STARTS.get(domain_task, set())
    for start in env_class_starts:
        env = suite.load(*domain_task, task_kwargs={"random": 0, "start": start})
        first, second = _flat(env.reset().observation), _flat(env.reset().observation)
        if start in fixed:
            np.testing.assert_array_equal(first, second)
        else:
            assert not np.array_equal(first, second), start


def test_unknown_start_raises(domain_task):
    with pytest.raises(ValueError, match="valid"):
        suite.load(*domain_task, task_kwargs={"start": "nowhere"})


def test_no_observation_entry_is_constant_over_an_episode(domain_task):
    observations = _rollout(suite.load(*domain_task, task_kwargs={"random": 0}), 0, steps=300)
    assert len(observations) > 20
    assert np.all(observations.std(axis=0) > 0), observations.std(axis=0)


def test_at_least_two_cameras(domain_task):
    assert suite.load(*domain_task).physics.model.ncam >= 2


def test_feature_columns_and_bounds_fit_the_observation(domain_task):
    env = suite.load(*domain_task)
    size = len(_flat(env.reset().observation))
    low, high = env.task.observation_bounds()
    assert low.shape == high.shape == (size,) and np.all(low < high)
    columns = env.task.feature_columns()
    assert len(columns) and columns.max() < size


def test_wrong_action_shape_raises(domain_task):
    env = suite.load(*domain_task)
    env.reset()
    with pytest.raises(ValueError, match=r"shape"):
        env.step(np.zeros(env.task.actions.shape[1] + 1))


def test_visualize_reward_colours_the_bodies(domain_task):
    env = suite.load(*domain_task, visualize_reward=True)
    env.reset()
    time_step = env.step(env.task.actions[0])
    colors = env.physics.named.model.mat_rgba
    blend = time_step.reward**4
    expected = blend * colors["self_highlight"] + (1 - blend) * colors["self_default"]
    np.testing.assert_allclose(colors["self"], expected)


def test_visualize_reward_highlights_the_upright_pendulum():
    env = suite.load("pendulum", "swingup", task_kwargs={"start": "target"}, visualize_reward=True)
    env.reset()
    assert env.step(env.task.actions[1]).reward == 1.0
    colors = env.physics.named.model.mat_rgba
    np.testing.assert_array_equal(colors["self"], colors["self_highlight"])
