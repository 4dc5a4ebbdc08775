"""The planner protocol and registry: how pi_U turns U and the known model into an action.

A planner is built once per bound env from a `PlanningProblem` (U, the transition model, the
task's actions, the fixed noise draws, its own parameters) and is then called with a
``TransitionModel.get_state()`` vector for the index of the action to take. A new planner
is one class and one `PLANNERS` entry: the entry names the ``AIPoLConfig`` fields it reads
(``fields``), declares its own ``planner_options`` with a constraint each (``options``,
`aipol_mj.aipol.params`), and gives the horizon its noise draws must cover. The config
refuses the fields and options of every other planner (``AIPoLConfig``'s cross-field check).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np

from aipol_mj.aipol import params
from aipol_mj.aipol.features import StateFeatures
from aipol_mj.aipol.policies import ValueGreedyPolicy, branch_horizon
from aipol_mj.model import TransitionModel
from aipol_mj.ranking.protocol import Scorer
from aipol_mj.suite.environment import neutral_action


@runtime_checkable
class Planner(Protocol):
    """pi_U: a ``TransitionModel.get_state()`` vector -> the index of a row of the actions."""

    def __call__(self, state: np.ndarray) -> int: ...


@dataclasses.dataclass(frozen=True)
class PlanningProblem:
    """What a planner is built from.

    Attributes:
      model: The bound env's transition model (``predict`` and ``branches``: batched
        rollouts of action-index sequences, with ``final_only`` the last step of each).
      value: U on feature rows (B, dim) -> (B,).
      features: Flat observations -> the feature rows U reads.
      actions: (n_actions, action_dim) the task's action set.
      neutral: Index of its all-zero row (the neutral action), or None.
      noise: Eq. 6's fixed draws of the task noise (k, horizon, noise_dim), or None.
      params: The planner's parameters: its ``fields`` of the config and its options.
    """

    model: TransitionModel
    value: Scorer
    features: StateFeatures
    actions: np.ndarray
    neutral: int | None
    noise: np.ndarray | None
    params: Mapping[str, Any]


@dataclasses.dataclass(frozen=True)
class PlannerEntry:
    """One registered planner.

    Attributes:
      build: `PlanningProblem` -> `Planner`.
      horizon: The planner's parameters -> control steps its noise draws must cover.
      fields: The ``AIPoLConfig`` fields it reads.
      options: Its ``planner_options``: name -> (default, constraint).
    """

    build: Callable[[PlanningProblem], Planner]
    horizon: Callable[[Mapping[str, Any]], int]
    fields: tuple[str, ...] = ()
    options: Mapping[str, tuple[Any, params.Constraint]] = dataclasses.field(
        default_factory=dict
    )

    def parameters(self, config: Any) -> dict[str, Any]:
        """Its ``fields`` of ``config`` and its options (defaults filled in)."""
        values = {name: getattr(config, name) for name in self.fields}
        values.update({name: default for name, (default, _) in self.options.items()})
        values.update(config.planner_options)
        return values


def _greedy(problem: PlanningProblem) -> ValueGreedyPolicy:
    p = problem.params
    return ValueGreedyPolicy(
        problem.model, problem.value, problem.features, p["lookahead"], problem.noise,
        # A tail needs the neutral action: neutral_action names the problem if there is none.
        hold=p["hold"], tail=p["tail"],
        tail_action=neutral_action(problem.actions) if p["tail"] else None,
        tail_top=p["tail_top"],
    )


#: Planner name -> entry (``AIPoLConfig.planner``).
PLANNERS: dict[str, PlannerEntry] = {
    "greedy": PlannerEntry(
        _greedy,
        horizon=lambda p: branch_horizon(p["lookahead"], p["hold"], p["tail"]),
        fields=("lookahead", "hold", "tail", "tail_top"),
    ),
}


def noise_horizon(config: Any) -> int:
    """Control steps the noise draws of ``config``'s planner must cover."""
    entry = planner_entry(config.planner)
    return entry.horizon(entry.parameters(config))


def build_planner(
    config: Any,
    model: TransitionModel,
    value: Scorer,
    features: StateFeatures,
    actions: np.ndarray,
    noise: np.ndarray | None,
) -> Planner:
    """``config.planner`` (an ``AIPoLConfig``'s) built on this problem."""
    try:
        neutral = neutral_action(actions)
    except ValueError:  # no all-zero action: a planner that needs one says so
        neutral = None
    entry = planner_entry(config.planner)
    return entry.build(PlanningProblem(
        model, value, features, actions, neutral, noise, entry.parameters(config)
    ))


def planner_entry(name: Any) -> PlannerEntry:
    """The entry registered as ``name``, or a ValueError naming the registered ones."""
    if not isinstance(name, str) or name not in PLANNERS:
        raise ValueError(f"Unknown planner {name!r}; valid: {', '.join(map(repr, PLANNERS))}.")
    return PLANNERS[name]
