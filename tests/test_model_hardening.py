"""Hardening of the transition model, the suite's state replay and RankSVM."""

import os
import warnings

import numpy as np
import pytest
import sklearn
from sklearn.model_selection import GridSearchCV, GroupKFold

from aipol_mj import suite
from aipol_mj.model import THREADS_PER_CPU, TransitionModel, max_threads, usable_cpus
from aipol_mj.ranking import RankSVM


def _flat(observation) -> np.ndarray:
    return np.concatenate([np.ravel(v) for v in observation.values()])


# Rows of prepared branches ------------------------------------------------------------------


@pytest.fixture(scope="module")
def car():
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    env.reset()
    return env, TransitionModel(env, nthread=1)


@pytest.mark.parametrize("rows", [[-1], [3], [0, 5], [[0, 1]], [0.0], np.array([True, False])])
def test_branch_rows_outside_the_batch_are_refused(car, rows):
    env, model = car
    branches = model.branches(np.array([[0, 1], [1, 1], [2, 0]]))
    with pytest.raises(ValueError, match=r"rows .*\[0, 3\)"):
        branches.predict(model.get_state(), rows)


def test_branch_rows_inside_the_batch_roll_out_those_branches(car):
    env, model = car
    branches = model.branches(np.array([[0, 1], [1, 1], [2, 0]]))
    state = model.get_state()
    whole = branches.predict(state).observations
    assert np.array_equal(branches.predict(state, [2]).observations, whole[[2]])
    assert branches.predict(state, np.array([], dtype=int)).observations.shape[0] == 0


# Thread counts ------------------------------------------------------------------------------


def test_thread_counts_beyond_the_bound_are_refused_before_any_pool():
    env = suite.load("mountain_car", "climb")
    assert max_threads() == THREADS_PER_CPU * usable_cpus()
    with pytest.raises(ValueError, match=rf"nthread .*\[1, {max_threads()}\]"):
        TransitionModel(env, nthread=max_threads() + 1)
    with pytest.raises(ValueError, match="nthread"):
        TransitionModel(env, nthread=1000)
    model = TransitionModel(env, nthread=max_threads())  # the bound itself is valid
    assert model._nthread == max_threads()
    assert TransitionModel(env)._nthread == usable_cpus() <= (os.cpu_count() or 1)


# Exact replay from the physics' own get_state / set_state -----------------------------------


@pytest.mark.parametrize("domain, task", [("mountain_car", "climb"), ("bicycle", "balance"),
                                          ("pendulum", "swingup")])
@pytest.mark.parametrize("restore", ["reset_context", "forward"])
def test_physics_state_replays_bit_for_bit(domain, task, restore):
    env = suite.load(domain, task, task_kwargs={"random": 0, "time_limit": 1e6})
    env.reset()
    actions = env.task.actions
    rng = np.random.default_rng(0)
    for _ in range(300):  # a history of contacts and solver warm starts
        env.step(actions[rng.integers(len(actions))])
    sequence = rng.integers(0, len(actions), 100)

    def run():
        observations = [_flat(env.step(actions[a]).observation) for a in sequence]
        return np.array(observations), env.physics.get_state()

    state, task_random = env.physics.get_state(), env.task.random.get_state()
    first, first_end = run()
    if restore == "reset_context":
        with env.physics.reset_context():
            env.physics.set_state(state)
    else:
        env.physics.set_state(state)
        env.physics.forward()
    env.task.random.set_state(task_random)  # the bicycle's noise on d
    second, second_end = run()
    assert np.array_equal(first, second) and np.array_equal(first_end, second_end)
    # the same vector as the transition model's, which replays through set_state alike
    model = TransitionModel(env, nthread=1)
    assert np.array_equal(model.get_state(), env.physics.get_state())


def test_physics_set_state_takes_dm_controls_vector_and_refuses_others():
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    env.reset()
    physics = env.physics
    legacy = np.concatenate([physics.data.qpos, physics.data.qvel, physics.data.act])
    physics.set_state(legacy)
    assert np.array_equal(physics.data.qpos, legacy[: physics.model.nq])
    full = physics.get_state()
    with pytest.raises(ValueError, match=rf"\({full.size},\).*\({legacy.size},\)"):
        physics.set_state(full[:-1])


# RankSVM: C beyond what the solver resolves, and groups through metadata routing -----------


def _ranking_data(n=120, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 3))
    return X, X @ [1.0, -2.0, 0.5] + 0.1 * rng.normal(size=n)


@pytest.mark.parametrize("kernel", ["linear", "rbf"])
def test_a_C_too_large_to_solve_is_refused_naming_the_range(kernel):
    X, y = _ranking_data()
    with pytest.raises(ValueError, match=r"C=1e\+20 is too large .*C must lie in \(0, "):
        RankSVM(C=1e20, kernel=kernel, gamma=0.5).fit(X, y)
    with pytest.raises(ValueError, match=r"C=1e\+20 is too large"):
        RankSVM(C=1e20, kernel=kernel, gamma=0.5).fit_pairs(X, [(0, 1), (2, 3)])
    # the largest C it names does fit, and ranks
    try:
        RankSVM(C=1e20, kernel=kernel, gamma=0.5).fit(X, y)
    except ValueError as error:
        largest = float(str(error).split("(0, ")[1].split("]")[0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a ConvergenceWarning is fine at such a C
        ranker = RankSVM(C=0.99 * largest, kernel=kernel, gamma=0.5, max_iter=200).fit(X, y)
    assert ranker.score(X, y) > 0.9


def test_a_constant_optimum_on_ordered_rows_warns():
    X, _ = _ranking_data(20)
    X = np.r_[X, X[::-1]]  # two groups whose orders contradict each other exactly
    y = np.r_[-np.arange(20.0), -np.arange(20.0)]
    with pytest.warns(UserWarning, match="rank nothing"):
        RankSVM(C=1.0, gamma=1.0).fit(X, y)


def test_groups_reach_fit_and_score_through_metadata_routing():
    rng = np.random.default_rng(0)
    groups = np.repeat(np.arange(6), 15)
    X = rng.normal(size=(90, 2))
    y = X[:, 0] + 3.0 * groups  # within a group, y follows X[:, 0]; across, the group
    within = 6 * 15 * 14 // 2
    with sklearn.config_context(enable_metadata_routing=True):
        ranker = RankSVM(gamma=1.0).set_fit_request(groups=True).set_score_request(groups=True)
        search = GridSearchCV(ranker, {"C": [1.0]}, cv=GroupKFold(3)).fit(X, y, groups=groups)
    assert search.best_estimator_.n_pairs_ == within
    assert search.best_score_ > 0.9
    # without routing the groups reach the splitter only: every pair across groups is fitted
    plain = GridSearchCV(RankSVM(gamma=1.0), {"C": [1.0]}, cv=GroupKFold(3))
    plain.fit(X, y, groups=groups)
    assert plain.best_estimator_.n_pairs_ > within
