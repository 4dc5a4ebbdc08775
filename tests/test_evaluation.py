"""Episode metrics, their summary, and runs of independent trainings."""

import numpy as np
import pytest

from aipol_mj import suite
from aipol_mj.experiments.evaluation import evaluate, run_episode, success_criterion, summarize


class FixedAgent:
    """Always the same action: enough to check what the metrics say about an episode."""

    def __init__(self, env, index):
        self.actions_ = np.asarray(env.task.actions)
        self.index = index
        self.env = None

    def bind(self, env):
        self.env = env
        return self

    def act_now(self):
        return self.index


def test_criteria_follow_the_task():
    assert success_criterion(suite.load("mountain_car", "climb").task) == "goal"
    assert success_criterion(suite.load("pendulum", "swingup").task) == "swing_up"
    assert success_criterion(suite.load("bicycle", "balance").task) == "balance"


def test_a_car_that_never_pushes_stays_in_the_valley():
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    record = run_episode(FixedAgent(env, 1), env, seed=0)
    assert record["steps"] == 1000 and record["seconds"] == pytest.approx(20.0)
    assert not record["success"] and record["steps_to_goal"] is None
    assert record["decision_us"] >= 0


def test_a_falling_bicycle_counts_its_balanced_steps():
    env = suite.load("bicycle", "balance", task_kwargs={"random": 0})
    record = run_episode(FixedAgent(env, 4), env, seed=0)
    assert record["failed"] and not record["success"]
    assert 50 < record["steps_balanced"] == record["steps"] - 1 < 1000
    capped = run_episode(FixedAgent(env, 4), env, seed=0, max_steps=20)
    # Balanced for all 20 steps asked, and the record says they were cut from the episode.
    assert capped["steps"] == 20 and capped["success"] and capped["capped"]
    assert not record["capped"]


def test_pendulum_up_time_is_the_start_of_the_successful_up_run():
    env = suite.load("pendulum", "swingup", task_kwargs={"random": 0, "start": "target"})
    record = run_episode(FixedAgent(env, 1), env, seed=0)
    # Released upright, it is up from the start and falls after a while.
    assert record["time_first_up"] == 0.0 and record["time_to_up"] is None
    assert record["stayed_up"] is False and not record["success"]


def test_evaluate_seeds_episodes_and_summarises():
    env = suite.load("mountain_car", "climb", task_kwargs={"random": 0})
    result = evaluate(FixedAgent(env, 2), env, episodes=3, seed=5, max_steps=10)
    assert [e["seed"] for e in result["episodes"]] == [5, 6, 7]
    starts = {e["steps"] for e in result["episodes"]}
    assert starts == {10}
    summary = result["summary"]
    assert summary["runs"] == 3 and summary["successes"] == 0 and summary["success_rate"] == 0
    assert summary["steps"]["mean"] == 10 and "steps_to_goal" not in summary
    with pytest.raises(ValueError, match="episodes must be an integer >= 1"):
        evaluate(FixedAgent(env, 2), env, episodes=0)
    with pytest.raises(ValueError, match="Unknown criterion 'fun'"):
        run_episode(FixedAgent(env, 2), env, 0, criterion="fun")


def test_summary_means_skip_missing_values():
    records = [
        {"success": True, "steps": 10, "time_to_up": 2.0},
        {"success": False, "steps": 30, "time_to_up": None},
    ]
    summary = summarize(records)
    assert summary["successes"] == 1 and summary["success_rate"] == 0.5
    assert summary["steps"]["mean"] == 20 and summary["time_to_up"]["count"] == 1


def test_the_return_sums_the_rewards_and_dm_control_tasks_have_no_success_criterion():
    env = suite.load("dm_control/cartpole", "balance", task_kwargs={"random": 0})
    assert success_criterion(env.task) == "return"
    record = run_episode(FixedAgent(env, 1), env, seed=0, max_steps=30)
    # Balance rewards the upright pole near 1 per step: a neutral cart keeps it up that long.
    assert record["success"] is None and record["criterion"] == "return"
    assert 25 < record["return"] <= 30
    result = evaluate(FixedAgent(env, 1), env, episodes=2, max_steps=30)
    summary = result["summary"]
    assert summary["successes"] is None and summary["success_rate"] is None
    assert summary["return"]["count"] == 2 and summary["criterion"] == "return"
    car = suite.load("mountain_car", "climb", task_kwargs={"start": "target", "random": 0})
    reached = run_episode(FixedAgent(car, 2), car, seed=0)
    assert reached["success"] and reached["return"] == 1.0  # the goal's one reward
