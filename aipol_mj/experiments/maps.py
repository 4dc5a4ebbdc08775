"""Fig. 3 of the paper: the mountain car's learned functions over the (position, velocity) plane.

A run at one friction fits model-based and model-free AIPoL (same seed, so the same CD and the
same U) and SARSA(lambda), then evaluates on a grid of states: U, SARSA's value max_a Q, and the
policy maps of pi_U (greedy through the known model from each grid state), pi_Q and SARSA; it
keeps the CD and one model-free AIPoL trajectory from the task's start. The paper's two
qualitative claims get numbers: a map's roughness (mean |discrete Laplacian| of the map scaled
to [0, 1]) for "U is very smooth compared to SARSA's value", and a policy's boundary fraction
(the share of neighbouring grid cells with different actions) for "pi_Q is much simpler".
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from aipol_mj import suite
from aipol_mj.aipol import AIPoL
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.baselines.sarsa import SarsaConfig, SarsaLambda
from aipol_mj.experiments.common import FRICTION_RANGE, check_values, run_seeds
from aipol_mj.experiments.store import RunRecord
from aipol_mj.experiments.sweep import Experiment
from aipol_mj.model import TransitionModel
from aipol_mj.suite.common import flatten_observation
from aipol_mj.suite.environment import seed_task

NAME = "mountain_car_maps"
POLICIES = ("pi_u", "pi_q", "pi_sarsa")
PAPER: dict[str, Any] = dict(friction=0.01, resolution=41, runs=2)
QUICK: dict[str, Any] = dict(friction=0.01, resolution=25, runs=1)


def build(friction: float, resolution: int, runs: int) -> Experiment:
    (friction,) = check_values("friction", friction, float, *FRICTION_RANGE)
    (resolution,) = check_values("resolution", resolution, int, low=3)
    config = {
        "friction": friction,
        "resolution": resolution,
        "model_based": AIPoLConfig.for_domain("mountain_car").to_flat(),
        "model_free": AIPoLConfig.for_domain("mountain_car", model_free=True).to_flat(),
        "sarsa": dataclasses.asdict(SarsaConfig()),
    }
    return Experiment(NAME, run, [config], run_seeds(runs))


def run(config: dict, seed: int) -> dict[str, Any]:
    """One run of Fig. 3: the maps of U, SARSA's value and the three policies, and two paths."""

    env = suite.load(
        "mountain_car", "climb", task_kwargs={"friction": config["friction"], "random": seed}
    )
    based = AIPoL(AIPoLConfig.from_dict(config["model_based"])).fit(env, seed=seed)
    free = AIPoL(AIPoLConfig.from_dict(config["model_free"])).fit(env, seed=seed)
    sarsa = SarsaLambda(SarsaConfig(**config["sarsa"]), seed=seed).fit(env)

    low, high = env.task.observation_bounds()
    positions = np.linspace(low[0], high[0], config["resolution"])
    velocities = np.linspace(low[1], high[1], config["resolution"])
    # Rows are velocities, columns positions: the (position, velocity) plane as an image.
    grid = np.stack(np.meshgrid(positions, velocities), axis=-1)
    model = TransitionModel(env, nthread=1)
    pi_u = np.empty(grid.shape[:2], dtype=int)
    for index in np.ndindex(*grid.shape[:2]):
        with env.physics.reset_context():
            env.physics.set_track_state(*grid[index])
        pi_u[index] = based.act(grid[index], state=model.get_state())
    model.close()

    seed_task(env, seed)
    time_step = env.reset()
    trajectory = [flatten_observation(time_step.observation).tolist()]
    while not time_step.last():
        time_step = env.step(free.actions_[free.act(time_step.observation)])
        trajectory.append(flatten_observation(time_step.observation).tolist())
    reached = bool(env.task.goal_reached(np.array(trajectory[-1])))
    return {
        "positions": positions.tolist(),
        "velocities": velocities.tolist(),
        "u": based.pseudo_value(grid).tolist(),
        "sarsa_value": sarsa.state_value(grid).tolist(),
        "pi_u": pi_u.tolist(),
        "pi_q": free.q_value(grid).argmax(axis=-1).tolist(),
        "pi_sarsa": sarsa.greedy_actions(grid).tolist(),
        "action_names": list(env.task.ACTION_NAMES),
        "cd": based.counter_demonstrations_[0].observations.tolist(),
        "trajectory": trajectory,
        "trajectory_goal_reached": reached,
        "sarsa_learning_steps": sarsa.steps_per_episode_.tolist(),
    }


def roughness(values: np.ndarray) -> float:
    """Mean |discrete Laplacian| of a 2-D map scaled to [0, 1] (0 for a plane)."""
    values = np.asarray(values, dtype=float)
    span = values.max() - values.min()
    if span == 0:
        return 0.0
    scaled = (values - values.min()) / span
    laplacian = (
        scaled[1:-1, :-2]
        + scaled[1:-1, 2:]
        + scaled[:-2, 1:-1]
        + scaled[2:, 1:-1]
        - 4 * scaled[1:-1, 1:-1]
    )
    return float(np.mean(np.abs(laplacian)))


def boundary_fraction(policy: np.ndarray) -> float:
    """Share of horizontally or vertically adjacent grid cells whose actions differ."""
    policy = np.asarray(policy)
    changes = np.sum(policy[:, 1:] != policy[:, :-1]) + np.sum(policy[1:] != policy[:-1])
    pairs = policy[:, 1:].size + policy[1:].size
    return float(changes / pairs)


def table(records: Sequence[RunRecord]) -> list[dict[str, Any]]:
    """Per run: the roughness of U and of SARSA's value, each policy's boundary fraction."""
    rows = []
    for record in records:
        row: dict[str, Any] = {"seed": record.seed, "status": record.status}
        if record.status == "finished":
            result = record.result
            row["u_roughness"] = roughness(result["u"])
            row["sarsa_value_roughness"] = roughness(result["sarsa_value"])
            for policy in POLICIES:
                row[f"{policy}_boundary_fraction"] = boundary_fraction(result[policy])
            row["trajectory_steps"] = len(result["trajectory"]) - 1
            row["trajectory_goal_reached"] = result["trajectory_goal_reached"]
        rows.append(row)
    return rows


def grid_rows(record: RunRecord) -> list[dict[str, Any]]:
    """The maps of one run as rows (position, velocity, U, SARSA's value, the three actions)."""
    result = record.result
    rows = []
    for i, velocity in enumerate(result["velocities"]):
        for j, position in enumerate(result["positions"]):
            rows.append(
                {
                    "seed": record.seed,
                    "position": position,
                    "velocity": velocity,
                    "u": result["u"][i][j],
                    "sarsa_value": result["sarsa_value"][i][j],
                    **{p: result["action_names"][result[p][i][j]] for p in POLICIES},
                }
            )
    return rows
