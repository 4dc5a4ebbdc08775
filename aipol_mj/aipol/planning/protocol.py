"""The planner protocol: what a planner of pi_U is built from and what it answers.

A planner is built once per bound env from a `PlanningProblem` (U, the transition model, the
task's actions, the fixed noise draws, its own options) and is then called with a
``TransitionModel.get_state()`` vector for the index of the action to take. Its
`PlannerEntry` in ``aipol_mj.aipol.planning.registry.PLANNERS`` names its options class (a
`aipol_mj.aipol.planning.options.PlannerOptions`: the one spelling of its names, defaults
and constraints). A planner module imports this one and its options, never the registry,
the config or the agent.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from aipol_mj.aipol.planning.options import PlannerOptions

if TYPE_CHECKING:
    from aipol_mj.aipol.value.features import StateFeatures
    from aipol_mj.model import TransitionModel
    from aipol_mj.ranking.protocol import Scorer


@runtime_checkable
class Planner(Protocol):
    """pi_U: a ``TransitionModel.get_state()`` vector -> the index of a row of the actions."""

    def __call__(self, state: np.ndarray) -> int: ...


@runtime_checkable
class ResettablePlanner(Planner, Protocol):
    """A planner that keeps a plan between calls: ``reset`` forgets it (at a hand-over of
    `aipol_mj.aipol.planning.near_goal`, say)."""

    def reset(self) -> None: ...


@runtime_checkable
class TaskModel(Protocol):
    """A transition model that names its task (`TransitionModel`, the reference bicycle's):
    the planner reads the neutral action from its actions."""

    task: Any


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
      options: The planner's options (its `PlannerEntry`'s ``options`` class).
      region: Flat observations (B, obs_dim) -> (B,) bool: states to reach (a near-goal
        agent's, `aipol_mj.aipol.planning.near_goal`), which a planner that can may rank
        above U and below the goal; None: none.
    """

    model: TransitionModel
    value: Scorer
    features: StateFeatures
    actions: np.ndarray
    neutral: int | None
    noise: np.ndarray | None
    options: PlannerOptions
    region: Callable[[np.ndarray], np.ndarray] | None = None


@dataclasses.dataclass(frozen=True)
class PlannerEntry:
    """One registered planner.

    Attributes:
      build: `PlanningProblem` -> `Planner` (may import the physics when called).
      options: Its options class, a `PlannerOptions` dataclass.
    """

    build: Callable[[PlanningProblem], Planner]
    options: type[PlannerOptions] = PlannerOptions
