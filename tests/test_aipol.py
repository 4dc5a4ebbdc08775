"""The AIPoL agent: learning, acting through dm_control and gymnasium, its file, its targets.

The targets are the paper's, reduced to a few runs (``agents/aipol_targets.py`` measures them
in full): each run trains a fresh agent with its own seed and plays one episode from the
task's standard start.
"""

import zipfile

import gymnasium
import numpy as np
import pytest

from aipol_mj import suite
from aipol_mj.aipol import AIPoL
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.experiments.evaluation import evaluate, run_trials
from aipol_mj.model import TransitionModel

_TASKS = {"mountain_car": "climb", "pendulum": "swingup", "bicycle": "balance"}


def _env(domain, seed=0, **kwargs):
    return suite.load(domain, _TASKS[domain], task_kwargs={"random": seed, **kwargs})


@pytest.fixture(scope="module")
def car():
    """A model-based agent on the mountain car (friction 0.01), Table 1's config."""
    env = _env("mountain_car")
    return AIPoL.for_domain("mountain_car").fit(env, seed=0), env


@pytest.fixture(scope="module")
def car_free():
    env = _env("mountain_car")
    return AIPoL.for_domain("mountain_car", model_free=True).fit(env, seed=0), env


# Reduced targets --------------------------------------------------------------------------


def test_model_based_car_reaches_the_goal_from_the_standard_start():
    result = run_trials("mountain_car", "climb", AIPoLConfig.for_domain("mountain_car"), 3)
    assert result["summary"]["successes"] == 3
    # The optimum from these starts is about 168 steps (agents/aipol_targets.py searches it).
    assert all(run["steps_to_goal"] < 1.3 * 168 for run in result["runs"])
    assert all(run["train_seconds"] > 0 for run in result["runs"])


def test_model_free_car_reaches_the_goal():
    config = AIPoLConfig.for_domain("mountain_car", model_free=True)
    result = run_trials("mountain_car", "climb", config, 3, seed=10)
    assert result["summary"]["successes"] == 3
    assert all(run["q_constraints_available"] >= config.q_constraints for run in result["runs"])


def test_pendulum_swings_up_and_stays_up():
    result = run_trials("pendulum", "swingup", AIPoLConfig.for_domain("pendulum"), 2)
    for run in result["runs"]:
        assert run["success"] and run["stayed_up"]
        assert 1.0 < run["time_to_up"] < 10.0 and run["steps"] == 400  # the whole 20 s


# Learning ---------------------------------------------------------------------------------


def test_u_ranks_the_cd_and_its_start_highest(car):
    agent, _ = car
    (cd,) = agent.counter_demonstrations_
    assert len(cd) == 1000
    u = agent.pseudo_value(cd.observations)
    assert agent.u_.score(agent.features_(cd.observations), -np.arange(1000)) > 0.85
    assert u[:50].mean() > u[-50:].mean()
    assert agent.pseudo_value(cd.observations[None, :3]).shape == (1, 3)


def test_same_seed_same_policy_and_trajectory():
    first = AIPoL.for_domain("pendulum").fit(_env("pendulum"), seed=4)
    second = AIPoL.for_domain("pendulum").fit(_env("pendulum"), seed=4)
    other = AIPoL.for_domain("pendulum").fit(_env("pendulum"), seed=5)
    probe = first.counter_demonstrations_[0].observations[::50]
    assert np.array_equal(first.pseudo_value(probe), second.pseudo_value(probe))
    assert not np.array_equal(first.pseudo_value(probe), other.pseudo_value(probe))
    runs = [evaluate(a, a.env, seed=1, max_steps=60)["episodes"][0] for a in (first, second)]
    timings = {key: runs[0][key] for key in ("decision_us", "decision_mean_us")}
    assert runs[0] == {**runs[1], **timings}


def test_model_free_q_prefers_pushing_along_the_velocity(car_free):
    agent, _ = car_free
    assert agent.q_constraints_available_ >= 500
    states = np.array([[-0.5, 1.5], [-0.5, -1.5], [0.0, 2.0], [-0.9, -2.0]])
    assert agent.q_value(states).shape == (4, 3)
    assert agent.q_value(states).argmax(axis=1).tolist() == [2, 0, 2, 0]


# Acting -----------------------------------------------------------------------------------


def test_policy_is_a_dm_control_policy(car):
    agent, env = car
    time_step = env.reset()
    steps = 0
    while not time_step.last():
        action = agent.policy(time_step)
        assert action.shape == env.action_spec().shape
        time_step = env.step(action)
        steps += 1
    assert env.task.goal_reached(env.task.flat_observation(env.physics)) and steps < 300


