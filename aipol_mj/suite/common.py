"""Machinery shared by the domains: MJCF assets, sensor observations, discrete-action tasks.

A task of this suite offers the agent what AIPoL and SARSA need, through its public surface:

- ``task.actions``: the discrete action set, shape (n_actions, action_dim), in the units of the
  (continuous, bounded) dm_env action spec;
- ``task_kwargs['start']``: named start distributions; ``'target'`` puts the system in its goal
  state, where counter-demonstrations begin;
- observations read only from MJCF sensors of the position and velocity stages, so that a
  batched ``mujoco.rollout`` reads exactly what ``env.step`` returns (see ``aipol_mj.model``);
- ``task.control(actions, noise)``, the map from actions (plus explicit task noise) to
  ``data.ctrl``, and ``task.goal_reached`` / ``task.failed``, vectorised over observation arrays.
"""

from __future__ import annotations

import collections
import importlib
import importlib.util
import inspect
import numbers
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_control.suite import base

from aipol_mj.validation import validate_bool, validate_choice, validate_keys, validate_number

_COMMON_INCLUDES = ("common/materials.xml", "common/skybox.xml", "common/visual.xml")
_INTEGRATION_STATE = int(mujoco.mjtState.mjSTATE_INTEGRATION)


_loaded_before_gl = False


def _mesa_llvm_loaded() -> bool:
    """Whether an LLVM is mapped in this process (True where that cannot be read: not Linux,
    where the clash is not known, so that nothing is loaded there)."""
    try:
        with open("/proc/self/maps") as maps:
            return "libLLVM" in maps.read()
    except OSError:
        return True


def load_before_gl() -> None:
    """Loads triton (PyPI torch's compiler, with its own LLVM) before the first OpenGL context.

    Mesa's software EGL loads its LLVM at the first render; a triton loaded after it (torch's
    ``torch._dynamo``, imported by ``torch.optim``, say by building an SB3 PPO) crashes the
    process with SIGSEGV. Loaded first, both work. Once per process, before any render; free
    where triton is not installed (one ``find_spec``); nothing where Mesa's LLVM is already
    loaded (``MUJOCO_GL=egl`` set before dm_control was imported), since loading triton then
    is the crash itself: import ``torch._dynamo`` before ``aipol_mj.suite`` there.
    """
    global _loaded_before_gl
    if _loaded_before_gl:
        return
    _loaded_before_gl = True
    if "triton" in sys.modules or importlib.util.find_spec("triton") is None:
        return
    if _mesa_llvm_loaded():
        return
    try:
        importlib.import_module("triton")
    except Exception:  # noqa: BLE001  a broken triton install is torch's problem, not a render's
        pass


class ReplayablePhysics(dm_mujoco.Physics):
    """dm_control's Physics whose ``get_state`` and ``set_state`` replay a simulation exactly.

    dm_control's state is qpos, qvel and act; the next step also depends on the time, the
    constraint solver's warm start (``qacc_warmstart``) and the controls, so replaying from it
    differs in the last bits (about 1e-16 on the mountain car, 1e-14 on the bicycle). Here
    ``get_state()`` is MuJoCo's full integration state (``mjSTATE_INTEGRATION``, as
    ``aipol_mj.model.TransitionModel.get_state``), and putting it back with ``set_state``
    inside ``physics.reset_context()`` (or followed by ``physics.forward()``, which
    dm_control's step expects after any change of state) makes the following steps bit for
    bit those of the original. ``set_state`` still takes dm_control's shorter vector, and
    both take dm_control's ``sig`` (an ``mjtState`` bit set).
    """

    def render(self, *args, **kwargs) -> np.ndarray:
        """dm_control's ``render``, once triton is loaded before the first OpenGL context
        (`load_before_gl`)."""
        load_before_gl()
        return super().render(*args, **kwargs)

    def _legacy_size(self) -> int:
        return sum(item.size for item in self._physics_state_items())

    def get_state(self, sig: int | None = None) -> np.ndarray:
        """The state ``sig`` (default: ``mjSTATE_INTEGRATION``) as a new float64 vector."""
        sig = _INTEGRATION_STATE if sig is None else int(sig)
        state = np.empty(mujoco.mj_stateSize(self.model.ptr, sig))
        mujoco.mj_getState(self.model.ptr, self.data.ptr, state, sig)
        return state

    def set_state(self, physics_state: np.ndarray, sig: int | None = None) -> None:
        """Puts back a `get_state` vector (or dm_control's qpos, qvel and act, or the state
        ``sig``); a ValueError names the sizes taken."""
        state = np.asarray(physics_state, dtype=np.float64)
        if sig is None:
            full = mujoco.mj_stateSize(self.model.ptr, _INTEGRATION_STATE)
            legacy = self._legacy_size()
            if state.shape == (legacy,):
                super().set_state(state)  # dm_control's layout: qpos, qvel, act
                return
            if state.shape != (full,):
                raise ValueError(
                    f"physics_state must have shape ({full},) (get_state: mjSTATE_INTEGRATION) "
                    f"or ({legacy},) (qpos, qvel, act), got {state.shape}."
                )
            sig = _INTEGRATION_STATE
        else:
            size = mujoco.mj_stateSize(self.model.ptr, int(sig))
            if state.shape != (size,):
                raise ValueError(
                    f"physics_state must have shape ({size},) for sig={sig}, got {state.shape}."
                )
        mujoco.mj_setState(self.model.ptr, self.data.ptr, np.ascontiguousarray(state), int(sig))


