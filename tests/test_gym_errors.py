"""The gymnasium envs: episode order enforced, actions and frame sizes checked, closed is closed."""

import gymnasium
import numpy as np
import pytest
from gymnasium import error
from hypothesis import given
from hypothesis import strategies as st

import aipol_mj  # noqa: F401  (registers the ids)
from aipol_mj.gym import SuiteEnv
from aipol_mj.suite.environment import flat_observation


def test_step_after_truncation_needs_a_reset():
    env = gymnasium.make("aipol_mj/MountainCar-v0", time_limit=0.04)
    env.reset(seed=0)
    env.step(1)
    *_, truncated, _ = env.step(1)
    assert truncated
    with pytest.raises(error.ResetNeeded, match="reset"):
        env.step(1)
    env.reset(seed=0)
    observation, reward, *_ = env.step(1)  # a fresh episode steps again
    assert isinstance(reward, float) and observation.shape == (2,)


def test_step_after_termination_needs_a_reset():
    env = gymnasium.make("aipol_mj/MountainCar-v0", start="target")
    env.reset(seed=0)
    _, _, terminated, _, _ = env.step(2)
    assert terminated
    with pytest.raises(error.ResetNeeded):
        env.step(2)


def test_unwrapped_step_before_reset_needs_a_reset():
    env = SuiteEnv("pendulum", "swingup")
    with pytest.raises(error.ResetNeeded):
        env.step(0)


@pytest.mark.parametrize("action", [True, False, np.bool_(True), 1.0, "1", None, [1], -1, 3])
def test_actions_outside_the_space_are_refused(action):
    env = SuiteEnv("pendulum", "swingup")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"Invalid action .*\[0, 2\]"):
        env.step(action)


def test_numpy_integer_actions_are_taken():
    env = SuiteEnv("pendulum", "swingup")
    env.reset(seed=0)
    for action in (np.int64(2), np.array(0), 1):
        assert env.step(action)[0].shape == env.observation_space.shape


@given(
    width=st.one_of(st.integers(-5, 5000), st.floats(allow_nan=True), st.booleans(), st.none()),
    height=st.integers(-5, 5000),
)
def test_frame_sizes_are_checked_at_make(width, height):
    kwargs = {"render_mode": "rgb_array", "width": width, "height": height}
    fits = (
        isinstance(width, int) and not isinstance(width, bool) and 1 <= width <= 640
        and 1 <= height <= 480
    )
    if not fits:
        with pytest.raises(ValueError, match="width|height") as caught:
            SuiteEnv("mountain_car", "climb", **kwargs)
        assert "\n" not in str(caught.value)
    else:
        env = SuiteEnv("mountain_car", "climb", **kwargs)
        env.close()


def test_render_frame_has_the_requested_size():
    env = gymnasium.make("aipol_mj/Pendulum-v0", render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    assert env.render().shape == (48, 64, 3)
    env.close()


def test_calls_after_close_raise_closed_environment_error():
    env = SuiteEnv("mountain_car", "climb", render_mode="rgb_array")
    env.reset(seed=0)
    env.close()
    env.close()  # idempotent
    for call in (lambda: env.step(1), lambda: env.reset(seed=0), env.render):
        with pytest.raises(error.ClosedEnvironmentError):
            call()


@given(seed=st.integers(0, 2**16), steps=st.integers(1, 30))
def test_rewards_are_floats_and_episodes_end_once(seed, steps):
    env = gymnasium.make("aipol_mj/MountainCar-v0", time_limit=0.2)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        _, reward, terminated, truncated, _ = env.step(int(rng.integers(3)))
        assert isinstance(reward, float)
        if terminated or truncated:
            with pytest.raises(error.ResetNeeded):
                env.step(1)
            env.reset()


@pytest.mark.parametrize("env_id, start, expected", [
    ("aipol_mj/MountainCar-v0", "target", [0.5, 0.0]),
    ("aipol_mj/ReferenceBicycle-v0", "target", [0.0, 0.0, 0.0, 0.0]),
])
def test_reset_option_start_starts_that_episode_there(env_id, start, expected):
    env = gymnasium.make(env_id)
    default, _ = env.reset(seed=0)
    observation, _ = env.reset(seed=0, options={"start": start})
    np.testing.assert_allclose(observation, expected, atol=1e-9)
    assert env.unwrapped.task.start == "default"  # the next resets start as made
    np.testing.assert_array_equal(env.reset(seed=0)[0], default)


def test_reset_option_start_draws_from_a_start_distribution():
    env = gymnasium.make("aipol_mj/MountainCar-v0")
    first, _ = env.reset(seed=1, options={"start": "uniform"})
    again, _ = env.reset(seed=1, options={"start": "uniform"})
    other, _ = env.reset(seed=2, options={"start": "uniform"})
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)


@pytest.mark.parametrize("options, message", [
    ({"strat": "target"}, r"Unknown reset option 'strat'; valid: 'start'\."),
    ({"start": "target", "seed": 1}, r"Unknown reset option 'seed'; valid: 'start'\."),
    ({"start": "upside_down"}, r"no start 'upside_down'; valid: 'default', 'target', 'uniform'"),
    ({"start": None}, r"'start' must be a start name; valid: 'default', 'target', 'uniform'"),
    ({"start": ["target"]}, r"'start' must be a start name; valid: "),
    ("target", r"options must be a dict or None"),
])
def test_bad_reset_options_are_refused_before_the_reset(options, message):
    env = gymnasium.make("aipol_mj/MountainCar-v0")
    env.reset(seed=0)
    observation, *_ = env.step(2)
    with pytest.raises(ValueError, match=message) as caught:
        env.reset(seed=5, options=options)
    assert "\n" not in str(caught.value)
    # Nothing changed: the episode goes on where it was.
    np.testing.assert_array_equal(flat_observation(env.unwrapped.dm_env), observation)
    env.step(1)
