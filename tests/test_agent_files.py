"""Agent files record what decides the task and every U the agent acts on; the agent's inputs
are checked."""

import inspect
import os
import stat

import numpy as np
import pytest
from test_persistence_errors import _rewrite

from aipol_mj import archive, suite
from aipol_mj.aipol import AIPoL, AIPoLConfig, persistence
from aipol_mj.aipol.cd.counterdemo import observation_symmetry
from aipol_mj.aipol.planning.near_goal import NearGoalSwitch
from aipol_mj.cli import main
from aipol_mj.suite.environment import flat_observation

_CAR = dict(n_cds=2, cd_length=30, noise_samples=1)


def _car_env(friction=None, seed=0):
    kwargs = {"random": seed} if friction is None else {"random": seed, "friction": friction}
    return suite.load("mountain_car", "climb", task_kwargs=kwargs)


@pytest.fixture(scope="module")
def frictionless(tmp_path_factory):
    """A car agent fitted at friction 0 (not the default 0.01), and its file."""
    env = _car_env(friction=0.0)
    agent = AIPoL.for_domain("mountain_car", **_CAR).fit(env, seed=0)
    return agent, agent.save(tmp_path_factory.mktemp("car") / "car.npz")


def _states(n=12, seed=0):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-1.2, 0.5, n), rng.uniform(-1.5, 1.5, n)])


def _decisions(agent, env, states):
    """The agent's actions at ``states`` of ``env``'s car (set through the physics)."""
    env.reset()
    actions = []
    for x, dx in states:
        env.physics.set_track_state(x, dx)
        env.physics.forward()
        actions.append(agent.act(flat_observation(env)))
    return actions


# Task arguments (item 10) -----------------------------------------------------------------


def test_the_file_records_the_task_arguments_and_load_rebuilds_them(frictionless):
    agent, path = frictionless
    assert agent.task_signature_["task_kwargs"]["friction"] == 0.0
    loaded = AIPoL.load(path)  # no env: the file's task, with its friction
    assert loaded.env.task.friction == 0.0
    assert loaded.task_signature_ == agent.task_signature_
    np.testing.assert_array_equal(loaded.pseudo_value(_states()), agent.pseudo_value(_states()))
    # Episode settings may be changed; the random seed too.
    other = AIPoL.load(path, task_kwargs={"random": 3, "start": "uniform", "time_limit": 5.0})
    assert other.env.task.friction == 0.0 and other.env.task.start == "uniform"


def test_another_tasks_env_is_refused_naming_the_files_value_then_the_envs(frictionless):
    _, path = frictionless
    with pytest.raises(ValueError, match=r"friction 0\.0 in the file, 0\.01 in this env\.$"):
        AIPoL.load(path, env=_car_env())
    with pytest.raises(ValueError, match=r"friction 0\.0 in the file, 0\.02 in this env"):
        AIPoL.load(path, task_kwargs={"friction": 0.02})
    with pytest.raises(ValueError, match="an env or the task_kwargs"):
        AIPoL.load(path, env=_car_env(0.0), task_kwargs={"random": 1})


def test_a_mismatch_names_the_agents_task_first_then_the_envs(frictionless):
    agent, path = frictionless
    pendulum = suite.load("pendulum", "swingup")
    with pytest.raises(ValueError) as caught:
        AIPoL.load(path, env=pendulum)
    text = str(caught.value)
    assert "task aipol_mj.suite.mountain_car.Climb in the file, " \
           "aipol_mj.suite.pendulum.SwingUp in this env" in text
    assert "control timestep 0.02 s in the file, 0.05 s in this env" in text
    with pytest.raises(ValueError, match="Climb for the agent, aipol_mj.suite.pendulum.SwingUp "
                                         "in this env"):
        agent.bind(pendulum)


def test_the_bicycles_speed_and_action_set_are_recorded_and_rebuilt():
    env = suite.load("bicycle", "balance", task_kwargs={"speed": 3.0, "actions": "full"})
    signature = persistence.task_signature(env)
    assert signature["task_kwargs"]["speed"] == 3.0
    assert signature["task_kwargs"]["actions"] == "full"
    rebuilt = persistence.load_env(signature, "bicycle.npz")
    assert rebuilt.task.speed == 3.0 and len(rebuilt.task.actions) == 9
    with pytest.raises(ValueError, match=r"actions 'full' in the file, 'lspi' in this env; "
                                         r"speed 3\.0 in the file, 2\.77+ in this env"):
        persistence.check_compatible(
            signature, persistence.task_signature(suite.load("bicycle", "balance")), "b.npz"
        )


@pytest.mark.parametrize("domain, task", [*suite.ALL_TASKS, *suite.REFERENCE_TASKS,
                                          ("dm_control/cartpole", "swingup")])
