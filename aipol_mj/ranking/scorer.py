"""Fast scoring of a fitted kernel or linear ranker on the few rows of one decision."""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from aipol_mj.ranking.protocol import Scorer


class KernelScorer:
    """A kernel expansion f(x) = sum_k alpha_k exp(-gamma ||x - z_k||^2), or f(x) = w . x.

    Equal to ``RankSVM.decision_function`` without its input validation, which costs far
    more than the kernel itself on the few rows of one decision. Built from a ranker's
    declared ``fitted_state()`` (`aipol_mj.ranking.protocol`): ``coef_`` for a linear one,
    else ``landmarks_``, ``dual_coef_`` and ``gamma_``.
    """

    def __init__(self, ranker) -> None:
        state = ranker.fitted_state()
        self.linear = state.get("coef_") is not None
        if self.linear:
            self.coef = np.asarray(state["coef_"], dtype=float)
            return
        landmarks = np.asarray(state["landmarks_"], dtype=float)
        self.dual_coef = np.asarray(state["dual_coef_"], dtype=float)
        self.gamma = float(state["gamma_"])
        # -gamma ||x - z||^2 = x . (2 gamma z) - gamma ||z||^2 - gamma ||x||^2, the first two
        # terms' factors computed once.
        self._cross = np.ascontiguousarray(2.0 * self.gamma * landmarks.T)
        self._offset = -self.gamma * np.einsum("ij,ij->i", landmarks, landmarks)

    def __call__(self, rows: np.ndarray) -> np.ndarray:
        rows = np.asarray(rows, dtype=float)
        if self.linear:
            return rows @ self.coef
        exponent = rows @ self._cross
        exponent += self._offset
        exponent -= self.gamma * np.einsum("ij,ij->i", rows, rows)[:, None]
        np.minimum(exponent, 0.0, out=exponent)  # rounding must not put a point nearer than 0
        np.exp(exponent, out=exponent)
        return exponent @ self.dual_coef


class MeanScorer:
    """The mean of several scorers, each divided by its own scale: f(x) = mean_k f_k(x) / s_k.

    A ranker's scores are defined only up to a positive factor, so an ensemble of rankers is
    averaged in the units of each one's spread (``scales``, e.g. the standard deviation of
    its scores on the rows it was fitted on).
    """

    def __init__(self, scorers: Iterable[Scorer], scales: ArrayLike) -> None:
        self.scorers = list(scorers)
        scales = np.asarray(scales, dtype=float)
        if not self.scorers or scales.shape != (len(self.scorers),):
            raise ValueError(f"MeanScorer needs one scale per scorer, got {len(self.scorers)} "
                             f"scorers and scales of shape {scales.shape}.")
        if not np.all(np.isfinite(scales) & (scales > 0)):
            raise ValueError(f"MeanScorer's scales must be finite and > 0, got {scales}.")
        self.weights = 1.0 / (len(self.scorers) * scales)

    def __call__(self, rows: np.ndarray) -> np.ndarray:
        return sum(weight * scorer(rows)
                   for weight, scorer in zip(self.weights, self.scorers, strict=True))
