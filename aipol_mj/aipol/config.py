"""AIPoL hyper-parameters: the paper's Table 1 and the defaults this package runs with.

``TABLE_1`` holds the paper's values verbatim, as the reference. ``AIPoLConfig.for_domain``
returns the defaults used everywhere else (the agent, the CLI, the evaluation scripts), from
one `Defaults` record per domain (``DEFAULTS``; dm_control's tasks in
``aipol_mj.aipol.dm_control_defaults``). They follow Table 1 except where a value was
measured not to work on this package's features or physics; each such difference is listed in
``DEVIATIONS`` with a line of reason, its measurements in ``docs/deviations.md``, and
``AIPoLConfig.for_domain(domain, paper=True)`` gives the Table 1 values instead.

Validation is declarative: ``CONSTRAINTS`` holds one constraint per field (as scikit-learn's
``_parameter_constraints``), and one cross-field check refuses a field the agent would ignore
(Q's fields in a model-based agent, a planner's in a model-free one, ``tail_top`` without a
tail, ``u_gamma`` beside the quadratic map), naming both fields.
"""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Callable, Mapping
from typing import Any

from aipol_mj.aipol.counterdemo import CONTROLLERS
from aipol_mj.aipol.dissipation import DAMPING_MODES
from aipol_mj.aipol.dm_control_defaults import DM_CONTROL_DEFAULTS
from aipol_mj.aipol.feature_maps import FEATURE_MAPS
from aipol_mj.aipol.features import FEATURE_UNITS
from aipol_mj.aipol.params import Fields, Flag, Integer, Options, Real, Text, check_table
from aipol_mj.aipol.planners import PLANNERS, noise_horizon, planner_entry
from aipol_mj.ranking.registry import RANKERS
from aipol_mj.suite.dm_control_tasks import PREFIX

__all__ = [
    "DEFAULTS", "DEVIATIONS", "FEATURE_UNITS", "TABLE_1", "AIPoLConfig", "Defaults", "TaskRule",
]

CD_RANKINGS = ("within", "steps_to_end")
#: The names of U's (and Q's) feature maps (``aipol_mj.aipol.feature_maps``).
U_FEATURES = FEATURE_MAPS


@dataclasses.dataclass(frozen=True)
class TaskRule:
    """Values over ``package`` for the tasks built with ``task_kwarg`` below ``threshold``.

    ``AIPoLConfig.for_domain(domain, task_kwargs=...)`` applies it, e.g. the bicycle's recipe
    at low speed, where the weave grows faster.
    """

    task_kwarg: str
    threshold: float
    values: Mapping[str, Any]
    why: str

    def applies(self, task_kwargs: Mapping[str, Any]) -> bool:
        try:
            return float(task_kwargs[self.task_kwarg]) < self.threshold
        except (KeyError, TypeError, ValueError):  # not given, or refused by the task itself
            return False


@dataclasses.dataclass(frozen=True)
class Defaults:
    """The defaults of one domain (or dm_control task), as data.

    Attributes:
      table_1: The paper's Table 1 values (and the eta of Sec. 4.2-4.3), verbatim.
      text: Settings outside Table 1 (the paper gives them in the text, or not at all).
      package: This package's own values, each a ``DEVIATIONS`` entry where Table 1 has one.
      model_free: Values over ``package`` for a model-free agent only.
      task_rules: Values over ``package`` for some of the domain's tasks (`TaskRule`).
    """

    table_1: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    text: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    package: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    model_free: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    task_rules: tuple[TaskRule, ...] = ()


