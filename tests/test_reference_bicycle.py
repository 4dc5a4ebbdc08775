"""The reference bicycle (Randlov & Alstrom 1998 as in RLPy and LSPI) and AIPoL on it."""

import numpy as np
import pytest

from aipol_mj.aipol import AIPoL
from aipol_mj.aipol.cd.counterdemo import counter_demonstrations
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.experiments.evaluation import run_episode
from aipol_mj.model import model_for
from aipol_mj.reference import bicycle, load


def _rlpy_step(s, T, d, w):  # noqa: N803 (RLPy's names)
    """RLPy's BicycleBalancing.step (rlpy/Domains/Bicycle.py), transcribed line by line."""
    omega, domega, theta, dtheta = s
    v, g, d_CM, c, h = 10 / 3.6, 9.82, 0.3, 0.66, 0.94
    M_c, M_d, M_p = 15.0, 1.7, 60.0
    M, r, l = M_c + M_p, 0.34, 1.11  # noqa: E741
    dsigma = v / r
    I = 13 / 3.0 * M_c * h**2 + M_p * (h + d_CM) ** 2  # noqa: E741
    I_dc, I_dv, I_dl = M_d * r**2, 3 / 2.0 * M_d * r**2, M_d / 2 * r**2
    dt = 0.01
    phi = omega + np.arctan(d + w) / h
    invr_f = abs(np.sin(theta)) / l
    invr_b = abs(np.tan(theta)) / l
    invr_CM = ((l - c) ** 2 + invr_b ** (-2)) ** (-0.5) if theta != 0.0 else 0.0
    nomega = omega + dt * domega
    ndomega = domega + dt * (M * h * g * np.sin(phi) - np.cos(phi) * (
        I_dc * dsigma * dtheta + np.sign(theta) * v**2 * (
            M_d * r * (invr_f + invr_b) + M * h * invr_CM))) / I
    out = theta + dt * dtheta
    ntheta = out if abs(out) <= (80.0 / 180) * np.pi else np.sign(out) * (80.0 / 180) * np.pi
    ndtheta = dtheta + dt * (T - I_dv * dsigma * domega) / I_dl if abs(out) <= (
        80.0 / 180) * np.pi else 0.0
    return np.array([nomega, ndomega, ntheta, ndtheta])


def test_steps_agree_with_rlpy_and_by_hand():
    # By hand: from a lean of 0.01 rad at rest, gravity alone: omega_dot' = dt M h g sin(0.01) / I.
    inertia = 13 / 3 * 15 * 0.94**2 + 60 * 1.24**2
    expected = 0.01 * 75 * 0.94 * 9.82 * np.sin(0.01) / inertia
    nxt = bicycle.step(np.array([0.01, 0.0, 0.0, 0.0]), 0.0, 0.0)
    assert np.allclose(nxt, [0.01, expected, 0.0, 0.0], rtol=1e-12, atol=0)
    # A torque of 2 N m on the handlebar at rest: theta_dot' = dt T / (M_d r^2 / 2).
    nxt = bicycle.step(np.zeros(4), 2.0, 0.0)
    assert np.isclose(nxt[3], 0.01 * 2.0 / (0.5 * 1.7 * 0.34**2), rtol=1e-12)
    rng = np.random.default_rng(0)
    states = [np.zeros(4), np.array([0.1, -0.3, 0.4, 1.0]), np.array([-0.05, 0.2, -1.39, -3.0])]
    for state in states + [rng.uniform(-0.5, 0.5, 4) for _ in range(20)]:
        T, d, w = rng.choice([-2.0, 0.0, 2.0]), rng.choice([-0.02, 0.0, 0.02]), rng.uniform(
            -0.02, 0.02)
        assert np.allclose(bicycle.step(state, T, d + w), _rlpy_step(state, T, d, w),
                           rtol=1e-12, atol=1e-15)


def test_the_random_rider_falls_within_a_few_hundred_steps():
    env = load(random=0)
    cds = counter_demonstrations(env, 100, 10_000, "target", "random", seed=0)
    steps = np.array([len(cd) - 1 for cd in cds])
    assert all(cd.terminated for cd in cds)
    # The paper says about 200; with LSPI's five actions this model gives about 100.
    assert 60 < steps.mean() < 250


