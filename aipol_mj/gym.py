"""Gymnasium environments of the suite, with a Discrete action space over ``task.actions``.

Importing this module registers them, and so does ``gymnasium.make("aipol_mj:...")``::

    import gymnasium
    env = gymnasium.make("aipol_mj:aipol_mj/MountainCar-v0", friction=0.01)

Ids and their suite tasks:

====================================  ==================================  ==========================
id                                    suite task                          episode end
====================================  ==================================  ==========================
``aipol_mj/MountainCar-v0``           ``mountain_car/climb``              goal x >= 0.5; 1,000 steps
``aipol_mj/Pendulum-v0``              ``pendulum/swingup``                20 s (400 steps)
``aipol_mj/Bicycle-v0``               ``bicycle/balance``                 fall |roll| > pi/15;
                                                                          30,000 steps
``aipol_mj/ReferenceBicycle-v0``      ``reference/bicycle``, ``balance``  fall |tilt| > pi/15;
                                                                          30,000 steps
====================================  ==================================  ==========================

``ReferenceBicycle`` is the paper's own bicycle, given by its equations
(``aipol_mj.reference.bicycle``): it has no MJCF, so no ``render_mode``. `SuiteEnv` also takes
dm_control's own tasks made AIPoL-ready (``SuiteEnv("dm_control/cartpole", "balance")``; the
domains of ``suite.DM_CONTROL_TASKS``). shimmy wraps dm_control's own environments only, whose
internals it reads, so the reference bicycle's gymnasium env is this id.

Observations are the suite's flat observation vectors (``env.unwrapped.observation_keys``
names the entries), bounded where the physics bounds an entry (`OBSERVATION_LIMITS`); actions
index the rows of ``env.unwrapped.task.actions``. ``terminated`` marks the task's own end,
``truncated`` its time limit; extra keyword arguments of ``gymnasium.make`` go to the task
factory. ``reset(options={"start": name})`` starts that episode from one of ``task.STARTS``;
any other option or start is a ValueError naming the valid ones. ``step`` after the episode's
end or before the first ``reset`` raises ``ResetNeeded``, anything after ``close``
``ClosedEnvironmentError``; frame sizes beyond the off-screen buffer are refused at ``make``.

Version history: v0, the first release; bounded observation spaces and registered
``max_episode_steps`` added without a version change (the dynamics are unchanged), and so
were ``reset``'s ``start`` option and ``aipol_mj/ReferenceBicycle-v0``.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium import error, spaces

from aipol_mj import catalog, suite
from aipol_mj.suite import protocol
from aipol_mj.suite.common import flatten_observation
from aipol_mj.suite.environment import camera_names, check_start, has_mjcf, started_from
from aipol_mj.validation import validate_keys

#: The gymnasium ids and their tasks, as the domain registry (`aipol_mj.catalog`) names them.
ENV_IDS = {entry.gym_id: (entry.domain, entry.task) for entry in catalog.TASKS if entry.gym_id}
#: Episode lengths of the ids, in control steps (the tasks' default time limits).
MAX_EPISODE_STEPS = {
    entry.gym_id: entry.episode_steps for entry in catalog.TASKS if entry.gym_id
}
#: (low, high) of the observation entries the physics bounds, per task; others are unbounded.
#: The car: its slide's limits [-1.2, 0.6] plus the soft wall's give (measured <= 0.02 m at
#: full speed); speed: the fastest 'uniform' start's energy plus one pass of the engine's work
#: (2.5 N over 1.8 m) reaches 6.1 m/s at the valley's bottom (measured at most 5.3). The
#: reference bicycle's handlebar is clipped to +-80 degrees by its equations.
OBSERVATION_LIMITS: dict[tuple[str, str], dict[str, tuple[float, float]]] = {
    ("mountain_car", "climb"): {"position": (-1.25, 0.65), "velocity": (-7.0, 7.0)},
    ("pendulum", "swingup"): {"orientation": (-1.0, 1.0)},
    ("reference/bicycle", "balance"): {
        "handlebar": (-80.0 / 180.0 * np.pi, 80.0 / 180.0 * np.pi),
    },
}
#: The keys ``reset(options=...)`` takes.
RESET_OPTIONS = ("start",)


class SuiteEnv(gymnasium.Env):
    """A task of ``aipol_mj.suite.load`` as a gymnasium environment.

    Args:
      domain: A domain of ``aipol_mj.suite``, ``'dm_control/<domain>'`` (dm_control's own
        tasks, `suite.DM_CONTROL_TASKS`) or ``'reference/bicycle'`` (the paper's bicycle,
        which has no MJCF and so no ``render_mode``).
      task: One of its tasks.
      render_mode: None or ``'rgb_array'`` (uint8 frames of shape (height, width, 3)).
      width, height: Frame size of ``render``.
      camera: Name of the MJCF camera ``render`` uses (default: the domain's first, or
        MuJoCo's free camera for a model without one).
      **task_kwargs: Passed to the suite's task factory; ``random`` is replaced by
        ``reset(seed=...)`` seeding.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        domain: str,
        task: str,
        render_mode: str | None = None,
        width: int = 320,
        height: int = 240,
        camera: str | None = None,
        **task_kwargs: Any,
    ) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"Unknown render_mode {render_mode!r}; valid: None, "
                f"{', '.join(map(repr, self.metadata['render_modes']))}."
            )
        self.render_mode = render_mode
        self._env = suite.load(domain, task, task_kwargs=task_kwargs)
        self.task = self._env.task
        self.physics = self._env.physics
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self._env.control_timestep())}
        # The reference tasks are equations, with no MuJoCo model to draw.
        self._mujoco = has_mjcf(self._env)
        self._camera: str | int | None = None
        if self._mujoco:
            visual = self.physics.model.vis.global_
            self._width = _frame_size("width", width, int(visual.offwidth))
            self._height = _frame_size("height", height, int(visual.offheight))
            cameras = camera_names(self.physics)
            self._camera = camera if camera is not None else (cameras[0] if cameras else -1)
            if camera is not None and camera not in cameras:
                raise ValueError(
                    f"Unknown camera {camera!r}; valid: {', '.join(map(repr, cameras))}."
                )
        else:
            if render_mode is not None or camera is not None:
                raise ValueError(
                    f"{domain}/{task} is given by its equations and has no MJCF to render: "
                    "render_mode must be None and camera unset."
                )
            self.metadata["render_modes"] = []

        # The flat observation is the observation spec's entries in key order.
        spec = self._env.observation_spec()
        self.observation_keys = list(spec)
        layout, size = {}, 0
        for key, entry in spec.items():
            width_of = int(np.prod(entry.shape))
            layout[key] = slice(size, size + width_of)
            size += width_of
        low = np.full(size, -np.inf)
        high = np.full(size, np.inf)
        for key, (lower, upper) in OBSERVATION_LIMITS.get((domain, task), {}).items():
            low[layout[key]], high[layout[key]] = lower, upper
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        self.action_space = spaces.Discrete(len(self.task.actions))
        self._steps = 0
        self._needs_reset = True
        self._closed = False

    @property
    def dm_env(self):
        """The underlying dm_env environment: a ``dm_control.rl.control.Environment``, or the
        reference task's own (``aipol_mj.reference.bicycle.BicycleEnv``)."""
        return self._env

    def _check_open(self, method: str) -> None:
        if self._closed:
            raise error.ClosedEnvironmentError(f"{method}() called after close(); make a new env.")

    def _start_of(self, options: Any) -> str | None:
        """The start ``options`` name (None: the env's own), or a ValueError."""
        if options is None:
            return None
        if not isinstance(options, Mapping):
            raise ValueError(f"options must be a dict or None, got {options!r}.")
        validate_keys("reset option", options, RESET_OPTIONS)
        if "start" not in options:
            return None
        start = options["start"]
        if not isinstance(start, str):
            starts = ", ".join(map(repr, self.task.STARTS))
            raise ValueError(f"reset option 'start' must be a start name; valid: {starts}.")
        check_start(self._env, start)
        return start

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._check_open("reset")
        start = self._start_of(options)  # checked before the seed or the physics change
        super().reset(seed=seed)
        if seed is not None:
            # The task draws its start (and its noise) from its own RandomState.
            self.task.random.seed(int(self.np_random.integers(2**31 - 1)))
        if start is None:
            time_step = self._env.reset()
        else:
            with started_from(self._env, start):
                time_step = self._env.reset()
        self._steps = 0
        self._needs_reset = False
        return flatten_observation(time_step.observation), self._info()

    def step(self, action):
        self._check_open("step")
        # Discrete.contains takes True for 1; an action is an index, not a flag.
        if isinstance(action, (bool, np.bool_)) or not self.action_space.contains(action):
            raise ValueError(
                f"Invalid action {action!r}; valid: integers in [0, {self.action_space.n - 1}]."
            )
        if self._needs_reset:
            raise error.ResetNeeded(
                "step() called before reset() or after the episode ended (terminated or "
                "truncated); call reset() first."
            )
        time_step = self._env.step(self.task.actions[int(action)])
        self._steps += 1
        terminated = bool(time_step.last() and time_step.discount == 0.0)
        truncated = bool(time_step.last() and not terminated)
        self._needs_reset = terminated or truncated
        return (
            flatten_observation(time_step.observation),
            float(time_step.reward),
            terminated,
            truncated,
            self._info(),
        )

    def _info(self) -> dict[str, Any]:
        if self._mujoco:
            elapsed = float(self.physics.data.time)
        else:  # the reference simulator keeps no clock
            elapsed = self._steps * float(self._env.control_timestep())
        info: dict[str, Any] = {"time": elapsed}
        success = protocol.success(self.task)
        if success is not None:
            info["success"] = success
        return info

    def render(self):
        self._check_open("render")
        if self.render_mode != "rgb_array":
            return None
        return self.physics.render(self._height, self._width, camera_id=self._camera)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            if self._mujoco:
                self.physics.free()


def _frame_size(name: str, value: Any, limit: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer in [1, {limit}] pixels, got {value!r}.")
    if not 1 <= value <= limit:
        raise ValueError(
            f"{name} must lie in [1, {limit}] pixels (the model's off-screen buffer), "
            f"got {value!r}."
        )
    return int(value)


def register_all() -> None:
    """Registers the ids of ``ENV_IDS`` with gymnasium (idempotent)."""
    for env_id, (domain, task) in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="aipol_mj.gym:SuiteEnv",
                kwargs={"domain": domain, "task": task},
                max_episode_steps=MAX_EPISODE_STEPS[env_id],
            )


register_all()