DEFAULTS: dict[str, Defaults] = {
    "mountain_car": Defaults(
        table_1=dict(
            n_cds=1, cd_length=1000, cd_start="target", cd_controller="neutral",
            u_C=1e3, u_gamma=1e-3, q_constraints=500, q_C=1e3, q_gamma=1e-3, eta=0.10,
        ),
        text=dict(lookahead=1, q_start="uniform", q_horizon=1),
        package=dict(
            q_gamma=0.03, u_gamma=0.01, cd_slide_damping=0.5, cd_damping_mode="add_below"
        ),
        # pi_Q keeps Table 1's U: the damped CDs help it at friction 0 only (docs/energy.md).
        model_free=dict(u_gamma=1e-3, cd_slide_damping=0.0, cd_damping_mode="add"),
    ),
    "bicycle": Defaults(
        table_1=dict(
            n_cds=20, cd_length=5, cd_start="random", cd_controller="random",
            u_C=1e3, u_gamma=1e-3, q_constraints=5000, q_C=1e3, q_gamma=1e-3, eta=0.01,
        ),
        # Sec. 4.3: the effect of an action on the angles shows two steps later. With eta =
        # 1 %, 8,000 random transitions leave about 8,000 constraints to draw the 5,000 from.
        text=dict(lookahead=2, q_start="random", q_horizon=2, q_transitions=8000),
        package=dict(
            cd_length=1000, cd_start="target", u_features="quadratic", cd_mirror=True,
            tail=10, tail_top=1, q_transitions=100_000, q_horizon=1, q_tail=11,
            q_features="quadratic", q_mirror=True, q_constraints=40_000,
        ),
        task_rules=(
            TaskRule("speed", 2.75, dict(n_cds=40, tail=20), why=(
                "40 CDs instead of 20 and a 20-step tail below 2.75 m/s, where the weave grows "
                "faster and the random rider falls sooner (docs/claims.md, section 5)")),
            TaskRule("speed", 2.25, dict(u_ensemble=3), why=(
                "U the mean of 3 rankers below 2.25 m/s, where one ranker's U still lets "
                "the bicycle fall (docs/claims.md, section 5)")),
        ),
    ),
    "pendulum": Defaults(
        table_1=dict(
            n_cds=1, cd_length=1000, cd_start="target", cd_controller="neutral",
            u_C=1e-5, u_gamma=0.5,
        ),
        text=dict(lookahead=1, q_start="uniform", q_horizon=1),
        package=dict(
            n_cds=5, cd_length=200, cd_controller="random", u_C=0.1, u_gamma=4.0,
            lookahead=2, tail=20,
        ),
    ),
}

#: The paper's Table 1 (plus the eta of Sec. 4.2 and 4.3), verbatim.
TABLE_1: dict[str, dict[str, Any]] = {name: dict(d.table_1) for name, d in DEFAULTS.items()}

_SEE = "docs/deviations.md"
#: Defaults that differ from Table 1 (or the paper's text), one line of reason each; the
#: screens and their figures are in docs/deviations.md under "<domain>.<field>".
DEVIATIONS: dict[str, dict[str, str]] = {
    "mountain_car": {
        "q_gamma": "0.03 instead of 1e-3: 1e-3 leaves Q almost constant in the action.",
        "u_gamma": "0.01 instead of 1e-3 (model-based): with damped CDs, the goal at low friction.",
        "cd_slide_damping": "0.5 (model-based): friction 0.01's damping, added below 0.01.",
        "cd_damping_mode": "'add_below': at friction >= 0.01 the CDs run in the car's own physics.",
    },
    "bicycle": {
        "cd_length": "1000 instead of 5: each CD is the random rider from upright to the fall.",
        "cd_start": "'target' instead of 'random': see cd_length.",
        "u_features": "'quadratic' instead of the Gaussian kernel: balances more, fits faster.",
        "cd_mirror": "True: mirrored CDs take the linear terms out of the quadratic U.",
        "tail": "10 neutral steps before U is read, against the MuJoCo bicycle's latency.",
        "tail_top": "1: only the best continuation of each first action gets the tail.",
        "q_transitions": "100,000 instead of 8,000 (model-free): enough traces with the tail.",
        "q_horizon": "1 (model-free): a second random action is noise in the first's outcome.",
        "q_tail": "11 (model-free): each trace is one random action then 11 neutral ones.",
        "q_features": "'quadratic' (model-free): Q a quadratic form, balances more, fits faster.",
        "q_mirror": "True (model-free): Q's constraints mirrored, state and action together.",
        "q_constraints": "40,000 instead of 5,000 (model-free): about all of those that pass.",
    },
    "pendulum": {
        "tail": "20 instead of none: a branch that passes the top too fast scores where it falls.",
        "lookahead": "2 instead of Eq. 5's one step: more uniform starts succeed.",
        "n_cds": "5 random-controller CDs of 200 states instead of one neutral CD of 1,000.",
        "cd_length": "200 instead of 1,000, with n_cds 5 (see n_cds).",
        "cd_controller": "'random' instead of 'neutral', with n_cds 5 (see n_cds).",
        "u_C": "0.1 instead of 1e-5, with u_gamma 4: the middle of the success region.",
        "u_gamma": "4 instead of 0.5, with u_C 0.1 (see u_C).",
    },
}


