"""The stages' extension points: a planner, a CD generator and a ranker, each plugged in by
one module-level definition and one registry call, fitted, saved, loaded, and acting the same
after the load."""

import dataclasses

import numpy as np
import pytest

from aipol_mj import suite
from aipol_mj.aipol import AIPoL, AIPoLConfig
from aipol_mj.aipol.cd.counterdemo import CounterDemonstration, counter_demonstrations
from aipol_mj.aipol.cd.generators import CD_GENERATORS, register_cd_generator
from aipol_mj.aipol.config import CDOptions, RankerOptions, UOptions
from aipol_mj.aipol.planning.options import PlannerOptions
from aipol_mj.aipol.planning.registry import PLANNERS, register_planner
from aipol_mj.ranking import RANKERS, FittedState, register_ranker

# The three definitions ------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class NeutralOptions(PlannerOptions):
    """The neutral planner has no options."""


class NeutralPlanner:
    """Always the neutral action."""

    def __init__(self, problem):
        self.action = problem.neutral

    def __call__(self, state):
        return self.action


def noisy_target_cds(env, n, length, start, seed):
    """The start state repeated, drifting by small noise: n CDs of ``length`` states."""
    rng = np.random.default_rng(seed)
    target = counter_demonstrations(env, 1, 2, start, seed=seed)[0].observations[0]
    return [CounterDemonstration(
        target + np.cumsum(rng.normal(0.0, 1e-2, (length, len(target))), axis=0), None,
        np.zeros(length - 1, dtype=int), False) for _ in range(n)]


class FixedLinearRanker(FittedState):
    """A fixed linear score: the sum of a row's features, whatever it is fitted on."""

    def __init__(self, C=1.0, gamma=1.0, kernel="linear", random_state=None):
        self.C, self.gamma, self.kernel, self.random_state = C, gamma, kernel, random_state

    def get_params(self, deep=True):
        return dict(C=self.C, gamma=self.gamma, kernel=self.kernel,
                    random_state=self.random_state)

    def fit(self, X, y=None, groups=None):
        self.coef_ = np.ones(np.asarray(X).shape[1])
        return self

    def fit_pairs(self, X, pairs):
        return self.fit(X)

    def check_fitted_state(self):
        if np.asarray(self.coef_).ndim != 1:
            raise ValueError("has a bad 'coef_'")

    def scorer(self):
        coef = np.asarray(self.coef_, dtype=float)
        return lambda rows: np.asarray(rows, dtype=float) @ coef


# The registry calls ---------------------------------------------------------------------------


@pytest.fixture
def neutral_planner():
    register_planner("neutral_only", NeutralPlanner, NeutralOptions)
    yield AIPoLConfig(cd=CDOptions(n_cds=2, length=40), planner=NeutralOptions())
    del PLANNERS["neutral_only"]


@pytest.fixture
def noisy_generator():
    register_cd_generator("noisy_target", noisy_target_cds)
    yield AIPoLConfig(cd=CDOptions(generator="noisy_target", n_cds=2, length=40))
    del CD_GENERATORS["noisy_target"]


@pytest.fixture
def fixed_ranker():
    register_ranker("fixed_linear", FixedLinearRanker)
    yield AIPoLConfig(cd=CDOptions(n_cds=2, length=40),
                      u=UOptions(ranker=RankerOptions(name="fixed_linear")))
    del RANKERS["fixed_linear"]


def _fitted_saved_loaded(config, tmp_path):
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    agent = AIPoL(config).fit(env, seed=0)
    loaded = AIPoL.load(agent.save(tmp_path / "agent.npz"), env=env)
    assert loaded.config == config
    return env, agent, loaded


def _same_actions(env, agent, loaded, steps=25):
    """Both agents act on the same states (bound to one env); their actions, all equal."""
    time_step, actions = env.reset(), []
    while not time_step.last() and len(actions) < steps:
        action = agent.act(time_step.observation)
        assert loaded.act(time_step.observation) == action
        actions.append(action)
        time_step = env.step(agent.actions_[action])
    return actions


def test_a_planner_plugs_in_by_one_definition_and_one_call(neutral_planner, tmp_path):
    env, agent, loaded = _fitted_saved_loaded(neutral_planner, tmp_path)
    assert isinstance(agent._planner, NeutralPlanner) and isinstance(loaded._planner,
                                                                      NeutralPlanner)
    assert agent.config.to_dict()["planner"] == {"name": "neutral_only"}
    assert set(_same_actions(env, agent, loaded)) == {1}  # the car's neutral action


def test_a_cd_generator_plugs_in_by_one_definition_and_one_call(noisy_generator, tmp_path):
    env, agent, loaded = _fitted_saved_loaded(noisy_generator, tmp_path)
    assert all(cd.states is None for cd in agent.counter_demonstrations_)
    observations = np.concatenate([cd.observations for cd in agent.counter_demonstrations_])
    assert np.ptp(observations, axis=0).max() < 1.0  # around the start, not a controller's
    probe = observations[::7]
    np.testing.assert_array_equal(loaded.pseudo_value(probe), agent.pseudo_value(probe))
    _same_actions(env, agent, loaded)


def test_a_ranker_plugs_in_by_one_definition_and_one_call(fixed_ranker, tmp_path):
    env, agent, loaded = _fitted_saved_loaded(fixed_ranker, tmp_path)
    assert type(loaded.u_) is FixedLinearRanker
    probe = agent.counter_demonstrations_[0].observations[::5]
    expected = agent.features_(probe).sum(axis=1)
    np.testing.assert_allclose(agent.pseudo_value(probe), expected)
    np.testing.assert_array_equal(loaded.pseudo_value(probe), agent.pseudo_value(probe))
    _same_actions(env, agent, loaded)
