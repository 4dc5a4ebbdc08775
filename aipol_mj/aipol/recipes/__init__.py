"""The recipes: Table 1, the suite domains' defaults (`Defaults`, `TaskRule`) and
dm_control's (``dm_control_defaults``), as flat records that ``AIPoLConfig.for_domain``
reads. Plain data, below the config: it imports nothing of the agent. A dm_control task's
`Recipe` (its config joined with the task's half) is ``aipol_mj.aipol.dm_control_recipes``."""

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
           "defaults_of", "recipe_values"]

