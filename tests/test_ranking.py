"""Tests of aipol_mj.ranking: exactness against references that list every pair."""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize
from sklearn.base import clone
from sklearn.exceptions import ConvergenceWarning
from sklearn.metrics import roc_auc_score
from sklearn.metrics.pairwise import rbf_kernel
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils import estimator_checks
from sklearn.utils.estimator_checks import parametrize_with_checks
from threadpoolctl import threadpool_limits

from aipol_mj.ranking import (
    RankSVM,
    median_gamma,
    pair_accuracy,
    ranking_hinge_loss,
)
from aipol_mj.ranking.pairwise import PairIndex
from aipol_mj.ranking.rank_svm import SKIPPED_CHECKS

# --------------------------------------------------------------------------- helpers


@pytest.fixture(autouse=True)
def _one_blas_thread():
    # small matrix-vector products: threaded BLAS only spins on a shared 2-core machine
    with threadpool_limits(limits=1, user_api="blas"):
        yield


def damped_cd(T, horizon=30.0, noise=0.05, seed=0):
    """A counter-demonstration: a damped pendulum from near upright, (cos, sin, speed)."""
    rng = np.random.default_rng(seed)
    th, om, h = np.pi - 0.05, 0.0, horizon / T / 20
    rows = []
    for _ in range(T):
        rows.append((np.cos(th), np.sin(th), om / 6.0))
        for _ in range(20):
            om += h * (-9.81 * np.sin(th) - 0.1 * om)
            th += h * om
    X = np.array(rows) + noise * rng.normal(size=(T, 3))
    return X, -np.arange(T, dtype=float)


def listed_pairs(y, groups=None):
    g = np.zeros(len(y)) if groups is None else np.asarray(groups)
    i, j = np.nonzero((y[:, None] > y[None, :]) & (g[:, None] == g[None, :]))
    return np.c_[i, j]


def primal_objective(K, alpha, pairs, C, weights=None):
    """1/2 ||f||_H^2 + C sum_p s_p hinge, for f = K alpha, every pair listed."""
    f = K @ alpha
    s = np.ones(len(pairs)) if weights is None else weights
    return 0.5 * alpha @ f + C * (s @ np.maximum(0.0, 1.0 - (f[pairs[:, 0]] - f[pairs[:, 1]])))


def reference_dual(K, pairs, C, weights=None):
    """The dual QP over every pair, max sum(b) - 1/2 b'DKD'b, 0 <= b_p <= C s_p, by L-BFGS-B.

    Returns (dual value, primal value of its primal point): they bracket the optimum.
    """
    n, P = K.shape[0], len(pairs)
    hi, lo = pairs[:, 0], pairs[:, 1]
    s = np.ones(P) if weights is None else weights

    def neg_dual(b):
        a = np.bincount(hi, b, minlength=n) - np.bincount(lo, b, minlength=n)
        Ka = K @ a
        return 0.5 * a @ Ka - b.sum(), (Ka[hi] - Ka[lo]) - 1.0

    res = minimize(neg_dual, np.zeros(P), jac=True, method="L-BFGS-B",
                   bounds=np.c_[np.zeros(P), C * s],
                   options=dict(maxiter=50000, maxfun=100000, ftol=1e-15, gtol=1e-12,
                                maxcor=30))
    a = np.bincount(hi, res.x, minlength=n) - np.bincount(lo, res.x, minlength=n)
    return -res.fun, primal_objective(K, a, pairs, C, s)


def score_tolerance(a, b):
    """Bound on |f_a(x) - f_b(x)| for two fits of one problem (rbf kernel, k(x, x) = 1).

    The objective is 1-strongly convex in w, so ||w - w*||^2 <= 2 (F(w) - F*) <= 2 gap,
    and |f(x) - f*(x)| <= ||w - w*|| ||phi(x)|| <= sqrt(2 gap).
    """
    return np.sqrt(2 * a.duality_gap_) + np.sqrt(2 * b.duality_gap_)


def brute_accuracy(y, f, groups=None):
    p = listed_pairs(y, groups)
    return np.mean(f[p[:, 0]] > f[p[:, 1]])


# ------------------------------------------------------------------- scikit-learn API


@parametrize_with_checks([RankSVM(random_state=0)], expected_failed_checks=lambda e: SKIPPED_CHECKS)
def test_sklearn_compatible(estimator, check):
    check(estimator)


@pytest.mark.parametrize("check", ["check_regressors_int", "check_supervised_y_2d"])
def test_regression_like_target_checks(check):
    # y is a real-valued target like a regressor's; these regressor checks apply too
    getattr(estimator_checks, check)("RankSVM", RankSVM(random_state=0))