def test_the_model_predicts_env_step_exactly():
    env = load(random=3, start="random")
    env.reset()
    model = model_for(env)
    assert isinstance(model, bicycle.BicycleModel)
    state = model.get_state()
    actions = np.array([0, 4, 3, 1, 2, 2, 4, 0])
    noise = np.random.default_rng(1).uniform(-0.02, 0.02, (1, len(actions), 1))
    predicted = model.predict(state, actions[None], noise).observations[0]
    stepped = []
    for a, w in zip(actions, noise[0, :, 0], strict=True):
        env.task.sample_noise = lambda size=(), w=w: np.full(
            ((size,) if isinstance(size, int) else tuple(size)) + (1,), w)
        time_step = env.step(env.task.actions[a])
        stepped.append(np.concatenate(list(time_step.observation.values())))
    assert np.array_equal(predicted, np.array(stepped))
    branches = model.branches(np.array([[0, 1], [4, 4], [2, 3]]))
    whole = branches.predict(state)
    assert np.array_equal(branches.predict(state, np.array([2])).observations,
                          whole.observations[[2]])
    with pytest.raises(ValueError, match="action indices must lie in"):
        model.predict(state, np.array([[5]]))
    with pytest.raises(ValueError, match="Unknown start"):
        load(start="sideways")


def test_aipol_balances_the_reference_bicycle_unchanged():
    # Mirrored neutral CDs, quadratic U, one-step look-ahead with a neutral tail.
    config = AIPoLConfig.for_domain(
        "bicycle", n_cds=10, cd_length=1000, cd_start="target", cd_controller="neutral",
        u_features="quadratic", cd_mirror=True, lookahead=1, tail=10,
    )
    env = load(random=0, time_limit=10.0)
    agent = AIPoL(config).fit(env, seed=0)
    record = run_episode(agent, env, seed=0)
    assert record["steps"] == 1000 and record["success"]


def test_fig2_grid_covers_both_recipes_and_bicycles_and_the_control_runs():
    from aipol_mj import experiments
    from aipol_mj.experiments import bicycle_cds
    from aipol_mj.experiments.store import RunRecord
    from aipol_mj.reports.claims import claims_of

    built = experiments.build(experiments.BICYCLE, n_cds=[1, 20], cd_lengths=[5], runs=1,
                              steps=30)
    keys = {(c["model"], c["recipe"], c["agent"]["n_cds"], c["agent"]["cd_start"])
            for c in built.grid}
    assert ("reference", "paper", 20, "random") in keys and ("mujoco", "paper", 1, "target") in keys
    assert {c["model"] for c in built.grid} == {"mujoco", "reference"}
    with pytest.raises(ValueError, match="valid are one or more distinct of mujoco, reference"):
        experiments.build(experiments.BICYCLE, models=["bullet"])
    reference = [c for c in built.grid if c["model"] == "reference"]
    records = []
    for k, config in enumerate(reference):
        result = bicycle_cds.run(config, seed=0)
        records.append(RunRecord(built.name, str(k), 0, config, "finished", result, None, "",
                                 "", 0.0, None, ""))
    control = bicycle_cds.run({**reference[0], "control": True}, seed=0)
    assert control["steps"] <= 30 and control["decision_us"] > 0
    rows = experiments.table(built.name, records)
    assert {(r["model"], r["recipe"]) for r in rows} == {("reference", "paper"),
                                                         ("reference", "default")}
    claims = claims_of(built.name, rows)
    assert any("[paper's bicycle, Table 1]" in c.claim for c in claims)


