"""A dm_control-style suite of the AIPoL benchmarks.

    from aipol_mj import suite
    env = suite.load("mountain_car", "climb", task_kwargs={"friction": 0.01, "random": 0})

Every task offers a discrete action set (``env.task.actions``), named starts
(``task_kwargs['start']``, with ``'target'`` the goal state) and sensor-only observations, so
that ``aipol_mj.model.TransitionModel`` predicts it exactly. ``load`` also builds dm_control's
own tasks made AIPoL-ready (``'dm_control/<domain>'``, `DM_CONTROL_TASKS`) and the reference
tasks given by their equations (``'reference/bicycle'``, the paper's own bicycle,
`REFERENCE_TASKS`), which bring their own transition model and have no MJCF to render.
"""

from __future__ import annotations

import collections
import importlib
import inspect
from collections.abc import Mapping

from dm_control.rl import control

from aipol_mj import catalog
from aipol_mj.reference import bicycle as reference_bicycle
from aipol_mj.suite import common, dm_control_tasks
from aipol_mj.validation import validate_bool, validate_choice, validate_number

#: The suite's domains, as the domain registry (`aipol_mj.catalog`) lists their modules.
_DOMAINS = {
    domain: importlib.import_module(module)
    for domain, module in catalog.modules(catalog.SUITE).items()
}


def _tasks_by_tag(tag: str | None) -> tuple[tuple[str, str], ...]:
    return tuple(
        (domain, task)
        for domain, module in sorted(_DOMAINS.items())
        for task in (module.SUITE if tag is None else module.SUITE.tagged(tag))
    )


ALL_TASKS = _tasks_by_tag(None)
BENCHMARKING = _tasks_by_tag("benchmarking")
#: dm_control's own tasks that ``load`` makes AIPoL-ready, as ("dm_control/<domain>", task).
DM_CONTROL_TASKS = dm_control_tasks.TASKS
#: The tasks given by their equations (``aipol_mj.reference``): their factories by name.
_REFERENCE: dict[str, dict] = {}
for _entry in catalog.TASKS:
    if _entry.source == catalog.REFERENCE:
        _REFERENCE.setdefault(_entry.domain, {})[_entry.task] = importlib.import_module(
            _entry.module).load
del _entry
#: Those tasks, as ("reference/<domain>", task).
REFERENCE_TASKS = tuple(
    (domain, task) for domain, tasks in _REFERENCE.items() for task in sorted(tasks)
)
TASKS_BY_DOMAIN = collections.OrderedDict(
    (domain, tuple(sorted(module.SUITE))) for domain, module in sorted(_DOMAINS.items())
)


def load(
    domain_name: str,
    task_name: str,
    task_kwargs: dict | None = None,
    environment_kwargs: dict | None = None,
    visualize_reward: bool = False,
    **ready: object,
) -> control.Environment:
    """Returns the environment of ``task_name`` in ``domain_name``, as ``dm_control.suite.load``.

    Args:
      domain_name: One of ``TASKS_BY_DOMAIN``, ``'dm_control/<domain>'`` for dm_control's
        own task (`DM_CONTROL_TASKS`, made AIPoL-ready by `dm_control_tasks.AIPoLTask`), or
        ``'reference/bicycle'`` for the paper's own bicycle (`REFERENCE_TASKS`; a dm_env
        environment, episodes of 30,000 steps by default, as the MuJoCo bicycle's).
      task_name: A task of that domain.
      task_kwargs: Keyword arguments of the task factory (``random`` seeds the task,
        ``start`` names the start distribution, and domain-specific ones such as ``friction``).
      environment_kwargs: Keyword arguments of ``dm_control.rl.control.Environment``
        (``flat_observation``, ``legacy_step``).
      visualize_reward: Whether to colour the bodies by reward (as dm_control).
      **ready: For dm_control's tasks, what `dm_control_tasks.AIPoLTask` adds, over the
        task's recipe: ``target`` (its goal: a mapping of joint name -> qpos, or a callable
        (physics, random); required for a task without a recipe, e.g.
        ``load('dm_control/finger', 'turn_easy', target={...})``), ``bounds``,
        ``symmetries`` and ``features`` (by observation key).

    Raises:
      ValueError: for an unknown domain, task or keyword, or a value of the wrong type or
        outside its range (NaN and infinities included), naming what is valid.
    """
    visualize_reward = validate_bool("visualize_reward", visualize_reward)
    if isinstance(domain_name, str) and domain_name.startswith(dm_control_tasks.PREFIX):
        env = dm_control_tasks.load(
            domain_name, task_name, task_kwargs, environment_kwargs, **ready
        )
        env.task.inner.visualize_reward = visualize_reward
        return env
    if ready:
        raise ValueError(f"{sorted(ready)} are for dm_control's tasks ('dm_control/<domain>'); "
                         f"{domain_name!r} is AIPoL-ready as it is.")
    dm_domains = tuple(dict.fromkeys(domain for domain, _ in DM_CONTROL_TASKS))
    common.validate_choice(
        "domain", domain_name, tuple(TASKS_BY_DOMAIN) + dm_domains + tuple(_REFERENCE)
    )
    tasks = _REFERENCE[domain_name] if domain_name in _REFERENCE else _DOMAINS[domain_name].SUITE
    common.validate_choice(f"task of domain {domain_name!r}", task_name, tuple(sorted(tasks)))
    factory = tasks[task_name]
    task_kwargs = _checked_task_kwargs(factory, task_kwargs, f"{domain_name}/{task_name}")
    if domain_name in _REFERENCE:
        return _load_reference(domain_name, factory, task_kwargs, environment_kwargs,
                               visualize_reward)
    if environment_kwargs is not None:
        task_kwargs["environment_kwargs"] = environment_kwargs
    env = factory(**task_kwargs)
    env.task.visualize_reward = visualize_reward
    return env


def _checked_task_kwargs(factory, task_kwargs: Mapping | None, name: str) -> dict:
    """A copy of ``task_kwargs``, every key one that the task ``factory`` takes."""
    if task_kwargs is not None and not isinstance(task_kwargs, Mapping):
        raise ValueError(f"task_kwargs must be a dict, got {task_kwargs!r}.")
    task_kwargs = dict(task_kwargs or {})
    accepted = set(inspect.signature(factory).parameters) - {"environment_kwargs"}
    unknown = sorted(map(repr, set(task_kwargs) - accepted - {"environment_kwargs"}))
    if unknown:
        raise ValueError(
            f"Unknown task_kwargs {', '.join(unknown)} for {name}; "
            f"valid: {', '.join(map(repr, sorted(accepted)))}."
        )
    return task_kwargs


def _load_reference(domain_name, factory, task_kwargs, environment_kwargs, visualize_reward):
    """A reference task's env, its arguments checked as a suite task's are."""
    if environment_kwargs is not None or visualize_reward:
        raise ValueError(
            f"{domain_name} is given by its equations, not dm_control's Environment: it takes "
            "no environment_kwargs and has no bodies to colour (visualize_reward)."
        )
    if "time_limit" in task_kwargs:
        task_kwargs["time_limit"] = validate_number(
            "time_limit", task_kwargs["time_limit"], reference_bicycle.DT, allow_inf=False,
            unit="s (one control step at least)",
        )
    if "start" in task_kwargs:
        validate_choice("start", task_kwargs["start"], tuple(reference_bicycle.Balance.STARTS))
    task_kwargs["random"] = common.validate_random(task_kwargs.get("random"))
    return factory(**task_kwargs)
