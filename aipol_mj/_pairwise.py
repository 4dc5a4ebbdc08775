"""Order-statistics kernels for all-pairs ranking losses, without listing the pairs.

The constraints of a ranking problem are the ordered pairs (i, j) of one group with
``y_i > y_j``; sample ``i`` should score at least ``margin`` above sample ``j``. For a score
vector ``f`` we need, per sample, how many of its pairs violate the margin, once as the
higher and once as the lower member. This is two-dimensional dominance counting (an order
on ``y`` and a threshold on ``f``), done here by divide and conquer over the ranks of ``y``
(CDQ): at level ``L`` the ranks of a group are cut into blocks of ``2^(L+1)`` consecutive
ranks, every pair whose ranks first fall apart at that level has its lower member in the
left half of a block and its higher member in the right half, and one sort by
``(block, value)`` counts all of them. Each level costs one O(n log n) sort, there are
``ceil(log2(#ranks))`` levels, and memory stays O(n). The lowest levels, whose blocks hold
few ranks, are cheaper as an explicit list of their O(n * leaf) pairs.
"""

from __future__ import annotations

import numpy as np

_LEAF_RANKS = 32  # blocks of at most this many ranks have their pairs listed explicitly


class PairIndex:
    """All ordered pairs ``y_i > y_j`` within groups, stored in O(n) (plus O(n * leaf)).

    Ties in ``y`` give no pair. Build once per fit; queries take a score vector.
    """

    def __init__(self, y: np.ndarray, groups: np.ndarray | None = None,
                 leaf_ranks: int = _LEAF_RANKS) -> None:
        y = np.asarray(y, dtype=float)
        n = y.shape[0]
        self.n = n
        g = np.zeros(n, dtype=np.int64) if groups is None else np.unique(
            groups, return_inverse=True)[1].astype(np.int64).ravel()
        # dense rank of y inside its group
        order = np.lexsort((y, g))
        gs, ys = g[order], y[order]
        new_level = np.ones(n, dtype=bool)
        new_level[1:] = (gs[1:] != gs[:-1]) | (ys[1:] != ys[:-1])
        new_group = np.ones(n, dtype=bool)
        new_group[1:] = gs[1:] != gs[:-1]
        level_id = np.cumsum(new_level) - 1
        group_first_level = np.maximum.accumulate(np.where(new_group, level_id, 0))
        rank = np.empty(n, dtype=np.int64)
        rank[order] = level_id - group_first_level
        self.rank, self.group = rank, g
        # pair count: per group (n_g^2 - sum of tie sizes^2) / 2
        gsize = np.bincount(g).astype(np.float64)
        tie_sizes = np.bincount(level_id).astype(np.float64)
        self.n_pairs = int(round((np.sum(gsize**2) - np.sum(tie_sizes**2)) / 2))
        n_ranks = int(rank.max()) + 1 if n else 0
        n_levels = max(int(np.ceil(np.log2(n_ranks))), 0) if n_ranks > 1 else 0
        leaf_bits = int(np.floor(np.log2(max(leaf_ranks, 1))))
        leaf_bits = min(leaf_bits, n_levels)
        # explicit pairs inside leaf blocks (ranks sharing their high bits)
        self.leaf_hi, self.leaf_lo = self._leaf_pairs(rank, g, leaf_bits)
        self.levels = []
        for lev in range(leaf_bits, n_levels):
            block = g * (1 << max(n_levels - lev, 0)) + (rank >> (lev + 1))
            is_left = ((rank >> lev) & 1) == 0
            # only blocks with both halves occupied matter
            has_l = np.zeros(0)
            ub, inv = np.unique(block, return_inverse=True)
            has_l = np.bincount(inv, weights=is_left, minlength=ub.size) > 0
            has_r = np.bincount(inv, weights=~is_left, minlength=ub.size) > 0
            keep = (has_l & has_r)[inv]
            if not keep.any():
                continue
            members = np.flatnonzero(keep)
            bk, left = inv[members], is_left[members]
            ub2, bk = np.unique(bk, return_inverse=True)
            nb = ub2.size
            n_left = np.bincount(bk, weights=left, minlength=nb).astype(np.int64)
            n_right = np.bincount(bk, weights=~left, minlength=nb).astype(np.int64)
            left_end = np.cumsum(n_left)  # lefts in blocks <= b
            right_start = np.cumsum(n_right) - n_right  # rights in blocks < b
            self.levels.append((members, bk.astype(np.int64), left,
                                left_end[bk], right_start[bk]))

    @staticmethod
    def _leaf_pairs(rank: np.ndarray, g: np.ndarray, leaf_bits: int):
        if leaf_bits == 0:
            e = np.zeros(0, dtype=np.int64)
            return e, e
        leaf = g * (1 << 40) + (rank >> leaf_bits)
        order = np.lexsort((rank, leaf))
        lf = leaf[order]
        starts = np.flatnonzero(np.r_[True, lf[1:] != lf[:-1]])
        sizes = np.diff(np.r_[starts, lf.size])
        his, los = [], []
        # pair every sample with every later one of its leaf, offset by offset
        for off in range(1, int(sizes.max()) if sizes.size else 1):
            a = np.arange(order.size - off)
            same = lf[a] == lf[a + off]
            a = a[same]
            i, j = order[a + off], order[a]
            higher = rank[i] > rank[j]
            his.append(i[higher])
            los.append(j[higher])
        if not his:
            e = np.zeros(0, dtype=np.int64)
            return e, e
        return np.concatenate(his), np.concatenate(los)

    def violations(self, f: np.ndarray, margin: float = 1.0,
                   inclusive: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Per sample: #pairs where it is the higher member with ``f_i - f_j < margin``
        (``<=`` if ``inclusive``) as ``cnt_hi``, and #such pairs where it is the lower
        member as ``cnt_lo``."""
        n = self.n
        f = np.asarray(f, dtype=float)
        cnt_hi = np.zeros(n, dtype=np.int64)
        cnt_lo = np.zeros(n, dtype=np.int64)
        if self.leaf_hi.size:
            # same arithmetic as the sorted path (f_j vs f_i - margin), so both agree at ties
            fj, vi = f[self.leaf_lo], f[self.leaf_hi] - margin
            v = fj >= vi if inclusive else fj > vi
            cnt_hi += np.bincount(self.leaf_hi[v], minlength=n)
            cnt_lo += np.bincount(self.leaf_lo[v], minlength=n)
        if not self.levels:
            return cnt_hi, cnt_lo
        # global ranks of u = f (lower members) and v = f - margin (higher members); a
        # stable sort puts u before v on ties, so "u after v" means u > v strictly
        # (v first for the inclusive count: u >= v).
        vals = np.concatenate([f - margin, f] if inclusive else [f, f - margin])
        order = np.argsort(vals, kind="stable")
        pos = np.empty(2 * n, dtype=np.int64)
        pos[order] = np.arange(2 * n)
        pos_u, pos_v = (pos[n:], pos[:n]) if inclusive else (pos[:n], pos[n:])
        for members, bk, left, left_end, right_start in self.levels:
            key = bk * (2 * n) + np.where(left, pos_u[members], pos_v[members])
            o = np.argsort(key)
            ls = left[o]
            cl = np.cumsum(ls)
            cr = np.arange(1, o.size + 1) - cl
            hi = np.where(ls, 0, left_end[o] - cl)  # lefts after a right, same block
            lo = np.where(ls, cr - right_start[o], 0)  # rights before a left, same block
            mo = members[o]
            cnt_hi[mo] += hi
            cnt_lo[mo] += lo
        return cnt_hi, cnt_lo


def hinge_oracle(index: PairIndex, f: np.ndarray) -> tuple[float, np.ndarray, int]:
    """Sum over pairs of ``max(0, 1 - (f_i - f_j))``, its gradient in ``f`` (as ``-c``) and
    the number of violated pairs. ``c = cnt_hi - cnt_lo``, so the loss is ``nv - c @ f``."""
    hi, lo = index.violations(f, 1.0)
    c = (hi - lo).astype(float)
    nv = int(hi.sum())
    return float(nv - c @ f), c, nv


def count_misordered(index: PairIndex, f: np.ndarray) -> int:
    """Number of pairs with ``f_i <= f_j`` (not strictly in the order of ``y``)."""
    hi, _ = index.violations(f, 0.0, inclusive=True)
    return int(hi.sum())