def test_every_argument_of_a_suite_task_is_recorded(domain, task):
    env = suite.load(domain, task)
    arguments = persistence.task_signature(env)["task_kwargs"]
    factory, extra = persistence._task_factory(domain, task)
    expected = set(inspect.signature(factory).parameters) - {"random", "environment_kwargs"}
    assert set(arguments) == expected | set(extra)
    signature = persistence.task_signature(env)
    rebuilt = persistence.load_env(signature, f"{task}.npz")
    assert persistence.task_signature(rebuilt) == signature


def test_a_file_without_task_arguments_loads_with_the_defaults_and_acts_the_same(tmp_path):
    env = _car_env()
    agent = AIPoL.for_domain("mountain_car", **_CAR).fit(env, seed=1)
    new = agent.save(tmp_path / "new.npz")
    # The layout written on 7bfa6f4: a task signature without 'task_kwargs'.
    old = _rewrite(new, tmp_path / "old.npz", lambda d, c: d["task"].pop("task_kwargs"))
    loaded = AIPoL.load(old)
    assert "task_kwargs" not in loaded.task_signature_
    assert loaded.env.task.friction == 0.01
    states = _states(8, seed=2)
    assert _decisions(loaded, loaded.env, states) == _decisions(agent, env, states)
    # Such a file binds to any friction, as before (it cannot say which it was fitted for).
    assert AIPoL.load(old, env=_car_env(friction=0.03)).env.task.friction == 0.03


def test_bad_task_arguments_in_a_file_are_refused(frictionless, tmp_path):
    _, path = frictionless

    def edit(d, c):
        d["task"]["task_kwargs"]["friction"] = {"evil": 1}

    broken = _rewrite(path, tmp_path / "bad.npz", edit)
    with pytest.raises(ValueError, match="task argument 'friction'"):
        AIPoL.load(broken)


# The near-goal agent's rankers (item 2) -----------------------------------------------------


def test_a_near_goal_agent_with_an_ensemble_saves_and_loads(tmp_path):
    near = dict(n_cds=3, cd_length=30, cd_start="target", cd_controller="random",
                cd_mirror=True, u_features="quadratic", u_C=1.0, lookahead=1, hold=1, tail=5,
                u_ensemble=2)
    config = AIPoLConfig.for_domain("dm_control/cartpole", task="swingup", n_cds=2,
                                    cd_length=40, near_goal=near, near_goal_steps=5)
    env = suite.load("dm_control/cartpole", "swingup", task_kwargs={"random": 0})
    agent = AIPoL(config).fit(env, seed=0)
    assert len(agent.near_goal_.u_members_) == 2
    loaded = AIPoL.load(agent.save(tmp_path / "near.npz"))
    states = np.stack([cd.observations[5] for cd in agent.near_goal_.counter_demonstrations_])
    np.testing.assert_array_equal(loaded.near_goal_.pseudo_value(states),
                                  agent.near_goal_.pseudo_value(states))
    assert loaded._near_threshold == agent._near_threshold
    with pytest.raises(ValueError, match=r"needs the rankers \['near_u', 'near_u_1'\]"):
        AIPoL.load(_rewrite(tmp_path / "near.npz", tmp_path / "cut.npz",
                            lambda d, c: d["rankers"].pop("near_u_1")))


# File modes (item 5) ------------------------------------------------------------------------


def test_writing_over_a_file_keeps_its_mode_and_a_new_file_gets_the_umasks(tmp_path,
                                                                           frictionless):
    private = tmp_path / "private.npz"
    archive.write_npz(private, {"a": np.zeros(2)})
    private.chmod(0o600)
    archive.write_npz(private, {"a": np.ones(2)})
    assert stat.S_IMODE(private.stat().st_mode) == 0o600
    agent, _ = frictionless
    saved = tmp_path / "agent.npz"
    previous = os.umask(0o022)
    try:
        agent.save(saved)
        assert stat.S_IMODE(saved.stat().st_mode) == 0o644
        saved.chmod(0o640)
        agent.save(saved)
    finally:
        os.umask(previous)
    assert stat.S_IMODE(saved.stat().st_mode) == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["agent.npz", "private.npz"]


# The known region of mirrored CDs (item 11) -------------------------------------------------


def test_the_known_region_holds_the_mirrored_cds_so_u_stays_symmetric():
    env = suite.load("pendulum", "swingup", task_kwargs={"random": 0})
    config = AIPoLConfig.for_domain("pendulum", n_cds=2, cd_length=40, cd_mirror=True,
                                    u_unknown=3.0, noise_samples=1)
    agent = AIPoL(config).fit(env, seed=0)
    signs = observation_symmetry(env.task)
    states = np.concatenate([cd.observations for cd in agent.counter_demonstrations_])
    mirrored = states * signs
    acted = agent.pseudo_value(states), agent.pseudo_value(mirrored)
    spread = np.ptp(acted[0])
    assert spread > 0
    np.testing.assert_allclose(acted[0], acted[1], atol=1e-6 * spread)
    # At a mirrored CD state the weight of the known region is 1: U is the fitted U there.
    scorer = agent._u_scorer
    assert np.allclose(scorer.nearest_sq(agent.features_(mirrored)), 0.0, atol=1e-12)


