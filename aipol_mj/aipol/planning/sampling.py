"""A receding-horizon sampling planner on U: the pseudo-value as the terminal value of an MPC.

The greedy planner (`aipol_mj.aipol.planning.greedy.ValueGreedyPolicy`) looks |A|^l branches of a
few steps ahead. A swing-up takes several swings, which no such look-ahead sees. Here U is
read at the end of long action sequences (as TD-MPC reads its learned value at the end of
its plan): every ``replan`` control steps the planner samples sequences of held actions
(Sec. 5's commitment to an action over several time-steps), rolls them all out from the
current state in one batched ``TransitionModel`` call, and follows the best one until the
next replan. The last best sequence, shifted by the steps since, and mutations of it are
among the candidates (warm start), so a good plan is kept until a better one is found.

Two samplers (``method``): 'sampling', predictive sampling (one batch per replan: the warm
start, its mutations and uniform random sequences), and 'cem', the cross-entropy method over
a categorical distribution per held segment (``iterations`` batches per replan).

The planner holds its plan between calls, so unlike the greedy policy it is not a function of
the state alone: it is a function of the episode so far. A state whose time does not follow
the last one's starts a new episode (new plan, generator reseeded by ``seed``), so the same
seed and start give the same trajectory.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from aipol_mj.aipol.planning.greedy import Scorer
from aipol_mj.aipol.planning.options import SamplingOptions
from aipol_mj.aipol.planning.protocol import PlanningProblem
from aipol_mj.aipol.value.features import StateFeatures
from aipol_mj.model import TransitionModel
from aipol_mj.suite.common import SensorObservation


class SamplingPolicy:
    """pi_U by receding-horizon sampling: argmax over sampled held-action sequences of U at
    their end (plus ``along`` times the mean U at the ends of their segments; where the
    observations are read back from states, only those ends are read, and the goal and
    failure flags come from them).

    Terminal branches are ranked before U, as in `ValueGreedyPolicy`: a sequence that fails
    anywhere scores below every one that does not, one that reaches the goal above every one
    that does not, and among those an earlier goal is better. Ties go to the lowest candidate,
    the warm start first: with a constant U the planner keeps its first plan (the neutral
    action), so the control shows what U contributes.

    Args:
      model: The transition model of the env the policy acts in.
      value: U on feature rows (B, dim) -> (B,).
      features: The observation-to-feature map U was fitted on.
      options: Its `SamplingOptions` (the defaults where None), with ``overrides`` (any
        of their fields) merged in.
      region: Flat observations -> bool, states to reach (a near-goal agent's): a sequence
        that ends in it outscores any that does not, below the goal; None: U alone.
      initial_action: The action of the first plan (default: the neutral one, else 0).
    """

    def __init__(
        self,
        model: TransitionModel,
        value: Scorer,
        features: StateFeatures,
        options: SamplingOptions | None = None,
        region=None,
        initial_action: int | None = None,
        **overrides,
    ) -> None:
        # The options are spelled once, in SamplingOptions, and merged here once.
        try:
            options = dataclasses.replace(options or SamplingOptions(), **overrides)
        except TypeError as error:  # a name SamplingOptions does not have
            raise ValueError(f"{error}; valid: "
                             f"{[f.name for f in dataclasses.fields(SamplingOptions)]}.") from None
        self.options = options
        vars(self).update(options.to_dict())
        self.horizon = options.horizon()
        self.along = float(options.along)
        self.region = region
        self.model = model
        self.value = value
        self.features = features
        self.n_actions = model.n_actions
        if initial_action is None:
            zero = np.flatnonzero(np.all(np.asarray(model.task.actions) == 0.0, axis=1))
            initial_action = int(zero[0]) if zero.size else 0
        if not 0 <= int(initial_action) < self.n_actions:
            raise ValueError(f"initial_action must lie in [0, {self.n_actions - 1}].")
        self.initial_action = int(initial_action)
        # Observations of every step are cheap with sensors; through the task's own
        # get_observation each costs a Python call, so only the segment ends are read (with
        # ``along``) or the end alone.
        self._all_steps = isinstance(model.observation_map, SensorObservation)
        self._segment_ends = np.arange(self.segment_steps - 1, self.horizon, self.segment_steps)
        self.reset()

    @property
    def n_branches(self) -> int:
        """Sequences rolled out per replan (every batch together)."""
        per_batch = 1 + self.mutations + self.sequences
        return per_batch * self.iterations

    @property
    def branch_steps(self) -> int:
        """Control steps predicted per replan, summed over the branches."""
        return self.n_branches * self.horizon

    def reset(self) -> None:
        """Forgets the plan and reseeds the sampler: the next call starts an episode."""
        self.rng = np.random.default_rng(self.seed)
        self.plan = np.full(self.horizon, self.initial_action, dtype=np.intp)
        self._since = None  # control steps since the last replan; None: none yet
        self._time = None
        self.replans = 0

    # Sampling --------------------------------------------------------------------------

    def shifted(self, steps: int) -> np.ndarray:
        """The plan ``steps`` control steps on, its last action held to fill the horizon."""
        steps = min(int(steps), self.horizon)
        return np.concatenate([self.plan[steps:], np.full(steps, self.plan[-1], np.intp)])

    def _random(self, n: int) -> np.ndarray:
        held = self.rng.integers(self.n_actions, size=(n, self.segments))
        return np.repeat(held, self.segment_steps, axis=1)

    def _mutants(self, nominal: np.ndarray, n: int) -> np.ndarray:
        """``n`` copies of ``nominal``, one segment (and each other w.p. 1/segments) replaced
        by another action (segments aligned to now)."""
        if not n:
            return np.empty((0, self.horizon), np.intp)
        change = self.rng.random((n, self.segments)) < 1.0 / self.segments
        change[np.arange(n), self.rng.integers(self.segments, size=n)] = True
        # Another action than the segment's first: offset by 1..n_actions-1, modulo.
        heads = nominal[:: self.segment_steps][None, :]
        other = (heads + self.rng.integers(1, self.n_actions, size=(n, self.segments)))
        other %= self.n_actions
        held = np.where(change, other, heads)
        out = np.repeat(held, self.segment_steps, axis=1)
        # Unchanged segments keep the nominal's steps exactly (it may not be aligned).
        keep = np.repeat(~change, self.segment_steps, axis=1)
        out[keep] = np.broadcast_to(nominal, out.shape)[keep]
        return out

    def _from_distribution(self, probabilities: np.ndarray, n: int) -> np.ndarray:
        cumulative = np.cumsum(probabilities, axis=1)
        draws = self.rng.random((n, self.segments, 1))
        held = np.minimum((draws > cumulative[None]).sum(axis=2), self.n_actions - 1)
        return np.repeat(held, self.segment_steps, axis=1)

    def scores(self, state: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """(B,) scores of action sequences (B, horizon) from ``state``: terminal ranks, then U."""
        if self._all_steps:
            branches = self.model.branches(candidates)
        elif self.along:
            branches = self.model.branches(candidates, every=self.segment_steps)
        else:
            branches = self.model.branches(candidates, final_only=True)
        prediction = branches.predict(state)
        observations = prediction.observations
        u = self.value(self.features(observations[:, -1]))
        if self.along:
            ends = observations[:, self._segment_ends] if self._all_steps else observations
            along = self.value(self.features(ends.reshape(-1, ends.shape[-1])))
            u = u + self.along * along.reshape(len(candidates), -1).mean(axis=1)
        goal, failed = prediction.goal_reached, prediction.failed
        inside = None if self.region is None else np.asarray(self.region(observations[:, -1]))
        if goal[:, -1].any() or failed[:, -1].any() or (inside is not None and inside.any()):
            low = u.min()
            u = (u - low) / (u.max() - low + 1.0)  # in [0, 1)
            if inside is not None:
                u = u + inside  # in the region: above any U, below any goal
            # Integers above U's [0, 1): a goal one step earlier outscores any U.
            steps = goal.shape[1]
            early = steps - np.argmax(goal, axis=1)
            u = u + goal[:, -1] * 2.0 * (1 + early) - failed[:, -1] * (4.0 * steps + 8.0)
        return u

    def _replan(self, state: np.ndarray) -> None:
        nominal = self.shifted(self._since if self._since is not None else 0)
        if self.method == "sampling":
            mutants = self._mutants(nominal, self.mutations)
            candidates = np.concatenate([nominal[None], mutants, self._random(self.sequences)])
            scores = self.scores(state, candidates)
            self.plan = candidates[int(np.argmax(scores))]
        else:
            self.plan = self._cem(state, nominal)
        self._since = 0
        self.replans += 1

    def _cem(self, state: np.ndarray, nominal: np.ndarray) -> np.ndarray:
        """Cross-entropy method: categorical per segment, smoothed towards the elites."""
        heads = nominal[:: self.segment_steps]
        probabilities = np.full((self.segments, self.n_actions), 0.5 / self.n_actions)
        probabilities[np.arange(self.segments), heads] += 0.5
        best, best_score = nominal, -np.inf
        for _ in range(self.iterations):
            candidates = np.concatenate(
                [
                    best[None],
                    self._mutants(best, self.mutations),
                    self._from_distribution(probabilities, self.sequences),
                ]
            )
            scores = self.scores(state, candidates)
            top = int(np.argmax(scores))
            if scores[top] > best_score:
                best, best_score = candidates[top], scores[top]
            elite = candidates[np.argsort(-scores, kind="stable")[: self.elites]]
            heads = elite[:, :: self.segment_steps]
            counts = (heads[:, :, None] == np.arange(self.n_actions)).mean(axis=0)
            probabilities = 0.5 * probabilities + 0.5 * counts
        return best

    # Acting ----------------------------------------------------------------------------

    def __call__(self, state: np.ndarray) -> int:
        """The action index for a ``TransitionModel.get_state()`` vector (time first)."""
        state = np.asarray(state, dtype=float)
        time = float(state[0])
        if self._time is not None and time <= self._time:
            self.reset()
        self._time = time
        if self._since is None or self._since >= self.replan:
            self._replan(state)
        action = int(self.plan[self._since])
        self._since += 1
        return action

    @classmethod
    def from_problem(cls, problem: PlanningProblem) -> SamplingPolicy:
        """The planner of a `PlanningProblem` whose ``params`` hold this planner's options
        (``PLANNERS['sampling']``); the first plan holds the neutral action, else action 0."""
        return cls(
            problem.model, problem.value, problem.features, problem.options,
            region=problem.region if problem.options.to_region else None,
            initial_action=problem.neutral if problem.neutral is not None else 0,
        )
