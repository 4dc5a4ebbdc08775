"""The known transition model of a suite task: exact physics state copy and batched lookahead.

AIPoL with a known model (paper Sec. 3.2) asks, at each decision, where every action leads. Here
the answer comes from MuJoCo itself: `TransitionModel.predict` rolls the env's own ``MjModel``
forward from a saved state, every branch of a decision in one ``mujoco.rollout`` call (C, no
Python per physics step), and reads the observations from the same MJCF sensors that
``env.step`` reads. A step of the model therefore equals ``env.step`` bit for bit.

Why MuJoCo's full integration state: ``physics.get_state()`` holds qpos, qvel and act only,
while the next step also depends on time, the constraint solver's warm start and the controls
(dm_control issues #64 and #65). `get_state` saves ``mjSTATE_INTEGRATION``, all of it.

Both of dm_control's steps are modelled: the legacy step (the default) reads observations of
the state reached, ``legacy_step=False`` reads them after ``mj_step``, whose derived quantities
(sensors, body positions) are those of the state before its last physics step. A model may be
shared by threads: its calls run one at a time.
"""

from __future__ import annotations

import numbers
import os
import threading
from typing import Any, Protocol, runtime_checkable

import mujoco
import numpy as np
from dm_control.rl import control
from mujoco import rollout

from aipol_mj.prediction import Prediction
from aipol_mj.suite.common import SensorObservation, flatten_observation
from aipol_mj.suite.environment import INTEGRATION_STATE, integration_state, n_sub_steps
from aipol_mj.suite.protocol import check_task, noise_dim, sensor_observation

_FULLPHYSICS = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
#: ``nthread`` may be at most this many times the usable CPUs: more threads cannot run at
#: once, and each holds an MjData (about ``model.narena`` bytes) and a thread stack, so that
#: thousands of them exhaust the address space (mujoco's pool then hangs instead of failing).
THREADS_PER_CPU = 4
_WARMSTART = int(mujoco.mjtState.mjSTATE_WARMSTART)
# Below this many physics steps per call, one thread beats a pool (thread start-up dominates).
_SERIAL_STEPS = 20_000
# MuJoCo resets a diverging simulation and only counts a warning; these mean divergence.
_DIVERGENCE_WARNINGS = [
    int(w)
    for w in (
        mujoco.mjtWarning.mjWARN_BADQPOS,
        mujoco.mjtWarning.mjWARN_BADQVEL,
        mujoco.mjtWarning.mjWARN_BADQACC,
    )
]


def _state_columns(model: mujoco.MjModel, spec: int) -> np.ndarray:
    """Indices of the parts of ``spec`` inside an ``mjSTATE_INTEGRATION`` vector."""
    columns, offset = [], 0
    for bit in range(INTEGRATION_STATE.bit_length()):
        size = mujoco.mj_stateSize(model, 1 << bit)
        if spec & (1 << bit):
            columns.extend(range(offset, offset + size))
        offset += size
    return np.asarray(columns, dtype=np.intp)


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity where the OS reports it)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except (AttributeError, OSError):  # not Linux
        return os.cpu_count() or 1


def max_threads() -> int:
    """The largest ``nthread`` a `TransitionModel` takes: `THREADS_PER_CPU` per usable CPU."""
    return THREADS_PER_CPU * usable_cpus()


@runtime_checkable
class OwnTransitionModel(Protocol):
    """An env that brings its own transition model (``aipol_mj.reference``: its equations)."""

    def transition_model(self, nthread: int | None = None) -> Any: ...


def model_for(env, nthread: int | None = None):
    """The transition model of ``env``: its own (``env.transition_model(nthread)``, e.g. an
    ``aipol_mj.reference`` model given by equations), else a `TransitionModel` of its MuJoCo
    physics. Both offer ``get_state``, ``set_state``, ``predict``, ``branches``, ``n_actions``,
    ``n_sub_steps`` and ``close``."""
    if isinstance(env, OwnTransitionModel):
        return env.transition_model(nthread=nthread)
    return TransitionModel(env, nthread=nthread)


def _check_nthread(nthread: object) -> int:
    """``nthread`` as an int in [1, `max_threads`()] (None: the usable CPUs), or a ValueError."""
    if nthread is None:
        return usable_cpus()
    limit = max_threads()
    if (
        isinstance(nthread, bool)
        or not isinstance(nthread, numbers.Integral)
        or not 1 <= nthread <= limit
    ):
        raise ValueError(
            f"nthread must be None (the {usable_cpus()} usable CPUs) or an int in [1, {limit}] "
            f"({THREADS_PER_CPU} per usable CPU), got {nthread!r}."
        )
    return int(nthread)


