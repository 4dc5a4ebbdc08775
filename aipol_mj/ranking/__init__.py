"""Ranking-SVM for AIPoL's pseudo-value U and pseudo Q-value (paper Eq. 4 and 9-10).

A scikit-learn estimator with no knowledge of MuJoCo or of the agent: `RankSVM` fits the
all-pairs ranking hinge objective exactly (`pairwise` lists no pairs, `solver` is the
cutting-plane method), `KernelScorer` evaluates a fitted one fast on small batches, and
`MeanScorer` averages several. `protocol.Ranker` is what the agent asks of any ranker;
`registry.RANKERS` names them.
"""

from aipol_mj.ranking.protocol import FittedState, Ranker, Scorer
from aipol_mj.ranking.rank_svm import RankSVM, median_gamma, pair_accuracy, ranking_hinge_loss
from aipol_mj.ranking.registry import (
    RANKERS,
    ranker_class,
    ranker_name,
    register_ranker,
    restore_ranker,
)
from aipol_mj.ranking.scorer import KernelScorer, MeanScorer

__all__ = [
    "RANKERS", "FittedState", "KernelScorer", "MeanScorer", "RankSVM", "Ranker", "Scorer",
    "median_gamma", "pair_accuracy", "ranker_class", "ranker_name", "ranking_hinge_loss",
    "register_ranker", "restore_ranker",
]
