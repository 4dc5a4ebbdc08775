"""AIPoL hyper-parameters: the paper's Table 1 and the defaults this package runs with.

``TABLE_1`` holds the paper's values verbatim, as the reference. ``AIPoLConfig.for_domain``
returns the defaults used everywhere else (the agent, the CLI, the evaluation scripts). They
follow Table 1 except where a value was measured not to work on this package's features or
physics; each such difference is listed in ``DEVIATIONS`` with the reason, and
``AIPoLConfig.for_domain(domain, paper=True)`` gives the Table 1 values instead.

Bicycle: Table 1's recipe (20 CDs x 5 from random starts, Gaussian kernel) does not balance,
on this suite's MuJoCo bicycle (the Whipple benchmark bicycle with a rider on a servo) nor on
the paper's own dynamics (``aipol_mj.reference.bicycle``, Randlov & Alstrom 1998 as in LSPI):
0 of 10 runs each, falling after about 50 steps, as the planner does with a constant U. Five-
step CDs barely order the states. What balances both (``DEVIATIONS['bicycle']`` has the
figures of each change, ``agents/bicycle_recipe.py`` the screen): CDs of the random rider from
upright until the fall, each added mirrored left-right (the bicycle's symmetry), a quadratic U
(a linear RankSVM on the features and their products), and on the MuJoCo bicycle a 10-step
neutral tail after the 2-step look-ahead. The tail answers the MuJoCo bicycle's latency: its
weave mode is unstable at 2.78 m/s (about +2 +- 2i per second), a handlebar torque first leans
it the wrong way, and a rider shift kicks the lean rate within one step (60 kg on a stiff
servo, not among the features) before the lean follows the other way, which a 1-2-step
look-ahead reads as progress. The paper's bicycle has no such latency and balances with or
without the tail.

Holding each action of a branch for ``hold`` steps (the other form of Sec. 5's commitment)
does not help on the MuJoCo bicycle: within 10 held steps, where no fall shows yet, a learned
U and a constant one both fall after about 50 steps; held 15-20 steps, the look-ahead sees the
fall and the failure ranking balances with a constant U as well, not through U. So ``hold``
stays 1.

Kernel widths: the Gaussian kernel ``exp(-gamma ||x - x'||^2)`` (gamma = 1/sigma^2 in the
paper's notation) is evaluated on features scaled to [0, 1] per coordinate (see
``aipol_mj.aipol.features.StateFeatures``), so gamma is relative to a unit-width state box: with
gamma = 1e-3 the kernel is close to a low-degree polynomial over the whole state space, with
gamma = 100 it resolves about a tenth of each coordinate's range.

The paper's own units are another reading of Table 1's and Fig. 4's 1/sigma^2. Its pendulum
state is s = (theta, theta_dot) (Sec. 4.4, after Guez et al. 2014): theta in rad with 0 upright
(the up-state is |theta| < pi/4), so wrapping to [-pi, pi] at the hanging position, and
theta_dot in rad/s; the paper does not say it scales or re-encodes them. ``feature_units=
'paper'`` puts the kernel on exactly that state (``StateFeatures``: theta = atan2(sin, cos),
unscaled), where a 1/sigma^2 of 0.5 is a kernel sigma = 1.4 rad and 1.4 rad/s wide; in the
default ``'scaled'`` units the same number is sigma = 1.4 in features of unit range: about 2.8
rad of angle near the top ((cos, sin) span 2) and 28 rad/s of speed (theta_dot spans 20).
``agents/pendulum_sensitivity.py`` measures Fig. 4 in both (10 runs per cell, Fig. 4's single
neutral CD of 1,000 states, this package's planner: 2-step look-ahead, tail 10). The text's
cells C = 1, 1/sigma^2 = 1.7, 2.2, 2.7 succeed in 10, 10, 10 runs of 10 in the scaled units and
in 10, 10, 7 in the paper's; Table 1's cell (1e-5, .5) in 0 of 10 in both. A corner of small
C and small 1/sigma^2 (the text's second region) succeeds in both: C 1e-4, 1/sigma^2 .1 10 of
10 in the paper's units, C 1e-3, 1/sigma^2 .5 10 of 10 in the scaled ones. The
constant-U control never gets up (0 of 10 in either units). The scaled units stay the
default: their success region is wider at C >= 1 (every cell of C 1-10 x 1/sigma^2 1-10), and
large C in the paper's units trains for up to 20 s instead of under 1 s.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from aipol_mj.aipol.dm_control_defaults import DM_CONTROL_DEFAULTS

CONTROLLERS = ("neutral", "random")
CD_RANKINGS = ("within", "steps_to_end")
U_FEATURES = ("rbf", "quadratic")
FEATURE_UNITS = ("scaled", "paper")

#: The paper's Table 1 (plus the eta of Sec. 4.2 and 4.3), verbatim.
TABLE_1: dict[str, dict[str, Any]] = {
    "mountain_car": dict(
        n_cds=1, cd_length=1000, cd_start="target", cd_controller="neutral",
        u_C=1e3, u_gamma=1e-3, q_constraints=500, q_C=1e3, q_gamma=1e-3, eta=0.10,
    ),
    "bicycle": dict(
        n_cds=20, cd_length=5, cd_start="random", cd_controller="random",
        u_C=1e3, u_gamma=1e-3, q_constraints=5000, q_C=1e3, q_gamma=1e-3, eta=0.01,
    ),
    "pendulum": dict(
        n_cds=1, cd_length=1000, cd_start="target", cd_controller="neutral",
        u_C=1e-5, u_gamma=0.5,
    ),
}

#: Defaults that differ from Table 1 on this package's features and physics, and why.
DEVIATIONS: dict[str, dict[str, str]] = {
    "mountain_car": {
        "q_gamma": (
            "0.03 instead of 1e-3: with C2 = 1e3 on features in [0, 1], 1e-3 leaves Q almost "
            "constant in the action (pi_Q agrees with pi_U on about half of the state plane "
            "and the car does not reach the goal); 0.01-0.1 agree on about 90 %, and 0.03 "
            "reached the goal in 40 of 40 runs (0.01: 19/20, 0.1: 37/40, 0.3: 16/20)."
        ),
    },
    "bicycle": {
        "cd_length": (
            "1000 instead of 5, with cd_start 'target': each CD is the random rider from "
            "upright until the fall (about 100 steps on the paper's bicycle, 180 on the MuJoCo "
            "one). Screen (agents/bicycle_recipe.py), 10 runs x 3,000 steps each: Table 1 as "
            "printed balanced 0/10 on both bicycles (falls after 50 steps, as with a constant "
            "U), and 0/10 with 1/sigma^2 = 1e3 (the reading of Table 1's 1e-3 as sigma^2; "
            "falls after 130-180 steps); Table 1's CDs with every other default below 1/10 "
            "(MuJoCo)."
        ),
        "cd_start": "'target' instead of 'random': see cd_length.",
        "u_features": (
            "'quadratic' (a linear RankSVM on the centred features and their products) instead "
            "of the Gaussian kernel. With the same CDs and a one-step look-ahead with a 10-step "
            "tail, MuJoCo, 10 runs x 3,000 steps: the quadratic U 7/10, a Gaussian kernel of "
            "1/sigma^2 = 100 2/10 (and 10/10 on the paper's bicycle, like the quadratic U); "
            "its fit on the 7,000 mirrored states also takes some 20 s against 0.5 s."
        ),
        "cd_mirror": (
            "True: each CD is added mirrored left-right (the bicycle's symmetry, "
            "task.observation_symmetry()), so that U has no linear term and peaks at upright. "
            "Without, 10 runs x 3,000 steps: one-step look-ahead and tail, MuJoCo 7/10 (as "
            "with), the paper's bicycle 8/10 (10/10 with); the default planner, MuJoCo 10/10 "
            "(as with). A rising direction of a learned quadratic form lets the greedy "
            "bicycle drift along it; the mirror takes the linear terms out."
        ),
        "tail": (
            "10 neutral steps after the 2-step look-ahead before U is read (Sec. 5's commitment, "
            "against the MuJoCo bicycle's latency: a rider shift kicks the lean rate at once and "
            "reverses once his servo settles). MuJoCo, 10 runs x 3,000 steps: no tail 0/10 "
            "(falls after about 185 steps); one step and a tail of 5, 10, 20: 1/10, 7/10, 3/10; "
            "two steps and a tail of 10 on all 25 branches: 10/10 but 5 ms a decision; two "
            "steps with tail_top 1 and a tail of 5, 6, 7, 8, 10: 8/10, 10/10, 10/10, 10/10, "
            "10/10 (the constant-U control 0/10 with each); a tail of 6 then balanced 10/10 "
            "runs of 30,000 steps too (control 0/10), at 2.07 ms a decision against 2.3-2.5 ms: "
            "AIPoLConfig.for_domain('bicycle', tail=6) is the cheaper recipe, the default keeps "
            "the 10 confirmed on 20 runs of each bicycle. The paper's "
            "bicycle balances 10/10 with any of these, and with no tail."
        ),
        "tail_top": (
            "1: only the best continuation of each first action (by U after two steps) gets the "
            "tail, 25 two-step branches then 5 of 12 steps (110 branch-steps), instead of 25 "
            "of 12 (300): 10/10 on both bicycles (3,000 steps), "
            "tail_top 2: 10/10. The control, the same planner with a constant U: 0/10 on both "
            "(falls after 50 steps), so the learned U does the balancing. Confirmed: 20/20 runs "
            "balance 30,000 steps on each bicycle, the control 0/20 (50 steps), Table 1 as "
            "printed 0/20 (50 steps). With this planner, "
            "MuJoCo: 5 CDs 8/10; CDs of the neutral controller 3/10; Table 1's CDs (20 x 5 from "
            "random starts) 1/10. A MuJoCo decision on one core (benchmarks/decision_cost.py, "
            "load about 1 on 2 cores): this planner 2.3-2.5 ms, its bare physics 1.9 ms (220 "
            "mj_steps); with a tail of 8: 2.22 ms; of 6: 2.07 ms; of 5: 1.97 ms; one step and "
            "a tail of 10: "
            "0.91 ms; two steps and the tail on all 25 branches: 4.76 ms; Table 1's planner "
            "(two steps, no tail) about 1.4 ms. The paper's bicycle: about 0.44 ms."
        ),
        "q_transitions": (
            "100,000 instead of 8,000 (model-free): with the tail, each trace is Sec. 4.3's two "
            "random actions then the tail's 10 neutral ones, one triplet (s, a, s^(12)) per 12 "
            "transitions; 100,000 leave some 10,000 constraints to draw the 5,000 from. "
            "Model-free, 10 runs x 3,000 steps (MuJoCo / the paper's bicycle): Table 1's Q "
            "(1/sigma^2 = 1e-3) 0/10 / 0/10 (falls after 88 / 106 steps, as the random rider); "
            "1/sigma^2 = 10: 0/10 / 4/10 (307 / 406); a quadratic Q: 0/10 / 2/10 (296 / 350); "
            "no tail (8,000 transitions, Sec. 4.3's form alone): 0/10 / 0/10 (56 / 106). None "
            "is worth a default; Q stays Table 1's."
        ),
    },
    # Pendulum figures: runs from the standard start (hanging at rest) unless said otherwise;
    # 'uniform' counts the task's uniform starts, seeds 0-19, of which 16 admit a success at
    # all (agents/aipol_targets.py, PendulumOptimum: from the other 4 the pole is too fast to
    # stop before it has been up 3 steps, so it succeeds and falls whatever it does).
    "pendulum": {
        "tail": (
            "10 instead of Eq. 5-6's none: every look-ahead branch coasts 10 neutral steps "
            "(0.5 s) before U is read, so a branch that passes the top too fast scores where it "
            "falls. Without it (C 2e-3, 1/sigma^2 6, the former default, 1 neutral CD) the "
            "standard start succeeds 10/10 but U grows with the speed beyond the CD's, and from "
            "uniform starts the pole spins for many turns: 4/10 succeed (tail 5: 5/10, 10: "
            "8/10, 20: 7/10; 8 of those 10 starts admit a success). With the tail, Fig. 4's "
            "grid in this package's units (Fig. 4's neutral CD, 10 runs per cell) succeeds "
            "10/10 in every cell of C 1-10 x 1/sigma^2 1-10 (the text's C = 1, 1/sigma^2 "
            "1.7-2.7: 30/30, against 0/30 without it); the control (constant U) 0/10."
        ),
        "lookahead": (
            "2 instead of Eq. 5's one step: with the tail and the random CDs one step succeeds "
            "from 14/20 uniform starts, two from 16/20 (all that can)."
        ),
        "n_cds": (
            "5 instead of 1, random-controller CDs of 200 states from upright (cd_controller, "
            "cd_length): after the fall a random controller pushes the pole about the bottom, "
            "so U sees states faster than the neutral CD's at every angle. From uniform starts "
            "(tail 10): 1 neutral CD x 1,000 14/20 (two starts that admit a success fail); 5 "
            "random CDs x 1,000 16/20, 10 x 1,000 16/20, 5 x 200 16/20 with the standard start "
            "10/10 and training 0.27 s at most (5 x 1,000: up to 1.7 s). Tried without gain: "
            "2 or 5 CDs from upright with speeds in [-1, 1] rad/s, mirrored (11-12/20); CDs of "
            "constant torque +u, -u and none (14/20); mirroring the neutral CD (cd_mirror: "
            "14/20 against 12/20 at C 1, 1/sigma^2 2.2)."
        ),
        "cd_length": "200 instead of 1,000, with n_cds 5 (see n_cds).",
        "cd_controller": "'random' instead of 'neutral', with n_cds 5 (see n_cds).",
        "u_C": (
            "0.1 instead of 1e-5, and u_gamma 4 instead of 0.5 (this package's scaled units): "
            "the middle of the success region of the default CDs (agents/"
            "pendulum_sensitivity.py --cds default, 10 runs per cell): 10/10 there, 9-10/10 in "
            "each of its 8 neighbours (one step of C in 1e-2, 0.1, 1 and of 1/sigma^2 in 2.7, "
            "4, 6), >= 8/10 in every cell of C 1e-2-10 x 1/sigma^2 1.7-10, median time to up "
            "4.8 s, training 0.57 s at most; the control (constant U) 0/10. With Fig. 4's CD "
            "and C 1e-5, U is almost flat and the swing-up stalls (Table 1's cell: 0/10)."
        ),
        "u_gamma": "4 instead of 0.5, with u_C 0.1 (see u_C).",
    },
}

#: Settings outside Table 1 (the paper gives them in the text, or not at all).
_DOMAIN_SETTINGS: dict[str, dict[str, Any]] = {
    "mountain_car": dict(lookahead=1, q_start="uniform", q_horizon=1),
    # Sec. 4.3: the effect of an action on the angles shows two steps later. With eta = 1 %,
    # 8,000 random transitions leave about 8,000 constraints to draw Table 1's 5,000 from.
    "bicycle": dict(lookahead=2, q_start="random", q_horizon=2, q_transitions=8000),
    "pendulum": dict(lookahead=1, q_start="uniform", q_horizon=1),
}

_OVERRIDES: dict[str, dict[str, Any]] = {
    "mountain_car": dict(q_gamma=0.03),
    "bicycle": dict(
        cd_length=1000, cd_start="target", u_features="quadratic", cd_mirror=True, tail=10,
        tail_top=1, q_transitions=100_000,
    ),
    "pendulum": dict(
        n_cds=5, cd_length=200, cd_controller="random", u_C=0.1, u_gamma=4.0, lookahead=2, tail=10
    ),
}


@dataclasses.dataclass(frozen=True)
class AIPoLConfig:
    """Hyper-parameters of one AIPoL agent (paper Table 1 and Sec. 3-4).

    The defaults here are generic; ``AIPoLConfig.for_domain(domain)`` gives a suite domain's.
    """

    # Counter-demonstrations (Table 1, "CD").
    n_cds: int = 1
    """Number of counter-demonstrations."""
    cd_length: int = 1000
    """States per CD (the start included); a CD ends earlier if its episode terminates."""
    cd_start: str = "target"
    """Start of each CD: a name of ``task.STARTS`` ('target' or 'random' in the paper)."""
    cd_controller: str = "neutral"
    """'neutral' (the all-zero action) or 'random' (uniform over ``task.actions``)."""
    cd_ranking: str = "within"
    """'within': each CD's states in time order, no pair across CDs (Eq. 3); 'steps_to_end':
    every state of every CD ranked by its steps to the end of its CD (pairs across CDs)."""
    cd_mirror: bool = False
    """Add every CD mirrored by the task's state symmetry (``task.observation_symmetry()``,
    e.g. the bicycle's left-right one): U is then fitted symmetric."""

    model_free: bool = False
    """Learn the pseudo Q-value and act by pi_Q (Alg. 2) instead of pi_U through the model."""

    feature_units: str = "scaled"
    """Units of the kernels' features (``aipol_mj.aipol.features.StateFeatures``): 'scaled',
    every coordinate scaled to [0, 1] by the task's bounds, angles as (cos, sin); or 'paper',
    the paper's state in its physical units (angles in rad, speeds in rad/s), in which Table 1's
    and Fig. 4's 1/sigma^2 are printed."""

    # Pseudo-value U (Table 1, C1 and 1/sigma1^2).
    u_C: float = 1e3
    """RankSVM regularisation C1 of U."""
    u_gamma: float = 1e-3
    """Gaussian kernel 1/sigma1^2 of U, on features scaled to [0, 1]."""
    u_features: str = "rbf"
    """'rbf': the Gaussian-kernel RankSVM (the paper's); 'quadratic': a linear RankSVM on the
    centred features and their pairwise products (``aipol_mj.aipol.feature_maps``)."""

    # Greedy policy pi_U through the known model.
    lookahead: int = 1
    """Control steps looked ahead per decision (2 for the bicycle, Sec. 4.3)."""
    hold: int = 1
    """Control steps each action of a look-ahead branch is held for (1: Eq. 5-6 as written)."""
    tail: int = 0
    """Control steps of the neutral action after each look-ahead branch before U is read
    (Sec. 5's commitment to an action, against latency; 0: Eq. 5-6 as written)."""
    tail_top: int = 0
    """With a tail and lookahead > 1: the continuations of each first action, best first by
    U without the tail, that get the tail (0: all |A|^(lookahead - 1) of them)."""
    noise_samples: int = 0
    """k noise draws averaged per branch (Eq. 6); 0 plans on the noise-free model (Eq. 5)."""

    # Pseudo Q-value (Table 1, nb const, C2, 1/sigma2^2; Sec. 3.3).
    q_constraints: int = 500
    """Ranking constraints sampled to learn Q."""
    q_C: float = 1e3
    """RankSVM regularisation C2 of Q."""
    q_gamma: float = 1e-3
    """Gaussian kernel 1/sigma2^2 of Q, on scaled (state, action) features."""
    q_features: str = "rbf"
    """Q's feature map, as ``u_features``: 'quadratic' holds the products of state and
    action features, so that Q(s, a) can be a linear feedback a . K s."""
    eta: float = 0.10
    """Proximity threshold of Eq. 12, a fraction of the feature space's diameter."""
    q_horizon: int = 1
    """1: Eq. 13 compares U(s') - U(s); 2: the two-step form U(s'') - U(s) of Sec. 4.3. With
    a ``tail`` the traces go on with that many neutral steps and U is read after them."""
    q_transitions: int = 3000
    """Random-controller transitions collected for the triplets (s, a, s')."""
    q_episode_length: int = 100
    """Length of each random-controller episode collecting those transitions."""
    q_start: str = "uniform"
    """Start of the random-controller episodes: a name of ``task.STARTS``."""

    # Energy-conserving tasks: the sampling planner and dissipative CDs (issue 16).
    planner: str = "greedy"
    """'greedy': `ValueGreedyPolicy` (lookahead, hold, tail); 'sampling': the receding-horizon
    planner of ``aipol_mj.aipol.sampling`` (U read at the end of sampled held sequences)."""
    planner_method: str = "sampling"
    """Sampling planner: 'sampling' (predictive sampling) or 'cem' (cross-entropy method)."""
    planner_sequences: int = 48
    """Sampling planner: uniform random (or, 'cem', drawn) sequences per batch."""
    planner_segments: int = 8
    """Sampling planner: held segments per sequence."""
    planner_segment_steps: int = 6
    """Sampling planner: control steps each segment's action is held for."""
    planner_replan: int = 6
    """Sampling planner: control steps between replans."""
    planner_mutations: int = 16
    """Sampling planner: mutations of the warm start (the last plan, shifted) per batch."""
    planner_iterations: int = 1
    """Sampling planner, 'cem': batches per replan."""
    planner_along: float = 0.0
    """Sampling planner: weight of the mean U at the segment ends, added to U at the end."""
    planner_seed: int = 0
    """Sampling planner: seed of its sampler (reseeded at every episode)."""
    cd_damping: float = 0.0
    """Damping added to every hinge joint of a copy of the physics the CDs run in (the agent
    plans in the true physics), so that a CD's time order follows the energy; 0: none."""
    cd_slide_damping: float = 0.0
    """As ``cd_damping``, for the slide joints."""
    cd_cut: bool = False
    """Keep each CD only up to its first state farthest from its start (in feature units):
    in an undamped CD the later states come back towards the goal."""
    u_unknown: float = 0.0
    """> 0: U far from every CD state falls to U's lowest CD score, with a Gaussian weight of
    this 1/sigma^2 on the distance to the nearest CD state (features in [0, 1]); 0: off."""

    def __post_init__(self) -> None:
        for name in ("n_cds", "lookahead", "hold", "q_constraints", "q_horizon", "q_transitions"):
            _check_int(name, getattr(self, name), low=1)
        _check_int("cd_length", self.cd_length, low=2, why="a CD ranks at least two states")
        for name in ("noise_samples", "tail", "tail_top"):
            _check_int(name, getattr(self, name), low=0)
        _check_int("q_episode_length", self.q_episode_length,
                   low=self.q_horizon + (self.tail if self.model_free else 0) + 1,
                   why="an episode must hold one triplet")
        if self.lookahead > 4:
            raise ValueError(
                f"lookahead must lie in [1, 4] (|A|^lookahead branches per decision), "
                f"got {self.lookahead}."
            )
        if self.q_horizon not in (1, 2):
            raise ValueError(f"q_horizon must be 1 or 2, got {self.q_horizon}.")
        for name in ("u_C", "u_gamma", "q_C", "q_gamma"):
            value = getattr(self, name)
            # bool is an int to Python, not a kernel width or a C to the user.
            if isinstance(value, bool) or not (
                isinstance(value, (int, float)) and math.isfinite(value) and value > 0
            ):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}.")
        if isinstance(self.eta, bool) or not (
            isinstance(self.eta, (int, float)) and 0 < self.eta <= 1
        ):
            raise ValueError(
                f"eta must lie in (0, 1] (a fraction of the state-space diameter), "
                f"got {self.eta!r}."
            )
        if self.feature_units not in FEATURE_UNITS:
            raise ValueError(
                f"feature_units must be one of {', '.join(map(repr, FEATURE_UNITS))}, "
                f"got {self.feature_units!r}."
            )
        if self.cd_controller not in CONTROLLERS:
            raise ValueError(
                f"cd_controller must be one of {', '.join(map(repr, CONTROLLERS))}, "
                f"got {self.cd_controller!r}."
            )
        for name, valid in (
            ("cd_ranking", CD_RANKINGS), ("u_features", U_FEATURES), ("q_features", U_FEATURES)
        ):
            if getattr(self, name) not in valid:
                raise ValueError(
                    f"{name} must be one of {', '.join(map(repr, valid))}, "
                    f"got {getattr(self, name)!r}."
                )
        for name in ("model_free", "cd_mirror"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}.")
        for name in ("cd_start", "q_start"):
            if not isinstance(getattr(self, name), str):
                raise ValueError(f"{name} must be a start name (str), got {getattr(self, name)!r}.")
        # Energy-conserving tasks (issue 16).
        if self.planner not in ("greedy", "sampling"):
            raise ValueError(f"planner must be 'greedy' or 'sampling', got {self.planner!r}.")
        if self.planner_method not in ("sampling", "cem"):
            raise ValueError(
                f"planner_method must be 'sampling' or 'cem', got {self.planner_method!r}."
            )
        for name in ("planner_sequences", "planner_segments", "planner_segment_steps",
                     "planner_replan", "planner_iterations"):
            _check_int(name, getattr(self, name), low=1)
        for name in ("planner_mutations", "planner_seed"):
            _check_int(name, getattr(self, name), low=0)
        if self.planner_replan > self.planner_segments * self.planner_segment_steps:
            raise ValueError(
                "planner_replan must be at most planner_segments * planner_segment_steps, "
                f"got {self.planner_replan}."
            )
        for name in ("planner_along", "cd_damping", "cd_slide_damping", "u_unknown"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (
                isinstance(value, (int, float)) and math.isfinite(value) and value >= 0
            ):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}.")
        if not isinstance(self.cd_cut, bool):
            raise ValueError(f"cd_cut must be True or False, got {self.cd_cut!r}.")

    @classmethod
    def for_domain(
        cls, domain: str, paper: bool = False, task: str | None = None, **overrides: Any
    ) -> AIPoLConfig:
        """The defaults of a suite domain, with ``overrides`` applied.

        Args:
          domain: 'mountain_car', 'bicycle' or 'pendulum', or 'dm_control/<domain>' for
            dm_control's own tasks (`DM_CONTROL_DEFAULTS`, which need ``task``).
          paper: Use Table 1's values verbatim, even where ``DEVIATIONS`` lists a better one.
          task: The task, for dm_control's domains (the suite's domains have one each).
          **overrides: Any field of ``AIPoLConfig``.
        """
        if domain.startswith("dm_control/"):
            if (domain, task) not in DM_CONTROL_DEFAULTS:
                valid = ", ".join(f"{d} task={t!r}" for d, t in DM_CONTROL_DEFAULTS)
                raise ValueError(f"No defaults for {domain} task={task!r}; known: {valid}.")
            if paper:
                raise ValueError("The paper has no values for dm_control's tasks; drop paper.")
            values = dict(DM_CONTROL_DEFAULTS[(domain, task)])
        elif domain not in TABLE_1:
            dm_domains = dict.fromkeys(name for name, _ in DM_CONTROL_DEFAULTS)
            known = ", ".join(map(repr, [*TABLE_1, *dm_domains]))
            raise ValueError(
                f"No defaults for domain {domain!r}; known: {known}. "
                "Build AIPoLConfig(...) directly for other tasks."
            )
        else:
            values = {**TABLE_1[domain], **_DOMAIN_SETTINGS[domain]}
            if not paper:
                values.update(_OVERRIDES[domain])
        unknown = sorted(set(overrides) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ValueError(f"Unknown AIPoLConfig fields {unknown}.")
        values.update(overrides)
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> AIPoLConfig:
        """Inverse of `to_dict`; unknown keys raise a ValueError."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(f"Unknown AIPoLConfig fields {unknown}; valid: {sorted(names)}.")
        return cls(**values)


def _check_int(name: str, value: Any, low: int, why: str = "") -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        reason = f" ({why})" if why else ""
        raise ValueError(f"{name} must be an integer >= {low}{reason}, got {value!r}.")
