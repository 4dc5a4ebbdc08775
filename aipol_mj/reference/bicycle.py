"""The paper's bicycle: Randlov & Alstrom (1998) as used by LSPI and AIPoL (Sec. 4.3).

The equations and constants are those of RLPy's ``BicycleBalancing`` domain
(github.com/rlpy/rlpy, ``rlpy/Domains/Bicycle.py``, after Randlov & Alstrom 1998 and
Ernst, Geurts & Wehenkel 2005), with LSPI's five actions (Lagoudakis & Parr 2003). State
(omega, omega_dot, theta, theta_dot): the lean of the bicycle from vertical and the handlebar
angle (rad), and their rates (rad/s). Every 0.01 s the agent picks a handlebar torque T (N m)
and a displacement d (m) of the rider's centre of mass, and d gets uniform noise w in
[-0.02, 0.02] m. One Euler step, all right-hand sides at the old state::

    phi = omega + arctan(d + w) / h                  (RLPy's form; the paper's arctan((d + w) / h)
                                                      differs by < 5e-6 rad for |d + w| <= 0.04)
    1/r_f = |sin theta| / l,  1/r_b = |tan theta| / l,  1/r_CM = ((l - c)^2 + r_b^2)^(-1/2)
    omega'     = omega + dt omega_dot
    omega_dot' = omega_dot + dt (M h g sin phi - cos phi (I_dc sigma_dot theta_dot
                 + sign(theta) v^2 (M_d r (1/r_f + 1/r_b) + M h / r_CM))) / I_bc
    theta'     = theta + dt theta_dot, clipped to +-80 degrees (theta_dot' = 0 there)
    theta_dot' = theta_dot + dt (T - I_dv sigma_dot omega_dot) / I_dl

with v = 10/3.6 m/s, g = 9.82, d_CM = 0.3, c = 0.66, h = 0.94, M_c = 15, M_d = 1.7, M_p = 60,
M = M_c + M_p, r = 0.34, l = 1.11, sigma_dot = v / r, I_bc = 13/3 M_c h^2 + M_p (h + d_CM)^2,
I_dc = M_d r^2, I_dv = 3/2 M_d r^2, I_dl = M_d r^2 / 2. The bicycle falls when
|omega| > pi/15 (12 degrees). Signs and names match the suite's MuJoCo bicycle
(``aipol_mj.suite.bicycle``): observations ``tilt``, ``tilt_rate``, ``handlebar``,
``handlebar_rate``, actions (T, d), starts 'default' / 'target' (upright at rest) and
'random' (the same box as the suite's).

`BicycleEnv` is a dm_env environment; `BicycleModel` (``env.transition_model()``) predicts
batches of action sequences with the protocol of ``aipol_mj.model.TransitionModel``, and a
step of the model equals ``env.step`` exactly (same function, same noise).
"""

from __future__ import annotations

import collections

import dm_env
import numpy as np
from dm_env import specs

from aipol_mj.prediction import Prediction

DT = 0.01  # s
_V = 10.0 / 3.6
_G = 9.82
_D_CM, _C, _H, _L, _R = 0.3, 0.66, 0.94, 1.11, 0.34
_M_C, _M_D, _M_P = 15.0, 1.7, 60.0
_M = _M_C + _M_P
_SIGMA_DOT = _V / _R
_I_BC = 13.0 / 3.0 * _M_C * _H**2 + _M_P * (_H + _D_CM) ** 2
_I_DC = _M_D * _R**2
_I_DV = 1.5 * _M_D * _R**2
_I_DL = 0.5 * _M_D * _R**2
_MAX_HANDLEBAR = 80.0 / 180.0 * np.pi
MAX_TILT = np.pi / 15
_TORQUE, _DISPLACEMENT = 2.0, 0.02
_RANDOM_BOX = np.array([0.05, 0.1, 0.05, 0.2])  # the suite's 'random' start half-widths
_DEFAULT_TIME_LIMIT = 30_000 * DT
_NOISE = 0.02  # m, half-width of the uniform noise on the rider's displacement d


def displacement_noise(
    random: np.random.RandomState, size: int | tuple[int, ...] = ()
) -> np.ndarray:
    """The rider's noisy displacement: uniform in +-0.02 m per step, shape (*size, 1)."""
    size = (size,) if isinstance(size, int) else tuple(size)
    return random.uniform(-_NOISE, _NOISE, size + (1,))


