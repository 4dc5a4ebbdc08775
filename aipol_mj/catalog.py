"""The domain registry: every task, by name, with its light facts.

One entry per task (`TASKS`) says where the task comes from (the suite module that defines its
domain, the reference equations, dm_control), its gymnasium id and the facts `aipol-mj tasks`
prints. The suite's domains (``aipol_mj.suite``), the gymnasium ids (``aipol_mj.gym``), the
command line's help and its task list are all read from here: a new suite domain is its
module in ``aipol_mj/suite/`` (beside its XML) and its entries below (and its recipe in the
agent's config).

This module imports nothing but the standard library: the command line resolves and checks a
task name, and lists the tasks, without loading MuJoCo or dm_control (a second or more). The
facts below are those of the loaded environments (``env.task.actions``, ``control_timestep()``,
the episode's step limit); tests/test_cli_syntax.py checks them against the suite, so that a
change of a task's actions or time limit there fails a test until it is mirrored here.

Task names as the commands take them: ``DOMAIN TASK`` (dm_control's form,
``dm_control/cartpole swingup``), or the id ``DOMAIN/TASK`` that `aipol-mj tasks` prints
(``dm_control/cartpole/swingup``); the task may be left out where the domain has only one.
"""

from __future__ import annotations

import dataclasses
from typing import Any

#: The prefix of dm_control's own tasks (``aipol_mj.suite.dm_control_tasks.PREFIX``).
PREFIX = "dm_control/"
#: The paper's own bicycle (Randlov & Alstrom's equations), not an MJCF task.
REFERENCE_TASK = ("reference/bicycle", "balance")

SUITE, REFERENCE, DM_CONTROL = (
    "suite", "the paper's bicycle (equations; no rendering)", "dm_control",
)
_BICYCLE_ACTIONS = ((-2.0, 0.0), (2.0, 0.0), (0.0, -0.02), (0.0, 0.02), (0.0, 0.0))
_BICYCLE_NAMES = ("steer_left", "steer_right", "lean_left", "lean_right", "neutral")
_UNIT, _LIGHT = ((-1.0,), (0.0,), (1.0,)), ((-0.3,), (0.0,), (0.3,))
#: {-1, 0, 1} for each of two actuators, every combination.
_TWO = tuple((a, b) for a in (-1.0, 0.0, 1.0) for b in (-1.0, 0.0, 1.0))
# The reacher's recipe: five torque levels per joint, every pair.
_FIVE_LEVELS = (-1.0, -0.3, 0.0, 0.3, 1.0)
_TWO_FINE = tuple((a, b) for a in _FIVE_LEVELS for b in _FIVE_LEVELS)


@dataclasses.dataclass(frozen=True)
class TaskEntry:
    """One task: its names, where it comes from, and what `aipol-mj tasks` prints of it."""

    domain: str
    task: str
    source: str
    actions: tuple[tuple[float, ...], ...]
    action_names: tuple[str, ...] | None
    control_timestep: float
    episode_steps: int | None
    #: The module that defines the domain (a suite module's ``SUITE`` holds its tasks; a
    #: reference module's ``load`` builds its task); None for dm_control's.
    module: str | None = None
    #: The gymnasium id's name (``aipol_mj/<gym_name>-v0``), or None for no gymnasium id.
    gym_name: str | None = None

    @property
    def gym_id(self) -> str | None:
        """The gymnasium id, ``aipol_mj/<gym_name>-v0``, or None."""
        return None if self.gym_name is None else f"aipol_mj/{self.gym_name}-v0"

    @property
    def name(self) -> str:
        """The id `aipol-mj tasks` prints, ``domain/task``."""
        return f"{self.domain}/{self.task}"

    def facts(self) -> dict[str, Any]:
        """The JSON-ready facts of `aipol_mj.suite.environment.task_facts`, read from no env."""
        steps = self.episode_steps
        return {
            "actions": [list(row) for row in self.actions],
            "action_names": list(self.action_names) if self.action_names else None,
            "control_timestep": self.control_timestep,
            "episode_steps": steps,
            "episode_seconds": steps * self.control_timestep if steps is not None else None,
        }


def _dm(domain: str, task: str, actions, dt: float) -> TaskEntry:
    return TaskEntry(PREFIX + domain, task, DM_CONTROL, actions, None, dt, 1000)


