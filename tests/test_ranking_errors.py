"""RankSVM on degenerate inputs: a clear ValueError, or a warned constant scorer, never a crash."""

import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from sklearn.exceptions import ConvergenceWarning

from aipol_mj.ranking import RankSVM


def _fit(ranker, X, y):
    """Fits; the warnings that say the scorer may not rank: constant scores, no convergence."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ranker.fit(X, y)
    return [w for w in caught
            if "rank nothing" in str(w.message) or issubclass(w.category, ConvergenceWarning)]


@pytest.mark.parametrize("kernel, gamma", [("rbf", "median"), ("rbf", 1.0), ("linear", 1.0)])
def test_identical_states_warn_of_a_constant_scorer(kernel, gamma):
    X, y = np.ones((10, 3)), -np.arange(10)
    with pytest.warns(UserWarning, match="rank nothing"):
        ranker = RankSVM(kernel=kernel, gamma=gamma, random_state=0).fit(X, y)
    assert np.ptp(ranker.decision_function(X)) == 0.0


def test_states_too_small_for_gamma_warn():
    X = np.random.default_rng(0).uniform(size=(10, 2)) * 1e-200
    with pytest.warns(UserWarning, match="distances too small"):
        RankSVM(gamma="median", random_state=0).fit(X, -np.arange(10))


def test_ordinary_states_do_not_warn():
    X = np.random.default_rng(0).uniform(size=(10, 2))
    assert not _fit(RankSVM(gamma="median", random_state=0), X, -np.arange(10))


@pytest.mark.parametrize("kernel, gamma", [("rbf", "median"), ("rbf", 1.0), ("linear", 1.0)])
def test_huge_states_are_a_value_error(kernel, gamma):
    X = np.random.default_rng(0).uniform(size=(10, 3)) * 1e200
    with pytest.raises(ValueError, match="rescale"):
        RankSVM(kernel=kernel, gamma=gamma, random_state=0).fit(X, -np.arange(10))
    pairs = np.array([[0, 1], [2, 3]])
    with pytest.raises(ValueError, match="rescale"):
        RankSVM(kernel=kernel, gamma=gamma, random_state=0).fit_pairs(X, pairs)


def test_scores_far_from_the_data():
    X = np.random.default_rng(0).uniform(size=(10, 2))
    far = np.full((3, 2), 1e200)
    # The Gaussian kernel vanishes far from every landmark: the scores are 0, not NaN.
    ranker = RankSVM(random_state=0).fit(X, -np.arange(10))
    np.testing.assert_array_equal(ranker.decision_function(far), 0.0)
    linear = RankSVM(kernel="linear", random_state=0).fit(X, -np.arange(10))
    with pytest.raises(ValueError, match="overflow"):
        linear.decision_function(np.full((3, 2), 1.7e308) * np.sign(linear.coef_))


@given(
    n=st.integers(0, 10),
    d=st.integers(0, 3),
    exponent=st.integers(-320, 308),
    poison=st.sampled_from([None, np.nan, np.inf, -np.inf]),
    kernel=st.sampled_from(["rbf", "linear"]),
    gamma=st.sampled_from(["median", 1e-3, 1.0, 1e3]),
    y_len=st.integers(-1, 1),
    seed=st.integers(0, 2**16),
)
def test_fit_gives_an_error_or_finite_scores(n, d, exponent, poison, kernel, gamma, y_len, seed):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, (n, d)) * 10.0**exponent
    if poison is not None and X.size:
        X.flat[rng.integers(X.size)] = poison
    y = rng.integers(0, 3, max(n + y_len, 0))
    ranker = RankSVM(kernel=kernel, gamma=gamma, random_state=0, max_iter=200)
    try:
        warned = _fit(ranker, X, y)
    except ValueError:  # scikit-learn's own input checks, or RankSVM's
        return
    # It fitted: the inputs were valid, and the scores are finite and rank unless a warning
    # said otherwise (constant scores, or no convergence on badly scaled features).
    assert poison is None and n >= 2 and d >= 1 and len(y) == n
    scores = ranker.decision_function(X)
    assert scores.shape == (n,) and np.isfinite(scores).all()
    if not warned:
        # Scores rank, or w = 0 is already within tol of the optimum (a kernel too flat
        # for C): the solver's certificate, not a silent failure.
        at_zero = ranker.C * ranker.n_pairs_
        assert np.ptp(scores) > 0 or ranker.objective_ - ranker.duality_gap_ >= (
            (1 - ranker.tol) * at_zero - 1e-12)


@pytest.mark.parametrize("name", ["C", "gamma", "tol"])
def test_ints_beyond_float_range_name_the_parameter(name):
    X = np.random.default_rng(0).normal(size=(10, 2))
    with pytest.raises(ValueError, match=f"^{name} must be a positive finite number"):
        RankSVM(**{name: 10**400}).fit(X, -np.arange(10))


def test_groups_of_mixed_labels_or_two_columns_are_refused():
    X, y = np.random.default_rng(0).normal(size=(20, 2)), -np.arange(20)
    with pytest.raises(ValueError, match="one comparable kind.*NoneType, str"):
        RankSVM().fit(X, y, groups=[None] * 10 + ["a"] * 10)
    with pytest.raises(ValueError, match=r"groups must be 1-D.*\(10, 2\)"):
        RankSVM().fit(X, y, groups=np.zeros((10, 2)))  # 20 labels, but not one per sample


def test_sample_weights_whose_total_overflows_are_refused():
    X = np.random.default_rng(0).normal(size=(4, 2))
    with pytest.raises(ValueError, match="total sample_weight overflows"):
        RankSVM().fit_pairs(X, [[0, 1], [2, 3]], sample_weight=[1e308, 1e308])