# The near-goal switch (item 12) -------------------------------------------------------------


class _Planner:
    def __init__(self, action):
        self.action, self.resets = action, 0

    def __call__(self, state):
        return self.action

    def reset(self):
        self.resets += 1


def test_the_switch_resets_whichever_planner_takes_over():
    far, near = _Planner(0), _Planner(1)
    switch = NearGoalSwitch(far, near, lambda obs: obs[:, 0] > 0)
    steps = [-1.0, 1.0, 1.0, -1.0, 1.0]
    actions = [switch(np.zeros(1), np.array([x])) for x in steps]
    assert actions == [0, 1, 1, 0, 1]
    assert near.resets == 2  # each time it took over again, not while it kept acting
    assert far.resets == 1


# set_pseudo_value and save (item 13) --------------------------------------------------------


def test_an_agent_acting_on_a_replaced_u_is_not_saved(frictionless, tmp_path):
    agent, _ = frictionless
    clone = AIPoL.load(frictionless[1])
    clone.set_pseudo_value(lambda rows: -rows[:, 0])
    np.testing.assert_array_equal(clone.pseudo_value(_states()), -clone.features_(_states())[:, 0])
    with pytest.raises(ValueError, match="set_pseudo_value"):
        clone.save(tmp_path / "replaced.npz")
    assert not (tmp_path / "replaced.npz").exists()
    clone.set_pseudo_value(None)
    np.testing.assert_array_equal(clone.pseudo_value(_states()), agent.pseudo_value(_states()))
    assert AIPoL.load(clone.save(tmp_path / "fitted.npz")).env.task.friction == 0.0
    with pytest.raises(ValueError, match="callable"):
        clone.set_pseudo_value(3.0)


# Inputs of pseudo_value, q_value and act (item 20) ------------------------------------------


@pytest.mark.parametrize("observations, words", [
    ([[np.inf, 0.0]], "finite"),
    ([[np.nan, 0.0]], "finite"),
    ([[0.1, 0.0, 0.0]], r"shape \(\.\.\., 2\)"),
    (0.5, r"shape \(\.\.\., 2\)"),
    ([["a", "b"]], "numbers"),
])
def test_pseudo_value_refuses_what_is_not_finite_flat_observations(frictionless, observations,
                                                                    words):
    agent, _ = frictionless
    with pytest.raises(ValueError, match=words):
        agent.pseudo_value(observations)
    assert agent.pseudo_value(np.zeros((0, 2))).shape == (0,)
    assert agent.pseudo_value(np.zeros((3, 4, 2))).shape == (3, 4)


def test_act_and_q_value_refuse_them_too(frictionless):
    agent, _ = frictionless
    with pytest.raises(ValueError, match="finite"):
        agent.act(np.array([np.inf, 0.0]))
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 2\)"):
        agent.act(np.zeros(3))
    env = _car_env()
    free = AIPoL.for_domain("mountain_car", model_free=True, n_cds=2, cd_length=30,
                            q_transitions=2000, q_constraints=100).fit(env, seed=0)
    with pytest.raises(ValueError, match="finite"):
        free.q_value([[0.0, np.nan]])
    with pytest.raises(ValueError, match="finite"):
        free.act(np.array([np.nan, 0.0]))
    assert free.q_value(np.zeros((0, 2))).shape == (0, 3)


# The command line ---------------------------------------------------------------------------


def test_evaluate_with_an_agent_needs_nothing_else_and_runs_the_files_task(frictionless,
                                                                          tmp_path, capsys):
    _, path = frictionless
    out = tmp_path / "runs.json"
    assert main(["evaluate", "--agent", str(path), "--runs", "1", "--max-steps", "5",
                 "--json", str(out)]) == 0
    assert "mountain_car/climb" in capsys.readouterr().out
    # A --task-kwarg that changes the task is refused, naming the file's value and the one asked.
    assert main(["evaluate", "--agent", str(path), "--runs", "1", "--max-steps", "5",
                 "--task-kwarg", "friction=0.02"]) == 2
    assert "friction 0.0 in the file, 0.02 in this env" in capsys.readouterr().err


def test_an_output_that_is_the_agent_file_is_refused_before_any_work(frictionless, tmp_path,
                                                                     capsys):
    _, path = frictionless
    copy = tmp_path / "car.npz"
    copy.write_bytes(path.read_bytes())
    link = tmp_path / "link.json"
    link.symlink_to(copy)
    before = copy.read_bytes()
    for out in (copy, link):
        assert main(["evaluate", "mountain_car", "--agent", str(copy), "--runs", "1",
                     "--json", str(out)]) == 2
        err = capsys.readouterr().err
        assert "is the agent file" in err and err.count("\n") == 1
    video = tmp_path / "car.mp4"
    video.symlink_to(copy)
    assert main(["video", "mountain_car", "climb", "--agent", str(copy), "--out",
                 str(video)]) == 2
    assert "is the agent file" in capsys.readouterr().err
    assert copy.read_bytes() == before
    AIPoL.load(copy)
