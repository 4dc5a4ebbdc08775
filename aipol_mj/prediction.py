"""What a transition model predicts: the MuJoCo one (``aipol_mj.model``) and the reference
models given by equations (``aipol_mj.reference``) alike, so that neither depends on the other.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Prediction(NamedTuple):
    """What each branch of a transition model's ``predict`` call reaches, step by step.

    Attributes:
      observations: (B, H, obs_dim) flat observations after each control step.
      goal_reached: (B, H) whether the branch has reached the task's goal by that step.
      failed: (B, H) whether the branch has failed (e.g. the bicycle fell) by that step.
    """

    observations: np.ndarray
    goal_reached: np.ndarray
    failed: np.ndarray

    @property
    def terminated(self) -> np.ndarray:
        """(B, H) whether the episode would have ended by that step."""
        return self.goal_reached | self.failed
