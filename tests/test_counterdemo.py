"""Counter-demonstrations, random-controller traces and the state features of U."""

import numpy as np
import pytest

from aipol_mj import suite
from aipol_mj.aipol.cd.counterdemo import counter_demonstrations
from aipol_mj.aipol.value.features import StateFeatures
from aipol_mj.aipol.value.traces import random_trajectories
from aipol_mj.model import TransitionModel
from aipol_mj.suite.environment import neutral_action


def _env(domain: str, **kwargs):
    task = {"mountain_car": "climb", "pendulum": "swingup", "bicycle": "balance"}[domain]
    return suite.load(domain, task, task_kwargs={"random": 0, **kwargs})


def test_neutral_cd_starts_at_the_target_and_rolls_back():
    env = _env("mountain_car")
    (cd,) = counter_demonstrations(env, 1, 300, "target", "neutral", seed=0)
    assert len(cd) == 300 and cd.observations.shape == (300, 2) and not cd.terminated
    assert np.array_equal(cd.observations[0], [0.5, 0.0])  # at rest on the goal line
    assert np.all(cd.actions == neutral_action(env.task.actions))
    # The car rolls back into the valley: lower and lower, away from the goal.
    assert cd.observations[1:, 0].max() < 0.5 and cd.observations[-1, 0] < 0.0


def test_cd_states_replay_exactly():
    env = _env("pendulum")
    (cd,) = counter_demonstrations(env, 1, 40, "target", "random", seed=3)
    model = TransitionModel(env)
    start = 25
    predicted = model.predict(cd.states[start], cd.actions[start:][None]).observations[0]
    assert np.array_equal(predicted, cd.observations[start + 1 :])


def test_cd_may_outlast_the_episode_time_limit():
    env = _env("pendulum", time_limit=1.0)  # 20 control steps
    (cd,) = counter_demonstrations(env, 1, 100, "target", "neutral", seed=0)
    assert len(cd) == 100


def test_cd_ends_when_the_episode_terminates():
    env = _env("bicycle")
    cds = counter_demonstrations(env, 3, 2000, "target", "random", seed=0)
    for cd in cds:
        assert cd.terminated and 2 <= len(cd) < 2000
        assert env.task.failed(cd.observations[-1]) and not env.task.failed(cd.observations[-2])


def test_same_seed_same_cds_other_seed_other_cds():
    env = _env("bicycle")
    first = counter_demonstrations(env, 4, 5, "random", "random", seed=7)
    again = counter_demonstrations(_env("bicycle"), 4, 5, "random", "random", seed=7)
    other = counter_demonstrations(env, 4, 5, "random", "random", seed=8)
    for a, b in zip(first, again, strict=True):
        assert np.array_equal(a.observations, b.observations)
        assert np.array_equal(a.actions, b.actions)
    assert not np.array_equal(first[0].observations, other[0].observations)
    # Each CD of a 'random' start starts somewhere else.
    assert len({tuple(cd.observations[0]) for cd in first}) == 4


@pytest.mark.parametrize("batched", [False, True], ids=["env.step", "one rollout"])
def test_random_trajectories_hold_the_requested_transitions(batched):
    env = _env("mountain_car")
    model = TransitionModel(env) if batched else None
    episodes = random_trajectories(env, 250, 100, "uniform", seed=0, model=model)
    assert sum(len(e) - 1 for e in episodes) >= 250
    assert len({tuple(e.observations[0]) for e in episodes}) == len(episodes)
    assert len(set(np.concatenate([e.actions for e in episodes]).tolist())) == 3
    # Each trace is what the env does: replay one from its start.
    episode = episodes[1]
    with env.physics.reset_context():
        env.physics.set_track_state(*episode.observations[0])
    replay = [env.step(env.task.actions[a]).observation for a in episode.actions[:30]]
    replay = np.array([np.concatenate(list(o.values())) for o in replay])
    assert np.allclose(replay, episode.observations[1:31], atol=1e-9)


