"""Tile coding: a sparse binary code of a box-bounded continuous state (Sutton 1996).

Each of ``n_tilings`` tilings cuts the box into ``tiles`` intervals per dimension; tiling ``i`` is
shifted by ``i / n_tilings`` of a tile along the displacement vector (1, 3, 5, ...), the
asymmetric offsets that Sutton & Barto (2018, Sec. 9.5.4) recommend over uniform diagonal ones.
A shifted tiling needs one more tile per dimension to cover the box, so a tiling holds
``(tiles + 1) ** dim`` tiles, and a state activates exactly one tile in every tiling.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence

import numpy as np


class TileCoder:
    """Maps states in a box to the indices of their active tiles, one per tiling.

    Args:
      low, high: Bounds of the box, one entry per state dimension (states outside are clipped).
      tiles: Intervals per dimension in one tiling (an int, or one per dimension).
      n_tilings: Number of offset tilings.
    """

    def __init__(
        self,
        low: Sequence[float],
        high: Sequence[float],
        tiles: int | Sequence[int] = 9,
        n_tilings: int = 10,
    ) -> None:
        self.low = np.asarray(low, dtype=float).ravel()
        self.high = np.asarray(high, dtype=float).ravel()
        if self.low.shape != self.high.shape or self.low.size == 0:
            raise ValueError(
                f"low and high must be non-empty and of one shape, got {self.low.shape} "
                f"and {self.high.shape}."
            )
        if not (np.all(np.isfinite(self.low)) and np.all(np.isfinite(self.high))):
            raise ValueError("low and high must be finite.")
        if np.any(self.high <= self.low):
            raise ValueError(f"high must exceed low in every dimension, got {low} and {high}.")
        dim = self.low.size
        given = np.asarray(tiles)
        # Integers only: 2.5 tiles or True tilings would be truncated to something not asked.
        if given.dtype.kind not in "iu" or given.ndim > 1 or np.any(given < 1) or (
            given.ndim == 1 and given.size not in (1, dim)
        ):
            raise ValueError(f"tiles must be an integer >= 1, or one per dimension ({dim}), "
                             f"got {tiles!r}.")
        self.tiles = np.broadcast_to(given.astype(int), (dim,)).copy()
        if isinstance(n_tilings, (bool, np.bool_)) or not isinstance(
            n_tilings, numbers.Integral
        ) or n_tilings < 1:
            raise ValueError(f"n_tilings must be an integer >= 1, got {n_tilings!r}.")
        self.n_tilings = int(n_tilings)
        displacement = 2 * np.arange(dim) + 1
        # (n_tilings, dim) offsets in tile widths, in [0, 1): tiling i moves by i/n along it.
        self.offsets = np.mod(np.outer(np.arange(self.n_tilings), displacement) / self.n_tilings, 1)
        self._grid = self.tiles + 1
        self.tiles_per_tiling = int(np.prod(self._grid))
        # Row-major strides of a tiling's grid, and each tiling's first index.
        self._strides = np.cumprod(np.concatenate([self._grid[1:], [1]])[::-1])[::-1]
        self._bases = np.arange(self.n_tilings) * self.tiles_per_tiling

    @property
    def dim(self) -> int:
        return self.low.size

    @property
    def n_features(self) -> int:
        """Total number of tiles, the length of the binary feature vector."""
        return self.n_tilings * self.tiles_per_tiling

    def active_tiles(self, states: np.ndarray) -> np.ndarray:
        """Returns the active tile of every tiling, shape (..., n_tilings), for states (..., dim).

        Indices run over ``range(n_features)``; tiling ``i`` owns
        ``[i * tiles_per_tiling, (i + 1) * tiles_per_tiling)``.
        """
        states = np.asarray(states, dtype=float)
        if states.shape[-1:] != (self.dim,):
            raise ValueError(f"states must end in dimension {self.dim}, got shape {states.shape}.")
        # Position in tile widths, in [0, tiles]; each tiling shifts it by its offset.
        scaled = (np.clip(states, self.low, self.high) - self.low) / (self.high - self.low)
        scaled = scaled * self.tiles
        coords = np.floor(scaled[..., None, :] + self.offsets).astype(np.intp)
        return coords @ self._strides + self._bases
