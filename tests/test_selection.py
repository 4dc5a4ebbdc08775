"""The reward-free criterion and the selection built on it (aipol_mj.aipol.selection)."""

import numpy as np
import pytest

from aipol_mj import suite
from aipol_mj.aipol import AIPoL, AIPoLConfig
from aipol_mj.aipol.planning.options import GreedyOptions, SamplingOptions
from aipol_mj.aipol.selection import (
    GoalCriterion,
    candidates,
    criterion_starts,
    derived,
    for_task,
    goal_distances,
    goal_score,
    select,
    selection_cost,
    settled,
)

_SMALL = dict(n_cds=4, cd_length=60, cd_start="target", cd_controller="random",
              cd_mirror=True, u_features="quadratic", u_C=1.0, lookahead=1, hold=2, tail=30)
_SHORT = GoalCriterion(episodes=2, steps=80, start_draws=0)  # the first starts drawn


@pytest.fixture(scope="module")
def point_mass():
    return suite.load("dm_control/point_mass", "easy", task_kwargs={"random": 0})


@pytest.fixture(scope="module")
def fitted(point_mass):
    return AIPoL(AIPoLConfig.from_record(_SMALL)).fit(point_mass, seed=0)


def test_the_goal_is_at_distance_zero_and_a_far_state_farther(fitted):
    starts = np.stack([cd.observations[0] for cd in fitted.counter_demonstrations_])
    assert np.allclose(goal_distances(fitted, starts), 0.0)
    later = np.stack([cd.observations[-1] for cd in fitted.counter_demonstrations_])
    assert np.all(goal_distances(fitted, later) > 0.0)


def test_a_learned_u_scores_above_the_same_planner_on_a_constant_u(fitted, point_mass):
    learned = goal_score(fitted, point_mass, _SHORT, seed=3)
    fitted.set_pseudo_value(lambda rows: np.zeros(len(rows)))
    try:
        constant = goal_score(fitted, point_mass, _SHORT, seed=3)
    finally:
        fitted.set_pseudo_value(None)
    assert learned.score > constant.score + 0.1
    assert learned.near > constant.near
    assert learned.first_near < constant.first_near
    # Every step played and every step the decisions simulated counts.
    assert learned.model_steps > 2 * _SHORT.steps


def test_the_score_is_a_function_of_its_seed(fitted, point_mass):
    first, again = (goal_score(fitted, point_mass, _SHORT, seed=5) for _ in range(2))
    assert first.score == again.score and first.first_near == again.first_near


@pytest.mark.parametrize("fields, match", [
    (dict(episodes=0), "episodes must be an integer >= 1"),
    (dict(steps=2.5), "steps must be an integer >= 1"),
    (dict(radius=0.0), r"radius must lie in \(0.0, 1.0\]"),
    (dict(radius=float("nan")), "radius must"),
    (dict(within=0.0), r"within must lie in \(0.0, 1.0\]"),
    (dict(start_draws=-1), "start_draws must be an integer >= 0"),
    (dict(within=1.5), "within must"),
])
def test_a_bad_criterion_is_refused_naming_what_is_valid(fields, match):
    with pytest.raises(ValueError, match=match):
        GoalCriterion(**fields)


def test_select_passes_over_a_config_that_cannot_fit_and_keeps_the_best(point_mass):
    neutral = AIPoLConfig.from_record(dict(_SMALL, cd_controller="neutral"))
    good = AIPoLConfig.from_record(_SMALL)
    chosen = select([neutral, good], point_mass, seed=0, tries=2, criterion=_SHORT,
                    settle=False)
    assert chosen.index == 1
    failed = [entry for entry in chosen.scores if entry[0] == 0]
    assert len(failed) == 2 and all("never leave the target" in e[2] for e in failed)
    kept = max((e for e in chosen.scores if e[0] == 1), key=lambda e: e[2].score)
    assert chosen.seed == kept[1]
    assert chosen.agent.env is point_mass
    # The same seed, the same choice and the same agent.
    again = select([neutral, good], point_mass, seed=0, tries=2, criterion=_SHORT,
                   settle=False)
    assert again.seed == chosen.seed
    assert again.scores[2][2].score == chosen.scores[2][2].score


