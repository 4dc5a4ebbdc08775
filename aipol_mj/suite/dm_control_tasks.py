"""dm_control's own control tasks, and a user's own dm_control task, made AIPoL-ready.

AIPoL needs three things of a task: a discrete action set, a way to put the system in its good
state (where counter-demonstrations start), and an exact model. Every MuJoCo task has the
model for free (`aipol_mj.model.TransitionModel` copies its integration state and reads the
observations of each predicted state back through the task's own ``get_observation``), so
`AIPoLTask` supplies the other two around any dm_control ``base.Task``, leaving its physics,
observations, reward and termination unchanged::

    from aipol_mj import suite
    env = suite.load("dm_control/cartpole", "swingup", task_kwargs={"random": 0})
    env.task.actions              # {-1, 0, +1} times the actuator's range
    env.task.start = "target"     # the next reset puts the pole upright (see TARGETS)

A user's own MJCF task, in a few lines (``MyTask`` is a dm_control ``base.Task``)::

    physics = mujoco.Physics.from_xml_string(MY_XML)
    task = AIPoLTask(MyTask(), physics, target=lambda physics, random: ...)
    env = control.Environment(physics, task, time_limit=10)

Targets of dm_control's tasks (`RECIPES`): the joint positions of the goal, zero velocities,
plus a perturbation of 0.01 (rad or m) per joint so that a counter-demonstration under the
neutral action leaves an unstable equilibrium instead of sitting on it.

=====================  ===========================================================
task                   target
=====================  ===========================================================
cartpole/balance       cart at the centre, pole upright, at rest; actions {-0.3, 0, 0.3}
cartpole/swingup       the same
cartpole/*_sparse      as the dense variant (balance_sparse, swingup_sparse)
pendulum/swingup       pole upright, at rest
acrobot/swingup        both links upright (tip at the target above), at rest
acrobot/*_sparse       as acrobot/swingup (swingup_sparse)
=====================  ===========================================================
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import itertools
from collections.abc import Callable, Mapping

import numpy as np
from dm_control.rl import control
from dm_control.suite import base

from aipol_mj.suite import common
from aipol_mj.suite.common import flatten_observation
from aipol_mj.validation import validate_choice

PREFIX = "dm_control/"
#: Puts a dm_control physics in a task's good state: ``target(physics, random)``.
Target = Callable[[object, np.random.RandomState], None]
_PERTURBATION = 0.01


def _upright_at_rest(physics, random: np.random.RandomState) -> None:
    """Every joint at 0 (these models are built upright there) and at rest, perturbed."""
    data = physics.data
    data.qpos[:] = _PERTURBATION * random.uniform(-1.0, 1.0, size=data.qpos.shape)
    data.qvel[:] = 0.0


@dataclasses.dataclass(frozen=True)
class Recipe:
    """What `AIPoLTask` adds to one dm_control task.

    Attributes:
      target: Puts the physics in the good state (see `Target`).
      bounds: (low, high) of each flat observation entry, typical of an episode and centred
        on the target's symmetric entries, for scaling the agent's features.
      symmetry: Signs of the flat observation under the task's mirror symmetry (negate the
        sideways entries and the velocities), or None.
      actions: The default action set, rows of the action spec (None: `default_actions`).
    """

    target: Target
    bounds: tuple[tuple[float, ...], tuple[float, ...]]
    symmetry: tuple[float, ...] | None = None
    actions: tuple[tuple[float, ...], ...] | None = None


# Cart-pole: (cart x, pole cos, pole sin, cart velocity, pole angular velocity).
_CARTPOLE = Recipe(
    _upright_at_rest,
    bounds=((-2.0, -1.0, -1.0, -5.0, -15.0), (2.0, 1.0, 1.0, 5.0, 15.0)),
    symmetry=(-1.0, 1.0, -1.0, -1.0, -1.0),
)
#: (domain, task) of dm_control -> its recipe.
RECIPES: Mapping[tuple[str, str], Recipe] = {
    # dm_control's balance reward pays a fifth less for a full push (its small_control
    # term): 0.3 of the range balances the pole and costs 2 %.
    ("cartpole", "balance"): dataclasses.replace(_CARTPOLE, actions=((-0.3,), (0.0,), (0.3,))),
    ("cartpole", "swingup"): _CARTPOLE,
    # (pole cos, pole sin, angular velocity).
    ("pendulum", "swingup"): Recipe(
        _upright_at_rest, bounds=((-1.0, -1.0, -10.0), (1.0, 1.0, 10.0)), symmetry=(1.0, -1.0, -1.0)
    ),
    # (sideways of the two links, vertical of the two links, the two angular velocities).
    ("acrobot", "swingup"): Recipe(
        _upright_at_rest,
        bounds=((-1.0, -1.0, -1.0, -1.0, -20.0, -20.0), (1.0, 1.0, 1.0, 1.0, 20.0, 20.0)),
        symmetry=(-1.0, -1.0, 1.0, 1.0, -1.0, -1.0),
    ),
}
# dm_control's sparse variants: the same physics and start, a reward of 1 only in the goal
# region; AIPoL never reads the reward, so each takes its dense variant's recipe.
RECIPES = {
    **RECIPES,
    **{(domain, f"{task}_sparse"): RECIPES[(domain, task)]
       for domain, task in (("cartpole", "balance"), ("cartpole", "swingup"),
                            ("acrobot", "swingup"))},
}
TASKS: tuple[tuple[str, str], ...] = tuple((PREFIX + d, t) for d, t in RECIPES)


def default_actions(action_spec) -> np.ndarray:
    """{low, middle, high} per actuator, all combinations: (3 ** n_actuators, n_actuators).

    The middle is 0 when the range holds it (then it is the neutral, all-zero action).
    """
    low = np.asarray(action_spec.minimum, dtype=float).ravel()
    high = np.asarray(action_spec.maximum, dtype=float).ravel()
    middle = np.where((low <= 0) & (high >= 0), 0.0, (low + high) / 2)
    levels = np.stack([low, middle, high], axis=1)
    return np.array(list(itertools.product(*levels)), dtype=float)


def _action_rows(actions, spec) -> np.ndarray:
    """``actions`` as (n_actions, action_dim) floats, or a ValueError naming what is valid."""
    width = int(np.prod(spec.shape))
    valid = f"actions must be a non-empty (n_actions, {width}) array of finite numbers"
    try:
        rows = np.array(actions)
    except ValueError:  # ragged
        raise ValueError(f"{valid}, got ragged rows.") from None
    if rows.dtype.kind not in "iuf":  # booleans, strings and objects are not controls
        raise ValueError(f"{valid}, got {rows.dtype} values.")
    rows = rows.astype(float)
    if rows.ndim != 2 or rows.shape[1:] != (width,) or rows.shape[0] == 0:
        raise ValueError(f"{valid}, got shape {rows.shape}.")
    if not np.isfinite(rows).all():
        raise ValueError(f"{valid}, got NaN or inf.")
    return rows


class AIPoLTask(base.Task):
    """A dm_control task, unchanged, with a discrete action set and a ``'target'`` start.

    Args:
      task: Any dm_control ``base.Task``; its observation, reward, termination and episode
        start are kept as they are.
      physics: The physics the task runs on (for its action spec).
      target: ``target(physics, random)`` puts the physics in the task's good state; the
        ``'target'`` start calls it after the task's own episode initialisation.
      actions: (n_actions, action_dim) rows of the action spec (default: `default_actions`).
      start: ``'default'`` (the task's own start) or ``'target'``.
      name: (domain, task) names, for agent files and messages.
      bounds: (low, high) of each flat observation entry, for the agent's feature scaling
        (``observation_bounds``); None scales by the counter-demonstrations' range.
      symmetry: Signs of the flat observation under a mirror symmetry of the task
        (``observation_symmetry``), or None.
    """

    STARTS = ("default", "target")

    def __init__(
        self,
        task: base.Task,
        physics,
        target: Target,
        actions: np.ndarray | None = None,
        start: str = "default",
        name: tuple[str, str] | None = None,
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
        symmetry: np.ndarray | None = None,
    ) -> None:
        self.inner = task  # first: the random state below is the inner task's
        super().__init__(random=task.random)
        self.target = target
        self.start = validate_choice("start", start, self.STARTS)
        self.name = name
        spec = task.action_spec(physics)
        actions = default_actions(spec) if actions is None else _action_rows(actions, spec)
        if np.any(actions < spec.minimum) or np.any(actions > spec.maximum):
            raise ValueError(
                f"actions must lie in the action spec's range [{spec.minimum}, {spec.maximum}]."
            )
        actions.setflags(write=False)
        self._actions = actions
        size = len(flatten_observation(task.get_observation(physics)))
        self._bounds = None
        if bounds is not None:
            low, high = (np.asarray(b, dtype=float) for b in bounds)
            if low.shape != (size,) or high.shape != (size,) or not np.all(high > low):
                raise ValueError(f"bounds must be (low, high) of {size} entries with high > low.")
            self._bounds = (low, high)
        self._symmetry = None if symmetry is None else np.asarray(symmetry, dtype=float)
        if self._symmetry is not None and (
            self._symmetry.shape != (size,) or not np.all(np.abs(self._symmetry) == 1)
        ):
            raise ValueError(f"symmetry must be {size} signs (+1 or -1).")

    @property
    def actions(self) -> np.ndarray:
        """The discrete action set, shape (n_actions, action_dim), in action-spec units."""
        return self._actions

    # The random state is the inner task's own, read and replaced through ``_random`` (as
    # shimmy's DmControlCompatibilityV0 reseeds a task): one generator, the inner task's.
    @property
    def _random(self) -> np.random.RandomState:
        return self.inner._random

    @_random.setter
    def _random(self, value: np.random.RandomState) -> None:
        self.inner._random = value

    noise_dim = 0

    def sample_noise(self, size: int | tuple[int, ...] = ()) -> np.ndarray:
        size = (size,) if isinstance(size, int) else tuple(size)
        return np.zeros(size + (0,))

    def control(self, actions: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
        """``data.ctrl`` of actions (..., action_dim): dm_control's tasks set the action as is."""
        return np.asarray(actions, dtype=float)

    def goal_reached(self, observations: np.ndarray) -> np.ndarray:
        return np.zeros(np.shape(observations)[:-1], dtype=bool)

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Typical (low, high) of each flat observation entry, or None (the agent then scales
        its features by the counter-demonstrations' range)."""
        return self._bounds

    def observation_symmetry(self) -> np.ndarray | None:
        """Signs of the flat observation under the task's mirror symmetry, or None."""
        return self._symmetry

    def failed(self, observations: np.ndarray) -> np.ndarray:
        return np.zeros(np.shape(observations)[:-1], dtype=bool)

    # The task's own episode, unchanged -----------------------------------------------------

    def initialize_episode(self, physics) -> None:
        self.inner.initialize_episode(physics)
        if self.start == "target":
            self.target(physics, self.random)

    def before_step(self, action, physics) -> None:
        action = np.asarray(action, dtype=float)
        if action.shape != self._actions.shape[1:]:
            raise ValueError(
                f"action must have shape {self._actions.shape[1:]} (a row of task.actions), "
                f"got {action.shape}."
            )
        self.inner.before_step(action, physics)

    def after_step(self, physics) -> None:
        self.inner.after_step(physics)

    def action_spec(self, physics):
        return self.inner.action_spec(physics)

    def observation_spec(self, physics):
        return self.inner.observation_spec(physics)

    def get_observation(self, physics):
        return self.inner.get_observation(physics)

    def flat_observation(self, physics) -> np.ndarray:
        return flatten_observation(self.inner.get_observation(physics))

    def get_reward(self, physics) -> float:
        return self.inner.get_reward(physics)

    def get_termination(self, physics):
        return self.inner.get_termination(physics)


def load(
    domain_name: str,
    task_name: str,
    task_kwargs: dict | None = None,
    environment_kwargs: dict | None = None,
) -> control.Environment:
    """dm_control's ``domain_name`` ('dm_control/<domain>') task as an AIPoL-ready env.

    ``task_kwargs`` go to dm_control's task factory (``random``, ``time_limit``), except
    ``start`` ('default' or 'target') and ``actions`` (rows of the action spec), which
    `AIPoLTask` takes. The physics and the task are dm_control's own.
    """
    domain = domain_name[len(PREFIX) :]
    validate_choice("dm_control task", f"{domain}/{task_name}", [f"{d}/{t}" for d, t in RECIPES])
    task_kwargs = dict(task_kwargs or {})
    start = task_kwargs.pop("start", "default")
    actions = task_kwargs.pop("actions", None)
    factory = importlib.import_module(f"dm_control.suite.{domain}").SUITE[task_name]
    accepted = set(inspect.signature(factory).parameters) - {"environment_kwargs"}
    unknown = sorted(set(task_kwargs) - accepted)
    if unknown:
        valid = sorted(accepted | {"start", "actions"})
        raise ValueError(
            f"Unknown task_kwargs {unknown} for {domain_name}/{task_name}; valid: {valid}."
        )
    time_limit = task_kwargs.pop(
        "time_limit", inspect.signature(factory).parameters["time_limit"].default
    )
    if "random" in task_kwargs:
        task_kwargs["random"] = common.validate_random(task_kwargs["random"])
    environment_kwargs = common.check_environment_kwargs(environment_kwargs)
    original = factory(**task_kwargs, environment_kwargs=environment_kwargs)
    recipe = RECIPES[(domain, task_name)]
    task = AIPoLTask(
        original.task,
        original.physics,
        recipe.target,
        actions=actions if actions is not None else recipe.actions,
        start=start,
        name=(domain_name, task_name),
        bounds=recipe.bounds,
        symmetry=recipe.symmetry,
    )
    return common.make_environment(
        original.physics, task, time_limit, original.control_timestep(), environment_kwargs
    )
