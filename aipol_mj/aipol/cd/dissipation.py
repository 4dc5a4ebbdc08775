"""Counter-demonstrations where energy is conserved: dissipative copies, informative parts.

AIPoL assumes that a CD's states lose value with time (Eq. 3). Where the dynamics keep their
energy (the frictionless car, the undamped pole) a CD left to the neutral controller comes
back towards the goal, and its time order says little about value (the paper's Sec. 4.2 and
5). Two remedies here, each a `CDOptions` field, and a third in the value stage:

- `damped_copy` (``cd_damping``, ``cd_slide_damping``, ``cd_damping_mode``): the CDs run in a
  copy of the physics with added joint damping (or damping raised to a floor), so that a CD's
  time order follows the energy; the agent still plans in the true physics.
- `informative_part` (``cd_cut``): an undamped CD cut at its first state farthest from its
  start, the only part of it ordered by value.
- ``aipol_mj.aipol.value.known_region.KnownRegionScorer`` (``u.unknown``): U falls to its
  lowest CD score far from every CD state, so that a long planning horizon finds no reward in
  states no CD has shown.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
from dm_control.rl import control

from aipol_mj.aipol.cd.counterdemo import CounterDemonstration
from aipol_mj.aipol.cd.options import DAMPING_MODES
from aipol_mj.suite import protocol
from aipol_mj.suite.environment import has_mjcf


class _DampedEnvironment(control.Environment):
    """A ``control.Environment`` that adds damping to some dofs after every reset.

    A task may set the damping at reset (the mountain car's friction); the added damping
    goes on top of whatever the task set (``mode`` as in `damped_copy`).
    """

    def __init__(
        self,
        env: control.Environment,
        added: np.ndarray,
        mode: str = "add",
        groups: tuple[np.ndarray, ...] = (),
    ) -> None:
        physics = env.physics.copy(share_model=False)
        super().__init__(
            physics,
            env.task,
            time_limit=env._step_limit * env.control_timestep(),
            n_sub_steps=env._n_sub_steps,
            legacy_step=env.physics.legacy_step,
        )
        self._added = np.asarray(added, dtype=float)
        self._mode = mode
        self._groups = groups
        self._undamped = physics.model.dof_damping.copy()
        self._apply()

    def _apply(self) -> None:
        model = self.physics.model
        self._undamped = model.dof_damping.copy()
        own, added = self._undamped, self._added
        if self._mode == "floor":
            model.dof_damping[:] = np.maximum(own, added)
        elif self._mode == "add_below":
            damping = own.copy()
            for dofs in self._groups:  # a joint type as a whole: is it dissipative enough?
                if dofs.size and own[dofs].max() < added[dofs].max():
                    damping[dofs] += added[dofs]
            model.dof_damping[:] = damping
        else:
            model.dof_damping[:] = own + added
        # dm_control's legacy step uses the forces of the last mj_step1/forward.
        self.physics.forward()

    def reset(self):
        self.physics.model.dof_damping[:] = self._undamped
        time_step = super().reset()
        self._apply()
        return time_step


def _joint_dofs(model) -> tuple[np.ndarray, np.ndarray]:
    """The dofs of the hinge joints and those of the slide joints."""
    types = np.asarray(model.jnt_type).ravel()
    dofs = np.asarray(model.jnt_dofadr).ravel()
    return (dofs[types == mujoco.mjtJoint.mjJNT_HINGE], dofs[types == mujoco.mjtJoint.mjJNT_SLIDE])


def added_damping(model, hinge: float = 0.0, slide: float = 0.0) -> np.ndarray:
    """(nv,) damping to add: ``hinge`` on every hinge joint's dof, ``slide`` on every slide's."""
    for name, value in (("hinge", hinge), ("slide", slide)):
        if isinstance(value, bool) or not (np.isfinite(value) and value >= 0):
            raise ValueError(f"{name} damping must be a finite number >= 0, got {value!r}.")
    added = np.zeros(model.nv)
    hinges, slides = _joint_dofs(model)
    added[hinges] = hinge
    added[slides] = slide
    return added




def damped_copy(
    env: control.Environment, hinge: float = 0.0, slide: float = 0.0, mode: str = "add"
) -> control.Environment:
    """A copy of ``env`` whose physics has ``hinge`` and ``slide`` damping added to every
    hinge and slide joint (N m s / rad, N s / m). With ``mode='floor'`` each such joint's
    damping is raised to at least that value instead; with ``mode='add_below'`` it is added
    to all the joints of a type (hinge, slide) only if the largest of their own dampings is
    below it, so that a system that is already that dissipative (the mountain car at a
    friction of 0.01 or more) keeps its own physics. The task is ``env``'s own (same starts,
    actions and generator); ``env``'s physics is left as it is."""
    if mode not in DAMPING_MODES:
        raise ValueError(f"mode must be one of {DAMPING_MODES}, got {mode!r}.")
    if not has_mjcf(env):
        raise ValueError(
            f"CD damping (damping={hinge!r}, slide_damping={slide!r}) adds joint damping to a "
            "MuJoCo model, and this task's physics has none (the paper's bicycle is its own "
            "equations); set cd.damping and cd.slide_damping to 0.")
    added = added_damping(env.physics.model, hinge, slide)
    return _DampedEnvironment(env, added, mode, _joint_dofs(env.physics.model))


def informative_part(
    cd: CounterDemonstration, scale: np.ndarray | None = None, tolerance: float = 0.01
) -> CounterDemonstration:
    """``cd`` up to its first state within ``tolerance`` of the largest distance from its start.

    Distances are Euclidean on the flat observations divided by ``scale`` (per entry; None:
    the CD's own range). In an undamped CD only that first departure is ordered by value.
    """
    observations = np.asarray(cd.observations, dtype=float)
    if scale is None:
        scale = np.ptp(observations, axis=0)
    scale = np.where(np.asarray(scale, dtype=float) > 0, scale, 1.0)
    distance = np.linalg.norm((observations - observations[0]) / scale, axis=1)
    far = int(np.argmax(distance >= (1.0 - tolerance) * distance.max()))
    end = max(far + 1, 2)  # a CD ranks at least two states
    states = None if cd.states is None else cd.states[:end]
    return dataclasses.replace(
        cd, observations=observations[:end], states=states, actions=cd.actions[: end - 1]
    )


def cd_environment(env: control.Environment, options) -> control.Environment:
    """The env the CDs of ``options`` (`CDOptions`) run in: ``env``, or its `damped_copy`
    with their ``damping``, ``slide_damping`` and ``damping_mode``."""
    if not (options.damping or options.slide_damping):
        return env
    return damped_copy(env, options.damping, options.slide_damping, options.damping_mode)


def informative_parts(
    env: control.Environment, cds: list[CounterDemonstration]
) -> list[CounterDemonstration]:
    """`informative_part` of each CD, distances scaled by the task's observation bounds
    (``task.observation_bounds()``) where it declares them."""
    bounds = protocol.observation_bounds(env.task)
    scale = None if bounds is None else np.asarray(bounds[1]) - np.asarray(bounds[0])
    return [informative_part(cd, scale) for cd in cds]
