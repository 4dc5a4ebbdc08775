"""The gymnasium environments."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from aipol_mj import gym as aipol_gym  # importing it registers the ids
from aipol_mj import suite

_IDS = [i for i, task in aipol_gym.ENV_IDS.items() if task in suite.ALL_TASKS]


@pytest.mark.parametrize("env_id", _IDS)
def test_check_env_passes(env_id):
    env = gymnasium.make(env_id, render_mode="rgb_array")
    if np.all(np.isfinite(env.observation_space.low)):
        check_env(env.unwrapped)
    else:
        with pytest.warns(UserWarning):  # gymnasium warns about an unbounded Box, as for MuJoCo
            check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("env_id", _IDS)
def test_every_id_registers_its_episode_length(env_id):
    env = gymnasium.make(env_id)
    dm_env = env.unwrapped.dm_env
    assert env.spec.max_episode_steps == round(dm_env._step_limit)
    env.close()


def test_the_cars_observation_space_is_bounded_and_holds_its_hardest_episodes():
    env = gymnasium.make("aipol_mj/MountainCar-v0", friction=0.0, start="uniform")
    space = env.observation_space
    assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    assert space.low[0] <= -1.2 and space.high[0] >= 0.6
    # Uniform starts at full speed with no friction, pushed along their velocity (pumping
    # energy in) or always backward (into the wall): every observation stays in the space.
    for seed in range(12):
        observation, _ = env.reset(seed=seed)
        for _ in range(300):
            assert space.contains(observation), observation
            action = 2 * int(observation[1] > 0) if seed % 2 else 0
            observation, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                break
        assert space.contains(observation), observation
    pendulum = gymnasium.make("aipol_mj/Pendulum-v0")
    assert pendulum.observation_space.high[:2].tolist() == [1.0, 1.0]
    assert np.isinf(pendulum.observation_space.high[2])  # its speed is not bounded


@pytest.mark.parametrize("env_id", _IDS)
def test_spaces_render_and_fps(env_id):
    env = gymnasium.make(f"aipol_mj:{env_id}", render_mode="rgb_array")
    observation, info = env.reset(seed=0)
    inner = env.unwrapped
    assert isinstance(env.action_space, gymnasium.spaces.Discrete)
    assert env.action_space.n == len(inner.task.actions)
    assert observation.shape == env.observation_space.shape
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert inner.metadata["render_fps"] == round(1 / inner.dm_env.control_timestep())
    env.close()


@pytest.mark.parametrize("env_id", _IDS)
def test_reset_seed_gives_the_same_episode(env_id):
    def episode(seed):
        env = gymnasium.make(env_id)
        observations = [env.reset(seed=seed)[0]]
        env.action_space.seed(seed)
        for _ in range(50):
            observations.append(env.step(env.action_space.sample())[0])
        return np.array(observations)

    np.testing.assert_array_equal(episode(4), episode(4))


def test_task_kwargs_pass_through_make():
    env = gymnasium.make("aipol_mj/MountainCar-v0", friction=0.02, start="target")
    assert env.unwrapped.task.friction == 0.02
    observation, _ = env.reset(seed=0)
    assert observation[0] == pytest.approx(0.5)


def test_goal_terminates_and_time_limit_truncates():
    env = gymnasium.make("aipol_mj/MountainCar-v0", start="target", time_limit=0.2)
    env.reset(seed=0)
    _, reward, terminated, truncated, _ = env.step(2)  # forward from the goal line
    assert terminated and not truncated and reward == 1.0
    env.reset(seed=0)
    results = [env.step(1) for _ in range(10)]
    assert results[-1][3] and not results[-1][2]
    assert not any(r[3] for r in results[:-1])


def test_invalid_action_and_render_mode_raise():
    env = gymnasium.make("aipol_mj/Pendulum-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"\[0, 2\]"):
        env.unwrapped.step(3)
    with pytest.raises(ValueError, match="rgb_array"):
        aipol_gym.SuiteEnv("pendulum", "swingup", render_mode="human")


def test_the_reference_bicycle_has_an_id_that_passes_check_env():
    env = gymnasium.make("aipol_mj/ReferenceBicycle-v0")
    inner = env.unwrapped
    assert inner.dm_env.task.name == ("reference/bicycle", "balance")
    assert env.spec.max_episode_steps == inner.dm_env._step_limit == 30_000
    assert inner.observation_keys == ["tilt", "tilt_rate", "handlebar", "handlebar_rate"]
    assert inner.metadata["render_modes"] == []  # equations: nothing to draw
    with pytest.warns(UserWarning, match="infinity"):  # the lean and the rates are unbounded
        check_env(inner)
    env.close()


def test_the_reference_bicycle_steps_falls_and_keeps_its_handlebar_in_the_space():
    env = gymnasium.make("aipol_mj/ReferenceBicycle-v0", start="random")
    observation, info = env.reset(seed=3)
    assert info["time"] == 0.0
    steps, terminated = 0, False
    while not terminated and steps < 2000:
        observation, reward, terminated, truncated, info = env.step(0)  # steady torque
        steps += 1
        assert env.observation_space.contains(observation)
    assert terminated and not truncated and abs(observation[0]) > np.pi / 15
    assert info["time"] == pytest.approx(steps * 0.01)
    env.close()
    with pytest.raises(gymnasium.error.ClosedEnvironmentError):
        env.reset()


def test_the_reference_bicycle_refuses_a_render_mode():
    with pytest.raises(ValueError, match="no MJCF to render: render_mode must be None"):
        gymnasium.make("aipol_mj/ReferenceBicycle-v0", render_mode="rgb_array")


@pytest.mark.parametrize("domain, task", [("dm_control/cartpole", "balance"),
                                          ("dm_control/pendulum", "swingup")])
def test_dm_controls_own_tasks_are_gymnasium_envs(domain, task):
    env = aipol_gym.SuiteEnv(domain, task, render_mode="rgb_array", width=64, height=48)
    dm_env = suite.load(domain, task)
    assert env.observation_space.shape == (sum(
        int(np.prod(spec.shape)) for spec in dm_env.observation_spec().values()),)
    assert env.action_space.n == len(dm_env.task.actions)
    with pytest.warns(UserWarning):  # unbounded Box; no spec to remake other render modes
        check_env(env)
    observation, _ = env.reset(seed=0, options={"start": "target"})
    assert env.observation_space.contains(observation)
    observation, reward, terminated, truncated, info = env.step(1)
    assert isinstance(reward, float) and not terminated and info["time"] > 0
    assert env.render().shape == (48, 64, 3)
    env.close()