ACTIONS = np.array(
    [[-_TORQUE, 0.0], [_TORQUE, 0.0], [0.0, -_DISPLACEMENT], [0.0, _DISPLACEMENT], [0.0, 0.0]]
)
ACTION_NAMES = ("steer_left", "steer_right", "lean_left", "lean_right", "neutral")
KEYS = ("tilt", "tilt_rate", "handlebar", "handlebar_rate")


def step(states: np.ndarray, torque: np.ndarray, displacement: np.ndarray) -> np.ndarray:
    """One Euler step of (..., 4) states under torques and noisy displacements d + w (...)."""
    omega, omega_dot, theta, theta_dot = np.moveaxis(states, -1, 0)
    phi = omega + np.arctan(displacement) / _H
    inv_front = np.abs(np.sin(theta)) / _L
    inv_back = np.abs(np.tan(theta)) / _L
    # ((l - c)^2 + r_b^2)^(-1/2), written so that theta = 0 gives 0 without dividing by 0.
    inv_cm = inv_back / np.sqrt(((_L - _C) * inv_back) ** 2 + 1.0)
    out = np.empty(np.shape(states))
    out[..., 0] = omega + DT * omega_dot
    out[..., 1] = omega_dot + DT * (
        _M * _H * _G * np.sin(phi)
        - np.cos(phi)
        * (
            _I_DC * _SIGMA_DOT * theta_dot
            + np.sign(theta) * _V**2 * (_M_D * _R * (inv_front + inv_back) + _M * _H * inv_cm)
        )
    ) / _I_BC
    turned = theta + DT * theta_dot
    clipped = np.abs(turned) > _MAX_HANDLEBAR
    out[..., 2] = np.where(clipped, np.sign(turned) * _MAX_HANDLEBAR, turned)
    out[..., 3] = np.where(
        clipped, 0.0, theta_dot + DT * (torque - _I_DV * _SIGMA_DOT * omega_dot) / _I_DL
    )
    return out


class Physics:
    """The simulator's state: (omega, omega_dot, theta, theta_dot) and the control to apply."""

    def __init__(self) -> None:
        self.state = np.zeros(4)
        self.control = np.zeros(2)  # torque, displacement with its noise

    def timestep(self) -> float:
        return DT

    def step(self, n_steps: int = 1) -> None:
        for _ in range(int(n_steps)):
            self.state = step(self.state, self.control[0], self.control[1])

    def get_state(self) -> np.ndarray:
        return self.state.copy()

    def integration_state(self) -> np.ndarray:
        """All the simulator's state (``aipol_mj.suite.environment.integration_state``)."""
        return self.state.copy()

    def set_state(self, state: np.ndarray) -> None:
        self.state = np.array(state, dtype=float).reshape(4)


