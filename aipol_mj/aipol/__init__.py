"""The AIPoL agent (Sebag et al., ECML-PKDD 2016), split along its data flow into stage
packages, each owning its options: ``cd`` (the counter-demonstrations and their Eq. 3 ranks,
the damped copy, the CD generators' registry) -> ``value`` (the state features and feature
maps, U by a registered ranker, model-free Q from random traces, Eq. 9-13) -> ``planning``
(pi_U through the known model: the protocol, the registry, greedy Eq. 5-6, sampling, the
near-goal switch); ``recipes`` holds Table 1 and the per-domain defaults, ``config`` the
nested `AIPoLConfig` (``flat`` maps the old flat names), ``agent`` the pipeline `AIPoL`,
``acting`` how a fitted agent binds and acts, ``persistence`` its npz file, and
``dm_control_recipes`` a dm_control task's recipe as one object.

``selection`` chooses a recipe without the reward, and ``for_task(env)`` is the default for a
task nobody tuned: that choice in one call. ``from aipol_mj.aipol import AIPoLConfig`` loads
no physics; ``AIPoL`` and ``for_task`` are imported on first use.
"""

from aipol_mj.aipol.config import AIPoLConfig

__all__ = ["TABLE_1", "AIPoL", "AIPoLConfig", "for_task"]


def __getattr__(name: str):
    if name == "AIPoL":
        from aipol_mj.aipol.agent import AIPoL

        return AIPoL
    if name == "for_task":  # the default for a task nobody tuned (selection.for_task)
        from aipol_mj.aipol.selection import for_task

        return for_task
    if name == "TABLE_1":
        from aipol_mj.aipol.recipes.defaults import TABLE_1

        return TABLE_1
    raise AttributeError(f"module 'aipol_mj.aipol' has no attribute {name!r}")
