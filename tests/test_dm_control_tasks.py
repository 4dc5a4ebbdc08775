"""dm_control's own tasks and a user's own MJCF task, made AIPoL-ready."""

import numpy as np
import pytest
from dm_control import mujoco
from dm_control import suite as dm_suite
from dm_control.rl import control
from dm_control.suite import base

from aipol_mj import suite
from aipol_mj.aipol import AIPoL, AIPoLConfig
from aipol_mj.model import TransitionModel
from aipol_mj.suite.dm_control_tasks import AIPoLTask, default_actions
from aipol_mj.suite.environment import flat_observation, neutral_action

_IDS = [f"{name}/{task}" for name, task in suite.DM_CONTROL_TASKS]


@pytest.mark.parametrize("name, task", suite.DM_CONTROL_TASKS, ids=_IDS)
def test_physics_observations_and_reward_are_dm_controls_own(name, task):
    ours = suite.load(name, task, task_kwargs={"random": 3})
    theirs = dm_suite.load(name.split("/")[1], task, task_kwargs={"random": 3})
    assert ours.control_timestep() == theirs.control_timestep()
    a, b = ours.reset(), theirs.reset()
    rng = np.random.default_rng(0)
    for _ in range(200):
        assert all(np.array_equal(a.observation[k], b.observation[k]) for k in b.observation)
        assert a.reward == b.reward
        action = ours.task.actions[rng.integers(len(ours.task.actions))]
        a, b = ours.step(action), theirs.step(action)
    steps = 1
    while not ours.step(ours.task.actions[0]).last():
        steps += 1
    assert steps + 200 == round(theirs._step_limit)  # dm_control's own time limit


@pytest.mark.parametrize("name, task", suite.DM_CONTROL_TASKS, ids=_IDS)
def test_target_start_is_the_good_state(name, task):
    env = suite.load(name, task, task_kwargs={"random": 0, "start": "target"})
    env.reset()
    assert env.step(env.task.actions[neutral_action(env.task.actions)]).reward > 0.99
    if task == "swingup":  # dm_control's own start hangs down, or anywhere on the circle
        env.task.start = "default"
        rewards = [env.reset() and env.step(env.task.actions[1]).reward for _ in range(5)]
        assert min(rewards) < 0.99


def test_default_actions_scale_to_the_actuator_range():
    class Spec:
        minimum, maximum = np.array([-2.0, 1.0]), np.array([2.0, 3.0])

    actions = default_actions(Spec())
    assert actions.shape == (9, 2)
    assert {tuple(a) for a in actions} >= {(-2.0, 1.0), (0.0, 2.0), (2.0, 3.0)}
    assert suite.load("dm_control/cartpole", "swingup").task.actions.tolist() == [[-1], [0], [1]]
    # The balance task's recipe takes gentler pushes (its reward's control cost).
    assert suite.load("dm_control/cartpole", "balance").task.actions.tolist() == [
        [-0.3], [0.0], [0.3]
    ]
    with pytest.raises(ValueError, match="range"):
        suite.load("dm_control/cartpole", "balance", task_kwargs={"actions": [[-5.0], [5.0]]})


def test_unknown_names_and_kwargs_name_what_is_valid():
    with pytest.raises(ValueError, match="cartpole/balance"):
        suite.load("dm_control/cartpole", "three_poles")
    with pytest.raises(ValueError, match="start"):
        suite.load("dm_control/cartpole", "balance", task_kwargs={"friction": 1})
    with pytest.raises(ValueError, match="'default', 'target'"):
        suite.load("dm_control/cartpole", "balance", task_kwargs={"start": "upright"})


# A user's own MJCF task, made AIPoL-ready as the README shows. ------------------------------

_HINGE = """
<mujoco>
  <option timestep="0.02"/>
  <worldbody>
    <body name="pole">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.05"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.04" mass="0.5"/>
    </body>
  </worldbody>
  <actuator><motor joint="hinge" gear="1" ctrlrange="-1 1" ctrllimited="true"/></actuator>
</mujoco>
"""


class _Hold(base.Task):
    """Keep the pole up: reward cos(angle); starts hanging down."""

    def initialize_episode(self, physics):
        physics.data.qpos[0] = np.pi + 0.1 * self.random.randn()
        super().initialize_episode(physics)

    def get_observation(self, physics):
        angle = physics.data.qpos[0]
        return {"orientation": np.array([np.cos(angle), np.sin(angle)]),
                "velocity": physics.data.qvel.copy()}

    def get_reward(self, physics):
        return float(np.cos(physics.data.qpos[0]))


