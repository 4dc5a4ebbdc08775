"""Cutting-plane solver for ``min_w 1/2 ||w||^2 + R(w)``, ``R`` convex piecewise linear.

``R`` is only seen through an oracle returning its value and a subgradient at ``w``. The
method is Joachims' 1-slack cutting planes (SVM-perf, 2006), stabilised around the best
point so far as in OCAS (Franc & Sonnenburg, JMLR 2009): every oracle call gives
a plane ``R(v) >= a @ v + b``; the minimiser of ``1/2 ||v||^2 + max_k (a_k @ v + b_k)``
(a small QP over the planes, solved in its dual on the simplex) gives a lower bound ``LB``
on the optimum and the best evaluated point an upper bound ``UB``. The solver stops when
``UB - LB <= tol * UB``, so the returned point is within ``tol`` (relative) of the optimum.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

# oracle(w) -> (R(w), subgradient of R at w)
Oracle = Callable[[np.ndarray], tuple[float, np.ndarray]]


def _sum_zero_basis(s: int) -> np.ndarray:
    """Orthonormal basis (s, s - 1) of the vectors summing to zero (Householder)."""
    v = np.ones(s)
    v[0] += np.sqrt(s)
    H = np.eye(s) - 2.0 * np.outer(v, v) / (v @ v)  # maps e_0 to -ones / sqrt(s)
    return H[:, 1:]


def _kkt_step(G, b, alpha, S, grad, curv_tol, grad_tol):
    """Step towards the optimum on the support S: (direction, step length to take in full).

    The KKT system of the equality-constrained problem is solved directly when it is
    regular (the common case); when it is singular, the step follows the eigenvectors of
    the reduced Hessian: a Newton step in its range, or a linear ascent to the boundary
    along a flat direction. Returns (None, 0) when S is already optimal.
    """
    s = S.size
    kkt = np.zeros((s + 1, s + 1))
    kkt[:s, :s] = G[np.ix_(S, S)]
    kkt[:s, s] = kkt[s, :s] = 1.0
    rhs = np.append(b[S], 1.0)
    with np.errstate(all="ignore"):
        try:
            x = np.linalg.solve(kkt, rhs)[:s]
            # a nearly singular system shows as a huge solution (alpha lies in [0, 1])
            regular = bool(np.all(np.isfinite(x))) and float(np.max(np.abs(x))) < 1e8
        except np.linalg.LinAlgError:
            regular = False
    if regular:
        d = x - alpha[S]
        return (None, 0.0) if np.max(np.abs(d)) <= 1e-12 else (d, 1.0)
    Z = _sum_zero_basis(s)
    h, V = np.linalg.eigh(Z.T @ kkt[:s, :s] @ Z)
    gv = V.T @ (Z.T @ grad[S])
    flat = h <= curv_tol
    if np.any(flat & (np.abs(gv) > grad_tol)):
        return Z @ (V[:, flat] @ gv[flat]), np.inf  # linear ascent: go to the boundary
    d = Z @ (V[:, ~flat] @ (gv[~flat] / h[~flat]))  # Newton step
    return (None, 0.0) if np.max(np.abs(d)) <= 1e-12 else (d, 1.0)


def simplex_qp(G: np.ndarray, b: np.ndarray, alpha: np.ndarray,
               max_iter: int | None = None) -> np.ndarray:
    """Maximise ``b @ a - 1/2 a @ G @ a`` over the simplex, ``G`` positive semi-definite.

    Primal active-set method from the feasible warm start ``alpha``: step towards the
    optimum on the support (:func:`_kkt_step`; G is often singular: planes outnumber the
    features, or repeat), drop an index that blocks the step, and add the index with the
    largest gradient once the support is optimal. Any feasible ``alpha`` gives a valid
    lower bound, so an early stop only weakens the bound.
    """
    k = b.size
    alpha = np.asarray(alpha, dtype=float).copy()
    support = alpha > 0
    g_scale = max(float(np.max(np.abs(np.diag(G)))), 1e-300)
    curv_tol = 1e-11 * g_scale
    grad_tol = 1e-13 * (g_scale + float(np.max(np.abs(b))))
    at_optimum = False  # on the support, after a full Newton step
    for _ in range(max_iter or 10 * k + 100):
        S = np.flatnonzero(support)
        grad = b - G @ alpha
        d = None
        if S.size > 1 and not at_optimum:
            d, full = _kkt_step(G, b, alpha, S, grad, curv_tol, grad_tol)
        at_optimum = False
        if d is None:  # optimal on the support: check the others
            mu = float(np.max(grad[S]))
            out = np.where(support, -np.inf, grad)
            j = int(np.argmax(out))
            if out[j] <= mu + grad_tol:
                return alpha
            support[j] = True
            continue
        neg = d < 0
        steps = alpha[S][neg] / -d[neg]
        t = min(full, float(np.min(steps))) if steps.size else full
        a_S = alpha[S] + t * d
        a_S[a_S <= 1e-15 * max(1.0, float(np.max(a_S)))] = 0.0
        if t < full:  # the blocking index leaves the support
            a_S[np.flatnonzero(neg)[np.argmin(steps)]] = 0.0
        else:
            at_optimum = True
        alpha[S] = np.maximum(a_S, 0.0)
        alpha /= alpha.sum()
        support = alpha > 0
    return alpha


def minimize_cutting_planes(oracle: Oracle, dim: int, tol: float = 1e-4,
                            max_iter: int = 1000, mu: float = 0.1,
                            max_age: int = 50) -> dict:
    """Minimise ``1/2 ||w||^2 + R(w)`` to a relative duality gap ``tol`` (see module doc).

    Each iteration evaluates the model minimiser ``w_c`` and adds the plane at
    ``(1 - mu) * w_best + mu * w_c`` (OCAS's choice, without its line search, which costs
    more oracle calls than it saves here). Planes unused for ``max_age`` iterations are
    dropped. Returns a dict with ``w``, ``objective`` (UB), ``lower_bound`` (LB),
    ``n_iter`` and ``converged``.
    """
    w_best = np.zeros(dim)
    r0, g0 = oracle(w_best)
    f_best = r0
    scale = max(r0, 1e-300)  # planes are stored divided by F(0) for conditioning
    # planes a @ w + b (scaled); the zero plane (R >= 0) keeps the model bounded
    A = np.zeros((2, dim))
    A[1] = g0 / np.sqrt(scale)
    B = np.array([0.0, r0 / scale])
    G = A @ A.T
    alpha = np.array([0.0, 1.0])
    age = np.zeros(2, dtype=int)
    lb, n_iter, converged = 0.0, 0, False
    while n_iter < max_iter:
        n_iter += 1
        alpha = simplex_qp(G, B, alpha)
        w_c = -(alpha @ A) * np.sqrt(scale)
        lb = max(lb, scale * (B @ alpha - 0.5 * alpha @ G @ alpha))
        if f_best - lb <= tol * f_best:
            converged = True
            break
        r_c, g_c = oracle(w_c)
        f_c = 0.5 * w_c @ w_c + r_c
        if f_c < f_best:
            f_best, w_best = f_c, w_c
            w_p, r_p, g_p = w_c, r_c, g_c
        else:
            w_p = (1 - mu) * w_best + mu * w_c
            r_p, g_p = oracle(w_p)
            f_p = 0.5 * w_p @ w_p + r_p
            if f_p < f_best:
                f_best, w_best = f_p, w_p
        age = np.where(alpha > 0, 0, age + 1)
        keep = age < max_age
        keep[0] = True
        A, B, G, alpha, age = A[keep], B[keep], G[np.ix_(keep, keep)], alpha[keep], age[keep]
        alpha /= alpha.sum()
        a_new = g_p / np.sqrt(scale)
        col = A @ a_new
        G = np.block([[G, col[:, None]], [col[None, :], np.array([[a_new @ a_new]])]])
        A = np.vstack([A, a_new])
        B = np.append(B, (r_p - g_p @ w_p) / scale)
        alpha = np.append(alpha, 0.0)
        age = np.append(age, 0)
    return {"w": w_best, "objective": f_best, "lower_bound": lb, "n_iter": n_iter,
            "converged": converged}


# The solver's dual weights of the loss planes are about 1 / (C |g|^2 / R) at w = 0 (R the
# summed loss, g its gradient, both proportional to C) beside the zero plane's ~1: beyond this
# ratio they fall under float64's resolution of the QP, which then never leaves w = 0 and
# returns a constant scorer (exact up to ~2e12, a worse ranking at 2e13, constant scores from
# ~1e15). The largest C that works scales as 1 / (|g|^2 / R), i.e. with the data.
_MAX_CURVATURE = 1e12


def check_resolvable(oracle: Oracle, dim: int, C: float) -> None:
    """Refuses, before solving, a regularisation ``C`` too large for `minimize_cutting_planes`
    on this ``oracle`` (see `_MAX_CURVATURE`), naming the largest C that works on it."""
    with np.errstate(over="ignore", invalid="ignore"):
        loss, gradient = oracle(np.zeros(dim))
        curvature = float(gradient @ gradient) / loss if loss > 0 else 0.0
    if not np.isfinite(curvature) or curvature > _MAX_CURVATURE:
        largest = C * _MAX_CURVATURE / curvature if np.isfinite(curvature) else 0.0
        raise ValueError(
            f"C={C:g} is too large for these data: the solver cannot resolve it in float64 "
            f"and would return a constant scorer; C must lie in (0, {largest:.3g}] for this "
            "X and y (the bound falls with more pairs and larger features), "
            "or rescale X."
        )


def solve(oracle: Oracle, dim: int, C: float, tol: float, max_iter: int) -> dict:
    """`minimize_cutting_planes` on ``oracle`` after `check_resolvable`, with its failures
    (a singular QP, an overflowing solution) as ValueErrors that say what to change."""
    check_resolvable(oracle, dim, C)
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            res = minimize_cutting_planes(oracle, dim, tol=tol, max_iter=max_iter)
    except np.linalg.LinAlgError as error:
        raise ValueError(f"RankSVM's solver failed on these features ({error}); rescale "
                         "X or lower C.") from None
    if not (np.isfinite(res["w"]).all() and np.isfinite(res["objective"])):
        raise ValueError("RankSVM's solution overflowed float64 (X or C too large); "
                         "rescale X or lower C.")
    return res
