"""The old flat spelling of a config (the 38 names that agent files written up to the stage
packages hold, and since then ``commit`` and Q's ``q_sequence``, ``q_hold``, ``q_commit`` and
``q_memory``) and its one mapping onto the nested `AIPoLConfig`.

``FLAT`` maps each flat name to its path in the nested config; the constraints and defaults
are the stage options' own (``CONSTRAINTS`` reads them, nothing is spelled twice). A flat
dict is checked as it always was (every message names the flat fields): one constraint per
name, the planner's options, the near-goal agent's config, then one cross-field check that
refuses a field the agent would ignore, naming both fields (`ignored`). The recipes
(`aipol_mj.aipol.recipes`) are written in these names, so `without_ignored` lets a recipe's
values yield to an override that makes the agent ignore them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

from aipol_mj.aipol.cd.options import CDOptions
from aipol_mj.aipol.options import NEAR_GOAL_STEPS
from aipol_mj.aipol.planning.options import GreedyOptions
from aipol_mj.aipol.planning.registry import PLANNERS, planner_entry
from aipol_mj.aipol.value.options import QOptions, RankerOptions, UOptions
from aipol_mj.params import Fields, Flag, Options, plain, thawed

#: Flat name -> (stage, the stage's field; a ranker's as 'ranker.<field>').
FLAT: dict[str, tuple[str, str]] = {
    "n_cds": ("cd", "n_cds"), "cd_length": ("cd", "length"), "cd_start": ("cd", "start"),
    "cd_controller": ("cd", "generator"), "cd_ranking": ("cd", "ranking"),
    "cd_mirror": ("cd", "mirror"), "cd_damping": ("cd", "damping"),
    "cd_slide_damping": ("cd", "slide_damping"), "cd_damping_mode": ("cd", "damping_mode"),
    "cd_cut": ("cd", "cut"), "u_unknown": ("u", "unknown"), "u_ensemble": ("u", "ensemble"),
    "model_free": ("", "model_free"), "feature_units": ("u", "units"),
    "ranker": ("u", "ranker.name"), "u_C": ("u", "ranker.C"), "u_gamma": ("u", "ranker.gamma"),
    "u_features": ("u", "features"), "planner": ("", "planner"),
    "planner_options": ("", "planner_options"),
    "lookahead": ("planner", "lookahead"), "hold": ("planner", "hold"),
    "tail": ("planner", "tail"), "tail_top": ("planner", "tail_top"),
    "noise_samples": ("planner", "noise_samples"), "commit": ("planner", "commit"),
    "near_goal": ("", "near_goal"),
    "near_goal_steps": ("near_goal", "steps"), "q_constraints": ("q", "constraints"),
    "q_C": ("q", "ranker.C"), "q_gamma": ("q", "ranker.gamma"), "q_features": ("q", "features"),
    "eta": ("q", "eta"), "q_horizon": ("q", "horizon"), "q_tail": ("q", "tail"),
    "q_sequence": ("q", "sequence"), "q_hold": ("q", "hold"), "q_commit": ("q", "commit"),
    "q_memory": ("q", "memory"),
    "q_mirror": ("q", "mirror"), "q_transitions": ("q", "transitions"),
    "q_episode_length": ("q", "episode_length"), "q_start": ("q", "start"),
}
_STAGES = {"cd": CDOptions, "u": UOptions, "q": QOptions, "planner": GreedyOptions}
_SPECIAL = {"model_free": (False, Flag()), "planner": ("greedy", Options(lambda: tuple(PLANNERS))),
            "planner_options": ({}, None), "near_goal": (None, Fields("AIPoLConfig fields")),
            "near_goal_steps": (60, NEAR_GOAL_STEPS)}


def _fields(cls: type) -> tuple[str, ...]:
    """The names of the fields of the options dataclass ``cls`` (its class variables aside)."""
    return tuple(f.name for f in dataclasses.fields(cls))


def _leaf(stage: str, field: str) -> tuple[Any, Any]:
    """(default, constraint) of a stage's field."""
    cls = _STAGES[stage]
    if field.startswith("ranker."):
        name = field.removeprefix("ranker.")
        return RankerOptions.__dataclass_fields__[name].default, RankerOptions.CONSTRAINTS[name]
    return cls.__dataclass_fields__[field].default, cls.CONSTRAINTS[field]


def default(name: str) -> Any:
    """The default of flat field ``name``."""
    stage, field = FLAT[name]
    if name in _SPECIAL:
        value = _SPECIAL[name][0]
        return dict(value) if isinstance(value, dict) else value
    return _leaf(stage, field)[0]


