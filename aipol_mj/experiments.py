"""The paper's four experiments (Sec. 4, Figs. 1-4) as sweeps: grids, runs and result tables.

Each experiment has a builder (``build(name, quick=..., **grid)`` -> `aipol_mj.sweep.Experiment`)
whose grid configs carry every hyper-parameter a run uses, expanded from the one Table 1 config
(`aipol_mj.config.AIPoLConfig.for_domain`) and `SarsaConfig`, so that a changed default gives
new config hashes instead of stale results; a run function (module-level, for worker processes
and Ray); and a table function that aggregates the stored runs into the rows of its CSV.

Scales: ``PAPER`` is the paper's protocol (20 runs per friction, 100 runs of 30,000 bicycle
steps per cell, 10 runs per pendulum cell); ``QUICK`` keeps the same axes with fewer runs and
points, for a few minutes on a laptop.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from aipol_mj.baselines.sarsa import SarsaConfig, SarsaLambda
from aipol_mj.sweep import Experiment, RunRecord

FRICTION = "mountain_car_friction"
BICYCLE = "bicycle_cds"
MAPS = "mountain_car_maps"
PENDULUM = "pendulum_sensitivity"
EXPERIMENTS = (FRICTION, BICYCLE, MAPS, PENDULUM)
METHODS = ("model_based", "model_free", "sarsa")
FRICTION_RANGE = (0.0, 0.05)  # the suite's mountain car accepts this range

PAPER: dict[str, dict[str, Any]] = {
    FRICTION: dict(
        frictions=tuple(np.round(np.linspace(0.0, 0.02, 9), 4)), runs=20, methods=METHODS
    ),
    BICYCLE: dict(
        n_cds=(1, 2, 5, 10, 20),
        cd_lengths=(2, 5, 10),
        runs=100,
        steps=30_000,
        target_cells=((1, 5),),
    ),
    MAPS: dict(friction=0.01, resolution=41, runs=2),
    # The paper's axes, widened to this package's working region (aipol_mj.config.DEVIATIONS).
    PENDULUM: dict(
        Cs=(1e-5, 1e-4, 1e-3, 2e-3, 1e-2, 1e-1, 1.0, 10.0, 1e3),
        gammas=(0.1, 0.5, 1.0, 1.7, 2.2, 2.7, 4.0, 6.0, 10.0, 20.0),
        runs=10,
    ),
}
QUICK: dict[str, dict[str, Any]] = {
    FRICTION: dict(PAPER[FRICTION], runs=3),
    BICYCLE: dict(n_cds=(1, 20), cd_lengths=(5,), runs=5, steps=3_000, target_cells=((1, 5),)),
    MAPS: dict(friction=0.01, resolution=25, runs=1),
    PENDULUM: dict(Cs=(1e-5, 2e-3, 1.0), gammas=(0.5, 2.2, 6.0), runs=2),
}


def scale(name: str, quick: bool = False) -> dict[str, Any]:
    """The default grid parameters of experiment ``name`` at paper or quick scale."""
    _check_name(name)
    return dict((QUICK if quick else PAPER)[name])


def build(name: str, quick: bool = False, **grid: Any) -> Experiment:
    """The `Experiment` ``name`` at paper (or quick) scale, with ``grid`` parameters replaced.

    Raises:
      ValueError: for an unknown experiment or parameter, or invalid values (naming the valid).
    """
    params = scale(name, quick)
    unknown = sorted(set(grid) - set(params))
    if unknown:
        raise ValueError(f"Unknown parameters {unknown} of {name}; valid: {sorted(params)}.")
    params.update({k: v for k, v in grid.items() if v is not None})
    return _BUILDERS[name](**params)


def _check_name(name: str) -> None:
    if name not in EXPERIMENTS:
        valid = ", ".join(map(repr, EXPERIMENTS))
        raise ValueError(f"Unknown experiment {name!r}; valid: {valid}.")


# Value checks, shared by the builders and the scripts' command lines. -------------------------


def check_values(
    name: str,
    values: Sequence,
    kind: type,
    low: float | None = None,
    high: float | None = None,
    positive: bool = False,
) -> tuple:
    """``values`` as a tuple of ``kind``, each in [low, high] (> 0 if ``positive``), non-empty
    and without repeats; a ValueError names the valid values otherwise."""
    values = tuple(values) if isinstance(values, (list, tuple, np.ndarray)) else (values,)
    if positive:
        span = " > 0"
    elif high is not None:
        span = f" in [{low}, {high}]"
    else:
        span = f" >= {low}" if low is not None else ""
    valid = f"valid: one or more distinct {'integers' if kind is int else 'numbers'}{span}"
    if not values:
        raise ValueError(f"{name} is empty; {valid}.")
    checked = []
    for value in values:
        ok = isinstance(value, (int, float, np.number)) and not isinstance(value, bool)
        if kind is int:
            ok = ok and float(value) == int(value)
        if ok:
            value = kind(value)
            ok = math.isfinite(value) and (low is None or value >= low)
            ok = ok and (high is None or value <= high) and (not positive or value > 0)
        if not ok:
            raise ValueError(f"{name} holds {value!r}; {valid}.")
        checked.append(value)
    if len(set(checked)) != len(checked):
        raise ValueError(f"{name} repeats a value: {list(checked)}; {valid}.")
    return tuple(checked)


def _runs(runs: Any) -> list[int]:
    return list(range(check_values("runs", runs, int, low=1)[0]))


def _aipol_config(domain: str, **overrides: Any) -> dict[str, Any]:
    from aipol_mj.config import AIPoLConfig

    return AIPoLConfig.for_domain(domain, **overrides).to_dict()


# Fig. 1: steps to the goal against friction. ------------------------------------------------


def build_friction(frictions: Sequence[float], runs: int, methods: Sequence[str] = METHODS):
    frictions = check_values("frictions", frictions, float, *FRICTION_RANGE)
    unknown = sorted(set(methods) - set(METHODS))
    if not methods or unknown:
        raise ValueError(f"methods {list(methods)}: valid are one or more of {METHODS}.")
    grid = []
    for friction in frictions:
        for method in methods:
            if method == "sarsa":
                agent = dataclasses.asdict(SarsaConfig())
            else:
                agent = _aipol_config("mountain_car", model_free=method == "model_free")
            grid.append({"friction": friction, "method": method, "agent": agent})
    return Experiment(FRICTION, run_friction, grid, _runs(runs))


def run_friction(config: dict, seed: int) -> dict[str, Any]:
    """One run of Fig. 1: train one method at one friction, then one greedy episode."""
    from aipol_mj import suite
    from aipol_mj.config import AIPoLConfig
    from aipol_mj.evaluation import run_episode, train_and_evaluate

    task_kwargs = {"friction": config["friction"]}
    if config["method"] != "sarsa":
        agent_config = AIPoLConfig.from_dict(config["agent"])
        return train_and_evaluate("mountain_car", "climb", agent_config, seed, task_kwargs)
    env = suite.load("mountain_car", "climb", task_kwargs={**task_kwargs, "random": seed})
    agent = SarsaLambda(SarsaConfig(**config["agent"]), seed=seed).fit(env)
    record = run_episode(agent, env, seed)
    record["learning_steps"] = agent.steps_per_episode_.tolist()
    return record


def table_friction(records: Sequence[RunRecord]) -> list[dict[str, Any]]:
    """Per (friction, method): success count and steps per episode (the limit if not reached)."""
    rows = []
    for (friction, method), group in _group(records, lambda c: (c["friction"], c["method"])):
        done = [r.result for r in group if r.status == "finished"]
        steps = np.array([r["steps"] for r in done], dtype=float)
        rows.append(
            {
                "friction": friction,
                "method": method,
                "runs": len(done),
                "failed_runs": len(group) - len(done),
                "successes": sum(bool(r["success"]) for r in done),
                "steps_mean": _stat(np.mean, steps),
                "steps_std": _stat(np.std, steps),
                "steps_median": _stat(np.median, steps),
            }
        )
    return rows


# Fig. 2: the bicycle against the number and length of CDs. ---------------------------------


def build_bicycle(
    n_cds: Sequence[int],
    cd_lengths: Sequence[int],
    runs: int,
    steps: int,
    target_cells: Sequence[tuple[int, int]] = (),
):
    n_cds = check_values("n_cds", n_cds, int, low=1)
    cd_lengths = check_values("cd_lengths", cd_lengths, int, low=2)
    steps = check_values("steps", steps, int, low=1)[0]
    default_start = _aipol_config("bicycle")["cd_start"]
    cells = [(n, length, default_start) for n in n_cds for length in cd_lengths]
    for cell in target_cells:
        n, length = check_values("target_cells", cell, int, low=1)
        cells.append((n, length, "target"))
    grid = [
        {"steps": steps, "agent": _aipol_config("bicycle", n_cds=n, cd_length=length, cd_start=s)}
        for n, length, s in cells
    ]
    return Experiment(BICYCLE, run_bicycle, grid, _runs(runs))


def run_bicycle(config: dict, seed: int) -> dict[str, Any]:
    """One run of Fig. 2: train AIPoL on the CDs of the config, then balance up to ``steps``."""
    from aipol_mj import suite
    from aipol_mj.config import AIPoLConfig
    from aipol_mj.evaluation import train_and_evaluate

    steps = int(config["steps"])
    dt = suite.load("bicycle", "balance").control_timestep()
    # The episode must be allowed to last the whole balance test.
    task_kwargs = {"time_limit": (steps + 1) * dt}
    agent_config = AIPoLConfig.from_dict(config["agent"])
    return train_and_evaluate("bicycle", "balance", agent_config, seed, task_kwargs, steps)


def table_bicycle(records: Sequence[RunRecord]) -> list[dict[str, Any]]:
    """Per (number, length, start of the CDs): the fraction of runs balancing all the steps."""
    rows = []

    def key(config: dict) -> tuple:
        agent = config["agent"]
        return agent["n_cds"], agent["cd_length"], agent["cd_start"], config["steps"]

    for (n, length, start, steps), group in _group(records, key):
        done = [r.result for r in group if r.status == "finished"]
        balanced = np.array([r["steps_balanced"] for r in done], dtype=float)
        successes = sum(bool(r["success"]) and r["steps"] >= steps for r in done)
        rows.append(
            {
                "n_cds": n,
                "cd_length": length,
                "cd_start": start,
                "steps": steps,
                "runs": len(done),
                "failed_runs": len(group) - len(done),
                "successes": successes,
                "success_fraction": successes / len(done) if done else None,
                "steps_balanced_mean": _stat(np.mean, balanced),
            }
        )
    return rows


# Fig. 4: the pendulum against the RankSVM's C and 1/sigma^2. --------------------------------


def build_pendulum(Cs: Sequence[float], gammas: Sequence[float], runs: int):
    Cs = check_values("Cs", Cs, float, positive=True)
    gammas = check_values("gammas", gammas, float, positive=True)
    grid = [{"agent": _aipol_config("pendulum", u_C=C, u_gamma=g)} for C in Cs for g in gammas]
    return Experiment(PENDULUM, run_pendulum, grid, _runs(runs))


def run_pendulum(config: dict, seed: int) -> dict[str, Any]:
    """One run of Fig. 4: train U with the config's C and gamma, then one 20 s swing-up."""
    from aipol_mj.config import AIPoLConfig
    from aipol_mj.evaluation import train_and_evaluate

    return train_and_evaluate("pendulum", "swingup", AIPoLConfig.from_dict(config["agent"]), seed)