def test_select_says_why_when_no_config_fits(point_mass):
    neutral = AIPoLConfig.from_record(dict(_SMALL, cd_controller="neutral"))
    with pytest.raises(ValueError, match="No candidate config fits this task: candidate 0"):
        select([neutral], point_mass, criterion=_SHORT)
    with pytest.raises(ValueError, match="non-empty sequence of AIPoLConfig"):
        select([], point_mass)
    with pytest.raises(ValueError, match="tries must be an integer >= 1"):
        select([neutral], point_mass, tries=0)


def test_mirrors_are_derived_off_where_the_task_declares_no_symmetry(point_mass):
    reacher = suite.load("dm_control/reacher", "easy", task_kwargs={"random": 0},
                         symmetries=())
    mirrored = AIPoLConfig.from_record(_SMALL)
    assert derived(mirrored, point_mass) == mirrored
    assert derived(mirrored, reacher).cd.mirror is False
    swing = candidates()["cartpole/swingup"]
    assert swing.near_goal is not None
    assert derived(swing, reacher).near_goal.config.cd.mirror is False


def test_the_candidates_are_the_distinct_screened_recipes():
    found = candidates()
    assert len(set(found.values())) == len(found) >= 4
    assert found["cartpole/balance"] == AIPoLConfig.for_domain("dm_control/cartpole",
                                                               task="balance")
    for domain in ("mountain_car", "bicycle", "pendulum"):  # the suite's own recipes too
        assert found[domain] == AIPoLConfig.for_domain(domain)


def test_an_episode_settles_when_it_stays_near_the_goal_without_drifting():
    radius, still = 0.1, np.full(100, 0.02)
    falling_in = np.concatenate([np.linspace(0.5, 0.05, 70), np.full(30, 0.05)])
    sliding_off = np.linspace(0.0, 0.09, 100)  # near throughout, but drifting away
    late = np.concatenate([np.full(80, 0.5), np.full(20, 0.0)])  # near for its last fifth
    noisy = 0.05 + 0.04 * np.sin(np.arange(100.0))  # jiggling about a point near the goal
    assert settled([still, falling_in, noisy], radius) == 1.0
    assert settled([sliding_off], radius) == 0.0
    assert settled([late], radius) == 0.0
    assert settled([late, still], radius, at_goal=[True, False]) == 1.0  # ended at the goal
    assert settled([still, sliding_off], radius) == 0.5


def test_the_episodes_cover_the_tasks_starts_one_for_narrow_starts(fitted, point_mass):
    criterion = GoalCriterion(episodes=5, start_draws=32)
    wide = criterion_starts(fitted, point_mass, criterion, seed=1)  # the mass anywhere
    assert len(wide) == 5 and len(set(wide)) == 5
    assert wide == criterion_starts(fitted, point_mass, criterion, seed=1)
    first = criterion_starts(fitted, point_mass, GoalCriterion(episodes=5, start_draws=0), 1)
    assert first[0] == wide[0] and len(first) == 5
    cartpole = suite.load("dm_control/cartpole", "balance", task_kwargs={"random": 0})
    balance = AIPoL(AIPoLConfig.from_record(_SMALL)).fit(cartpole, seed=0)
    # The pole starts within a few hundredths of a radian of upright: one start covers all.
    assert len(criterion_starts(balance, cartpole, criterion, seed=1)) == 1


def test_a_settled_episode_may_leave_the_goal_for_an_instant_but_not_for_long():
    radius, blips = 0.1, np.full(400, 0.03)
    blips[-100::25] = 0.12  # 4 % of the last quarter just outside, as a noisy rider makes it
    assert settled([blips], radius) == 1.0
    assert settled([blips], radius, within=1.0) == 0.0  # every step asked
    spinning = 0.03 + 0.5 * (np.sin(np.arange(400.0) / 5) > 0.5)  # passes the goal, goes on
    assert settled([spinning], radius) == 0.0


