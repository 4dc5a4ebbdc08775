"""The task protocol: what AIPoL, its transition model and SARSA read from a dm_control task.

Every task of this suite offers it (`aipol_mj.suite.common.DiscreteActionTask`), and
`aipol_mj.suite.dm_control_tasks.AIPoLTask` adds it to any dm_control ``base.Task``. A task
is checked once (`check_task`), and every member it lacks is named in one error. The optional
members have the defaults of `OPTIONAL`, and the success measures of a task with an up-state
those of `SUCCESS_MEASURES`; both are read through the accessors below and nowhere else.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

WRAPPER = "aipol_mj.suite.dm_control_tasks.AIPoLTask"


@runtime_checkable
class AIPoLReadyTask(Protocol):
    """A dm_control ``base.Task`` that AIPoL can learn on (the required members).

    Attributes:
      actions: The discrete action set, (n_actions >= 2, action_dim) rows of the action spec;
        its all-zero row, if any, is the neutral action (``environment.neutral_action``).
      STARTS: The names of the start distributions (``'target'``: the good state of the CDs).
      start: The name the next ``reset`` draws from.
    """

    actions: np.ndarray
    STARTS: ClassVar[Collection[str]]
    start: str

    def control(self, actions: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
        """``data.ctrl`` of actions (..., action_dim) and task noise (..., noise_dim)."""

    def failed(self, observations: np.ndarray) -> np.ndarray:
        """Whether each flat observation (..., obs_dim) ends the episode in failure."""


REQUIRED = ("actions", "STARTS", "start", "control", "failed")

#: Optional members: what a task without one gets.
OPTIONAL = {
    "goal_reached": "never: (observations (..., obs_dim) -> (...) bool) ends in success",
    "noise_dim": "0, no task noise (then sample_noise is not called)",
    "sample_noise": "needed only with noise_dim > 0: (*size, noise_dim) draws of the noise",
    "observation_bounds": "None: the features are scaled by the CDs' range",
    "observation_symmetry": "None: no state symmetry (cd_mirror needs one)",
    "observation_symmetries": "the one of observation_symmetry, if any: every mirror cd_mirror "
                              "adds each CD under",
    "feature_columns": "every flat observation entry is a feature",
    "angle_columns": "no (cos, sin) angle pairs",
    "sensor_observation": "observations read back through get_observation",
    "flat_observation": "the flattened get_observation",
    "ACTION_NAMES": "no names: the actions are shown as their rows",
}

#: The success measures of a task with an up-state (the pendulum): read by the evaluation,
#: the renderer's label and the gymnasium env's ``info``; a task without them has none.
SUCCESS_MEASURES = {
    "up": "none: (observations (..., obs_dim) -> (...) bool) whether each is in the up-state",
    "steps_up": "the current run of up steps, the start included (read after each step)",
    "success": "True once the task's own success happened in this episode (e.g. up for "
               "up_steps steps)",
    "up_steps": "1: the run of up steps that success needs",
}


_ABSENT = object()


def _member(task: Any, name: str, default: Any = None) -> Any:
    """The task's member ``name``, or ``default`` where it has none: the one place a task's
    optional members (`OPTIONAL`, `SUCCESS_MEASURES`, `TASK_ARGUMENTS`) are probed."""
    return getattr(task, name, default)


def missing_members(task: Any, members: Iterable[str] = REQUIRED) -> list[str]:
    """The ``members`` of the protocol that ``task`` lacks."""
    return [name for name in members if _member(task, name) is None]


def pointer(task: Any) -> str:
    return (f"Task {type(task).__name__} does not follow the task protocol "
            f"(aipol_mj.suite.protocol.AIPoLReadyTask); wrap a dm_control task in {WRAPPER}, "
            "or load dm_control's own as aipol_mj.suite.load('dm_control/<domain>', task)")


def check_task(task: Any, members: Iterable[str] = REQUIRED) -> None:
    """Raises one ValueError naming every member of the protocol that ``task`` lacks."""
    missing = missing_members(task, members)
    if missing:
        raise ValueError(f"{pointer(task)}. It lacks {', '.join(map(repr, missing))}.")
    noise = noise_dim(task)
    if noise and not callable(_member(task, "sample_noise")):
        raise ValueError(f"{pointer(task)}. It has noise_dim {noise} but no 'sample_noise'.")


def _optional(task: Any, name: str):
    member = _member(task, name)
    return member() if callable(member) else None


def noise_dim(task: Any) -> int:
    """Width of the task's explicit per-step noise (0: none)."""
    return int(_member(task, "noise_dim", 0) or 0)


def goal_reached(task: Any, observations: np.ndarray) -> np.ndarray:
    """Whether each flat observation (..., obs_dim) ends the episode in success."""
    own = _member(task, "goal_reached")
    if own is None:
        return np.zeros(np.shape(observations)[:-1], dtype=bool)
    return np.asarray(own(observations), dtype=bool)


