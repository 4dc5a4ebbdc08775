"""The pseudo-value U (Alg. 1, Eq. 4): one ranker per ``n_cds`` CDs (``u.ensemble`` of
them), the scorer U is read through (their mean, after the feature map), and the
known-region floor (``u.unknown``)."""

from __future__ import annotations

import numpy as np

from aipol_mj.aipol.cd.counterdemo import cd_ranks, check_spread
from aipol_mj.aipol.value.feature_maps import MappedScorer, feature_map, ranker_kernel
from aipol_mj.aipol.value.features import StateFeatures
from aipol_mj.aipol.value.known_region import KnownRegionScorer
from aipol_mj.aipol.value.options import QOptions, UOptions
from aipol_mj.ranking import MeanScorer, Ranker, Scorer, ranker_class


def make_ranker(options: UOptions | QOptions, seed: int) -> Ranker:
    """An unfitted ranker of ``options`` (U's or Q's): its ranker, C, gamma and kernel."""
    ranker = options.ranker
    return ranker_class(ranker.name)(
        C=ranker.C, gamma=ranker.gamma, kernel=ranker_kernel(options.features),
        random_state=seed,
    )


def mapped(options: UOptions | QOptions, rows: np.ndarray) -> np.ndarray:
    """``rows`` through the feature map of ``options``."""
    mapping = feature_map(options.features, rows.shape[1])
    return rows if mapping is None else mapping(rows)


def fit_u(members: list[list[np.ndarray]], features: StateFeatures, ranking: str,
          options: UOptions, seed: int) -> tuple[list[Ranker], np.ndarray | None]:
    """(the rankers, their scales or None) of U, one ranker per member's CDs ranked by
    Eq. 3 (``ranking``); the first keeps the seed of the one ranker of ``ensemble=1``."""
    seeds = [seed] + [int(s) for s in np.random.SeedSequence(seed).generate_state(
        len(members) - 1)]
    rankers, scales = [], []
    for demonstrations, each in zip(members, seeds, strict=True):
        check_spread(demonstrations, features)
        ranks, groups = cd_ranks(demonstrations, ranking)
        rows = mapped(options, features(np.concatenate(demonstrations)))
        ranker = make_ranker(options, each).fit(rows, ranks, groups)
        rankers.append(ranker)
        if len(members) > 1:  # one ranker's scores need no common unit
            scales.append(float(np.std(ranker.scorer()(rows))) or 1.0)
    return rankers, (np.array(scales) if scales else None)


def u_value(options: UOptions, dim: int, rankers: list[Ranker],
            scales: np.ndarray | None) -> Scorer:
    """U on feature rows: the fitted ranker's scorer after the feature map; with several
    rankers their mean, each in units of its scores' spread on its own CD states."""
    mapping = feature_map(options.features, dim)
    if len(rankers) > 1:
        scorer = MeanScorer([ranker.scorer() for ranker in rankers], scales)
    else:
        scorer = rankers[0].scorer()
    return scorer if mapping is None else MappedScorer(mapping, scorer)


def known_region(value: Scorer, options: UOptions, known_rows: np.ndarray) -> Scorer:
    """``value`` floored far from the CD feature rows ``known_rows`` (``unknown`` > 0), or
    ``value`` itself."""
    if not options.unknown:
        return value
    return KnownRegionScorer(value, known_rows, options.unknown)
