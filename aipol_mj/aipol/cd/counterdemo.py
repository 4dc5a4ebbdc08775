"""Counter-demonstrations (paper Def. 1, Sec. 3.4) and the controller episodes they are made of.

A counter-demonstration (CD) starts in a good state (the task's ``'target'`` start) and follows
a trivial controller that lets the state drift away from it, so that its states come in
decreasing order of value (Eq. 3, `cd_ranks`). CDs are episodes of the task's own environment,
run here step by step.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np
from dm_control.rl import control

from aipol_mj.suite import protocol
from aipol_mj.suite.environment import (
    check_start,
    flat_observation,
    integration_state,
    n_sub_steps,
    neutral_action,
    seed_task,
    started_from,
    task_actions,
)
from aipol_mj.validation import validate_choice

#: The trivial controllers a CD follows (``AIPoLConfig.cd_controller``).
CONTROLLERS = ("neutral", "random")


@dataclasses.dataclass(frozen=True)
class CounterDemonstration:
    """One controller episode.

    Attributes:
      observations: (T, obs_dim) flat observations, the start first.
      states: (T, nstate) MuJoCo integration states (``mjSTATE_INTEGRATION``) of those steps;
        ``aipol_mj.model.TransitionModel.set_state`` puts an env back in any of them. None
        for traces rolled out in one batch by `random_trajectories`.
      actions: (T - 1,) indices into ``task.actions`` taken between consecutive states.
      terminated: Whether the episode ended by the task's termination before the requested
        length (the bicycle fell, the car reached its goal).
    """

    observations: np.ndarray
    states: np.ndarray | None
    actions: np.ndarray
    terminated: bool

    def __len__(self) -> int:
        return len(self.observations)


def cds_to_arrays(cds: Sequence[CounterDemonstration]) -> dict[str, np.ndarray]:
    """The observations of ``cds`` as two arrays (an agent file's ``cd_*``)."""
    return {"observations": np.concatenate([cd.observations for cd in cds]),
            "lengths": np.array([len(cd) for cd in cds])}


def cds_from_arrays(arrays: dict[str, np.ndarray], obs_dim: int) -> list[CounterDemonstration]:
    """Inverse of `cds_to_arrays` (observations only); a ValueError naming the bad array."""
    for name in ("observations", "lengths"):
        if name not in arrays:
            raise ValueError(f"no 'cd_{name}' array")
    observations, lengths = arrays["observations"], arrays["lengths"]
    if lengths.dtype.kind not in "iu" or lengths.ndim != 1 or not lengths.size or (
        lengths.min() < 1
    ):
        raise ValueError("'cd_lengths' must be positive integer counter-demonstration lengths")
    if observations.dtype.kind not in "biuf" or observations.ndim != 2 or (
        observations.shape[1] != obs_dim
    ):
        raise ValueError(f"'cd_observations' must be rows of {obs_dim} numbers")
    if lengths.sum() != observations.shape[0]:
        raise ValueError("'cd_lengths' do not add up to the rows of 'cd_observations'")
    return [
        CounterDemonstration(obs, np.empty((len(obs), 0)), np.empty(0, np.intp), False)
        for obs in np.split(observations, np.cumsum(lengths)[:-1])
    ]


def run_controller(
    env: control.Environment,
    start: str,
    choose_action: Callable[[], int],
    length: int,
) -> CounterDemonstration:
    """Resets ``env`` to ``start`` and follows ``choose_action`` for up to ``length`` states.

    The physics is stepped as ``env.step`` does (task.before_step, physics.step, after_step),
    without the env's time limit, so a CD may be longer than an episode.
    """
    task, physics = env.task, env.physics
    actions = task_actions(env)
    sub_steps = n_sub_steps(env)
    with started_from(env, start):
        env.reset()
    observations, states, taken = [flat_observation(env)], [integration_state(physics)], []
    terminated = False
    while len(observations) < length and not terminated:
        index = choose_action()
        task.before_step(actions[index], physics)
        physics.step(sub_steps)
        task.after_step(physics)
        taken.append(index)
        observations.append(flat_observation(env))
        states.append(integration_state(physics))
        terminated = task.get_termination(physics) is not None
    return CounterDemonstration(
        np.array(observations), np.array(states), np.array(taken, dtype=np.intp), terminated
    )


def make_controller(
    name: str, actions: np.ndarray, rng: np.random.Generator
) -> Callable[[], int]:
    """The CD controller ``name`` (`CONTROLLERS`) as a function returning action indices."""
    validate_choice("controller", name, CONTROLLERS)
    if name == "neutral":
        neutral = neutral_action(actions)
        return lambda: neutral
    n_actions = len(actions)
    return lambda: int(rng.integers(n_actions))


def counter_demonstrations(
    env: control.Environment,
    n: int,
    length: int,
    start: str = "target",
    controller: str = "neutral",
    seed: int = 0,
) -> list[CounterDemonstration]:
    """Generates ``n`` counter-demonstrations (paper Def. 1, Sec. 3.4).

    Each resets ``env`` to the task's ``start`` ('target': the goal state; 'random': a random
    state) and follows the ``controller`` ('neutral': the all-zero action; 'random': uniform
    over ``task.actions``) for ``length`` states, fewer if the episode terminates. ``seed``
    decides everything random: it reseeds the task's generator (random starts, task noise)
    and drives the random controller. The env is left wherever the last CD ended.

    Works on any dm_control task with a discrete action set ``task.actions`` and named starts
    (``task.STARTS``, ``task.start``).
    """
    for name, value, low in (("n", n, 1), ("length", length, 2)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}.")
    actions = task_actions(env)
    check_start(env, start)
    rng = np.random.default_rng(seed)
    choose = make_controller(controller, actions, rng)
    seed_task(env, int(rng.integers(2**31)))
    return [run_controller(env, start, choose, int(length)) for _ in range(int(n))]


def observation_symmetries(task) -> tuple[np.ndarray, ...]:
    """Every state symmetry the task declares, as signs (`observation_symmetry`); a
    ValueError for a task without one."""
    signs = protocol.observation_symmetries(task)
    if not signs:
        observation_symmetry(task)  # raises, naming the fix
    for each in signs:
        if each.ndim != 1 or not np.all(np.abs(each) == 1.0):
            raise ValueError(f"observation_symmetries() must give vectors of +-1, got {each}.")
    return signs


def check_spread(observations: Sequence[np.ndarray], features, tol: float = 1e-9) -> None:
    """A ValueError when no CD moves: every CD's feature rows are the same (spread 0), so
    that Eq. 3 ranks nothing and any ranker would fit a constant U."""
    spreads = [float(np.ptp(features(cd), axis=0).max()) if len(cd) > 1 else 0.0
               for cd in observations]
    if spreads and max(spreads) <= tol:
        raise ValueError(
            f"The {len(spreads)} counter-demonstrations never leave the target (their "
            "features' spread is 0): the goal is stable under the CD controller, so U would "
            "be constant. Use cd_controller='random', or a target that leaves the goal (a "
            "perturbed target, e.g. joint_target(..., perturbation=0.01))."
        )


def cd_ranks(
    cds: Sequence[CounterDemonstration | np.ndarray], ranking: str = "within"
) -> tuple[np.ndarray, np.ndarray | None]:
    """The ranks y of the CD states and their query groups, CDs concatenated in order.

    'within' (Eq. 3): within each CD, earlier states rank higher (y = -t, one group per CD).
    'steps_to_end': every state of every CD against every other, by its steps to the end of
    its CD (y = T - 1 - t, one group: None).
    """
    lengths = [len(cd) for cd in cds]
    if ranking == "within":
        ranks = np.concatenate([-np.arange(n, dtype=float) for n in lengths])
        groups = np.concatenate([np.full(n, k) for k, n in enumerate(lengths)])
        return ranks, groups
    if ranking == "steps_to_end":
        return np.concatenate([np.arange(n - 1, -1, -1, dtype=float) for n in lengths]), None
    raise ValueError(f"Unknown CD ranking {ranking!r}; valid: 'within', 'steps_to_end'.")


def observation_symmetry(task) -> np.ndarray:
    """The task's state symmetry as signs of the flat observation (``task.observation_symmetry()``).

    A task declares a symmetry when negating some observation entries maps every trajectory to
    another possible one (the bicycle's left-right mirror); a ValueError for a task without.
    """
    signs = protocol.observation_symmetry(task)
    if signs is None:
        raise ValueError(
            f"Task {type(task).__name__} declares no state symmetry "
            "(task.observation_symmetry()); cd_mirror needs one: set cd_mirror=False, or "
            "declare one, e.g. AIPoLTask(..., symmetries=[{'velocity': -1, ...}])."
        )
    signs = np.asarray(signs, dtype=float)
    if signs.ndim != 1 or not np.all(np.abs(signs) == 1.0):
        raise ValueError(f"observation_symmetry() must give a vector of +-1, got {signs}.")
    return signs
