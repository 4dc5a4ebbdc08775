"""Ranking-SVM with a Gaussian kernel for AIPoL's pseudo-value U and pseudo Q-value Q.

:class:`RankSVM` solves the learning-to-rank problems of the paper (Sebag et al., ECML-PKDD
2016, Eq. 3 and 9) exactly, over all ordered pairs, without listing them: one pass costs
O(n log n) in time and O(n) in memory for the pairs (see :mod:`aipol_mj.ranking.pairwise`), the
features cost O(n * m) for ``m`` kernel landmarks.

Typical use, one counter-demonstration ``states`` (earlier states rank higher)::

    U = RankSVM(C=1.0, gamma="median", random_state=0).fit(states, -np.arange(len(states)))
    pseudo_value = U.decision_function(new_states)
"""

from __future__ import annotations

import numbers
import warnings
from typing import ClassVar

import numpy as np
from sklearn.base import BaseEstimator, _fit_context
from sklearn.exceptions import ConvergenceWarning
from sklearn.metrics.pairwise import euclidean_distances
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_array, check_is_fitted, validate_data
from threadpoolctl import threadpool_limits

from aipol_mj.ranking.fitted_checks import check_kernel_state
from aipol_mj.ranking.kernel_features import (
    check_scale,
    nystroem_features,
    rbf_map,
    warn_constant,
)
from aipol_mj.ranking.objectives import (
    all_pairs_oracle,
    check_pairs,
    pair_index,
    weighted_pairs_oracle,
)
from aipol_mj.ranking.pairwise import count_misordered, hinge_oracle
from aipol_mj.ranking.protocol import FittedState
from aipol_mj.ranking.scorer import KernelScorer
from aipol_mj.ranking.solver import solve

__all__ = ["RankSVM", "median_gamma", "pair_accuracy", "ranking_hinge_loss"]

# Exact kernel up to this many samples; above it, Nystroem landmarks (see n_components).
EXACT_MAX_SAMPLES = 500


def _one_blas_thread():
    # The products here are thin (n x m by m x r, matrix-vector in the solver): one BLAS
    # thread is about as fast, while threads spinning against other processes made a fit
    # of 1,000 states 10-50x slower on a loaded 2-core machine (measured).
    return threadpool_limits(limits=1, user_api="blas")

# scikit-learn's estimator checks: every check of parametrize_with_checks passes (the estimator
# type is None: a ranker is neither a regressor nor a classifier), and so do the regressor
# checks about a real-valued y (check_regressors_int, check_supervised_y_2d). Expected to fail:
SKIPPED_CHECKS: dict[str, str] = {}
# Regressor checks that do not apply to a ranker, hence not run:
NOT_APPLICABLE_CHECKS: dict[str, str] = {
    "check_regressors_train": "asserts an R^2 score; a ranker's score is a pair accuracy",
    "check_regressors_no_decision_function": "a ranker's output is its decision_function",
    "check_regressor_multioutput": "one ranking per fit: y must be 1-D",
    "check_sample_weight_equivalence_*": "no per-sample weights; fit_pairs weights pairs",
}


def default_n_components(n_samples: int) -> int:
    """Landmarks used by ``n_components='auto'``: all samples up to
    :data:`EXACT_MAX_SAMPLES` (exact kernel), else ``max(500, 5 * sqrt(n))``."""
    if n_samples <= EXACT_MAX_SAMPLES:
        return n_samples
    return min(n_samples, max(EXACT_MAX_SAMPLES, int(5 * np.sqrt(n_samples))))


def median_gamma(X: np.ndarray, random_state=None, max_samples: int = 1000) -> float:
    """Median heuristic: ``1 / median ||x_i - x_j||^2`` over pairs of distinct rows.

    Uses a random subset of ``max_samples`` rows when X is larger; returns 1.0 when all
    rows coincide.
    """
    X = check_array(X)
    if X.shape[0] > max_samples:
        rng = check_random_state(random_state)
        X = X[rng.choice(X.shape[0], max_samples, replace=False)]
    d2 = euclidean_distances(X, squared=True)[np.triu_indices(X.shape[0], 1)]
    d2 = d2[d2 > 0]
    return 1.0 / float(np.median(d2)) if d2.size else 1.0


def pair_accuracy(y, scores, groups=None) -> float:
    """Fraction of the pairs ``y_i > y_j`` (same group) with ``scores_i > scores_j``.

    Ties in ``scores`` count as errors, ties in ``y`` give no pair. O(n log n).
    """
    scores = check_array(scores, ensure_2d=False, dtype=float).ravel()
    index = pair_index(y, groups, scores.shape[0])
    if index.n_pairs == 0:
        raise ValueError("No ordered pair: y takes a single value in every group.")
    return 1.0 - count_misordered(index, scores) / index.n_pairs


