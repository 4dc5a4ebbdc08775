"""Fast scoring of a fitted kernel or linear ranker on the few rows of one decision."""

from __future__ import annotations

import numpy as np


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