def observation_bounds(task: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """Typical (low, high) of each flat observation entry, or None."""
    return _optional(task, "observation_bounds")


def observation_symmetry(task: Any) -> np.ndarray | None:
    """Signs of the flat observation under the task's state symmetry, or None."""
    return _optional(task, "observation_symmetry")


def observation_symmetries(task: Any) -> tuple[np.ndarray, ...]:
    """Signs of the flat observation under each of the task's state symmetries (maybe none):
    ``observation_symmetries()``, else the one ``observation_symmetry()``."""
    many = _optional(task, "observation_symmetries")
    if many is not None:
        return tuple(np.asarray(signs, dtype=float) for signs in many)
    one = observation_symmetry(task)
    return () if one is None else (np.asarray(one, dtype=float),)


def feature_columns(task: Any, size: int) -> np.ndarray:
    """Indices of the flat observation (of ``size`` entries) used as state features."""
    columns = _optional(task, "feature_columns")
    return np.arange(size) if columns is None else np.asarray(columns, dtype=np.intp)


def angle_columns(task: Any) -> np.ndarray:
    """(k, 2) indices of the flat observation's (cos, sin) angle pairs."""
    pairs = _optional(task, "angle_columns")
    return np.asarray(np.empty((0, 2)) if pairs is None else pairs, np.intp).reshape(-1, 2)


def action_names(task: Any) -> tuple[str, ...] | None:
    """The names of the task's actions, one per row of ``actions``, or None."""
    names = tuple(_member(task, "ACTION_NAMES") or ())
    return names if names and len(names) == len(task.actions) else None


def sensor_observation(task: Any, physics: Any):
    """The task's own observation map of ``physics`` (``sensor_observation``), or None."""
    own = _member(task, "sensor_observation")
    return None if own is None else own(physics)


def flat_observation(task: Any, physics: Any) -> np.ndarray | None:
    """The task's own flat observation of ``physics`` (``flat_observation``), or None."""
    own = _member(task, "flat_observation")
    return None if own is None else np.array(own(physics), dtype=float)


def has_goal(task: Any) -> bool:
    """Whether the task declares a goal of its own (a ``goal_reached`` other than never)."""
    own = _member(type(task), "goal_reached")
    return own is not None and not _member(own, "never", False)


def failed(task: Any, observations: np.ndarray) -> np.ndarray:
    """Whether each flat observation (..., obs_dim) ends the episode in failure (never for a
    task without ``failed``)."""
    own = _member(task, "failed")
    if own is None:
        return np.zeros(np.shape(observations)[:-1], dtype=bool)
    return np.asarray(own(observations), dtype=bool)


def has_up_state(task: Any) -> bool:
    """Whether the task has an up-state and its success measures (`SUCCESS_MEASURES`)."""
    return callable(_member(task, "up")) and _member(task, "success", _ABSENT) is not _ABSENT


def up(task: Any, observations: np.ndarray) -> np.ndarray:
    """Whether each flat observation is in the task's up-state (never without one)."""
    if not has_up_state(task):
        return np.zeros(np.shape(observations)[:-1], dtype=bool)
    return np.asarray(task.up(observations), dtype=bool)


def steps_up(task: Any) -> int:
    """The task's current run of up steps (0 without an up-state)."""
    return int(_member(task, "steps_up", 0) or 0)


def success(task: Any) -> bool | None:
    """Whether the task's own success happened in this episode; None for a task that
    declares no success measure."""
    value = _member(task, "success")
    return None if value is None else bool(value)


def up_steps(task: Any) -> int:
    """The run of up steps the task's success needs (1 by default)."""
    return int(_member(task, "up_steps", 1) or 1)


#: What identifies a task beyond its class (read back into an agent file's task signature):
#: a wrapped task's ``inner`` task, its ``name`` (domain, task), its generator ``random``.
TASK_ARGUMENTS = {
    "inner": "the task itself: the dm_control task an AIPoLTask wraps",
    "name": "None: the (domain, task) names of a dm_control task made AIPoL-ready",
    "random": "None: the generator of the task's starts and noise",
}


def wrapped_task(task: Any) -> Any:
    """The task that ``task`` wraps (an `AIPoLTask`'s dm_control task), else ``task``."""
    return _member(task, "inner", task)


def task_names(task: Any) -> tuple[str, str] | None:
    """(domain, task) of a dm_control task made AIPoL-ready, or None."""
    name = _member(task, "name")
    return name if isinstance(name, tuple) else None


def task_random(task: Any) -> Any:
    """The task's generator (``random``: starts and task noise), or None."""
    return _member(task, "random")


def task_argument(task: Any, name: str, default: Any = None) -> Any:
    """The value the task keeps of its factory's argument ``name`` (an attribute of that
    name, e.g. the mountain car's ``friction``), or ``default``."""
    return _member(task, name, default)