class Balance:
    """The balancing task on the reference bicycle (the suite's ``Balance`` surface).

    Reward 1 per step while |omega| <= pi/15; beyond it the episode ends with discount 0.
    """

    STARTS = {"default": "upright", "target": "upright", "random": "random"}
    ACTION_NAMES = ACTION_NAMES
    #: Its name in ``aipol_mj.suite.load`` (an agent file names the task it was fitted on).
    name = ("reference/bicycle", "balance")
    # Feature scaling: the lean's range to the fall; the rates, the handlebar and its rate
    # cover what the random controller visits before the fall (about 2x its 99th percentile).
    OBSERVATION_BOUNDS = {
        "tilt": (-MAX_TILT, MAX_TILT),
        "tilt_rate": (-1.0, 1.0),
        "handlebar": (-0.5, 0.5),
        "handlebar_rate": (-5.0, 5.0),
    }
    noise_dim = 1

    def __init__(self, start: str = "default", random=None) -> None:
        if start not in self.STARTS:
            raise ValueError(
                f"Unknown start {start!r}; valid: {', '.join(map(repr, self.STARTS))}."
            )
        self.start = start
        self.random = (
            random if isinstance(random, np.random.RandomState) else np.random.RandomState(random)
        )
        self._actions = ACTIONS.copy()
        self._actions.setflags(write=False)

    @property
    def actions(self) -> np.ndarray:
        return self._actions

    def sample_noise(self, size: int | tuple[int, ...] = ()) -> np.ndarray:
        return displacement_noise(self.random, size)

    def control(self, actions: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
        """(..., 2) torque and noisy displacement d + w for actions (..., 2)."""
        actions = np.asarray(actions, dtype=float)
        out = actions.copy()
        if noise is not None:
            out[..., 1] += np.asarray(noise, dtype=float)[..., 0]
        return out

    def initialize_episode(self, physics: Physics) -> None:
        if self.STARTS[self.start] == "random":
            physics.set_state(self.random.uniform(-_RANDOM_BOX, _RANDOM_BOX))
        else:
            physics.set_state(np.zeros(4))

    def before_step(self, action, physics: Physics) -> None:
        action = np.asarray(action, dtype=float)
        if action.shape != (2,):
            raise ValueError(f"action must have shape (2,) (T, d), got {action.shape}.")
        physics.control = self.control(action, self.sample_noise())

    def after_step(self, physics: Physics) -> None:
        pass

    def flat_observation(self, physics: Physics) -> np.ndarray:
        return physics.get_state()

    def get_observation(self, physics: Physics) -> collections.OrderedDict[str, np.ndarray]:
        state = physics.get_state()
        return collections.OrderedDict((k, state[i : i + 1]) for i, k in enumerate(KEYS))

    def failed(self, observations: np.ndarray) -> np.ndarray:
        return np.abs(np.asarray(observations)[..., 0]) > MAX_TILT

    def get_termination(self, physics: Physics) -> float | None:
        return 0.0 if self.failed(physics.get_state()) else None

    def get_reward(self, physics: Physics) -> float:
        return float(not self.failed(physics.get_state()))

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        low, high = zip(*(self.OBSERVATION_BOUNDS[k] for k in KEYS), strict=True)
        return np.array(low, dtype=float), np.array(high, dtype=float)

    def feature_columns(self) -> np.ndarray:
        return np.arange(len(KEYS))

    def observation_symmetry(self) -> np.ndarray:
        """Left-right mirror: every entry changes sign."""
        return -np.ones(len(KEYS))


class BicycleEnv(dm_env.Environment):
    """A dm_env environment of the reference bicycle, ``time_limit`` seconds long.

    Args:
      time_limit: Episode length in seconds (default 300 s, 30,000 steps).
      start: 'default' or 'target' (upright, at rest), or 'random'.
      random: Seed or ``numpy.random.RandomState`` of the starts and the noise on d.
    """

    def __init__(self, time_limit: float = _DEFAULT_TIME_LIMIT, start: str = "default",
                 random=None) -> None:
        if not time_limit > 0:
            raise ValueError(
                f"time_limit must be a positive number of seconds, got {time_limit!r}."
            )
        self.task = Balance(start=start, random=random)
        self.physics = Physics()
        self._step_limit = int(round(time_limit / DT))
        self._steps = 0
        self._reset_next = True

    def control_timestep(self) -> float:
        return DT

    def transition_model(self, nthread: int | None = None) -> BicycleModel:
        """The batched model of this env (``nthread`` is accepted and unused: numpy)."""
        return BicycleModel(self)

    def reset(self) -> dm_env.TimeStep:
        self.task.initialize_episode(self.physics)
        self._steps = 0
        self._reset_next = False
        return dm_env.restart(self.task.get_observation(self.physics))

    def step(self, action) -> dm_env.TimeStep:
        if self._reset_next:
            return self.reset()
        self.task.before_step(action, self.physics)
        self.physics.step()
        self._steps += 1
        observation = self.task.get_observation(self.physics)
        reward = self.task.get_reward(self.physics)
        if self.task.get_termination(self.physics) is not None:
            self._reset_next = True
            return dm_env.termination(reward, observation)
        if self._steps >= self._step_limit:
            self._reset_next = True
            return dm_env.truncation(reward, observation)
        return dm_env.transition(reward, observation)

    def observation_spec(self) -> collections.OrderedDict[str, specs.Array]:
        return collections.OrderedDict(
            (key, specs.Array((1,), float, name=key)) for key in KEYS
        )

    def action_spec(self) -> specs.BoundedArray:
        return specs.BoundedArray(
            (2,), float, minimum=[-_TORQUE, -_DISPLACEMENT], maximum=[_TORQUE, _DISPLACEMENT],
            name="handlebar_torque,rider_displacement",
        )


class BicycleModel:
    """Batched transitions of a `BicycleEnv`, the protocol of ``TransitionModel``.

    The state is the env's (omega, omega_dot, theta, theta_dot); ``predict`` rolls (B, H)
    action sequences under (B, H, 1) noise on d (None: none) with the env's own `step`.
    """

    def __init__(self, env: BicycleEnv) -> None:
        self.env = env
        self.task = env.task
        self.nstate = 4
        self.n_sub_steps = 1
        #: Control steps predicted so far, summed over the branches (as ``TransitionModel``).
        self.predicted_steps = 0

    @property
    def n_actions(self) -> int:
        return len(self.task.actions)

    @property
    def observation_size(self) -> int:
        return self.nstate

    def get_state(self) -> np.ndarray:
        return self.env.physics.get_state()

    def set_state(self, state: np.ndarray) -> None:
        self.env.physics.set_state(self._check_state(state))

    def _check_state(self, state: np.ndarray) -> np.ndarray:
        state = np.asarray(state, dtype=float)
        if state.ndim not in (1, 2) or state.shape[-1] != self.nstate:
            raise ValueError(f"state must have shape (4,) or (B, 4), got {state.shape}.")
        if not np.isfinite(state).all():
            raise ValueError("state holds NaN or inf.")
        return state

    def predict(self, state: np.ndarray, action_sequences: np.ndarray,
                noise: np.ndarray | None = None) -> Prediction:
        return self.branches(action_sequences, noise).predict(state)

    def branches(self, action_sequences: np.ndarray, noise: np.ndarray | None = None,
                 final_only: bool = False) -> BicycleBranches:
        """Prepared sequences, as ``TransitionModel.branches`` (``final_only``: predictions
        hold the last step, the failure flag covering the whole branch)."""
        sequences = np.asarray(action_sequences)
        if sequences.ndim != 2 or not np.issubdtype(sequences.dtype, np.integer):
            raise ValueError(
                f"action_sequences must be a (B, H) integer array, got shape {sequences.shape} "
                f"and dtype {sequences.dtype}."
            )
        if sequences.size and (sequences.min() < 0 or sequences.max() >= self.n_actions):
            raise ValueError(f"action indices must lie in [0, {self.n_actions - 1}].")
        if noise is not None:
            noise = np.asarray(noise, dtype=float)
            if noise.shape != sequences.shape + (1,):
                raise ValueError(
                    f"noise must have shape (B, H, noise_dim) = {sequences.shape + (1,)}, "
                    f"got {noise.shape}."
                )
        controls = self.task.control(self.task.actions[sequences], noise)
        return BicycleBranches(
            self, np.ascontiguousarray(np.moveaxis(controls, 1, 0)), final_only
        )

    def close(self) -> None:
        pass


class BicycleBranches:
    """Controls (H, B, 2) of a batch of sequences, to roll out from any state."""

    def __init__(self, model: BicycleModel, controls: np.ndarray, final_only: bool = False
                 ) -> None:
        self._model = model
        self._controls = controls
        self.final_only = bool(final_only)
        self.horizon, self.batch = controls.shape[:2]

    def predict(self, state: np.ndarray, rows: np.ndarray | None = None) -> Prediction:
        state = self._model._check_state(state)
        controls = self._controls if rows is None else self._controls[:, rows]
        batch = controls.shape[1]
        if state.ndim == 2 and state.shape[0] != batch:
            raise ValueError(f"{state.shape[0]} states given for {batch} action sequences.")
        self._model.predicted_steps += batch * self.horizon
        states = np.broadcast_to(state, (batch, 4))
        observations = np.empty((batch, self.horizon, 4))
        for k in range(self.horizon):
            states = step(states, controls[k, :, 0], controls[k, :, 1])
            observations[:, k] = states
        failed = np.logical_or.accumulate(self._model.task.failed(observations), axis=1)
        if self.final_only:
            observations, failed = observations[:, -1:], failed[:, -1:]
        return Prediction(observations, np.zeros_like(failed), failed)


def load(time_limit: float = _DEFAULT_TIME_LIMIT, start: str = "default",
         random=None) -> BicycleEnv:
    """The reference bicycle's balancing env (the suite's ``bicycle.balance`` arguments)."""
    return BicycleEnv(time_limit=time_limit, start=start, random=random)
