"""The pseudo Q-value of a model-free agent (Alg. 2): fitted from random-controller traces
and U (`fit_q`), acted on greedily (`QGreedyPolicy`, Eq. 11)."""

from __future__ import annotations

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
    # With a tail, each trace is `horizon` random actions then `tail` neutral ones, and
    # Eq. 13 reads U at its end.
    period = options.horizon + options.tail
    episodes = random_trajectories(
        env, options.transitions, options.episode_length, options.start, trace_seed, model,
        decide=options.horizon, coast=options.tail,
    )
    if model is not None:
        model.close()
    traces = triplets(episodes, period, env.task, stride=period if options.tail else 1)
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


def q_value(options: QOptions, dim: int, ranker: Ranker) -> Scorer:
    """Q on (state, action) feature rows of width ``dim``: the ranker's scorer after the
    feature map."""
    mapping = feature_map(options.features, dim)
    scorer = ranker.scorer()
    return scorer if mapping is None else MappedScorer(mapping, scorer)


class QGreedyPolicy:
    """pi_Q (Eq. 11): argmax_a Q(s, a), one ``decision_function`` call on all actions.

    Args:
      q: Q on (state, action) feature rows, e.g. a fitted RankSVM's ``decision_function``.
      features: The observation-to-feature map of the state part.
      action_features: (n_actions, action_dim) the action part of each action's row.
    """

    def __init__(self, q: Scorer, features: StateFeatures, action_features: np.ndarray) -> None:
        self.q = q
        self.features = features
        self.action_features = np.asarray(action_features, dtype=float)
        self.n_actions = len(self.action_features)
        self._rows = np.empty((self.n_actions, features.dim + self.action_features.shape[1]))
        self._rows[:, features.dim :] = self.action_features

    def action_scores(self, observation: np.ndarray) -> np.ndarray:
        rows = self._rows.copy()
        rows[:, : self.features.dim] = self.features(np.asarray(observation, dtype=float))
        return np.asarray(self.q(rows), dtype=float)

    def __call__(self, observation: np.ndarray) -> int:
        """The action index pi_Q(observation) for a flat observation."""
        return int(np.argmax(self.action_scores(observation)))
