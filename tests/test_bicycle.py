"""The bicycle: the benchmark's geometry and self-stability, the LSPI task, the exact model."""

import json

import numpy as np
import pytest

from aipol_mj import suite
from aipol_mj.model import TransitionModel
from aipol_mj.suite import bicycle

_DEFAULT_SPEED = 10 / 3.6
_FALL = np.pi / 15
# Eigenvalues (1/s) of the benchmark's linear model at 5 m/s (Meijaard et al. 2007, Table 2):
# castor, weave and capsize.
_CASTOR_5, _WEAVE_5, _CAPSIZE_5 = -14.0784, complex(-0.7753, 4.4649), -0.3229


def _flat(observation) -> np.ndarray:
    return np.concatenate([np.ravel(v) for v in observation.values()])


def _steer_into_the_fall(observation) -> int:
    """Steer towards theta* = 3 omega + 0.3 d(omega)/dt, bang-bang on the handlebar torque."""
    target = 3.0 * observation["tilt"][0] + 0.3 * observation["tilt_rate"][0]
    error = target - observation["handlebar"][0] - 0.1 * observation["handlebar_rate"][0]
    return 1 if error > 0.02 else (0 if error < -0.02 else 4)  # LSPI rows: right, left, neutral


def _ride(env, policy, steps: int) -> tuple[int, np.ndarray]:
    """Steps taken before the episode ended (or ``steps``), and the observations along."""
    time_step = env.reset()
    observations = [_flat(time_step.observation)]
    for step in range(1, steps + 1):
        time_step = env.step(env.task.actions[policy(time_step.observation)])
        observations.append(_flat(time_step.observation))
        if time_step.last():
            return step, np.array(observations)
    return steps, np.array(observations)


