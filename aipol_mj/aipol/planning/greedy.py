"""The greedy planner of AIPoL: pi_U through the known transition model (Eq. 5-6).

Both score every candidate in one vectorised call to the ranking function (one
``decision_function`` call per decision) and break ties deterministically, so a policy is a
function of the state (pi_U with ``commit`` > 1 aside: of the state at its last decision):
pi_U towards the neutral action (as the sampling planner, so that on
a constant U the greedy control holds still rather than pushing every actuator to -1), then
the lowest action index; pi_Q towards the lowest action index.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from dm_control.rl import control

from aipol_mj.aipol.planning.options import branch_horizon
from aipol_mj.aipol.planning.protocol import TaskModel
from aipol_mj.aipol.value.features import StateFeatures
from aipol_mj.model import TransitionModel
from aipol_mj.ranking.protocol import Scorer
from aipol_mj.suite import protocol
from aipol_mj.suite.environment import seed_task


def noise_draws(
    env: control.Environment, samples: int, horizon: int, seed: int
) -> np.ndarray | None:
    """Eq. 6's k = ``samples`` draws of the task noise over ``horizon`` steps, (k, horizon, dim).

    Drawn once from the task's generator seeded by ``seed`` and kept for every decision
    (common random numbers, see `ValueGreedyPolicy`); None for a noise-free task or k = 0,
    where pi_U plans on the noise-free model (Eq. 5).
    """
    if not (protocol.noise_dim(env.task) and samples):
        return None
    seed_task(env, seed)
    return np.asarray(env.task.sample_noise((samples, horizon)), dtype=float)


def action_sequences(n_actions: int, lookahead: int) -> np.ndarray:
    """All (n_actions ** lookahead, lookahead) sequences, the first action varying slowest."""
    return np.array(list(itertools.product(range(n_actions), repeat=lookahead)), dtype=np.intp)


def _checked_commit(commit, hold: int) -> int:
    if not (isinstance(commit, (int, np.integer)) and not isinstance(commit, bool)
            and 1 <= commit <= hold):
        raise ValueError(f"commit must be an integer in [1, hold={hold}] (control steps "
                         f"each decision is followed for), got {commit!r}.")
    return int(commit)


def _neutral_of(model) -> int | None:
    """The index of the task's all-zero action, if the model knows its task and it has one."""
    if not isinstance(model, TaskModel):
        return None
    zero = np.flatnonzero(np.all(np.asarray(model.task.actions) == 0.0, axis=1))
    return int(zero[0]) if zero.size else None


def _check_counts(hold: Any, tail: Any, tail_top: Any) -> None:
    """A ValueError for a hold, tail or tail_top that is not an integer in range."""
    for name, number, low, unit in (
        ("hold", hold, 1, "control steps per action"),
        ("tail", tail, 0, "control steps after the look-ahead"),
        ("tail_top", tail_top, 0, "continuations per first action; 0: all"),
    ):
        integer = isinstance(number, (int, np.integer)) and not isinstance(number, bool)
        if not integer or number < low:
            raise ValueError(f"{name} must be an integer >= {low} ({unit}), got {number!r}.")


