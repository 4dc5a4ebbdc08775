"""Mountain car domain: an under-powered car in a valley must rock its way to the hilltop.

The track is z = A sin(3x), A = 0.25 m, x in [-1.2, 0.6]; see ``assets/mountain_car.xml`` for the
linkage that holds the car on it under MuJoCo's gravity. The goal is x >= 0.5 (the episode ends
there with discount 0). The engine pushes along x with at most 2.5 N (the gear of its motor),
too little to climb the hill from rest: the car has to swing back and forth to gain energy, as
in Sutton (1996) and gymnasium's MountainCar-v0.

Friction (task kwarg, default 0.01) is the fraction of its speed the car loses per control step to
viscous damping. With speed decaying as exp(-b t / m) under a damping force -b v, losing the
fraction f over one control step dt means ``b = -m ln(1 - f) / dt``, set as the damping of both
slide joints (so the force is -b times the velocity vector, along the track).
"""

from __future__ import annotations

import collections

import numpy as np
from dm_control.rl import control
from dm_control.utils import containers

from aipol_mj.suite import common

SUITE = containers.TaggedTasks()

_AMPLITUDE = 0.25  # m, track height z = A sin(3x)
_X_MIN, _X_MAX, _GOAL_X = -1.2, 0.6, 0.5
_START_LOW, _START_HIGH = -0.6, -0.4
_MAX_SPEED = 3.5  # m/s, bound of |dx/dt| for 'uniform' starts and feature scaling
_CONTROL_TIMESTEP = 0.02  # s
_DEFAULT_TIME_LIMIT = 1000 * _CONTROL_TIMESTEP  # 1,000 control steps
_FRICTION_RANGE = (0.0, 0.05)
_DEFAULT_FRICTION = 0.01


def get_model_and_assets() -> tuple[str, dict[str, bytes]]:
    """Returns the MJCF text of the domain and its included assets."""
    return common.read_model("mountain_car.xml"), common.assets()


@SUITE.add("benchmarking")
def climb(
    time_limit: float = _DEFAULT_TIME_LIMIT,
    friction: float = _DEFAULT_FRICTION,
    start: str = "default",
    random=None,
    environment_kwargs: dict | None = None,
) -> control.Environment:
    """Returns the mountain car task: reach x >= 0.5 from the valley."""
    physics = Physics.from_xml_string(*get_model_and_assets())
    task = Climb(friction=friction, start=start, random=random)
    return common.make_environment(
        physics, task, time_limit, _CONTROL_TIMESTEP, environment_kwargs
    )


class Physics(common.ReplayablePhysics):
    """Physics of the mountain car, with the car's track coordinates as features."""

    def position(self) -> float:
        """The car's position x along the horizontal axis, in metres."""
        return float(self.named.data.qpos["x"][0])

    def velocity(self) -> float:
        """The car's horizontal velocity dx/dt, in m/s."""
        return float(self.named.data.qvel["x"][0])

    def height(self) -> float:
        """The car's height z on the track, in metres."""
        return float(self.named.data.qpos["z"][0])

    def set_track_state(self, x: float, dx: float) -> None:
        """Puts the car at x with velocity dx, and the linkage where the track wants it."""
        qpos, qvel = self.named.data.qpos, self.named.data.qvel
        qpos["x"], qvel["x"] = x, dx
        qpos["z"], qvel["z"] = _AMPLITUDE * np.sin(3 * x), 3 * _AMPLITUDE * np.cos(3 * x) * dx
        qpos["crank"], qvel["crank"] = 3 * x, 3 * dx
        qpos["slot"] = _AMPLITUDE * np.cos(3 * x) - x - _AMPLITUDE
        qvel["slot"] = -3 * _AMPLITUDE * np.sin(3 * x) * dx - dx

    def set_friction(self, friction: float, control_timestep: float) -> None:
        """Sets the slides' damping so the car loses ``friction`` of its speed per control step."""
        mass = float(self.named.model.body_subtreemass["carriage"])
        damping = -mass * np.log1p(-friction) / control_timestep
        self.named.model.dof_damping["x"] = damping
        self.named.model.dof_damping["z"] = damping


class Climb(common.DiscreteActionTask):
    """Drive the car from the valley to the flag at x = 0.5.

    Observations: ``position`` (x, m) and ``velocity`` (dx/dt, m/s). Actions: backward, neutral,
    forward (engine control -1, 0, +1). Reward 1 on reaching the goal, 0 otherwise.
    Starts: ``'default'`` x ~ U[-0.6, -0.4] at rest; ``'target'`` at rest at x = 0.5 on the
    hilltop, on the downhill side of the crest, so a neutral car rolls back into the valley;
    ``'uniform'`` x ~ U[-1.2, 0.5), dx/dt ~ U[-3.5, 3.5].
    """

    STARTS = {"default": "_start_default", "target": "_start_target", "uniform": "_start_uniform"}
    OBSERVATIONS = collections.OrderedDict(
        position=[("position", None)], velocity=[("velocity", None)]
    )
    OBSERVATION_BOUNDS = {
        "position": ([_X_MIN], [_X_MAX]),
        "velocity": ([-_MAX_SPEED], [_MAX_SPEED]),
    }
    FEATURE_KEYS = ("position", "velocity")
    ACTION_NAMES = ("backward", "neutral", "forward")

    def __init__(self, friction: float = _DEFAULT_FRICTION, start: str = "default", random=None):
        low, high = _FRICTION_RANGE
        friction = common.validate_number(
            "friction", friction, low, high, unit="(speed lost per control step)"
        )
        super().__init__(actions=[[-1.0], [0.0], [1.0]], start=start, random=random)
        self.friction = friction

    def initialize_episode(self, physics: Physics) -> None:
        physics.set_friction(self.friction, _CONTROL_TIMESTEP)
        super().initialize_episode(physics)

    def _start_default(self, physics: Physics) -> None:
        physics.set_track_state(self.random.uniform(_START_LOW, _START_HIGH), 0.0)

    def _start_target(self, physics: Physics) -> None:
        physics.set_track_state(_GOAL_X, 0.0)

    def _start_uniform(self, physics: Physics) -> None:
        x = self.random.uniform(_X_MIN, _GOAL_X)
        physics.set_track_state(x, self.random.uniform(-_MAX_SPEED, _MAX_SPEED))

    def goal_reached(self, observations: np.ndarray) -> np.ndarray:
        return np.asarray(observations)[..., 0] >= _GOAL_X

    def get_reward(self, physics: Physics) -> float:
        return float(physics.position() >= _GOAL_X)