def test_params_clone_and_pipeline():
    est = RankSVM(C=3.0, gamma="median", n_components=50, random_state=1)
    assert est.get_params()["C"] == 3.0
    est.set_params(C=5.0, gamma=0.2)
    twin = clone(est)
    assert twin.get_params() == est.get_params() and not hasattr(twin, "dual_coef_")
    X, y = damped_cd(80)
    pipe = make_pipeline(StandardScaler(), RankSVM(C=1.0, gamma=0.5)).fit(X, y)
    assert pipe.score(X, y) > 0.9


def test_params_stored_unvalidated_then_checked_in_fit():
    est = RankSVM(C=-1, gamma="wide", kernel="poly")  # no error yet
    assert est.C == -1
    with pytest.raises(ValueError, match=r"'C' parameter of RankSVM must be a float in the "
                                         r"range \(0.0, inf\)"):
        est.fit(*damped_cd(10))


# -------------------------------------------------------- order statistics (no pairs)


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_pair_counts_match_brute_force(data):
    n = data.draw(st.integers(1, 45))
    y = np.array(data.draw(st.lists(st.integers(0, 12), min_size=n, max_size=n)), float)
    g = np.array(data.draw(st.lists(st.integers(0, 2), min_size=n, max_size=n)))
    f = np.array(data.draw(st.lists(st.integers(-6, 6), min_size=n, max_size=n))) / 2.0
    leaf = data.draw(st.sampled_from([1, 2, 4, 16]))
    margin = data.draw(st.sampled_from([0.0, 0.5, 1.0]))
    inclusive = data.draw(st.booleans())
    index = PairIndex(y, g, leaf_ranks=leaf)
    p = listed_pairs(y, g)
    fj, vi = f[p[:, 1]], f[p[:, 0]] - margin
    v = fj >= vi if inclusive else fj > vi
    c = np.bincount(p[v, 0], minlength=n) - np.bincount(p[v, 1], minlength=n)
    got_c, got_nv = index.count(f, margin, inclusive)
    assert index.n_pairs == len(p)
    assert got_nv == v.sum()
    np.testing.assert_array_equal(got_c, c)


def test_loss_and_accuracy_functions_match_listed_pairs():
    rng = np.random.default_rng(3)
    y = rng.integers(0, 40, 300).astype(float)
    groups = rng.integers(0, 3, 300)
    f = np.round(rng.normal(size=300), 1)
    p = listed_pairs(y, groups)
    hinge = np.maximum(0, 1 - (f[p[:, 0]] - f[p[:, 1]])).sum()
    assert ranking_hinge_loss(y, f, groups) == pytest.approx(hinge, rel=1e-12)
    assert pair_accuracy(y, f, groups) == pytest.approx(brute_accuracy(y, f, groups))


def test_many_ties_stay_linear_in_memory():
    # two levels of 3,000 samples: 9e6 pairs, none of them listed
    rng = np.random.default_rng(0)
    y = np.repeat([1.0, 0.0], 3000)
    f = rng.normal(size=6000) + y
    index = PairIndex(y)
    assert index.n_pairs == 9_000_000 and index.leaf_hi.size <= 64 * 6000
    assert pair_accuracy(y, f) == pytest.approx(roc_auc_score(y, f), abs=1e-12)


def test_score_counts_score_ties_as_errors_and_works_at_10000_states():
    y = -np.arange(10_000, dtype=float)
    assert pair_accuracy(y, np.zeros(10_000)) == 0.0
    assert pair_accuracy(y, y) == 1.0
    assert pair_accuracy(y, -y) == 0.0
    f = y.copy()
    f[[10, 20]] = f[[20, 10]]  # one swap: 2 * 9 + 1 inverted pairs
    assert pair_accuracy(y, f) == pytest.approx(1 - 19 / (10_000 * 9_999 / 2))


# ----------------------------------------------------- exact objective vs references


@pytest.mark.parametrize("n, C, gamma", [
    (60, 1e-5, 0.5),   # pendulum's Table 1 value: nearly every pair violated
    (60, 1.0, 0.5),
    (60, 1e3, 1e-3),   # mountain car's Table 1 value: wide kernel, nearly hard margin
    (40, 1e3, 0.5),    # nearly hard margin, narrow kernel
    (200, 1.0, 1.0),
])
def test_objective_matches_all_pairs_dual_qp(n, C, gamma):
    X, y = damped_cd(n)
    est = RankSVM(C=C, gamma=gamma).fit(X, y)
    K = rbf_kernel(X, X, gamma=gamma)
    pairs = listed_pairs(y)
    lower, upper = reference_dual(K, pairs, C)
    assert (upper - lower) <= 1e-3 * upper  # the reference itself is (nearly) optimal
    ours = primal_objective(K, est.dual_coef_, pairs, C)  # our f, every pair listed
    assert ours == pytest.approx(est.objective_, rel=1e-6)
    assert lower * (1 - 1e-9) <= ours <= lower * (1 + 1e-3)
    assert est.duality_gap_ <= est.tol * est.objective_


