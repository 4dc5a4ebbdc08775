"""A hand-over near the goal: a second AIPoL agent plans where its own U says the goal is near.

A swing-up's recipe (CDs in damped physics, U read at the end of long action sequences) gets
the pole up but holds it loosely; a balance recipe (random-controller CDs from the goal, a
quadratic U, a short look-ahead) holds it tightly but cannot swing it up. With
``AIPoLConfig.near_goal`` the agent fits the second recipe on the same task too, and
`NearGoalSwitch` lets its planner act where its U is at least the median U of its CDs' states
``near_goal_steps`` steps from the goal (states that its CDs show to be that close to the
goal), and the first agent's planner everywhere else.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from aipol_mj.aipol.cd.counterdemo import CounterDemonstration
from aipol_mj.aipol.planning.protocol import Planner, ResettablePlanner


def near_goal_threshold(
    value: Callable[[np.ndarray], np.ndarray],
    cds: Sequence[CounterDemonstration],
    steps: int,
) -> float:
    """The median over ``cds`` of ``value`` (flat observations -> U) at each CD's state
    ``steps`` steps from its start (its last state if it is shorter)."""
    if not cds:
        raise ValueError("the near-goal agent has no CDs to bound where it acts.")
    states = np.stack([cd.observations[min(steps, len(cd.observations) - 1)] for cd in cds])
    return float(np.median(value(states)))


def near_goal_region(
    value: Callable[[np.ndarray], np.ndarray], threshold: float
) -> Callable[[np.ndarray], np.ndarray]:
    """Flat observations (B, obs_dim) -> (B,) bool: ``value(observations) >= threshold``."""
    threshold = float(threshold)
    return lambda observations: value(observations) >= threshold


class NearGoalSwitch:
    """pi_U of two agents: ``near`` where ``region`` holds the observation, else ``far``.

    A planner that keeps a plan between calls (the sampling planner) is reset when it takes
    over from the other one, either way, since its plan is as old as the other's turn.

    Args:
      far: The agent's own planner (state -> action index).
      near: The near-goal agent's planner, on the same transition model's states.
      region: Flat observations (B, obs_dim) -> (B,) bool, where the near-goal agent acts
        (`near_goal_region`).
    """

    def __init__(
        self, far: Planner, near: Planner, region: Callable[[np.ndarray], np.ndarray]
    ) -> None:
        self.far, self.near, self.region = far, near, region
        self.near_acting = False

    def is_near(self, observation: np.ndarray) -> bool:
        """Whether the near-goal agent acts on this flat observation."""
        return bool(self.region(np.asarray(observation, dtype=float)[None])[0])

    def __call__(self, state: np.ndarray, observation: np.ndarray) -> int:
        near = self.is_near(observation)
        if near != self.near_acting:  # a hand-over: the planner taking over forgets its plan
            planner = self.near if near else self.far
            if isinstance(planner, ResettablePlanner):
                planner.reset()
        self.near_acting = near
        return int((self.near if near else self.far)(state))