class StateObservation:
    """Observations of physics states through a task's own ``get_observation``.

    For tasks whose observations are not MJCF sensors: each state (``mjSTATE_FULLPHYSICS``,
    as a rollout records it) is set in a copy of the env's physics, ``mj_forward`` brings
    positions and velocities up to date (as dm_control's step does after integrating), and
    the task reads its observation from there.
    """

    def __init__(self, env: control.Environment) -> None:
        self._task = env.task
        self._physics = env.physics.copy(share_model=True)
        self._model, self._data = self._physics.model.ptr, self._physics.data.ptr
        self.size = len(flatten_observation(env.task.get_observation(env.physics)))

    def of_states(self, states: np.ndarray) -> np.ndarray:
        """Flat observations (..., size) of states (..., nstate)."""
        flat = states.reshape(-1, states.shape[-1])
        observations = np.empty((len(flat), self.size))
        for row, state in enumerate(flat):
            mujoco.mj_setState(self._model, self._data, state, _FULLPHYSICS)
            mujoco.mj_forward(self._model, self._data)
            observations[row] = flatten_observation(self._task.get_observation(self._physics))
        return observations.reshape(states.shape[:-1] + (self.size,))

    def by_stepping(self, states: np.ndarray, ctrl: np.ndarray, n_sub: int) -> np.ndarray:
        """Flat observations (B, H, size) of branches stepped here with ``mj_step``, as
        dm_control's non-legacy step reads them: from what ``mj_step`` leaves in MjData,
        which depends on the integrator (RK4's last stage) and that no rollout records.

        Args:
          states: (B, nstate) ``mjSTATE_INTEGRATION`` start of each branch.
          ctrl: (B, H * n_sub) controls of each physics step.
        """
        batch, horizon = len(ctrl), ctrl.shape[1] // n_sub
        observations = np.empty((batch, horizon, self.size))
        model, data = self._model, self._data
        data.warning.number[:] = 0
        for branch in range(batch):
            mujoco.mj_setState(model, data, states[branch], INTEGRATION_STATE)
            for k in range(horizon):
                for step in range(k * n_sub, (k + 1) * n_sub):
                    data.ctrl[:] = ctrl[branch, step]
                    mujoco.mj_step(model, data)
                observations[branch, k] = flatten_observation(
                    self._task.get_observation(self._physics)
                )
        if data.warning.number[_DIVERGENCE_WARNINGS].any():
            observations[:] = np.nan  # the caller raises PhysicsError
        return observations