def test_batched_random_trajectories_end_at_the_fall():
    env = _env("bicycle")
    episodes = random_trajectories(env, 2000, 400, "random", seed=1, model=TransitionModel(env))
    assert sum(len(e) - 1 for e in episodes) >= 2000
    fallen = [e for e in episodes if e.terminated]
    assert fallen and all(len(e) <= 400 and e.states is None for e in episodes)
    for episode in fallen:
        failed = env.task.failed(episode.observations)
        assert failed[-1] and not failed[:-1].any()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(n=0, length=10), "n must be an integer >= 1"),
        (dict(n=1, length=1), "length must be an integer >= 2"),
        (dict(n=1, length=10, start="upside_down"), "no start 'upside_down'; valid: 'default'"),
        (dict(n=1, length=10, controller="expert"), "Unknown controller 'expert'"),
    ],
)
def test_bad_requests_name_what_is_wrong(kwargs, message):
    with pytest.raises(ValueError, match=message):
        counter_demonstrations(_env("mountain_car"), **kwargs)


def test_a_task_without_actions_or_starts_is_refused():
    from dm_control import suite as dm_suite

    env = dm_suite.load("cartpole", "balance", task_kwargs={"random": 0})
    with pytest.raises(ValueError, match="no discrete action set"):
        counter_demonstrations(env, 1, 10)
    env.task.actions = np.array([[-1.0], [0.0], [1.0]])
    with pytest.raises(ValueError, match="no named starts"):
        counter_demonstrations(env, 1, 10)


def test_neutral_needs_an_all_zero_action():
    with pytest.raises(ValueError, match="all-zero row"):
        neutral_action(np.array([[-1.0], [1.0]]))


def test_features_are_cos_sin_and_scaled_by_the_bounds():
    env = _env("pendulum")
    features = StateFeatures.for_task(env.task)
    # (cos, sin, velocity); the raw, unwrapped angle is left out.
    assert features.dim == 3 and features.diameter == pytest.approx(np.sqrt(3))
    upright_fast = np.array([1.0, 0.0, 10.0, 12.566])
    hanging_still = np.array([-1.0, 0.0, 0.0, np.pi])
    assert np.allclose(features(upright_fast), [1.0, 0.5, 1.0])
    assert np.allclose(features(hanging_still), [0.0, 0.5, 0.5])
    # Angles pi and -pi are one point.
    assert np.allclose(features(np.array([-1.0, 1e-12, 0.0, np.pi])), features(hanging_still))
    assert features(np.ones((4, 2, 4))).shape == (4, 2, 3)


def test_paper_features_are_theta_in_rad_and_theta_dot_in_rad_per_s():
    env = _env("pendulum")
    features = StateFeatures.for_task(env.task, units="paper")
    assert features.dim == 2 and not features.scaled
    theta = np.array([0.3, -2.0, 3.0])
    rows = np.stack([np.cos(theta), np.sin(theta), [1.5, -7.0, 0.0], theta + 2 * np.pi], axis=1)
    # (theta wrapped to [-pi, pi], theta_dot): the paper's state, whatever turns were made.
    assert np.allclose(features(rows), np.stack([theta, [1.5, -7.0, 0.0]], axis=1))
    # The diameter (Eq. 12's unit) is that of the state box in those units.
    assert features.diameter == pytest.approx(np.hypot(2 * np.pi, 20.0))
    with pytest.raises(ValueError, match="Unknown feature units 'metric'; valid: 'scaled'"):
        StateFeatures.for_task(env.task, units="metric")


def test_paper_features_keep_plain_columns_of_a_task_without_angles():
    env = _env("mountain_car")
    observations = np.array([[-0.5, 0.01], [0.2, -0.03]])
    features = StateFeatures.for_task(env.task, units="paper")
    assert np.allclose(features(observations)[..., : observations.shape[1]], observations)


def test_features_of_a_task_without_bounds_use_the_data_range():
    class Bare:
        pass

    observations = np.array([[0.0, 10.0], [2.0, 30.0]])
    features = StateFeatures.for_task(Bare(), observations)
    assert np.allclose(features(observations), [[0.0, 0.0], [1.0, 1.0]])
    with pytest.raises(ValueError, match="no observation_bounds"):
        StateFeatures.for_task(Bare())
