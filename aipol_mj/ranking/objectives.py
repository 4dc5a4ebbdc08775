"""The pair losses that `RankSVM` minimises, as cutting-plane oracles over its features.

``Phi @ w`` scores the training rows. `all_pairs_oracle` is the summed hinge over every
ordered pair of a group (the paper's Eq. 4, through `PairIndex`, without listing the pairs);
`weighted_pairs_oracle` is the weighted hinge over an explicit list of pairs (Eq. 10).
Each returns ``w -> (C * loss, its gradient in w)``, the `solver.Oracle` form. The checks of
what the losses are built from (``y`` and its groups, the pairs and their weights) live
here too.
"""

from __future__ import annotations

import numpy as np
from sklearn.utils.validation import check_array, check_consistent_length

from aipol_mj.ranking.pairwise import PairIndex, hinge_oracle
from aipol_mj.ranking.solver import Oracle


def group_codes(groups) -> np.ndarray:
    """Integer codes of group labels, one per sample; a clear error for labels that cannot
    be compared (None beside strings) or a 2-D array (never silently flattened)."""
    groups = np.asarray(groups)
    if groups.ndim != 1:
        raise ValueError(f"groups must be 1-D, one label per sample, got shape {groups.shape}.")
    try:
        return np.unique(groups, return_inverse=True)[1].astype(np.int64).ravel()
    except TypeError:
        kinds = sorted({type(g).__name__ for g in groups})
        raise ValueError(
            f"groups must be labels of one comparable kind (ints, or strings), got a mix of "
            f"{', '.join(kinds)}."
        ) from None


def pair_index(y, groups, n: int) -> PairIndex:
    """The ordered pairs of ``y`` (within ``groups``) over ``n`` samples, checked."""
    y = check_array(y, ensure_2d=False, dtype=np.float64, input_name="y").ravel()
    if groups is not None:
        groups = group_codes(groups)
        check_consistent_length(y, groups)
    if y.shape[0] != n:
        raise ValueError(f"y has {y.shape[0]} values but there are {n} samples.")
    return PairIndex(y, groups)


def check_pairs(pairs, sample_weight, n: int, C: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(hi, lo, s): the rows ranked higher and lower in each pair of ``pairs``, and each
    pair's weight (1 by default); a ValueError for pairs outside ``n`` rows, a pair
    (i, i), or weights that are negative, all zero, or overflow once multiplied by C."""
    pairs = np.asarray(pairs)
    if pairs.ndim != 2 or pairs.shape[1] != 2 or pairs.shape[0] == 0:
        raise ValueError(f"pairs must have shape (n_pairs, 2), got {pairs.shape}.")
    if not np.issubdtype(pairs.dtype, np.integer):
        if not np.all(np.isfinite(pairs)) or np.any(pairs != np.round(pairs)):
            raise ValueError("pairs must hold integer row indices.")
        pairs = pairs.astype(np.int64)
    if pairs.min() < 0 or pairs.max() >= n:
        raise ValueError(f"pairs index rows outside X: indices must lie in [0, {n}), got "
                         f"[{pairs.min()}, {pairs.max()}].")
    hi, lo = pairs[:, 0].astype(np.intp), pairs[:, 1].astype(np.intp)
    if np.any(hi == lo):
        raise ValueError("A pair (i, i) cannot be ordered.")
    s = (np.ones(hi.size) if sample_weight is None
         else check_array(sample_weight, ensure_2d=False, dtype=np.float64).ravel())
    if s.shape[0] != hi.size:
        raise ValueError(f"sample_weight has {s.shape[0]} values for {hi.size} pairs.")
    if not np.isfinite(s).all() or np.any(s < 0) or not np.any(s > 0):
        raise ValueError("sample_weight must be finite and non-negative, with a positive "
                         "entry.")
    with np.errstate(over="ignore"):
        total = C * float(s.sum())
    if not np.isfinite(total):
        raise ValueError(f"C times the total sample_weight overflows float64 (C={C:g}, "
                         f"weights up to {s.max():.3g}); rescale sample_weight or lower C.")
    return hi, lo, s


def all_pairs_oracle(index: PairIndex, Phi: np.ndarray, C: float) -> Oracle:
    """``C`` times the hinge over every pair of ``index`` (Eq. 4), in O(n log n) per call."""

    def oracle(w):
        f = Phi @ w
        loss, c = hinge_oracle(index, f)
        return C * loss, -C * (Phi.T @ c)

    return oracle


def weighted_pairs_oracle(hi: np.ndarray, lo: np.ndarray, s: np.ndarray, Phi: np.ndarray,
                          C: float) -> Oracle:
    """``C * sum_p s_p max(0, 1 - (f(x_hi) - f(x_lo)))`` over the listed pairs (Eq. 10)."""
    n = Phi.shape[0]

    def oracle(w):
        f = Phi @ w
        d = f[hi] - f[lo]
        sv = np.where(d < 1.0, s, 0.0)
        c = np.bincount(hi, sv, minlength=n) - np.bincount(lo, sv, minlength=n)
        return C * float(sv.sum() - sv @ d), -C * (Phi.T @ c)

    return oracle