class TransitionModel:
    """Exact, batched model of a suite environment's transitions.

    Observations come from the task's MJCF sensors when it declares them
    (``task.sensor_observation``, every task of ``aipol_mj.suite``): the rollout records them
    in C. Otherwise (dm_control's own tasks, a user's task) each predicted state is put in a
    copy of the physics and read back through the task's own ``get_observation``, exact as
    well but with Python per predicted state.

    Args:
      env: A ``dm_control.rl.control.Environment`` whose task offers ``actions``,
        ``control(actions, noise)``, ``goal_reached`` and ``failed``, and optionally
        ``noise_dim`` and ``sensor_observation``.
      nthread: Threads for large batches, in [1, `max_threads`()] (`THREADS_PER_CPU` per
        usable CPU; default: the usable CPUs); small batches run on the calling thread. The
        results do not depend on it.

    Threads may share a model: its rollout buffers and MjData are used by one call at a time
    (a lock), so concurrent calls give the serial results. The env itself (``set_state``,
    ``env.step``) is not guarded: one thread at a time should drive it.
    """

    def __init__(self, env: control.Environment, nthread: int | None = None) -> None:
        self._nthread = _check_nthread(nthread)  # before any work
        task = env.task
        check_task(task, ("actions", "control", "goal_reached", "failed"))
        self._noise_dim = noise_dim(task)
        self.env = env
        self.task = task
        self._physics = env.physics
        self._model = env.physics.model.ptr
        self._data = env.physics.data.ptr
        self.n_sub_steps = n_sub_steps(env)
        # dm_control's Environment sets it on the physics (True unless legacy_step=False).
        self.legacy_step = bool(env.physics.legacy_step)
        # One call at a time: the rollout buffers, MjData and StateObservation are shared.
        self._lock = threading.Lock()
        own = sensor_observation(task, env.physics)  # optional, protocol.OPTIONAL
        self.observation_map = StateObservation(env) if own is None else own
        self.nstate = mujoco.mj_stateSize(self._model, INTEGRATION_STATE)
        self._physics_columns = _state_columns(self._model, _FULLPHYSICS)
        self._warmstart_columns = _state_columns(self._model, _WARMSTART)
        self._serial = rollout.Rollout(nthread=0)
        self._pool: rollout.Rollout | None = None
        self._serial_data = [mujoco.MjData(self._model)]
        self._pool_data: list[mujoco.MjData] = []
        #: Control steps predicted so far, over all branches (the model's queries, in the
        #: environment steps they stand for).
        self.predicted_steps = 0

    @property
    def observation_size(self) -> int:
        return self.observation_map.size

    @property
    def n_actions(self) -> int:
        return len(self.task.actions)

    def get_state(self) -> np.ndarray:
        """The full integration state of the env's physics now, shape (nstate,)."""
        return integration_state(self._physics)

    def set_state(self, state: np.ndarray) -> None:
        """Puts the env's physics in ``state`` (from `get_state`), ready for ``env.step``."""
        state = self._check_state(state)
        if state.ndim != 1:
            raise ValueError(f"set_state takes one state of shape ({self.nstate},).")
        mujoco.mj_setState(self._model, self._data, state, INTEGRATION_STATE)
        # dm_control's step assumes mj_step1 already ran for the current state.
        self._physics.forward()

    def _check_state(self, state: np.ndarray) -> np.ndarray:
        state = np.asarray(state, dtype=float)
        if state.ndim not in (1, 2) or state.shape[-1] != self.nstate:
            raise ValueError(
                f"state must have shape ({self.nstate},) or (B, {self.nstate}) "
                f"(mjSTATE_INTEGRATION of this model), got {state.shape}."
            )
        if not np.isfinite(state).all():
            raise ValueError("state holds NaN or inf.")
        return state

    def predict(
        self,
        state: np.ndarray,
        action_sequences: np.ndarray,
        noise: np.ndarray | None = None,
    ) -> Prediction:
        """Rolls every action sequence forward from ``state``.

        Args:
          state: (nstate,) one state for every branch, or (B, nstate) one per branch.
          action_sequences: (B, H) integer indices into ``task.actions``.
          noise: (B, H, noise_dim) the task's per-step noise (``task.sample_noise`` draws it);
            None means zero noise. Tasks without noise take None.

        Returns:
          A `Prediction` of the observations reached after each of the H control steps; an
          empty batch (B = 0) or horizon (H = 0) gives empty arrays.

        Raises:
          ValueError: for shapes or indices that do not fit the task.
          dm_control.rl.control.PhysicsError: if a branch diverges.
        """
        return self.branches(action_sequences, noise).predict(state)

    def branches(
        self,
        action_sequences: np.ndarray,
        noise: np.ndarray | None = None,
        final_only: bool = False,
        every: int = 1,
    ) -> Branches:
        """The action sequences (and noise) of `predict`, prepared once for many states.

        A policy that asks the same branches at every decision keeps the returned `Branches`
        and calls its ``predict(state)``: the controls are built and checked only here. With
        ``final_only`` its predictions hold the last control step only (H = 1): the goal and
        failure flags still cover the whole branch when the observations are sensors, and
        come from the last state alone when they are read back from states (where each
        observation costs a Python call). With ``every`` = k > 1 (H a multiple of k) they
        hold every k-th control step, k - 1, 2k - 1, ..., H - 1 (H / k of them), the flags
        covering the branch as with ``final_only``.
        """
        try:
            sequences = np.asarray(action_sequences)
        except ValueError:  # ragged nested lists
            sequences = np.asarray(action_sequences, dtype=object)
        if sequences.ndim != 2 or not np.issubdtype(sequences.dtype, np.integer):
            raise ValueError(
                f"action_sequences must be a (B, H) integer array, got shape {sequences.shape} "
                f"and dtype {sequences.dtype}."
            )
        n_actions = self.n_actions
        if sequences.size and (sequences.min() < 0 or sequences.max() >= n_actions):
            raise ValueError(f"action indices must lie in [0, {n_actions - 1}].")
        batch, horizon = sequences.shape
        noise = self._check_noise(noise, batch, horizon)
        every = _check_every(every, horizon, final_only)
        if batch == 0 or horizon == 0:
            # Nothing to roll out; mujoco.rollout would crash on an empty batch.
            return Branches(self, np.empty((batch, 0, self._model.nu)), horizon, final_only,
                            every)
        ctrl = self.task.control(self.task.actions[sequences], noise)
        # Each control step holds its ctrl for n_sub_steps physics steps. With sensors, one more
        # step at the end: a rollout records the sensors computed at the start of each step,
        # i.e. those of the state before it, so those of the state after step k appear at k + 1.
        # (The non-legacy step reads them after mj_step: those of the state before its last
        # physics step, at k, and no step is added.)
        ctrl = np.repeat(ctrl, self.n_sub_steps, axis=1)
        if isinstance(self.observation_map, SensorObservation) and self.legacy_step:
            ctrl = np.concatenate([ctrl, ctrl[:, -1:]], axis=1)
        ctrl = np.ascontiguousarray(ctrl, dtype=float)
        return Branches(self, ctrl, horizon, final_only, every)

    def _check_noise(self, noise: np.ndarray | None, batch: int, horizon: int) -> np.ndarray | None:
        noise_dim = self._noise_dim
        if noise is None:
            return np.zeros((batch, horizon, noise_dim)) if noise_dim else None
        if not noise_dim:
            raise ValueError(f"Task {type(self.task).__name__} takes no noise; pass noise=None.")
        noise = np.asarray(noise, dtype=float)
        if noise.shape != (batch, horizon, noise_dim):
            raise ValueError(
                f"noise must have shape (B, H, noise_dim) = {(batch, horizon, noise_dim)}, "
                f"got {noise.shape}."
            )
        if not np.isfinite(noise).all():
            # MuJoCo would zero a non-finite control with only a warning: a silent wrong step.
            raise ValueError("noise holds NaN or inf.")
        return noise

    def _runner(self, total_steps: int) -> tuple[rollout.Rollout, list[mujoco.MjData]]:
        if total_steps < _SERIAL_STEPS or self._nthread <= 1:
            return self._serial, self._serial_data
        if self._pool is None:
            self._pool = rollout.Rollout(nthread=self._nthread)
            self._pool_data = [mujoco.MjData(self._model) for _ in range(self._nthread)]
        return self._pool, self._pool_data

    def close(self) -> None:
        """Stops the thread pool, if one was started."""
        if self._pool is not None:
            self._pool.close()
            self._pool = None


