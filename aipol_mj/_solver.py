"""Cutting-plane solver for ``min_w 1/2 ||w||^2 + R(w)``, ``R`` convex piecewise linear.

``R`` is only seen through an oracle returning its value and a subgradient at ``w``. The
method is OCAS (Franc & Sonnenburg, JMLR 2009), i.e. Joachims' 1-slack cutting planes
(SVM-perf, 2006) with a line search through the best point so far: every oracle call gives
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


def simplex_qp(G: np.ndarray, b: np.ndarray, alpha: np.ndarray,
               max_iter: int = 500) -> np.ndarray:
    """Maximise ``b @ a - 1/2 a @ G @ a`` over the simplex (primal active set method).

    ``alpha`` is a feasible warm start. Each step solves the equality-constrained problem
    on the current support, then either drops a blocking index or adds the index whose
    multiplier is most negative; at most a few steps per new plane with a warm start.
    """
    k = b.size
    alpha = alpha.copy()
    support = alpha > 0
    scale = max(float(np.max(np.abs(np.diag(G)))), float(np.max(np.abs(b))), 1e-300)
    tol = 1e-13 * scale
    for _ in range(max_iter):
        S = np.flatnonzero(support)
        s = S.size
        kkt = np.zeros((s + 1, s + 1))
        kkt[:s, :s] = G[np.ix_(S, S)]
        kkt[:s, s] = kkt[s, :s] = 1.0
        rhs = np.append(b[S], 1.0)
        try:
            sol = np.linalg.solve(kkt, rhs)
            if not np.all(np.isfinite(sol)):
                raise np.linalg.LinAlgError
        except np.linalg.LinAlgError:
            sol = np.linalg.lstsq(kkt, rhs, rcond=None)[0]
        x = sol[:s]
        if np.all(x >= 0):
            alpha[:] = 0.0
            alpha[S] = x
            grad = b - G @ alpha  # ascent direction per coordinate
            mu = np.max(grad[S]) if s else -np.inf
            grad[S] = -np.inf
            j = int(np.argmax(grad))
            if k == s or grad[j] <= mu + tol:
                return alpha
            support[j] = True
        else:
            d = x - alpha[S]
            neg = d < 0
            t = np.min(alpha[S][neg] / -d[neg])
            alpha[S] += min(t, 1.0) * d
            alpha[S] = np.where(alpha[S] <= 1e-15, 0.0, alpha[S])
            alpha /= alpha.sum()
            support = alpha > 0
    return alpha


def minimize_cutting_planes(oracle: Oracle, dim: int, tol: float = 1e-4,
                            max_iter: int = 1000, mu: float = 0.1,
                            max_planes: int = 400, ls_steps: int = 3) -> dict:
    """Minimise ``1/2 ||w||^2 + R(w)`` to a relative duality gap ``tol`` (see module doc).

    Returns a dict with ``w``, ``objective`` (UB), ``lower_bound`` (LB), ``n_iter`` and
    ``converged``.
    """
    w_best = np.zeros(dim)
    r0, g0 = oracle(w_best)
    f_best = r0
    g_best = g0
    scale = max(r0, 1e-300)  # planes are stored divided by F(0) for conditioning
    A = [g0 / np.sqrt(scale)]
    B = [(r0 - g0 @ w_best) / scale]
    # the zero plane (R >= 0) keeps the model bounded
    A.insert(0, np.zeros(dim))
    B.insert(0, 0.0)
    G = np.zeros((2, 2))
    G[1, 1] = A[1] @ A[1]
    alpha = np.array([0.0, 1.0])
    age = np.zeros(2, dtype=int)
    lb = 0.0
    converged = False
    it = 0
    for it in range(1, max_iter + 1):
        b = np.asarray(B)
        alpha = simplex_qp(G, b, alpha)
        Am = np.asarray(A)
        w_c = -(alpha @ Am) * np.sqrt(scale)
        lb = max(lb, scale * (b @ alpha - 0.5 * alpha @ G @ alpha))
        if f_best - lb <= tol * f_best:
            converged = True
            break
        r_c, g_c = oracle(w_c)
        f_c = 0.5 * w_c @ w_c + r_c
        # line search on the segment w_best -> w_c (derivative is monotone)
        d = w_c - w_best
        dd, wd = d @ d, w_best @ d
        h0, h1 = wd + g_best @ d, dd + wd + g_c @ d
        cand = [(f_c, w_c, g_c)]
        if h0 < 0 < h1:
            lo, hi, hlo, hhi = 0.0, 1.0, h0, h1
            for _ in range(ls_steps):
                t = lo + (hi - lo) * (-hlo) / (hhi - hlo)
                w_t = w_best + t * d
                r_t, g_t = oracle(w_t)
                cand.append((0.5 * w_t @ w_t + r_t, w_t, g_t))
                ht = t * dd + wd + g_t @ d
                if ht < 0:
                    lo, hlo = t, ht
                else:
                    hi, hhi = t, ht
                if hi - lo < 1e-3:
                    break
        f_new, w_new, g_new = min(cand, key=lambda c: c[0])
        if f_new < f_best:
            f_best, w_best, g_best = f_new, w_new, g_new
        # new plane near the best point (OCAS), or at w_c when that is the best point
        if w_best is w_c:
            w_p, r_p, g_p = w_c, r_c, g_c
        else:
            w_p = (1 - mu) * w_best + mu * w_c
            r_p, g_p = oracle(w_p)
            f_p = 0.5 * w_p @ w_p + r_p
            if f_p < f_best:
                f_best, w_best, g_best = f_p, w_p, g_p
        a_new = g_p / np.sqrt(scale)
        b_new = (r_p - g_p @ w_p) / scale
        # drop planes unused for long, keep the model small
        age = np.where(alpha > 0, 0, age + 1)
        keep = (age < 50) | (np.arange(len(A)) == 0)
        if len(A) >= max_planes:
            keep &= np.arange(len(A)) >= 0
            order = np.argsort(-age)
            keep[order[: len(A) - max_planes + 1]] = False
            keep[0] = True
        if not keep.all():
            idx = np.flatnonzero(keep)
            A = [A[i] for i in idx]
            B = [B[i] for i in idx]
            G = G[np.ix_(idx, idx)]
            alpha = alpha[idx]
            alpha /= alpha.sum()
            age = age[idx]
        Am = np.asarray(A)
        col = Am @ a_new
        k = len(A)
        G2 = np.empty((k + 1, k + 1))
        G2[:k, :k] = G
        G2[:k, k] = G2[k, :k] = col
        G2[k, k] = a_new @ a_new
        G = G2
        A.append(a_new)
        B.append(b_new)
        alpha = np.append(alpha, 0.0)
        age = np.append(age, 0)
    return {"w": w_best, "objective": f_best, "lower_bound": lb, "n_iter": it,
            "converged": converged}