def assets_dir() -> Path:
    """The folder of the MJCF models: ``aipol_mj/assets`` in a wheel, ``assets/`` in a checkout."""
    package = Path(__file__).resolve().parents[1]
    for candidate in (package / "assets", package.parent / "assets"):
        if (candidate / "common").is_dir():
            return candidate
    raise FileNotFoundError(f"No MJCF assets next to {package}; reinstall aipol_mj.")


def read_model(filename: str) -> str:
    """Returns the text of the MJCF file ``filename`` shipped in ``assets/``."""
    return (assets_dir() / filename).read_text()


def assets() -> dict[str, bytes]:
    """Returns the shared include files, keyed as the domain XMLs reference them."""
    root = assets_dir()
    return {name: (root / name).read_bytes() for name in _COMMON_INCLUDES}


def flatten_observation(observation: Mapping[str, np.ndarray] | np.ndarray) -> np.ndarray:
    """The flat float vector of a dm_control observation (entries in key order), or of a vector."""
    if isinstance(observation, Mapping):
        return np.concatenate([np.ravel(value) for value in observation.values()]).astype(float)
    return np.asarray(observation, dtype=float).ravel()


def validate_random(random: Any) -> Any:
    """Returns ``random`` if dm_control can seed a task with it, else raises a ValueError.

    Valid: None, an integer seed in [0, 2**32) or a ``numpy.random.RandomState``.
    """
    if random is None or isinstance(random, np.random.RandomState):
        return random
    if (
        isinstance(random, (bool, np.bool_))
        or not isinstance(random, numbers.Integral)
        or not 0 <= random < 2**32
    ):
        raise ValueError(
            f"random must be None, an integer seed in [0, 2**32) or a numpy RandomState, "
            f"got {random!r}."
        )
    return int(random)


# Options of dm_control's Environment a task factory leaves to its caller; the time limit and
# the control timestep are the factory's own arguments (n_sub_steps would contradict them).
_ENVIRONMENT_OPTIONS = tuple(
    name
    for name in inspect.signature(control.Environment.__init__).parameters
    if name not in ("self", "physics", "task", "time_limit", "control_timestep", "n_sub_steps")
)


def check_environment_kwargs(environment_kwargs: Mapping[str, Any] | None) -> dict[str, Any]:
    """The options of dm_control's Environment a task factory takes, checked; {} for None."""
    if environment_kwargs is None:
        return {}
    validate_keys("environment_kwargs", environment_kwargs, _ENVIRONMENT_OPTIONS)
    for name, value in environment_kwargs.items():
        validate_bool(f"environment_kwargs[{name!r}]", value)
    return dict(environment_kwargs)


def make_environment(
    physics: Any,
    task: base.Task,
    time_limit: Any,
    control_timestep: float,
    environment_kwargs: Mapping[str, Any] | None = None,
) -> control.Environment:
    """``control.Environment(physics, task, ...)`` once the time limit and options are checked.

    ``time_limit`` must cover at least one control step (``inf``: no limit, as dm_control).
    """
    time_limit = validate_number(
        "time_limit", time_limit, control_timestep, allow_inf=True,
        unit="s (one control step at least; inf: no limit)",
    )
    environment_kwargs = check_environment_kwargs(environment_kwargs)
    return control.Environment(
        physics,
        task,
        time_limit=time_limit,
        control_timestep=control_timestep,
        **environment_kwargs,
    )


