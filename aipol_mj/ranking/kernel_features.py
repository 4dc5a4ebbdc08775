"""RankSVM's kernel features: the Nystroem map of the Gaussian kernel onto landmarks, the chunked
kernel products that score new rows, and the checks of the rows they are computed from."""

from __future__ import annotations

import warnings

import numpy as np
from sklearn.metrics.pairwise import rbf_kernel

# Kernel eigen-directions below this fraction of the largest eigenvalue are dropped: they
# are rounding noise of the eigendecomposition and would blow up out-of-sample scores.
_EIG_RTOL = 1e-10
_CHUNK = 1 << 22  # kernel entries computed at once when mapping many samples


def check_scale(X: np.ndarray) -> None:
    """Refuses X whose squared distances overflow float64 (the kernel would be NaN)."""
    with np.errstate(over="ignore", invalid="ignore"):
        norms = np.einsum("ij,ij->i", X, X)
        finite = bool(np.isfinite(4.0 * norms).all())
    if not finite:
        raise ValueError(
            f"X holds values up to {np.abs(X).max():.3g} in magnitude, too large for "
            "float64 squared distances; rescale the features (to about [-1, 1], say)."
        )


def warn_constant(reason: str) -> None:
    """The warning of a fit whose scores are the same on every training row."""
    warnings.warn(
        f"RankSVM: {reason}, so the fitted scores are the same for every training row "
        "and rank nothing; check or rescale X.",
        UserWarning,
        stacklevel=4,
    )


def rbf_map(X: np.ndarray, Z: np.ndarray, gamma: float, right: np.ndarray) -> np.ndarray:
    """``k(X, Z) @ right`` in row chunks, never holding more than _CHUNK kernel values."""
    out = np.empty((X.shape[0],) + right.shape[1:])
    step = max(1, _CHUNK // max(Z.shape[0], 1))
    for s in range(0, X.shape[0], step):
        out[s:s + step] = rbf_kernel(X[s:s + step], Z, gamma=gamma) @ right
    return out


def nystroem_features(
    X: np.ndarray, gamma: float, m: int, rng: np.random.RandomState
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Phi, proj, landmarks) of the Gaussian kernel on ``m`` landmarks drawn from X (all of
    X when ``m`` is its size): ``Phi @ w`` is the kernel function ``proj @ w`` on the
    landmarks, with ``||w||`` its RKHS norm."""
    n = X.shape[0]
    Z = X if m == n else X[np.sort(rng.choice(n, m, replace=False))]
    lam, U = np.linalg.eigh(rbf_kernel(Z, Z, gamma=gamma))
    keep = lam > _EIG_RTOL * lam[-1]
    if keep.sum() <= 1 and m > 1:
        # k(x, x') = 1 for every pair of landmarks: identical rows, or rows whose
        # distances vanish at this gamma (constant features).
        warn_constant(
            f"the kernel (gamma_={gamma:.3g}) is 1 between all rows of X "
            "(identical rows, or distances too small for gamma_)"
        )
    lam, U = lam[keep], U[:, keep]
    proj = U / np.sqrt(lam)
    # K = U diag(lam) U^T: the exact features of the landmarks are U sqrt(lam)
    Phi = U * np.sqrt(lam) if m == n else rbf_map(X, Z, gamma, proj)
    return Phi, proj, Z
