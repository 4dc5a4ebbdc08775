"""The memory estimate of a config: the largest arrays of ``fit`` and of the planner, on a
task of given sizes, refused before any work when they exceed the machine's memory."""

from __future__ import annotations

import os
from typing import Any


def _shown(options: Any, prefix: str, *names: str) -> str:
    values = options.to_dict()
    return ", ".join(f"{prefix}{name}={values[name]!r}" for name in names)


def _step_bytes(obs_dim: int, noise_dim: int, sub_steps: int) -> int:
    """Bytes one predicted control step of a batched rollout holds, roughly (float64): its
    action index and action, its noise, its observation, and per physics step its control
    and recorded observation (``aipol_mj.model``; measured within 10 % on the mountain car)."""
    return 8 * (2 + noise_dim + obs_dim + sub_steps * (1 + obs_dim))


def memory_parts(config: Any, obs_dim: int, n_actions: int, noise_dim: int,
                 sub_steps: int = 1) -> list[tuple[str, str, int]]:
    """(what, the fields that scale it with their values, bytes) of each of the largest
    arrays of ``fit`` and of the planner, roughly (float64), on a task of these sizes
    (``sub_steps``: physics steps per control step); the near-goal agent's included."""
    cd, u, q = config.cd, config.u, config.q
    cds = u.ensemble * cd.n_cds * cd.length * (2 if cd.mirror else 1)
    shown = f"{_shown(cd, 'cd.', 'n_cds', 'length')}, {_shown(u, 'u.', 'ensemble')}"
    parts = [("the counter-demonstrations", shown, 8 * cds * obs_dim)]
    step = _step_bytes(obs_dim, noise_dim, sub_steps)
    if q is not None:
        from aipol_mj.aipol.value.traces import trace_length

        # Q's traces: ceil(transitions / (length - 1)) episodes rolled out in one batch, an
        # episode cut to the transitions still wanted (`traces.random_trajectories`), then
        # every transition they hold as Q's triplets and feature rows: s, s^(h) and their
        # features, U at both, the action.
        length = trace_length(q.episode_length, q.transitions, q.horizon + q.tail)
        episodes = -(-q.transitions // (length - 1))
        collected = episodes * (length - 1)
        parts.append(("Q's random-controller traces",
                      _shown(q, "q.", "transitions", "episode_length"),
                      episodes * length * step + 8 * collected * (4 * obs_dim + 3)))
        return parts
    planner = config.planner
    draws = planner.noise_samples if noise_dim else 0
    parts.append(("the noise draws", f"planner.noise_samples={planner.noise_samples!r}",
                  8 * draws * planner.horizon() * noise_dim))
    rows, steps, shown = planner.batch(n_actions)
    if draws:
        shown += f", planner.noise_samples={planner.noise_samples!r}"
    # Every branch of a decision (each noise draw its own) rolled out in one batch.
    parts.append((f"the {config.planner_name} planner's branches", shown,
                  rows * max(draws, 1) * steps * step))
    near = config.near_goal_config()
    if near is not None:
        parts += [(f"the near-goal agent's {what.removeprefix('the ')}", f"near_goal {shown}",
                   size)
                  for what, shown, size in memory_parts(near, obs_dim, n_actions, noise_dim,
                                                        sub_steps)]
    return parts


def check_task_sizes(config: Any, obs_dim: int, n_actions: int, noise_dim: int, memory: int,
                     sub_steps: int = 1) -> None:
    """Refuses, before any work, what ``config`` cannot do on a task of these sizes: what
    its planners refuse (the greedy one's ``tail_top`` beyond the continuations of a first
    action), or arrays beyond ``memory`` bytes; a one-line ValueError names the fields."""
    for each, prefix in ((config, ""), (config.near_goal_config(), "near_goal ")):
        if each is not None and each.planner is not None:
            each.planner.check_task(n_actions, prefix)
    parts = memory_parts(config, obs_dim, n_actions, noise_dim, sub_steps)
    needed = sum(size for _, _, size in parts)
    if needed > memory:
        what, fields, size = max(parts, key=lambda part: part[2])
        raise ValueError(
            f"This config needs about {needed / 2**30:.3g} GiB, more than this machine's "
            f"{memory / 2**30:.3g} GiB; {size / 2**30:.3g} GiB of it for {what} "
            f"({fields}): lower them."
        )


def memory_limit() -> int:
    """The machine's physical memory in bytes."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not POSIX: assume 64 GiB
        return 64 << 30


def check_env_sizes(config: Any, env: Any) -> None:
    """A ValueError naming the fields whose arrays would not fit in memory on ``env``'s task
    (a dm_control env)."""
    from aipol_mj.suite import protocol
    from aipol_mj.suite.environment import flat_observation, n_sub_steps

    config.check_task_sizes(
        len(flat_observation(env)), len(env.task.actions), protocol.noise_dim(env.task),
        memory=memory_limit(), sub_steps=n_sub_steps(env),
    )