#: In the order of `aipol-mj tasks`: the suite's (sorted), the reference bicycle, dm_control's.
TASKS: tuple[TaskEntry, ...] = (
    TaskEntry("bicycle", "balance", SUITE, _BICYCLE_ACTIONS, _BICYCLE_NAMES, 0.01, 30_000,
              "aipol_mj.suite.bicycle", "Bicycle"),
    TaskEntry("mountain_car", "climb", SUITE, _UNIT, ("backward", "neutral", "forward"),
              0.02, 1000, "aipol_mj.suite.mountain_car", "MountainCar"),
    TaskEntry("pendulum", "swingup", SUITE, _UNIT, ("negative", "neutral", "positive"),
              0.05, 400, "aipol_mj.suite.pendulum", "Pendulum"),
    TaskEntry(*REFERENCE_TASK, REFERENCE, _BICYCLE_ACTIONS, _BICYCLE_NAMES, 0.01, 30_000,
              "aipol_mj.reference.bicycle", "ReferenceBicycle"),
    _dm("cartpole", "balance", _LIGHT, 0.01),
    _dm("cartpole", "swingup", _UNIT, 0.01),
    _dm("pendulum", "swingup", _UNIT, 0.02),
    _dm("acrobot", "swingup", _UNIT, 0.01),
    _dm("cartpole", "balance_sparse", _LIGHT, 0.01),
    _dm("cartpole", "swingup_sparse", _UNIT, 0.01),
    _dm("acrobot", "swingup_sparse", _UNIT, 0.01),
    _dm("point_mass", "easy", _TWO, 0.02),
    _dm("reacher", "easy", _TWO_FINE, 0.02),
    _dm("reacher", "hard", _TWO_FINE, 0.02),
    _dm("ball_in_cup", "catch", _TWO, 0.02),
)
#: The tasks of each domain, in the order of `TASKS`.
TASKS_BY_DOMAIN: dict[str, tuple[str, ...]] = {}
for _entry in TASKS:
    TASKS_BY_DOMAIN[_entry.domain] = (*TASKS_BY_DOMAIN.get(_entry.domain, ()), _entry.task)
del _entry


def all_tasks() -> list[tuple[str, str, str]]:
    """(domain, task, where it comes from) of every task: the suite's, the paper's reference
    bicycle, and dm_control's made AIPoL-ready."""
    return [(entry.domain, entry.task, entry.source) for entry in TASKS]


def modules(source: str) -> dict[str, str]:
    """{domain: the module that defines it} of the domains from ``source`` (`SUITE`,
    `REFERENCE`), in the order of `TASKS`."""
    return {e.domain: e.module for e in TASKS if e.source == source and e.module}


def entry(domain: str, task: str) -> TaskEntry:
    """The `TaskEntry` of a task, or a ValueError naming the valid ones."""
    for candidate in TASKS:
        if (candidate.domain, candidate.task) == (domain, task):
            return candidate
    raise ValueError(f"Unknown task {domain}/{task}; valid: "
                     f"{', '.join(candidate.name for candidate in TASKS)}.")


def resolve(domain: str, task: str | None = None, form: str = "DOMAIN [TASK]") -> tuple[str, str]:
    """(domain, task) of a task named ``DOMAIN [TASK]`` or by its id ``DOMAIN/TASK``.

    The task may be left out where the domain has one task. ``form`` is the syntax that the
    messages show (``aipol-mj train DOMAIN [TASK]``). Raises a one-line ValueError naming the
    valid domains or tasks, and the form.
    """
    if domain not in TASKS_BY_DOMAIN:
        head, _, tail = domain.rpartition("/")
        if head in TASKS_BY_DOMAIN:  # an id of `aipol-mj tasks`, domain/task
            if task is not None:
                raise ValueError(
                    f"{domain} names its task ({tail}) already: give {head} {task} or "
                    f"{head}/{task}, not both ({form})."
                )
            domain, task = head, tail
        else:
            raise ValueError(f"Unknown domain {domain!r}; valid: {', '.join(TASKS_BY_DOMAIN)} "
                             f"({form}, as `aipol-mj tasks` lists them){_did_you_mean(domain)}.")
    tasks = TASKS_BY_DOMAIN[domain]
    if task is None:
        if len(tasks) > 1:
            raise ValueError(f"{domain} has several tasks: give one, such as "
                             f"{domain} {tasks[0]} ({form}); valid: {', '.join(tasks)}.")
        return domain, tasks[0]
    if task not in tasks:
        raise ValueError(f"Unknown task {task!r} of {domain}; valid: {', '.join(tasks)} "
                         f"({form}).")
    return domain, task


def _did_you_mean(domain: str) -> str:
    """'; did you mean dm_control/cartpole' where ``domain`` is the end of a domain's name."""
    stem = domain.strip("/").split("/")[0]
    near = [name for name in TASKS_BY_DOMAIN if name.endswith("/" + stem)]
    return f"; did you mean {' or '.join(near)}" if near else ""
