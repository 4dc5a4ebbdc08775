"""Fig. 4 of the paper: the pendulum's swing-up against the RankSVM's C and 1/sigma^2 (Sec. 4.4).

Each run trains U with one (C, 1/sigma^2) in one reading of the kernel's units and plays one
20 s swing-up from the standard start; per reading, a control cell plans with a constant U.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from aipol_mj import suite
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.aipol.value.options import FEATURE_UNITS
from aipol_mj.experiments.common import (
    aipol_config,
    check_values,
    finished_results,
    group_records,
    outcome_counts,
    run_seeds,
    statistic,
)
from aipol_mj.experiments.evaluation import fit_and_evaluate
from aipol_mj.experiments.store import RunRecord
from aipol_mj.experiments.sweep import Experiment

NAME = "pendulum_sensitivity"
# Fig. 4's axes: C by decades over Table 1's 1e-5 and the text's C = 1 up to the mountain
# car's 1e3; 1/sigma^2 over the text's 'very small' values, Table 1's .5 and the text's
# [1.7, 2.7], on to a kernel narrow enough to stop generalising; both unit readings.
# The CDs are Fig. 4's (one of 1,000 states under the neutral controller); cds='default'
# runs the package's own CDs instead.
PAPER: dict[str, Any] = dict(
    Cs=(1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1e3),
    gammas=(0.01, 0.1, 0.5, 1.0, 1.7, 2.2, 2.7, 4.0, 6.0, 10.0),
    runs=10,
    units=("scaled", "paper"),
    cds="paper",
)
QUICK: dict[str, Any] = dict(
    Cs=(1e-5, 1e-2, 1.0), gammas=(0.5, 2.2, 6.0), runs=2, units=("scaled", "paper"),
    cds="paper",
)

#: The pendulum's CD recipes: Table 1's (Fig. 4's) and this package's defaults.
CDS = {
    "paper": dict(n_cds=1, cd_length=1000, cd_start="target", cd_controller="neutral"),
    "default": {},
}


def build(
    Cs: Sequence[float],
    gammas: Sequence[float],
    runs: int,
    units: Sequence[str] = ("scaled", "paper"),
    cds: str = "paper",
    control: bool = True,
) -> Experiment:
    """Fig. 4: every (C, 1/sigma^2) cell in each reading of the kernel's units, and per reading
    one control cell: the same planner on a constant U (``config['control']``).

    ``cds`` picks the counter-demonstrations: 'paper', Fig. 4's single neutral CD of 1,000
    states, or 'default', those of ``AIPoLConfig.for_domain('pendulum')``. Every other setting
    (the look-ahead, its tail) is the package's default.
    """
    if cds not in CDS:
        raise ValueError(f"cds {cds!r}: valid are {', '.join(map(repr, CDS))}.")
    recipe = CDS[cds]
    Cs = check_values("Cs", Cs, float, positive=True)
    gammas = check_values("gammas", gammas, float, positive=True)
    units = tuple(units) if isinstance(units, (list, tuple)) else (units,)
    if not units or len(set(units)) != len(units) or not set(units) <= set(FEATURE_UNITS):
        raise ValueError(f"units {list(units)}: valid are one or more of {FEATURE_UNITS}.")
    grid = [
        {
            "cds": cds,
            "agent": aipol_config("pendulum", feature_units=u, u_C=C, u_gamma=g, **recipe),
        }
        for u in units
        for C in Cs
        for g in gammas
    ]
    if control:
        grid += [
            {"cds": cds, "agent": aipol_config("pendulum", feature_units=u, **recipe),
             "control": True}
            for u in units
        ]
    return Experiment(NAME, run, grid, run_seeds(runs))


def run(config: dict, seed: int) -> dict[str, Any]:
    """One run of Fig. 4: train U with the config's C and gamma, then one 20 s swing-up from
    hanging at rest; with ``config['control']`` the planner acts on a constant U."""
    env = suite.load("pendulum", "swingup", task_kwargs={"random": seed})
    agent_config = AIPoLConfig.from_dict(config["agent"])
    return fit_and_evaluate(env, agent_config, seed, control_u=bool(config.get("control", False)))


def table(records: Sequence[RunRecord]) -> list[dict[str, Any]]:
    """Per (CDs, units, C, 1/sigma^2, control): successes (ending up and staying up), how
    many reached the up-state at all, and two times, each as a mean and a median of the same
    runs: ``time_first_up_*``, the time the pendulum first got up (kept or not), over the runs
    that reached the up-state; ``time_up_for_good_*``, the time it got up for good (the up
    run the episode ends in), over the successful runs."""
    rows = []

    def key(config: dict) -> tuple:
        agent = config["agent"]
        units = agent.get("feature_units", "scaled")
        control = bool(config.get("control", False))
        return config.get("cds", "paper"), units, agent["u_C"], agent["u_gamma"], control

    for (cds, units, C, gamma, control), group in group_records(records, key):
        done = finished_results(group)
        # Reached the up-state at all (kept or not); older records lack time_first_up.
        first = [r.get("time_first_up", r["time_to_up"]) for r in done]
        times = np.array([t for t in first if t is not None])
        for_good = np.array([r["time_to_up"] for r in done if r["success"]])
        counts = outcome_counts(group)
        train = np.array([r["train_seconds"] for r in done if "train_seconds" in r])
        rows.append(
            {
                "cds": cds,
                "units": units,
                "C": C,
                "gamma": gamma,
                "control": control,
                **counts,
                "success_rate": counts["successes"] / len(done) if done else None,
                "reached_up": len(times),
                "time_first_up_mean": statistic(np.mean, times),
                "time_first_up_median": statistic(np.median, times),
                "time_up_for_good_mean": statistic(np.mean, for_good),
                "time_up_for_good_median": statistic(np.median, for_good),
                "train_seconds_max": statistic(np.max, train),
            }
        )
    return rows
