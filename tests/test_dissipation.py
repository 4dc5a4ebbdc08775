"""Dissipative counter-demonstrations, informative parts of CDs, a U that fears the unknown."""

import numpy as np
import pytest

from aipol_mj import suite
from aipol_mj.aipol import AIPoL, AIPoLConfig
from aipol_mj.aipol.cd.counterdemo import CounterDemonstration, counter_demonstrations
from aipol_mj.aipol.cd.dissipation import added_damping, damped_copy, informative_part
from aipol_mj.aipol.value.known_region import KnownRegionScorer


def _cartpole(seed=0, task="swingup"):
    return suite.load("dm_control/cartpole", task, task_kwargs={"random": seed})


def test_the_damped_copy_leaves_the_original_physics_alone():
    env = _cartpole()
    before = env.physics.model.dof_damping.copy()
    state = env.physics.get_state().copy()
    copy = damped_copy(env, hinge=0.02, slide=0.2)
    # cartpole: the slider (cart) first, then the hinge (pole)
    assert np.allclose(copy.physics.model.dof_damping, before + [0.2, 0.02])
    copy.reset()
    copy.step(np.array([1.0]))
    assert np.array_equal(env.physics.model.dof_damping, before)
    assert np.array_equal(env.physics.get_state(), state)
    assert copy.task is env.task


def test_the_damping_survives_a_task_that_sets_its_own_at_reset():
    env = suite.load("mountain_car", "climb", task_kwargs={"friction": 0.0})
    copy = damped_copy(env, slide=0.5)
    slides = env.physics.model.jnt_type == 2
    for _ in range(2):
        copy.reset()
        damping = copy.physics.model.dof_damping[env.physics.model.jnt_dofadr[slides]]
        assert np.allclose(damping, 0.5)
    assert not env.physics.model.dof_damping.any()


@pytest.mark.parametrize("friction", [0.0, 0.0025, 0.02])
def test_a_damping_floor_raises_the_slides_damping_and_leaves_a_higher_one(friction):
    env = suite.load("mountain_car", "climb", task_kwargs={"friction": friction})
    env.reset()
    model = env.physics.model
    slides = model.jnt_dofadr[model.jnt_type == 2]
    own = model.dof_damping[slides].copy()
    floored = damped_copy(env, slide=0.5, mode="floor")
    floored.reset()
    assert np.allclose(floored.physics.model.dof_damping[slides], np.maximum(own, 0.5))
    car = env.physics.named.model.dof_damping
    if friction == 0.02:  # the car's own friction is above the floor: its CDs' physics
        assert np.allclose(floored.physics.named.model.dof_damping[["x", "z"]], car[["x", "z"]])
    added = damped_copy(env, slide=0.5)
    added.reset()
    assert np.allclose(added.physics.model.dof_damping[slides], own + 0.5)
    below = damped_copy(env, slide=0.5, mode="add_below")
    below.reset()
    # every slide (the yoke's undamped slot too) gets it, or none: the largest decides
    expected = own + 0.5 if own.max() < 0.5 else own
    assert np.allclose(below.physics.model.dof_damping[slides], expected)


def test_an_unknown_damping_mode_names_the_valid_ones():
    with pytest.raises(ValueError, match="'add', 'floor', 'add_below'"):
        damped_copy(_cartpole(), hinge=0.1, mode="max")


def test_a_damped_cd_loses_its_energy_and_an_undamped_one_keeps_it():
    env = _cartpole()

    def final_height(cd_env):
        (cd,) = counter_demonstrations(cd_env, 1, 1500, "target", "neutral", seed=0)
        # pole cos (1 up, -1 down) over the last 100 states: a swinging pole reaches up again
        return cd.observations[-100:, 1].max()

    assert final_height(env) > 0.9
    assert final_height(damped_copy(env, hinge=0.02, slide=0.2)) < -0.5


def test_added_damping_checks_its_numbers():
    with pytest.raises(ValueError):
        added_damping(_cartpole().physics.model, hinge=-1.0)


