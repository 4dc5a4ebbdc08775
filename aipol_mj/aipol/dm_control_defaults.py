"""AIPoL's defaults on dm_control's own tasks (``aipol_mj.suite.load('dm_control/...')``).

Read by ``AIPoLConfig.for_domain(domain, task=task)``. The paper has no values for these
tasks; each recipe is the one measured best in a screen of 1-3 runs per variant, confirmed
over 10 runs by ``agents/dm_control_tasks.py`` (figures in the README):

- CDs from the target start (the goal state, slightly perturbed), each added mirrored by the
  task's left-right symmetry, and a quadratic U (a linear RankSVM on the centred features and
  their products), as on the bicycle: near an unstable equilibrium U is an LQR-like form.
- Two-step look-ahead with each action held 2 steps, then 30 steps of the neutral action
  (the tail, against the latency of a push on the pole) on the best continuation of each
  first action (tail_top 1).
- Cart-pole balance: random-controller CDs of 120 states (the pole falls within about 1 s);
  screened, 2-3 runs each, return: neutral CDs 864, hold 3 887, 40 CDs 927, C = 100 853;
  the action set {-0.3, 0, 0.3} (in the task's recipe) against {-1, 0, 1}: 995 against 943,
  since dm_control's reward pays a fifth less for a full push.
- Pendulum swing-up: neutral CDs of 300 states (the damped pole swings down and settles):
  925-928 over 3 runs; the same planner with a constant U: 0.
- Cart-pole swing-up: the quadratic U fails (22 with neutral CDs, about 0 with random ones:
  the undamped pole keeps its energy along a neutral CD, so the CD's order says little about
  the swing); a Gaussian-kernel U does better, 1 run each: 1/sigma^2 = 10: 319, 30: 448,
  100: 4; C = 10: 103, C = 0.1: 204; tails of 15 and 60: 247 and 225.
- Acrobot swing-up: the pendulum's recipe, 12 over 2 runs.
"""

from __future__ import annotations

from typing import Any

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

#: ("dm_control/<domain>", task) -> AIPoLConfig fields.
DM_CONTROL_DEFAULTS: dict[tuple[str, str], dict[str, Any]] = {
    ("dm_control/cartpole", "balance"): dict(
        _NEAR_EQUILIBRIUM, n_cds=20, cd_length=120, cd_controller="random"
    ),
    ("dm_control/cartpole", "swingup"): dict(
        _NEAR_EQUILIBRIUM, n_cds=20, cd_length=300, cd_controller="neutral",
        u_features="rbf", u_gamma=30.0,
    ),
    ("dm_control/pendulum", "swingup"): dict(
        _NEAR_EQUILIBRIUM, n_cds=20, cd_length=300, cd_controller="neutral"
    ),
    ("dm_control/acrobot", "swingup"): dict(
        _NEAR_EQUILIBRIUM, n_cds=20, cd_length=300, cd_controller="neutral"
    ),
}
# The sparse variants: the dense variant's recipe (AIPoL ignores the reward).
DM_CONTROL_DEFAULTS.update(
    {(domain, f"{task}_sparse"): dict(DM_CONTROL_DEFAULTS[(domain, task)])
     for domain, task in (("dm_control/cartpole", "balance"), ("dm_control/cartpole", "swingup"),
                          ("dm_control/acrobot", "swingup"))}
)
