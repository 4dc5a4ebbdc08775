"""The recipes: Table 1, the suite domains' defaults (`Defaults`, `TaskRule`), dm_control's
(``dm_control_defaults``), and a dm_control task's `Recipe` (its config and what the task
needs with it: ``get``, ``names``; loaded on first use, they import the suite)."""

from typing import Any

from aipol_mj.aipol.recipes.defaults import (
    DEFAULTS,
    DEVIATIONS,
    DOMAIN_ALIASES,
    TABLE_1,
    Defaults,
    TaskRule,
    defaults_of,
    recipe_values,
)

__all__ = ["DEFAULTS", "DEVIATIONS", "DOMAIN_ALIASES", "TABLE_1", "Defaults", "TaskRule",
           "defaults_of", "get", "names", "recipe_values"]


def get(domain: str, task: str, **overrides: Any):
    """`aipol_mj.aipol.recipes.dm_control.get`: dm_control's task's `Recipe`."""
    from aipol_mj.aipol.recipes import dm_control

    return dm_control.get(domain, task, **overrides)


def names() -> tuple[tuple[str, str], ...]:
    """The (``'dm_control/<domain>'``, task) of every recipe."""
    from aipol_mj.aipol.recipes import dm_control

    return dm_control.names()
