"""The planner protocol: what a planner of pi_U is built from and what it answers.

A planner is built once per bound env from a `PlanningProblem` (U, the transition model, the
task's actions, the fixed noise draws, its own parameters) and is then called with a
``TransitionModel.get_state()`` vector for the index of the action to take. Its
`PlannerEntry` in ``aipol_mj.aipol.planners.PLANNERS`` names the ``AIPoLConfig`` fields it
reads, declares its own ``planner_options`` (a constraint each, `aipol_mj.params`) and
the horizon its noise draws must cover. A planner module imports this one, never the
registry, the config or the agent.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np

from aipol_mj import params
from aipol_mj.aipol.features import StateFeatures
from aipol_mj.model import TransitionModel
from aipol_mj.ranking.protocol import Scorer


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
      region: Flat observations (B, obs_dim) -> (B,) bool: states to reach (a near-goal
        agent's, `aipol_mj.aipol.near_goal`), which a planner that can may rank above U and
        below the goal; None: none.
    """

    model: TransitionModel
    value: Scorer
    features: StateFeatures
    actions: np.ndarray
    neutral: int | None
    noise: np.ndarray | None
    params: Mapping[str, Any]
    region: Callable[[np.ndarray], np.ndarray] | None = None


@dataclasses.dataclass(frozen=True)
class PlannerEntry:
    """One registered planner.

    Attributes:
      build: `PlanningProblem` -> `Planner`.
      horizon: The planner's parameters -> control steps its noise draws must cover.
      fields: The ``AIPoLConfig`` fields it reads.
      options: Its ``planner_options``: name -> (default, constraint).
      noise: Whether it reads the noise draws (Eq. 6); False: ``noise_samples`` is refused.
      check: Its parameters -> None, or a ValueError for a combination its options'
        constraints cannot see (checked by the config); None: no such check.
    """

    build: Callable[[PlanningProblem], Planner]
    horizon: Callable[[Mapping[str, Any]], int]
    fields: tuple[str, ...] = ()
    options: Mapping[str, tuple[Any, params.Constraint]] = dataclasses.field(
        default_factory=dict
    )
    noise: bool = True
    check: Callable[[Mapping[str, Any]], None] | None = None

    def parameters(self, config: Any) -> dict[str, Any]:
        """Its ``fields`` of ``config`` and its options (defaults filled in)."""
        values = {name: getattr(config, name) for name in self.fields}
        values.update({name: default for name, (default, _) in self.options.items()})
        values.update(config.planner_options)
        return values
