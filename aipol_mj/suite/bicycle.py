"""Bicycle domain: keep a MuJoCo model of the Whipple benchmark bicycle upright.

The bicycle (``assets/bicycle.xml``) has the geometry, masses and inertias of the benchmark of
Meijaard, Papadopoulos, Ruina & Schwab (2007): a rear frame with the rider on a free joint, a
front frame on a steering hinge tilted back pi/10, and two wheels that roll on the ground
through frictional contact. Uncontrolled it shows the benchmark's self-stability (stable
between the weave speed, about 4.3 m/s, and the capsize speed, about 6 m/s, unstable below; see
``tests/test_bicycle.py`` and ``benchmarks/bicycle_stability.py``).

The task is the balancing problem of Randlov & Alstrom (1998) as used by LSPI (Lagoudakis &
Parr, 2003) and the AIPoL paper (Sec. 4.3): a rear-wheel drive holds the speed at 10/3.6 m/s,
below the self-stable range, and every 0.01 s the agent picks a handlebar torque T in
{-2, 0, 2} N m and a sideways displacement d in {-0.02, 0, 0.02} m of the rider's centre of
mass; uniform noise in [-0.02, 0.02] m is added to d at every step. The episode fails when the
frame leans more than pi/15 from vertical, and lasts 30,000 steps (300 s) otherwise.

Signs follow the benchmark: lean, steer, torque, rider displacement and heading are positive
to the right (for the heading: clockwise seen from above, from the world x axis).

The rider is a stiff servo on a slide (a time constant of about 4 control steps), whose
position and velocity the observation leaves out by default, as the paper's bicycle state
does. ``observe_rider=True`` adds them (``rider``, ``rider_rate``) to the observation and to
the agent's state features: a deviation from the paper's bicycle (``docs/model_free.md``).
"""

from __future__ import annotations

import collections

import mujoco as mj
import numpy as np
from dm_control.rl import control
from dm_control.utils import containers
from dm_env import specs

from aipol_mj.reference.bicycle import displacement_noise
from aipol_mj.suite import common

SUITE = containers.TaggedTasks()

_CONTROL_TIMESTEP = 0.01  # s
_DEFAULT_TIME_LIMIT = 30_000 * _CONTROL_TIMESTEP  # 300 s
_DEFAULT_SPEED = 10 / 3.6  # m/s
_SPEED_RANGE = (0.5, 10.0)  # m/s, what the drive and the contact model are meant for
_MAX_TILT = np.pi / 15  # rad, the fall
_TORQUE = 2.0  # N m
_DISPLACEMENT = 0.02  # m
_REAR_RADIUS, _FRONT_RADIUS = 0.3, 0.35  # m
# Half-widths of the 'random' start, a box around upright that a controller can still save.
_RANDOM_TILT, _RANDOM_TILT_RATE = 0.05, 0.1  # rad, rad/s
_RANDOM_HANDLEBAR, _RANDOM_HANDLEBAR_RATE = 0.05, 0.2  # rad, rad/s

_LSPI_ACTIONS = np.array(
    [[-_TORQUE, 0.0], [_TORQUE, 0.0], [0.0, -_DISPLACEMENT], [0.0, _DISPLACEMENT], [0.0, 0.0]]
)
_LSPI_NAMES = ("steer_left", "steer_right", "lean_left", "lean_right", "neutral")
_FULL_ACTIONS = np.array(
    [[t, d] for t in (-_TORQUE, 0.0, _TORQUE) for d in (-_DISPLACEMENT, 0.0, _DISPLACEMENT)]
)
_FULL_NAMES = tuple(
    f"steer_{t}_lean_{d}" for t in ("left", "none", "right") for d in ("left", "none", "right")
)
ACTION_SETS = {"lspi": (_LSPI_ACTIONS, _LSPI_NAMES), "full": (_FULL_ACTIONS, _FULL_NAMES)}

