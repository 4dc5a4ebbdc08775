"""Physical properties of the swing-up pendulum, and its best achievable swing-up."""

import importlib
from pathlib import Path

import numpy as np
import pytest

from aipol_mj import suite
from aipol_mj.aipol import AIPoL
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.experiments.evaluation import run_episode

AGENTS_DIR = Path(__file__).resolve().parents[1] / "agents"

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


@pytest.fixture
def optimum(monkeypatch):
    monkeypatch.syspath_prepend(str(AGENTS_DIR))
    return importlib.import_module("aipol_targets").PendulumOptimum


def _pump_time_to_up() -> float:
    env = suite.load("pendulum", "swingup", task_kwargs={"random": 0, "stop_on_success": True})
    time_step, steps = env.reset(), 0
    while not time_step.last():
        time_step = env.step(env.task.actions[_pump(time_step)])
        steps += 1
    # The success step ends the run of 3 up states; time to up counts from its first.
    return (steps - 2) * env.control_timestep()


def test_best_swing_up_beats_energy_pumping_and_needs_several_swings(optimum):
    best = optimum(bins=90, time_limit=6.0).time_to_up()
    assert 2.0 < best <= _pump_time_to_up(), best


def _swing_and_hold(env):
    """Energy control to the upright energy, and a push against the fall near the top."""
    physics = env.physics
    inertia = physics.named.model.body_inertia["pole"][1] + 1.0 * 0.5**2

    def act(time_step) -> int:
        theta, theta_dot = physics.angle(), physics.angular_velocity()
        if np.cos(theta) > np.cos(np.pi / 5):
            return 0 if 6 * theta + 1.5 * theta_dot > 0 else 2
        energy = 0.5 * inertia * theta_dot**2 + _MGL * (np.cos(theta) - 1)  # 0 upright at rest
        return (2 if theta_dot >= 0 else 0) if energy < 0 else (0 if theta_dot >= 0 else 2)

    return act


class _Scripted:
    """A fixed controller with the agent surface `run_episode` uses."""

    def __init__(self, env, controller):
        self.env, self.actions_ = env, env.task.actions
        self._act = controller(env)

    def act_now(self) -> int:
        return self._act(None)


def test_a_start_up_too_fast_to_hold_succeeds_if_it_comes_back_up_and_stays():
    # Uniform seed 1 starts up and moving at 4.4 rad/s towards the top: it is up 3 steps (the
    # task's success) before any torque can stop it, falls, and is swung up again for good.
    env = suite.load("pendulum", "swingup", task_kwargs={"random": 1, "start": "uniform"})
    record = run_episode(_Scripted(env, _swing_and_hold), env, seed=1)
    assert record["time_first_up"] == 0.0
    assert record["success"] and record["stayed_up"]
    assert record["time_to_up"] == pytest.approx(23 * env.control_timestep())


def test_a_run_that_is_up_at_the_end_for_fewer_than_3_steps_fails():
    env = suite.load("pendulum", "swingup", task_kwargs={"random": 1, "start": "uniform"})
    record = run_episode(_Scripted(env, _swing_and_hold), env, seed=1, max_steps=24)
    # Up again at observations 23 and 24 only: two up states, not the three of a success.
    assert not record["stayed_up"] and record["time_to_up"] is None
    assert run_episode(_Scripted(env, _swing_and_hold), env, seed=1, max_steps=25)["stayed_up"]


def test_best_swing_up_from_upright_is_immediate_and_a_too_fast_start_can_come_back(optimum):
    search = optimum(start="target", bins=30, time_limit=1.0)
    assert search.time_to_up(0) == 0.0
    # Uniform seed 1 (above) cannot stay up from its start, but can come back up within 3 s,
    # no later than the scripted controller; in 0.5 s it cannot.
    fast = optimum(start="uniform", bins=30, time_limit=3.0).time_to_up(1)
    assert 0.5 < fast <= 23 * 0.05, fast
    assert optimum(start="uniform", bins=30, time_limit=0.5).time_to_up(1) == float("inf")


def test_the_agent_reads_its_kernel_in_the_papers_units(tmp_path):
    env = suite.load("pendulum", "swingup", task_kwargs={"random": 0})
    config = AIPoLConfig.for_domain("pendulum", feature_units="paper", u_C=1.0, u_gamma=2.2,
                                    n_cds=1, cd_length=300, cd_controller="neutral")
    agent = AIPoL(config).fit(env, seed=0)
    assert agent.features_.dim == 2 and not agent.features_.scaled
    up, hanging = np.array([1.0, 0.0, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0, np.pi])
    assert agent.pseudo_value(up) > agent.pseudo_value(hanging)
    record = run_episode(agent, env, 0, max_steps=20)
    assert record["steps"] == 20
    loaded = AIPoL.load(agent.save(tmp_path / "paper.npz"), env=env)
    assert not loaded.features_.scaled
    states = np.stack([up, hanging, [0.0, 1.0, -3.0, 7.85]])
    assert np.allclose(loaded.pseudo_value(states), agent.pseudo_value(states))
