"""Options of the pseudo-value U: feature maps, ranking across CDs, mirrored CDs."""

import numpy as np
import pytest

from aipol_mj import suite
from aipol_mj.aipol import AIPoL
from aipol_mj.aipol.cd.counterdemo import observation_symmetry
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.aipol.value.feature_maps import QuadraticMap, feature_map
from aipol_mj.model import TransitionModel


def test_quadratic_map_lists_the_centred_monomials():
    rows = np.array([[0.0, 0.75], [1.0, 0.5]])
    assert QuadraticMap(2).size == 5
    # z = 2 x - 1, then z1, z2, z1 z1, z1 z2, z2 z2.
    assert np.allclose(QuadraticMap(2)(rows), [[-1, 0.5, 1, -0.5, 0.25], [1, 0, 1, 0, 0]])
    assert feature_map("rbf", 2) is None
    with pytest.raises(ValueError, match="valid: 'rbf', 'quadratic'"):
        feature_map("cubic", 2)
    with pytest.raises(ValueError, match="u_features must be one of 'rbf', 'quadratic'"):
        AIPoLConfig.from_flat(u_features="cubic")
    with pytest.raises(ValueError, match="cd_ranking must be one of 'within', 'steps_to_end'"):
        AIPoLConfig.from_flat(cd_ranking="all")
    with pytest.raises(ValueError, match="cd_mirror must be True or False"):
        AIPoLConfig.from_flat(cd_mirror=1)


def _mirrored_runs(domain, task, start, mirror_start, actions, swap, steps=40):
    """Observations of ``actions`` from ``start`` and of the swapped actions from its mirror."""
    env = suite.load(domain, task, task_kwargs={"random": 0})
    model = TransitionModel(env)
    runs = []
    for set_start, sequence in ((start, actions), (mirror_start, swap[actions])):
        env.reset()
        set_start(env.physics)
        env.physics.forward()
        runs.append(model.predict(model.get_state(), sequence[None]).observations[0])
    return runs, observation_symmetry(env.task)


def test_the_bicycle_and_the_pendulum_are_mirror_symmetric():
    rng = np.random.default_rng(0)
    # Bicycle (LSPI actions): steer and lean left <-> right, neutral kept.
    swap = np.array([1, 0, 3, 2, 4])
    (run, mirror), signs = _mirrored_runs(
        "bicycle", "balance",
        lambda p: p.set_rolling_state(tilt=0.03, tilt_rate=-0.05, handlebar=0.02),
        lambda p: p.set_rolling_state(tilt=-0.03, tilt_rate=0.05, handlebar=-0.02),
        rng.integers(5, size=40), swap,
    )
    assert signs.tolist() == [-1, -1, -1, -1, 1, -1]
    assert np.abs(run[:, 0]).max() > 0.01
    assert np.allclose(mirror, run * signs, atol=1e-6)
    # Pendulum: torque -u <-> +u.
    (run, mirror), signs = _mirrored_runs(
        "pendulum", "swingup",
        lambda p: p.set_angle(2.0, 1.0), lambda p: p.set_angle(-2.0, -1.0),
        rng.integers(3, size=40), np.array([2, 1, 0]),
    )
    assert signs.tolist() == [1, -1, -1, -1]
    assert np.allclose(mirror, run * signs, atol=1e-9)
    env = suite.load("mountain_car", "climb")
    with pytest.raises(ValueError, match="declares no state symmetry"):
        observation_symmetry(env.task)


@pytest.fixture(scope="module")
def mirrored_quadratic():
    env = suite.load("bicycle", "balance", task_kwargs={"random": 0})
    config = AIPoLConfig.for_domain(
        "bicycle", n_cds=4, cd_length=40, cd_start="target", u_features="quadratic",
        cd_mirror=True,
    )
    return AIPoL(config).fit(env, seed=0), env


def test_mirrored_cds_make_a_symmetric_quadratic_u(mirrored_quadratic):
    agent, env = mirrored_quadratic
    assert agent.u_.kernel == "linear" and agent.u_.coef_.shape == (4 + 10,)
    # Both copies of every CD went into the ranking, the copies are not kept as CDs.
    assert agent.u_.n_pairs_ == 2 * sum(len(cd) * (len(cd) - 1) // 2
                                        for cd in agent.counter_demonstrations_)
    assert len(agent.counter_demonstrations_) == 4
    # Linear terms vanish up to the solver's tolerance, and U(s) = U(mirror s).
    coef = agent.u_.coef_
    assert np.abs(coef[:4]).max() < 1e-3 * np.abs(coef[4:]).max()
    observations = np.concatenate([cd.observations for cd in agent.counter_demonstrations_])
    signs = observation_symmetry(env.task)
    u, mirrored = agent.pseudo_value(observations), agent.pseudo_value(observations * signs)
    assert np.allclose(u, mirrored, atol=1e-3 * np.ptp(u))


def test_a_quadratic_agent_saves_and_loads(mirrored_quadratic, tmp_path):
    agent, env = mirrored_quadratic
    loaded = AIPoL.load(agent.save(tmp_path / "agent.npz"), env=env)
    probe = agent.counter_demonstrations_[0].observations
    assert np.array_equal(loaded.pseudo_value(probe), agent.pseudo_value(probe))
    assert loaded.act_now() == agent.act_now()


def test_steps_to_end_ranks_states_across_cds():
    env = suite.load("bicycle", "balance", task_kwargs={"random": 0})
    config = AIPoLConfig.for_domain(
        "bicycle", n_cds=3, cd_length=5, cd_ranking="steps_to_end", cd_mirror=False
    )
    agent = AIPoL(config).fit(env, seed=0)
    lengths = np.array([len(cd) for cd in agent.counter_demonstrations_])
    steps_to_end = np.concatenate([np.arange(n - 1, -1, -1) for n in lengths])
    values, counts = np.unique(steps_to_end, return_counts=True)
    ordered = (len(steps_to_end) ** 2 - (counts**2).sum()) // 2  # pairs of unequal ranks
    assert agent.u_.n_pairs_ == ordered
    with pytest.raises(ValueError, match="declares no state symmetry"):
        AIPoL.for_domain("mountain_car", cd_mirror=True).fit(
            suite.load("mountain_car", "climb", task_kwargs={"random": 0})
        )


def test_a_quadratic_q_holds_state_action_products():
    from aipol_mj import reference

    env = reference.load(random=0)
    config = AIPoLConfig.for_domain(
        "bicycle", model_free=True, q_features="quadratic", q_transitions=3000, eta=0.1,
        q_constraints=500,
    )
    agent = AIPoL(config).fit(env, seed=0)
    dim = agent.features_.dim + agent.action_features_.shape[1]
    assert agent.q_.kernel == "linear" and agent.q_.coef_.shape == (dim + dim * (dim + 1) // 2,)
    q = agent.q_value(agent.counter_demonstrations_[0].observations[:3])
    assert q.shape == (3, 5)
    env.reset()
    assert 0 <= agent.act(env.task.flat_observation(env.physics)) < 5
