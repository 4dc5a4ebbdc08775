"""U as the mean of several rankers, each on its own CDs (``AIPoLConfig.u_ensemble``)."""

import numpy as np
import pytest
from test_persistence_errors import _rewrite

from aipol_mj import suite
from aipol_mj.aipol import AIPoL
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.aipol.value import u as u_stage
from aipol_mj.ranking import MeanScorer

_RECIPE = dict(n_cds=3, cd_length=60, u_features="quadratic", cd_mirror=True, tail=2)


def _env():
    return suite.load("bicycle", "balance", task_kwargs={"random": 4, "speed": 2.0})


@pytest.fixture(scope="module")
def single_and_ensemble():
    single = AIPoL(AIPoLConfig.for_domain("bicycle", **_RECIPE)).fit(_env(), seed=4)
    ensemble = AIPoL(AIPoLConfig.for_domain("bicycle", **_RECIPE, u_ensemble=3)).fit(
        _env(), seed=4)
    return single, ensemble


def _states(agent):
    return np.concatenate([cd.observations for cd in agent.counter_demonstrations_])


def test_each_ranker_gets_its_own_cds_and_the_first_is_the_single_agents(single_and_ensemble):
    single, ensemble = single_and_ensemble
    assert len(ensemble.counter_demonstrations_) == 9 and len(ensemble.u_members_) == 3
    # The first n_cds CDs, and the first ranker, are those of u_ensemble=1.
    for own, first in zip(single.counter_demonstrations_, ensemble.counter_demonstrations_,
                          strict=False):
        assert np.array_equal(own.observations, first.observations)
    assert np.array_equal(single.u_.coef_, ensemble.u_.coef_)
    assert single.u_members_ == [single.u_] and single.u_scales_ is None
    # Each ranker ranked its own 3 CDs and their mirrors, no pair across the sets.
    cds = ensemble.counter_demonstrations_
    for k, ranker in enumerate(ensemble.u_members_):
        own = cds[3 * k:3 * k + 3]
        assert ranker.n_pairs_ == 2 * sum(len(cd) * (len(cd) - 1) // 2 for cd in own)
    assert not np.array_equal(ensemble.u_members_[1].coef_, ensemble.u_members_[2].coef_)


def test_the_ensembles_u_is_the_mean_of_its_rankers_in_their_own_units(single_and_ensemble):
    _, ensemble = single_and_ensemble
    states = _states(ensemble)
    rows = u_stage.mapped(ensemble.config.u, ensemble.features_(states))
    scores = [ranker.decision_function(rows) for ranker in ensemble.u_members_]
    own = [u_stage.mapped(ensemble.config.u, ensemble.features_(np.concatenate(
        [c.observations for c in ensemble.counter_demonstrations_[3 * k:3 * k + 3]])))
        for k in range(3)]
    # A scale is the spread of a ranker's scores over its CDs and their mirrors.
    spreads = [np.std(ranker.decision_function(np.concatenate([r, r_m]))) for ranker, r, r_m in
               zip(ensemble.u_members_, own, _mirrored_rows(ensemble), strict=True)]
    assert np.allclose(ensemble.u_scales_, spreads)
    expected = np.mean([s / scale for s, scale in zip(scores, spreads, strict=True)], axis=0)
    assert np.allclose(ensemble.pseudo_value(states), expected)


def _mirrored_rows(agent):
    signs = agent.env.task.observation_symmetry()
    cds = agent.counter_demonstrations_
    return [u_stage.mapped(agent.config.u, agent.features_(np.concatenate(
        [c.observations * signs for c in cds[3 * k:3 * k + 3]]))) for k in range(3)]


def test_an_ensemble_saves_loads_and_replays(single_and_ensemble, tmp_path):
    _, ensemble = single_and_ensemble
    loaded = AIPoL.load(ensemble.save(tmp_path / "agent.npz"), env=ensemble.env)
    states = _states(ensemble)
    assert np.array_equal(loaded.pseudo_value(states), ensemble.pseudo_value(states))
    again = AIPoL(ensemble.config).fit(_env(), seed=4)
    assert np.array_equal(again.pseudo_value(states), ensemble.pseudo_value(states))
    assert loaded.act_now() == ensemble.act_now()


@pytest.mark.parametrize("missing", ["ranker", "scales"])
def test_a_file_without_a_member_or_its_scales_is_refused(single_and_ensemble, tmp_path,
                                                          missing):
    _, ensemble = single_and_ensemble
    path = ensemble.save(tmp_path / "agent.npz")

    def drop(document, contents):
        if missing == "ranker":
            del document["rankers"]["u_2"]
            for name in [n for n in contents if n.startswith("ranker/u_2/")]:
                del contents[name]
        else:
            del contents[next(n for n in contents if n.endswith("u_scales"))]

    broken = _rewrite(path, tmp_path / "broken.npz", drop)
    with pytest.raises(ValueError, match=r"u.ensemble=3 needs the rankers \['u', 'u_1', 'u_2'\]"):
        AIPoL.load(broken, env=_env())


def test_mean_scorer_and_the_config_refuse_bad_values():
    def double(rows):
        return 2.0 * rows[:, 0]

    def negate(rows):
        return -rows[:, 0]

    rows = np.array([[1.0], [3.0]])
    assert np.allclose(MeanScorer([double, negate], [2.0, 1.0])(rows), [0.0, 0.0])
    with pytest.raises(ValueError, match="one scale per scorer"):
        MeanScorer([double], [1.0, 2.0])
    with pytest.raises(ValueError, match="finite and > 0"):
        MeanScorer([double, negate], [1.0, 0.0])
    with pytest.raises(ValueError, match="u_ensemble"):
        AIPoLConfig.from_flat(u_ensemble=0)
    # The CDs' part of the estimate (the first): the planner's does not scale with U.
    small, large = (AIPoLConfig.from_flat(n_cds=2, u_ensemble=k).memory_parts(4, 3, 0)[0][2]
                    for k in (1, 3))
    assert large == 3 * small


def test_a_model_free_ensemble_labels_q_by_the_mean_u(monkeypatch):
    from aipol_mj.aipol.value import q as q_module

    seen = []
    original = q_module.q_constraints

    def recording(traces, value, *args, **kwargs):
        seen.append(value)
        return original(traces, value, *args, **kwargs)

    monkeypatch.setattr(q_module, "q_constraints", recording)
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    # Random-controller CDs: the neutral ones from the hilltop are all alike.
    agent = AIPoL.for_domain("mountain_car", model_free=True, n_cds=2, cd_length=40,
                             cd_controller="random", u_ensemble=2, q_transitions=2000,
                             q_constraints=200).fit(env, seed=0)
    rows = agent.features_(np.array([[-0.5, 0.0], [-1.0, 0.03], [0.2, -0.02]]))
    assert len(seen) == 1 and len(agent.u_members_) == 2
    assert np.array_equal(seen[0](rows), agent._u_scorer(rows))
    first_alone = agent.u_.scorer()(rows) / agent.u_scales_[0]
    assert not np.allclose(seen[0](rows), first_alone)