class SensorObservation:
    """Maps ``data.sensordata`` to the flat observation vector and back to an OrderedDict.

    ``spec`` maps each observation key to a list of ``(sensor_name, components)``; ``components``
    selects entries of that sensor's output (``None``: all of them). The flat vector is the
    concatenation in key order, which is also the order of dm_control's ``flatten_observation``.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        spec: Mapping[str, Sequence[tuple[str, Sequence[int] | None]]],
    ) -> None:
        columns: list[int] = []
        self.layout: collections.OrderedDict[str, slice] = collections.OrderedDict()
        for key, sensors in spec.items():
            start = len(columns)
            for sensor_name, components in sensors:
                sensor = model.sensor(sensor_name)
                if int(sensor.needstage[0]) > int(mujoco.mjtStage.mjSTAGE_VEL):
                    raise ValueError(
                        f"Sensor {sensor_name!r} needs the acceleration stage; observations "
                        "must come from position or velocity sensors to be exact in rollouts."
                    )
                adr, dim = int(sensor.adr[0]), int(sensor.dim[0])
                picked = range(dim) if components is None else components
                columns.extend(adr + c for c in picked)
            self.layout[key] = slice(start, len(columns))
        self.columns = np.asarray(columns, dtype=np.intp)

    @property
    def size(self) -> int:
        return len(self.columns)

    def flat(self, sensordata: np.ndarray) -> np.ndarray:
        """Returns observation vectors (..., size) from sensordata (..., nsensordata)."""
        return sensordata[..., self.columns]

    def as_dict(self, flat: np.ndarray) -> collections.OrderedDict[str, np.ndarray]:
        return collections.OrderedDict((k, flat[..., s].copy()) for k, s in self.layout.items())


class DiscreteActionTask(base.Task):
    """A task with a discrete action set, named starts and sensor-only observations.

    Subclasses define ``STARTS`` (start name -> method name), ``OBSERVATIONS`` (the spec of
    `SensorObservation`), ``ACTIONS`` (n_actions, action_dim) and the episode logic.
    """

    STARTS: Mapping[str, str] = {}
    OBSERVATIONS: Mapping[str, Sequence[tuple[str, Sequence[int] | None]]] = {}
    #: Observation key -> (low, high) of its entries, see `observation_bounds`.
    OBSERVATION_BOUNDS: Mapping[str, tuple[Sequence[float], Sequence[float]]] = {}
    #: Observation keys an agent should use as state features (angles as cos/sin rather than
    #: raw angles, say); empty means all of them.
    FEATURE_KEYS: Sequence[str] = ()
    #: Observation keys that hold an angle as (cos, sin), read back as the angle in rad by
    #: the agent's 'paper' feature units.
    ANGLE_KEYS: Sequence[str] = ()
    ACTION_NAMES: Sequence[str] = ()
    #: Observation key -> signs (+1 or -1 per entry) of a state symmetry: negating those
    #: entries maps every trajectory to another one of the task (mirrored actions). Empty:
    #: no symmetry declared. See `observation_symmetry`.
    OBSERVATION_SYMMETRY: Mapping[str, Sequence[float]] = {}
    #: Width of the explicit per-step noise vector the task adds to its controls (0: none).
    noise_dim: int = 0

    def __init__(self, actions: np.ndarray, start: str = "default", random=None) -> None:
        super().__init__(random=validate_random(random))
        self.start = validate_choice("start", start, tuple(self.STARTS))
        self._actions = np.array(actions, dtype=float)
        self._actions.setflags(write=False)
        self._sensor_observation: SensorObservation | None = None

    @property
    def actions(self) -> np.ndarray:
        """The discrete action set, shape (n_actions, action_dim), in action-spec units."""
        return self._actions

    def sensor_observation(self, physics) -> SensorObservation:
        """The sensor-to-observation map of this task on ``physics`` (built once)."""
        if self._sensor_observation is None:
            self._sensor_observation = SensorObservation(physics.model.ptr, self.OBSERVATIONS)
        return self._sensor_observation

    def get_observation(self, physics) -> collections.OrderedDict[str, np.ndarray]:
        mapping = self.sensor_observation(physics)
        return mapping.as_dict(mapping.flat(physics.data.sensordata))

    # Controls and noise -------------------------------------------------------------------

    def sample_noise(self, size: int | tuple[int, ...] = ()) -> np.ndarray:
        """Draws the task's per-step noise from its seeded generator, shape (*size, noise_dim)."""
        size = (size,) if isinstance(size, int) else tuple(size)
        return np.zeros(size + (self.noise_dim,))

    def control(self, actions: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
        """Returns ``data.ctrl`` for actions (..., action_dim) and noise (..., noise_dim)."""
        return np.asarray(actions, dtype=float)

    def before_step(self, action, physics) -> None:
        action = np.asarray(action, dtype=float)
        expected = self._actions.shape[1:]
        if action.shape != expected:
            raise ValueError(
                f"action must have shape {expected} (a row of task.actions), got {action.shape}."
            )
        noise = self.sample_noise() if self.noise_dim else None
        physics.set_control(self.control(action, noise))

    # Episode logic, vectorised over observation arrays so the model can use it ------------

    def goal_reached(self, observations: np.ndarray) -> np.ndarray:
        """Whether each flat observation (..., obs_dim) ends the episode in the goal."""
        return np.zeros(np.shape(observations)[:-1], dtype=bool)

    goal_reached.never = True  # no goal of its own (`protocol.has_goal`)

    def failed(self, observations: np.ndarray) -> np.ndarray:
        """Whether each flat observation (..., obs_dim) ends the episode in failure."""
        return np.zeros(np.shape(observations)[:-1], dtype=bool)

    def flat_observation(self, physics) -> np.ndarray:
        mapping = self.sensor_observation(physics)
        return mapping.flat(physics.data.sensordata)

    def get_termination(self, physics) -> float | None:
        obs = self.flat_observation(physics)
        if self.goal_reached(obs) or self.failed(obs):
            return 0.0
        return None

    def initialize_episode(self, physics) -> None:
        # dm_control's Environment.reset already holds physics.reset_context() around this.
        initializer: Callable = getattr(self, self.STARTS[self.start])
        initializer(physics)
        super().initialize_episode(physics)

    def feature_columns(self) -> np.ndarray:
        """Indices into the flat observation of the entries named by ``FEATURE_KEYS``."""
        keys = self.FEATURE_KEYS or tuple(self.OBSERVATIONS)
        columns, offset = [], 0
        for key in self.OBSERVATIONS:
            size = len(np.atleast_1d(self.OBSERVATION_BOUNDS[key][0]))
            if key in keys:
                columns.extend(range(offset, offset + size))
            offset += size
        return np.asarray(columns, dtype=np.intp)

    def observation_symmetry(self) -> np.ndarray | None:
        """The signs (obs_dim,) of the task's state symmetry over the flat observation, or None."""
        if not self.OBSERVATION_SYMMETRY:
            return None
        return np.concatenate(
            [np.atleast_1d(self.OBSERVATION_SYMMETRY[key]) for key in self.OBSERVATIONS]
        ).astype(float)

    def angle_columns(self) -> np.ndarray:
        """(k, 2) flat observation indices of the (cos, sin) pairs named by ``ANGLE_KEYS``."""
        pairs, offset = [], 0
        for key in self.OBSERVATIONS:
            size = len(np.atleast_1d(self.OBSERVATION_BOUNDS[key][0]))
            if key in self.ANGLE_KEYS:
                if size != 2:
                    raise ValueError(f"Angle key {key!r} must hold (cos, sin), not {size} entries.")
                pairs.append((offset, offset + 1))
            offset += size
        return np.asarray(pairs, dtype=np.intp).reshape(-1, 2)

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Typical (low, high) of each flat observation entry, from ``OBSERVATION_BOUNDS``.

        Agents scale features by these bounds, so they should cover the states an episode
        visits, not the limits of what the physics allows.
        """
        bounds = [self.OBSERVATION_BOUNDS[key] for key in self.OBSERVATIONS]
        low = np.concatenate([np.atleast_1d(low) for low, _ in bounds]).astype(float)
        high = np.concatenate([np.atleast_1d(high) for _, high in bounds]).astype(float)
        return low, high