def test_fit_pairs_weighted_matches_dual_qp():
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, size=(50, 2))
    pairs = rng.integers(0, 50, size=(300, 2))
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    w = rng.uniform(0.1, 2.0, len(pairs))
    est = RankSVM(C=2.0, gamma=1.0).fit_pairs(X, pairs, sample_weight=w)
    K = rbf_kernel(X, X, gamma=1.0)
    lower, _ = reference_dual(K, pairs, 2.0, w)
    ours = primal_objective(K, est.dual_coef_, pairs, 2.0, w)
    assert lower * (1 - 1e-9) <= ours <= lower * (1 + 1e-3)
    assert est.n_pairs_ == pytest.approx(w.sum())


def test_fit_pairs_on_all_pairs_equals_fit_with_groups():
    X, y = damped_cd(90)
    groups = np.repeat([0, 1, 2], 30)
    a = RankSVM(C=1.0, gamma=0.5).fit(X, y, groups)
    b = RankSVM(C=1.0, gamma=0.5).fit_pairs(X, listed_pairs(y, groups))
    assert a.n_pairs_ == b.n_pairs_ == 3 * 435
    assert a.objective_ == pytest.approx(b.objective_, rel=2e-4)
    np.testing.assert_allclose(a.decision_function(X), b.decision_function(X), rtol=0,
                               atol=score_tolerance(a, b))


def test_groups_only_constrain_within_group():
    # two CDs whose ends overlap: pooled pairs conflict, per-group pairs do not
    X1, _ = damped_cd(40, seed=1)
    X = np.r_[X1, X1[::-1]]
    y = np.r_[-np.arange(40.0), -np.arange(40.0)]
    groups = np.r_[np.zeros(40), np.ones(40)]
    est = RankSVM(C=1.0, gamma=1.0).fit(X, y, groups)
    f = est.decision_function(X)
    assert est.score(X, y, groups) == pytest.approx(brute_accuracy(y, f, groups))
    assert est.n_pairs_ == 2 * 780


# ------------------------------------------------------------ behaviour, properties


@settings(max_examples=25, deadline=None)
@given(shift=st.floats(-1e3, 1e3), scale=st.floats(1e-2, 1e2), seed=st.integers(0, 100))
def test_shifting_or_scaling_y_changes_nothing(shift, scale, seed):
    X, y = damped_cd(25, seed=seed)
    a = RankSVM(C=0.5, gamma=1.0).fit(X, y).decision_function(X)
    b = RankSVM(C=0.5, gamma=1.0).fit(X, scale * y + shift).decision_function(X)
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(3, 30), d=st.integers(1, 4))
def test_separable_set_fully_ordered_with_large_C(seed, n, d):
    rng = np.random.default_rng(seed)
    # a linear order with gaps >= 0.1 along a random direction: the hard-margin solution has
    # ||w|| <= 10, so with C > ||w||^2 / 2 misordering any pair costs more than it
    t = np.cumsum(rng.uniform(0.1, 0.3, n))
    Q = np.linalg.qr(rng.normal(size=(d, d)))[0]
    X = np.c_[t, rng.uniform(-1, 1, size=(n, d - 1))] @ Q
    y = rng.permutation(n).astype(float)
    X = X[np.argsort(np.argsort(y))]  # row with the k-th smallest y gets the k-th smallest t
    est = RankSVM(C=100.0, kernel="linear").fit(X, y)
    assert est.score(X, y) == 1.0
    rbf = RankSVM(C=1e3, gamma=1.0).fit(X, y)
    assert rbf.score(X, y) == 1.0


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_permuting_rows_permutes_scores(seed):
    rng = np.random.default_rng(seed)
    X, y = damped_cd(30, seed=seed % 7)
    perm = rng.permutation(30)
    a = RankSVM(C=1.0, gamma=1.0).fit(X, y)
    b = RankSVM(C=1.0, gamma=1.0).fit(X[perm], y[perm])
    np.testing.assert_allclose(b.decision_function(X[perm]), a.decision_function(X)[perm],
                               rtol=0, atol=score_tolerance(a, b))
    assert b.objective_ == pytest.approx(a.objective_, rel=2e-4)


def test_counter_demonstration_is_ranked_and_generalises():
    X, y = damped_cd(400, noise=0.0)
    est = RankSVM(C=1.0, gamma="median", random_state=0).fit(X[::2], y[::2])
    assert est.score(X[::2], y[::2]) > 0.99
    assert est.score(X[1::2], y[1::2]) > 0.98  # held-out states of the same CD
    assert est.gamma_ == pytest.approx(median_gamma(X[::2]))


