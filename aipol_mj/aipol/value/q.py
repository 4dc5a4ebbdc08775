"""The pseudo Q-value of a model-free agent (Alg. 2): fitted from random-controller traces
and U (`fit_q`), acted on greedily (`QGreedyPolicy`, Eq. 11)."""

from __future__ import annotations

import itertools
import warnings

import numpy as np

from aipol_mj.aipol.cd.counterdemo import observation_symmetry
from aipol_mj.aipol.value.feature_maps import MappedScorer, feature_map
from aipol_mj.aipol.value.features import StateFeatures
from aipol_mj.aipol.value.options import QOptions
from aipol_mj.aipol.value.pseudo_q import mirror_constraints, q_constraints, q_rows, triplets
from aipol_mj.aipol.value.traces import random_trajectories
from aipol_mj.aipol.value.u import make_ranker, mapped
from aipol_mj.ranking.protocol import Ranker, Scorer


def fit_q(env, options: QOptions, u: Scorer, features: StateFeatures, actions: np.ndarray,
          action_features: np.ndarray, trace_seed: int, q_seed: int) -> tuple[Ranker, int]:
    """(Q's ranker, the constraints that passed Eq. 12-13) from random-controller traces:
    Eq. 9-13 constraints on U, then the ranker (Alg. 2)."""
    from aipol_mj.model import model_for

    try:
        model = model_for(env)
    except ValueError:  # a task without the suite's model surface: step the env itself
        model = None
    # With a tail, each trace is `memory` random steps (remembered in Q's rows), `horizon`
    # random actions (each held `hold` steps), then `tail` neutral ones, and Eq. 13 reads U
    # at its end.
    period = options.period
    episodes = random_trajectories(
        env, options.transitions, options.episode_length, options.start, trace_seed, model,
        decide=options.horizon, coast=options.tail, hold=options.hold, lead=options.memory,
    )
    if model is not None:
        model.close()
    aligned = period > options.horizon  # a trace starts at each period's decision
    traces = triplets(episodes, period - options.memory, env.task,
                      stride=period if aligned else 1, sequence=sequence_length(options),
                      spacing=options.hold, memory=options.memory)
    constraints = q_constraints(traces, u, features, options.eta, options.constraints,
                                np.random.default_rng(q_seed))
    if not len(constraints.pairs):
        raise ValueError(
            f"No Q constraint passed Eq. 12-13 among {len(traces.actions)} traces; raise "
            f"eta (now {options.eta}) or q_transitions (now {options.transitions})."
        )
    if options.mirror:
        constraints = mirror_constraints(constraints, observation_symmetry(env.task), actions)
    if constraints.available < options.constraints:
        warnings.warn(
            f"Only {constraints.available} of the {options.constraints} Q constraints asked "
            f"for passed Eq. 12-13; Q is fitted on those. Raise q_transitions (now "
            f"{options.transitions}) or eta (now {options.eta}) for more.",
            stacklevel=4,
        )
    rows = q_rows(features, constraints.observations, constraints.actions, action_features)
    ranker = make_ranker(options, q_seed).fit_pairs(mapped(options, rows), constraints.pairs)
    return ranker, constraints.available


def sequence_length(options: QOptions) -> int:
    """The actions in one of Q's rows: ``horizon`` with ``sequence``, else 1 (Alg. 2)."""
    return options.horizon if options.sequence else 1


def q_value(options: QOptions, dim: int, ranker: Ranker) -> Scorer:
    """Q on (state, action) feature rows of width ``dim``: the ranker's scorer after the
    feature map."""
    mapping = feature_map(options.features, dim)
    scorer = ranker.scorer()
    return scorer if mapping is None else MappedScorer(mapping, scorer)