# The MJCF sensors the observation is computed from, in the order `lean_steer_state` reads:
# the rear frame's lateral axis (3) and angular velocity (3) in the world frame, the steer angle
# and rate, and the rear hub's velocity (3) in the world frame.
_SENSORS = collections.OrderedDict(
    (name, [(name, None)])
    for name in (
        "rear_frame_yaxis", "rear_frame_angvel", "steer_angle", "steer_rate", "rear_hub_velocity"
    )
)
# With ``observe_rider``: the rider's slide position and velocity, after those (2 more values).
_RIDER_SENSORS = collections.OrderedDict(
    (name, [(name, None)]) for name in ("rider_position", "rider_velocity")
)
_RIDER_KEYS = ("rider", "rider_rate")
# Typical range of the rider's slide (the random rider: 99 % of its steps within 0.014 m and
# 0.58 m/s, at most 0.015 m and 0.74 m/s; the servo's target d + noise is within 0.04 m).
_RIDER_BOUNDS = {"rider": ([-0.02], [0.02]), "rider_rate": ([-0.75], [0.75])}


def get_model_and_assets() -> tuple[str, dict[str, bytes]]:
    """Returns the MJCF text of the domain and its included assets."""
    return common.read_model("bicycle.xml"), common.assets()


@SUITE.add("benchmarking")
def balance(
    time_limit: float = _DEFAULT_TIME_LIMIT,
    start: str = "default",
    actions: str = "lspi",
    speed: float = _DEFAULT_SPEED,
    observe_rider: bool = False,
    random=None,
    environment_kwargs: dict | None = None,
) -> control.Environment:
    """Returns the balancing task: ride straight on at ``speed`` without falling.

    Args:
      time_limit: Episode length in seconds (default 300 s, 30,000 control steps).
      start: ``'default'`` or ``'target'`` (upright, straight, at speed) or ``'random'``.
      actions: ``'lspi'``, the 5 actions of LSPI, or ``'full'``, all 9 (T, d) pairs.
      speed: Forward speed in m/s that the rear-wheel drive holds.
      observe_rider: Whether the observation (and the agent's features) hold the rider's
        slide position and velocity (``rider``, ``rider_rate``); off in the paper's bicycle.
      random: Seed or ``numpy.random.RandomState`` of the starts and the noise on d.
      environment_kwargs: Keyword arguments of ``dm_control.rl.control.Environment``.
    """
    physics = Physics.from_xml_string(*get_model_and_assets())
    task = Balance(
        start=start, actions=actions, speed=speed, observe_rider=observe_rider, random=random
    )
    return common.make_environment(
        physics, task, time_limit, _CONTROL_TIMESTEP, environment_kwargs
    )


def _arctan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """arctan2 through one contiguous loop, so that single states and batches round alike."""
    shape = np.shape(y)
    return np.arctan2(np.ascontiguousarray(y).ravel(), np.ascontiguousarray(x).ravel()).reshape(
        shape
    )


def lean_steer_state(raw: np.ndarray) -> np.ndarray:
    """The observation (..., 6) from the raw sensor values (..., 11) in `_SENSORS` order.

    With the rear frame's orientation written as yaw psi, roll omega, pitch in that order (the
    benchmark's), its lateral axis in the world is (-cos omega sin psi, cos omega cos psi,
    sin omega); omega and psi follow exactly, the forward direction h = (cos psi, sin psi, 0)
    too, and the lean rate is the frame's angular velocity along h (yaw and pitch rates are
    orthogonal to h). Signs are the benchmark's (positive to the right).
    """
    y_x, y_y, y_z = raw[..., 0], raw[..., 1], raw[..., 2]
    cos_tilt = np.sqrt(y_x * y_x + y_y * y_y)
    forward_x, forward_y = y_y / cos_tilt, -y_x / cos_tilt
    out = np.empty(raw.shape[:-1] + (6,))
    out[..., 0] = _arctan2(y_z, cos_tilt)
    out[..., 1] = raw[..., 3] * forward_x + raw[..., 4] * forward_y
    out[..., 2] = raw[..., 6]
    out[..., 3] = raw[..., 7]
    out[..., 4] = raw[..., 8] * forward_x + raw[..., 9] * forward_y
    out[..., 5] = _arctan2(y_x, y_y)
    return out