def test_the_suite_loads_the_papers_bicycle_by_name_with_30000_step_episodes():
    from aipol_mj import suite

    assert ("reference/bicycle", "balance") in suite.REFERENCE_TASKS
    env = suite.load("reference/bicycle", "balance", task_kwargs={"random": 3})
    assert isinstance(env, bicycle.BicycleEnv)
    time_step, steps = env.reset(), 0
    while not time_step.last():
        env.physics.set_state(np.zeros(4))  # held upright: only the time limit ends it
        time_step = env.step(env.task.actions[4])
        steps += 1
    assert steps == 30_000 and time_step.discount == 1.0
    short = suite.load("reference/bicycle", "balance", task_kwargs={"time_limit": 0.05})
    short.reset()
    assert [short.step([0.0, 0.0]).last() for _ in range(5)] == [False] * 4 + [True]
    random_starts = suite.load("reference/bicycle", "balance",
                               task_kwargs={"start": "random", "random": 0})
    assert np.abs(random_starts.reset().observation["tilt"]) > 0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(task_kwargs={"speed": 3.0}), "Unknown task_kwargs 'speed'"),
        (dict(task_kwargs={"start": "upside_down"}), "start"),
        (dict(task_kwargs={"time_limit": 0.0}), "time_limit"),
        (dict(task_kwargs={"time_limit": float("nan")}), "time_limit"),
        (dict(task_kwargs={"random": -1}), "random must be"),
        (dict(environment_kwargs={"flat_observation": True}), "no environment_kwargs"),
        (dict(visualize_reward=True), "visualize_reward"),
    ],
)
def test_the_papers_bicycle_refuses_bad_arguments_by_name(kwargs, message):
    from aipol_mj import suite

    with pytest.raises(ValueError, match=message):
        suite.load("reference/bicycle", "balance", **kwargs)
    with pytest.raises(ValueError, match="valid: 'balance'|task of domain"):
        suite.load("reference/bicycle", "climb")


def test_a_model_free_agent_on_the_papers_bicycle_saves_and_loads_by_name(tmp_path):
    from aipol_mj import suite

    env = suite.load("reference/bicycle", "balance", task_kwargs={"random": 0})
    config = AIPoLConfig.for_domain("reference/bicycle", model_free=True, q_transitions=20_000,
                                    q_constraints=500, n_cds=5)
    assert config == AIPoLConfig.for_domain("bicycle", model_free=True, q_transitions=20_000,
                                            q_constraints=500, n_cds=5)
    agent = AIPoL(config).fit(env, seed=0)
    path = agent.save(tmp_path / "agent.npz")
    loaded = AIPoL.load(path)  # no env given: the file names reference/bicycle
    assert isinstance(loaded.env, bicycle.BicycleEnv)
    states = np.random.default_rng(0).uniform(-0.05, 0.05, (20, 4))
    np.testing.assert_array_equal(loaded.q_value(states), agent.q_value(states))


def test_the_cli_evaluates_the_papers_bicycle_model_free(tmp_path, capsys):
    import json

    from aipol_mj.cli import main

    out = tmp_path / "runs.json"
    code = main(["evaluate", "reference/bicycle", "--model-free", "--runs", "1",
                 "--max-steps", "30", "--set", "q_transitions=20000", "--set",
                 "q_constraints=500", "--json", str(out)])
    assert code == 0
    assert "AIPoL on reference/bicycle/balance" in capsys.readouterr().out
    record = json.loads(out.read_text())["runs"][0]
    assert record["steps"] == 30 and "q_constraints_available" in record
    assert main(["evaluate", "reference/bicycle", "--task", "climb", "--runs", "1"]) == 2


def test_q_mirror_fits_q_on_each_constraint_and_its_mirror_image():
    from aipol_mj import suite

    env = suite.load("reference/bicycle", "balance", task_kwargs={"random": 0})
    config = AIPoLConfig.for_domain("reference/bicycle", model_free=True, q_transitions=20_000,
                                    q_constraints=400, n_cds=5, q_mirror=True)
    agent = AIPoL(config).fit(env, seed=0)
    assert agent.q_.n_pairs_ == 800
    with pytest.raises(ValueError, match="q_mirror must be True or False"):
        AIPoLConfig.for_domain("bicycle", q_mirror="yes")


def test_q_tail_sets_the_traces_tail_apart_from_the_planners():
    config = AIPoLConfig.for_domain("bicycle", model_free=True, q_tail=11)
    assert config.q.tail == 11 and config.planner is None
    assert AIPoLConfig.for_domain("bicycle").planner.tail == 10
    with pytest.raises(ValueError, match=r"tail=11 with model_free=True"):
        AIPoLConfig.for_domain("bicycle", model_free=True, tail=11)
    with pytest.raises(ValueError, match="q_tail must be an integer >= 0"):
        AIPoLConfig.for_domain("bicycle", model_free=True, q_tail=-1)