class QGreedyPolicy:
    """pi_Q (Eq. 11): argmax_a Q(s, a), one ``decision_function`` call on all actions.

    With ``sequence`` k > 1, Q ranks sequences (s, a_1, ..., a_k) and pi_Q acts the first
    action of the best sequence, argmax_{a_1} max_{a_2..a_k} Q(s, a_1, ..., a_k): the
    model-free form of the look-ahead of Sec. 4.3. With ``commit`` > 1 the chosen action is
    kept that many steps; with ``memory`` m > 0 Q's rows also hold the m actions pi_Q took
    last (``neutral`` before the episode's first). `reset` starts an episode.

    Args:
      q: Q on (state, action) feature rows, e.g. a fitted RankSVM's ``decision_function``.
      features: The observation-to-feature map of the state part.
      action_features: (n_actions, action_dim) the action part of each action's row.
      sequence: The actions Q's rows rank after s.
      commit: Steps an action is kept once chosen (1: decide at every step).
      memory: The past actions Q's rows hold.
      neutral: The action index standing for the steps before the episode's first.
    """

    def __init__(self, q: Scorer, features: StateFeatures, action_features: np.ndarray,
                 sequence: int = 1, commit: int = 1, memory: int = 0, neutral: int = 0) -> None:
        self.q = q
        self.features = features
        self.action_features = np.asarray(action_features, dtype=float)
        self.n_actions = len(self.action_features)
        self.sequence, self.commit, self.memory, self.neutral = sequence, commit, memory, neutral
        # Every sequence, its first action the slowest index (so a reshape groups by it).
        self.sequences = np.array(list(itertools.product(range(self.n_actions),
                                                         repeat=sequence)), dtype=np.intp)
        action_rows = self.action_features[self.sequences].reshape(len(self.sequences), -1)
        self._past = slice(features.dim, features.dim + memory * self.action_features.shape[1])
        self._rows = np.empty((len(self.sequences), self._past.stop + action_rows.shape[1]))
        self._rows[:, self._past.stop :] = action_rows
        self.reset()

    def reset(self) -> None:
        """Forgets the episode: the kept action, and the past actions (all neutral)."""
        self._kept, self._left = -1, 0
        self._history = [self.neutral] * self.memory

    def _past_rows(self, history: list[int]) -> np.ndarray:
        return self.action_features[np.asarray(history, dtype=np.intp)].ravel()

    def batch_scores(self, observations: np.ndarray) -> np.ndarray:
        """(B, n_actions) each first action's score, its best continuation's with a sequence,
        for flat observations (B, obs_dim), the past actions neutral."""
        state = self.features(np.asarray(observations, dtype=float))
        rows = np.repeat(self._rows[None], len(state), axis=0)
        rows[:, :, : self.features.dim] = state[:, None, :]
        rows[:, :, self._past] = self._past_rows([self.neutral] * self.memory)
        scores = np.asarray(self.q(rows.reshape(-1, rows.shape[-1])), dtype=float)
        return scores.reshape(len(state), self.n_actions, -1).max(axis=2)

    def action_scores(self, observation: np.ndarray) -> np.ndarray:
        """(n_actions,) as `batch_scores`, after the past actions pi_Q took."""
        scores = np.asarray(self.q(self._filled(observation)), dtype=float)
        return scores.reshape(self.n_actions, -1).max(axis=1)

    def _filled(self, observation: np.ndarray) -> np.ndarray:
        rows = self._rows.copy()
        rows[:, : self.features.dim] = self.features(np.asarray(observation, dtype=float))
        rows[:, self._past] = self._past_rows(self._history)
        return rows

    def __call__(self, observation: np.ndarray) -> int:
        """The action index pi_Q(observation) for a flat observation."""
        if self._left > 0:
            self._left -= 1
            action = self._kept
        else:
            action = int(self.sequences[int(np.argmax(self.q(self._filled(observation)))), 0])
            if self.commit > 1:
                self._kept, self._left = action, self.commit - 1
        if self.memory:
            self._history = [*self._history[1:], action]
        return action