def _check_every(every: object, horizon: int, final_only: bool) -> int:
    """``every`` as an int that divides ``horizon``, or a ValueError."""
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise ValueError(f"every must be an integer >= 1, got {every!r}.")
    if every > 1 and final_only:
        raise ValueError(f"every={every!r} with final_only=True: give one of them (final_only "
                         "reads the last step alone).")
    if horizon % every:
        raise ValueError(f"every={every!r} must divide the horizon H={horizon} (the last step "
                         "is always read).")
    return int(every)


class Branches:
    """Controls of a batch of action sequences, ready to be rolled out from any state.

    Made by `TransitionModel.branches`; ``predict(state)`` is `TransitionModel.predict` for
    these sequences, without rebuilding their controls; ``predict(state, rows)`` rolls out
    only the branches ``rows``.
    """

    def __init__(
        self, model: TransitionModel, ctrl: np.ndarray, horizon: int, final_only: bool = False,
        every: int = 1,
    ) -> None:
        self._owner = model
        self.final_only = bool(final_only)
        self.every = int(every)
        self.batch, self.nstep = ctrl.shape[:2]
        self.horizon = horizon
        self._ctrl = ctrl
        self._by_sensors = isinstance(model.observation_map, SensorObservation)
        # Rollout buffers per batch size, reused across calls; what predict returns is always
        # a fresh array.
        self._buffers: dict[int, tuple] = {}

    def _buffers_for(self, batch: int) -> tuple:
        if batch not in self._buffers:
            owner = self._owner
            runner, datas = owner._runner(batch * self.nstep)
            physics = len(owner._physics_columns)
            if self._by_sensors:
                sensors, states = np.empty((batch, self.nstep, owner._model.nsensordata)), None
            else:
                sensors, states = None, np.empty((batch, self.nstep, physics))
            self._buffers[batch] = (
                [owner._model] * batch,
                runner,
                datas,
                np.empty((batch, physics)),
                np.empty((batch, len(owner._warmstart_columns))),
                sensors,
                states,
            )
        return self._buffers[batch]

    def predict(self, state: np.ndarray, rows: np.ndarray | None = None) -> Prediction:
        """Rolls the sequences (those of ``rows``) forward from ``state``, (nstate,) or
        (B, nstate), one state per rolled-out branch. ``rows``: a 1-D integer array of branch
        indices, each in [0, batch) (a ValueError otherwise)."""
        owner = self._owner
        state = owner._check_state(state)
        ctrl = self._ctrl if rows is None else self._ctrl[self._check_rows(rows)]
        batch = len(ctrl)
        if state.ndim == 2 and state.shape[0] != batch:
            raise ValueError(f"{state.shape[0]} states given for {batch} action sequences.")
        with owner._lock:
            return self._predict_locked(state, ctrl, batch)

    def _check_rows(self, rows: object) -> np.ndarray:
        """``rows`` as a 1-D array of branch indices in [0, batch), or a ValueError: numpy
        would take a negative index from the end, silently rolling out another branch."""
        try:
            indices = np.asarray(rows)
        except ValueError:  # ragged nested lists
            indices = np.asarray(rows, dtype=object)
        if indices.ndim != 1 or not (
            np.issubdtype(indices.dtype, np.integer) or indices.size == 0
        ):
            raise ValueError(
                f"rows must be a 1-D array of integer branch indices in [0, {self.batch}), got "
                f"shape {indices.shape} and dtype {indices.dtype}."
            )
        if indices.size and (indices.min() < 0 or indices.max() >= self.batch):
            raise ValueError(
                f"rows must index the {self.batch} branches, in [0, {self.batch}), got "
                f"[{indices.min()}, {indices.max()}]."
            )
        return indices.astype(np.intp)

    def _predict_locked(self, state: np.ndarray, ctrl: np.ndarray, batch: int) -> Prediction:
        owner = self._owner
        owner.predicted_steps += batch * self.horizon
        if batch == 0 or self.horizon == 0:
            steps = min(self.horizon, 1) if self.final_only else self.horizon // self.every
            empty = np.zeros((batch, steps), dtype=bool)
            observations = np.empty((batch, steps, owner.observation_size))
            return Prediction(observations, empty, empty.copy())
        if not (self._by_sensors or owner.legacy_step):
            states = np.broadcast_to(state, (batch, owner.nstate))
            observations = owner.observation_map.by_stepping(states, ctrl, owner.n_sub_steps)
            if not np.isfinite(observations).all():
                raise control.PhysicsError(
                    "The physics diverged in a predicted branch (bad qpos, qvel or qacc)."
                )
            return self._outcome(observations)
        models, runner, datas, initial_state, warmstart, sensors_out, states_out = (
            self._buffers_for(batch)
        )
        initial_state[:] = state[..., owner._physics_columns]
        warmstart[:] = state[..., owner._warmstart_columns]
        for data in datas:
            data.warning.number[:] = 0
        runner.rollout(
            models,
            datas,
            initial_state=initial_state,
            control=ctrl,
            initial_warmstart=warmstart,
            state=states_out,
            sensordata=sensors_out,
            nstep=self.nstep,
            skip_checks=True,
        )
        n_sub = owner.n_sub_steps
        # The legacy step's observation after control step k is that of the state reached,
        # (k + 1) n_sub; the non-legacy one's, that of the state one physics step before
        # (sensors are computed at the start of mj_step, RK4's stages skip them).
        first = n_sub if owner.legacy_step else n_sub - 1
        if self._by_sensors:
            raw = sensors_out[:, first::n_sub]
        else:  # the state after each control step
            raw = states_out[:, n_sub - 1 :: n_sub]
            if self.final_only:
                raw = raw[:, -1:]
            elif self.every > 1:
                raw = raw[:, self.every - 1 :: self.every]
        diverged = any(data.warning.number[_DIVERGENCE_WARNINGS].any() for data in datas)
        if diverged or not np.isfinite(raw).all():
            raise control.PhysicsError(
                "The physics diverged in a predicted branch (bad qpos, qvel or qacc)."
            )
        if self._by_sensors:
            observations = owner.observation_map.flat(raw)
        else:
            observations = owner.observation_map.of_states(raw)
        return self._outcome(observations)

    def _outcome(self, observations: np.ndarray) -> Prediction:
        task = self._owner.task
        goal = np.logical_or.accumulate(task.goal_reached(observations), axis=1)
        failed = np.logical_or.accumulate(task.failed(observations), axis=1)
        if self.final_only:
            return Prediction(observations[:, -1:], goal[:, -1:], failed[:, -1:])
        if self.every > 1 and observations.shape[1] == self.horizon:  # not read strided
            keep = slice(self.every - 1, None, self.every)
            return Prediction(observations[:, keep], goal[:, keep], failed[:, keep])
        return Prediction(observations, goal, failed)