def _upright(physics, random):
    physics.data.qpos[0] = 0.01 * random.uniform(-1, 1)
    physics.data.qvel[0] = 0.0


def test_a_users_own_task_in_a_few_lines():
    physics = mujoco.Physics.from_xml_string(_HINGE)
    task = AIPoLTask(_Hold(random=0), physics, target=_upright)
    env = control.Environment(physics, task, time_limit=4)
    env.reset()
    model = TransitionModel(env)
    state = model.get_state()
    sequence = np.array([[2, 2, 0, 1, 2]])
    predicted = model.predict(state, sequence).observations[0]
    model.set_state(state)
    for action, expected in zip(sequence[0], predicted, strict=True):
        env.step(env.task.actions[action])
        assert np.array_equal(flat_observation(env), expected)

    config = AIPoLConfig.from_flat(n_cds=1, cd_length=200, u_C=1.0, u_gamma=5.0, lookahead=1)
    agent = AIPoL(config).fit(env, seed=0)
    assert agent.counter_demonstrations_[0].observations[0][0] > 0.99  # started upright
    time_step = env.reset()
    while not time_step.last():
        time_step = env.step(agent.policy(time_step))
    assert np.isfinite(agent.pseudo_value(flat_observation(env)[None])).all()


def test_an_agent_on_a_dm_control_task_saves_and_loads(tmp_path):
    env = suite.load("dm_control/pendulum", "swingup", task_kwargs={"random": 0})
    config = AIPoLConfig.from_flat(n_cds=1, cd_length=50, u_C=1.0, u_gamma=5.0, lookahead=1)
    agent = AIPoL(config).fit(env, seed=0)
    loaded = AIPoL.load(agent.save(tmp_path / "pendulum.npz"))
    assert loaded.env.task.name == ("dm_control/pendulum", "swingup")
    observations = agent.counter_demonstrations_[0].observations
    assert np.array_equal(agent.pseudo_value(observations), loaded.pseudo_value(observations))
    with pytest.raises(ValueError):
        AIPoL.load(tmp_path / "pendulum.npz", env=suite.load("dm_control/cartpole", "balance"))


def test_the_command_line_trains_on_a_dm_control_task(tmp_path, capsys):
    from aipol_mj.cli import main

    out = tmp_path / "pendulum.npz"
    argv = ["train", "dm_control/pendulum", "--task", "swingup", "--out", str(out)]
    assert main([*argv, "--set", "n_cds=2", "--set", "cd_length=50"]) == 0
    assert AIPoL.load(out).env.task.name == ("dm_control/pendulum", "swingup")
    assert main(["train", "dm_control/cartpole", "--out", str(out)]) == 2
    assert "several tasks" in capsys.readouterr().err


@pytest.mark.parametrize(
    "actions, word",
    [([[np.nan], [0.0]], "NaN"), ([[True], [False]], "bool"), (np.empty((0, 1)), "(0, 1)"),
     ([[10**400], [0]], "object"), ([[0.5, 0.5]], "(1, 2)")],
)
def test_bad_action_sets_are_refused(actions, word):
    with pytest.raises(ValueError, match="non-empty") as caught:
        suite.load("dm_control/cartpole", "swingup", task_kwargs={"actions": actions})
    assert word in str(caught.value)


def test_the_random_state_is_the_inner_tasks():
    env = suite.load("dm_control/cartpole", "swingup", task_kwargs={"random": 0})
    replaced = np.random.RandomState(7)
    env.task._random = replaced  # as shimmy reseeds a dm_control task
    assert env.task.inner.random is replaced and env.task.random is replaced


@pytest.mark.parametrize("name, task", suite.DM_CONTROL_TASKS)
def test_shimmy_seeds_the_start_and_passes_check_env(name, task):
    import shimmy  # in the test extra
    from gymnasium.utils.env_checker import check_env

    env = shimmy.DmControlCompatibilityV0(suite.load(name, task))
    check_env(env, skip_render_check=True)  # its determinism check: reset(seed) twice

    def start(seed):
        return np.concatenate([np.ravel(v) for v in env.reset(seed=seed)[0].values()])

    np.testing.assert_array_equal(start(3), start(3))
    assert not np.array_equal(start(3), start(4))