def _planner_fields() -> tuple[str, ...]:
    """The fields only pi_U reads: every planner's, the noise draws and the choice itself."""
    names = [name for entry in PLANNERS.values() for name in entry.fields]
    return (*dict.fromkeys(names), "noise_samples", "planner", "planner_options", "near_goal",
            "near_goal_steps")


#: The fields only pi_Q's learning reads (Alg. 2).
Q_FIELDS = (
    "q_constraints", "q_C", "q_gamma", "q_features", "eta", "q_horizon", "q_tail",
    "q_mirror", "q_transitions", "q_episode_length", "q_start",
)

#: One constraint per field.
CONSTRAINTS = {
    "n_cds": Integer(1),
    "cd_length": Integer(2, why="a CD ranks at least two states"),
    "cd_start": Text("a start name"),
    "cd_controller": Options(CONTROLLERS),
    "cd_ranking": Options(CD_RANKINGS),
    "cd_mirror": Flag(),
    "cd_damping": Real(0.0, closed=True),
    "cd_slide_damping": Real(0.0, closed=True),
    "cd_damping_mode": Options(DAMPING_MODES),
    "cd_cut": Flag(),
    "u_unknown": Real(0.0, closed=True),
    "u_ensemble": Integer(1),
    "model_free": Flag(),
    "feature_units": Options(FEATURE_UNITS),
    "ranker": Options(lambda: tuple(RANKERS)),
    "u_C": Real(),
    "u_gamma": Real(),
    "u_features": Options(FEATURE_MAPS),
    "planner": Options(lambda: tuple(PLANNERS)),
    "lookahead": Integer(1, 4, why="|A|^lookahead branches per decision"),
    "hold": Integer(1),
    "tail": Integer(0),
    "tail_top": Integer(0),
    "noise_samples": Integer(0),
    "near_goal": Fields("AIPoLConfig fields"),
    "near_goal_steps": Integer(0),
    "q_constraints": Integer(1),
    "q_C": Real(),
    "q_gamma": Real(),
    "q_features": Options(FEATURE_MAPS),
    "eta": Real(0.0, 1.0),
    "q_horizon": Options((1, 2), "1 or 2"),
    "q_tail": Integer(0),
    "q_mirror": Flag(),
    "q_transitions": Integer(1),
    "q_episode_length": Integer(2, why="an episode must hold one triplet"),
    "q_start": Text("a start name"),
}

