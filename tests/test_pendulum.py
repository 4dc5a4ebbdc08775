"""Physical properties of the swing-up pendulum."""

import numpy as np

from aipol_mj import suite

_MGL = 1.0 * 9.81 * 0.5


def _energy(env) -> float:
    """Mechanical energy above the hanging rest state, in joules."""
    physics = env.physics
    inertia = physics.named.model.body_inertia["pole"][1] + 1.0 * 0.5**2
    theta_dot = physics.angular_velocity()
    return 0.5 * inertia * theta_dot**2 + _MGL * (np.cos(physics.angle()) + 1)


def _pump(time_step) -> int:
    """Energy pumping: push in the direction of the motion."""
    theta_dot = time_step.observation["velocity"][0]
    return 2 if theta_dot >= 0 else 0


def test_torque_is_about_a_fifth_of_the_gravity_torque():
    env = suite.load("pendulum", "swingup")
    gear = env.physics.named.model.actuator_gear["torque"][0]
    assert 0.15 * _MGL < gear < 0.25 * _MGL


def test_constant_torque_cannot_lift_the_pole():
    env = suite.load("pendulum", "swingup", task_kwargs={"random": 0})
    env.reset()
    for _ in range(400):
        env.step(env.task.actions[2])
        assert not env.physics.is_up()


def test_a_neutral_pendulum_falls_from_upright_and_loses_most_of_its_energy():
    env = suite.load(
        "pendulum", "swingup", task_kwargs={"random": 0, "start": "target", "time_limit": 60}
    )
    env.reset()
    start = _energy(env)
    for _ in range(1000):
        env.step(env.task.actions[1])
    assert not env.physics.is_up()
    assert _energy(env) < 0.1 * start, (_energy(env), start)


def test_energy_pumping_swings_up_within_20_seconds():
    env = suite.load("pendulum", "swingup", task_kwargs={"random": 0, "stop_on_success": True})
    time_step = env.reset()
    steps = 0
    while not time_step.last():
        time_step = env.step(env.task.actions[_pump(time_step)])
        steps += 1
    assert env.task.success and time_step.discount == 0.0
    assert steps * env.control_timestep() < 20.0
    print(f"energy pumping: up after {steps * env.control_timestep():.2f} s")


def test_episode_goes_on_after_success_by_default():
    env = suite.load("pendulum", "swingup", task_kwargs={"random": 0})
    time_step = env.reset()
    steps = 0
    while not time_step.last():
        time_step = env.step(env.task.actions[_pump(time_step)])
        steps += 1
    assert env.task.success
    assert steps == 400 and time_step.discount == 1.0