class BicycleObservation(common.SensorObservation):
    """Lean, steer, speed and heading of the bicycle, computed from its frame sensors.

    The MJCF sensors give the rear frame's lateral axis and angular velocity, not its lean
    angle; `flat` turns them into the observation with `lean_steer_state`. It is a function of
    the sensor values alone, so ``TransitionModel`` (which reads the same sensors from its
    rollouts) predicts the observation of ``env.step`` exactly. With ``observe_rider`` the
    rider's slide position and velocity follow, as their sensors read them.
    """

    KEYS = ("tilt", "tilt_rate", "handlebar", "handlebar_rate", "speed", "heading")

    def __init__(self, model: mj.MjModel, observe_rider: bool = False) -> None:
        super().__init__(model, {**_SENSORS, **(_RIDER_SENSORS if observe_rider else {})})
        self.keys = self.KEYS + (_RIDER_KEYS if observe_rider else ())
        self.layout = collections.OrderedDict(
            (key, slice(i, i + 1)) for i, key in enumerate(self.keys)
        )
        # One step asks for its observation several times (reward, termination, observation).
        self._last_sensors: bytes | None = None
        self._last_observation = np.empty(0)

    @property
    def size(self) -> int:
        return len(self.keys)

    def _state(self, raw: np.ndarray) -> np.ndarray:
        frame = lean_steer_state(raw[..., :11])
        if raw.shape[-1] == 11:
            return frame
        return np.concatenate([frame, raw[..., 11:]], axis=-1)

    def flat(self, sensordata: np.ndarray) -> np.ndarray:
        raw = sensordata[..., self.columns]
        if raw.ndim > 1:
            return self._state(raw)
        key = raw.tobytes()
        if key != self._last_sensors:
            self._last_observation = self._state(raw)
            self._last_sensors = key
        return self._last_observation.copy()