def constraints() -> dict[str, Any]:
    """One constraint per flat field (``planner_options`` aside: its planner checks it)."""
    table = {}
    for name, (stage, field) in FLAT.items():
        if name in _SPECIAL:
            if _SPECIAL[name][1] is not None:
                table[name] = _SPECIAL[name][1]
        else:
            table[name] = _leaf(stage, field)[1]
    return table


#: The fields only pi_Q's learning reads (Alg. 2).
Q_FIELDS = tuple(name for name, (stage, _) in FLAT.items() if stage == "q")
#: The fields only pi_U reads: the greedy planner's, the choice itself, the near-goal agent.
PLANNER_FIELDS = (*(n for n, (s, _) in FLAT.items() if s == "planner"),
                  "planner", "planner_options", "near_goal", "near_goal_steps")
_GREEDY = tuple(n for n, (s, _) in FLAT.items() if s == "planner")

Rule = tuple[str, str, Callable[[Mapping[str, Any]], bool], str]
# (field, the other field, when the agent ignores the first, why): the cross-field check.
_IGNORED: tuple[Rule, ...] = (
    *((f, "model_free", lambda c: not c["model_free"], "a model-based agent learns no Q")
      for f in Q_FIELDS),
    ("tail_top", "tail", lambda c: c["tail"] == 0, "no tail to give the continuations"),
    ("near_goal_steps", "near_goal", lambda c: c["near_goal"] is None, "no near-goal agent"),
    ("tail_top", "lookahead", lambda c: c["lookahead"] == 1,
     "each first action has one continuation"),
    ("cd_damping_mode", "cd_damping",
     lambda c: c["cd_damping"] == 0 and c["cd_slide_damping"] == 0, "no damping to apply"),
    ("u_gamma", "u_features", lambda c: c["u_features"] == "quadratic",
     "the quadratic map is fitted by a linear ranker"),
    ("q_gamma", "q_features", lambda c: c["q_features"] == "quadratic",
     "the quadratic map is fitted by a linear ranker"),
)


def _reads(planner: Any, name: str) -> bool:
    """Whether the planner registered as ``planner`` reads greedy's flat field ``name``."""
    return planner in PLANNERS and name in _fields(PLANNERS[planner].options)


def ignored(values: Mapping[str, Any]) -> list[tuple[str, str]]:
    """(field, why) for each field of the full flat dict ``values`` set away from its default
    that the agent would ignore."""
    rules = list(_IGNORED)
    rules += [(f, "model_free", lambda c: c["model_free"], "a model-free agent plans nothing")
              for f in PLANNER_FIELDS]
    rules += [(f, "planner", lambda c, f=f: not _reads(c["planner"], f),
               "that planner does not read it") for f in _GREEDY if f != "noise_samples"]
    rules.append(("noise_samples", "planner",
                  lambda c: not c["model_free"] and not _reads(c["planner"], "noise_samples"),
                  "that planner plans on the noise-free model"))
    found = []
    for name, other, is_ignored, why in rules:
        value = values[name]
        if value != default(name) and is_ignored(values):
            found.append((name, f"{name}={value!r} with {other}={values[other]!r} "
                                f"({why}; leave {name} at {default(name)!r})"))
    return found


