"""Any dm_control goal task AIPoL-ready in one call, defaults that cannot degenerate."""

import logging

import numpy as np
import pytest
from dm_control import suite as dm_suite

from aipol_mj import suite
from aipol_mj.aipol import AIPoL, AIPoLConfig, dm_control_recipes
from aipol_mj.aipol.cd import stage as cd_stage
from aipol_mj.aipol.planning.greedy import ValueGreedyPolicy
from aipol_mj.model import TransitionModel
from aipol_mj.suite import dm_control_tasks
from aipol_mj.suite.dm_control_tasks import (
    MAX_PRODUCT_ACTIONS,
    AIPoLTask,
    default_actions,
    joint_target,
)
from aipol_mj.suite.environment import neutral_action

_TINY = dict(n_cds=2, cd_length=20, cd_controller="random", u_features="quadratic", u_C=1.0)


def _constant(rows):
    return np.zeros(len(rows))


# 1. One call for a stock task --------------------------------------------------------------

def test_a_stock_env_is_made_ready_in_one_call_keeping_its_timestep_and_limit():
    stock = dm_suite.load("ball_in_cup", "catch", task_kwargs={"random": 0})
    env = AIPoLTask.from_env(stock, target={"ball_z": 0.335})
    assert env.control_timestep() == stock.control_timestep() == 0.02
    assert env._step_limit == stock._step_limit == 1000
    assert isinstance(env.task, AIPoLTask) and env.task.inner is stock.task
    env.task.start = "target"
    env.reset()
    assert env.physics.named.data.qpos["ball_z"] == pytest.approx(0.335)


def test_a_stock_env_without_a_target_is_told_the_exact_call():
    with pytest.raises(ValueError, match=r"AIPoLTask.from_env\(env, target=\{'shoulder': 0.0"):
        AIPoLTask.from_env(dm_suite.load("reacher", "easy"))


def test_a_joint_target_puts_the_named_joints_there_at_rest():
    env = suite.load("dm_control/finger", "spin", task_kwargs={"random": 0, "start": "target"},
                     target=joint_target({"hinge": 0.5}, perturbation=0.01))
    env.reset()
    assert abs(env.physics.named.data.qpos["hinge"] - 0.5) <= 0.01
    assert not env.physics.data.qvel.any()


def test_any_stock_task_loads_given_its_target_and_without_one_is_told_how():
    with pytest.raises(ValueError, match=r"suite.load\('dm_control/finger', 'spin', target=\{"):
        suite.load("dm_control/finger", "spin")
    env = suite.load("dm_control/finger", "spin", target={"hinge": 0.0},
                     task_kwargs={"random": 0})
    assert env.control_timestep() == dm_suite.load("finger", "spin").control_timestep()
    assert set(env.task.estimated_bounds) == {"position", "velocity", "touch"}


def test_the_goal_tasks_load_without_a_target_and_start_in_their_goal():
    names = [f"{d[len('dm_control/'):]}/{t}" for d, t in suite.DM_CONTROL_TASKS]
    for name in ("point_mass/easy", "reacher/easy", "reacher/hard", "ball_in_cup/catch"):
        assert name in names
        env = suite.load("dm_control/" + name.split("/")[0], name.split("/")[1],
                         task_kwargs={"random": 1, "start": "target"})
        env.reset()
        step = env.step(env.task.actions[neutral_action(env.task.actions)])
        assert step.reward > 0.99, name


# 2-3. Observation entries by key -------------------------------------------------------------

def test_bounds_symmetries_and_features_by_observation_key():
    stock = dm_suite.load("point_mass", "easy", task_kwargs={"random": 0})
    env = AIPoLTask.from_env(
        stock, target={"root_x": 0.0, "root_y": 0.0}, bounds={"position": (-0.3, 0.3)},
        symmetries=[{"position": [-1, 1], "velocity": [-1, 1]},
                    {"position": [1, -1], "velocity": [1, -1]},
                    {"position": -1, "velocity": -1}],
        features=("velocity",),
    )
    task = env.task
    assert np.array_equal(task.bounds_by_key()["position"][0], [-0.3, -0.3])
    assert list(task.estimated_bounds) == ["velocity"]
    low, high = task.estimated_bounds["velocity"]
    assert np.allclose(low, -high)  # the mirrored entries: centred bounds
    assert [s.tolist() for s in task.observation_symmetries()] == [
        [-1, 1, -1, 1], [1, -1, 1, -1], [-1, -1, -1, -1]]
    assert task.feature_columns().tolist() == [2, 3]
    with pytest.raises(ValueError, match="valid: 'position', 'velocity'"):
        AIPoLTask.from_env(stock, target={"root_x": 0.0}, features=("to_target",))


def test_estimated_bounds_are_logged_in_one_line(caplog):
    with caplog.at_level(logging.INFO, logger="aipol_mj"):
        suite.load("dm_control/finger", "spin", target={"hinge": 0.0})
    lines = [r.getMessage() for r in caplog.records if "estimated" in r.getMessage()]
    assert len(lines) == 1 and "velocity [" in lines[0]


def test_the_estimate_leaves_the_env_episodes_unchanged():
    a = dm_suite.load("reacher", "easy", task_kwargs={"random": 5})
    b = dm_suite.load("reacher", "easy", task_kwargs={"random": 5})
    env = AIPoLTask.from_env(a, target=dm_control_tasks.reacher_on_target)
    first, theirs = env.reset().observation, b.reset().observation
    assert all(np.array_equal(first[k], theirs[k]) for k in theirs)


