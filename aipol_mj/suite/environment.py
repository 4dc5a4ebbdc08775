"""What an agent reads from a suite environment: actions, starts, observations, states, seeds.

These helpers take any ``dm_control.rl.control.Environment`` whose task follows the task
protocol (`aipol_mj.suite.protocol`); they are written once here so that the agent, the
baselines, the renderer and the evaluation read an environment the same way.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from typing import Any, Protocol, runtime_checkable

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control

from aipol_mj.suite import protocol
from aipol_mj.suite.common import flatten_observation

INTEGRATION_STATE = int(mujoco.mjtState.mjSTATE_INTEGRATION)


@runtime_checkable
class _Unwrappable(Protocol):
    """A gymnasium env or wrapper: ``unwrapped`` is the env at the bottom."""

    @property
    def unwrapped(self) -> Any: ...


@runtime_checkable
class _HoldsDmEnv(Protocol):
    """This package's gymnasium env (``aipol_mj.gym.SuiteEnv``): the dm_env env it runs."""

    dm_env: Any


@runtime_checkable
class _StepLimited(Protocol):
    """An env with an episode limit in control steps: dm_control's Environment, the
    reference bicycle's (inf: no limit)."""

    _step_limit: float


@runtime_checkable
class OwnIntegrationState(Protocol):
    """A simulator of another kind than MuJoCo (``aipol_mj.reference``): its own state."""

    def integration_state(self) -> np.ndarray: ...


def dm_environment(env) -> control.Environment:
    """The dm_env environment behind ``env``, checked open.

    ``env`` is a dm_control (or reference) env, this package's gymnasium env
    (``aipol_mj.gym.SuiteEnv``, its ``dm_env``), or that env under gymnasium wrappers
    (``gymnasium.make``'s ``TimeLimit``...: ``env.unwrapped``). A ValueError if its MuJoCo
    physics was freed (the gymnasium env closed): nothing can be read from it any more.
    """
    inner = env.unwrapped if isinstance(env, _Unwrappable) else env
    inner = inner.dm_env if isinstance(inner, _HoldsDmEnv) else inner
    if isinstance(inner, control.Environment) and isinstance(inner.physics, dm_mujoco.Physics):
        physics = inner.physics
        try:
            physics.data  # noqa: B018  (dm_control's free() deletes it)
        except AttributeError:
            raise ValueError(
                "The env is closed (its physics was freed by close()); make a new env and "
                "bind the agent to it (agent.bind(env))."
            ) from None
    return inner


def task_actions(env: control.Environment) -> np.ndarray:
    """``env.task.actions`` as a (n_actions, action_dim) array, or a ValueError."""
    if protocol.missing_members(env.task, ["actions"]):
        raise ValueError(
            f"{protocol.pointer(env.task)}: it has no discrete action set 'actions' of shape "
            "(n_actions, action_dim)."
        )
    actions = np.asarray(env.task.actions, dtype=float)
    if actions.ndim != 2 or len(actions) < 2:
        raise ValueError(
            f"task.actions must have shape (n_actions >= 2, action_dim), got {actions.shape}."
        )
    return actions


def neutral_action(actions: np.ndarray) -> int:
    """Index of the all-zero row of ``actions`` (no torque, no push, no lean), or a ValueError.

    The one meaning of "neutral" in the package: the CDs' neutral controller, the renderer's
    ``'neutral'`` policy and the benchmarks all take this row.
    """
    zero = np.flatnonzero(np.all(np.asarray(actions) == 0.0, axis=1))
    if not zero.size:
        raise ValueError(
            "The 'neutral' controller needs an all-zero row in task.actions; this task has "
            f"{np.asarray(actions).tolist()}. Use the 'random' controller."
        )
    return int(zero[0])


def check_start(env: control.Environment, start: str) -> None:
    """Raises a ValueError unless ``start`` is one of the task's named starts."""
    if protocol.missing_members(env.task, ["STARTS", "start"]):
        raise ValueError(
            f"{protocol.pointer(env.task)}: it has no named starts (task.STARTS, task.start) "
            f"to reset it to start {start!r}."
        )
    starts = env.task.STARTS
    if start not in starts:
        raise ValueError(
            f"Task {type(env.task).__name__} has no start {start!r}; valid: "
            f"{', '.join(map(repr, starts))}."
        )


@contextlib.contextmanager
def started_from(env: control.Environment, start: str) -> Iterator[control.Environment]:
    """Within the block, ``env.reset()`` draws from the named ``start``; restored after."""
    check_start(env, start)
    task = env.task
    saved = task.start
    task.start = start
    try:
        yield env
    finally:
        task.start = saved


def flat_observation(env: control.Environment) -> np.ndarray:
    """The flat observation of the env's current physics (dm_control's key order)."""
    task, physics = env.task, env.physics
    own = protocol.flat_observation(task, physics)  # optional, see protocol.OPTIONAL
    if own is not None:
        return own
    return flatten_observation(task.get_observation(physics))


def has_mjcf(env) -> bool:
    """Whether ``env``'s physics is a MuJoCo model (to render, to copy); the reference
    bicycle's is its equations."""
    return isinstance(env, control.Environment)


def episode_steps(env) -> int | None:
    """The control steps of ``env``'s episode (its time limit), or None without a limit.
    dm_control's Environment and the reference bicycle both keep it as ``_step_limit``."""
    steps = step_limit(env)
    return int(steps) if math.isfinite(steps) else None


def step_limit(env) -> float:
    """The episode limit of ``env`` in control steps, as the env keeps it (a float, maybe
    not whole; inf: no limit)."""
    return float(env._step_limit) if isinstance(env, _StepLimited) else math.inf


def task_facts(env) -> dict[str, Any]:
    """The JSON-ready facts of a task that `aipol-mj tasks` prints: its actions (and their
    names), control step and episode length (`aipol_mj.catalog` holds the same of every
    task, for `tasks` to load none; a test holds them equal)."""
    dt = float(env.control_timestep())
    steps = episode_steps(env)
    names = protocol.action_names(env.task)
    return {
        "actions": np.asarray(env.task.actions).tolist(),
        "action_names": list(names) if names else None,
        "control_timestep": dt,
        "episode_steps": steps,
        "episode_seconds": steps * dt if steps is not None else None,
    }


def integration_state(physics) -> np.ndarray:
    """MuJoCo's full integration state (``mjSTATE_INTEGRATION``) of a dm_control physics.

    ``physics.get_state()`` holds qpos, qvel and act only; the next step also depends on the
    time, the solver's warm start and the controls, which this state holds too. A simulator
    of another kind (``aipol_mj.reference``) gives its own ``physics.integration_state()``.
    """
    if isinstance(physics, OwnIntegrationState):
        return physics.integration_state()
    model, data = physics.model.ptr, physics.data.ptr
    state = np.empty(mujoco.mj_stateSize(model, INTEGRATION_STATE))
    mujoco.mj_getState(model, data, state, INTEGRATION_STATE)
    return state


def n_sub_steps(env: control.Environment) -> int:
    """Physics steps per control step of ``env``."""
    return int(round(env.control_timestep() / env.physics.timestep()))


def seed_task(env: control.Environment, seed: int) -> None:
    """Reseeds the task's generator (starts, task noise) so that ``seed`` decides them."""
    random = protocol.task_random(env.task)
    if isinstance(random, np.random.RandomState):
        random.seed(int(seed) % 2**32)


def camera_names(physics) -> list[str]:
    """Names of the MJCF cameras of a dm_control physics, in model order."""
    model = physics.model
    return [model.id2name(i, "camera") for i in range(model.ncam)]
