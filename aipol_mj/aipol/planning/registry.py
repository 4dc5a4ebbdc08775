"""The planners of pi_U, by name (``AIPoLConfig.planner`` holds one's options).

A new planner is one class following `aipol_mj.aipol.planning.protocol.Planner`, built from
a `PlanningProblem`, with its options a `PlannerOptions` dataclass, and one `PlannerEntry`
here (or `register_planner`). Light: the builders import the physics when called.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from aipol_mj.aipol.planning.options import GreedyOptions, PlannerOptions, SamplingOptions
from aipol_mj.aipol.planning.protocol import Planner, PlannerEntry, PlanningProblem

__all__ = ["PLANNERS", "Planner", "PlannerEntry", "PlanningProblem", "build_planner",
           "planner_entry", "planner_name", "register_planner"]


def _greedy(problem: PlanningProblem) -> Planner:
    from aipol_mj.aipol.planning.greedy import ValueGreedyPolicy
    from aipol_mj.suite.environment import neutral_action

    o = problem.options
    return ValueGreedyPolicy(
        problem.model, problem.value, problem.features, o.lookahead, problem.noise,
        # A tail needs the neutral action: neutral_action names the problem if there is none.
        hold=o.hold, tail=o.tail,
        tail_action=neutral_action(problem.actions) if o.tail else None,
        tail_top=o.tail_top, neutral=problem.neutral, commit=o.commit,
    )


def _sampling(problem: PlanningProblem) -> Planner:
    from aipol_mj.aipol.planning.sampling import SamplingPolicy

    return SamplingPolicy.from_problem(problem)


#: Planner name -> entry.
PLANNERS: dict[str, PlannerEntry] = {
    "greedy": PlannerEntry(_greedy, GreedyOptions),
    "sampling": PlannerEntry(_sampling, SamplingOptions),
}


def register_planner(name: str, build: Callable[[PlanningProblem], Planner],
                     options: type[PlannerOptions] = PlannerOptions) -> None:
    """Registers a planner: ``build`` of a `PlanningProblem`, its options class."""
    if not (isinstance(options, type) and issubclass(options, PlannerOptions)):
        raise ValueError(f"A planner's options must be a PlannerOptions dataclass, got "
                         f"{options!r}.")
    PLANNERS[name] = PlannerEntry(build, options)


def planner_entry(name: object) -> PlannerEntry:
    """The entry registered as ``name``, or a ValueError naming the registered ones."""
    if not isinstance(name, str) or name not in PLANNERS:
        raise ValueError(f"Unknown planner {name!r}; valid: {', '.join(map(repr, PLANNERS))}.")
    return PLANNERS[name]


def planner_name(options: PlannerOptions) -> str:
    """The name of the planner whose options ``options`` are, or a ValueError."""
    for name, entry in PLANNERS.items():
        if type(options) is entry.options:
            return name
    raise ValueError(f"{type(options).__name__} are the options of no registered planner; "
                     f"valid: {', '.join(map(repr, PLANNERS))}.")


def build_planner(options: PlannerOptions, model, value, features, actions: np.ndarray,
                  noise: np.ndarray | None, region=None) -> Planner:
    """The planner of ``options`` built on this problem (``region``: see `PlanningProblem`)."""
    from aipol_mj.suite.environment import neutral_action

    try:
        neutral = neutral_action(actions)
    except ValueError:  # no all-zero action: a planner that needs one says so
        neutral = None
    entry = PLANNERS[planner_name(options)]
    return entry.build(PlanningProblem(model, value, features, actions, neutral, noise,
                                       options, region))