def ranking_hinge_loss(y, scores, groups=None) -> float:
    """Sum over pairs ``y_i > y_j`` (same group) of ``max(0, 1 - (scores_i - scores_j))``,
    the all-pairs hinge loss that :meth:`RankSVM.fit` minimises, in O(n log n)."""
    scores = check_array(scores, ensure_2d=False, dtype=float).ravel()
    return hinge_oracle(pair_index(y, groups, scores.shape[0]), scores)[0]


class RankSVM(FittedState, BaseEstimator):
    """Ranking-SVM with a Gaussian kernel, fitted over all pairs in O(n log n) per pass.

    Learns ``f(x) = sum_k dual_coef_[k] * k(landmarks_[k], x)`` minimising

        1/2 ||f||_H^2 + C * sum_{pairs (i, j)} max(0, 1 - (f(x_i) - f(x_j)))

    where the pairs are every ``(i, j)`` of one group with ``y_i > y_j`` (:meth:`fit`; for a
    counter-demonstration ``y = -t``, so earlier states rank higher), or an explicit
    weighted list (:meth:`fit_pairs`). There is no intercept: scores are only defined up
    to a constant and only their order matters.

    Parameters
    ----------
    C : float, default=1.0
        Weight of the summed pair losses (the paper's C, Table 1). Note the loss is a sum,
        not a mean: a CD of 1,000 states holds 499,500 pairs.
    gamma : float or "median", default=1.0
        Kernel ``k(x, x') = exp(-gamma * ||x - x'||^2)``, with ``gamma = 1 / sigma^2`` as in
        the paper's Table 1. ``"median"``: ``1 / median ||x_i - x_j||^2`` over the training
        rows (:func:`median_gamma`). Ignored by the linear kernel.
    kernel : {"rbf", "linear"}, default="rbf"
        ``"linear"`` fits ``f(x) = coef_ @ x``.
    n_components : int or "auto", default="auto"
        Number of kernel landmarks. With ``m >= n_samples`` the kernel is exact (features
        from the eigendecomposition of the full kernel matrix, O(n^2) memory); otherwise
        Nystroem features on ``m`` training rows drawn at random (O(n * m) memory).
        ``"auto"``: exact up to 500 samples, then ``max(500, 5 * sqrt(n))`` landmarks
        (:func:`default_n_components`). On 1,000-state CDs the Nystroem objective is within
        1e-4 of the exact one (``benchmarks/ranking.py`` prints it).
    tol : float, default=1e-4
        Stopping rule: the solver stops when ``(UB - LB) / UB <= tol``, UB the objective of
        the returned solution and LB a lower bound on the optimum from the cutting-plane
        model, so the returned objective is within ``tol`` (relative) of the optimum over the
        features (exact kernel or Nystroem).
    max_iter : int, default=1000
        Maximal number of cutting-plane iterations (two O(n log n) passes each); a
        ConvergenceWarning reports the gap reached if it runs out.
    random_state : int, RandomState instance or None, default=None
        Draws the Nystroem landmarks and the rows of the median heuristic.

    Attributes
    ----------
    gamma_ : float
        Kernel coefficient used (after the median heuristic); None for the linear kernel.
    landmarks_ : ndarray of shape (n_components_, n_features_in_)
        Kernel centres (rbf kernel only).
    dual_coef_ : ndarray of shape (n_components_,)
        Weights of the kernel centres (rbf kernel only).
    coef_ : ndarray of shape (n_features_in_,)
        Weights of the linear kernel (linear kernel only).
    n_components_ : int
        Number of landmarks used (rbf kernel only).
    n_features_in_ : int
        Number of features seen during fit.
    feature_names_in_ : ndarray of shape (n_features_in_,)
        Names of the features, when X had string column names.
    n_pairs_ : int or float
        Number of constrained pairs (their total weight for :meth:`fit_pairs`).
    objective_ : float
        Objective value reached (over the features used).
    duality_gap_ : float
        Its certified distance to the optimum (UB - LB).
    n_iter_ : int
        Cutting-plane iterations run.

    Groups in model selection
    -------------------------
    ``GridSearchCV(RankSVM(), cv=GroupKFold(3)).fit(X, y, groups=g)`` hands ``g`` to the
    splitter only: each fold's RankSVM then fits (and scores) every pair across groups as
    well, a different ranking problem, silently. With metadata routing the groups reach
    ``fit`` and ``score``::

        import sklearn
        sklearn.set_config(enable_metadata_routing=True)
        ranker = RankSVM().set_fit_request(groups=True).set_score_request(groups=True)
        GridSearchCV(ranker, {"C": [0.1, 1.0]}, cv=GroupKFold(3)).fit(X, y, groups=g)

    ``C`` must stay below what the solver resolves in float64 on the data (about
    ``1e12 / (|g|^2 / R)``, with ``R`` and ``g`` the summed pair loss and its gradient at
    ``f = 0``); a larger one is a ValueError naming the largest that works.

    Notes
    -----
    Solver: Joachims' 1-slack cutting planes (SVM-perf, 2006), stabilised around the best
    point as in OCAS (Franc & Sonnenburg, 2009), over explicit kernel features (see
    :mod:`aipol_mj.ranking.solver`; the losses: :mod:`aipol_mj.ranking.objectives`). Each
    iteration needs the loss and a subgradient over all pairs; both follow from per-sample
    counts of violated pairs, found by sorting (as in Joachims 2006 and Airola et al. 2011)
    in O(n log n) without listing the pairs.

    scikit-learn's estimator checks all pass; ``NOT_APPLICABLE_CHECKS`` lists the regressor
    checks not run, and why (a ranker's score is a pair accuracy, not an R^2).
    """

    def __init__(self, C=1.0, gamma=1.0, kernel="rbf", n_components="auto", tol=1e-4,
                 max_iter=1000, random_state=None):
        self.C = C
        self.gamma = gamma
        self.kernel = kernel
        self.n_components = n_components
        self.tol = tol
        self.max_iter = max_iter
        self.random_state = random_state

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.required = True
        return tags

    # validation -------------------------------------------------------------------------

    #: scikit-learn's parameter validation (`sklearn.utils._param_validation`), run by
    #: ``fit`` and ``fit_pairs`` (`_fit_context`); `_check_numbers` adds the project's own.
    _parameter_constraints: ClassVar[dict] = {
        "C": [Interval(numbers.Real, 0, None, closed="neither")],
        "gamma": [Interval(numbers.Real, 0, None, closed="neither"), StrOptions({"median"})],
        "kernel": [StrOptions({"rbf", "linear"})],
        "n_components": [Interval(numbers.Integral, 1, None, closed="left"),
                         StrOptions({"auto"})],
        "tol": [Interval(numbers.Real, 0, None, closed="neither")],
        "max_iter": [Interval(numbers.Integral, 1, None, closed="left")],
        "random_state": ["random_state"],
    }

    def _check_numbers(self) -> None:
        """What scikit-learn's constraints let through: a bool as a number, and an integer
        beyond float range (10**400) as C, gamma or tol."""
        params = self.get_params(deep=False)
        for name in ("C", "gamma", "tol", "max_iter", "n_components"):
            value = params[name]
            if isinstance(value, (bool, np.bool_)):
                raise ValueError(f"{name} must be a number, not the bool {value!r}.")
            if name in ("C", "gamma", "tol") and isinstance(value, numbers.Integral):
                try:
                    float(value)
                except OverflowError:
                    raise ValueError(f"{name} must be a positive finite number, got an integer "
                                     "beyond float range.") from None

    def _check_params(self) -> None:
        """Every parameter checked: scikit-learn's constraints, then `_check_numbers`."""
        self._validate_params()
        self._check_numbers()

    # features -----------------------------------------------------------------------------

    def _features(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Features Phi with ``Phi @ w = f(X)`` and ``||w|| = ||f||_H``; sets the kernel
        attributes and returns the projection turning ``w`` into ``dual_coef_``."""
        for stale in ("coef_", "dual_coef_", "landmarks_", "n_components_"):
            self.__dict__.pop(stale, None)  # from an earlier fit with the other kernel
        if self.kernel == "linear":
            self.gamma_ = None
            if not np.ptp(X, axis=0).any():
                warn_constant("all rows of X are identical")
            return X, None
        rng = check_random_state(self.random_state)
        self.gamma_ = (median_gamma(X, rng) if isinstance(self.gamma, str)
                       else float(self.gamma))
        n = X.shape[0]
        m = default_n_components(n) if self.n_components == "auto" else self.n_components
        Phi, proj, self.landmarks_ = nystroem_features(X, self.gamma_, min(int(m), n), rng)
        self.n_components_ = min(int(m), n)
        return Phi, proj

    # fitting ------------------------------------------------------------------------------

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y, groups=None) -> RankSVM:
        """Fit on all pairs ``(i, j)`` of a group with ``y_i > y_j`` (paper Eq. 4).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        y : array-like of shape (n_samples,)
            Higher is better; ties give no pair. For a counter-demonstration, ``y = -t``.
        groups : array-like of shape (n_samples,), default=None
            Pairs are formed only inside a group (e.g. one group per CD); None pairs every
            two rows of distinct y. Inside a meta-estimator (``GridSearchCV``, ``Pipeline``,
            ``cross_validate``) ``groups`` reaches ``fit`` and ``score`` only through
            scikit-learn's metadata routing (see the class docstring); without it, the
            splitter alone gets them and RankSVM pairs rows across groups, silently.
        """
        self._check_numbers()
        X, y = validate_data(self, X, y, dtype=np.float64, y_numeric=True,
                             ensure_min_samples=2)
        check_scale(X)
        index = pair_index(y, groups, X.shape[0])
        if index.n_pairs == 0:
            raise ValueError("No ordered pair to fit: y takes a single value in every group.")
        C = float(self.C)
        self.n_pairs_ = index.n_pairs
        with _one_blas_thread():
            Phi, proj = self._features(X)
            return self._solve(all_pairs_oracle(index, Phi, C), Phi, proj)

    @_fit_context(prefer_skip_nested_validation=True)
    def fit_pairs(self, X, pairs, sample_weight=None) -> RankSVM:
        """Fit on explicit pairs: ``X[i]`` should rank above ``X[j]`` for each ``(i, j)``.

        Minimises ``1/2 ||f||^2 + C * sum_p s_p max(0, 1 - (f(x_i) - f(x_j)))``, the
        weighted pairwise loss of the paper's Eq. 10 (filtered constraints of Q).

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
        pairs : array-like of int, shape (n_pairs, 2)
            Row indices into X, higher-ranked first.
        sample_weight : array-like of shape (n_pairs,), default=None
            Non-negative weight ``s_p`` of each pair (1 by default).
        """
        self._check_numbers()
        X = validate_data(self, X, dtype=np.float64, ensure_min_samples=2)
        check_scale(X)
        C = float(self.C)
        hi, lo, s = check_pairs(pairs, sample_weight, X.shape[0], C)
        self.n_pairs_ = float(s.sum())
        with _one_blas_thread():
            Phi, proj = self._features(X)
            return self._solve(weighted_pairs_oracle(hi, lo, s, Phi, C), Phi, proj)

    def _warn_if_constant(self, f: np.ndarray) -> None:
        if not np.ptp(f) > 0:
            # C is in range (checked before solving): the optimum itself orders nothing, as
            # when each pair is contradicted by another (mirrored groups, say).
            warn_constant(
                f"the optimum scores every training row {f[0]:.3g} (its pairs cancel out: "
                "each ordering is contradicted by another)"
            )

    def _solve(self, oracle, Phi: np.ndarray, proj: np.ndarray | None) -> RankSVM:
        res = solve(oracle, Phi.shape[1], float(self.C), float(self.tol), int(self.max_iter))
        w = res["w"]
        if proj is None:
            self.coef_ = w
        else:
            self.dual_coef_ = proj @ w
        self.objective_ = float(res["objective"])
        self.duality_gap_ = float(res["objective"] - res["lower_bound"])
        self.n_iter_ = int(res["n_iter"])
        if np.ptp(Phi, axis=0).any():  # else _features already warned: identical rows
            self._warn_if_constant(Phi @ w)
        if not res["converged"]:
            warnings.warn(f"RankSVM stopped after max_iter={self.max_iter} iterations with a "
                          f"relative duality gap of {self.duality_gap_ / self.objective_:.2g}"
                          f" > tol={self.tol}; raise max_iter or tol.", ConvergenceWarning,
                          stacklevel=3)
        return self

    # prediction ---------------------------------------------------------------------------

    def decision_function(self, X) -> np.ndarray:
        """Pseudo-value of each row of X (higher is better); only the order is meaningful."""
        check_is_fitted(self)
        X = validate_data(self, X, dtype=np.float64, reset=False)
        with _one_blas_thread(), np.errstate(over="ignore", invalid="ignore"):
            if self.kernel == "linear":
                scores = X @ self.coef_
            else:
                scores = rbf_map(X, self.landmarks_, self.gamma_, self.dual_coef_)
        if not np.isfinite(scores).all():
            raise ValueError("Scores overflow float64 for these rows of X (values up to "
                             f"{np.abs(X).max():.3g}); rescale them as the training rows.")
        return scores

    def predict(self, X) -> np.ndarray:
        """Same as :meth:`decision_function` (ranking scores)."""
        return self.decision_function(X)

    def score(self, X, y, groups=None) -> float:
        """Fraction of the pairs ``y_i > y_j`` (same group) ordered strictly correctly."""
        return pair_accuracy(y, self.decision_function(X), groups)

    # the Ranker protocol ------------------------------------------------------------------

    def scorer(self) -> KernelScorer:
        """`decision_function` without its input validation, for small batches."""
        return KernelScorer(self)

    def check_fitted_state(self) -> None:
        """A ValueError naming the attribute unless this (restored) ranker can score."""
        try:
            self._check_params()
        except ValueError as error:
            raise ValueError(f"has a bad parameter: {error}") from None
        check_kernel_state(vars(self), self.kernel)
