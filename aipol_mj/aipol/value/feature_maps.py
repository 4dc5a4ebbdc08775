"""Feature maps of the pseudo-value U beside the Gaussian kernel, chosen by name.

``'rbf'``: the paper's Gaussian-kernel RankSVM on the scaled state features (Sec. 4).
``'quadratic'``: a linear RankSVM on the monomials of degree 1 and 2 of the centred features,
so that U is a quadratic form plus a linear term, U(x) = w . (z, z_i z_j for i <= j), with
z = 2 x - 1 in [-1, 1] (x the features scaled to [0, 1] by `StateFeatures`). Centring puts
z = 0 at the middle of the task's state box (upright for the bicycle and the pendulum), so the
sign flip of a state symmetry maps the monomials to themselves up to sign and the ranker's
norm ||w|| is invariant under it: with mirrored CDs the fitted linear terms then vanish.
A quadratic U is what a linear-quadratic regulator's cost-to-go looks like near an
equilibrium; the Gaussian kernel reaches it only with a width fitted to the CDs' spread.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

FEATURE_MAPS = ("rbf", "quadratic")


def check_feature_map(name: str) -> str:
    if name not in FEATURE_MAPS:
        raise ValueError(
            f"Unknown U feature map {name!r}; valid: {', '.join(map(repr, FEATURE_MAPS))}."
        )
    return name


def ranker_kernel(name: str) -> str:
    """The RankSVM kernel a feature map is fitted with."""
    return "rbf" if check_feature_map(name) == "rbf" else "linear"


class QuadraticMap:
    """Rows (B, d) of features in [0, 1] -> (B, d + d (d + 1) / 2): z and z_i z_j, i <= j."""

    def __init__(self, dim: int) -> None:
        self.dim = int(dim)
        self._left, self._right = np.triu_indices(self.dim)

    @property
    def size(self) -> int:
        return self.dim + len(self._left)

    def __call__(self, rows: np.ndarray) -> np.ndarray:
        z = 2.0 * np.asarray(rows, dtype=float) - 1.0
        return np.concatenate([z, z[..., self._left] * z[..., self._right]], axis=-1)


def feature_map(name: str, dim: int) -> Callable[[np.ndarray], np.ndarray] | None:
    """The map of feature map ``name`` on ``dim`` features (None: the rows themselves)."""
    return None if check_feature_map(name) == "rbf" else QuadraticMap(dim)


class MappedScorer:
    """A scorer of mapped rows applied to unmapped ones: ``scorer(mapping(rows))``."""

    def __init__(self, mapping: Callable[[np.ndarray], np.ndarray], scorer) -> None:
        self.mapping, self.scorer = mapping, scorer

    def __call__(self, rows: np.ndarray) -> np.ndarray:
        return self.scorer(self.mapping(rows))
