"""The known transition model: exact against env.step, batched, and strict about its input."""

import numpy as np
import pytest
from dm_control.rl import control

from aipol_mj import suite
from aipol_mj.model import TransitionModel

# The bicycle has its own tests; dm_control's tasks read observations back from the states.
_TASKS = [t for t in suite.ALL_TASKS if t != ("bicycle", "balance")] + list(suite.DM_CONTROL_TASKS)


def _flat(observation) -> np.ndarray:
    return np.concatenate([np.ravel(v) for v in observation.values()])


def _replay(env, model, state, sequence) -> np.ndarray:
    model.set_state(state)
    return np.array([_flat(env.step(env.task.actions[a]).observation) for a in sequence])


@pytest.fixture(params=_TASKS, ids="/".join)
def env_and_model(request):
    env = suite.load(*request.param, task_kwargs={"random": 0, "time_limit": 1e6})
    env.reset()
    return env, TransitionModel(env)


def test_predict_equals_env_step_bit_for_bit(env_and_model):
    env, model = env_and_model
    rng = np.random.default_rng(0)
    for _ in range(2000):  # far into an episode, after the solver's warm start has a history
        env.step(env.task.actions[rng.integers(len(env.task.actions))])
    env.physics.render(64, 64)  # rendering must not disturb the state
    state = model.get_state()
    sequences = rng.integers(0, len(env.task.actions), size=(5, 30))
    predicted = model.predict(state, sequences).observations
    for sequence, observations in zip(sequences, predicted, strict=True):
        assert np.array_equal(_replay(env, model, state, sequence), observations)


def test_batched_equals_one_branch_at_a_time(env_and_model):
    env, model = env_and_model
    state = model.get_state()
    sequences = np.array([[0, 1, 2], [2, 2, 2], [1, 0, 1]])
    batched = model.predict(state, sequences).observations
    for sequence, observations in zip(sequences, batched, strict=True):
        assert np.array_equal(model.predict(state, sequence[None]).observations[0], observations)


def test_one_state_per_branch(env_and_model):
    env, model = env_and_model
    first = model.get_state()
    env.step(env.task.actions[0])
    second = model.get_state()
    sequences = np.array([[1, 1], [1, 1]])
    both = model.predict(np.stack([first, second]), sequences).observations
    assert np.array_equal(both[0], model.predict(first, sequences[:1]).observations[0])
    assert np.array_equal(both[1], model.predict(second, sequences[:1]).observations[0])
    assert not np.array_equal(both[0], both[1])


def test_set_state_restores_the_env_exactly(env_and_model):
    env, model = env_and_model
    state = model.get_state()
    first = _replay(env, model, state, [2, 0, 1, 2])
    second = _replay(env, model, state, [2, 0, 1, 2])
    assert np.array_equal(first, second)
    assert np.array_equal(model.get_state(), model.get_state())


def test_goal_inside_a_branch_is_reported():
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0, "start": "target"})
    env.reset()
    model = TransitionModel(env)
    prediction = model.predict(model.get_state(), np.array([[2] * 5, [1] * 5]))
    assert prediction.goal_reached[0].all() and not prediction.goal_reached[1].any()
    assert not prediction.failed.any()
    assert np.array_equal(prediction.terminated, prediction.goal_reached)


def test_bad_input_raises_value_error_naming_what_is_valid(env_and_model):
    env, model = env_and_model
    state = model.get_state()
    with pytest.raises(ValueError, match=f"{model.nstate}"):
        model.predict(state[:-1], np.zeros((1, 1), int))
    with pytest.raises(ValueError, match=r"\(B, H\)"):
        model.predict(state, np.zeros(3, int))
    with pytest.raises(ValueError, match="integer"):
        model.predict(state, np.zeros((1, 2)))
    last = len(env.task.actions) - 1
    with pytest.raises(ValueError, match=rf"\[0, {last}\]"):
        model.predict(state, np.array([[last + 1]]))
    with pytest.raises(ValueError, match="2 states given for 1"):
        model.predict(np.stack([state, state]), np.zeros((1, 1), int))
    with pytest.raises(ValueError, match="no noise"):
        model.predict(state, np.zeros((1, 1), int), noise=np.zeros((1, 1, 1)))
    with pytest.raises(ValueError, match="NaN"):
        model.predict(np.full_like(state, np.nan), np.zeros((1, 1), int))


def test_divergence_raises_physics_error(env_and_model):
    env, model = env_and_model
    env.physics.data.qvel[:] = 1e12
    with pytest.raises(control.PhysicsError):
        model.predict(model.get_state(), np.zeros((2, 2), int))


