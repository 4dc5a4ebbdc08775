"""Order-statistics kernels for all-pairs ranking losses, without listing the pairs.

The constraints of a ranking problem are the ordered pairs (i, j) of one group with
``y_i > y_j``; sample ``i`` should score at least ``margin`` above sample ``j``. For a score
vector ``f`` we need, per sample, how many of its pairs violate the margin, once as the
higher and once as the lower member. This is two-dimensional dominance counting (an order
on ``y`` and a threshold on ``f``), done here by divide and conquer over the ranks of ``y``
(CDQ): at level ``L`` the ranks of a group are cut into blocks of ``2^(L+1)`` consecutive
ranks, every pair whose ranks first fall apart at that level has its lower member in the
left half of a block and its higher member in the right half, and ordering the samples by
``(block, value)`` counts all of them with one cumulative sum. The values are sorted once
per query; each level then only partitions that order by block (a stable sort, radix up
to 65,536 blocks), so a query costs O(n log n), with O(n) memory per level and
``ceil(log2(#ranks))`` levels. The lowest levels, whose blocks hold few ranks and few
samples, are cheaper as an explicit list of their O(n * leaf) pairs.
"""

from __future__ import annotations

import numpy as np

_LEAF_RANKS = 16  # blocks of at most this many ranks have their pairs listed explicitly
_LEAF_MAX_SAMPLES = 64  # ... unless such a block holds more samples than this (ties)


class PairIndex:
    """All ordered pairs ``y_i > y_j`` within groups, stored in O(n log n) integers.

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
        # leaves are for few samples: with many ties a leaf of few ranks holds many samples
        # and its listed pairs would grow quadratically, so shrink the leaves (or drop them)
        while leaf_bits > 0 and np.bincount(
                np.unique(g * (1 << 40) + (rank >> leaf_bits), return_inverse=True)[1].ravel()
        ).max() > _LEAF_MAX_SAMPLES:
            leaf_bits -= 1
        # explicit pairs inside leaf blocks (ranks sharing their high bits)
        self.leaf_hi, self.leaf_lo = self._leaf_pairs(rank, g, leaf_bits)
        self.levels = []  # per level above the leaves (see _level)
        for lev in range(leaf_bits, n_levels):
            level = self._level(rank, g, lev, n_levels)
            if level is not None:
                self.levels.append(level)

    @staticmethod
    def _level(rank: np.ndarray, g: np.ndarray, lev: int, n_levels: int) -> tuple | None:
        """Level ``lev``'s pairs (None if it holds none): ``sel`` marks the entry each sample
        uses (u = f for lower members, v = f - margin for higher ones), ``base`` and the
        constant count fold the fixed block offsets."""
        n = rank.shape[0]
        block = g * (1 << max(n_levels - lev, 0)) + (rank >> (lev + 1))
        is_left = ((rank >> lev) & 1) == 0
        ub, inv = np.unique(block, return_inverse=True)
        has_l = np.bincount(inv, weights=is_left, minlength=ub.size) > 0
        has_r = np.bincount(inv, weights=~is_left, minlength=ub.size) > 0
        keep = (has_l & has_r)[inv]  # only blocks with both halves hold pairs
        if not keep.any():
            return None
        members = np.flatnonzero(keep)
        left = is_left[members]
        bk = np.unique(inv[members], return_inverse=True)[1].ravel()
        nb = int(bk.max()) + 1
        n_left = np.bincount(bk, weights=left, minlength=nb).astype(np.int64)
        n_right = np.bincount(bk, weights=~left, minlength=nb).astype(np.int64)
        left_end = np.cumsum(n_left)[bk]  # lefts in blocks <= own block
        right_start = (np.cumsum(n_right) - n_right)[bk]  # rights in blocks < own
        sel = np.zeros(2 * n, dtype=bool)
        sel[members + n * (~left)] = True
        bk_el = np.zeros(n, dtype=np.uint16 if nb <= 1 << 16 else np.int64)
        bk_el[members] = bk
        base = np.zeros(n, dtype=np.int64)
        base[members] = np.where(left, right_start, left_end)
        left_el = np.zeros(n, dtype=bool)
        left_el[members] = left
        return sel, bk_el, base, left_el, int(left_end[~left].sum())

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

    def count(self, f: np.ndarray, margin: float = 1.0,
              inclusive: bool = False) -> tuple[np.ndarray, int]:
        """Pairs (i higher, j lower) with ``f_j > f_i - margin`` (``>=`` if ``inclusive``).

        Returns ``c`` with ``c_k`` = #such pairs where ``k`` is the higher member minus #such
        pairs where it is the lower member, and the number of such pairs.
        """
        n = self.n
        f = np.asarray(f, dtype=float)
        c = np.zeros(n)
        nv = 0
        if self.leaf_hi.size:
            # same arithmetic as the sorted path (f_j vs f_i - margin), so both agree at ties
            fj, vi = f[self.leaf_lo], f[self.leaf_hi] - margin
            v = fj >= vi if inclusive else fj > vi
            c += np.bincount(self.leaf_hi, weights=v, minlength=n)
            c -= np.bincount(self.leaf_lo, weights=v, minlength=n)
            nv += int(np.count_nonzero(v))
        if not self.levels:
            return c, nv
        # merge u = f and v = f - margin into one order; on ties u goes first (strict count:
        # "u after v" means u > v) or last (inclusive count: u >= v)
        srt = np.argsort(f)
        us = f[srt]
        vs = us - margin
        k = np.arange(n)
        side_u, side_v = ("right", "left") if inclusive else ("left", "right")
        order = np.empty(2 * n, dtype=np.int64)
        order[k + np.searchsorted(vs, us, side_u)] = srt
        order[k + np.searchsorted(us, vs, side_v)] = srt + n
        steps = np.arange(1, n + 1)
        for sel, bk_el, base, left_el, nv_const in self.levels:
            els = order[sel[order]] % n  # this level's entries, in merged order
            o = els[np.argsort(bk_el[els], kind="stable")]  # then by block (radix sort)
            ls = left_el[o]
            cl = np.cumsum(ls)
            # a right counts the lefts after it in its block, a left the rights before it
            c[o] += base[o] + np.where(ls, cl - steps[: o.size], -cl)
            nv += nv_const - int(cl[~ls].sum())
        return c, nv


def hinge_oracle(index: PairIndex, f: np.ndarray) -> tuple[float, np.ndarray]:
    """Sum over pairs of ``max(0, 1 - (f_i - f_j))`` and ``c`` with gradient ``-c`` in f.

    The violated pairs give ``c`` (see :meth:`PairIndex.count`), and the loss is
    ``nv - c @ f`` for ``nv`` violated pairs.
    """
    c, nv = index.count(f, 1.0)
    return float(nv - c @ f), c


def count_misordered(index: PairIndex, f: np.ndarray) -> int:
    """Number of pairs with ``f_i <= f_j`` (not strictly in the order of ``y``)."""
    return index.count(f, 0.0, inclusive=True)[1]