def test_nystroem_above_threshold_is_close_to_exact():
    X, y = damped_cd(600)
    approx = RankSVM(C=1.0, gamma=1.0, random_state=0).fit(X, y)  # auto: 500 landmarks
    exact = RankSVM(C=1.0, gamma=1.0, n_components=600).fit(X, y)
    assert approx.landmarks_.shape == (500, 3) and exact.landmarks_.shape == (600, 3)
    assert approx.objective_ == pytest.approx(exact.objective_, rel=1e-3)
    again = RankSVM(C=1.0, gamma=1.0, random_state=0).fit(X, y)
    np.testing.assert_array_equal(again.decision_function(X), approx.decision_function(X))


def test_paper_table1_settings_converge():
    X, y = damped_cd(300)
    for C, gamma in [(1e-5, 0.5), (1e3, 1e-3), (1e3, 0.5)]:
        with warnings.catch_warnings():
            warnings.simplefilter("error", ConvergenceWarning)
            est = RankSVM(C=C, gamma=gamma).fit(X, y)
        assert est.duality_gap_ <= 1e-4 * est.objective_


def test_convergence_warning_when_iterations_run_out():
    X, y = damped_cd(100)
    with pytest.warns(ConvergenceWarning, match="duality gap"):
        RankSVM(C=10.0, max_iter=2).fit(X, y)


def test_ties_in_y_give_no_pair():
    X, _ = damped_cd(30)
    y = np.repeat([3.0, 2.0, 1.0], 10)
    est = RankSVM().fit(X, y)
    assert est.n_pairs_ == 300


# ------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("params, match", [
    (dict(C=0.0), r"'C' parameter .* must be a float in the range \(0.0, inf\)"),
    (dict(C=-1.0), r"'C' parameter .* must be a float in the range \(0.0, inf\)"),
    (dict(gamma=0.0), r"'gamma' parameter .* must be a float in the range \(0.0, inf\)"),
    (dict(gamma=-2.0), r"'gamma' parameter .* must be a float in the range \(0.0, inf\)"),
    (dict(gamma="mean"), r"'gamma' parameter .* range \(0.0, inf\) or a str among \{'median'\}"),
    (dict(kernel="poly"), r"'kernel' parameter .* must be a str among .*'linear'.*Got 'poly'"),
    (dict(tol=0), r"'tol' parameter .* must be a float in the range \(0.0, inf\)"),
    (dict(max_iter=0), r"'max_iter' parameter .* must be an int in the range \[1, inf\)"),
    (dict(n_components=0), r"'n_components' parameter .* must be an int in the range \[1, inf\)"),
    (dict(C=True), "C must be a number, not the bool True"),
])
def test_bad_parameters_raise(params, match):
    with pytest.raises(ValueError, match=match):
        RankSVM(**params).fit(*damped_cd(10))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_X_raises(bad):
    X, y = damped_cd(10)
    X[3, 1] = bad
    with pytest.raises(ValueError, match="NaN|infinity"):
        RankSVM().fit(X, y)
    with pytest.raises(ValueError, match="NaN|infinity"):
        RankSVM().fit_pairs(X, [[0, 1]])
    est = RankSVM().fit(*damped_cd(10))
    with pytest.raises(ValueError, match="NaN|infinity"):
        est.decision_function(X)


def test_bad_shapes_and_pairs_raise():
    X, y = damped_cd(10)
    with pytest.raises(ValueError, match="inconsistent numbers of samples"):
        RankSVM().fit(X, y[:-1])
    with pytest.raises(ValueError, match="inconsistent numbers of samples"):
        RankSVM().fit(X, y, groups=np.zeros(9))
    with pytest.raises(ValueError, match="No ordered pair"):
        RankSVM().fit(X, np.ones(10))
    with pytest.raises(ValueError, match="No ordered pair"):
        RankSVM().fit(X, y, groups=np.arange(10))  # one sample per group
    with pytest.raises(ValueError, match="outside X"):
        RankSVM().fit_pairs(X, [[0, 10]])
    with pytest.raises(ValueError, match="outside X"):
        RankSVM().fit_pairs(X, [[-1, 2]])
    with pytest.raises(ValueError, match="shape"):
        RankSVM().fit_pairs(X, [0, 1])
    with pytest.raises(ValueError, match="cannot be ordered"):
        RankSVM().fit_pairs(X, [[2, 2]])
    with pytest.raises(ValueError, match="non-negative"):
        RankSVM().fit_pairs(X, [[0, 1]], sample_weight=[-1.0])
    with pytest.raises(ValueError, match="3 values for 1 pairs"):
        RankSVM().fit_pairs(X, [[0, 1]], sample_weight=[1.0, 1.0, 1.0])
    est = RankSVM().fit(X, y)
    with pytest.raises(ValueError, match="features"):
        est.decision_function(X[:, :2])
    with pytest.raises(ValueError, match="No ordered pair"):
        est.score(X, np.zeros(10))
