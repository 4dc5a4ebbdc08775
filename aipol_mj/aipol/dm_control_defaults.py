"""AIPoL's defaults on dm_control's own tasks (``aipol_mj.suite.load('dm_control/...')``).

Read by ``AIPoLConfig.for_domain(domain, task=task)``, keyed as the tasks' recipes
(``aipol_mj.suite.dm_control_tasks.RECIPES``). The paper has no values for these tasks; each
recipe is the one measured best in a screen, confirmed over 10 runs by
``agents/dm_control_tasks.py``. The screen and its figures: ``docs/dm_control.md``.
"""

from __future__ import annotations

from typing import Any

# Near an unstable equilibrium: mirrored CDs from the target and a quadratic (LQR-like) U;
# a 2-step look-ahead, each action held 2 steps, then a 30-step neutral tail on the best
# continuation of each first action.
_NEAR_EQUILIBRIUM: dict[str, Any] = dict(
    cd_start="target",
    cd_mirror=True,
    u_features="quadratic",
    u_C=1.0,
    lookahead=2,
    hold=2,
    tail=30,
    tail_top=1,
)

#: (domain, task) of dm_control, as ``RECIPES`` keys them -> AIPoLConfig fields.
DM_CONTROL_DEFAULTS: dict[tuple[str, str], dict[str, Any]] = {
    ("cartpole", "balance"): dict(
        _NEAR_EQUILIBRIUM, n_cds=20, cd_length=120, cd_controller="random"
    ),
    ("cartpole", "swingup"): dict(
        _NEAR_EQUILIBRIUM, n_cds=20, cd_length=300, cd_controller="neutral",
        u_features="rbf", u_gamma=30.0,
    ),
    ("pendulum", "swingup"): dict(
        _NEAR_EQUILIBRIUM, n_cds=20, cd_length=300, cd_controller="neutral"
    ),
    ("acrobot", "swingup"): dict(
        _NEAR_EQUILIBRIUM, n_cds=20, cd_length=300, cd_controller="neutral"
    ),
}
# The sparse variants: the dense variant's recipe (AIPoL ignores the reward).
DM_CONTROL_DEFAULTS.update(
    {(domain, f"{task}_sparse"): dict(DM_CONTROL_DEFAULTS[(domain, task)])
     for domain, task in (("cartpole", "balance"), ("cartpole", "swingup"),
                          ("acrobot", "swingup"))}
)
