"""The recipes of the suite's domains: the paper's Table 1 and the defaults this package runs
with, as data, in the flat field names (`aipol_mj.aipol.flat`).

``TABLE_1`` holds the paper's values verbatim, as the reference. ``AIPoLConfig.for_domain``
returns the defaults used everywhere else, from one `Defaults` record per domain
(``DEFAULTS``; dm_control's tasks in ``aipol_mj.aipol.recipes.dm_control_defaults``). They
follow Table 1 except where a value was measured not to work on this package's features or
physics; each such difference is listed in ``DEVIATIONS`` with a line of reason, its
measurements in ``docs/deviations.md``, and ``AIPoLConfig.for_domain(domain, paper=True)``
gives the Table 1 values instead. Light: importing it loads no physics.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from aipol_mj.aipol.recipes.dm_control_defaults import DM_CONTROL_DEFAULTS, DM_CONTROL_MODEL_FREE
from aipol_mj.params import plain

__all__ = ["DEFAULTS", "DEVIATIONS", "TABLE_1", "Defaults", "TaskRule", "defaults_of",
           "recipe_values"]

#: The prefix of dm_control's domains (``aipol_mj.suite.dm_control_tasks.PREFIX``).
PREFIX = "dm_control/"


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

    def __post_init__(self) -> None:
        object.__setattr__(self, "values", plain(self.values))  # read-only, as the config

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

    def __post_init__(self) -> None:
        # Read-only copies: a caller cannot change the defaults of every later config.
        for name in ("table_1", "text", "package", "model_free"):
            object.__setattr__(self, name, plain(getattr(self, name)))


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
        return Defaults(package=DM_CONTROL_DEFAULTS[key], model_free=DM_CONTROL_MODEL_FREE)
    if domain not in DEFAULTS:
        dm_domains = dict.fromkeys(PREFIX + name for name, _ in DM_CONTROL_DEFAULTS)
        known = ", ".join(map(repr, [*DEFAULTS, *dm_domains]))
        raise ValueError(
            f"No defaults for domain {domain!r}; known: {known}. "
            "Build AIPoLConfig(...) directly for other tasks."
        )
    return DEFAULTS[domain]


def recipe_values(
    domain: str,
    paper: bool = False,
    task: str | None = None,
    task_kwargs: Mapping[str, Any] | None = None,
    model_free: bool = False,
) -> dict[str, Any]:
    """The flat values of a domain's recipe (`AIPoLConfig.for_domain` builds the config):
    Table 1 and the text, then unless ``paper`` the package's values, the `TaskRule` s that
    ``task_kwargs`` meet and, for a model-free agent, its own values."""
    record = defaults_of(domain, task)
    if paper and not record.table_1:
        raise ValueError("The paper has no values for dm_control's tasks; drop paper.")
    values = {**record.table_1, **record.text}
    if not paper:
        values.update(record.package)
        for rule in record.task_rules:
            if rule.applies(task_kwargs or {}):
                values.update(rule.values)
        if model_free:
            values.update(record.model_free)
    return values