# (field, the other field, when the agent ignores the first, why): the cross-field check.
_IGNORED: tuple[tuple[str, str, Callable[[Any], bool], str], ...] = (
    *((f, "model_free", lambda c: not c.model_free, "a model-based agent learns no Q")
      for f in Q_FIELDS),
    ("tail_top", "tail", lambda c: c.tail == 0, "no tail to give the continuations"),
    ("near_goal_steps", "near_goal", lambda c: c.near_goal is None, "no near-goal agent"),
    ("tail_top", "lookahead", lambda c: c.lookahead == 1,
     "each first action has one continuation"),
    ("cd_damping_mode", "cd_damping",
     lambda c: c.cd_damping == 0 and c.cd_slide_damping == 0, "no damping to apply"),
    ("u_gamma", "u_features", lambda c: c.u_features == "quadratic",
     "the quadratic map is fitted by a linear ranker"),
    ("q_gamma", "q_features", lambda c: c.q_features == "quadratic",
     "the quadratic map is fitted by a linear ranker"),
)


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
    cd_damping: float = 0.0
    """Damping added to every hinge joint of a copy of the physics the CDs run in (the agent
    plans in the true physics), so that a CD's time order follows the energy; 0: none
    (``aipol_mj.aipol.dissipation``, issue 16)."""
    cd_slide_damping: float = 0.0
    """As ``cd_damping``, for the slide joints."""
    cd_damping_mode: str = "add"
    """'add': ``cd_damping`` and ``cd_slide_damping`` add to the joints' own damping; 'floor':
    they raise each joint's to at least that value; 'add_below': they add to all the joints
    of their type only if the largest own damping among them is below that value, so that a
    task that is already that dissipative (the mountain car at a friction of 0.01 or more)
    runs its CDs in its own physics."""
    cd_cut: bool = False
    """Keep each CD only up to its first state farthest from its start (in feature units):
    in an undamped CD the later states come back towards the goal."""

    model_free: bool = False
    """Learn the pseudo Q-value and act by pi_Q (Alg. 2) instead of pi_U through the model."""

    feature_units: str = "scaled"
    """Units of the kernels' features (``aipol_mj.aipol.features.StateFeatures``): 'scaled',
    every coordinate scaled to [0, 1] by the task's bounds, angles as (cos, sin); or 'paper',
    the paper's state in its physical units (angles in rad, speeds in rad/s), in which Table 1's
    and Fig. 4's 1/sigma^2 are printed."""
    ranker: str = "rank_svm"
    """The ranker of U and Q, a name of ``aipol_mj.ranking.RANKERS``."""

    # Pseudo-value U (Table 1, C1 and 1/sigma1^2).
    u_C: float = 1e3
    """RankSVM regularisation C1 of U."""
    u_gamma: float = 1e-3
    """Gaussian kernel 1/sigma1^2 of U, on features scaled to [0, 1] (not with 'quadratic')."""
    u_features: str = "rbf"
    """'rbf': the Gaussian-kernel RankSVM (the paper's); 'quadratic': a linear RankSVM on the
    centred features and their pairwise products (``aipol_mj.aipol.feature_maps``)."""
    u_unknown: float = 0.0
    """> 0: U far from every CD state falls to U's lowest CD score, with a Gaussian weight of
    this 1/sigma^2 on the distance to the nearest CD state (features in [0, 1]); 0: off."""
    u_ensemble: int = 1
    """Rankers U is the mean of, each fitted on its own ``n_cds`` CDs and scaled by its scores'
    spread on them (``aipol_mj.ranking.MeanScorer``); the first is the one ranker of 1."""

    # pi_U through the known model.
    planner: str = "greedy"
    """The planner, a name of ``aipol_mj.aipol.planners.PLANNERS`` ('greedy': Eq. 5-6;
    'sampling': receding-horizon sampling, ``aipol_mj.aipol.sampling``)."""
    planner_options: dict = dataclasses.field(default_factory=dict, hash=False)
    """Options a planner declares in its ``PLANNERS`` entry (the greedy planner has none; the
    sampling planner's: method, sequences, segments, segment_steps, replan, mutations,
    iterations, along, seed)."""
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
    near_goal: dict | None = dataclasses.field(default=None, hash=False)
    """The fields of a second, model-based AIPoL agent (``AIPoLConfig(**near_goal)``) fitted on
    the same task that acts near the goal, e.g. a balance recipe under a swing-up's: where its
    U is at least that of its CDs' states ``near_goal_steps`` steps from the goal, it plans,
    elsewhere this agent's planner does. None: one agent."""
    near_goal_steps: int = 60
    """Steps along the near-goal agent's CDs (median over them) that bound where it acts."""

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
    """1: Eq. 13 compares U(s') - U(s); 2: the two-step form U(s'') - U(s) of Sec. 4.3."""
    q_tail: int = 0
    """Neutral steps each random-controller trace coasts after its ``q_horizon`` random
    actions before Eq. 13 reads U (the model-free form of the planner's ``tail``)."""
    q_mirror: bool = False
    """Add every constraint of Q mirrored, state and action together (the task's state
    symmetry, each action negated): 2 x q_constraints in all, as ``cd_mirror`` for U."""
    q_transitions: int = 3000
    """Random-controller transitions collected for the triplets (s, a, s')."""
    q_episode_length: int = 100
    """Length of each random-controller episode collecting those transitions."""
    q_start: str = "uniform"
    """Start of the random-controller episodes: a name of ``task.STARTS``."""

    def __post_init__(self) -> None:
        check_table(CONSTRAINTS, vars(self))
        entry = planner_entry(self.planner)
        options = self.planner_options
        if not isinstance(options, dict) or not all(isinstance(k, str) for k in options):
            raise ValueError(f"planner_options must be a dict of option names, got {options!r}.")
        unknown = sorted(set(options) - set(entry.options))
        if unknown:
            valid = ", ".join(map(repr, entry.options)) or "none"
            raise ValueError(f"planner_options {unknown} are not options of planner "
                             f"{self.planner!r}; valid: {valid}.")
        check_table({name: c for name, (_, c) in entry.options.items()}, options)
        if entry.check is not None:
            entry.check(entry.parameters(self))
        if self.near_goal is not None:
            self.near_goal_config()
        elif options.get("to_region"):
            raise ValueError("planner_options to_region=True with near_goal=None: no near-goal "
                             "region to reach; set near_goal or drop to_region.")
        if self.model_free and self.q_episode_length < self.q_horizon + self.q_tail + 1:
            raise ValueError(
                f"q_episode_length must be an integer >= {self.q_horizon + self.q_tail + 1} "
                "(an episode must hold one triplet: q_horizon + q_tail + 1 steps), got "
                f"{self.q_episode_length!r}."
            )
        self._check_used()

    def near_goal_config(self) -> AIPoLConfig | None:
        """The config of the near-goal agent (``near_goal``), or None; a ValueError names what
        is wrong with it."""
        values = self.near_goal
        if values is None:
            return None
        for name, why in (("near_goal", "one hand-over"), ("model_free", "it plans")):
            if values.get(name, getattr(AIPoLConfig, name)) not in (None, False):
                raise ValueError(f"near_goal cannot set {name}={values[name]!r} ({why}).")
        try:
            return AIPoLConfig.from_dict(dict(values))
        except ValueError as error:
            raise ValueError(f"near_goal: {error}") from None

    def memory_estimate(self, obs_dim: int, n_actions: int, noise_dim: int) -> int:
        """Bytes the largest arrays of ``fit`` and of the planner take, roughly (float64),
        on a task of these sizes."""
        rows = self.u_ensemble * self.n_cds * self.cd_length * (2 if self.cd_mirror else 1)
        rows *= obs_dim
        if self.model_free:
            rows += 3 * self.q_transitions * obs_dim
        else:
            noise = self.noise_samples * noise_horizon(self) * noise_dim
            # The draws, then a copy per branch (|A|^lookahead sequences) in the planner.
            rows += noise * (1 + n_actions**self.lookahead)
            if self.planner == "greedy":  # the branches' action sequences and final rows
                branches = n_actions**self.lookahead * max(1, self.noise_samples)
                rows += branches * (obs_dim + self.lookahead * self.hold + self.tail)
        return 8 * rows

    def _check_used(self) -> None:
        """The cross-field check: one ValueError naming every field the agent would ignore."""
        problems = [problem for _, problem in _ignored(self)]
        if problems:
            raise ValueError("AIPoLConfig sets what the agent would ignore: "
                             + "; ".join(dict.fromkeys(problems)) + ".")

    @classmethod
    def for_domain(
        cls,
        domain: str,
        paper: bool = False,
        task: str | None = None,
        task_kwargs: Mapping[str, Any] | None = None,
        **overrides: Any,
    ) -> AIPoLConfig:
        """The defaults of a suite domain, with ``overrides`` applied.

        The record's fields that the agent's kind ignores (Q's in a model-based agent, the
        planner's in a model-free one) are left at their defaults; overrides are not.

        Args:
          domain: 'mountain_car', 'bicycle' or 'pendulum', 'reference/bicycle' (the
            bicycle's), or 'dm_control/<domain>' for dm_control's own tasks
            (`DM_CONTROL_DEFAULTS`, which need ``task``).
          paper: Use Table 1's values verbatim, even where ``DEVIATIONS`` lists a better one.
          task: The task, for dm_control's domains (the suite's domains have one each).
          task_kwargs: The ``task_kwargs`` the environment is loaded with; the record's
            `TaskRule` s read them (the bicycle's ``speed``).
          **overrides: Any field of ``AIPoLConfig``.
        """
        record = defaults_of(domain, task)
        if paper and not record.table_1:
            raise ValueError("The paper has no values for dm_control's tasks; drop paper.")
        values = {**record.table_1, **record.text}
        if not paper:
            values.update(record.package)
            for rule in record.task_rules:
                if rule.applies(task_kwargs or {}):
                    values.update(rule.values)
            if overrides.get("model_free") is True:
                values.update(record.model_free)
        return cls.from_record(values, **overrides)

    @classmethod
    def from_record(cls, record: Mapping[str, Any], **overrides: Any) -> AIPoLConfig:
        """A recipe's fields (``record``, e.g. a `Defaults` record's) with ``overrides``
        applied; the record's fields that the overrides make the agent ignore are dropped
        (a record's defaults yield to what is asked), the overrides never are."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted((set(overrides) | set(record)) - names)
        if unknown:
            raise ValueError(f"Unknown AIPoLConfig fields {unknown}.")
        return cls(**_without_ignored(dict(record), overrides))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> AIPoLConfig:
        """Inverse of `to_dict`; unknown keys raise a ValueError.

        A dict written before ``q_tail`` (one ``tail`` for both kinds of agent) is read as
        it acted: a model-free agent's tail was its traces' ``q_tail``, and the fields its
        kind ignored are left at their defaults.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(f"Unknown AIPoLConfig fields {unknown}; valid: {sorted(names)}.")
        if "q_tail" not in values:
            values = dict(values)
            if values.get("model_free") is True:
                values["q_tail"] = values.get("tail", 0)
            values = _without_ignored(values, {})
        return cls(**values)