def test_act_in_a_gymnasium_loop(car, car_free):
    for agent, _ in (car, car_free):
        env = gymnasium.make("aipol_mj:aipol_mj/MountainCar-v0")
        agent.bind(env.unwrapped)
        observation, _ = env.reset(seed=3)
        terminated = truncated = False
        while not (terminated or truncated):
            observation, _, terminated, truncated, _ = env.step(agent.act(observation))
        assert terminated  # the goal, before the time limit
        agent.bind(_env("mountain_car"))


def test_model_based_act_refuses_an_observation_of_another_env(car):
    agent, env = car
    env.reset()
    with pytest.raises(ValueError, match="does not show this observation"):
        agent.act(np.array([0.3, 1.0]))
    # With an explicit state it plans from there.
    other = _env("mountain_car", seed=9)
    other.reset()
    state = TransitionModel(other).get_state()
    assert agent.act(np.zeros(2), state=state) in (0, 1, 2)


def test_binding_to_another_task_is_refused(car):
    agent, _ = car
    with pytest.raises(ValueError, match="fitted for another task"):
        agent.bind(_env("pendulum"))


def test_the_tail_is_the_neutral_action_with_its_noise_draws():
    config = AIPoLConfig.for_domain("bicycle", tail=3, tail_top=1, noise_samples=2)
    agent = AIPoL(config).fit(_env("bicycle"), seed=0)
    planner = agent._planner
    assert planner.horizon == 2 + 3 and agent.noise_.shape == (2, 5, 1)
    assert agent.actions_[planner.tail_action].tolist() == [0.0, 0.0]
    assert planner.tail_top == 1 and 0 <= agent.act_now() < 5


def test_an_unfitted_agent_says_so():
    with pytest.raises(RuntimeError, match="not fitted yet"):
        AIPoL().act(np.zeros(2))


# The file ---------------------------------------------------------------------------------


def _probe_states(env, count=12):
    model = TransitionModel(env)
    env.reset()
    rng = np.random.default_rng(0)
    states = []
    for _ in range(count):
        for _ in range(5):
            env.step(env.task.actions[rng.integers(3)])
        states.append(model.get_state())
    return states


@pytest.mark.parametrize("fixture", ["car", "car_free"])
def test_save_load_round_trip_acts_alike(fixture, request, tmp_path):
    agent, env = request.getfixturevalue(fixture)
    path = agent.save(tmp_path / "agent")
    assert path.name == "agent.npz"
    with np.load(path, allow_pickle=False) as data:  # plain arrays only
        assert "metadata" in data.files
    loaded = AIPoL.load(path)  # builds its own mountain car
    assert loaded.config == agent.config
    assert loaded.task_signature_["domain"] == "mountain_car"
    states = _probe_states(env)
    loaded.bind(env)
    observations = [env.task.flat_observation(env.physics)]
    for state in states:
        assert agent.act(observations[0], state=state) == loaded.act(observations[0], state=state)
    probe = agent.counter_demonstrations_[0].observations[::97]
    assert np.array_equal(agent.pseudo_value(probe), loaded.pseudo_value(probe))


def test_loading_a_file_of_another_task_is_refused(car, tmp_path):
    path = car[0].save(tmp_path / "car.npz")
    with pytest.raises(ValueError, match="fitted for another task"):
        AIPoL.load(path, env=_env("pendulum"))


def test_truncated_altered_or_foreign_files_are_refused(car, tmp_path):
    path = car[0].save(tmp_path / "car.npz")
    data = path.read_bytes()
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="not a readable AIPoL agent file"):
        AIPoL.load(truncated)

    altered = tmp_path / "altered.npz"
    with zipfile.ZipFile(path) as source, zipfile.ZipFile(altered, "w") as target:
        for item in source.infolist():
            content = source.read(item)
            if item.filename == "ranker/u/dual_coef_.npy":
                content = content[:-8] + np.float64(1.0).tobytes()
            target.writestr(item, content)
    with pytest.raises(ValueError, match="altered"):
        AIPoL.load(altered)

    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, weights=np.zeros(3))
    with pytest.raises(ValueError, match="not a readable AIPoL agent file|not an AIPoL"):
        AIPoL.load(foreign)
    with pytest.raises(ValueError, match="no such agent file"):
        AIPoL.load(tmp_path / "missing.npz")


# Bad input --------------------------------------------------------------------------------


def test_bad_input_names_what_is_wrong():
    with pytest.raises(ValueError, match="no start 'random'; valid: 'default', 'target'"):
        AIPoL(AIPoLConfig(cd_start="random")).fit(_env("mountain_car"))
    with pytest.raises(ValueError, match="cd_length must be an integer >= 2"):
        AIPoL.for_domain("mountain_car", cd_length=1)
    with pytest.raises(ValueError, match="no start 'random'"):
        AIPoL.for_domain("mountain_car", model_free=True, q_start="random").fit(
            _env("mountain_car")
        )