class Physics(common.ReplayablePhysics):
    """Physics of the bicycle, with its lean and steer state as features."""

    #: The sensors' reading as lean and steer, built on first use (per model).
    _observation_map: BicycleObservation | None = None

    def after_reset(self) -> None:
        # dm_control's forward here disables actuation, which leaves the actuators' velocities
        # at zero: the first step would then see the drive's wheel at rest and kick it.
        self.forward()

    def _observation(self) -> np.ndarray:
        if self._observation_map is None:
            self._observation_map = BicycleObservation(self.model.ptr)
        return self._observation_map.flat(self.data.sensordata)

    def tilt(self) -> float:
        """omega, the rear frame's lean from vertical (rad, positive to the right)."""
        return float(self._observation()[0])

    def tilt_rate(self) -> float:
        """d omega / dt (rad/s)."""
        return float(self._observation()[1])

    def handlebar_angle(self) -> float:
        """theta, the steer angle (rad, positive to the right)."""
        return float(self.named.data.qpos["steer"][0])

    def handlebar_rate(self) -> float:
        """d theta / dt (rad/s)."""
        return float(self.named.data.qvel["steer"][0])

    def forward_speed(self) -> float:
        """Speed of the rear hub along the heading (m/s)."""
        return float(self._observation()[4])

    def heading(self) -> float:
        """The rear frame's heading from the world x axis (rad, positive to the right)."""
        return float(self._observation()[5])

    def rider_displacement(self) -> float:
        """The rider's sideways offset from the frame's mid-plane (m, positive to the right)."""
        return float(self.named.data.qpos["rider"][0])

    def rider_rate(self) -> float:
        """The rider's sideways velocity on the slide (m/s, positive to the right)."""
        return float(self.named.data.qvel["rider"][0])

    def has_fallen(self) -> bool:
        """Whether the frame leans more than pi/15 from vertical."""
        return abs(self.tilt()) > _MAX_TILT

    def coast(self) -> None:
        """Switches the handlebar motor and the drive off; the rider's servo holds him still.

        What is left is the uncontrolled bicycle of the benchmark, up to the stiffness of the
        servo (`benchmark_physics` welds the rider instead).
        """
        for name in ("handlebar", "drive"):
            group = int(self.named.model.actuator_group[name])
            self.model.opt.disableactuator |= 1 << group

    def set_rolling_state(
        self,
        tilt: float = 0.0,
        tilt_rate: float = 0.0,
        handlebar: float = 0.0,
        handlebar_rate: float = 0.0,
        speed: float = _DEFAULT_SPEED,
        heading: float = 0.0,
    ) -> None:
        """Puts the bicycle at the origin in a pose and motion that roll without slipping.

        Both tyres touch the ground (the frame's pitch and height are solved for), and the
        velocities meet the benchmark's rolling constraints: the material point of each tyre
        at its contact is at rest, the frame leans at ``tilt_rate`` and the rear hub moves at
        ``speed`` along the heading. The rider is centred and still.
        """
        model, data = self.model.ptr, self.data.ptr
        data.qpos[:] = model.qpos0
        self.named.data.qpos["steer"] = handlebar
        height_pitch = np.zeros(2)
        for _ in range(8):
            residual = self._place(tilt, heading, height_pitch)
            if np.max(np.abs(residual)) < 1e-12:
                break
            jacobian = np.empty((2, 2))
            for i in range(2):
                step = np.zeros(2)
                step[i] = 1e-7
                jacobian[:, i] = (self._place(tilt, heading, height_pitch + step) - residual) / 1e-7
            height_pitch -= np.linalg.solve(jacobian, residual)
        self._place(tilt, heading, height_pitch)

        # Velocities: 6 contact rows + lean rate + speed + steer rate + rider = nv equations.
        nv = model.nv
        rows, targets = [], []
        jacp, jacr = np.empty((3, nv)), np.empty((3, nv))
        for wheel in ("rear_wheel", "front_wheel"):
            point = self._lowest_point(wheel)
            mj.mj_jac(model, data, jacp, None, point, model.body(wheel).id)
            rows.extend(jacp.copy())
            targets.extend([0.0, 0.0, 0.0])
        forward = self._forward()
        frame = model.body("rear_frame").id
        mj.mj_jacBody(model, data, None, jacr, frame)
        rows.append(forward @ jacr)
        targets.append(tilt_rate)
        mj.mj_jac(model, data, jacp, None, data.site("rear_hub").xpos, frame)
        rows.append(forward @ jacp)
        targets.append(speed)
        joint_rates = [("steer", handlebar_rate)]
        if mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, "rider") >= 0:
            joint_rates.append(("rider", 0.0))
        for joint, rate in joint_rates:
            row = np.zeros(nv)
            row[model.joint(joint).dofadr[0]] = 1.0
            rows.append(row)
            targets.append(rate)
        data.qvel[:] = np.linalg.solve(np.array(rows), np.array(targets))
        data.act[:] = 0.0
        mj.mj_forward(model, data)

    def _place(self, tilt: float, heading: float, height_pitch: np.ndarray) -> np.ndarray:
        """Sets the free joint from (height, pitch); returns the tyres' lowest-point heights."""
        # Yaw (to the right: about -z), then roll about the frame's x axis, then pitch about y.
        quaternion = np.array([1.0, 0.0, 0.0, 0.0])
        for axis, angle in (((0, 0, 1), -heading), ((1, 0, 0), tilt), ((0, 1, 0), height_pitch[1])):
            turn = np.empty(4)
            mj.mju_axisAngle2Quat(turn, np.array(axis, dtype=float), angle)
            mj.mju_mulQuat(quaternion, quaternion.copy(), turn)
        self.named.data.qpos["bicycle"] = np.concatenate([[0.0, 0.0, height_pitch[0]], quaternion])
        mj.mj_kinematics(self.model.ptr, self.data.ptr)
        mj.mj_comPos(self.model.ptr, self.data.ptr)
        return np.array([self._lowest_point(w)[2] for w in ("rear_wheel", "front_wheel")])

    def _lowest_point(self, wheel: str) -> np.ndarray:
        """The lowest point of a wheel's rim, taken as a knife-edge disc."""
        radius = _REAR_RADIUS if wheel == "rear_wheel" else _FRONT_RADIUS
        centre = self.named.data.xpos[wheel]
        axle = self.named.data.xmat[wheel].reshape(3, 3)[:, 1]
        down = np.array([0.0, 0.0, -1.0]) - axle * (-axle[2])
        return centre + radius * down / np.linalg.norm(down)

    def _forward(self) -> np.ndarray:
        """The horizontal unit vector of the heading."""
        lateral = self.named.data.xmat["rear_frame"].reshape(3, 3)[:, 1]
        forward = np.array([lateral[1], -lateral[0], 0.0])
        return forward / np.linalg.norm(forward)


