"""The ranker protocol: what AIPoL asks of the learner of U and Q (paper Eq. 4 and 9-10).

A ranker is a scikit-learn style estimator: ``__init__`` stores its parameters (it takes at
least ``C``, ``gamma``, ``kernel`` and ``random_state`` as keywords, and may ignore some),
``fit`` learns from ranked rows, ``fit_pairs`` from explicit pairs, and learned attributes
end in ``_``. `FittedState` gives the saved form of those attributes from that convention;
the ranker itself says what a fitted one must hold (``check_fitted_state``) and how it
scores a small batch fast (``scorer``). `aipol_mj.ranking.registry` names the rankers.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np

#: Scores feature rows (B, dim) -> (B,); only the order of the scores matters.
Scorer = Callable[[np.ndarray], np.ndarray]


@runtime_checkable
class Ranker(Protocol):
    """A learner of a ranking function on feature rows (the paper's RankSVM is one)."""

    def fit(self, X: np.ndarray, y: np.ndarray, groups: np.ndarray | None = None) -> Ranker:
        """Ranks rows with larger ``y`` higher, comparing rows of one group only (Eq. 4)."""

    def fit_pairs(self, X: np.ndarray, pairs: np.ndarray) -> Ranker:
        """Ranks ``X[i]`` above ``X[j]`` for each row (i, j) of ``pairs`` (Eq. 10)."""

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The constructor's parameters (JSON scalars), as scikit-learn's."""

    def fitted_state(self) -> dict[str, Any]:
        """The learned attributes (names ending in ``_``): arrays and JSON scalars."""

    def check_fitted_state(self) -> None:
        """A ValueError naming the attribute unless the learned state is usable."""

    def scorer(self) -> Scorer:
        """The fitted ranking function, fast on the few rows of one decision."""


class FittedState:
    """``fitted_state`` by scikit-learn's convention: public attributes ending in ``_``."""

    def fitted_state(self) -> dict[str, Any]:
        state = {}
        for name, value in vars(self).items():
            if not name.endswith("_") or name.startswith("_"):
                continue
            if isinstance(value, np.generic):
                value = value.item()
            if not (value is None or isinstance(value, (bool, int, float, str))):
                value = np.asarray(value)
                if value.dtype.hasobject:
                    raise ValueError(f"{type(self).__name__}.{name} is not plain data.")
            state[name] = value
        return state