def test_every_symmetry_is_mirrored_into_u():
    env = suite.load("dm_control/point_mass", "easy", task_kwargs={"random": 0})
    agent = AIPoL(AIPoLConfig.from_flat(**_TINY, cd_mirror=True)).fit(env, seed=0)
    # The CDs as fitted, each mirrored 3 times.
    members = cd_stage.members(agent.counter_demonstrations_, agent.config.cd, env.task)
    assert len(members[0]) == 2 * 4


# 5. Degenerate defaults ----------------------------------------------------------------------

@pytest.mark.parametrize("features", ["rbf", "quadratic"])
def test_cds_that_never_leave_a_stable_goal_are_an_error_naming_the_fix(features):
    env = suite.load("dm_control/point_mass", "easy", target={"root_x": 0.0, "root_y": 0.0},
                     task_kwargs={"random": 0})
    config = AIPoLConfig.from_flat(n_cds=2, cd_length=20, u_features=features, u_C=1.0)
    with pytest.raises(ValueError, match="never leave the target.*cd_controller='random'"):
        AIPoL(config).fit(env, seed=0)


def test_mirroring_a_task_without_symmetry_fails_before_the_cds():
    env = suite.load("dm_control/reacher", "easy", task_kwargs={"random": 0}, symmetries=())
    agent = AIPoL(AIPoLConfig.from_flat(**_TINY, cd_mirror=True))
    with pytest.raises(ValueError, match="cd_mirror=False, or declare one"):
        agent.fit(env, seed=0)
    assert not hasattr(agent, "counter_demonstrations_")


# 6. Greedy ties go to the neutral action ------------------------------------------------------

def test_a_constant_u_greedy_control_returns_the_neutral_action_every_step():
    env = suite.load("dm_control/point_mass", "easy", task_kwargs={"random": 0})
    agent = AIPoL(AIPoLConfig.from_flat(**_TINY, lookahead=2)).fit(env, seed=0)
    agent.set_pseudo_value(_constant)
    neutral = neutral_action(env.task.actions)
    assert neutral != 0
    step = env.reset()
    for _ in range(5):
        assert agent.act(step.observation) == neutral
        step = env.step(env.task.actions[neutral])
    model = TransitionModel(env)
    policy = ValueGreedyPolicy(model, _constant, agent.features_)
    assert policy(model.get_state()) == neutral


def test_random_ties_give_a_constant_u_control_that_moves():
    env = suite.load("dm_control/point_mass", "easy", task_kwargs={"random": 0})
    agent = AIPoL(AIPoLConfig.from_flat(**_TINY)).fit(env, seed=0)
    agent.set_pseudo_value(_constant, ties="random", seed=1)
    step, taken = env.reset(), set()
    for _ in range(10):
        action = agent.act(step.observation)
        taken.add(action)
        step = env.step(env.task.actions[action])
    assert len(taken) > 1


def test_the_pure_control_replaces_the_hand_over_region_too():
    env = suite.load("dm_control/point_mass", "easy", task_kwargs={"random": 0})
    near = dict(_TINY)
    config = AIPoLConfig.from_flat(**_TINY, near_goal=near, near_goal_steps=5)
    agent = AIPoL(config).fit(env, seed=0)
    far = np.full((1, 4), 0.29)
    assert agent._near_threshold != 0.0  # the fitted U's
    agent.set_pseudo_value(_constant)
    assert agent._near_threshold == 0.0  # the constant U's: as high everywhere as at the goal
    assert agent._near_region(far)[0] and agent._switch.is_near(far[0])


# 7. Bounded action sets ------------------------------------------------------------------------

class _Spec:
    def __init__(self, n):
        self.minimum, self.maximum = -np.ones(n), np.ones(n)


def test_the_product_action_set_is_capped_before_it_is_built():
    assert len(default_actions(_Spec(6))) == MAX_PRODUCT_ACTIONS == 729
    with pytest.raises(ValueError, match=r"3\*\*21.*actions='one_at_a_time' \(43 rows\)"):
        default_actions(_Spec(21), "product")
    rows = default_actions(_Spec(21))  # auto: one actuator at a time beyond 6
    assert rows.shape == (43, 21) and not rows[0].any()
    assert np.all(np.count_nonzero(rows, axis=1) <= 1)


def test_memory_estimate_counts_the_greedy_branches():
    small = AIPoLConfig.from_flat(lookahead=1).memory_estimate(4, 729, 0)
    large = AIPoLConfig.from_flat(lookahead=3).memory_estimate(4, 729, 0)
    assert large - small >= 8 * 729**3 * 4


# 9. Recipes as one object ---------------------------------------------------------------------

def test_a_recipe_is_one_object_with_its_config_and_task_half():
    recipe = dm_control_recipes.get("dm_control/cartpole", "swingup")
    assert recipe.config == AIPoLConfig.for_domain("dm_control/cartpole", task="swingup")
    assert recipe.symmetry == (-1.0, 1.0, -1.0, -1.0, -1.0)
    assert recipe.bounds[0][0] == -2.0 and recipe.actions is None
    balance = dm_control_recipes.get("dm_control/cartpole", "balance")
    assert balance.actions == ((-0.3,), (0.0,), (0.3,))
    assert len(dm_control_recipes.get("dm_control/point_mass", "easy").symmetries) == 3
    with pytest.raises(ValueError, match="valid"):
        dm_control_recipes.get("dm_control/finger", "spin")
