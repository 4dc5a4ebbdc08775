"""Choosing among candidate configs without the reward: a goal-proximity criterion.

AIPoL knows the goal state (the CDs start there) and, model-based, the exact model. So a
fitted agent can be judged before it is used, without the task's reward or success flag:
play it for a few episodes from the task's own starts and measure how close to the goal
state it brings the system and keeps it. `goal_score` is that measure, `select` fits every
candidate config (and, with ``tries``, several seeds of each) and keeps the best-scoring
agent: a training whose U is bad scores low and is refitted rather than used.

Closeness is read in U's own feature space (``agent.features_``: the task's feature columns,
scaled to [0, 1] by its bounds, angles as (cos, sin)), as the distance to the nearest CD
start over the space's diameter; a task's ``goal_reached`` counts the rest of an episode
that reached it as at the goal, and the rest of one that ended elsewhere (the bicycle fell)
as at the far end. The reward is never read.

`select` tries the candidates cheapest first (the model steps their training and their
criterion's episodes cost, estimated: `selection_cost`) and, by default, stops at the first
whose every episode settles at the goal: a candidate that reaches the goal and stays there
leaves the others little to win, and the selection's cost is then about one training and
its criterion's episodes. `for_task(env)` is that selection over the declared candidates,
in one call (``from aipol_mj.aipol import for_task``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence

import numpy as np
from dm_control.rl import control

from aipol_mj.aipol.agent import AIPoL
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.aipol.recipes.defaults import DEFAULTS, recipe_values
from aipol_mj.aipol.recipes.dm_control_defaults import DM_CONTROL_DEFAULTS
from aipol_mj.params import Integer
from aipol_mj.suite import protocol
from aipol_mj.suite.environment import (
    dm_environment,
    episode_steps,
    flat_observation,
    seed_task,
    task_actions,
)
from aipol_mj.validation import validate_number

_COUNT = Integer(1)
_DRAWS = Integer(0)


@dataclasses.dataclass(frozen=True)
class GoalCriterion:
    """How `goal_score` plays and scores a fitted agent.

    Attributes:
      episodes: Episodes played from the task's own start distribution.
      steps: Control steps each episode is cut to (None: the task's whole episode).
      radius: The goal's neighbourhood, a fraction of the feature space's diameter: a step
        scores exp(-(d / radius)^2 / 2) at distance d from the goal, and counts as near the
        goal when d <= radius.
      within: The fraction of an episode's last quarter that must lie within ``radius`` for
        the episode to settle (`settled`).
      start_draws: Starts drawn from the task's distribution to choose the episodes' starts
        from (`criterion_starts`): as few as cover them within ``radius``, at most
        ``episodes``. 0: the first ``episodes`` drawn, however close together.
    """

    # The most episodes: an agent can settle from one start and spin past the goal from the
    # next, so a task of widely spread starts gets several; one of narrow starts, one.
    episodes: int = 8
    # Long episodes rather than short ones: a cart drifting off while its pole stands stays
    # near the goal for 300 steps and leaves it later (docs/selection.md).
    steps: int | None = 1000
    radius: float = 0.1
    # Not every step: a bicycle kept upright under its rider's noise leaves the neighbourhood
    # for an instant now and then (1.6 % of the steps, docs/selection.md).
    within: float = 0.95
    start_draws: int = 64

    def __post_init__(self) -> None:
        _COUNT.check("episodes", self.episodes)
        _DRAWS.check("start_draws", self.start_draws)
        if self.steps is not None:
            _COUNT.check("steps", self.steps)
        validate_number("radius", self.radius, 0.0, 1.0, low_open=True)
        validate_number("within", self.within, 0.0, 1.0, low_open=True)


@dataclasses.dataclass(frozen=True)
class GoalScore:
    """`goal_score`'s figures, each a mean over the episodes.

    Attributes:
      score: The mean over steps of exp(-(d / radius)^2 / 2): 1 at the goal throughout.
      near: The fraction of steps within ``radius`` of the goal.
      first_near: The first step within ``radius`` (the episode's length if never).
      settled: The fraction of the episodes played that settle at the goal: within
        ``radius`` over their last quarter and not drifting away, or ended by the task at
        it (`settled`).
      model_steps: Control steps the episodes and their decisions simulated in the model.
      seconds: Wall time of the episodes.
      distances: Each episode's distance to the goal at each step (`goal_distances`; an
        episode that ended at the goal padded with zeros to its length).
    """

    score: float
    near: float
    first_near: float
    settled: float
    model_steps: int
    seconds: float
    distances: tuple[np.ndarray, ...] = dataclasses.field(repr=False, compare=False,
                                                          default=())


def goal_distances(agent: AIPoL, observations: np.ndarray) -> np.ndarray:
    """The distance of each flat observation (n, obs_dim) to the nearest CD start, in U's
    feature space, over that space's diameter."""
    features = agent.features_
    goals = features(np.stack([cd.observations[0] for cd in agent.counter_demonstrations_]))
    points = features(np.asarray(observations, dtype=float))
    gaps = np.linalg.norm(points[:, None, :] - goals[None, :, :], axis=-1).min(axis=1)
    return gaps / features.diameter


def goal_score(
    agent: AIPoL,
    env: control.Environment,
    criterion: GoalCriterion = GoalCriterion(),
    seed: int = 0,
    stop_unsettled: bool = False,
) -> GoalScore:
    """Plays ``agent`` in ``env`` (the env it plans in) from the starts `criterion_starts`
    chooses with ``seed`` and scores their closeness to the goal (`GoalCriterion`). With
    ``stop_unsettled``, no episode is played after the first that does not settle: the agent
    has then failed the test `select` stops on, and its figures are over those played."""
    env = dm_environment(env)
    if agent.env is not env:
        agent.bind(env)
    model = agent.transition_model
    simulated_before = model.predicted_steps if model is not None else 0
    started = time.perf_counter()
    seeds = criterion_starts(agent, env, criterion, seed)
    # The steps an episode plays unless the task ends it: the criterion's, or the task's limit.
    limit = min(criterion.steps or np.inf, episode_steps(env))
    length = int(limit) if np.isfinite(limit) else None
    distances, at_goal, played = [], [], 0
    for episode_seed in seeds:
        observations, reached = _play(agent, env, int(episode_seed), criterion.steps)
        played += len(observations) - 1
        gaps = goal_distances(agent, observations[1:])
        # An episode the task ended early counts the rest at the goal if it ended there and
        # at the far end (distance 1) if not: a fall is not a short success.
        rest = max((length or len(gaps)) - len(gaps), 0)
        gaps = np.concatenate([gaps, np.full(rest, 0.0 if reached else 1.0)])
        distances.append(gaps)
        at_goal.append(reached)
        if stop_unsettled and settled([gaps], criterion.radius, [reached],
                                      criterion.within) < 1.0:
            break
    simulated = (model.predicted_steps if model is not None else 0) - simulated_before
    score, near, first_near = proximity(distances, criterion.radius)
    return GoalScore(score, near, first_near,
                     settled(distances, criterion.radius, at_goal, criterion.within),
                     int(simulated + played), time.perf_counter() - started,
                     tuple(distances))


def criterion_starts(agent: AIPoL, env: control.Environment, criterion: GoalCriterion,
                     seed: int) -> list[int]:
    """The episode seeds `goal_score` plays from: of ``criterion.start_draws`` starts drawn
    from the task's distribution with ``seed``, the first, then each the farthest from those
    chosen (in U's feature space, over its diameter), until every draw lies within
    ``criterion.radius`` of a chosen one or ``criterion.episodes`` are chosen. Starts that
    all lie close together give one episode; widely spread ones, the most."""
    draws = np.random.SeedSequence(seed).generate_state(
        max(criterion.episodes, criterion.start_draws))
    if criterion.start_draws == 0:
        return [int(s) for s in draws[:criterion.episodes]]
    starts = []
    for draw in draws:
        seed_task(env, int(draw))
        env.reset()
        starts.append(flat_observation(env))
    features = agent.features_
    points = features(np.stack(starts))
    chosen = [0]
    gaps = np.linalg.norm(points - points[0], axis=1) / features.diameter
    while len(chosen) < criterion.episodes and gaps.max() > criterion.radius:
        far = int(np.argmax(gaps))
        chosen.append(far)
        gaps = np.minimum(gaps, np.linalg.norm(points - points[far], axis=1)
                          / features.diameter)
    return [int(draws[i]) for i in chosen]


def settled(distances: Sequence[np.ndarray], radius: float,
            at_goal: Sequence[bool] | None = None, within: float = 0.95) -> float:
    """The fraction of episodes (their goal distances per step) that the task ended at the
    goal (``at_goal``) or that settle there: within ``radius`` at a fraction ``within`` of
    the steps of their last quarter, and not drifting away over it (its least-squares rise
    at most ``radius`` / 10: a cart sliding off while its pole stands is near the goal for a
    while, not at it)."""
    at_goal = [False] * len(distances) if at_goal is None else at_goal
    out = []
    for gaps, ended in zip(distances, at_goal, strict=True):
        last = np.asarray(gaps[(3 * len(gaps)) // 4:], dtype=float)
        rise = (np.polyfit(np.arange(len(last)), last, 1)[0] * (len(last) - 1)
                if len(last) > 1 else 0.0)
        near = bool(len(last)) and np.mean(last <= radius) >= within
        out.append(ended or bool(near and rise <= radius / 10))
    return float(np.mean(out))


def proximity(distances: Sequence[np.ndarray], radius: float) -> tuple[float, float, float]:
    """(score, near, first_near) of `GoalScore` from each episode's goal distances per step,
    for the neighbourhood ``radius``."""
    scores, nears, firsts = [], [], []
    for gaps in distances:
        near = gaps <= radius
        scores.append(float(np.mean(np.exp(-0.5 * (gaps / radius) ** 2))))
        nears.append(float(near.mean()))
        firsts.append(float(np.argmax(near)) if near.any() else float(len(near)))
    return float(np.mean(scores)), float(np.mean(nears)), float(np.mean(firsts))


def _play(agent: AIPoL, env: control.Environment, seed: int,
          steps: int | None) -> tuple[np.ndarray, bool]:
    """One episode's flat observations (the start first) and whether it ended at the goal;
    the reward is not read."""
    seed_task(env, seed)
    time_step = env.reset()
    agent.begin_episode()  # nothing kept from the last episode (pi_Q's committed action)
    observations = [flat_observation(env)]
    while not time_step.last() and (steps is None or len(observations) <= steps):
        time_step = env.step(agent.actions_[agent.act_now()])
        observations.append(flat_observation(env))
    observations = np.array(observations)
    reached = bool(time_step.last() and protocol.goal_reached(env.task, observations[-1:])[0])
    return observations, reached


def candidates() -> dict[str, AIPoLConfig]:
    """The declared candidate set: every distinct screened recipe, of the suite's domains
    (their default tasks: ``'mountain_car'``, ``'bicycle'``, ``'pendulum'``) and of the
    dm_control tasks (named by the first task it was screened on: ``'cartpole/balance'``)."""
    records = {domain: recipe_values(domain) for domain in DEFAULTS}
    records.update({f"{domain}/{task}": fields
                    for (domain, task), fields in DM_CONTROL_DEFAULTS.items()})
    out: dict[str, AIPoLConfig] = {}
    for name, fields in records.items():
        config = AIPoLConfig.from_record(fields)
        if config not in out.values():
            out[name] = config
    return out


def derived(config: AIPoLConfig, env: control.Environment) -> AIPoLConfig:
    """``config`` with what the task decides derived from it: no CD or Q mirror where the
    task declares no state symmetry (the near-goal agent's too)."""
    task = dm_environment(env).task
    if protocol.observation_symmetries(task):
        return config
    paths = {"cd.mirror": False}
    if config.q is not None:
        paths["q.mirror"] = False
    if config.near_goal is not None:
        paths["near_goal.config.cd.mirror"] = False
    return config.replace_paths(paths)


@dataclasses.dataclass(frozen=True)
class Selection:
    """What `select` chose and why.

    Attributes:
      agent: The best-scoring fitted agent, bound to the env (None in the record
        `for_task` keeps on the agent itself).
      index: Its candidate's index in the configs given.
      seed: The seed it was fitted with.
      scores: (candidate index, fit seed, `GoalScore`, or the fit's error message) of every
        fit, in order.
      fit_seconds: Wall time of all the fits.
    """

    agent: AIPoL | None
    index: int
    seed: int
    scores: tuple[tuple[int, int, GoalScore], ...]
    fit_seconds: float


def acting_cost(config: AIPoLConfig, n_actions: int) -> float:
    """Model steps ``config``'s planner simulates per control step on a task of ``n_actions``
    actions (0 for a model-free agent, which simulates none); the near-goal agent's aside."""
    return 0.0 if config.q is not None else config.planner.simulated_steps(n_actions)


#: Model steps one CD state of a training is counted as: its simulation and ranking took
#: the time of 4-7 model steps in well-conditioned fits (cartpole/balance and ball_in_cup's
#: recipes on their tasks), and far more where long random CDs wander (the bicycle's recipe
#: on the cart-pole: 122 s); the weight puts the large trainings late.
RANKING_STEPS_PER_STATE = 20


def selection_cost(config: AIPoLConfig, n_actions: int, criterion: GoalCriterion,
                   task_steps: float = 1000) -> float:
    """The model steps, about, that fitting and scoring ``config`` costs on a task of
    ``n_actions`` actions when it does not settle: its CD states (its CDs times their length)
    at `RANKING_STEPS_PER_STATE` each, and its `acting_cost` over the criterion's first
    episode (``task_steps`` where the criterion does not cut it). `select` plays no more
    episodes of a candidate that does not settle, and stops at the first that does."""
    states = config.cd.n_cds * config.cd.length
    steps = criterion.steps or task_steps
    return RANKING_STEPS_PER_STATE * states + acting_cost(config, n_actions) * steps


def select(
    configs: Sequence[AIPoLConfig],
    env: control.Environment,
    seed: int = 0,
    tries: int = 1,
    criterion: GoalCriterion = GoalCriterion(),
    settle: bool = True,
) -> Selection:
    """Fits each config (`derived` for the task) ``tries`` times, seeds drawn from ``seed``,
    on ``env`` and keeps the agent of the highest `goal_score`; no reward is read.

    The configs are tried cheapest first (`selection_cost`; ties in the order given) and,
    with ``settle``, the search stops after the first fit whose every criterion episode
    settles at the goal (`GoalScore.settled`); a fit's episodes stop at its first that does
    not (`goal_score`'s ``stop_unsettled``). Ties go to the earlier fit; a config that
    cannot fit this task (its CDs never leave the goal, say) is passed over with its error
    kept, and a ValueError lists them all if none fits.
    """
    configs = list(configs)
    if not configs or not all(isinstance(config, AIPoLConfig) for config in configs):
        raise ValueError("configs must be a non-empty sequence of AIPoLConfig.")
    _COUNT.check("tries", tries)
    env = dm_environment(env)
    # A config's fit seeds follow its index, not the order it is tried in.
    fit_seeds = np.random.SeedSequence(seed).generate_state(len(configs) * tries + 1)
    score_seed = int(fit_seeds[-1])
    n_actions = len(task_actions(env))
    limit = episode_steps(env)
    costs = [selection_cost(config, n_actions, criterion, limit if np.isfinite(limit)
                            else 1000) for config in configs]
    order = sorted(range(len(configs)), key=costs.__getitem__)
    scores, best, fit_seconds = [], None, 0.0
    for index in order:
        for attempt in range(tries):
            fit_seed = int(fit_seeds[index * tries + attempt])
            try:
                agent = AIPoL(derived(configs[index], env)).fit(env, seed=fit_seed)
            except ValueError as error:
                scores.append((index, fit_seed, str(error)))
                continue
            fit_seconds += agent.fit_seconds_["total"]
            result = goal_score(agent, env, criterion, score_seed, stop_unsettled=settle)
            scores.append((index, fit_seed, result))
            if best is None or result.score > best[2].score:
                best = (index, fit_seed, result, agent)
            if settle and result.settled == 1.0:
                return _chosen(best, scores, fit_seconds, env)
    return _chosen(best, scores, fit_seconds, env)


def _chosen(best, scores: list, fit_seconds: float, env: control.Environment) -> Selection:
    if best is None:
        raise ValueError("No candidate config fits this task: " + "; ".join(
            f"candidate {index}: {error}" for index, _, error in scores))
    index, fit_seed, _, agent = best
    return Selection(agent.bind(env), index, fit_seed, tuple(scores), fit_seconds)


def for_task(env: control.Environment, seed: int = 0, tries: int = 1) -> AIPoL:
    """The fitted agent for a task nobody tuned, chosen without its reward: the declared
    `candidates` tried cheapest first on ``env``, ``tries`` fits each, until one settles at
    the goal in the model (`select`). The choice and every candidate's score are in the
    agent's ``selection_`` (a `Selection` whose ``agent`` is None)."""
    chosen = select(list(candidates().values()), env, seed=seed, tries=tries)
    chosen.agent.selection_ = dataclasses.replace(chosen, agent=None)
    return chosen.agent
