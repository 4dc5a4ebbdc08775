"""A near-goal agent (``AIPoLConfig.near_goal``): fitted beside the agent, acting near the goal."""

import dataclasses

import numpy as np
import pytest
from test_persistence_errors import _rewrite

from aipol_mj import suite
from aipol_mj.aipol import AIPoL, AIPoLConfig
from aipol_mj.aipol.planning.near_goal import NearGoalSwitch, near_goal_region, near_goal_threshold
from aipol_mj.suite.environment import flat_observation, seed_task

# Small CDs keep the fits fast: a swing-up agent (greedy, 2 CDs) over a balance recipe.
_BALANCE = dict(
    n_cds=6, cd_length=40, cd_start="target", cd_controller="random", cd_mirror=True,
    u_features="quadratic", u_C=1.0, lookahead=2, hold=2, tail=10, tail_top=1,
)
_CONFIG = dict(n_cds=2, cd_length=60, near_goal=_BALANCE, near_goal_steps=10)


def _env(seed=0):
    return suite.load("dm_control/cartpole", "swingup", task_kwargs={"random": seed})


@pytest.fixture(scope="module")
def fitted():
    env = _env()
    config = AIPoLConfig.for_domain("dm_control/cartpole", task="swingup", **_CONFIG)
    return env, AIPoL(config).fit(env, seed=3)


def _actions(agent, env, steps=25):
    seed_task(env, 0)  # the same start, however often env was reset before
    env.reset()
    actions = []
    for _ in range(steps):
        action = agent.act_now()
        actions.append(action)
        env.step(agent.actions_[action])
    return actions


def test_the_near_goal_agent_is_fitted_with_its_own_config_and_bounded_by_its_cds(fitted):
    _, agent = fitted
    near = agent.near_goal_
    assert near.config == AIPoLConfig.from_flat(**_BALANCE)
    assert len(near.counter_demonstrations_) == _BALANCE["n_cds"]
    at_step = [near.pseudo_value(cd.observations[10]) for cd in near.counter_demonstrations_]
    assert agent._near_threshold == pytest.approx(float(np.median(at_step)))
    assert "near_goal" in agent.fit_seconds_


def test_the_near_goal_agent_acts_at_the_goal_and_the_agent_at_the_start(fitted):
    env, agent = fitted
    goal = agent.near_goal_.counter_demonstrations_[0].observations[0]
    env.reset()  # the swing-up's start: the pole hanging
    assert agent._switch.is_near(goal)
    assert not agent._switch.is_near(flat_observation(env))


def test_the_switch_resets_a_planner_with_a_plan_when_it_takes_over_again():
    calls = []

    class Far:
        def __call__(self, state):
            calls.append("far")
            return 0

        def reset(self):
            calls.append("reset")

    switch = NearGoalSwitch(Far(), lambda state: 1, near_goal_region(lambda obs: obs[:, 0], 0.5))
    picked = [switch(None, np.array([x])) for x in (0.0, 1.0, 1.0, 0.0, 0.0)]
    assert picked == [0, 1, 1, 0, 0]
    assert calls == ["far", "reset", "far", "far"]


def test_the_threshold_needs_cds():
    with pytest.raises(ValueError, match="no CDs"):
        near_goal_threshold(lambda x: x[:, 0], [], 5)


def test_same_seed_same_actions_and_a_saved_agent_acts_the_same(fitted, tmp_path):
    env, agent = fitted
    first = _actions(agent, env)
    again = AIPoL(agent.config).fit(_env(), seed=3)
    assert _actions(again, again.env) == first
    loaded = AIPoL.load(agent.save(tmp_path / "agent.npz"), env=_env())
    assert loaded.near_goal_.config == agent.near_goal_.config
    assert loaded._near_threshold == agent._near_threshold
    assert _actions(loaded, loaded.env) == first


def test_a_file_without_the_near_goal_ranker_is_refused(fitted, tmp_path):
    env, agent = fitted
    path = agent.save(tmp_path / "agent.npz")

    def drop(document, contents):
        del document["rankers"]["near_u"]
        for name in [n for n in contents if n.startswith("ranker/near_u/")]:
            del contents[name]

    broken = _rewrite(path, tmp_path / "broken.npz", drop)
    with pytest.raises(ValueError, match="without the ranker 'near_u'"):
        AIPoL.load(broken, env=_env())


@pytest.mark.parametrize(
    "values, words",
    [
        (dict(near_goal={"model_free": True}), "cannot set model_free"),
        (dict(near_goal={"near_goal": _BALANCE}), "cannot set near_goal"),
        (dict(near_goal={"tail": -1}), "near_goal: tail must be an integer >= 0"),
        (dict(near_goal=[1]), "must be None or a dict of AIPoLConfig fields"),
        (dict(near_goal_steps=5), "near_goal_steps=5 with near_goal=None"),
        (dict(model_free=True, near_goal=_BALANCE), "a model-free agent plans nothing"),
        (dict(planner="sampling", planner_options={"to_region": True}), "no near-goal region"),
    ],
)
def test_bad_near_goal_configs_are_refused_by_name(values, words):
    with pytest.raises(ValueError, match=words):
        AIPoLConfig.from_flat(**values)


def test_the_constant_u_control_replaces_every_u_the_agent_reads_where_the_near_one_acts_too(
    fitted,
):
    agent = AIPoL(fitted[1].config).fit(_env(), seed=3)
    goal = agent.near_goal_.counter_demonstrations_[0].observations[0]
    agent.env.reset()
    hanging = flat_observation(agent.env)
    threshold = agent._near_threshold
    assert not agent._switch.is_near(hanging)
    agent.set_pseudo_value(lambda rows: np.zeros(len(rows)))
    # The hand-over region is read on the constant U: its threshold is 0, every state is in.
    assert agent._near_threshold == 0.0
    assert agent._switch.is_near(goal) and agent._switch.is_near(hanging)
    assert np.all(agent.near_goal_.pseudo_value(goal[None]) == 0.0)
    assert np.all(agent.pseudo_value(np.stack([goal, hanging])) == 0.0)
    agent.set_pseudo_value(None)  # back to the fitted U, everywhere
    assert agent._near_threshold == threshold and not agent._switch.is_near(hanging)
    assert agent.pseudo_value(goal) == fitted[1].pseudo_value(goal)
    agent.set_pseudo_value(lambda rows: np.zeros(len(rows)), keep_region=True)
    assert agent._near_threshold == threshold and not agent._switch.is_near(hanging)


def test_the_sampling_planner_aims_at_the_near_goal_region_when_asked():
    config = AIPoLConfig.for_domain(
        "dm_control/cartpole", task="swingup", planner="sampling",
        planner_options={"to_region": True, "sequences": 4, "segments": 2}, **_CONFIG,
    )
    agent = AIPoL(config).fit(_env(), seed=3)
    goal = agent.near_goal_.counter_demonstrations_[0].observations[0]
    agent.env.reset()  # the swing-up's start: the pole hanging
    hanging = flat_observation(agent.env)
    assert agent._planner.region(np.stack([goal, hanging])).tolist() == [True, False]
    plain = AIPoL(dataclasses.replace(config,
                                      planner=dataclasses.replace(config.planner,
                                                                  to_region=False)))
    assert plain.fit(_env(), seed=3)._planner.region is None
