"""Physical properties of the mountain car."""

import numpy as np
import pytest

from aipol_mj import suite
from aipol_mj.suite import mountain_car


def _env(**kwargs):
    return suite.load("mountain_car", "climb", task_kwargs={"random": 0, **kwargs})


def _drive(env, x0: float, policy, steps: int = 1000):
    """Runs ``policy(position, velocity) -> action index`` from rest at x0; returns positions."""
    env.reset()
    with env.physics.reset_context():
        env.physics.set_track_state(x0, 0.0)
    positions, velocity = [], 0.0
    for _ in range(steps):
        time_step = env.step(env.task.actions[policy(positions[-1] if positions else x0, velocity)])
        positions.append(float(time_step.observation["position"][0]))
        velocity = float(time_step.observation["velocity"][0])
        if time_step.last():
            break
    return np.array(positions), time_step


def test_under_powered_full_forward_from_the_valley_never_reaches_the_goal():
    positions, time_step = _drive(_env(friction=0.0), -np.pi / 6, lambda x, v: 2)
    assert len(positions) == 1000 and positions.max() < 0.0
    print(f"full forward from the valley bottom: max x {positions.max():.3f}")


def test_pushing_with_the_velocity_reaches_the_goal_in_80_to_200_steps():
    positions, time_step = _drive(_env(friction=0.0), -0.5, lambda x, v: 2 if v >= 0 else 0)
    assert time_step.last() and time_step.discount == 0.0 and time_step.reward == 1.0
    assert positions[-1] >= 0.5
    print(f"velocity-sign controller from x = -0.5: {len(positions)} steps")
    assert 80 <= len(positions) <= 200


def test_target_start_rolls_back_into_the_valley_under_the_neutral_action():
    env = _env(start="target")
    time_step = env.reset()
    assert time_step.observation["position"][0] == pytest.approx(0.5)
    positions = []
    for _ in range(200):
        time_step = env.step(env.task.actions[1])
        positions.append(time_step.observation["position"][0])
        assert not time_step.last()
    assert min(positions) < -0.3


@pytest.mark.parametrize("friction", [0.0, 0.01, 0.05])
def test_friction_is_the_fraction_of_speed_lost_per_control_step(friction):
    env = _env(friction=friction)
    env.reset()
    env.physics.model.opt.gravity[:] = 0  # isolate the damping from the hill
    with env.physics.reset_context():
        env.physics.set_track_state(-np.pi / 6, 1.0)  # valley bottom: the track is level
    start_speed = np.hypot(env.physics.velocity(), env.physics.named.data.qvel["z"][0])
    env.step(env.task.actions[1])
    speed = np.hypot(env.physics.velocity(), env.physics.named.data.qvel["z"][0])
    assert speed / start_speed == pytest.approx(1 - friction, abs=2e-3)


@pytest.mark.parametrize("friction", [-0.01, 0.06])
def test_out_of_range_friction_raises(friction):
    with pytest.raises(ValueError, match=r"\[0.0, 0.05\]"):
        _env(friction=friction)


def test_the_car_stays_on_the_track_and_the_wall_is_inelastic():
    env = _env(friction=0.0, start="target")
    env.reset()
    errors, speeds_at_wall = [], []
    for _ in range(400):
        env.step(env.task.actions[0])  # full backward into the wall
        x = env.physics.position()
        errors.append(abs(env.physics.height() - mountain_car._AMPLITUDE * np.sin(3 * x)))
        if x < -1.19:
            speeds_at_wall.append(abs(env.physics.velocity()))
    assert max(errors) < 0.01
    assert speeds_at_wall and min(speeds_at_wall) < 0.05