class Balance(common.DiscreteActionTask):
    """Ride without falling, with a handlebar torque and the rider's weight shift.

    Observations (radians, metres, seconds; positive to the right): ``tilt`` omega, the rear
    frame's lean from vertical; ``tilt_rate``; ``handlebar`` theta, the steer angle;
    ``handlebar_rate``; ``speed``, forward speed of the rear hub (m/s); ``heading``, the
    direction of travel. Each is an array of shape (1,); the agent's state features are the
    first four, as in LSPI. With ``observe_rider``, two more follow, also features: ``rider``,
    the rider's slide position (m), and ``rider_rate`` (m/s); the mirror negates both.

    Actions (T, d): handlebar torque (N m) and rider displacement (m). ``actions='lspi'``:
    (-2, 0), (2, 0), (0, -0.02), (0, 0.02), (0, 0); ``'full'``: the 9 pairs of
    T in {-2, 0, 2} and d in {-0.02, 0, 0.02}. The rider's servo target is d plus uniform noise
    in [-0.02, 0.02] m drawn every step (``sample_noise``), the task's noise input of
    ``control``. The rear-wheel drive holds the wheel's spin at ``speed`` / 0.3 m.

    Reward 1 per step while |omega| <= pi/15. A step that ends beyond it gets 0 and ends the
    episode with discount 0. Starts: ``'default'`` and ``'target'`` upright and straight at
    speed; ``'random'`` omega, its rate, theta and its rate uniform in +-0.05 rad,
    +-0.1 rad/s, +-0.05 rad, +-0.2 rad/s, rolling without slip.
    """

    STARTS = {"default": "_start_upright", "target": "_start_upright", "random": "_start_random"}
    # Which sensors each observation entry is computed from (see `BicycleObservation`).
    OBSERVATIONS = collections.OrderedDict(
        tilt=[("rear_frame_yaxis", None)],
        tilt_rate=[("rear_frame_yaxis", None), ("rear_frame_angvel", None)],
        handlebar=[("steer_angle", None)],
        handlebar_rate=[("steer_rate", None)],
        speed=[("rear_frame_yaxis", None), ("rear_hub_velocity", None)],
        heading=[("rear_frame_yaxis", None)],
    )
    OBSERVATION_BOUNDS = {
        "tilt": ([-_MAX_TILT], [_MAX_TILT]),
        "tilt_rate": ([-1.5], [1.5]),
        "handlebar": ([-0.5], [0.5]),
        "handlebar_rate": ([-2.0], [2.0]),
        "speed": ([0.9 * _DEFAULT_SPEED], [1.1 * _DEFAULT_SPEED]),
        "heading": ([-np.pi], [np.pi]),
    }
    FEATURE_KEYS = ("tilt", "tilt_rate", "handlebar", "handlebar_rate")
    # Left-right mirror: lean, steer and heading change sign, the speed does not.
    OBSERVATION_SYMMETRY = {
        "tilt": [-1.0], "tilt_rate": [-1.0], "handlebar": [-1.0], "handlebar_rate": [-1.0],
        "speed": [1.0], "heading": [-1.0],
    }
    noise_dim = 1

    def __init__(
        self,
        start: str = "default",
        actions: str = "lspi",
        speed: float = _DEFAULT_SPEED,
        observe_rider: bool = False,
        random=None,
    ) -> None:
        common.validate_choice("actions", actions, tuple(ACTION_SETS))
        self.observe_rider = common.validate_bool("observe_rider", observe_rider)
        action_set, names = ACTION_SETS[actions]
        low, high = _SPEED_RANGE
        speed = common.validate_number("speed", speed, low, high, unit="m/s")
        super().__init__(actions=action_set, start=start, random=random)
        self.action_set = actions
        self.ACTION_NAMES = names
        self.speed = float(speed)
        self.OBSERVATION_BOUNDS = {
            **type(self).OBSERVATION_BOUNDS,
            "speed": ([0.9 * self.speed], [1.1 * self.speed]),
        }
        if self.observe_rider:
            self._observe_rider()

    def _observe_rider(self) -> None:
        """The rider's slide in the observation, the features and the mirror (per instance)."""
        self.OBSERVATIONS = collections.OrderedDict(
            **type(self).OBSERVATIONS,
            rider=[("rider_position", None)], rider_rate=[("rider_velocity", None)],
        )
        self.OBSERVATION_BOUNDS = {**self.OBSERVATION_BOUNDS, **_RIDER_BOUNDS}
        self.FEATURE_KEYS = type(self).FEATURE_KEYS + _RIDER_KEYS
        # The rider's slide points to the right, as the lean: the mirror negates it too.
        self.OBSERVATION_SYMMETRY = {
            **type(self).OBSERVATION_SYMMETRY, "rider": [-1.0], "rider_rate": [-1.0],
        }

    def sensor_observation(self, physics) -> BicycleObservation:
        if self._sensor_observation is None:
            self._sensor_observation = BicycleObservation(physics.model.ptr, self.observe_rider)
        return self._sensor_observation

    def action_spec(self, physics) -> specs.BoundedArray:
        return specs.BoundedArray(
            shape=(2,),
            dtype=float,
            minimum=[-_TORQUE, -_DISPLACEMENT],
            maximum=[_TORQUE, _DISPLACEMENT],
            name="handlebar_torque,rider_displacement",
        )

    # Controls and noise -------------------------------------------------------------------

    def sample_noise(self, size: int | tuple[int, ...] = ()) -> np.ndarray:
        return displacement_noise(self.random, size)

    def control(self, actions: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
        """Returns ``data.ctrl`` (..., 3): torque, rider target d + noise, drive spin rate."""
        actions = np.asarray(actions, dtype=float)
        if actions.ndim < 1 or actions.shape[-1] != 2:
            raise ValueError(f"actions must have shape (..., 2) (T, d), got {actions.shape}.")
        batch = actions.shape[:-1]
        noise = np.zeros(batch + (1,)) if noise is None else np.asarray(noise, dtype=float)
        if noise.shape != batch + (1,):
            raise ValueError(
                f"noise must have shape {batch + (1,)} (actions' leading shape, noise_dim 1), "
                f"got {noise.shape}."
            )
        ctrl = np.empty(batch + (3,))
        ctrl[..., 0] = actions[..., 0]
        ctrl[..., 1] = actions[..., 1] + noise[..., 0]
        ctrl[..., 2] = self.speed / _REAR_RADIUS
        return ctrl

    # Starts --------------------------------------------------------------------------------

    def _start_upright(self, physics: Physics) -> None:
        physics.set_rolling_state(speed=self.speed)

    def _start_random(self, physics: Physics) -> None:
        uniform = self.random.uniform
        physics.set_rolling_state(
            tilt=uniform(-_RANDOM_TILT, _RANDOM_TILT),
            tilt_rate=uniform(-_RANDOM_TILT_RATE, _RANDOM_TILT_RATE),
            handlebar=uniform(-_RANDOM_HANDLEBAR, _RANDOM_HANDLEBAR),
            handlebar_rate=uniform(-_RANDOM_HANDLEBAR_RATE, _RANDOM_HANDLEBAR_RATE),
            speed=self.speed,
        )

    def initialize_episode(self, physics: Physics) -> None:
        physics.named.data.ctrl["drive"] = self.speed / _REAR_RADIUS
        super().initialize_episode(physics)

    # Episode logic -------------------------------------------------------------------------

    def failed(self, observations: np.ndarray) -> np.ndarray:
        return np.abs(np.asarray(observations)[..., 0]) > _MAX_TILT

    def get_reward(self, physics: Physics) -> float:
        return float(not self.failed(self.flat_observation(physics)))


def benchmark_physics(timestep: float | None = None) -> Physics:
    """The uncontrolled benchmark bicycle: this domain's model with the rider welded, no motors.

    The slide joint of the rider and every actuator are removed, which leaves the benchmark's
    four rigid bodies. ``timestep`` (s) replaces the model's, with the contacts' time constant
    kept at twice the timestep.
    """
    xml, assets = get_model_and_assets()
    spec = mj.MjSpec.from_string(xml, include=assets)
    rider = [spec.sensor("rider_position"), spec.sensor("rider_velocity"), spec.joint("rider")]
    for element in [*spec.actuators, *rider]:
        spec.delete(element)
    spec.compile()
    physics = Physics.from_xml_string(spec.to_xml(), assets)
    if timestep is not None:
        timestep = common.validate_number("timestep", timestep, 0.0, low_open=True, unit="s")
        model = physics.model
        scale = timestep / model.opt.timestep
        model.opt.timestep = timestep
        contact = model.geom_contype.astype(bool) | model.geom_conaffinity.astype(bool)
        model.geom_solref[contact, 0] *= scale
    return physics


def lean_steer_eigenvalues(speed: float, physics: Physics | None = None) -> np.ndarray:
    """Eigenvalues (1/s) of the uncontrolled bicycle's lean and steer motion at ``speed`` (m/s).

    The linearization is MuJoCo's own (``mjd_transitionFD``) about straight, upright rolling
    of ``physics`` (default: `benchmark_physics`); each eigenvalue z of the discrete-time
    transition matrix gives log(z) / timestep. Kept are the lateral modes, for the benchmark
    bicycle weave, capsize and castor (Meijaard et al. 2007, Sec. 7), sorted by real part,
    without the tyres' stiff lateral contact modes; a mode within 0.01/s of zero cannot be told
    from the neutral ones (heading, lateral position) and is left out.
    """
    physics = benchmark_physics() if physics is None else physics
    physics.set_rolling_state(speed=speed)
    physics.step(int(round(0.2 / physics.timestep())))  # let the tyres settle into the floor
    model, data = physics.model.ptr, physics.data.ptr
    n = 2 * model.nv + model.na
    transition = np.zeros((n, n))
    mj.mjd_transitionFD(model, data, 1e-6, True, transition, None, None, None)
    values, vectors = np.linalg.eig(transition)
    rates = np.log(values.astype(complex)) / model.opt.timestep
    # By left-right symmetry the lean and steer modes move only the lateral velocities (the
    # free joint's y, roll and yaw, and the steer); the contacts' stiff modes and the neutral
    # modes of speed and wheel angles only the others.
    free, steer = model.joint("bicycle").dofadr[0], model.joint("steer").dofadr[0]
    lateral = model.nv + np.array([free + 1, free + 3, free + 5, steer])
    velocity = np.abs(vectors[model.nv :])
    share = np.abs(vectors[lateral]).sum(axis=0) / np.maximum(velocity.sum(axis=0), 1e-300)
    # Modes faster than the timestep resolves are the tyres' lateral contact stiffness.
    resolved = np.abs(rates) * model.opt.timestep < 0.5
    keep = (np.abs(rates) > 1e-2) & resolved & (share > 0.5)
    return np.sort_complex(rates[keep])
