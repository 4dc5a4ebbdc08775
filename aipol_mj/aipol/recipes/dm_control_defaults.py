"""AIPoL's defaults on dm_control's own tasks (``aipol_mj.suite.load('dm_control/...')``).

Read by ``AIPoLConfig.for_domain(domain, task=task)``, keyed as the tasks' recipes
(``aipol_mj.suite.dm_control_tasks.RECIPES``). The paper has no values for these tasks; each
recipe is the one measured best in a screen, confirmed over 10 runs on seeds not screened:
the balance and the pendulum by ``agents/dm_control_tasks.py`` (``docs/dm_control.md``), the
cart-pole and acrobot swing-ups by ``agents/energy_screen.py`` (``docs/energy.md``; the
acrobot's CD damping by ``agents/acrobot_screen.py``, ``docs/acrobot.md``), the goal tasks by
``agents/goal_tasks_screen.py`` (``docs/goal_tasks.md``).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

from aipol_mj.params import plain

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

_BALANCE = dict(_NEAR_EQUILIBRIUM, n_cds=20, cd_length=120, cd_controller="random")

# Where energy is conserved (docs/energy.md): neutral CDs from the target in a copy of the
# physics with added joint damping, so that their time order follows the energy, and a
# receding-horizon sampling planner that reads U at the end of 0.72 s of held actions.
_SWING = dict(
    n_cds=20, cd_length=300, cd_start="target", cd_controller="neutral", cd_mirror=True,
    cd_damping=0.02, cd_slide_damping=0.2, planner="sampling",
    planner_options={"segments": 12},
)

#: (domain, task) of dm_control, as ``RECIPES`` keys them -> AIPoLConfig fields.
DM_CONTROL_DEFAULTS: dict[tuple[str, str], Mapping[str, Any]] = {
    ("cartpole", "balance"): _BALANCE,
    # The swing-up hands over to the balance recipe (with a 50-step tail) where that one's U
    # is at least that of its CDs 45 steps from the target (aipol_mj.aipol.planning.near_goal); U
    # falls to its lowest CD score away from the CDs (u_unknown), so no plan drives the cart
    # off to where U extrapolates.
    ("cartpole", "swingup"): dict(
        _SWING, u_features="rbf", u_gamma=30.0, u_C=1.0, u_unknown=3.0,
        near_goal=dict(_BALANCE, tail=50), near_goal_steps=45,
    ),
    ("pendulum", "swingup"): dict(
        _NEAR_EQUILIBRIUM, n_cds=20, cd_length=300, cd_controller="neutral"
    ),
    # The acrobot pumps slower: segments of 10 steps (a 1.2 s horizon). Its CDs' copy is
    # damped 0.2, not 0.02, so that they reach the bottom, where the starts of low energy
    # begin; with 0.02 U is ranked backwards there (docs/acrobot.md).
    ("acrobot", "swingup"): dict(
        _SWING, u_features="quadratic", u_C=1.0, cd_damping=0.2,
        planner_options={"segments": 12, "segment_steps": 10},
    ),
}
# The sparse variants: the dense variant's recipe (AIPoL ignores the reward).
DM_CONTROL_DEFAULTS.update(
    {(domain, f"{task}_sparse"): copy.deepcopy(DM_CONTROL_DEFAULTS[(domain, task)])
     for domain, task in (("cartpole", "balance"), ("cartpole", "swingup"),
                          ("acrobot", "swingup"))}
)

# Goal tasks whose goal is stable under the neutral action (neutral CDs would never leave
# it): the balance recipe's random-controller CDs from the goal and its quadratic U, read by
# the greedy planner after a neutral tail (docs/goal_tasks.md).
DM_CONTROL_DEFAULTS.update({
    # One step looked ahead (the action held 2 steps), then the 30-step neutral tail; each
    # CD mirrored in x, y and both.
    ("point_mass", "easy"): dict(_BALANCE, lookahead=1, tail_top=0),
    # One step looked ahead, then the neutral tail; each CD mirrored in x, y and both (a
    # symmetric U peaks on the target itself); U on (to_target, velocity); the task's 25
    # actions.
    ("reacher", "easy"): dict(_BALANCE, lookahead=1, tail_top=0),
    ("reacher", "hard"): dict(_BALANCE, lookahead=1, tail_top=0),
    # One step looked ahead, then the neutral tail, each decision followed for the 2 steps
    # its branch held the action; 80 CDs of 300 states (the ball leaves the cup and swings),
    # each mirrored in x.
    ("ball_in_cup", "catch"): dict(_BALANCE, lookahead=1, tail_top=0, n_cds=80, cd_length=300,
                                   commit=2),
})

#: Every dm_control task's model-free values over its recipe (``--model-free``): the random
#: traces from the task's own initial states (dm_control's tasks have no 'uniform' start)
#: (docs/model_free.md).
DM_CONTROL_MODEL_FREE: Mapping[str, Any] = plain(dict(q_start="default"))

# Read-only copies (nested dicts too): a config built from a recipe, or its caller, cannot
# change the recipe of every later config.
DM_CONTROL_DEFAULTS.update({key: plain(values) for key, values in DM_CONTROL_DEFAULTS.items()})
