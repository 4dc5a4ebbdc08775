"""A dm_control task's recipe as one object: the task's half and the agent's half together
(above the config, which reads the recipes' records: ``aipol_mj.aipol.recipes``).

The task's half (its target, actions, bounds, symmetries and features:
``aipol_mj.suite.dm_control_tasks.RECIPES``) and the agent's (its config:
``aipol_mj.aipol.recipes.dm_control_defaults.DM_CONTROL_DEFAULTS``) stay where they were, under the
same keys, so ``suite.load`` and ``AIPoLConfig.for_domain`` are unchanged; `get` joins them::

    from aipol_mj.aipol import dm_control_recipes
    recipe = dm_control_recipes.get("dm_control/cartpole", "swingup")
    recipe.config, recipe.actions, recipe.bounds, recipe.symmetry, recipe.target
    env = recipe.load(task_kwargs={"random": 0})        # suite.load of the task
"""

from __future__ import annotations

import dataclasses
from typing import Any

from aipol_mj import suite
from aipol_mj.aipol.config import AIPoLConfig
from aipol_mj.suite import dm_control_tasks
from aipol_mj.validation import validate_choice


@dataclasses.dataclass(frozen=True)
class Recipe:
    """One dm_control task's recipe: `task` (the suite's `dm_control_tasks.Recipe`) and
    `config` (the agent's defaults, ``AIPoLConfig.for_domain(domain, task=task)``)."""

    domain: str
    task_name: str
    task: dm_control_tasks.Recipe
    config: AIPoLConfig

    @property
    def target(self):
        return self.task.target

    @property
    def actions(self):
        return self.task.actions

    @property
    def bounds(self):
        return self.task.bounds

    @property
    def symmetry(self):
        """The first mirror symmetry (flat signs, or by observation key), or None."""
        if self.task.symmetries:
            return self.task.symmetries[0]
        return self.task.symmetry

    @property
    def symmetries(self) -> tuple:
        if self.task.symmetries is not None:
            return tuple(self.task.symmetries)
        return () if self.task.symmetry is None else (self.task.symmetry,)

    @property
    def features(self):
        return self.task.features

    def load(self, **kwargs: Any):
        """``suite.load(domain, task, **kwargs)``: the task's env, made AIPoL-ready."""
        return suite.load(self.domain, self.task_name, **kwargs)


def names() -> tuple[tuple[str, str], ...]:
    """The (``'dm_control/<domain>'``, task) of every recipe."""
    return dm_control_tasks.TASKS


def get(domain: str, task: str, **overrides: Any) -> Recipe:
    """The recipe of dm_control's ``task`` of ``domain`` ('dm_control/<domain>'), its config
    with ``overrides`` applied; a ValueError names the recipes there are."""
    validate_choice("recipe", f"{domain}/{task}", [f"{d}/{t}" for d, t in names()])
    key = (domain[len(dm_control_tasks.PREFIX):], task)
    config = AIPoLConfig.for_domain(domain, task=task, **overrides)
    return Recipe(domain, task, dm_control_tasks.RECIPES[key], config)
