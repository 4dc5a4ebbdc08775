"""Bad task arguments of ``suite.load`` raise one-line ValueErrors naming what is valid."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from aipol_mj import suite

# Values a hostile but fair caller may pass for any keyword.
ANY_VALUE = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**40), 2**40),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=5),
    st.lists(st.integers(0, 3), max_size=2),
    st.just({"a": 1}),
)

# Keyword -> (domain, task, predicate of the valid values, how the env exposes the value).
NUMERIC = {
    ("mountain_car", "climb", "friction"): (lambda v: 0 <= v <= 0.05, lambda e: e.task.friction),
    ("bicycle", "balance", "speed"): (lambda v: 0.5 <= v <= 10.0, lambda e: e.task.speed),
}


def _is_real(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_one_line(error: ValueError, *words: str) -> None:
    text = str(error)
    assert "\n" not in text
    for word in words:
        assert word in text


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"friction": "abc"}, ["friction", "[0.0, 0.05]"]),
        ({"friction": None}, ["friction", "[0.0, 0.05]"]),
        ({"friction": True}, ["friction"]),
        ({"friction": float("nan")}, ["friction"]),
        ({"time_limit": -5}, ["time_limit", ">= 0.02"]),
        ({"time_limit": 0}, ["time_limit"]),
        ({"time_limit": float("nan")}, ["time_limit"]),
        ({"time_limit": "20"}, ["time_limit"]),
        ({"random": "abc"}, ["random", "RandomState"]),
        ({"random": -1}, ["random"]),
        ({"start": ["default"]}, ["start", "'default'"]),
        ({"start": np.array(["default"])}, ["start"]),
        ({"environment_kwargs": {"n_sub_steps": 2}}, ["'n_sub_steps'", "'flat_observation'"]),
        ({"environment_kwargs": {"flat_observation": "yes"}}, ["flat_observation"]),
        ({1: 2}, ["Unknown task_kwargs", "'friction'"]),
    ],
)
def test_bad_mountain_car_kwargs_raise_value_errors(kwargs, words):
    with pytest.raises(ValueError) as caught:
        suite.load("mountain_car", "climb", task_kwargs=kwargs)
    _check_one_line(caught.value, *words)


@pytest.mark.parametrize("value", ["no", "False", 0, 1, None, np.array(True)])
def test_stop_on_success_takes_only_booleans(value):
    with pytest.raises(ValueError, match="stop_on_success must be True or False"):
        suite.load("pendulum", "swingup", task_kwargs={"stop_on_success": value})
    env = suite.load("pendulum", "swingup", task_kwargs={"stop_on_success": np.bool_(True)})
    assert env.task.stop_on_success is True


def test_infinite_time_limit_means_no_limit_as_in_dm_control():
    env = suite.load("pendulum", "swingup", task_kwargs={"time_limit": float("inf")})
    assert env._step_limit == float("inf")


@pytest.mark.parametrize(
    "args, words",
    [
        (("cartpole", "swingup"), ["Unknown domain", "'mountain_car'"]),
        ((["mountain_car"], "climb"), ["Unknown domain"]),
        (("mountain_car", "swingup"), ["Unknown task", "'climb'"]),
    ],
)
def test_unknown_domain_or_task(args, words):
    with pytest.raises(ValueError) as caught:
        suite.load(*args)
    _check_one_line(caught.value, *words)


def test_task_kwargs_and_flags_of_the_wrong_type():
    with pytest.raises(ValueError, match="task_kwargs must be a dict"):
        suite.load("mountain_car", "climb", task_kwargs=[("friction", 0.01)])
    with pytest.raises(ValueError, match="environment_kwargs must be a dict"):
        suite.load("mountain_car", "climb", environment_kwargs="flat")
    with pytest.raises(ValueError, match="visualize_reward must be True or False"):
        suite.load("mountain_car", "climb", visualize_reward="yes")


def test_benchmark_physics_timestep_must_be_positive():
    from aipol_mj.suite import bicycle

    for bad in ("0.01", -1.0, 0.0, float("nan"), True):
        with pytest.raises(ValueError, match="timestep"):
            bicycle.benchmark_physics(bad)


@given(key=st.sampled_from(sorted(NUMERIC)), value=ANY_VALUE)
def test_numeric_task_kwargs_are_validated_or_used_as_given(key, value):
    domain, task, name = key
    valid, read = NUMERIC[key]
    if _is_real(value) and math.isfinite(value) and valid(value):
        env = suite.load(domain, task, task_kwargs={name: value})
        assert read(env) == float(value)
    else:
        with pytest.raises(ValueError) as caught:
            suite.load(domain, task, task_kwargs={name: value})
        _check_one_line(caught.value, name)


@given(task=st.sampled_from(suite.ALL_TASKS), value=ANY_VALUE)
def test_time_limit_is_validated_or_used_as_given(task, value):
    domain, name = task
    if _is_real(value) and not math.isnan(value) and value >= 0.05:  # >= any control step
        env = suite.load(domain, name, task_kwargs={"time_limit": value})
        expected = value / env.control_timestep() if math.isfinite(value) else math.inf
        assert env._step_limit == pytest.approx(expected)
    elif not (_is_real(value) and 0 < value < 0.05):  # below 0.05: depends on the domain
        with pytest.raises(ValueError) as caught:
            suite.load(domain, name, task_kwargs={"time_limit": value})
        _check_one_line(caught.value, "time_limit")


@given(task=st.sampled_from(suite.ALL_TASKS), value=ANY_VALUE)
def test_seed_is_validated_or_seeds_the_task(task, value):
    domain, name = task
    if isinstance(value, int) and not isinstance(value, bool) and 0 <= value < 2**32:
        first = suite.load(domain, name, task_kwargs={"random": value}).reset().observation
        again = suite.load(domain, name, task_kwargs={"random": value}).reset().observation
        for key in first:
            np.testing.assert_array_equal(first[key], again[key])
    elif value is not None:
        with pytest.raises(ValueError) as caught:
            suite.load(domain, name, task_kwargs={"random": value})
        _check_one_line(caught.value, "random")


@pytest.mark.parametrize(
    "kwargs, environment_kwargs, word",
    [
        ({"time_limit": -5}, None, "time_limit"),
        ({"time_limit": float("nan")}, None, "time_limit"),
        ({"time_limit": "x"}, None, "time_limit"),
        ({"random": "abc"}, None, "random"),
        ({}, {"bogus": 1}, "'flat_observation'"),
        ({}, {"flat_observation": "x"}, "flat_observation"),
    ],
)
def test_dm_control_tasks_check_their_arguments(kwargs, environment_kwargs, word):
    domain, task = suite.DM_CONTROL_TASKS[0]
    with pytest.raises(ValueError) as caught:
        suite.load(domain, task, task_kwargs=kwargs, environment_kwargs=environment_kwargs)
    _check_one_line(caught.value, word)


@pytest.mark.parametrize(
    "domain, task, key",
    [("mountain_car", "climb", "friction"), ("mountain_car", "climb", "time_limit"),
     ("bicycle", "balance", "speed"), ("pendulum", "swingup", "time_limit"),
     ("dm_control/cartpole", "swingup", "time_limit")],
)
def test_ints_beyond_float_range_name_the_argument(domain, task, key):
    with pytest.raises(ValueError) as caught:
        suite.load(domain, task, task_kwargs={key: 10**400})
    _check_one_line(caught.value, key)
    assert "digits" in str(caught.value)