class ValueGreedyPolicy:
    """pi_U: the action whose predicted successors have the largest pseudo-value U.

    With ``lookahead`` l = 1 this is Eq. 5 (noise-free model) or Eq. 6 (``noise`` holds k
    draws of the task noise, and U(s') is averaged over them). With l > 1 it is the
    look-ahead policy of Sec. 4.3: argmax_a max_{a_2..a_l} E U(s^(l)), the max taken over the
    continuations of each first action. With ``hold`` L > 1 every action of a sequence is
    held for L control steps (the commitment to an action over a sequence of time-steps of
    Sec. 5), so a branch spans l * L steps at the cost of |A|^l branches; the failure ranking
    below then sees L times further (``docs/deviations.md`` has the bicycle's figures). Every
    branch (|A|^l sequences x k draws) goes to ``model.predict`` in one batched call.

    With ``tail`` T > 0 each branch goes on for T more control steps of one fixed action
    (``tail_action``, the neutral one in `AIPoL`) before U is read: act, let the system coast,
    then evaluate. This is Sec. 5's remedy for latency in its cheapest form, |A|^l branches of
    l * L + T steps: an action whose effect reverses once the system settles (the bicycle's
    rider shift kicks the lean rate at once, and the lean follows the other way) scores by
    where it really leads. With ``tail_top`` m > 0 (and l > 1) only the m best continuations
    of each first action, ranked without the tail, get one: |A|^l branches of l * L steps,
    then |A| * m branches of l * L + T steps, instead of |A|^l of the latter.

    Terminal branches are ranked before U: a branch that fails (the task's ``failed``, e.g.
    the bicycle falls) anywhere inside the look-ahead (tail included) scores below every
    branch that does not, and one that reaches the goal above every branch that does not;
    with noise, by the number of draws that fail (fewer is better), then that reach the goal,
    then by the mean of U.

    The noise draws are fixed when the policy is built (common random numbers): every
    decision compares the actions under the same k disturbances, and the policy stays a
    function of the state alone.

    Args:
      model: The transition model of the env the policy acts in.
      value: U on feature rows, e.g. a fitted RankSVM's ``decision_function``.
      features: The observation-to-feature map U was fitted on.
      lookahead: l >= 1 decisions per branch.
      noise: None, or (k, l * L + T, noise_dim) task noise draws
        (``task.sample_noise((k, l * L + T))``).
      hold: L >= 1 control steps each action of a branch is held for.
      tail: T >= 0 control steps of ``tail_action`` after the look-ahead.
      tail_action: The action index of the tail (required when T > 0).
      tail_top: m >= 0 continuations per first action that get the tail (0: all of them).
      neutral: The action index tied first actions go to (default: the all-zero row of the
        task's actions, if any; else the lowest tied index).
      commit: C in [1, L] control steps each decision's first action is followed for, as
        its branch held it, before the next decision (a C-th of the cost per control step).
        Calls must then follow one episode's states (``TransitionModel.get_state()``, time
        first): a state whose time does not follow the last one's decides anew.
    """

    def __init__(
        self,
        model: TransitionModel,
        value: Scorer,
        features: StateFeatures,
        lookahead: int = 1,
        noise: np.ndarray | None = None,
        hold: int = 1,
        tail: int = 0,
        tail_action: int | None = None,
        tail_top: int = 0,
        neutral: int | None = None,
        commit: int = 1,
    ) -> None:
        _check_counts(hold, tail, tail_top)
        self.commit = _checked_commit(commit, hold)
        self.reset()
        self.model = model
        self.value = value
        self.features = features
        self.lookahead = int(lookahead)
        self.hold = int(hold)
        self.tail = int(tail)
        self.n_actions = model.n_actions
        self.neutral = _neutral_of(model) if neutral is None else neutral
        if self.tail and (
            tail_action is None or not 0 <= int(tail_action) < self.n_actions
        ):
            raise ValueError(
                f"A tail needs tail_action, an action index in [0, {self.n_actions - 1}], "
                f"got {tail_action!r}."
            )
        self.tail_action = None if tail_action is None else int(tail_action)
        head = branch_horizon(self.lookahead, self.hold)
        self.horizon = branch_horizon(self.lookahead, self.hold, self.tail)
        heads = np.repeat(action_sequences(self.n_actions, self.lookahead), self.hold, axis=1)
        sequences = np.concatenate(
            [heads, np.full((len(heads), self.tail), self.tail_action or 0, dtype=np.intp)],
            axis=1,
        )
        self.n_sequences = len(sequences)
        continuations = self.n_sequences // self.n_actions
        self.tail_top = int(tail_top) if self.tail and 0 < tail_top < continuations else 0
        self.n_draws, self._noise = self._tiled_noise(noise)
        self._sequences = np.ascontiguousarray(np.repeat(sequences, self.n_draws, axis=0))
        # Weight of one failing draw: more than all goal draws and any spread of U together.
        self._fail_weight = float(self.n_draws + 1)
        # Only the end of a branch is scored: its last observation and its terminal flags.
        self._branches = model.branches(self._sequences, self._noise, final_only=True)
        self._heads = None
        if self.tail_top:
            head_noise = None if self._noise is None else self._noise[:, :head]
            self._heads = model.branches(self._sequences[:, :head], head_noise, final_only=True)
            self._draw_rows = np.arange(self.n_draws)

    def _tiled_noise(self, noise: np.ndarray | None) -> tuple[int, np.ndarray | None]:
        """(k, the draws tiled over the sequences: branch b = sequence b // k under draw
        b % k), or (1, None) without noise."""
        if noise is None:
            return 1, None
        noise = np.asarray(noise, dtype=float)
        if noise.ndim != 3 or noise.shape[1] != self.horizon:
            raise ValueError(
                f"noise must have shape (k, lookahead * hold + tail={self.horizon}, "
                f"noise_dim), got {noise.shape}."
            )
        return len(noise), np.ascontiguousarray(np.tile(noise, (self.n_sequences, 1, 1)))

    @property
    def n_branches(self) -> int:
        """Branches predicted per decision (with ``tail_top``, both stages together)."""
        if self.tail_top:
            return len(self._sequences) + self.n_actions * self.tail_top * self.n_draws
        return len(self._sequences)

    @property
    def branch_steps(self) -> int:
        """Control steps predicted per decision, summed over the branches."""
        if self.tail_top:
            second = self.n_actions * self.tail_top * self.n_draws
            return len(self._sequences) * (self.horizon - self.tail) + second * self.horizon
        return len(self._sequences) * self.horizon

    def _scores(self, prediction) -> np.ndarray:
        """One score per sequence of ``prediction`` (draws averaged, terminal ranks first)."""
        u = self.value(self.features(prediction.observations[:, -1]))
        goal, failed = prediction.goal_reached[:, -1], prediction.failed[:, -1]
        if self.n_draws > 1:
            shape = (-1, self.n_draws)
            u = u.reshape(shape).mean(axis=1)
            goal, failed = goal.reshape(shape).sum(axis=1), failed.reshape(shape).sum(axis=1)
        if goal.any() or failed.any():
            # Lexicographic (fewest failures, most goals, largest E U) as one number: the U
            # term spans less than 1 after dividing by its range, the counts are integers.
            low = u.min()
            u = (goal - self._fail_weight * failed) + (u - low) / (u.max() - low + 1.0)
        return u

    def action_scores(self, state: np.ndarray) -> np.ndarray:
        """(n_actions,) scores of each first action from ``state``; the policy takes the max."""
        if not self.tail_top:
            scores = self._scores(self._branches.predict(state))
            return scores.reshape(self.n_actions, -1).max(axis=1)
        heads = self._scores(self._heads.predict(state)).reshape(self.n_actions, -1)
        # The m best continuations of each first action (ties: the lowest index), then their
        # branches with the tail, all draws of each.
        best = np.argsort(-heads, axis=1, kind="stable")[:, : self.tail_top]
        sequences = (best + np.arange(self.n_actions)[:, None] * heads.shape[1]).ravel()
        rows = (sequences[:, None] * self.n_draws + self._draw_rows).ravel()
        scores = self._scores(self._branches.predict(state, rows))
        return scores.reshape(self.n_actions, -1).max(axis=1)

    def reset(self) -> None:
        """Forgets the last decision: the next call decides (with ``commit`` > 1)."""
        self._time, self._since, self._action = None, 0, None

    def __call__(self, state: np.ndarray) -> int:
        """The action index pi_U(state) for a ``TransitionModel.get_state()`` vector; tied
        best actions go to the neutral one, else to the lowest index. With ``commit`` C > 1
        the last decision's action for C steps of its episode, then a new decision."""
        if self.commit == 1:
            return self.decide(state)
        time = float(np.asarray(state, dtype=float)[0])
        follows = self._time is not None and time > self._time
        self._time = time
        if not (follows and self._since < self.commit):
            self._action, self._since = self.decide(state), 0
        self._since += 1
        return self._action

    def decide(self, state: np.ndarray) -> int:
        """pi_U(state) decided now, whatever ``commit`` holds."""
        scores = self.action_scores(state)
        best = scores == scores.max()
        if self.neutral is not None and best[self.neutral]:
            return self.neutral
        return int(np.argmax(best))