def test_the_informative_part_ends_at_the_first_farthest_state():
    t = np.arange(40)
    distance = np.abs(np.sin(t * np.pi / 20))  # 0 -> 1 at t = 10 -> 0 -> 1 at t = 30
    observations = np.stack([distance, np.zeros(40)], axis=1)
    cd = CounterDemonstration(observations, None, np.zeros(39, np.intp), False)
    part = informative_part(cd)
    assert len(part) == 11 and part.observations[-1, 0] == 1.0
    assert len(part.actions) == 10


def test_known_region_scorer_floors_far_states():
    known = np.array([[0.0, 0.0], [1.0, 0.0]])
    scorer = KnownRegionScorer(lambda rows: rows[:, 0] * 10.0, known, gamma=100.0)
    scores = scorer(np.array([[1.0, 0.0], [0.0, 0.0], [5.0, 5.0]]))
    assert scores[0] == pytest.approx(10.0) and scores[1] == pytest.approx(0.0)
    assert scores[2] == pytest.approx(0.0)  # far from every CD: the lowest CD score


def test_the_agent_learns_from_damped_and_cut_cds(tmp_path):
    env = _cartpole()
    common = dict(task="swingup", n_cds=2, cd_length=200, cd_mirror=False)
    damped = AIPoL(AIPoLConfig.for_domain("dm_control/cartpole", cd_damping=0.05,
                                         cd_slide_damping=0.5, **common)).fit(env, seed=0)
    plain = AIPoL(AIPoLConfig.for_domain("dm_control/cartpole", **common)).fit(env, seed=0)
    assert not np.allclose(damped.counter_demonstrations_[0].observations,
                           plain.counter_demonstrations_[0].observations)
    assert np.array_equal(env.physics.model.dof_damping, _cartpole().physics.model.dof_damping)
    common["cd_length"] = 400
    cut = AIPoL(AIPoLConfig.for_domain("dm_control/cartpole", cd_cut=True, u_unknown=10.0,
                                       **common)).fit(env, seed=0)
    # cut where the pole first hangs fastest, about 2 s after it leaves the top
    assert all(150 < len(c) < 300 for c in cut.counter_demonstrations_)
    assert isinstance(cut._u_scorer, KnownRegionScorer)
    # The file holds the options and the cut CDs, from which U's known region is rebuilt.
    loaded = AIPoL.load(cut.save(tmp_path / "cut.npz"), env)
    assert loaded.config == cut.config and isinstance(loaded._u_scorer, KnownRegionScorer)
    rows = np.concatenate([c.observations for c in cut.counter_demonstrations_])
    far = rows + 5.0
    assert np.allclose(loaded.pseudo_value(rows), cut.pseudo_value(rows))
    assert np.allclose(loaded.pseudo_value(far), cut.pseudo_value(far))
    damped_loaded = AIPoL.load(damped.save(tmp_path / "damped.npz"), env)
    assert (damped_loaded.config.cd.damping, damped_loaded.config.cd.slide_damping) == (0.05, 0.5)


@pytest.mark.parametrize(
    "domain, task", [("dm_control/cartpole", "balance_sparse"),
                     ("dm_control/cartpole", "swingup_sparse"),
                     ("dm_control/acrobot", "swingup_sparse")],
)
def test_the_sparse_tasks_load_with_their_dense_recipe(domain, task):
    env = suite.load(domain, task, task_kwargs={"random": 0})
    dense = suite.load(domain, task[: -len("_sparse")], task_kwargs={"random": 0})
    assert np.array_equal(env.task.actions, dense.task.actions)
    assert (domain, task) in suite.DM_CONTROL_TASKS
    time_step = env.reset()
    rewards = {env.step(env.task.actions[0]).reward for _ in range(5)}
    assert rewards <= {0.0, 1.0}  # sparse: 0 or 1
    assert time_step.first()
    config = AIPoLConfig.for_domain(domain, task=task)
    assert config == AIPoLConfig.for_domain(domain, task=task[: -len("_sparse")])


def test_damping_a_task_without_a_mujoco_model_is_refused_naming_the_fields():
    from aipol_mj import suite

    reference = suite.load("reference/bicycle", "balance", task_kwargs={"random": 0})
    with pytest.raises(ValueError, match="set cd.damping and cd.slide_damping to 0"):
        damped_copy(reference, hinge=0.02)
