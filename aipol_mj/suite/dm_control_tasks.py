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
neutral action leaves an unstable equilibrium instead of sitting on it (*: _sparse too).

=====================  ===========================================================
task                   target
=====================  ===========================================================
cartpole/balance*      cart at the centre, pole upright, at rest; actions {-0.3, 0, 0.3}
cartpole/swingup*      the same
pendulum/swingup       pole upright, at rest
acrobot/swingup*       both links upright (tip at the target above), at rest
point_mass/easy        the mass on the target, at rest; mirrored in x, y and both
reacher/easy, /hard    the fingertip on the episode's target, at rest; U reads
                       ``to_target``, ``velocity``, mirrored in x, y, both; 25 actions
ball_in_cup/catch      the cup at rest, the ball resting in it; mirrored in x
=====================  ===========================================================

Any other dm_control task loads given its goal: ``load('dm_control/<domain>', task,
target={joint: qpos, ...})``, or ``AIPoLTask.from_env(env, target=...)`` wraps its env.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import itertools
import logging
from collections.abc import Callable, Mapping

import numpy as np
from dm_control.rl import control
from dm_control.suite import base

from aipol_mj.suite import common
from aipol_mj.suite.common import flatten_observation
from aipol_mj.validation import validate_choice

PREFIX = "dm_control/"
_LOG = logging.getLogger("aipol_mj")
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
      symmetries: Mirror symmetries by observation key (`AIPoLTask`'s ``symmetries``), over
        ``symmetry``.
      features: The observation keys U reads (None: every entry).
    """

    target: Target
    bounds: tuple[tuple[float, ...], tuple[float, ...]] | Mapping[str, tuple] | str
    symmetry: tuple[float, ...] | None = None
    actions: tuple[tuple[float, ...], ...] | str | None = None
    symmetries: tuple[Mapping[str, object], ...] | None = None
    features: tuple[str, ...] | None = None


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


def _point_mass_at_target(physics, random: np.random.RandomState) -> None:
    """The mass on the target (the arena's centre), at rest, nudged by up to 0.01 m."""
    physics.data.qpos[:] = _PERTURBATION * random.uniform(-1.0, 1.0, size=2)
    physics.data.qvel[:] = 0.0


def reacher_on_target(physics, random: np.random.RandomState) -> None:
    """The fingertip on this episode's target (two-link inverse kinematics, the elbow on a
    random side when the wrist's range allows both), at rest."""
    model = physics.named.model
    upper = float(np.linalg.norm(model.body_pos["hand"][:2]))
    lower = float(np.linalg.norm(model.body_pos["finger"][:2]))
    x, y = model.geom_pos["target"][:2] - model.body_pos["arm"][:2]
    reach = np.clip(np.hypot(x, y), abs(upper - lower) + 1e-6, upper + lower - 1e-6)
    cos_wrist = (reach**2 - upper**2 - lower**2) / (2 * upper * lower)
    wrist = np.arccos(np.clip(cos_wrist, -1.0, 1.0))
    limit = np.deg2rad(160.0) if not model.jnt_limited["wrist"] else model.jnt_range["wrist"][1]
    wrist = min(wrist, float(limit)) * (1 if random.uniform() < 0.5 else -1)
    shoulder = np.arctan2(y, x) - np.arctan2(lower * np.sin(wrist), upper + lower * np.cos(wrist))
    physics.named.data.qpos["shoulder"] = shoulder
    physics.named.data.qpos["wrist"] = wrist
    physics.data.qvel[:] = 0.0


def _ball_in_cup_at_rest(physics, random: np.random.RandomState) -> None:
    """The cup at its springs' rest, nudged by up to 0.01 m; the ball on the cup's bottom
    (in its target box), at rest."""
    cup = _PERTURBATION * random.uniform(-1.0, 1.0, size=2)
    # The ball's joints are world slides from (0, 0.2), the cup's bottom inside is at 0.508.
    physics.named.data.qpos[["cup_x", "cup_z", "ball_x", "ball_z"]] = [
        cup[0], cup[1], cup[0], cup[1] + 0.335]
    physics.data.qvel[:] = 0.0


_FLIP_X = {"position": (-1.0, 1.0), "velocity": (-1.0, 1.0)}
_FLIP_Y = {"position": (1.0, -1.0), "velocity": (1.0, -1.0)}
_CUP_FLIP = {"position": (-1.0, 1.0, -1.0, 1.0), "velocity": (-1.0, 1.0, -1.0, 1.0)}
# The planar arm mirrored across the world's x axis, its y axis, and both (a half turn), in
# what U reads; the joint angles (not read) keep their sign (the y mirror maps them to pi - q,
# no sign flip).
_REACHER_MIRRORS = (
    {"to_target": (1.0, -1.0), "velocity": -1.0},
    {"to_target": (-1.0, 1.0), "velocity": -1.0},
    {"to_target": -1.0},
)
# Five torque levels per joint, every pair: stops fine enough for the hard task's small target.
_TORQUES = (-1.0, -0.3, 0.0, 0.3, 1.0)
_REACHER = Recipe(
    reacher_on_target,
    # U reads the goal-relative entries only: where the target sits each episode is not in U.
    bounds={"position": (-np.pi, np.pi), "to_target": (-0.45, 0.45), "velocity": (-20.0, 20.0)},
    features=("to_target", "velocity"),
    symmetries=_REACHER_MIRRORS,
    actions=tuple(itertools.product(_TORQUES, _TORQUES)),
)
#: Goal tasks of dm_control: a goal state, bounds by observation key.
GOAL_RECIPES: Mapping[tuple[str, str], Recipe] = {
    # (position x, y; velocity x, y); mirrored in x, in y, and in both.
    ("point_mass", "easy"): Recipe(
        _point_mass_at_target,
        bounds={"position": (-0.3, 0.3), "velocity": (-1.0, 1.0)},
        symmetries=(_FLIP_X, _FLIP_Y, {"position": -1.0, "velocity": -1.0}),
    ),
    ("reacher", "easy"): _REACHER,
    ("reacher", "hard"): _REACHER,
    # (cup x, z, ball x, z; their velocities); mirrored in x.
    ("ball_in_cup", "catch"): Recipe(
        _ball_in_cup_at_rest,
        bounds={"position": ((-0.4, -0.4, -0.5, -0.1), (0.4, 0.4, 0.5, 0.8)),
                "velocity": (-5.0, 5.0)},
        symmetries=(_CUP_FLIP,),
    ),
}
RECIPES = {**RECIPES, **GOAL_RECIPES}
TASKS: tuple[tuple[str, str], ...] = tuple((PREFIX + d, t) for d, t in RECIPES)


#: The most rows of the full {low, middle, high} product action set (3 ** 6: 6 actuators).
MAX_PRODUCT_ACTIONS = 3**6
#: The kinds of default action sets (``actions=`` of `AIPoLTask` and ``task_kwargs``).
ACTION_SETS = ("auto", "product", "one_at_a_time")


def default_actions(action_spec, kind: str = "auto") -> np.ndarray:
    """The default discrete action set of an action spec, (n_actions, n_actuators).

    ``'product'``: {low, middle, high} per actuator, all combinations (3 ** n_actuators rows;
    refused above `MAX_PRODUCT_ACTIONS`, before any row is built). ``'one_at_a_time'``: the
    neutral action and each actuator alone at its low and its high, the others in the middle
    (2 n + 1 rows). ``'auto'`` (default): the product up to `MAX_PRODUCT_ACTIONS` rows (6
    actuators), one at a time beyond. The middle is 0 when the range holds it (then the
    all-middle row is the neutral, all-zero action).
    """
    validate_choice("actions", kind, ACTION_SETS)
    low = np.asarray(action_spec.minimum, dtype=float).ravel()
    high = np.asarray(action_spec.maximum, dtype=float).ravel()
    n = len(low)
    if kind == "auto":
        kind = "product" if 3**n <= MAX_PRODUCT_ACTIONS else "one_at_a_time"
    middle = np.where((low <= 0) & (high >= 0), 0.0, (low + high) / 2)
    if kind == "product":
        if 3**n > MAX_PRODUCT_ACTIONS:
            raise ValueError(
                f"The product action set of {n} actuators has 3**{n} = {3**n:.3g} rows, more "
                f"than MAX_PRODUCT_ACTIONS = {MAX_PRODUCT_ACTIONS}; use "
                f"actions='one_at_a_time' ({2 * n + 1} rows) or give the rows."
            )
        levels = np.stack([low, middle, high], axis=1)
        return np.array(list(itertools.product(*levels)), dtype=float)
    rows = np.tile(middle, (2 * n + 1, 1))
    rows[1 + 2 * np.arange(n), np.arange(n)] = low
    rows[2 + 2 * np.arange(n), np.arange(n)] = high
    return rows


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


#: Bounds given by observation key: key -> (low, high), each a number or one per element.
KeyedBounds = Mapping[str, tuple]
#: A mirror symmetry by observation key: key -> sign (a number, or one per element); the
#: keys left out keep their sign (+1).
KeyedSigns = Mapping[str, object]


def joint_target(qpos: Mapping[str, object], perturbation: float = 0.0) -> Target:
    """A `Target` that puts each named joint at its ``qpos`` value (a number, or one per
    coordinate of the joint), at rest (every velocity 0), plus ``perturbation`` times a
    uniform draw in [-1, 1] per named coordinate. ``AIPoLTask(target={...})`` builds it."""
    if not isinstance(qpos, Mapping) or not qpos:
        raise ValueError(f"target must be a callable (physics, random) or a non-empty mapping "
                         f"of joint name -> qpos value, got {qpos!r}.")
    values = {str(name): np.asarray(value, dtype=float) for name, value in qpos.items()}

    def target(physics, random: np.random.RandomState) -> None:
        named = physics.named.data.qpos
        for name, value in values.items():
            noise = perturbation * random.uniform(-1.0, 1.0, size=value.shape)
            named[name] = value + noise
        physics.data.qvel[:] = 0.0

    target.qpos = values
    return target


def observation_layout(task: base.Task, physics) -> list[tuple[str, int]]:
    """(key, size) of each entry of the task's observation, in the flat observation's order."""
    observation = task.get_observation(physics)
    if not isinstance(observation, Mapping):
        return [("observation", int(np.size(observation)))]
    return [(str(key), int(np.size(value))) for key, value in observation.items()]


def _slices(layout) -> dict[str, slice]:
    ends = np.cumsum([size for _, size in layout])
    return {key: slice(int(end - size), int(end))
            for (key, size), end in zip(layout, ends, strict=True)}


def _check_keys(what: str, keys, layout) -> None:
    valid = [key for key, _ in layout]
    unknown = [key for key in keys if key not in valid]
    if unknown:
        raise ValueError(f"{what} names observation entries {unknown} that the task has not; "
                         f"valid: {', '.join(map(repr, valid))}.")


def _keyed_signs(signs, layout) -> np.ndarray:
    """A symmetry (by key, or flat signs) as flat signs of the observation, checked."""
    size = sum(n for _, n in layout)
    if isinstance(signs, Mapping):
        _check_keys("symmetries", signs, layout)
        flat = np.ones(size)
        for key, part in _slices(layout).items():
            if key in signs:
                value = np.asarray(signs[key], dtype=float)
                if value.ndim and value.shape != (part.stop - part.start,):
                    raise ValueError(f"symmetries[{key!r}] must be one sign or "
                                     f"{part.stop - part.start} signs, got shape {value.shape}.")
                flat[part] = value
    else:
        flat = np.asarray(signs, dtype=float)
    if flat.shape != (size,) or not np.all(np.abs(flat) == 1):
        raise ValueError(f"symmetry must be {size} signs (+1 or -1), or a mapping of "
                         f"observation key -> sign (keys: {[k for k, _ in layout]}).")
    return flat


def _checked_actions(actions, spec) -> np.ndarray:
    """The action rows (read-only): a named set (`default_actions`) or rows of the spec,
    inside its range."""
    if actions is None or isinstance(actions, str):
        actions = default_actions(spec, actions or "auto")
    else:
        actions = _action_rows(actions, spec)
    if np.any(actions < spec.minimum) or np.any(actions > spec.maximum):
        raise ValueError(
            f"actions must lie in the action spec's range [{spec.minimum}, {spec.maximum}]."
        )
    actions.setflags(write=False)
    return actions


def _feature_columns(features, layout) -> np.ndarray:
    """The flat observation indices of the ``features`` keys, in the layout's order."""
    if isinstance(features, str) or not features:
        raise ValueError(f"features must be a non-empty sequence of observation keys, "
                         f"got {features!r}.")
    _check_keys("features", features, layout)
    parts = _slices(layout)
    return np.concatenate(
        [np.arange(parts[k].start, parts[k].stop) for k, _ in layout if k in features]
    )


def _flat_bounds(bounds, size: int) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the flat observation, checked: ``size`` entries each, high > low."""
    low, high = (np.asarray(b, dtype=float) for b in bounds)
    if low.shape != (size,) or high.shape != (size,) or not np.all(high > low):
        raise ValueError(f"bounds must be (low, high) of {size} entries with high > low, "
                         "or a mapping of observation key -> (low, high).")
    return low, high


class AIPoLTask(base.Task):
    """A dm_control task, unchanged, with a discrete action set and a ``'target'`` start.

    The observation entries are named by their keys (``observation_layout``): bounds,
    symmetries and features can be given by key, e.g. for dm_control's reacher
    ``bounds={"to_target": (-0.3, 0.3)}, features=("to_target", "velocity")``. A task whose
    goal moves each episode (the reacher's target) lets U see where the goal is by reading
    goal-relative entries only (``features=("to_target", "velocity")``); with absolute ones
    the goal's place leaks into U.

    Args:
      task: Any dm_control ``base.Task``; its observation, reward, termination and episode
        start are kept as they are.
      physics: The physics the task runs on (for its action spec).
      target: ``target(physics, random)`` puts the physics in the task's good state; the
        ``'target'`` start calls it after the task's own episode initialisation. A mapping
        of joint name -> qpos value is `joint_target` of it (those joints there, at rest).
      actions: (n_actions, action_dim) rows of the action spec, or the name of a default set
        (`ACTION_SETS`, `default_actions`; default ``'auto'``: every {-1, 0, +1} combination
        up to 6 actuators, one actuator at a time beyond).
      start: ``'default'`` (the task's own start) or ``'target'``.
      name: (domain, task) names, for agent files and messages.
      bounds: The typical range of the observation, for the agent's feature scaling
        (``observation_bounds``): a mapping of observation key -> (low, high) (numbers, or
        one per element), the keys left out estimated from random rollouts
        (`estimated_bounds`); ``'estimate'``: every key estimated; (low, high) of the flat
        observation; or None: the agent scales by the counter-demonstrations' range.
      symmetry: Signs of the flat observation under one mirror symmetry (as ``symmetries``
        with one entry).
      symmetries: Mirror symmetries of the task, any number (``observation_symmetries``;
        ``cd_mirror`` adds every CD under each): each a mapping of observation key -> sign
        (a number, or one per element; keys left out keep +1), or flat signs.
      features: The observation keys U and Q read (``feature_columns``); None: all of them.
      n_sub_steps: Physics steps per control step of the rollouts that estimate bounds.
    """

    STARTS = ("default", "target")

    def __init__(
        self,
        task: base.Task,
        physics,
        target: Target | Mapping[str, object],
        actions: np.ndarray | str | None = None,
        start: str = "default",
        name: tuple[str, str] | None = None,
        bounds: tuple[np.ndarray, np.ndarray] | KeyedBounds | str | None = None,
        symmetry: np.ndarray | KeyedSigns | None = None,
        *,
        symmetries: list | tuple | None = None,
        features: tuple[str, ...] | None = None,
        n_sub_steps: int = 1,
    ) -> None:
        self.inner = task  # first: the random state below is the inner task's
        super().__init__(random=task.random)
        if isinstance(target, Mapping):
            target = joint_target(target)
        elif not callable(target):
            raise ValueError(f"target must be a callable (physics, random) or a mapping of "
                             f"joint name -> qpos value, got {target!r}.")
        self.target = target
        self.start = validate_choice("start", start, self.STARTS)
        self.name = name
        self._actions = _checked_actions(actions, task.action_spec(physics))
        self.layout = observation_layout(task, physics)
        if symmetry is not None and symmetries is not None:
            raise ValueError("Give symmetry (one) or symmetries (any number), not both.")
        declared = [symmetry] if symmetry is not None else list(symmetries or ())
        self._symmetries = tuple(_keyed_signs(signs, self.layout) for signs in declared)
        self._symmetry = self._symmetries[0] if self._symmetries else None
        self._columns = None if features is None else _feature_columns(features, self.layout)
        self.estimated_bounds: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._bounds = None
        if isinstance(bounds, str) or isinstance(bounds, Mapping):
            self._bounds = self._keyed_bounds(bounds, physics, int(n_sub_steps))
        elif bounds is not None:
            self._bounds = _flat_bounds(bounds, sum(n for _, n in self.layout))

    def _keyed_bounds(self, bounds, physics, n_sub_steps: int):
        """Flat (low, high) from bounds by key, the keys not given estimated."""
        if isinstance(bounds, str):
            validate_choice("bounds", bounds, ("estimate",))
            bounds = {}
        _check_keys("bounds", bounds, self.layout)
        size = sum(n for _, n in self.layout)
        low, high = np.empty(size), np.empty(size)
        parts = _slices(self.layout)
        for key, part in parts.items():
            if key in bounds:
                try:
                    lo, hi = bounds[key]
                except (TypeError, ValueError):
                    raise ValueError(f"bounds[{key!r}] must be (low, high).") from None
                low[part], high[part] = lo, hi
        missing = [key for key, _ in self.layout if key not in bounds]
        if missing:
            lo, hi = estimate_bounds(self, physics, n_sub_steps)
            for key in missing:
                low[parts[key]], high[parts[key]] = lo[parts[key]], hi[parts[key]]
                self.estimated_bounds[key] = (lo[parts[key]].copy(), hi[parts[key]].copy())
            ranges = {key: ", ".join(f"{a:.3g}..{b:.3g}" for a, b in zip(*v, strict=True))
                      for key, v in self.estimated_bounds.items()}
            _LOG.info("%s: observation bounds estimated from random rollouts: %s",
                      "/".join(self.name) if self.name else type(self.inner).__name__,
                      "; ".join(f"{key} [{text}]" for key, text in ranges.items()))
        if not (np.isfinite(low).all() and np.isfinite(high).all() and np.all(high > low)):
            raise ValueError("bounds must be finite (low, high) with high > low for every "
                             "entry.")
        return low, high

    def bounds_by_key(self) -> dict[str, tuple[np.ndarray, np.ndarray]] | None:
        """The observation bounds by key, (low, high) arrays (None: scaled by the CDs);
        `estimated_bounds` holds those that were estimated from random rollouts."""
        if self._bounds is None:
            return None
        return {key: (self._bounds[0][part].copy(), self._bounds[1][part].copy())
                for key, part in _slices(self.layout).items()}

    @classmethod
    def from_env(
        cls,
        env: control.Environment,
        target: Target | Mapping[str, object] | None = None,
        *,
        actions: np.ndarray | str | None = None,
        bounds: tuple | KeyedBounds | str | None = "estimate",
        symmetries: list | tuple | None = None,
        features: tuple[str, ...] | None = None,
        start: str = "default",
        name: tuple[str, str] | None = None,
    ) -> control.Environment:
        """dm_control's own ``env`` (e.g. ``dm_control.suite.load('reacher', 'easy')``) made
        AIPoL-ready in one call: the same physics, task, control timestep, time limit and
        options (flat observation, legacy step), the task wrapped in `AIPoLTask`.

        Only ``target`` is required; ``bounds`` default to estimates from random rollouts
        (``env.task.estimated_bounds``). The other arguments are `AIPoLTask`'s.
        """
        if not isinstance(env, control.Environment):
            raise ValueError(f"from_env takes dm_control's control.Environment (e.g. "
                             f"dm_control.suite.load's), got {type(env).__name__}.")
        if isinstance(env.task, AIPoLTask):
            raise ValueError("This env's task is already an AIPoLTask (AIPoL-ready).")
        physics = env.physics
        n_sub_steps = int(round(env.control_timestep() / physics.timestep()))
        if target is None:
            joints = [physics.model.id2name(j, "joint") for j in range(physics.model.njnt)]
            example = ", ".join(f"{j!r}: 0.0" for j in joints if j)
            raise ValueError(
                "AIPoLTask.from_env needs the task's goal: target, a mapping of joint name -> "
                f"qpos value, e.g. AIPoLTask.from_env(env, target={{{example}}}), or a "
                "callable target(physics, random) that puts the physics in the goal state.")
        task = cls(env.task, physics, target, actions=actions, start=start, name=name,
                   bounds=bounds, symmetries=symmetries, features=features,
                   n_sub_steps=n_sub_steps)
        ready = control.Environment(
            physics, task, n_sub_steps=n_sub_steps,
            flat_observation=env._flat_observation, legacy_step=physics.legacy_step,
        )
        # dm_control keeps the limit in steps only; copied as is, never rounded through time.
        ready._step_limit = env._step_limit
        return ready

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
        """Signs of the flat observation under the task's (first) mirror symmetry, or None."""
        return self._symmetry

    def observation_symmetries(self) -> tuple[np.ndarray, ...]:
        """Signs of the flat observation under each declared mirror symmetry (maybe none)."""
        return self._symmetries

    def feature_columns(self) -> np.ndarray | None:
        """Flat observation indices of the ``features`` keys (None: every entry)."""
        return self._columns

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


def estimate_bounds(
    task: AIPoLTask, physics, n_sub_steps: int = 1, episodes: int = 8, steps: int = 100,
    hold: int = 5, seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the flat observation over random rollouts, widened by a tenth of the
    range (entries a symmetry negates: centred on 0).

    ``episodes`` episodes on a copy of ``physics`` (the env's own is left as it is), half from
    the task's own start and half from its target, each ``steps`` control steps of random
    actions of ``task.actions`` held ``hold`` steps each; the task's generator is put back, so
    the env's episodes are the same as without the estimate.
    """
    sim = physics.copy(share_model=False)
    inner = task.inner
    saved = inner._random
    random = inner._random = np.random.RandomState(seed)
    rows = []
    try:
        for episode in range(episodes):
            with sim.reset_context():
                inner.initialize_episode(sim)
                if episode % 2:
                    task.target(sim, random)
            rows.append(flatten_observation(inner.get_observation(sim)))
            for step in range(steps):
                if step % hold == 0:
                    action = task.actions[random.randint(len(task.actions))]
                inner.before_step(action, sim)
                try:
                    sim.step(n_sub_steps)
                except Exception:  # a diverged rollout ends early (dm_control's PhysicsError)
                    break
                inner.after_step(sim)
                rows.append(flatten_observation(inner.get_observation(sim)))
    finally:
        inner._random = saved
    rows = np.array(rows)
    low, high = rows.min(axis=0), rows.max(axis=0)
    margin = np.where(high - low > 1e-6, 0.1 * (high - low), 0.5)
    low, high = low - margin, high + margin
    for signs in task.observation_symmetries():
        widest = np.maximum(np.abs(low), np.abs(high))
        low = np.where(signs < 0, -widest, low)
        high = np.where(signs < 0, widest, high)
    return low, high


def _factory_kwargs(factory, task_kwargs: dict, name: str) -> float | None:
    """Checks ``task_kwargs`` against dm_control's task ``factory`` (``random`` validated in
    place) and takes out its ``time_limit``: the one given, else the factory's default."""
    accepted = set(inspect.signature(factory).parameters) - {"environment_kwargs"}
    unknown = sorted(set(task_kwargs) - accepted)
    if unknown:
        valid = sorted(accepted | {"start", "actions"})
        raise ValueError(f"Unknown task_kwargs {unknown} for {name}; valid: {valid}.")
    own_limit = inspect.signature(factory).parameters.get("time_limit")
    time_limit = task_kwargs.pop("time_limit", None if own_limit is None else own_limit.default)
    if "random" in task_kwargs:
        task_kwargs["random"] = common.validate_random(task_kwargs["random"])
    return time_limit


def _ready_parts(recipe: Recipe | None, ready: Mapping[str, object]) -> dict[str, object]:
    """`AIPoLTask`'s target, bounds, symmetries and features: the recipe's, ``ready`` over
    them (its None values left out), bounds estimated where neither gives them."""
    parts = {} if recipe is None else dict(
        target=recipe.target, bounds=recipe.bounds, features=recipe.features,
        symmetries=None if recipe.symmetry is None else [recipe.symmetry],
    )
    if recipe is not None and recipe.symmetries is not None:
        parts["symmetries"] = recipe.symmetries
    parts.update({name: value for name, value in ready.items() if value is not None})
    parts.setdefault("bounds", "estimate")
    return parts


def _stock_tasks() -> tuple[str, ...]:
    from dm_control import suite as dm_suite

    return tuple(f"{d}/{t}" for d, t in dm_suite.ALL_TASKS)


def load(
    domain_name: str,
    task_name: str,
    task_kwargs: dict | None = None,
    environment_kwargs: dict | None = None,
    **ready: object,
) -> control.Environment:
    """dm_control's ``domain_name`` ('dm_control/<domain>') task as an AIPoL-ready env.

    ``task_kwargs`` go to dm_control's task factory (``random``, ``time_limit``), except
    ``start`` ('default' or 'target') and ``actions`` (rows of the action spec, or a name of
    `ACTION_SETS`), which `AIPoLTask` takes. The physics, the task, its control timestep and
    time limit are dm_control's own. Any task of dm_control's suite loads: those of `RECIPES`
    as they are, any other once given its goal (``target=``); ``ready`` holds `AIPoLTask`'s
    ``target``, ``bounds``, ``symmetries`` and ``features``, over the recipe's.
    """
    domain = domain_name[len(PREFIX) :]
    key = (domain, task_name)
    unknown = sorted(set(ready) - {"target", "bounds", "symmetries", "features"})
    if unknown:
        raise ValueError(f"Unknown arguments {unknown} for {domain_name}/{task_name}; valid: "
                         "'target', 'bounds', 'symmetries', 'features'.")
    if key not in RECIPES:
        validate_choice("dm_control task", f"{domain}/{task_name}", _stock_tasks())
    task_kwargs = dict(task_kwargs or {})
    start = task_kwargs.pop("start", "default")
    actions = task_kwargs.pop("actions", None)
    factory = importlib.import_module(f"dm_control.suite.{domain}").SUITE[task_name]
    time_limit = _factory_kwargs(factory, task_kwargs, f"{domain_name}/{task_name}")
    environment_kwargs = common.check_environment_kwargs(environment_kwargs)
    original = factory(**task_kwargs, environment_kwargs=environment_kwargs)
    if key not in RECIPES and ready.get("target") is None:
        physics = original.physics
        joints = [physics.model.id2name(j, "joint") for j in range(physics.model.njnt)]
        example = ", ".join(f"{j!r}: 0.0" for j in joints if j)
        raise ValueError(
            f"dm_control's {domain}/{task_name} has no recipe here, so AIPoL needs its goal "
            f"state: aipol_mj.suite.load({domain_name!r}, {task_name!r}, target={{{example}}}) "
            "(joint name -> qpos value, at rest; here every joint at 0) or "
            "target=lambda physics, random: ... (sets physics.data); recipes: "
            f"{', '.join(f'{d}/{t}' for d, t in RECIPES)}."
        )
    if time_limit is None:  # a factory without the argument: the env's own limit
        time_limit = original._step_limit * original.control_timestep()
    recipe = RECIPES.get(key)
    if actions is None and recipe is not None:
        actions = recipe.actions
    n_sub_steps = int(round(original.control_timestep() / original.physics.timestep()))
    task = AIPoLTask(
        original.task, original.physics, actions=actions, start=start,
        name=(domain_name, task_name), n_sub_steps=n_sub_steps, **_ready_parts(recipe, ready),
    )
    return common.make_environment(
        original.physics, task, time_limit, original.control_timestep(), environment_kwargs
    )
