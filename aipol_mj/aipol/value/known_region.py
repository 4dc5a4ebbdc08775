"""U's known-region floor (``u.unknown``, flat ``u_unknown``): where energy is conserved, a
long planning horizon must find no reward in states no CD has shown."""

from __future__ import annotations

import numpy as np


class KnownRegionScorer:
    """U where the CDs have been, falling to their lowest score away from every CD state.

    U'(x) = w(x) U(x) + (1 - w(x)) U_min, w(x) = exp(-gamma min_k ||x - z_k||^2), with z_k the
    CD states' features and U_min the lowest U among them: a state no CD has shown scores no
    better than the worst one a CD has.

    Args:
      value: U on feature rows.
      known: (K, dim) feature rows of the CD states.
      gamma: 1/sigma^2 of the weight, on the features' units.
    """

    def __init__(self, value, known: np.ndarray, gamma: float) -> None:
        self.value = value
        self.known = np.ascontiguousarray(known, dtype=float)
        self.gamma = float(gamma)
        self.floor = float(np.min(value(self.known)))
        self._norms = np.einsum("ij,ij->i", self.known, self.known)

    def nearest_sq(self, rows: np.ndarray) -> np.ndarray:
        """Squared distance of each row to its nearest CD state."""
        rows = np.asarray(rows, dtype=float)
        squared = self._norms[None] - 2.0 * rows @ self.known.T
        return np.maximum(squared.min(axis=1) + np.einsum("ij,ij->i", rows, rows), 0.0)

    def __call__(self, rows: np.ndarray) -> np.ndarray:
        weight = np.exp(-self.gamma * self.nearest_sq(rows))
        return weight * self.value(rows) + (1.0 - weight) * self.floor
