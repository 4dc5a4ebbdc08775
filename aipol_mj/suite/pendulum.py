"""Swing-up pendulum domain: an under-actuated pole must be swung up and balanced.

As in Guez et al. (2014) and the AIPoL paper (Sec. 4.4): state (theta, theta_dot) with theta = 0
upright, three actions (-u, 0, +u) with u = 0.2 m g l, too weak to lift the pole directly. The
episode is up when |theta| < pi/4 for 3 consecutive control steps (0.05 s each); it lasts 20 s
and goes on after success, unless ``stop_on_success``. A run succeeds when it ends in such an
up run: up, and staying up to the episode's end, however it began (a start that is up but too
fast to hold may fall, swing round and come up again).
"""

from __future__ import annotations

import collections

import numpy as np
from dm_control.rl import control
from dm_control.utils import containers

from aipol_mj.suite import common

SUITE = containers.TaggedTasks()

_CONTROL_TIMESTEP = 0.05  # s
_DEFAULT_TIME_LIMIT = 20.0  # s
_UP_ANGLE = np.pi / 4
_UP_STEPS = 3  # consecutive control steps within _UP_ANGLE that count as success
_MAX_SPEED = 10.0  # rad/s, bound of |theta_dot| for 'uniform' starts and feature scaling
_TARGET_PERTURBATION = 1e-3  # rad, so that a neutral pendulum leaves the upright equilibrium


def get_model_and_assets() -> tuple[str, dict[str, bytes]]:
    """Returns the MJCF text of the domain and its included assets."""
    return common.read_model("pendulum.xml"), common.assets()


@SUITE.add("benchmarking")
def swingup(
    time_limit: float = _DEFAULT_TIME_LIMIT,
    start: str = "default",
    stop_on_success: bool = False,
    random=None,
    environment_kwargs: dict | None = None,
) -> control.Environment:
    """Returns the swing-up task: from hanging at rest, reach and hold the upright state."""
    physics = Physics.from_xml_string(*get_model_and_assets())
    task = SwingUp(start=start, stop_on_success=stop_on_success, random=random)
    return common.make_environment(
        physics, task, time_limit, _CONTROL_TIMESTEP, environment_kwargs
    )


class Physics(common.ReplayablePhysics):
    """Physics of the pendulum, with its angle as features."""

    def angle(self) -> float:
        """theta in [-pi, pi), 0 upright."""
        return float(np.angle(np.exp(1j * self.named.data.qpos["hinge"][0])))

    def angular_velocity(self) -> float:
        return float(self.named.data.qvel["hinge"][0])

    def is_up(self) -> bool:
        """Whether |theta| < pi/4, the paper's up-state."""
        return bool(abs(self.angle()) < _UP_ANGLE)

    def set_angle(self, theta: float, theta_dot: float = 0.0) -> None:
        self.named.data.qpos["hinge"] = theta
        self.named.data.qvel["hinge"] = theta_dot


class SwingUp(common.DiscreteActionTask):
    """Swing the pole up and keep it there.

    Observations: ``orientation`` (cos theta, sin theta), ``velocity`` (theta_dot, rad/s) and
    ``angle`` (the hinge angle, unwrapped: it counts full turns). Actions: torque -u, 0, +u.
    Reward 1 while |theta| < pi/4, else 0. ``task.success`` turns True once the pole has been up
    for ``up_steps`` (3) consecutive control steps (the paper's success, which
    ``stop_on_success`` ends the episode on); ``task.steps_up`` counts the current run of up
    steps, the start included, so a run ending with ``steps_up >= up_steps`` ended up and
    stayed there (the evaluation's criterion).
    Starts: ``'default'`` hanging at rest; ``'target'`` upright at rest plus a seeded perturbation
    of 1e-3 rad; ``'uniform'`` theta ~ U[-pi, pi), theta_dot ~ U[-10, 10].
    """

    STARTS = {"default": "_start_default", "target": "_start_target", "uniform": "_start_uniform"}
    OBSERVATIONS = collections.OrderedDict(
        orientation=[("pole_axis", (2, 0))],
        velocity=[("angular_velocity", None)],
        angle=[("angle", None)],
    )
    OBSERVATION_BOUNDS = {
        "orientation": ([-1.0, -1.0], [1.0, 1.0]),
        "velocity": ([-_MAX_SPEED], [_MAX_SPEED]),
        "angle": ([-np.pi], [np.pi]),
    }
    FEATURE_KEYS = ("orientation", "velocity")
    # Mirror about the vertical: theta -> -theta (cos kept, sin negated), and its rate.
    OBSERVATION_SYMMETRY = {"orientation": [1.0, -1.0], "velocity": [-1.0], "angle": [-1.0]}
    ANGLE_KEYS = ("orientation",)  # (cos theta, sin theta): the paper's theta
    ACTION_NAMES = ("negative", "neutral", "positive")
    up_steps = _UP_STEPS

    def __init__(self, start: str = "default", stop_on_success: bool = False, random=None):
        super().__init__(actions=[[-1.0], [0.0], [1.0]], start=start, random=random)
        self.stop_on_success = common.validate_bool("stop_on_success", stop_on_success)
        self.steps_up = 0
        self.success = False

    def initialize_episode(self, physics: Physics) -> None:
        self.steps_up = 0
        self.success = False
        super().initialize_episode(physics)

    def _start_default(self, physics: Physics) -> None:
        physics.set_angle(np.pi)

    def _start_target(self, physics: Physics) -> None:
        sign = self.random.choice([-1.0, 1.0])
        physics.set_angle(sign * _TARGET_PERTURBATION * self.random.uniform(0.5, 1.0))

    def _start_uniform(self, physics: Physics) -> None:
        physics.set_angle(
            self.random.uniform(-np.pi, np.pi), self.random.uniform(-_MAX_SPEED, _MAX_SPEED)
        )

    def after_step(self, physics: Physics) -> None:
        self.steps_up = self.steps_up + 1 if physics.is_up() else 0
        self.success = self.success or self.steps_up >= self.up_steps
        super().after_step(physics)

    def up(self, observations: np.ndarray) -> np.ndarray:
        """Whether each flat observation is in the up-state (cos theta > cos pi/4)."""
        return np.asarray(observations)[..., 0] > np.cos(_UP_ANGLE)

    def get_termination(self, physics: Physics) -> float | None:
        if self.stop_on_success and self.success:
            return 0.0
        return None

    def get_reward(self, physics: Physics) -> float:
        return float(physics.is_up())