def test_a_fit_plays_no_episode_after_its_first_that_does_not_settle(fitted, point_mass):
    three = GoalCriterion(episodes=3, steps=80)
    fitted.set_pseudo_value(lambda rows: np.zeros(len(rows)))  # goes nowhere: never settles
    try:
        every = goal_score(fitted, point_mass, three, seed=3)
        first = goal_score(fitted, point_mass, three, seed=3, stop_unsettled=True)
    finally:
        fitted.set_pseudo_value(None)
    assert len(every.distances) == 3 and len(first.distances) == 1
    assert np.array_equal(first.distances[0], every.distances[0])
    assert first.model_steps < every.model_steps
    # The learned U, given time to reach the goal, settles and plays every episode.
    settling = goal_score(fitted, point_mass, GoalCriterion(episodes=3, steps=200), seed=3,
                          stop_unsettled=True)
    assert settling.settled == 1.0 and len(settling.distances) == 3


def test_an_episode_the_task_ends_away_from_the_goal_counts_its_rest_as_far():
    bicycle = suite.load("bicycle", "balance", task_kwargs={"random": 0})
    agent = AIPoL(AIPoLConfig.from_record(dict(_SMALL, tail=0))).fit(bicycle, seed=0)
    agent.set_pseudo_value(lambda rows: np.zeros(len(rows)))  # steers nowhere: it falls
    criterion = GoalCriterion(episodes=1, steps=2000)
    result = goal_score(agent, bicycle, criterion, seed=0)
    gaps = result.distances[0]
    assert len(gaps) == criterion.steps
    fell = int(np.argmax(gaps == 1.0))
    assert 0 < fell < criterion.steps and np.all(gaps[fell:] == 1.0)
    assert result.settled == 0.0 and result.score < 0.5


def test_the_estimated_cost_grows_with_the_cds_and_the_planner():
    small = AIPoLConfig.from_record(_SMALL)
    criterion = GoalCriterion()
    more_cds = small.replace_paths({"cd.n_cds": 40})
    deeper = small.replace_paths({"planner.lookahead": 2})
    cost = selection_cost(small, 9, criterion)
    assert selection_cost(more_cds, 9, criterion) > cost
    assert selection_cost(deeper, 9, criterion) > cost
    assert selection_cost(small, 25, criterion) > cost
    # A decision followed for two steps simulates half as much per step.
    assert GreedyOptions(hold=2, commit=2).simulated_steps(9) == (
        GreedyOptions(hold=2).simulated_steps(9) / 2)
    assert SamplingOptions(replan=3).simulated_steps(3) == 2 * SamplingOptions(
        replan=6).simulated_steps(3)


def test_select_tries_the_cheapest_first_and_stops_once_one_settles(point_mass):
    cheap = candidates()["point_mass/easy"]
    dear = cheap.replace_paths({"cd.n_cds": 40, "planner.lookahead": 2})
    criterion = GoalCriterion(episodes=2, steps=200)
    chosen = select([dear, cheap], point_mass, seed=0, criterion=criterion)
    assert chosen.scores[0][0] == 1  # the cheap config, though listed second, went first
    assert chosen.scores[0][2].settled == 1.0
    assert len(chosen.scores) == 1 and chosen.index == 1
    every = select([dear, cheap], point_mass, seed=0, criterion=criterion, settle=False)
    assert [entry[0] for entry in every.scores] == [1, 0]
    # A config's fit seed is its own, whatever the order it is tried in.
    assert every.scores[0][1] == chosen.scores[0][1]


def test_train_select_refuses_a_config_of_its_own_before_any_fit(tmp_path):
    from _helpers import run_cli

    for extra in (["--set", "u.ranker.C=3"], ["--model-free"]):
        code, err = run_cli(["train", "dm_control/point_mass", "easy", "--select", "1",
                             "--out", str(tmp_path / "a.npz"), *extra])
        assert code == 2 and "--select chooses among the candidate recipes" in err
    assert not (tmp_path / "a.npz").exists()


def test_for_task_returns_the_chosen_fitted_agent_in_one_call(point_mass):
    agent = for_task(point_mass, seed=0)
    record = agent.selection_
    assert record.agent is None and agent.env is point_mass
    assert agent.config == derived(list(candidates().values())[record.index], point_mass)
    assert record.scores[-1][0] == record.index and record.scores[-1][2].settled == 1.0
    # A stable goal: neutral CDs from it never leave it, so that candidate is passed over.
    assert any(isinstance(entry[2], str) for entry in record.scores)
    again = for_task(point_mass, seed=0)
    assert again.config == agent.config and again.selection_.seed == record.seed