def test_a_task_without_actions_is_refused():
    from dm_control import suite as dm_suite

    with pytest.raises(ValueError, match="actions"):
        TransitionModel(dm_suite.load("pendulum", "swingup"))


def test_prepared_branches_predict_as_predict_from_any_state(env_and_model):
    env, model = env_and_model
    sequences = np.array([[0, 2], [1, 1], [2, 0]])
    branches = model.branches(sequences)
    for _ in range(3):
        state = model.get_state()
        direct = model.predict(state, sequences)
        prepared = branches.predict(state)
        for field in ("observations", "goal_reached", "failed"):
            assert np.array_equal(getattr(direct, field), getattr(prepared, field))
        env.step(env.task.actions[2])
    first = branches.predict(state).observations
    branches.predict(model.get_state())  # buffers are reused, returned arrays are not
    assert np.array_equal(first, branches.predict(state).observations)
    with pytest.raises(ValueError, match="2 states given for 3"):
        branches.predict(np.stack([state, state]))
    # A subset of the branches rolls out as those rows of the whole batch.
    rows = np.array([2, 0])
    subset = branches.predict(state, rows)
    whole = branches.predict(state)
    for field in ("observations", "goal_reached", "failed"):
        assert np.array_equal(getattr(subset, field), getattr(whole, field)[rows])


def test_final_only_branches_predict_the_last_step(env_and_model):
    env, model = env_and_model
    sequences = np.array([[0, 2, 2], [1, 1, 0], [2, 0, 1]])
    state = model.get_state()
    full = model.predict(state, sequences)
    last = model.branches(sequences, final_only=True).predict(state)
    assert last.observations.shape == (3, 1, full.observations.shape[-1])
    assert np.array_equal(last.observations[:, 0], full.observations[:, -1])
    assert np.array_equal(last.goal_reached[:, 0], full.goal_reached[:, -1])
    assert np.array_equal(last.failed[:, 0], full.failed[:, -1])


def test_every_kth_step_branches_predict_those_steps(env_and_model):
    env, model = env_and_model
    sequences = np.array([[0, 2, 2, 1, 0, 2], [1, 1, 0, 0, 2, 2], [2, 0, 1, 1, 1, 0]])
    state = model.get_state()
    full = model.predict(state, sequences)
    strided = model.branches(sequences, every=3).predict(state)
    assert strided.observations.shape == (3, 2, full.observations.shape[-1])
    assert np.array_equal(strided.observations, full.observations[:, [2, 5]])
    assert strided.goal_reached.shape == strided.failed.shape == (3, 2)
    for every, final_only, match in ((4, False, "divide the horizon H=6"),
                                     (2, True, "final_only"), (0, False, ">= 1")):
        with pytest.raises(ValueError, match=match):
            model.branches(sequences, final_only=final_only, every=every)


@pytest.mark.parametrize("task", _TASKS, ids="/".join)
def test_predict_equals_env_step_without_the_legacy_step(task):
    env = suite.load(*task, task_kwargs={"random": 0, "time_limit": 1e6},
                     environment_kwargs={"legacy_step": False})
    env.reset()
    model = TransitionModel(env)
    assert not model.legacy_step
    rng = np.random.default_rng(1)
    for _ in range(300):
        env.step(env.task.actions[rng.integers(len(env.task.actions))])
    state = model.get_state()
    sequences = rng.integers(0, len(env.task.actions), size=(3, 20))
    predicted = model.predict(state, sequences).observations
    for sequence, observations in zip(sequences, predicted, strict=True):
        assert np.array_equal(_replay(env, model, state, sequence), observations)
    final = model.branches(sequences, final_only=True).predict(state).observations
    assert np.array_equal(final[:, 0], predicted[:, -1])
    strided = model.branches(sequences, every=5).predict(state).observations
    assert np.array_equal(strided, predicted[:, 4::5])


def test_threads_sharing_a_model_get_the_serial_predictions():
    import threading

    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    env.reset()
    model = TransitionModel(env)
    rng = np.random.default_rng(0)
    states, sequences = [], rng.integers(0, 3, size=(150, 3, 50))
    for _ in range(150):
        env.step(env.task.actions[rng.integers(3)])
        states.append(model.get_state())
    serial = [model.predict(s, q).observations for s, q in zip(states, sequences, strict=True)]
    results: dict[int, list] = {}

    def work(thread: int) -> None:
        results[thread] = [model.predict(s, q).observations
                           for s, q in zip(states, sequences, strict=True)]

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for thread in range(2):
        assert all(np.array_equal(a, b) for a, b in zip(results[thread], serial, strict=True))