def _ignored(config: Any) -> list[tuple[str, str]]:
    """(field, why) for each field ``config`` sets away from its default that the agent would
    ignore (the rules of `_IGNORED`, the planner fields in a model-free agent, the fields of
    the planners not chosen)."""
    rules = list(_IGNORED)
    rules += [(f, "model_free", lambda c: c.model_free, "a model-free agent plans nothing")
              for f in _planner_fields()]
    used = PLANNERS[config.planner].fields if config.planner in PLANNERS else ()
    rules += [(f, "planner", lambda c: True, "that planner does not read it")
              for e in PLANNERS.values() for f in e.fields if f not in used]
    if config.planner in PLANNERS and not PLANNERS[config.planner].noise:
        rules.append(("noise_samples", "planner", lambda c: not c.model_free,
                      "that planner plans on the noise-free model"))
    found = []
    for name, other, ignored, why in rules:
        default = _default(name)
        value = getattr(config, name)
        if value != default and ignored(config):
            found.append((name, f"{name}={value!r} with {other}={getattr(config, other)!r} "
                                f"({why}; leave {name} at {default!r})"))
    return found


def _default(name: str) -> Any:
    field = AIPoLConfig.__dataclass_fields__[name]
    return field.default_factory() if callable(field.default_factory) else field.default


