"""What the experiments share: value checks, the agent configs they store, table rows."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.experiments.store import RunRecord

FRICTION_RANGE = (0.0, 0.05)  # the suite's mountain car accepts this range


def check_values(
    name: str,
    values: Sequence,
    kind: type,
    low: float | None = None,
    high: float | None = None,
    positive: bool = False,
) -> tuple:
    """``values`` as a tuple of ``kind``, each in [low, high] (> 0 if ``positive``), non-empty
    and without repeats; a ValueError names the valid values otherwise."""
    values = tuple(values) if isinstance(values, (list, tuple, np.ndarray)) else (values,)
    if positive:
        span = " > 0"
    elif high is not None:
        span = f" in [{low}, {high}]"
    else:
        span = f" >= {low}" if low is not None else ""
    valid = f"valid: one or more distinct {'integers' if kind is int else 'numbers'}{span}"
    if not values:
        raise ValueError(f"{name} is empty; {valid}.")
    checked = []
    for value in values:
        ok = isinstance(value, (int, float, np.number)) and not isinstance(value, bool)
        if kind is int:
            ok = ok and float(value) == int(value)
        if ok:
            value = kind(value)
            ok = math.isfinite(value) and (low is None or value >= low)
            ok = ok and (high is None or value <= high) and (not positive or value > 0)
        if not ok:
            raise ValueError(f"{name} holds {value!r}; {valid}.")
        checked.append(value)
    if len(set(checked)) != len(checked):
        raise ValueError(f"{name} repeats a value: {list(checked)}; {valid}.")
    return tuple(checked)


def run_seeds(runs: Any) -> list[int]:
    """The seeds 0 .. runs - 1 of an experiment with ``runs`` runs per grid cell."""
    return list(range(check_values("runs", runs, int, low=1)[0]))


def aipol_config(domain: str, **overrides: Any) -> dict[str, Any]:
    """The stored form of a domain's agent config: every field, so defaults enter the hash."""
    return AIPoLConfig.for_domain(domain, **overrides).to_flat()


def group_records(records: Sequence[RunRecord], key: Callable[[dict], tuple]):
    """(key, records) groups in first-seen order (the grid's order)."""
    groups: dict[tuple, list[RunRecord]] = {}
    for record in records:
        groups.setdefault(key(record.config), []).append(record)
    return list(groups.items())


def finished_results(group: Sequence[RunRecord]) -> list[dict[str, Any]]:
    """The results of the finished runs of a group (failed runs carry no result)."""
    return [record.result for record in group if record.status == "finished"]


def outcome_counts(
    group: Sequence[RunRecord], success: Callable[[dict], bool] | None = None
) -> dict[str, int]:
    """The ``runs``, ``failed_runs`` and ``successes`` columns of a group's table row.

    ``success`` decides a finished run's success (default: its ``success`` field).
    """
    done = finished_results(group)
    success = success or (lambda result: bool(result["success"]))
    return {
        "runs": len(done),
        "failed_runs": len(group) - len(done),
        "successes": sum(bool(success(result)) for result in done),
    }


def statistic(function: Callable, values: np.ndarray) -> float | None:
    """``function(values)`` as a float, None for no values."""
    return float(function(values)) if len(values) else None
