"""The rankers AIPoL can fit U and Q with, by name (``AIPoLConfig.ranker``).

A new ranker is one class following `aipol_mj.ranking.protocol.Ranker` and one entry here
(or a `register_ranker` call); agent files save and restore it by that name.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from aipol_mj.ranking.protocol import Ranker
from aipol_mj.ranking.rank_svm import RankSVM

#: Ranker name -> class.
RANKERS: dict[str, type] = {"rank_svm": RankSVM}


def register_ranker(name: str, cls: type) -> None:
    """Adds ``cls`` (a `Ranker` class) under ``name``."""
    missing = [m for m in ("fit", "fit_pairs", "get_params", "fitted_state",
                           "check_fitted_state", "scorer") if not callable(getattr(cls, m, None))]
    if missing:
        raise ValueError(f"{cls.__name__} lacks {', '.join(missing)} of the Ranker protocol "
                         "(aipol_mj.ranking.protocol.Ranker).")
    RANKERS[name] = cls


def ranker_class(name: Any) -> type:
    """The class registered as ``name``, or a ValueError naming the registered ones."""
    if not isinstance(name, str) or name not in RANKERS:
        raise ValueError(f"Unknown ranker {name!r}; valid: {', '.join(map(repr, RANKERS))}.")
    return RANKERS[name]


def ranker_name(ranker: Ranker) -> str:
    """The registered name of ``ranker``'s class."""
    for name, cls in RANKERS.items():
        if type(ranker) is cls:
            return name
    raise ValueError(f"{type(ranker).__name__} is not a registered ranker; register_ranker it.")


def restore_ranker(name: Any, params: Mapping[str, Any], state: Mapping[str, Any]) -> Ranker:
    """A fitted ranker from its saved parameters and state; a ValueError naming what is wrong."""
    cls = ranker_class(name)
    valid = tuple(cls().get_params())
    unknown = sorted(map(repr, set(params) - set(valid)))
    if unknown:
        raise ValueError(f"names unknown parameters {', '.join(unknown)}; valid: "
                         f"{', '.join(map(repr, valid))}")
    ranker = cls(**params)
    for attribute, value in state.items():
        # Only fitted attributes (trailing underscore), never methods or private state.
        if not attribute.endswith("_") or attribute.startswith("_") or hasattr(cls, attribute):
            raise ValueError(f"sets {attribute!r}, not a fitted attribute of {cls.__name__}")
        setattr(ranker, attribute, value)
    ranker.check_fitted_state()
    return ranker