def table_pendulum(records: Sequence[RunRecord]) -> list[dict[str, Any]]:
    """Per (C, 1/sigma^2): successes (up and stayed up) and the mean time to the up-state."""
    rows = []
    for (C, gamma), group in _group(records, lambda c: (c["agent"]["u_C"], c["agent"]["u_gamma"])):
        done = [r.result for r in group if r.status == "finished"]
        times = np.array([r["time_to_up"] for r in done if r["time_to_up"] is not None])
        successes = sum(bool(r["success"]) for r in done)
        rows.append(
            {
                "C": C,
                "gamma": gamma,
                "runs": len(done),
                "failed_runs": len(group) - len(done),
                "successes": successes,
                "success_rate": successes / len(done) if done else None,
                "reached_up": len(times),
                "time_to_up_mean": _stat(np.mean, times),
            }
        )
    return rows


# Shared helpers. -----------------------------------------------------------------------------


def _group(records: Sequence[RunRecord], key: Callable[[dict], tuple]):
    """(key, records) groups in first-seen order (the grid's order)."""
    groups: dict[tuple, list[RunRecord]] = {}
    for record in records:
        groups.setdefault(key(record.config), []).append(record)
    return list(groups.items())


def _stat(function: Callable, values: np.ndarray) -> float | None:
    return float(function(values)) if len(values) else None


def table(name: str, records: Sequence[RunRecord]) -> list[dict[str, Any]] | dict[str, Any]:
    """The aggregated rows of experiment ``name`` from its stored runs."""
    _check_name(name)
    if name == MAPS:
        from aipol_mj.maps import table_maps

        return table_maps(records)
    return {FRICTION: table_friction, BICYCLE: table_bicycle, PENDULUM: table_pendulum}[name](
        records
    )


def _build_maps(**params: Any) -> Experiment:
    from aipol_mj.maps import build_maps

    return build_maps(**params)


_BUILDERS: Mapping[str, Callable[..., Experiment]] = {
    FRICTION: build_friction,
    BICYCLE: build_bicycle,
    MAPS: _build_maps,
    PENDULUM: build_pendulum,
}
