"""The state features of the Gaussian kernel of U and Q (paper Sec. 3.1)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from aipol_mj.aipol.value.options import FEATURE_UNITS
from aipol_mj.suite import protocol


class StateFeatures:
    """Observation vectors to the features of the Gaussian kernel of U and Q.

    The kernel exp(-gamma ||x - x'||^2) is isotropic, so the units of the features decide what
    a gamma means. Two choices (``AIPoLConfig.feature_units``):

    - ``'scaled'`` (this package's default): angles enter as (cos, sin), so that -pi and pi
      are the same point and no wrap-around jump appears (the task's ``feature_columns`` picks
      them and leaves the raw angle out); and each coordinate is scaled to [0, 1] by the
      task's state bounds (``observation_bounds``), so that no coordinate dominates by its
      units (a velocity in rad/s next to an angle in rad) and one gamma serves every
      coordinate. Gamma is then relative to a unit box, and the feature space's diameter is
      sqrt(dim).
    - ``'paper'``: the state as the paper writes it, in its physical units and unscaled: each
      (cos, sin) pair the task names in ``ANGLE_KEYS`` becomes its angle atan2(sin, cos) in
      rad, in [-pi, pi] (the pendulum's theta, 0 upright, wrapping at the bottom), and every
      other feature column stays as observed (rad/s, rad). Gamma is then in rad^-2, as Table 1
      and Fig. 4 print it, and the diameter is that of the task's bounds in those units.

    Args:
      columns: Indices of the flat observation entries used as they are.
      low, high: Bounds of the features (the angles first, then ``columns``); high > low.
      angles: (k, 2) indices of (cos, sin) pairs of the flat observation, each read as one
        angle in rad (the first k features); none by default.
      scaled: Scale every feature to [0, 1] by its bounds; False keeps the physical units.
    """

    def __init__(
        self,
        columns: np.ndarray,
        low: np.ndarray,
        high: np.ndarray,
        angles: np.ndarray | None = None,
        scaled: bool = True,
    ) -> None:
        self.columns = np.asarray(columns, dtype=np.intp)
        self.angles = np.asarray(angles if angles is not None else np.empty((0, 2)), np.intp)
        self.low = np.asarray(low, dtype=float)
        self.high = np.asarray(high, dtype=float)
        self.scaled = bool(scaled)
        if self.angles.ndim != 2 or self.angles.shape[1] != 2:
            raise ValueError(f"angles must have shape (k, 2), got {self.angles.shape}.")
        n_features = len(self.angles) + len(self.columns)
        if not (
            self.columns.ndim == 1 and self.low.shape == self.high.shape == (n_features,)
        ):
            raise ValueError(
                "columns must be 1-D, and low and high hold one bound per feature "
                f"({n_features}: the angles, then the columns)."
            )
        if not np.all(self.high > self.low):
            raise ValueError(f"Feature bounds need high > low; got {self.low} and {self.high}.")
        self._scale = 1.0 / (self.high - self.low)
        # Consecutive columns read as a slice: a view, not a gather, on every decision.
        first = int(self.columns[0]) if len(self.columns) else 0
        consecutive = np.array_equal(self.columns, np.arange(first, first + len(self.columns)))
        self._select = slice(first, first + len(self.columns)) if consecutive else self.columns

    @classmethod
    def for_task(
        cls, task, observations: np.ndarray | None = None, units: str = "scaled"
    ) -> StateFeatures:
        """The features of a task: its ``feature_columns`` and ``observation_bounds``.

        A task without ``observation_bounds`` (or whose ``observation_bounds()`` is None) is
        scaled by the range of ``observations``. ``units`` is ``'scaled'`` or ``'paper'``
        (see the class docstring).
        """
        if units not in FEATURE_UNITS:
            raise ValueError(
                f"Unknown feature units {units!r}; valid: {', '.join(map(repr, FEATURE_UNITS))}."
            )
        bounds = protocol.observation_bounds(task)
        if bounds is not None:
            low, high = bounds
        elif observations is not None:
            low, high = np.min(observations, axis=0), np.max(observations, axis=0)
            high = np.where(high > low, high, low + 1.0)
        else:
            raise ValueError(
                f"Task {type(task).__name__} has no observation_bounds(); pass observations "
                "to scale by."
            )
        low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        columns = protocol.feature_columns(task, len(low))
        if units == "scaled":
            return cls(columns, low[columns], high[columns])
        angles = protocol.angle_columns(task)
        plain = np.array([c for c in columns if c not in angles], dtype=np.intp)
        n_angles = len(angles)
        return cls(
            plain,
            np.concatenate([np.full(n_angles, -np.pi), low[plain]]),
            np.concatenate([np.full(n_angles, np.pi), high[plain]]),
            angles,
            scaled=False,
        )

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The arrays that define this map (an agent file's ``feature_*``)."""
        return {"columns": self.columns, "low": self.low, "high": self.high,
                "angles": self.angles}

    @classmethod
    def from_arrays(
        cls, arrays: Mapping[str, np.ndarray], obs_dim: int, scaled: bool
    ) -> StateFeatures:
        """Inverse of `to_arrays` for flat observations of ``obs_dim`` entries; a ValueError
        naming the array that is missing, not integer indices in range, or not finite."""
        for name in ("columns", "low", "high"):
            if name not in arrays:
                raise ValueError(f"no 'feature_{name}' array")
        angles = arrays.get("angles", np.empty((0, 2), np.intp))
        for name, value in (("columns", arrays["columns"]), ("angles", angles)):
            value = np.asarray(value)
            if value.size and (value.dtype.kind not in "iu" or value.min() < 0
                               or value.max() >= obs_dim):
                raise ValueError(f"'feature_{name}' must be indices into the {obs_dim} "
                                 "observation entries")
        for name in ("low", "high"):
            value = np.asarray(arrays[name])
            if value.dtype.kind not in "biuf" or not np.isfinite(value).all():
                raise ValueError(f"'feature_{name}' must hold finite numbers")
        return cls(arrays["columns"], arrays["low"], arrays["high"], angles, scaled=scaled)

    @property
    def dim(self) -> int:
        return len(self.angles) + len(self.columns)

    @property
    def diameter(self) -> float:
        """Diameter of the feature box, the unit of Eq. 12's eta."""
        if self.scaled:
            return float(np.sqrt(self.dim))
        return float(np.linalg.norm(self.high - self.low))

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """Features (..., dim) of flat observations (..., obs_dim)."""
        plain = observations[..., self._select]
        if len(self.angles):
            theta = np.arctan2(observations[..., self.angles[:, 1]],
                               observations[..., self.angles[:, 0]])
            plain = np.concatenate([theta, plain], axis=-1)
        if not self.scaled:
            return plain
        return (plain - self.low) * self._scale
