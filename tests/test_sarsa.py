"""SARSA(lambda) baseline and its tile coding."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aipol_mj import suite
from aipol_mj.baselines.sarsa import SarsaConfig, SarsaLambda
from aipol_mj.baselines.tile_coding import TileCoder


def _mountain_car(seed: int, friction: float = 0.01):
    return suite.load("mountain_car", "climb", task_kwargs={"friction": friction, "random": seed})


@pytest.fixture(scope="module")
def learned() -> SarsaLambda:
    """The paper's SARSA after its 100 learning episodes at friction 0.01."""
    return SarsaLambda(seed=0).fit(_mountain_car(seed=0))


def test_sarsa_learns_mountain_car(learned):
    steps = learned.steps_per_episode_
    assert len(steps) == 100
    first, last = steps[:10], steps[-10:]
    print(
        f"\nSARSA(lambda) on mountain car, friction 0.01: median steps per episode "
        f"{np.median(first):.0f} in episodes 1-10, {np.median(last):.0f} in episodes 91-100 "
        f"(goal reached in {learned.reached_goal_[-10:].sum()}/10 of the last)"
    )
    # Exploration by optimism: the first episodes run out the 1,000-step limit.
    assert np.median(first) >= 900
    assert np.median(last) < 0.4 * np.median(first)
    assert learned.reached_goal_[-10:].sum() >= 8


def test_learned_value_estimates_steps_to_goal(learned):
    # Reward -1 per step and no discount: -V(s) estimates the steps left; at the valley's bottom
    # at rest, a good policy needs about 200 steps, and V must be far below that at the goal's edge.
    bottom, near_goal = np.array([-0.5, 0.0]), np.array([0.45, 1.2])
    assert -1000 < learned.state_value(bottom) < -50
    assert learned.state_value(near_goal) > learned.state_value(bottom)


def test_same_seed_same_learning():
    config = SarsaConfig(episodes=3)
    first = SarsaLambda(config, seed=3).fit(_mountain_car(seed=3))
    second = SarsaLambda(config, seed=3).fit(_mountain_car(seed=3))
    np.testing.assert_array_equal(first.steps_per_episode_, second.steps_per_episode_)
    np.testing.assert_array_equal(first.weights_, second.weights_)


def test_q_values_vectorised_and_policy(learned):
    positions, velocities = np.meshgrid(np.linspace(-1.2, 0.6, 7), np.linspace(-3.5, 3.5, 5))
    grid = np.stack([positions, velocities], axis=-1)
    q = learned.q_values(grid)
    assert q.shape == (5, 7, 3)
    one = learned.q_values(grid[2, 3])
    np.testing.assert_allclose(one, q[2, 3])
    np.testing.assert_array_equal(learned.greedy_actions(grid), q.argmax(axis=-1))
    assert learned.act({"position": np.array([-0.5]), "velocity": np.array([0.0])}) in (0, 1, 2)


def test_save_load_round_trip(learned, tmp_path):
    path = tmp_path / "sarsa.npz"
    learned.save(path)
    loaded = SarsaLambda.load(path)
    states = np.random.default_rng(0).uniform([-1.2, -3.5], [0.6, 3.5], size=(50, 2))
    np.testing.assert_array_equal(loaded.q_values(states), learned.q_values(states))
    np.testing.assert_array_equal(loaded.steps_per_episode_, learned.steps_per_episode_)
    assert loaded.config == learned.config


def test_unfitted_and_bad_config():
    with pytest.raises(RuntimeError, match="fit"):
        SarsaLambda().q_values(np.zeros(2))
    with pytest.raises(ValueError, match="trace_decay"):
        SarsaConfig(trace_decay=1.5)
    with pytest.raises(ValueError, match="step_size"):
        dataclasses.replace(SarsaConfig(), step_size=0.0)


def _reference_tile(coder: TileCoder, state: np.ndarray, tiling: int) -> int:
    """One tiling's active tile, computed dimension by dimension."""
    index = 0
    for d in range(coder.dim):
        width = (coder.high[d] - coder.low[d]) / coder.tiles[d]
        shifted = (min(max(state[d], coder.low[d]), coder.high[d]) - coder.low[d]) / width
        coordinate = int(np.floor(shifted + coder.offsets[tiling, d]))
        index = index * (coder.tiles[d] + 1) + coordinate
    return tiling * coder.tiles_per_tiling + index


def test_tile_coder_matches_reference_and_partitions():
    coder = TileCoder([-1.2, -3.5], [0.6, 3.5], tiles=9, n_tilings=10)
    assert coder.n_features == 10 * 10 * 10
    rng = np.random.default_rng(1)
    states = rng.uniform([-1.5, -4.0], [0.9, 4.0], size=(200, 2))  # some outside the box
    tiles = coder.active_tiles(states)
    assert tiles.shape == (200, 10)
    for state, row in zip(states[:40], tiles[:40], strict=True):
        assert list(row) == [_reference_tile(coder, state, i) for i in range(10)]
    # Tiling i's tile lies in its own block of indices.
    blocks = tiles // coder.tiles_per_tiling
    np.testing.assert_array_equal(blocks, np.broadcast_to(np.arange(10), blocks.shape))
    # Tilings differ: nearby states share most, not all, tiles; far states share none.
    near = coder.active_tiles(np.array([[0.0, 0.0], [0.05, 0.1]]))
    assert 0 < np.sum(near[0] == near[1]) < 10
    far = coder.active_tiles(np.array([[-1.0, -3.0], [0.5, 3.0]]))
    assert np.sum(far[0] == far[1]) == 0


def test_tile_coder_rejects_bad_bounds():
    with pytest.raises(ValueError, match="high must exceed low"):
        TileCoder([0.0, 1.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="dimension 2"):
        TileCoder([0.0, 0.0], [1.0, 1.0]).active_tiles(np.zeros(3))