def full(values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` over every default, as plain values; a ValueError names unknown fields."""
    if not isinstance(values, Mapping):
        raise ValueError(f"An AIPoLConfig dict must be a dict of fields, got {values!r}.")
    unknown = sorted(set(values) - set(FLAT), key=str)
    if unknown:
        raise ValueError(f"Unknown AIPoLConfig fields {unknown}; valid: {sorted(FLAT)}.")
    return {name: plain(values[name]) if name in values else default(name) for name in FLAT}


def without_ignored(values: dict[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` with ``overrides``, less the values (not the overrides) the agent would
    ignore: a record's defaults yield to what is asked, and never trip over each other."""
    values = {**values, **overrides}
    while True:
        try:
            probe = full(values)
            dropped = [n for n, _ in ignored(probe) if n not in overrides and n in values]
        except (TypeError, AttributeError, ValueError, KeyError):  # AIPoLConfig names it
            return values
        if not dropped:
            return values
        for name in dict.fromkeys(dropped):  # a field two rules ignore is named twice
            del values[name]


def as_acted(values: dict[str, Any]) -> dict[str, Any]:
    """A config dict written before ``q_tail``, as the agent that wrote it acted."""
    if values.get("model_free") is True:
        values["q_tail"] = values.get("tail", 0)
    return without_ignored(values, {})


def to_flat(config: Any) -> dict[str, Any]:
    """The flat dict of a nested config (`from_flat`'s inverse); a ValueError for a config
    the flat names cannot spell (U's and Q's rankers of two kinds)."""
    values = {name: default(name) for name in FLAT}
    stages = {"cd": config.cd, "u": config.u, "q": config.q,
              "planner": config.planner if isinstance(config.planner, GreedyOptions) else None}
    for name, (stage, field) in FLAT.items():
        options = stages.get(stage)
        if options is None:
            continue
        values[name] = options.to_dict()[field] if "." not in field else (
            options.ranker.to_dict()[field.removeprefix("ranker.")])
    if config.q is not None and config.q.ranker.name != config.u.ranker.name:
        raise ValueError("U's and Q's rankers differ: the flat names hold one ranker.")
    values["model_free"] = config.q is not None
    if config.planner is not None and not isinstance(config.planner, GreedyOptions):
        from aipol_mj.aipol.planning.registry import planner_name

        given = config.planner.to_dict()
        values["planner"] = planner_name(config.planner)
        values["planner_options"] = {k: v for k, v in given.items()
                                     if v != config.planner.default(k)}
    if config.near_goal is not None:
        near = to_flat(config.near_goal.config)
        values["near_goal"] = {k: v for k, v in near.items() if v != default(k)}
        values["near_goal_steps"] = config.near_goal.steps
    return {k: thawed(v) for k, v in values.items()}


def check(values: dict[str, Any]) -> None:
    """The checks of a full flat dict, as they always ran; each a one-line ValueError."""
    from aipol_mj.params import check_table

    check_table(constraints(), values)
    entry = planner_entry(values["planner"])
    options = values["planner_options"]
    if not isinstance(options, Mapping) or not all(isinstance(k, str) for k in options):
        raise ValueError(f"planner_options must be a dict of option names, got {options!r}.")
    valid = () if entry.options is GreedyOptions else _fields(entry.options)
    unknown = sorted(set(options) - set(valid))
    if unknown:
        shown = ", ".join(map(repr, valid)) or "none"
        raise ValueError(f"planner_options {unknown} are not options of planner "
                         f"{values['planner']!r}; valid: {shown}.")


def stages(values: dict[str, Any], near_goal: Callable[[Any, int], Any]) -> tuple:
    """(cd, u, q, planner, near_goal) of a full flat dict, checked in the order the flat
    config always was: the constraints, the planner's options, the near-goal agent's
    config (``near_goal(values, steps)`` builds it), the traces' length, then the
    cross-field check; each a one-line ValueError naming the flat fields."""
    check(values)
    entry = planner_entry(values["planner"])
    planner = None
    if entry.options is not GreedyOptions:
        given = dict(values["planner_options"])
        if "noise_samples" in _fields(entry.options):
            given.setdefault("noise_samples", values["noise_samples"])
        planner = entry.options(**given)
    near = None
    if values["near_goal"] is not None:
        near = near_goal(values["near_goal"], values["near_goal_steps"])
    elif values["planner_options"].get("to_region"):
        raise ValueError("planner_options to_region=True with near_goal=None: no near-goal "
                         "region to reach; set near_goal or drop to_region.")
    least = (values["q_memory"] + values["q_horizon"] * values["q_hold"] + values["q_tail"]
             + 1)
    if values["model_free"] and values["q_episode_length"] < least:
        raise ValueError(
            f"q_episode_length must be an integer >= {least} (an episode must hold one "
            f"triplet: q_memory + q_horizon * q_hold + q_tail + 1 steps), got "
            f"{values['q_episode_length']!r}.")
    problems = [problem for _, problem in ignored(values)]
    if problems:
        raise ValueError("AIPoLConfig sets what the agent would ignore: "
                         + "; ".join(dict.fromkeys(problems)) + ".")
    if values["model_free"]:
        return stage(values, "cd"), stage(values, "u"), stage(values, "q"), None, near
    if planner is None:
        planner = GreedyOptions(**{FLAT[n][1]: values[n] for n in _GREEDY})
    return stage(values, "cd"), stage(values, "u"), None, planner, near


def stage(values: Mapping[str, Any], name: str) -> Any:
    """The options of stage ``name`` ('cd', 'u' or 'q') of a checked full flat dict."""
    cls = _STAGES[name]
    fields = {f: values[n] for n, (s, f) in FLAT.items() if s == name and "." not in f}
    if name in ("u", "q"):
        fields["ranker"] = RankerOptions(values["ranker"], values[f"{name}_C"],
                                         values[f"{name}_gamma"])
    return cls(**fields)


__all__ = ["FLAT", "PLANNER_FIELDS", "Q_FIELDS", "as_acted", "check", "constraints",
           "default", "full", "ignored", "stage", "stages", "to_flat",
           "without_ignored"]
