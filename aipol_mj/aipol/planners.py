"""The planners of pi_U, by name (``AIPoLConfig.planner``).

A new planner is one class following `aipol_mj.aipol.planning.Planner`, built from a
`PlanningProblem`, and one `PlannerEntry` here. The config refuses the fields and options of
every planner but the one it names (``AIPoLConfig``'s cross-field check).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from aipol_mj import params
from aipol_mj.aipol.features import StateFeatures
from aipol_mj.aipol.planning import Planner, PlannerEntry, PlanningProblem
from aipol_mj.aipol.policies import ValueGreedyPolicy, branch_horizon
from aipol_mj.aipol.sampling import METHODS, SamplingPolicy
from aipol_mj.model import TransitionModel
from aipol_mj.ranking.protocol import Scorer
from aipol_mj.suite.environment import neutral_action

__all__ = ["PLANNERS", "Planner", "PlannerEntry", "PlanningProblem", "branch_batch",
           "build_planner", "noise_horizon", "planner_entry"]


def _greedy(problem: PlanningProblem) -> ValueGreedyPolicy:
    p = problem.params
    return ValueGreedyPolicy(
        problem.model, problem.value, problem.features, p["lookahead"], problem.noise,
        # A tail needs the neutral action: neutral_action names the problem if there is none.
        hold=p["hold"], tail=p["tail"],
        tail_action=neutral_action(problem.actions) if p["tail"] else None,
        tail_top=p["tail_top"], neutral=problem.neutral,
    )


def _check_sampling(p: Mapping[str, Any]) -> None:
    horizon = p["segments"] * p["segment_steps"]
    if p["replan"] > horizon:
        raise ValueError(f"planner_options replan must lie in [1, segments * segment_steps = "
                         f"{horizon}], got {p['replan']!r}.")
    if p["method"] != "cem" and p["iterations"] != 1:
        raise ValueError(f"planner_options iterations={p['iterations']!r} with method="
                         f"{p['method']!r} (only 'cem' runs several batches per replan; leave "
                         "iterations at 1).")


def _greedy_batch(p: Mapping[str, Any], n_actions: int) -> tuple[int, int, str]:
    steps = branch_horizon(p["lookahead"], p["hold"], p["tail"])
    if p["tail_top"] and p["tail"] and p["lookahead"] > 1:
        steps += branch_horizon(p["lookahead"], p["hold"])  # the branches without the tail
    shown = ", ".join(f"{name}={p[name]!r}" for name in ("lookahead", "hold", "tail"))
    return n_actions ** p["lookahead"], steps, shown


def _sampling_batch(p: Mapping[str, Any], n_actions: int) -> tuple[int, int, str]:
    names = ("sequences", "mutations", "segments", "segment_steps")
    shown = ", ".join(f"{name}={p[name]!r}" for name in names)
    return 1 + p["mutations"] + p["sequences"], p["segments"] * p["segment_steps"], (
        f"planner_options {shown}"
    )


#: Planner name -> its parameters and the task's action count -> (branches, control steps
#: each, the fields that scale them) of its largest batched rollout, for the config's memory
#: estimate (a planner not listed: one branch per action over its horizon).
_BATCHES: dict[str, Callable[[Mapping[str, Any], int], tuple[int, int, str]]] = {
    "greedy": _greedy_batch,
    "sampling": _sampling_batch,
}


#: Planner name -> entry (``AIPoLConfig.planner``).
PLANNERS: dict[str, PlannerEntry] = {
    "greedy": PlannerEntry(
        _greedy,
        horizon=lambda p: branch_horizon(p["lookahead"], p["hold"], p["tail"]),
        fields=("lookahead", "hold", "tail", "tail_top"),
    ),
    "sampling": PlannerEntry(
        SamplingPolicy.from_problem,
        horizon=lambda p: p["segments"] * p["segment_steps"],
        options={
            "method": ("sampling", params.Options(METHODS)),
            "sequences": (48, params.Integer(1)),
            "segments": (8, params.Integer(1)),
            "segment_steps": (6, params.Integer(1)),
            "replan": (6, params.Integer(1)),
            "mutations": (16, params.Integer(0)),
            "iterations": (1, params.Integer(1)),
            "along": (0.0, params.Real(0.0, closed=True)),
            "to_region": (False, params.Flag()),
            "seed": (0, params.Integer(0)),
        },
        noise=False,  # it plans on the noise-free model
        check=_check_sampling,
    ),
}


def noise_horizon(config: Any) -> int:
    """Control steps the noise draws of ``config``'s planner must cover."""
    entry = planner_entry(config.planner)
    return entry.horizon(entry.parameters(config))


def branch_batch(config: Any, n_actions: int) -> tuple[int, int, str]:
    """(branches, control steps each, the fields that scale them, with their values) of the
    largest batched rollout of ``config``'s planner on a task of ``n_actions`` actions, noise
    draws aside (each multiplies the branches)."""
    entry = planner_entry(config.planner)
    p = entry.parameters(config)
    batch = _BATCHES.get(config.planner)
    if batch is None:
        return n_actions, entry.horizon(p), f"planner={config.planner!r}"
    return batch(p, n_actions)


def build_planner(
    config: Any,
    model: TransitionModel,
    value: Scorer,
    features: StateFeatures,
    actions: np.ndarray,
    noise: np.ndarray | None,
    region: Callable[[np.ndarray], np.ndarray] | None = None,
) -> Planner:
    """``config.planner`` (an ``AIPoLConfig``'s) built on this problem (``region``: see
    `PlanningProblem`)."""
    try:
        neutral = neutral_action(actions)
    except ValueError:  # no all-zero action: a planner that needs one says so
        neutral = None
    entry = planner_entry(config.planner)
    return entry.build(PlanningProblem(
        model, value, features, actions, neutral, noise, entry.parameters(config), region
    ))


def planner_entry(name: Any) -> PlannerEntry:
    """The entry registered as ``name``, or a ValueError naming the registered ones."""
    if not isinstance(name, str) or name not in PLANNERS:
        raise ValueError(f"Unknown planner {name!r}; valid: {', '.join(map(repr, PLANNERS))}.")
    return PLANNERS[name]