def _inertia(physics, bodies) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and inertia (world axes, about that centre) of rigidly joined bodies."""
    named = physics.named
    masses = np.array([named.model.body_mass[b] for b in bodies])
    centres = np.array([named.data.xipos[b] for b in bodies])
    centre = masses @ centres / masses.sum()
    inertia = np.zeros((3, 3))
    for body, mass, position in zip(bodies, masses, centres - centre, strict=True):
        rotation = named.data.ximat[body].reshape(3, 3)
        inertia += rotation @ np.diag(named.model.body_inertia[body]) @ rotation.T
        inertia += mass * (position @ position * np.eye(3) - np.outer(position, position))
    return masses.sum(), centre, inertia


def _kicked(speed: float) -> bicycle.Physics:
    physics = bicycle.Physics.from_xml_string(*bicycle.get_model_and_assets())
    physics.coast()
    physics.set_rolling_state(tilt_rate=0.5, speed=speed)
    return physics


# The benchmark bicycle --------------------------------------------------------------------


def test_geometry_masses_and_inertias_are_the_benchmarks():
    physics = bicycle.benchmark_physics()
    physics.set_rolling_state(speed=0.0)
    named = physics.named
    np.testing.assert_allclose(named.model.geom_size["rear_tyre"][[0, 2]], 0.3)
    np.testing.assert_allclose(named.model.geom_size["front_tyre"][[0, 2]], 0.35)
    # Wheel hubs over the contacts (wheelbase 1.02 m); the steer axis tilted back pi/10 meets
    # the ground 0.08 m (the trail) ahead of the front contact.
    np.testing.assert_allclose(named.data.xpos["rear_wheel"], [0, 0, 0.3], atol=1e-9)
    np.testing.assert_allclose(named.data.xpos["front_wheel"], [1.02, 0, 0.35], atol=1e-9)
    axis = named.data.xaxis["steer"]
    assert np.arccos(abs(axis[2])) == pytest.approx(np.pi / 10, abs=1e-6)
    anchor = named.data.xanchor["steer"]
    assert anchor[0] - anchor[2] * axis[0] / axis[2] - 1.02 == pytest.approx(0.08, abs=1e-5)
    # In MuJoCo's z-up frame (y left) the benchmark's products of inertia Ixz change sign.
    bodies = {
        ("rear_frame", "rider"): (85, [0.3, 0, 0.9], [[9.2, 0, -2.4], [0, 11, 0], [-2.4, 0, 2.8]]),
        ("front_frame",): (
            4, [0.9, 0, 0.7], [[0.05892, 0, 0.00756], [0, 0.06, 0], [0.00756, 0, 0.00708]]
        ),
        ("rear_wheel",): (2, [0, 0, 0.3], np.diag([0.0603, 0.12, 0.0603])),
        ("front_wheel",): (3, [1.02, 0, 0.35], np.diag([0.1405, 0.28, 0.1405])),
    }
    for names, (mass, centre, inertia) in bodies.items():
        actual = _inertia(physics, names)
        assert actual[0] == pytest.approx(mass), names
        np.testing.assert_allclose(actual[1], centre, atol=1e-9, err_msg=str(names))
        np.testing.assert_allclose(actual[2], inertia, atol=1e-5, err_msg=str(names))


def test_the_task_model_centred_is_the_benchmark_model():
    task = bicycle.Physics.from_xml_string(*bicycle.get_model_and_assets())
    welded = bicycle.benchmark_physics()
    for physics in (task, welded):
        physics.set_rolling_state(speed=0.0)
    assert task.named.model.body_subtreemass["rear_frame"] == pytest.approx(94.0)
    np.testing.assert_allclose(task.data.subtree_com[1], welded.data.subtree_com[1], atol=1e-12)
    assert task.named.model.body_mass["rider"] == pytest.approx(60.0)


def test_linearized_modes_at_5_m_s_are_the_benchmarks():
    castor, weave, _, capsize = bicycle.lean_steer_eigenvalues(5.0)
    assert castor.real == pytest.approx(_CASTOR_5, rel=0.05) and castor.imag == 0
    assert abs(weave.imag) == pytest.approx(_WEAVE_5.imag, rel=0.03)
    assert weave.real == pytest.approx(_WEAVE_5.real, abs=0.1)
    assert capsize.real == pytest.approx(_CAPSIZE_5, abs=0.05) and capsize.imag == 0


def test_self_stable_at_5_m_s_a_roll_rate_kick_dies_out():
    physics = _kicked(5.0)
    largest = 0.0
    for _ in range(int(round(10.0 / physics.timestep()))):
        physics.step()
        largest = max(largest, abs(physics.tilt()))
    assert largest > np.radians(1.0)  # the kick does lean it, and then ...
    assert abs(physics.tilt()) < np.radians(1.0)  # ... it rights itself
    assert physics.forward_speed() == pytest.approx(5.0, rel=0.02)


def test_unstable_at_3_m_s_the_same_kick_makes_it_fall():
    physics = _kicked(3.0)
    for _ in range(int(round(10.0 / physics.timestep()))):
        physics.step()
        if physics.has_fallen():
            break
    assert physics.has_fallen() and physics.data.time < 10.0


# The task ---------------------------------------------------------------------------------


def test_random_controller_falls_from_upright_and_speed_is_held_while_up():
    fall_steps, upright = [], []
    for seed in range(20):
        env = suite.load("bicycle", "balance", task_kwargs={"random": seed, "start": "target"})
        rng = np.random.default_rng(seed)
        steps, observations = _ride(env, lambda _, rng=rng: rng.integers(5), steps=30_000)
        assert steps < 30_000 and abs(observations[-1, 0]) > _FALL
        fall_steps.append(steps)
        upright.append(observations[:-1])
    median = float(np.median(fall_steps))
    print(f"random controller from upright: median fall after {median:.0f} steps")
    assert 50 <= median <= 2000
    speed = np.concatenate(upright)[:, 4]
    assert np.all(np.abs(speed / _DEFAULT_SPEED - 1) < 0.05), (speed.min(), speed.max())


def test_neutral_action_from_upright_falls():
    env = suite.load("bicycle", "balance", task_kwargs={"random": 0, "start": "target"})
    steps, observations = _ride(env, lambda _: 4, steps=3000)
    assert steps < 3000 and abs(observations[-1, 0]) > _FALL


def test_steering_into_the_fall_balances_for_60_seconds():
    env = suite.load("bicycle", "balance", task_kwargs={"random": 0})
    steps, observations = _ride(env, _steer_into_the_fall, steps=6000)
    assert steps == 6000
    print(f"steering into the fall: up for 60 s, largest lean {abs(observations[:, 0]).max():.3f}")
    assert np.all(np.abs(observations[:, 0]) < 0.1)


def test_random_starts_lie_in_their_box_and_can_be_saved():
    env = suite.load("bicycle", "balance", task_kwargs={"random": 1, "start": "random"})
    for _ in range(4):
        steps, observations = _ride(env, _steer_into_the_fall, steps=1000)
        tilt, tilt_rate, handlebar, handlebar_rate = observations[0, :4]
        assert abs(tilt) <= 0.05 and abs(handlebar) <= 0.05
        assert abs(tilt_rate) <= 0.1 + 1e-9 and abs(handlebar_rate) <= 0.2 + 1e-9
        assert observations[0, 4] == pytest.approx(_DEFAULT_SPEED)
        assert steps == 1000


def test_observation_reads_back_the_rolling_state_without_slip():
    physics = bicycle.Physics.from_xml_string(*bicycle.get_model_and_assets())
    state = dict(tilt=0.1, tilt_rate=-0.3, handlebar=0.2, handlebar_rate=0.4, speed=4.0,
                 heading=0.7)
    physics.set_rolling_state(**state)
    readings = (physics.tilt(), physics.tilt_rate(), physics.handlebar_angle(),
                physics.handlebar_rate(), physics.forward_speed(), physics.heading())
    np.testing.assert_allclose(readings, list(state.values()), atol=1e-9)
    assert physics.data.ncon == 2
    # The tyres' material points at the contacts rest, up to the ellipsoid tyre's contact
    # lying a fraction of a millimetre off the knife edge the state is solved for.
    for contact in physics.data.contact:
        velocity = physics.data.efc_vel[contact.efc_address : contact.efc_address + 3]
        np.testing.assert_allclose(velocity, 0.0, atol=1e-4)


def test_signs_are_to_the_right():
    env = suite.load("bicycle", "balance", task_kwargs={"random": 0})
    env.reset()
    physics = env.physics
    for _ in range(20):  # a torque to the right steers right, turns right, leans left first
        env.step([2.0, 0.0])
    assert physics.handlebar_angle() > 0 and physics.heading() > 0 and physics.tilt() < 0
    env.reset()
    for _ in range(5):
        env.step([0.0, 0.02])
    lateral = physics.named.data.xmat["rear_frame"].reshape(3, 3)[:, 1]
    offset = physics.named.data.xpos["rider"] - physics.named.data.xipos["rear_frame"]
    assert physics.rider_displacement() > 0.005 and offset @ lateral < -0.005  # y is left


def test_action_sets():
    lspi = suite.load("bicycle", "balance").task
    np.testing.assert_array_equal(
        lspi.actions, [[-2, 0], [2, 0], [0, -0.02], [0, 0.02], [0, 0]]
    )
    full = suite.load("bicycle", "balance", task_kwargs={"actions": "full"}).task
    assert len(full.actions) == 9 == len(full.ACTION_NAMES) == len({tuple(a) for a in full.actions})
    assert len(lspi.ACTION_NAMES) == 5 and lspi.noise_dim == 1


def test_noise_is_seeded_uniform_on_the_rider_target():
    task = suite.load("bicycle", "balance", task_kwargs={"random": 5}).task
    noise = task.sample_noise((2000,))
    assert noise.shape == (2000, 1) and np.all(np.abs(noise) <= 0.02) and noise.std() > 0.01
    ctrl = task.control(task.actions[[2, 4]], noise[:2])
    np.testing.assert_array_equal(ctrl[:, 1], task.actions[[2, 4], 1] + noise[:2, 0])
    np.testing.assert_array_equal(ctrl[:, 2], _DEFAULT_SPEED / 0.3)
    again = suite.load("bicycle", "balance", task_kwargs={"random": 5}).task
    np.testing.assert_array_equal(again.sample_noise((2000,)), noise)


# The rider observed ------------------------------------------------------------------------


def _rider_env(seed: int = 0, observe_rider: bool = True):
    return suite.load("bicycle", "balance", task_kwargs={
        "random": seed, "observe_rider": observe_rider, "time_limit": 1e6})


def test_observing_the_rider_adds_its_slide_position_and_velocity():
    env = _rider_env()
    task = env.task
    assert list(env.reset().observation) == [*bicycle.BicycleObservation.KEYS, "rider",
                                             "rider_rate"]
    np.testing.assert_array_equal(task.feature_columns(), [0, 1, 2, 3, 6, 7])
    np.testing.assert_array_equal(task.observation_symmetry(), [-1, -1, -1, -1, 1, -1, -1, -1])
    low, high = task.observation_bounds()
    assert low.shape == high.shape == (8,) and np.all(low[6:] < 0) and np.all(high[6:] > 0)
    rng = np.random.default_rng(0)
    moved = 0.0
    for _ in range(60):
        observation = env.step(task.actions[rng.integers(len(task.actions))]).observation
        assert observation["rider"][0] == env.physics.named.data.qpos["rider"][0]
        assert observation["rider_rate"][0] == env.physics.named.data.qvel["rider"][0]
        assert observation["rider_rate"][0] == env.physics.rider_rate()
        moved = max(moved, abs(observation["rider"][0]))
    assert moved > 0.002  # the slide moves under the lean actions and the noise
    # Off (the default), the observation and the features are the paper's bicycle's.
    plain = _rider_env(observe_rider=False)
    assert len(plain.reset().observation) == 6 and len(plain.task.feature_columns()) == 4


def test_observing_the_rider_changes_neither_the_physics_nor_the_seeding():
    rider, plain, again = _rider_env(3), _rider_env(3, observe_rider=False), _rider_env(3)
    for env in (rider, plain, again):
        env.reset()
    rng = np.random.default_rng(3)
    for _ in range(100):
        action = rider.task.actions[rng.integers(5)]
        steps = [_flat(env.step(action).observation) for env in (rider, plain, again)]
        np.testing.assert_array_equal(steps[0][:6], steps[1])
        np.testing.assert_array_equal(steps[0], steps[2])


def test_the_rider_mirrors_with_the_lean():
    """From mirrored states, mirrored actions and noise give the mirrored observations."""
    envs = [_rider_env(), _rider_env()]
    signs = envs[0].task.observation_symmetry()
    rng = np.random.default_rng(2)
    pushes = rng.integers(0, 5, 8)
    for env, sign in zip(envs, (1.0, -1.0), strict=True):
        env.reset()
        with env.physics.reset_context():
            env.physics.set_rolling_state(tilt=0.02 * sign, tilt_rate=-0.05 * sign,
                                          handlebar=0.03 * sign)
    noise = rng.uniform(-0.02, 0.02, (len(pushes), 1))
    for action, w in zip(envs[0].task.actions[pushes], noise, strict=True):
        for env, sign in zip(envs, (1.0, -1.0), strict=True):
            env.physics.set_control(env.task.control(sign * action, sign * w))
            env.physics.step(2)  # one control step, the task's noise given, not drawn
    right, left = (env.task.flat_observation(env.physics) for env in envs)
    assert abs(right[6]) > 1e-3  # the rider has moved
    np.testing.assert_allclose(left, signs * right, atol=1e-6)


def test_the_cli_trains_and_evaluates_a_model_free_agent_with_the_rider_observed(tmp_path):
    from aipol_mj.aipol import AIPoL
    from aipol_mj.cli import main

    agent_file = tmp_path / "rider.npz"
    small = ["--set", "q_transitions=3000", "--set", "q_constraints=500", "--set", "n_cds=2"]
    with pytest.warns(UserWarning, match="Q constraints"):  # few, from few transitions
        assert main(["train", "bicycle", "--model-free", "--task-kwarg", "observe_rider=true",
                     *small, "--out", str(agent_file)]) == 0
    agent = AIPoL.load(agent_file)
    np.testing.assert_array_equal(agent.features_.columns, [0, 1, 2, 3, 6, 7])
    records = tmp_path / "runs.json"
    assert main(["evaluate", "--agent", str(agent_file), "--model-free", "--max-steps", "20",
                 "--json", str(records)]) == 0
    assert json.loads(records.read_text())["runs"][0]["steps"] == 20


# The transition model ---------------------------------------------------------------------


def _check_predict_equals_env_step(env, model, n_branches: int, horizon: int) -> None:
    state = model.get_state()
    sequences = np.random.default_rng(1).integers(0, len(env.task.actions), (n_branches, horizon))
    saved = env.task.random.get_state()
    noise = env.task.sample_noise((n_branches, horizon))  # what the replays below will draw
    env.task.random.set_state(saved)
    predicted = model.predict(state, sequences, noise)
    size = 8 if env.task.observe_rider else 6
    assert predicted.observations.shape == (n_branches, horizon, size)
    for sequence, observations in zip(sequences, predicted.observations, strict=True):
        model.set_state(state)
        replay = [_flat(env.step(env.task.actions[a]).observation) for a in sequence]
        assert np.array_equal(np.array(replay), observations)


@pytest.mark.parametrize("actions, observe_rider", [("lspi", False), ("full", False),
                                                    ("lspi", True)])
def test_predict_equals_env_step_bit_for_bit(actions, observe_rider):
    kwargs = {"random": 0, "actions": actions, "time_limit": 1e6, "observe_rider": observe_rider}
    env = suite.load("bicycle", "balance", task_kwargs=kwargs)
    env.reset()
    model = TransitionModel(env)
    _check_predict_equals_env_step(env, model, n_branches=3, horizon=10)  # from the reset
    steer = {"lspi": {1: 1, 0: 0, 4: 4}, "full": {1: 7, 0: 1, 4: 4}}[actions]
    time_step = env.reset()
    for _ in range(300):  # balanced, far into the episode
        time_step = env.step(env.task.actions[steer[_steer_into_the_fall(time_step.observation)]])
        assert not time_step.last()
    _check_predict_equals_env_step(env, model, n_branches=3, horizon=10)
    n = len(env.task.actions)
    branches = np.stack(np.meshgrid(np.arange(n), np.arange(n), indexing="ij"), -1).reshape(-1, 2)
    prediction = model.predict(model.get_state(), branches, env.task.sample_noise((n * n, 2)))
    size = 8 if observe_rider else 6
    assert prediction.observations.shape == (n * n, 2, size) and not prediction.failed.any()


# Bad input --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"actions": "all"}, "'lspi', 'full'"),
        ({"start": "uniform"}, "'default', 'target', 'random'"),
        ({"time_limit": 0.0}, "time_limit"),
        ({"time_limit": float("nan")}, "time_limit"),
        ({"speed": 0.1}, r"speed must lie in \[0.5, 10.0\]"),
        ({"speed": 20.0}, r"speed must lie in \[0.5, 10.0\]"),
        ({"observe_rider": "yes"}, "observe_rider must be True or False"),
    ],
)
def test_bad_task_kwargs_raise_naming_what_is_valid(kwargs, match):
    with pytest.raises(ValueError, match=match):
        suite.load("bicycle", "balance", task_kwargs=kwargs)


def test_noise_of_the_wrong_shape_raises():
    env = suite.load("bicycle", "balance", task_kwargs={"random": 0})
    env.reset()
    task = env.task
    with pytest.raises(ValueError, match=r"noise must have shape \(4, 1\)"):
        task.control(task.actions[:4], np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"\(\.\.\., 2\)"):
        task.control(np.zeros(3))
    model = TransitionModel(env)
    with pytest.raises(ValueError, match=r"noise must have shape"):
        model.predict(model.get_state(), np.zeros((2, 3), int), noise=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="timestep"):
        bicycle.benchmark_physics(timestep=-0.01)