def _without_ignored(values: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``values`` with ``overrides``, less the values (not the overrides) the agent would
    ignore: a record's defaults yield to what is asked, and never trip over each other."""
    values = {**values, **overrides}
    names = [f.name for f in dataclasses.fields(AIPoLConfig)]
    while True:
        probe = types.SimpleNamespace(**{n: values.get(n, _default(n)) for n in names})
        try:
            dropped = [n for n, _ in _ignored(probe) if n not in overrides and n in values]
        except (TypeError, AttributeError):  # an invalid value: AIPoLConfig names it
            return values
        if not dropped:
            return values
        for name in dropped:
            del values[name]


#: Suite domains that run another domain's defaults: the paper's own bicycle, the bicycle's.
DOMAIN_ALIASES: dict[str, str] = {"reference/bicycle": "bicycle"}


def defaults_of(domain: str, task: str | None = None) -> Defaults:
    """The `Defaults` record of a suite domain or a dm_control task, or a ValueError."""
    domain = DOMAIN_ALIASES.get(domain, domain)
    if isinstance(domain, str) and domain.startswith(PREFIX):
        key = (domain[len(PREFIX):], task)
        if key not in DM_CONTROL_DEFAULTS:
            valid = ", ".join(f"{PREFIX}{d} task={t!r}" for d, t in DM_CONTROL_DEFAULTS)
            raise ValueError(f"No defaults for {domain} task={task!r}; known: {valid}.")
        return Defaults(package=DM_CONTROL_DEFAULTS[key])
    if domain not in DEFAULTS:
        dm_domains = dict.fromkeys(PREFIX + name for name, _ in DM_CONTROL_DEFAULTS)
        known = ", ".join(map(repr, [*DEFAULTS, *dm_domains]))
        raise ValueError(
            f"No defaults for domain {domain!r}; known: {known}. "
            "Build AIPoLConfig(...) directly for other tasks."
        )
    return DEFAULTS[domain]
