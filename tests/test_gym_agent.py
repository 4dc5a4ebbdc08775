"""AIPoL on the gymnasium envs: fit, load and act through gymnasium.make's wrappers."""

import gymnasium
import numpy as np
import pytest

import aipol_mj  # noqa: F401  (registers the ids)
from aipol_mj.aipol import AIPoL
from aipol_mj.suite.environment import dm_environment

_TINY = {"n_cds": 3, "cd_length": 20}


@pytest.mark.parametrize("model_free", [False, True])
def test_an_agent_fits_on_a_made_env_and_plays_its_episode(model_free):
    env = gymnasium.make("aipol_mj/MountainCar-v0", time_limit=1.0)
    agent = AIPoL.for_domain("mountain_car", model_free=model_free, **_TINY).fit(env, seed=0)
    assert agent.env is env.unwrapped.dm_env
    observation, _ = env.reset(seed=1)
    steps = 0
    while True:
        action = agent.act(observation)
        assert env.action_space.contains(action)
        observation, _, terminated, truncated, _ = env.step(action)
        steps += 1
        if terminated or truncated:
            break
    assert steps <= 50


def test_a_saved_agent_loads_onto_a_made_env_and_acts_as_before(tmp_path):
    fitted_on = gymnasium.make("aipol_mj/MountainCar-v0")
    agent = AIPoL.for_domain("mountain_car", **_TINY).fit(fitted_on, seed=0)
    path = tmp_path / "agent.npz"
    agent.save(path)
    env = gymnasium.make("aipol_mj/MountainCar-v0")
    loaded = AIPoL.load(path, env=env)
    assert loaded.env is env.unwrapped.dm_env
    observation, _ = env.reset(seed=2)
    fitted_on.reset(seed=2)
    for _ in range(5):
        action = loaded.act(observation)
        assert action == agent.act(observation)
        fitted_on.step(action)
        observation, *_ = env.step(action)


def test_a_made_env_of_another_task_is_refused_at_load(tmp_path):
    agent = AIPoL.for_domain("mountain_car", **_TINY).fit(
        gymnasium.make("aipol_mj/MountainCar-v0"), seed=0)
    agent.save(tmp_path / "agent.npz")
    with pytest.raises(ValueError):
        AIPoL.load(tmp_path / "agent.npz", env=gymnasium.make("aipol_mj/Pendulum-v0"))


@pytest.mark.parametrize("model_free", [False, True])
def test_acting_on_a_closed_env_says_it_is_closed(model_free):
    env = gymnasium.make("aipol_mj/MountainCar-v0")
    agent = AIPoL.for_domain("mountain_car", model_free=model_free, **_TINY).fit(env, seed=0)
    observation, _ = env.reset(seed=0)
    env.close()
    with pytest.raises(ValueError, match=r"The env is closed .*agent\.bind\(env\)"):
        agent.act_now()
    if not model_free:  # the model-based agent reads its env's physics
        with pytest.raises(ValueError, match="The env is closed"):
            agent.act(observation)
    else:  # pi_Q needs the observation only
        assert 0 <= agent.act(observation) < 3
    for use in (agent.bind, lambda closed: AIPoL(agent.config).fit(closed, seed=0)):
        with pytest.raises(ValueError, match="The env is closed"):
            use(env)
    fresh = gymnasium.make("aipol_mj/MountainCar-v0")
    observation, _ = fresh.reset(seed=0)
    assert 0 <= agent.bind(fresh).act(observation) < 3


def test_dm_environment_unwraps_every_layer():
    made = gymnasium.make("aipol_mj/Pendulum-v0")
    inner = made.unwrapped.dm_env
    assert dm_environment(made) is inner
    assert dm_environment(made.unwrapped) is inner
    assert dm_environment(inner) is inner
    reference = gymnasium.make("aipol_mj/ReferenceBicycle-v0")
    assert dm_environment(reference) is reference.unwrapped.dm_env
    reference.close()  # no MuJoCo physics to free: it stays readable
    assert np.all(np.isfinite(dm_environment(reference).physics.get_state()))
